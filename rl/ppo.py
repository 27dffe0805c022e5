"""Proximal policy optimisation (PPO) [1]_ for continuous actions, small enough to read in one go.

It reads top to bottom like CleanRL's ``ppo_continuous_action.py`` (settings, environments,
rollout, generalised advantage estimation [2]_, update, loop), with the implementation details
of [3]_, and does better in three ways: an episode cut by its time limit is bootstrapped from
the value of its final observation [4]_, which a ``SAME_STEP`` vector environment passes in
``infos["final_obs"]``; the observation normalisation is part of the network
(:class:`rl.policy.ActorCritic`), so it is saved with the weights; and each stage is a function
a test can call. A :class:`PPO`'s attributes are all its state: :mod:`rl.train` checkpoints them
and resumes bit for bit.

References
----------
.. [1] J. Schulman et al., "Proximal policy optimization algorithms", arXiv:1707.06347, 2017.
.. [2] J. Schulman et al., "High-dimensional continuous control using generalized advantage
   estimation", ICLR 2016, arXiv:1506.02438.
.. [3] S. Huang et al., "The 37 implementation details of proximal policy optimization", ICLR
   blog track, 2022.
.. [4] F. Pardo et al., "Time limits in reinforcement learning", ICML 2018, arXiv:1712.00378.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector import AutoresetMode
from numpy.typing import ArrayLike
from torch import nn

from rl.policy import ActorCritic, Policy, RunningMeanStd, _gaussian_log_prob, load_weights
from rl.settings import PRESETS, PPOSettings
from rl.threads import torch_threads

__all__ = [
    "PPO",
    "PRESETS",
    "PPOSettings",
    "Rollout",
    "collect_rollout",
    "compute_gae",
    "explained_variance",
    "make_envs",
    "ppo_update",
]


# --- Environments -----------------------------------------------------------------------------
def make_envs(settings: PPOSettings) -> gym.vector.VectorEnv:
    """The batched environment of ``settings``: its id's vector entry point (for the pointing
    task :class:`rl.PointingVectorEnv`), else a ``SAME_STEP`` ``gymnasium.vector.SyncVectorEnv``.
    """
    # `import rl` registers the pointing environment, and importing rl.ppo imported rl.
    spec = gym.spec(settings.env_id)
    if spec.vector_entry_point is not None:
        mode, vector_kwargs = "vector_entry_point", None
    else:
        mode, vector_kwargs = "sync", {"autoreset_mode": AutoresetMode.SAME_STEP}
    return gym.make_vec(
        spec, settings.num_envs, mode, vector_kwargs=vector_kwargs, **settings.env_kwargs
    )


# --- Rollout ----------------------------------------------------------------------------------
@dataclass
class _Carry:
    """What a rollout leaves to the next: last observations and per-environment accumulators."""

    obs: np.ndarray  # (N, obs_size) raw observations the next action responds to
    episode_return: np.ndarray  # (N,) undiscounted raw return so far
    episode_length: np.ndarray  # (N,) steps so far
    discounted_return: np.ndarray  # (N,) for reward normalisation


@dataclass
class Rollout:
    """Transitions of one rollout, arrays shaped ``(T, N, ...)`` (steps, environments).

    ``obs`` are the normalised network inputs; ``actions`` the unclipped samples (what the
    log-probabilities are of); ``rewards`` those learnt from (divided by the return scale when
    rewards are normalised), ``raw_rewards`` the environment's. ``next_values[t]`` is the value
    of the state after step ``t``: of the final observation where an episode was truncated.
    """

    obs: torch.Tensor
    actions: torch.Tensor
    log_probs: torch.Tensor
    values: np.ndarray
    next_values: np.ndarray
    rewards: np.ndarray
    raw_rewards: np.ndarray
    terminated: np.ndarray
    done: np.ndarray
    episode_returns: list[float]
    episode_lengths: list[int]
    info_means: dict[str, float]


@torch.no_grad()
def collect_rollout(
    envs: Any,
    network: ActorCritic,
    carry: _Carry,
    num_steps: int,
    generator: torch.Generator,
    *,
    gamma: float,
    update_obs_stats: bool = True,
    return_rms: RunningMeanStd | None = None,
    info_keys: tuple[str, ...] = (),
) -> Rollout:
    """Run the stochastic policy for ``num_steps`` steps of every environment.

    Actions are sampled unclipped (the buffer keeps them, so log-probabilities stay right) and
    clipped only when sent to the environment. Each observation updates the statistics (if
    ``update_obs_stats``) before it is normalised; with ``return_rms`` rewards are divided by the
    running standard deviation of the discounted return. ``carry`` (last observations of the
    reset ``envs``, episode accumulators) is updated in place; ``generator`` draws the action
    noise; ``info_keys`` are numeric step-info entries to average (NaN ignored).
    """
    n_envs, obs_size = carry.obs.shape
    shape = (num_steps, n_envs)
    obs_buf = torch.empty((*shape, obs_size))
    act_buf = torch.empty((*shape, network.config["action_size"]))
    logp_buf = torch.empty(shape)
    values, final_values = np.empty(shape), np.zeros(shape)
    rewards, raw_rewards = np.zeros(shape), np.zeros(shape)
    terminated, done, truncated = (np.zeros(shape, dtype=bool) for _ in range(3))
    episode_returns, episode_lengths = [], []
    info_sums, info_counts = dict.fromkeys(info_keys, 0.0), dict.fromkeys(info_keys, 0)
    low, high = network.action_low.numpy(), network.action_high.numpy()
    std = network.log_std.exp()

    for t in range(num_steps):
        raw = np.asarray(carry.obs, dtype=np.float64)
        if update_obs_stats:
            network.obs_rms.update(raw)
        x = network.normalize(raw)
        mean = network.actor_mean(x)
        action = mean + std * torch.randn(mean.shape, generator=generator)
        obs_buf[t], act_buf[t] = x, action
        logp_buf[t] = _gaussian_log_prob(mean, network.log_std, action)
        values[t] = network.value(x).numpy()
        next_obs, reward, term, trunc, infos = envs.step(np.clip(action.numpy(), low, high))

        reward = raw_rewards[t] = np.asarray(reward, dtype=np.float64)
        term = terminated[t] = np.asarray(term, dtype=bool)
        ended = done[t] = term | np.asarray(trunc, dtype=bool)
        carry.episode_return += reward
        carry.episode_length += 1
        episode_returns += carry.episode_return[ended].tolist()
        episode_lengths += carry.episode_length[ended].tolist()
        carry.episode_return[ended] = 0.0
        carry.episode_length[ended] = 0
        if return_rms is not None:
            carry.discounted_return = carry.discounted_return * gamma + reward
            return_rms.update(carry.discounted_return)
            reward = reward / math.sqrt(float(return_rms.var) + 1e-8)
            carry.discounted_return[ended] = 0.0
        rewards[t] = reward
        for key in info_keys:
            if key in infos:
                v = np.asarray(infos[key], dtype=np.float64).reshape(n_envs)
                mask = np.asarray(infos.get("_" + key, True)) & ~np.isnan(v)
                info_sums[key] += float(v[mask].sum())
                info_counts[key] += int(mask.sum())

        # A truncated episode is bootstrapped from the value of its final observation (Pardo et
        # al. 2018), which SAME_STEP passes in infos; normalised with this step's statistics.
        truncated[t] = ended & ~term
        if truncated[t].any():
            if "final_obs" not in infos:
                raise ValueError("the environment truncated without infos['final_obs']")
            rows = np.flatnonzero(truncated[t])
            final = np.stack([np.asarray(infos["final_obs"][i], dtype=np.float64) for i in rows])
            final_values[t, rows] = network.value(network.normalize(final)).numpy()
        carry.obs = np.asarray(next_obs)

    last_values = network.value(network.normalize(carry.obs)).numpy()[None]
    next_values = np.where(truncated, final_values, np.concatenate([values[1:], last_values]))
    return Rollout(
        obs=obs_buf,
        actions=act_buf,
        log_probs=logp_buf,
        values=values,
        next_values=next_values,
        rewards=rewards,
        raw_rewards=raw_rewards,
        terminated=terminated,
        done=done,
        episode_returns=episode_returns,
        episode_lengths=episode_lengths,
        info_means={
            k: info_sums[k] / info_counts[k] if info_counts[k] else math.nan for k in info_keys
        },
    )


# --- Advantages -------------------------------------------------------------------------------
def compute_gae(
    rewards: ArrayLike,
    values: ArrayLike,
    next_values: ArrayLike,
    terminated: ArrayLike,
    done: ArrayLike,
    gamma: float,
    gae_lambda: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Generalised advantage estimates (Schulman et al. 2016), truncations bootstrapped.

    With ``delta_t = r_t + gamma * (1 - terminated_t) * next_values_t - values_t`` the advantage
    is ``A_t = delta_t + gamma * lambda * (1 - done_t) * A_{t+1}`` (``A_T = 0``) and the return
    target ``A_t + values_t``: a truncated step (``done``, not ``terminated``) keeps the value of
    its final state in ``delta`` but stops the recursion; a terminated step drops both.

    Parameters
    ----------
    rewards, values, next_values : array_like, shape (T,) or (T, N)
        Rewards, values of the states, and of the states after each step (for a truncated
        step: of its episode's final state).
    terminated, done : array_like of bool, shape like ``rewards``
        The episode reached a terminal state / ended (terminated or truncated) at this step.
    gamma, gae_lambda : float

    Returns
    -------
    advantages, returns : numpy.ndarray of float64, shape like ``rewards``
    """
    r = np.asarray(rewards, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    nv = np.asarray(next_values, dtype=np.float64)
    not_term = 1.0 - np.asarray(terminated, dtype=np.float64)
    not_done = 1.0 - np.asarray(done, dtype=np.float64)
    if not (r.shape == v.shape == nv.shape == not_term.shape == not_done.shape):
        raise ValueError(
            "rewards, values, next_values, terminated and done must have the same shape, got "
            f"{r.shape}, {v.shape}, {nv.shape}, {not_term.shape}, {not_done.shape}"
        )
    advantages = np.zeros_like(r)
    last = np.zeros_like(r[0])
    for t in reversed(range(r.shape[0])):
        delta = r[t] + gamma * not_term[t] * nv[t] - v[t]
        last = delta + gamma * gae_lambda * not_done[t] * last
        advantages[t] = last
    return advantages, advantages + v


def explained_variance(predicted: ArrayLike, target: ArrayLike) -> float:
    """``1 - Var(target - predicted) / Var(target)``: 1 is perfect, 0 no better than the mean.

    NaN when the target has no variance.
    """
    y = np.asarray(target, dtype=np.float64)
    var_y = np.var(y)
    if var_y == 0:
        return math.nan
    return float(1.0 - np.var(y - np.asarray(predicted, dtype=np.float64)) / var_y)


# --- Update -----------------------------------------------------------------------------------
def ppo_update(
    network: ActorCritic,
    optimizer: torch.optim.Optimizer,
    batch: dict[str, torch.Tensor],
    settings: PPOSettings,
    rng: np.random.Generator,
) -> dict[str, float]:
    """Optimise the clipped PPO objective on one batch for ``settings.update_epochs`` epochs.

    Each epoch shuffles the batch (with ``rng``) into ``batch_size / minibatch_size``
    minibatches, each a gradient step (clipped to ``max_grad_norm``) on ``L_clip + vf_coef *
    L_value - ent_coef * H``: the surrogate ``mean(max(-A rho, -A clip(rho, 1 - eps, 1 + eps)))``
    of the probability ratio ``rho``, ``mean((v - R)^2) / 2`` (or its clipped variant) and the
    entropy. With ``target_kl``, the update stops before the first step whose minibatch KL
    estimate exceeds it.

    Parameters
    ----------
    network, optimizer : ActorCritic, torch.optim.Optimizer
    batch : dict of torch.Tensor
        ``obs`` (B, obs_size) normalised, ``actions`` (B, action_size), ``log_probs``,
        ``advantages``, ``returns`` and ``values`` (B,).
    settings, rng : PPOSettings, numpy.random.Generator

    Returns
    -------
    dict
        ``approx_kl`` (k3 estimate of the updated against the rollout policy, whole batch),
        ``clip_fraction`` (of the ratios outside the clip range), ``policy_loss``,
        ``value_loss``, ``entropy`` (nats) and ``epochs`` (started; fewer on an early stop).
    """
    obs, actions, old_logp = batch["obs"], batch["actions"], batch["log_probs"]
    advantages, returns, old_values = batch["advantages"], batch["returns"], batch["values"]
    n = obs.shape[0]
    n_minibatches = max(1, round(n / settings.minibatch_size))
    eps = settings.clip_coef
    clip_fractions, policy_losses, value_losses = [], [], []
    epochs = 0
    stop = False
    while epochs < settings.update_epochs and not stop:
        epochs += 1
        for idx in np.array_split(rng.permutation(n), n_minibatches):
            i = torch.from_numpy(idx)
            logratio = network.log_prob(obs[i], actions[i]) - old_logp[i]
            ratio = logratio.exp()
            with torch.no_grad():
                approx_kl = float(((ratio - 1.0) - logratio).mean())
                clip_fractions.append(float(((ratio - 1.0).abs() > eps).float().mean()))
            if settings.target_kl is not None and approx_kl > settings.target_kl:
                stop = True
                break
            adv = advantages[i]
            if settings.norm_adv:
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)
            policy_loss = torch.max(-adv * ratio, -adv * ratio.clamp(1.0 - eps, 1.0 + eps)).mean()
            value = network.value(obs[i])
            value_loss = (value - returns[i]) ** 2
            if settings.clip_vloss:
                clipped = old_values[i] + (value - old_values[i]).clamp(-eps, eps)
                value_loss = torch.max(value_loss, (clipped - returns[i]) ** 2)
            value_loss = 0.5 * value_loss.mean()
            loss = (
                policy_loss + settings.vf_coef * value_loss - settings.ent_coef * network.entropy()
            )
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            if settings.max_grad_norm is not None:
                nn.utils.clip_grad_norm_(network.parameters(), settings.max_grad_norm)
            optimizer.step()
            policy_losses.append(policy_loss.item())
            value_losses.append(value_loss.item())
    with torch.no_grad():
        logratio = network.log_prob(obs, actions) - old_logp
        approx_kl = float(((logratio.exp() - 1.0) - logratio).mean())
    return {
        "approx_kl": approx_kl,
        "clip_fraction": float(np.mean(clip_fractions)),
        "policy_loss": float(np.mean(policy_losses)) if policy_losses else math.nan,
        "value_loss": float(np.mean(value_losses)) if value_losses else math.nan,
        "entropy": network.entropy().item(),
        "epochs": epochs,
    }


