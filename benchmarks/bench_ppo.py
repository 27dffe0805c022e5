"""Where PPO's time goes on the pointing task, each figure against a baseline of the same run.

1. Collection: ``collect_rollout`` on :class:`rl.PointingVectorEnv` (N = 16, 64, 128 arms), in
   steps per second, against stepping the same environment alone with random actions (the
   ratio is the share of collection time the environment takes; the rest is the policy and
   value networks, the normalisation and the bookkeeping).
2. Update: transitions per second through one PPO epoch (minibatches of 512 and 2048), with 1
   and 2 PyTorch threads, against 1 thread and minibatches of 512.
3. Checkpoint: seconds to snapshot and write a checkpoint (environments as data through
   rl.snapshot), against one update of the default settings (128 x 64 transitions, 4 epochs).

Run: ``python benchmarks/bench_ppo.py`` (or ``make bench``). The machine's load is printed
first: on a shared 2-core machine other processes change every figure.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

import rl
from rl.policy import ActorCritic, save_torch
from rl.ppo import PPO, PPOSettings, _Carry, collect_rollout, ppo_update
from rl.train import state_dict

ENV_KWARGS = {"effort": "3cc-r", "tau_f": 0.1}


def best(function, repeat=3):
    times = []
    for _ in range(repeat):
        tic = time.perf_counter()
        function()
        times.append(time.perf_counter() - tic)
    return min(times)


def bench_collection(n_envs, n_steps=128):
    envs = rl.PointingVectorEnv(n_envs, **ENV_KWARGS)
    envs.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (n_steps, n_envs, 4)).astype(np.float32)
    envs.step(actions[0])  # compile

    def env_alone():
        for a in actions:
            envs.step(a)

    space = envs.single_action_space
    obs_size = envs.single_observation_space.shape[0]  # 30 for the human-like user
    network = ActorCritic(obs_size, 4, space.low, space.high, init_action_std=0.3)
    carry = _Carry(
        envs.step(actions[0])[0],
        np.zeros(n_envs),
        np.zeros(n_envs, np.int64),
        np.zeros(n_envs),
    )
    generator = torch.Generator().manual_seed(0)
    torch.set_num_threads(1)

    def rollout():
        collect_rollout(envs, network, carry, n_steps, generator, gamma=0.99)

    rollout()
    t_env = best(env_alone)
    t_ppo = best(rollout)
    steps = n_steps * n_envs
    print(
        f"collection, N={n_envs:3d}: env alone {steps / t_env:9.0f} steps/s, "
        f"collect_rollout {steps / t_ppo:9.0f} steps/s, ratio {t_env / t_ppo:.2f} "
        f"(the environment's share of collection time)"
    )


def bench_update():
    network = ActorCritic(26, 4, -np.ones(4), np.ones(4))
    optimizer = torch.optim.Adam(network.parameters(), lr=3e-4, eps=1e-5)
    n = 8192
    g = torch.Generator().manual_seed(0)
    obs = torch.randn(n, 26, generator=g)
    with torch.no_grad():
        actions = network.actor_mean(obs) + 0.3 * torch.randn(n, 4, generator=g)
        batch = {
            "obs": obs,
            "actions": actions,
            "log_probs": network.log_prob(obs, actions),
            "advantages": torch.randn(n, generator=g),
            "returns": torch.randn(n, generator=g),
            "values": network.value(obs),
        }
    rates = {}
    for threads in (1, 2):
        for minibatch in (512, 2048):
            settings = PPOSettings(
                num_envs=1,
                num_steps=n,
                total_steps=n,
                minibatch_size=minibatch,
                update_epochs=1,
                torch_threads=threads,
            )
            torch.set_num_threads(threads)
            rng = np.random.default_rng(0)
            ppo_update(network, optimizer, batch, settings, rng)
            rates[threads, minibatch] = n / best(
                lambda s=settings, r=rng: ppo_update(network, optimizer, batch, s, r)
            )
    torch.set_num_threads(1)
    base = rates[1, 512]
    for (threads, minibatch), rate in rates.items():
        print(
            f"update, {threads} thread(s), minibatch {minibatch:4d}: {rate:8.0f} transitions/s "
            f"per epoch, ratio {rate / base:.2f} to 1 thread and minibatch 512"
        )


def bench_checkpoint():
    settings = PPOSettings(env_kwargs=ENV_KWARGS)
    settings = dataclasses.replace(settings, total_steps=4 * settings.batch_size)
    agent = PPO(None, settings)
    agent.iterate()
    t_update = best(agent.iterate, repeat=2)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "checkpoint.pt"
        t_save = best(lambda: save_torch(state_dict(agent), path))
        size = os.path.getsize(path)
    print(
        f"checkpoint: {t_save:.3f} s ({size / 1e6:.1f} MB) against one default update of "
        f"{t_update:.2f} s: ratio {t_save / t_update:.3f}"
    )


if __name__ == "__main__":
    print(f"load average (1, 5, 15 min): {os.getloadavg()}, {os.cpu_count()} CPUs")
    bench_collection(16)
    bench_collection(64)
    bench_collection(128)
    bench_update()
    bench_checkpoint()
