"""Tests of rl.ppo: advantages, statistics, network, rollout, update, learning, saved policy."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.vector import AutoresetMode

from rl.policy import ActorCritic, Policy, RunningMeanStd, load_policy
from rl.ppo import (
    PPO,
    PRESETS,
    PPOSettings,
    _Carry,
    collect_rollout,
    compute_gae,
    explained_variance,
    ppo_update,
)
from rl.train import from_state_dict, state_dict

REPO = Path(__file__).resolve().parents[2]


# ----------------------------------------------------------------------------------------------
# Toy problems
# ----------------------------------------------------------------------------------------------
class Reach1D(gym.Env):
    """Move a point on a line to a random target: x' = clip(x + 0.2 a, -1, 1), reward -|x' - g|.

    Observation (x, g - x); action a in [-1, 1]; x and g uniform in [-1, 1] at reset. Registered
    with a 20-step time limit, so every episode ends by truncation. Returns of a policy that does
    nothing are about -20 * E|x - g| = -13.3; a perfect one gets about -1.6.
    """

    observation_space = gym.spaces.Box(-2.0, 2.0, (2,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.g = self.np_random.uniform(-1.0, 1.0, 2)
        return self._obs(), {}

    def _obs(self):
        return np.array([self.x, self.g - self.x], dtype=np.float32)

    def step(self, action):
        a = float(np.asarray(action).reshape(()))
        if not -1.0 <= a <= 1.0:
            raise ValueError(f"action {a} outside the action space")
        self.x = float(np.clip(self.x + 0.2 * a, -1.0, 1.0))
        return self._obs(), -abs(self.x - self.g), False, False, {"distance": abs(self.x - self.g)}


class Counter(gym.Env):
    """Observation is (steps taken, action received); terminates at step 3 if the first action
    was positive, else runs into its time limit. Reward 1 per step. For checking bookkeeping."""

    observation_space = gym.spaces.Box(-10.0, 10.0, (2,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        self.first = None
        return np.zeros(2, np.float32), {}

    def step(self, action):
        a = float(np.asarray(action).reshape(()))
        assert -1.0 <= a <= 1.0, a
        self.first = a if self.first is None else self.first
        self.t += 1
        terminated = self.first > 0 and self.t == 3
        return np.array([self.t, a], np.float32), 1.0, terminated, False, {}


gym.register("test_ppo/Reach1D-v0", entry_point=Reach1D, max_episode_steps=20)
gym.register("test_ppo/Counter-v0", entry_point=Counter, max_episode_steps=5)


def _reach_settings(**overrides):
    base = {
        "env_id": "test_ppo/Reach1D-v0",
        "num_envs": 8,
        "num_steps": 32,
        "total_steps": 8 * 32 * 60,
        "minibatch_size": 64,
        "update_epochs": 10,
        "learning_rate": 3e-3,
        "init_action_std": 0.5,
        "gamma": 0.9,
        "info_keys": ("distance",),
    }
    return PPOSettings(**{**base, **overrides})


def _evaluate(policy, episodes=64, seed=1000):
    env = gym.make("test_ppo/Reach1D-v0")
    total = 0.0
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        done = False
        while not done:
            obs, r, term, trunc, _ = env.step(policy(obs))
            total += r
            done = term or trunc
    return total / episodes


# ----------------------------------------------------------------------------------------------
# Advantages
# ----------------------------------------------------------------------------------------------
# Four steps of one environment: step 1 ends an episode by its time limit (the value of its final
# state, 10, must be bootstrapped), step 3 by termination (the 99 after it must be ignored).
REWARDS = [1.0, 2.0, 3.0, 4.0]
VALUES = [0.5, 1.0, 1.5, 2.0]
NEXT_VALUES = [1.0, 10.0, 2.0, 99.0]
TERMINATED = [False, False, False, True]
DONE = [False, True, False, True]


def test_gae_hand_computed_with_truncation_and_termination():
    # gamma = 0.9, lambda = 0.8, so gamma * lambda = 0.72:
    # t=3: delta = 4 - 2 = 2                          A = 2
    # t=2: delta = 3 + 0.9 * 2 - 1.5 = 3.3            A = 3.3 + 0.72 * 2 = 4.74
    # t=1: delta = 2 + 0.9 * 10 - 1 = 10 (bootstrap)  A = 10 (episode ended: no A_2)
    # t=0: delta = 1 + 0.9 * 1 - 0.5 = 1.4            A = 1.4 + 0.72 * 10 = 8.6
    adv, ret = compute_gae(REWARDS, VALUES, NEXT_VALUES, TERMINATED, DONE, 0.9, 0.8)
    np.testing.assert_allclose(adv, [8.6, 10.0, 4.74, 2.0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ret, [9.1, 11.0, 6.24, 4.0], rtol=0, atol=1e-12)


def test_gae_limits_are_monte_carlo_and_td():
    # lambda = 1: discounted returns of each episode, bootstrapped by 10 at the truncation.
    _, ret = compute_gae(REWARDS, VALUES, NEXT_VALUES, TERMINATED, DONE, 0.9, 1.0)
    np.testing.assert_allclose(ret, [1 + 0.9 * (2 + 0.9 * 10), 2 + 0.9 * 10, 3 + 0.9 * 4, 4])
    # lambda = 0: one-step TD targets.
    _, ret = compute_gae(REWARDS, VALUES, NEXT_VALUES, TERMINATED, DONE, 0.9, 0.0)
    np.testing.assert_allclose(ret, [1 + 0.9 * 1, 2 + 0.9 * 10, 3 + 0.9 * 2, 4])


def test_gae_batched_columns_are_independent():
    rng = np.random.default_rng(0)
    shape = (7, 3)
    r, v, nv = rng.normal(size=shape), rng.normal(size=shape), rng.normal(size=shape)
    term = rng.random(shape) < 0.2
    done = term | (rng.random(shape) < 0.2)
    adv, ret = compute_gae(r, v, nv, term, done, 0.97, 0.9)
    for j in range(3):
        a1, r1 = compute_gae(r[:, j], v[:, j], nv[:, j], term[:, j], done[:, j], 0.97, 0.9)
        np.testing.assert_array_equal(adv[:, j], a1)
        np.testing.assert_array_equal(ret[:, j], r1)
    with pytest.raises(ValueError, match="same shape"):
        compute_gae(r, v, nv[:-1], term, done, 0.97, 0.9)


def test_explained_variance():
    # Var(y) = 2/3 for y = (1, 2, 3); residual (0, 0, 1) has variance 2/9: 1 - (2/9)/(2/3) = 2/3.
    assert explained_variance([1, 2, 2], [1, 2, 3]) == pytest.approx(2 / 3, abs=1e-15)
    assert math.isnan(explained_variance([1, 2], [5, 5]))


# ----------------------------------------------------------------------------------------------
# Running statistics and the network
# ----------------------------------------------------------------------------------------------
def test_running_mean_std_equals_numpy_of_all_samples():
    rng = np.random.default_rng(1)
    rms = RunningMeanStd((3,))
    batches = [rng.normal(5.0, 3.0, (n, 3)) for n in (1, 7, 0, 64, 2)]
    for b in batches:
        rms.update(b)
    everything = np.concatenate(batches)
    np.testing.assert_allclose(rms.mean.numpy(), everything.mean(0), rtol=1e-13)
    np.testing.assert_allclose(rms.var.numpy(), everything.var(0), rtol=1e-12)
    assert float(rms.count) == len(everything)


def _numpy_mean_action(network, obs):
    # An independent forward pass in NumPy from the state dict: normalise, two SiLU layers, clip.
    sd = {k: v.double().numpy() for k, v in network.state_dict().items()}
    x = (obs - sd["obs_rms.mean"]) / np.sqrt(sd["obs_rms.var"] + 1e-8)
    x = np.clip(x, -network.config["obs_clip"], network.config["obs_clip"])
    for i in (0, 2, 4):
        x = x @ sd[f"actor_mean.{i}.weight"].T + sd[f"actor_mean.{i}.bias"]
        if i < 4:
            x = x / (1.0 + np.exp(-x))
    return np.clip(x, sd["action_low"], sd["action_high"])


def test_policy_is_normalised_mean_action():
    network = ActorCritic(3, 2, [-1, -0.5], [1, 0.5], hidden_units=16, init_action_std=0.7)
    rng = np.random.default_rng(2)
    network.obs_rms.update(rng.normal([1.0, -2.0, 0.5], [0.1, 3.0, 1.0], (100, 3)))
    # A larger output layer, so that some actions reach the bounds and are clipped.
    with torch.no_grad():
        network.actor_mean[4].weight.mul_(300.0)
    policy = Policy(network)
    obs = rng.normal([1.0, -2.0, 0.5], [0.1, 3.0, 1.0], (50, 3))
    actions = policy(obs)
    expected = _numpy_mean_action(network, obs)
    assert actions.dtype == np.float32 and actions.shape == (50, 2)
    np.testing.assert_allclose(actions, expected, rtol=1e-5, atol=1e-6)
    assert np.any(np.abs(actions[:, 1]) == np.float32(0.5))  # the clip is exercised
    # One observation or a batch: the same numbers up to float32 rounding of the matrix products.
    np.testing.assert_allclose(policy(obs[0]), actions[0], rtol=1e-6, atol=1e-6)
    with pytest.raises(ValueError, match="shape"):
        policy(np.zeros(4))
    with pytest.raises(ValueError, match="finite"):
        policy([np.nan, 0.0, 0.0])


def test_initialisation_is_orthogonal_and_seeded():
    a = ActorCritic(26, 4, -np.ones(4), np.ones(4), generator=torch.Generator().manual_seed(3))
    b = ActorCritic(26, 4, -np.ones(4), np.ones(4), generator=torch.Generator().manual_seed(3))
    before = torch.random.get_rng_state()
    w = a.actor_mean[2].weight.detach().double()  # 128 x 128, gain sqrt(2)
    eye = torch.eye(128, dtype=torch.float64)
    torch.testing.assert_close(w @ w.T, 2.0 * eye, rtol=0, atol=2e-6)  # float32 weights
    w = a.actor_mean[4].weight.detach().double()  # 4 x 128, gain 0.01: orthogonal rows
    torch.testing.assert_close(w @ w.T, 1e-4 * eye[:4, :4], rtol=0, atol=1e-10)
    for (name, p), q in zip(a.state_dict().items(), b.state_dict().values(), strict=True):
        assert torch.equal(p, q), name
    assert torch.equal(torch.random.get_rng_state(), before)
    np.testing.assert_allclose(a.log_std.detach().exp().numpy(), 1.0)


# ----------------------------------------------------------------------------------------------
# Settings
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("num_envs", 0, "num_envs must be at least 1"),
        ("gamma", 1.5, r"gamma must be in \(0, 1\]"),
        ("minibatch_size", 300, "minibatch_size must be a divisor of"),
        ("total_steps", 10, "total_steps must be at least"),
        ("target_kl", -1.0, "target_kl must be positive or none"),
        ("anneal_lr", 1, "anneal_lr must be true or false"),
        ("num_steps", 2.5, "num_steps must be an integer"),
        ("env_kwargs", {"f": object()}, "env_kwargs must be JSON-serialisable"),
    ],
)
def test_settings_reject_bad_values(field, value, match):
    with pytest.raises(ValueError, match=match):
        PPOSettings(**{field: value})


def test_thesis_preset_is_the_thesis():
    s = PPOSettings.preset("thesis")
    # REFERENCES.md §4: batch 2024, buffer 20240, gamma 0.995, 3 epochs, 1e6 steps, normalised.
    assert (s.minibatch_size, s.batch_size, s.gamma, s.update_epochs) == (2024, 20240, 0.995, 3)
    assert (s.total_steps, s.normalize_obs, s.hidden_units) == (1_000_000, True, 128)
    assert s.batch_size // s.minibatch_size == 10
    assert s.env_kwargs == {"model": "thesis"}  # and the thesis's simulated user
    assert PPOSettings(**s.to_dict()) == s
    assert set(PRESETS) >= {"default", "thesis"}
    with pytest.raises(ValueError, match="preset must be one of"):
        PPOSettings.preset("nope")


# ----------------------------------------------------------------------------------------------
# Rollout
# ----------------------------------------------------------------------------------------------
def _counter_envs(n):
    return gym.make_vec(
        "test_ppo/Counter-v0", n, "sync", vector_kwargs={"autoreset_mode": "SameStep"}
    )


def _carry_for(envs, obs):
    n = envs.num_envs
    return _Carry(obs, np.zeros(n), np.zeros(n, np.int64), np.zeros(n))


def test_rollout_keeps_unclipped_actions_and_clips_at_the_env():
    envs = _counter_envs(4)
    obs, _ = envs.reset(seed=0)
    network = ActorCritic(2, 1, [-1.0], [1.0], init_action_std=3.0, normalize_obs=False)
    carry = _carry_for(envs, obs)
    ro = collect_rollout(envs, network, carry, 12, torch.Generator().manual_seed(0), gamma=0.9)
    actions = ro.actions.numpy()[..., 0]
    assert np.abs(actions).max() > 1.0  # the buffer keeps samples outside the bounds
    # Counter echoes the action it received in its observation (the next row's obs).
    received = ro.obs.numpy()[1:, :, 1]
    not_reset = ~ro.done[:-1]
    np.testing.assert_allclose(received[not_reset], np.clip(actions[:-1], -1, 1)[not_reset])
    # Log-probabilities are of the unclipped samples.
    mean = network.actor_mean(ro.obs).detach().numpy()[..., 0]
    std = 3.0
    expected = -0.5 * ((actions - mean) / std) ** 2 - math.log(std) - 0.5 * math.log(2 * math.pi)
    np.testing.assert_allclose(ro.log_probs.numpy(), expected, rtol=1e-5, atol=1e-5)


def test_rollout_bootstraps_truncations_only():
    envs = _counter_envs(3)
    obs, _ = envs.reset(seed=0)
    network = ActorCritic(2, 1, [-1.0], [1.0], init_action_std=1.0, normalize_obs=False)
    carry = _carry_for(envs, obs)
    ro = collect_rollout(envs, network, carry, 20, torch.Generator().manual_seed(1), gamma=0.9)
    values = network.value(ro.obs).detach().numpy()
    np.testing.assert_allclose(ro.values, values, rtol=1e-5, atol=1e-6)  # batch vs row products
    truncated = ro.done & ~ro.terminated
    assert truncated.any() and ro.terminated.any()
    # Counter's final observation after a truncation is (5, last action); recompute its value.
    final = np.stack([np.full(ro.done.shape, 5.0), ro.actions.numpy()[..., 0].clip(-1, 1)], -1)
    v_final = network.value(torch.from_numpy(final).float()).detach().numpy()
    np.testing.assert_allclose(ro.next_values[truncated], v_final[truncated], rtol=1e-5)
    # Every valid episode is 1-step rewarded and ends at step 3 (terminated) or 5 (truncated).
    assert set(ro.episode_lengths) <= {3, 5} and len(ro.episode_lengths) == ro.done.sum()
    np.testing.assert_array_equal(ro.raw_rewards, np.ones(ro.done.shape))


# ----------------------------------------------------------------------------------------------
# Update
# ----------------------------------------------------------------------------------------------
def _batch(network, n, seed):
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(n, 2, generator=g)
    with torch.no_grad():
        actions = network.actor_mean(obs) + 0.5 * torch.randn(n, 1, generator=g)
        log_probs = network.log_prob(obs, actions) + 0.3 * torch.randn(n, generator=g)
        values = network.value(obs) + 0.1 * torch.randn(n, generator=g)
    return {
        "obs": obs,
        "actions": actions,
        "log_probs": log_probs,
        "advantages": torch.randn(n, generator=g),
        "returns": torch.randn(n, generator=g),
        "values": values,
    }


@pytest.mark.parametrize("clip_vloss", [False, True])
def test_update_losses_match_the_formulas(clip_vloss):
    network = ActorCritic(2, 1, [-1.0], [1.0], hidden_units=8, normalize_obs=False)
    b = _batch(network, 32, 4)
    settings = PPOSettings(
        num_envs=1,
        num_steps=32,
        total_steps=32,
        minibatch_size=32,
        update_epochs=1,
        norm_adv=False,
        clip_vloss=clip_vloss,
        clip_coef=0.2,
    )
    # The losses of the single minibatch are computed before its gradient step, so from the
    # initial network: recompute them with NumPy.
    with torch.no_grad():
        mean = network.actor_mean(b["obs"]).numpy()[:, 0]
        v = network.value(b["obs"]).numpy().astype(np.float64)
    std = network.log_std.exp().item()
    a = b["actions"].numpy()[:, 0]
    logp = -0.5 * ((a - mean) / std) ** 2 - math.log(std) - 0.5 * math.log(2 * math.pi)
    ratio = np.exp(logp - b["log_probs"].numpy())
    adv, ret, v_old = (b[k].numpy().astype(np.float64) for k in ("advantages", "returns", "values"))
    pg = np.mean(np.maximum(-adv * ratio, -adv * np.clip(ratio, 0.8, 1.2)))
    vl = (v - ret) ** 2
    if clip_vloss:
        vl = np.maximum(vl, (v_old + np.clip(v - v_old, -0.2, 0.2) - ret) ** 2)
    vl = 0.5 * vl.mean()
    clipped = np.mean(np.abs(ratio - 1) > 0.2)
    optimizer = torch.optim.Adam(network.parameters(), lr=1e-3)
    stats = ppo_update(network, optimizer, b, settings, np.random.default_rng(0))
    assert stats["policy_loss"] == pytest.approx(pg, rel=1e-5)
    assert stats["value_loss"] == pytest.approx(vl, rel=1e-5)
    assert stats["clip_fraction"] == pytest.approx(clipped, abs=1e-12)
    assert 0 < clipped < 1 and stats["epochs"] == 1


def test_update_stops_early_on_target_kl():
    network = ActorCritic(2, 1, [-1.0], [1.0], hidden_units=8, normalize_obs=False)
    b = _batch(network, 64, 5)
    b["log_probs"] = network.log_prob(b["obs"], b["actions"]).detach()  # the rollout policy
    common = {"num_envs": 1, "num_steps": 64, "total_steps": 64, "minibatch_size": 16}
    rng = np.random.default_rng(0)
    loose = ppo_update(
        network,
        torch.optim.Adam(network.parameters(), lr=0.05),
        b,
        PPOSettings(**common, update_epochs=4),
        rng,
    )
    assert loose["epochs"] == 4 and loose["approx_kl"] > 1e-6
    network = ActorCritic(2, 1, [-1.0], [1.0], hidden_units=8, normalize_obs=False)
    before = [p.detach().clone() for p in network.parameters()]
    tight = ppo_update(
        network,
        torch.optim.Adam(network.parameters(), lr=0.05),
        b,
        PPOSettings(**common, update_epochs=4, target_kl=1e-9),
        rng,
    )
    # The first minibatch has KL 0 (unchanged policy) and takes a step; the second exceeds 1e-9.
    assert tight["epochs"] == 1
    assert any(not torch.equal(p, q) for p, q in zip(before, network.parameters(), strict=True))


# ----------------------------------------------------------------------------------------------
# Learning, determinism and the saved policy
# ----------------------------------------------------------------------------------------------
def test_ppo_learns_to_reach_a_target():
    settings = _reach_settings()
    untrained = _evaluate(PPO(None, settings).policy())
    agent = PPO(None, settings)
    history = agent.learn()
    assert len(history) == settings.num_updates == 60
    trained = _evaluate(agent.policy())
    # Doing nothing scores about -13; a perfect policy about -1.6 (Reach1D's docstring).
    assert untrained < -9.0
    assert trained > -2.5, trained
    assert history[-1]["info_distance"] < 0.5 * history[0]["info_distance"]
    assert history[-1]["explained_variance"] > 0.8


def test_same_seed_same_run_and_global_rng_untouched():
    settings = _reach_settings(total_steps=8 * 32 * 3)
    torch.manual_seed(123)
    np.random.seed(123)  # noqa: NPY002 (the legacy global state must stay untouched)
    a = PPO(None, settings).learn()
    t_state, n_state = torch.random.get_rng_state(), np.random.get_state()[1].copy()  # noqa: NPY002
    b = PPO(None, settings).learn()
    c = PPO(None, PPOSettings(**{**settings.to_dict(), "seed": 1})).learn()
    timing = {"steps_per_s"}
    np.testing.assert_equal(
        [{k: v for k, v in m.items() if k not in timing} for m in a],
        [{k: v for k, v in m.items() if k not in timing} for m in b],
    )
    assert a[-1]["reward_mean"] != c[-1]["reward_mean"]
    assert torch.equal(torch.random.get_rng_state(), t_state)
    np.testing.assert_array_equal(np.random.get_state()[1], n_state)  # noqa: NPY002


def test_state_dict_round_trip_continues_identically():
    settings = _reach_settings(total_steps=8 * 32 * 4)
    straight = PPO(None, settings)
    straight.learn()
    first = PPO(None, settings)
    first.iterate()
    first.iterate()
    second = from_state_dict(state_dict(first))
    second.learn()
    torch.testing.assert_close(
        second.network.state_dict(), straight.network.state_dict(), rtol=0, atol=0
    )
    with pytest.raises(ValueError, match="not a PPO checkpoint"):
        from_state_dict({"format": "something else"})


def test_policy_file_loads_in_a_fresh_process(tmp_path):
    agent = PPO(None, _reach_settings(total_steps=8 * 32 * 2))
    agent.learn()
    path = tmp_path / "policy.pt"
    agent.policy().save(path)
    torch.save(state_dict(agent), tmp_path / "checkpoint.pt")
    obs = np.random.default_rng(7).uniform(-1, 1, (5, 2)).astype(np.float32)
    here = load_policy(path)(obs)
    np.testing.assert_array_equal(here, agent.policy()(obs))
    np.testing.assert_array_equal(load_policy(tmp_path / "checkpoint.pt")(obs), here)
    code = (
        "import sys, numpy as np; from rl import load_policy; "
        "obs = np.array(eval(sys.argv[2]), dtype=np.float32); "
        "print(load_policy(sys.argv[1])(obs).tobytes().hex())"
    )
    for target in (path, tmp_path):  # a policy file, and a folder holding one
        out = subprocess.run(
            [sys.executable, "-c", code, str(target), repr(obs.tolist())],
            capture_output=True,
            text=True,
            cwd=REPO,
            env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"},
            check=True,
            timeout=120,
        )
        assert out.stdout.strip() == here.tobytes().hex()


def test_load_policy_rejects_other_files(tmp_path):
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="cannot read policy file"):
        load_policy(tmp_path / "junk.pt")
    torch.save({"format": "other"}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="not a PPO policy file"):
        load_policy(tmp_path / "other.pt")
    with pytest.raises(ValueError, match=r"neither policy\.pt nor checkpoint\.pt"):
        load_policy(tmp_path)


def test_env_count_must_match_settings():
    envs = gym.make_vec("test_ppo/Reach1D-v0", 2, "sync")
    with pytest.raises(ValueError, match=r"settings\.num_envs is 8"):
        PPO(envs, _reach_settings())


def test_next_step_envs_are_refused():
    # gymnasium's default autoreset mode has no final observation to bootstrap a truncation from.
    envs = gym.make_vec("test_ppo/Reach1D-v0", 8, "sync")
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    with pytest.raises(ValueError, match="autoreset_mode NEXT_STEP; PPO needs SAME_STEP"):
        PPO(envs, _reach_settings())


def test_settings_are_read_without_torch():
    # The command line, the sweep and the run folders check settings without the learner.
    code = (
        "import sys, rl; rl.PPOSettings(seed=4).to_dict(); "
        "from rl.settings import PRESETS; assert 'thesis' in PRESETS; "
        "print('torch' in sys.modules)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "False"