# --- The PPO loop -----------------------------------------------------------------------------
class PPO:
    """Proximal policy optimisation of an :class:`~rl.policy.ActorCritic` on a batched environment.

    Parameters
    ----------
    envs : gymnasium.vector.VectorEnv
        ``settings.num_envs`` environments in ``SAME_STEP`` autoreset mode, with 1-D Box
        observations and a 1-D Box action space with finite bounds; reset (with
        ``settings.seed``) on the first update. None creates it with :func:`make_envs`.
    settings : PPOSettings, optional
        Hyperparameters (defaults: ``PPOSettings()``).

    Raises
    ------
    ValueError
        If ``envs`` does not fit the settings, or ``settings.init_policy`` is not a policy file
        whose network fits them (:func:`rl.policy.load_weights`).

    Notes
    -----
    Weights, action noise and shuffling draw from their own streams, derived from
    ``settings.seed`` (:class:`numpy.random.SeedSequence`); the global random states are neither
    used nor changed. Collection runs PyTorch on one thread, the update on
    ``settings.torch_threads`` (results can differ in the last bit between thread counts).

    Examples
    --------
    >>> from rl import PPO, PPOSettings
    >>> settings = PPOSettings(env_id="Pendulum-v1", num_envs=2, num_steps=64, total_steps=256,
    ...                        minibatch_size=64, update_epochs=1)
    >>> agent = PPO(None, settings)
    >>> history = agent.learn()
    >>> len(history), history[-1]["steps"]
    (2, 256)
    >>> agent.policy()([1.0, 0.0, 0.0]).shape
    (1,)
    """

    def __init__(self, envs: Any, settings: PPOSettings | None = None) -> None:
        self.settings = s = settings if settings is not None else PPOSettings()
        self.envs = envs if envs is not None else make_envs(s)
        obs_space, act_space = self.envs.single_observation_space, self.envs.single_action_space
        if self.envs.num_envs != s.num_envs:
            raise ValueError(
                f"envs has {self.envs.num_envs} environments but settings.num_envs is {s.num_envs}"
            )
        for name, space in (("observation", obs_space), ("action", act_space)):
            if not (isinstance(space, gym.spaces.Box) and len(space.shape) == 1):
                raise ValueError(f"the {name} space must be a 1-D Box, got {space}")
        if not (np.all(np.isfinite(act_space.low)) and np.all(np.isfinite(act_space.high))):
            raise ValueError(f"the action space must have finite bounds, got {act_space}")
        # Gymnasium's convention: a vector environment that does not say is NEXT_STEP.
        mode = AutoresetMode(getattr(self.envs, "metadata", {}).get("autoreset_mode", "NextStep"))
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                f"envs uses autoreset_mode {mode.name}; PPO needs SAME_STEP (infos['final_obs']), "
                "e.g. gymnasium.make_vec(..., vector_kwargs={'autoreset_mode': 'SameStep'})"
            )

        init_seed, sample_seed, shuffle_seed = np.random.SeedSequence(s.seed).generate_state(3)
        with torch_threads(1):
            self.network = ActorCritic(
                obs_space.shape[0],
                act_space.shape[0],
                act_space.low,
                act_space.high,
                hidden_units=s.hidden_units,
                init_action_std=s.init_action_std,
                normalize_obs=s.normalize_obs,
                obs_clip=s.obs_clip,
                generator=torch.Generator().manual_seed(int(init_seed)),
            )
        if s.init_policy is not None:
            load_weights(self.network, s.init_policy)
        # eps=1e-5 rather than Adam's 1e-8 (Huang et al. 2022, detail 3).
        self.optimizer = torch.optim.Adam(self.network.parameters(), lr=s.learning_rate, eps=1e-5)
        self.generator = torch.Generator().manual_seed(int(sample_seed))
        self.rng = np.random.default_rng(int(shuffle_seed))
        self.return_rms = RunningMeanStd(())
        self.update_index = 0
        self.global_step = 0
        self.carry: _Carry | None = None  # None until the first update resets the envs

    @property
    def num_updates(self) -> int:
        """Updates in the whole run."""
        return self.settings.num_updates

    @property
    def done(self) -> bool:
        """Whether all updates of the run are done."""
        return self.update_index >= self.num_updates

    def iterate(self) -> dict[str, float]:
        """Collect one rollout and update on it; returns the update's diagnostics.

        They are ``update`` (1-based), ``steps`` (so far), ``return_mean`` and ``length_mean`` (of
        the episodes that ended; NaN if none), ``episodes``, ``reward_mean`` (raw, per step),
        those of :func:`ppo_update`, ``explained_variance`` (of the values for the returns),
        ``action_std`` (mean), ``learning_rate``, ``info_<key>`` and ``steps_per_s``.
        """
        if self.done:
            raise RuntimeError(f"the run is complete ({self.num_updates} updates)")
        s = self.settings
        tic = time.perf_counter()
        if self.carry is None:
            obs, _ = self.envs.reset(seed=s.seed)
            n = s.num_envs
            self.carry = _Carry(np.asarray(obs), np.zeros(n), np.zeros(n, np.int64), np.zeros(n))
        lr = s.learning_rate * (1.0 - self.update_index / self.num_updates if s.anneal_lr else 1.0)
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        with torch_threads(1):
            ro = collect_rollout(
                self.envs,
                self.network,
                self.carry,
                s.num_steps,
                self.generator,
                gamma=s.gamma,
                update_obs_stats=s.normalize_obs,
                return_rms=self.return_rms if s.normalize_reward else None,
                info_keys=s.info_keys,
            )
        advantages, returns = compute_gae(
            ro.rewards, ro.values, ro.next_values, ro.terminated, ro.done, s.gamma, s.gae_lambda
        )
        batch = {
            "obs": ro.obs.reshape(s.batch_size, -1),
            "actions": ro.actions.reshape(s.batch_size, -1),
            "log_probs": ro.log_probs.reshape(-1),
            "advantages": torch.from_numpy(advantages.reshape(-1)).float(),
            "returns": torch.from_numpy(returns.reshape(-1)).float(),
            "values": torch.from_numpy(ro.values.reshape(-1)).float(),
        }
        with torch_threads(s.torch_threads):
            stats = ppo_update(self.network, self.optimizer, batch, s, self.rng)
        self.update_index += 1
        self.global_step += s.batch_size
        return {
            "update": self.update_index,
            "steps": self.global_step,
            "return_mean": float(np.mean(ro.episode_returns)) if ro.episode_returns else math.nan,
            "length_mean": float(np.mean(ro.episode_lengths)) if ro.episode_lengths else math.nan,
            "episodes": len(ro.episode_returns),
            "reward_mean": float(ro.raw_rewards.reshape(-1).sum() / s.batch_size),
            "approx_kl": stats["approx_kl"],
            "clip_fraction": stats["clip_fraction"],
            "explained_variance": explained_variance(ro.values.reshape(-1), returns.reshape(-1)),
            "entropy": stats["entropy"],
            "policy_loss": stats["policy_loss"],
            "value_loss": stats["value_loss"],
            "action_std": self.network.log_std.exp().mean().item(),
            "learning_rate": lr,
            "epochs": stats["epochs"],
            **{f"info_{k}": v for k, v in ro.info_means.items()},
            "steps_per_s": s.batch_size / (time.perf_counter() - tic),
        }

    def learn(self, callback: Any = None) -> list[dict[str, float]]:
        """Run the remaining updates; a ``callback(self, metrics)`` returning True stops early.

        Returns the metrics of each update run by this call (see :meth:`iterate`).
        """
        history = []
        while not self.done:
            history.append(self.iterate())
            if callback is not None and callback(self, history[-1]):
                break
        return history

    def policy(self) -> Policy:
        """A deterministic :class:`Policy` with a copy of the current network."""
        return Policy(copy.deepcopy(self.network))
