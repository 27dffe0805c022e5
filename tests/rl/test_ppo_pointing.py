"""Smoke training of PPO on the pointing environment: 20k steps through the public API only."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

import rl
from rl._core import MODELS
from rl.policy import load_policy
from rl.ppo import PPO, PPOSettings
from rl.train import from_state_dict, state_dict

HUMAN = MODELS["human"]

# 16 arms x 128 steps per update, 10 updates: 20,480 steps, 1280 per arm. The environment
# staggers the arms' first episodes (truncated after a uniform 1-3000 steps), so some end
# within the run, in different updates, and none can be longer than the steps taken.
SETTINGS = PPOSettings(
    env_id="rl/MidAirPointing-v0",
    env_kwargs={"effort": "3cc-r", "tau_f": 0.1},
    num_envs=16,
    num_steps=128,
    total_steps=20_480,
    minibatch_size=1024,
    update_epochs=4,
)


@pytest.fixture(scope="module")
def trained():
    agent = PPO(None, SETTINGS)
    assert isinstance(agent.envs, rl.PointingVectorEnv)  # its own batched class, not Sync
    history = agent.learn()
    return agent, history


def test_smoke_training_runs_and_stays_healthy(trained):
    _, history = trained
    assert len(history) == 10 and history[-1]["steps"] == 20_480
    episodes = [m["episodes"] for m in history]
    assert 1 <= sum(episodes) < 16 and max(episodes) < sum(episodes)
    for k, m in enumerate(history):
        if m["episodes"]:
            assert 1 <= m["length_mean"] <= 128 * (k + 1)
    for m in history:
        for key in ("approx_kl", "clip_fraction", "entropy", "value_loss", "policy_loss"):
            assert math.isfinite(m[key]), (key, m)
        assert m["approx_kl"] < 0.1  # small, stable policy steps
        assert 0.0 < m["info_distance"] < 2.0  # metres, averaged over pointing steps
        assert 0.0 <= m["info_hit"] <= 1.0
        # rho_P, rho_F in [0, 1]; the control and torque-change costs are bounded by their
        # weights (applied torques are fractions of the MVTs, so each square is at most 1, 4).
        assert -(HUMAN["control_cost"] + 4 * HUMAN["change_cost"]) <= m["reward_mean"] <= 1.0001


def test_policy_acts_on_the_environment(trained, tmp_path):
    agent, _ = trained
    path = tmp_path / "policy.pt"
    agent.policy().save(path)
    policy = load_policy(path)
    envs = rl.PointingVectorEnv(4, effort="3cc-r", tau_f=0.1)
    obs, _ = envs.reset(seed=123)
    for _ in range(20):
        action = policy(obs)
        assert action.shape == (4, 4) and np.all(np.abs(action) <= 1.0)
        obs = envs.step(action)[0]
    np.testing.assert_array_equal(policy(obs), agent.policy()(obs))


def test_checkpointed_pointing_run_continues_identically():
    settings = PPOSettings(**{**SETTINGS.to_dict(), "total_steps": 3 * 2048, "seed": 5})
    straight = PPO(None, settings)
    straight.learn()
    first = PPO(None, settings)
    first.iterate()
    second = from_state_dict(state_dict(first))
    second.learn()
    torch.testing.assert_close(
        second.network.state_dict(), straight.network.state_dict(), rtol=0, atol=0
    )
