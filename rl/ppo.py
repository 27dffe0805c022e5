"""Proximal policy optimisation (PPO) [1]_ for continuous actions, small enough to read in one go.

The module reads top to bottom like CleanRL's ``ppo_continuous_action.py``: settings,
environments, rollout, advantages (an explicit reverse loop of generalised advantage estimation
[2]_), update (shuffled minibatches, clipped surrogate, optionally clipped value loss, entropy
bonus, gradient clipping, early stop on KL) and the training loop. The networks and the
deployable policy are in :mod:`rl.policy`; run folders, checkpoint files and the command line in
:mod:`rl.train`. The implementation details follow [3]_. Where CleanRL is wrong or awkward this
does better:

- **Time-limit truncation is not termination** [4]_. When an episode is cut by its time limit the
  value of its final observation is bootstrapped into the advantage; only a true termination
  stops it.
- **Observation-normalisation statistics are part of the network** (buffers of
  :class:`rl.policy.ActorCritic`), so they are saved with the weights and :func:`rl.load_policy`
  applies them.
- **Every stage is a function a test can call** (:func:`collect_rollout`, :func:`compute_gae`,
  :func:`ppo_update`), and a :class:`PPO`'s attributes are all of its state, so that
  :func:`rl.train.state_dict` can save it, environments included, as tensors and plain values
  (:mod:`rl.snapshot`) from which a resumed run continues bit for bit.

The batched environment is a :class:`gymnasium.vector.VectorEnv` (or anything with its
interface) in ``SAME_STEP`` autoreset mode: the final observation of an episode arrives in
``infos["final_obs"]`` and the returned observation is already the next episode's first.

References
----------
.. [1] J. Schulman, F. Wolski, P. Dhariwal, A. Radford, O. Klimov, "Proximal policy optimization
   algorithms", arXiv:1707.06347, 2017.
.. [2] J. Schulman, P. Moritz, S. Levine, M. Jordan, P. Abbeel, "High-dimensional continuous control
   using generalized advantage estimation", ICLR 2016, arXiv:1506.02438.
.. [3] S. Huang, R. F. J. Dossa, A. Raffin, A. Kanervisto, W. Wang, "The 37 implementation details
   of proximal policy optimization", ICLR blog track, 2022.
.. [4] F. Pardo, A. Tavakoli, V. Levdik, P. Kormushev, "Time limits in reinforcement learning",
   ICML 2018, arXiv:1712.00378.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
import time
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector import AutoresetMode
from numpy.typing import ArrayLike
from torch import nn

from rl.policy import ActorCritic, Policy, RunningMeanStd, _gaussian_log_prob, load_weights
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


# ----------------------------------------------------------------------------------------------
# Settings
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PPOSettings:
    """Everything that defines a PPO training run; each field's docstring is its ``--help`` text.

    ``PPOSettings()`` are the defaults chosen for learning the pointing task within minutes on two
    CPU cores (:ref:`ppo-defaults` says how, and why they differ from the thesis's);
    ``PPOSettings.preset("thesis")`` are the thesis's settings (see :data:`PRESETS`). Invalid
    values raise :class:`ValueError` naming the field.
    """

    env_id: str = "rl/MidAirPointing-v0"
    """Gymnasium id of the environment; 'module:Id' imports the module first."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments of the environment (JSON on the command line), e.g. {"tau_f": 0.1}."""
    num_envs: int = 128
    """Number of environments stepped together (the batch of the vector environment)."""
    seed: int = 0
    """Seed of everything random: environments (seed, seed+1, ...), network initialisation,
    action sampling and minibatch shuffling."""
    total_steps: int = 10_000_000
    """Environment steps (transitions, all environments together) to train for."""
    num_steps: int = 64
    """Steps per environment in each rollout; an update uses num_envs * num_steps transitions."""
    learning_rate: float = 5e-4
    """Adam learning rate (at the start, when anneal_lr)."""
    anneal_lr: bool = True
    """Decay the learning rate linearly to zero over the run."""
    gamma: float = 0.95
    """Discount factor per environment step."""
    gae_lambda: float = 0.95
    """Lambda of generalised advantage estimation (0: one-step TD, 1: Monte Carlo)."""
    minibatch_size: int = 2048
    """Transitions per gradient step; must divide num_envs * num_steps."""
    update_epochs: int = 4
    """Passes over each rollout per update."""
    norm_adv: bool = True
    """Normalise advantages to zero mean and unit standard deviation in each minibatch."""
    clip_coef: float = 0.2
    """Clipping range epsilon of the probability ratio in the surrogate objective."""
    clip_vloss: bool = False
    """Clip the value loss around the rollout's values (with clip_coef), as in the PPO paper's
    code and ML-Agents."""
    vf_coef: float = 0.5
    """Weight of the value loss in the total loss."""
    ent_coef: float = 1e-3
    """Weight of the entropy bonus in the total loss."""
    max_grad_norm: float | None = 0.5
    """Clip the global gradient norm to this value; none disables clipping."""
    target_kl: float | None = None
    """Stop the update early once a minibatch's approximate KL exceeds this; none disables."""
    init_action_std: float = 0.05
    """Initial standard deviation of the Gaussian policy, in action units."""
    init_policy: str | None = None
    """Warm start: a policy.pt (of rl.train or Policy.save) whose actor, critic and observation
    normalisation the run starts from (its action std replaces init_action_std); the optimiser,
    return normalisation, schedules and random streams start fresh."""
    hidden_units: int = 128
    """Units in each of the two hidden SiLU layers of the policy and of the value network."""
    normalize_obs: bool = True
    """Normalise observations by their running mean and standard deviation."""
    obs_clip: float = 10.0
    """Clip normalised observations to [-obs_clip, obs_clip]."""
    normalize_reward: bool = True
    """Divide rewards by the running standard deviation of the discounted return (the policy is
    unchanged; the value network then learns returns of order one)."""
    info_keys: tuple[str, ...] = ("distance", "hit")
    """Numeric entries of the step infos whose means over each rollout are logged (if present)."""
    torch_threads: int = 1
    """PyTorch threads for the update (torch.set_num_threads; rollouts always use one, the fastest
    for a few observations). On an idle 2-core machine 2 makes the update about 1.4x faster, but
    when another process holds a core it makes it several times slower."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "env_kwargs", dict(self.env_kwargs))
        object.__setattr__(self, "info_keys", tuple(self.info_keys))
        if isinstance(self.init_policy, os.PathLike):
            object.__setattr__(self, "init_policy", os.fspath(self.init_policy))
        for name, hint in typing.get_type_hints(type(self)).items():
            value = getattr(self, name)
            if hint in _KINDS:
                ok, allowed, convert = _KINDS[hint]
                _check(ok(value), name, allowed, value)
                if value is not None:  # as the type, e.g. a NumPy integer as an int
                    value = convert(value)
                    object.__setattr__(self, name, value)
            if name in _RULES:
                _check(_RULES[name][0](value), name, _RULES[name][1], value)
        n, mb, batch = self.batch_size, self.minibatch_size, "num_envs * num_steps"
        _check(self.total_steps >= n, "total_steps", f"at least {batch} = {n}", self.total_steps)
        _check(1 <= mb <= n and n % mb == 0, "minibatch_size", f"a divisor of {batch} = {n}", mb)
        # Normalised advantages need a standard deviation, so two samples.
        _check(mb >= 2 or not self.norm_adv, "minibatch_size", "at least 2 when norm_adv", mb)

    @property
    def batch_size(self) -> int:
        """Transitions per update, ``num_envs * num_steps``."""
        return self.num_envs * self.num_steps

    @property
    def num_updates(self) -> int:
        """Updates in the run, ``total_steps // batch_size`` (the remainder is not collected)."""
        return self.total_steps // self.batch_size

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> PPOSettings:
        """The named settings of :data:`PRESETS`, with ``overrides`` replacing some fields.

        Raises
        ------
        ValueError
            If ``name`` is not a preset or an override is invalid.
        """
        if name not in PRESETS:
            raise ValueError(f"preset must be one of {', '.join(PRESETS)}, got {name!r}")
        return cls(**{**PRESETS[name], **overrides})

    def to_dict(self) -> dict[str, Any]:
        """The settings as a JSON-serialisable dictionary (``PPOSettings(**d)`` restores them)."""
        return dataclasses.asdict(self) | {"info_keys": list(self.info_keys)}


def _check(ok: bool, name: str, allowed: str, value: Any) -> None:
    if not ok:
        raise ValueError(f"{name} must be {allowed}, got {value!r}")


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)


def _is_json_object(value: dict[str, Any]) -> bool:
    try:
        json.dumps(value)
    except (TypeError, ValueError):
        return False
    return all(isinstance(k, str) for k in value)


def _positive(value: float | None) -> bool:
    return value is not None and 0 < value < math.inf


#: Type hint -> (test, what is allowed, conversion): the type checks of the fields.
_KINDS: dict[Any, tuple[Callable[[Any], bool], str, Callable[[Any], Any]]] = {
    bool: (lambda v: isinstance(v, bool), "true or false", bool),
    int: (lambda v: _is_number(v) and not isinstance(v, float | np.floating), "an integer", int),
    float: (_is_number, "a number", float),
    float | None: (lambda v: v is None or _is_number(v), "a number or none", float),
    str: (lambda v: isinstance(v, str), "a string", str),
    str | None: (lambda v: v is None or isinstance(v, str), "a path or none", str),
}

#: Field -> (test, what is allowed): the values a field accepts (after its type check).
_RULES: dict[str, tuple[Callable[[Any], bool], str]] = {
    "num_envs": (lambda v: v >= 1, "at least 1"),
    "seed": (lambda v: v >= 0, "a non-negative integer"),
    "num_steps": (lambda v: v >= 1, "at least 1"),
    "learning_rate": (_positive, "positive"),
    "gamma": (lambda v: 0 < v <= 1, "in (0, 1]"),
    "gae_lambda": (lambda v: 0 <= v <= 1, "in [0, 1]"),
    "update_epochs": (lambda v: v >= 1, "at least 1"),
    "clip_coef": (_positive, "positive"),
    "vf_coef": (lambda v: 0 <= v < math.inf, "non-negative"),
    "ent_coef": (lambda v: 0 <= v < math.inf, "non-negative"),
    "max_grad_norm": (lambda v: v is None or _positive(v), "positive or none"),
    "target_kl": (lambda v: v is None or _positive(v), "positive or none"),
    "init_action_std": (_positive, "positive"),
    "hidden_units": (lambda v: v >= 1, "at least 1"),
    "obs_clip": (lambda v: 0 < v <= math.inf, "positive"),
    "torch_threads": (lambda v: v >= 1, "at least 1"),
    "info_keys": (lambda v: all(isinstance(k, str) for k in v), "a list of strings"),
    "env_kwargs": (_is_json_object, "JSON-serialisable, with string keys"),
}


PRESETS: dict[str, dict[str, Any]] = {
    "default": {},
    # The thesis (§4.5): ML-Agents 0.8's PPO defaults (trainer_config.yaml: learning rate 3e-4 with
    # linear decay, beta 5e-3, epsilon 0.2, lambda 0.95, two layers of 128 units, clipped value
    # loss weighted 0.5, no gradient clipping, initial log-std 0) with batch 2024, buffer 20240,
    # gamma 0.995, 3 epochs, 1e6 steps and normalised observations (ML-Agents clips them to +-5).
    # ML-Agents' buffer is our num_envs * num_steps; its batch our minibatch_size.
    "thesis": {
        # The thesis's task too: its simulated user (rl.PointingEnv's model="thesis"). An
        # --env-kwargs given with the preset replaces this whole dictionary.
        "env_kwargs": {"model": "thesis"},
        "num_envs": 16,
        "num_steps": 1265,
        "total_steps": 1_000_000,
        "learning_rate": 3e-4,
        "anneal_lr": True,
        "gamma": 0.995,
        "gae_lambda": 0.95,
        "minibatch_size": 2024,
        "update_epochs": 3,
        "clip_coef": 0.2,
        "clip_vloss": True,
        "vf_coef": 0.5,
        "ent_coef": 5e-3,
        "max_grad_norm": None,
        "init_action_std": 1.0,
        "normalize_obs": True,
        "obs_clip": 5.0,
        "normalize_reward": False,
    },
}
"""Named settings: ``"default"`` (the defaults of :class:`PPOSettings`) and ``"thesis"``."""


# ----------------------------------------------------------------------------------------------
# Environments
# ----------------------------------------------------------------------------------------------
def make_envs(settings: PPOSettings) -> gym.vector.VectorEnv:
    """Create the batched environment of ``settings``.

    The id's registered vector entry point, called with ``num_envs`` and ``env_kwargs`` (for the
    pointing task :class:`rl.PointingVectorEnv`, every arm stepped in one batch); for an id
    without one, :class:`gymnasium.vector.SyncVectorEnv` in ``SAME_STEP`` autoreset mode.

    Raises
    ------
    gymnasium.error.Error
        If the id is unknown.
    """
    import rl  # noqa: F401  (registers the pointing environment)

    spec = gym.spec(settings.env_id)
    if spec.vector_entry_point is not None:
        mode, vector_kwargs = "vector_entry_point", None
    else:
        mode, vector_kwargs = "sync", {"autoreset_mode": AutoresetMode.SAME_STEP}
    return gym.make_vec(
        spec, settings.num_envs, mode, vector_kwargs=vector_kwargs, **settings.env_kwargs
    )


def _check_envs(envs: Any, num_envs: int) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    obs_space, act_space = envs.single_observation_space, envs.single_action_space
    if envs.num_envs != num_envs:
        raise ValueError(
            f"envs has {envs.num_envs} environments but settings.num_envs is {num_envs}"
        )
    if not (isinstance(obs_space, gym.spaces.Box) and len(obs_space.shape) == 1):
        raise ValueError(f"the observation space must be a 1-D Box, got {obs_space}")
    if not (isinstance(act_space, gym.spaces.Box) and len(act_space.shape) == 1):
        raise ValueError(f"the action space must be a 1-D Box, got {act_space}")
    if not (np.all(np.isfinite(act_space.low)) and np.all(np.isfinite(act_space.high))):
        raise ValueError(f"the action space must have finite bounds, got {act_space}")
    # Gymnasium's convention: a vector environment that does not say is NEXT_STEP.
    mode = AutoresetMode(getattr(envs, "metadata", {}).get("autoreset_mode", "NextStep"))
    if mode != AutoresetMode.SAME_STEP:
        raise ValueError(
            f"envs uses autoreset_mode {mode.name}; PPO needs SAME_STEP (the final observation "
            "in infos['final_obs']), e.g. gymnasium.make_vec(..., vector_kwargs="
            '{"autoreset_mode": "SameStep"})'
        )
    return obs_space, act_space


# ----------------------------------------------------------------------------------------------
# Rollout
# ----------------------------------------------------------------------------------------------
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
    log-probabilities are of); ``rewards`` the rewards used for learning (divided by the return
    scale when rewards are normalised) and ``raw_rewards`` those of the environment.
    ``next_values[t]`` is the value of the state after step ``t``: of the final observation
    where an episode ended (used only if it was truncated), else of the next step's observation.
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

    Actions are sampled unclipped from the Gaussian (the buffer keeps them, so log-probabilities
    stay right) and clipped to the action space only when sent to the environment. The
    observation statistics are updated with each observation before it is normalised (if
    ``update_obs_stats``); with ``return_rms`` rewards are divided by the running standard
    deviation of the discounted return (discount ``gamma``). ``carry`` (the last observations
    of the already reset ``envs`` and the episode accumulators) is updated in place; ``generator``
    draws the action noise; ``info_keys`` are numeric step-info entries to average (NaN ignored).
    """
    n_envs, obs_size = carry.obs.shape
    shape = (num_steps, n_envs)
    obs_buf = torch.empty((*shape, obs_size))
    act_buf = torch.empty((*shape, network.config["action_size"]))
    logp_buf = torch.empty(shape)
    values, final_values = np.empty(shape), np.zeros(shape)
    rewards, raw_rewards = np.zeros(shape), np.zeros(shape)
    terminated, done, bootstrap = (np.zeros(shape, dtype=bool) for _ in range(3))
    episode_returns: list[float] = []
    episode_lengths: list[int] = []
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

        # Truncated episodes are bootstrapped from the value of their final observation (Pardo
        # et al. 2018, in the module's references), which SAME_STEP passes in infos.
        cut = ended & ~term
        if cut.any():
            if "final_obs" not in infos:
                raise ValueError("the environment truncated without infos['final_obs']")
            rows = np.flatnonzero(cut)
            final = np.stack([np.asarray(infos["final_obs"][i], dtype=np.float64) for i in rows])
            final_values[t, rows] = network.value(network.normalize(final)).numpy()
            bootstrap[t, rows] = True
        carry.obs = np.asarray(next_obs)

    next_values = np.empty_like(values)
    next_values[:-1] = values[1:]
    next_values[-1] = network.value(network.normalize(carry.obs)).numpy()
    next_values[bootstrap] = final_values[bootstrap]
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


# ----------------------------------------------------------------------------------------------
# Advantages
# ----------------------------------------------------------------------------------------------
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
    target ``A_t + values_t``. A truncated step (``done`` but not ``terminated``) keeps the value of
    its final state in ``delta`` but stops the recursion; a terminated step drops both.

    Parameters
    ----------
    rewards, values, next_values : array_like, shape (T,) or (T, N)
        Rewards, values of the states, and values of the states after each step (for a step that
        ended an episode: of that episode's final state).
    terminated, done : array_like of bool, shape like ``rewards``
        The episode reached a terminal state (its future value is zero) / ended by termination
        or truncation at this step.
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


# ----------------------------------------------------------------------------------------------
# Update
# ----------------------------------------------------------------------------------------------
def ppo_update(
    network: ActorCritic,
    optimizer: torch.optim.Optimizer,
    batch: dict[str, torch.Tensor],
    settings: PPOSettings,
    rng: np.random.Generator,
) -> dict[str, float]:
    """Optimise the clipped PPO objective on one batch for ``settings.update_epochs`` epochs.

    Each epoch shuffles the batch (with ``rng``) into ``batch_size / minibatch_size``
    minibatches. The loss of a minibatch is ``L_clip + vf_coef * L_value - ent_coef * H``, with
    the surrogate ``L_clip = mean(max(-A * rho, -A * clip(rho, 1 - eps, 1 + eps)))``, ``rho`` the
    probability ratio, ``L_value = mean((v - R)^2) / 2`` (or its clipped variant) and ``H`` the
    entropy; gradients are clipped to ``max_grad_norm``. With ``target_kl``, the update stops
    before the first gradient step whose minibatch KL estimate exceeds it.

    Parameters
    ----------
    network, optimizer : ActorCritic, torch.optim.Optimizer
        The network and an optimiser over its parameters.
    batch : dict of torch.Tensor
        ``obs`` (B, obs_size) normalised, ``actions`` (B, action_size), ``log_probs``,
        ``advantages``, ``returns`` and ``values`` (B,).
    settings, rng : PPOSettings, numpy.random.Generator
        The hyperparameters and the source of the shuffling.

    Returns
    -------
    dict
        ``approx_kl`` (KL estimate of the updated against the rollout policy over the whole
        batch, Schulman's k3 estimator), ``clip_fraction`` (of ratios outside the clip range,
        over all minibatches), ``policy_loss``, ``value_loss``, ``entropy`` (of the updated
        policy, nats) and ``epochs`` (epochs started, fewer on an early stop).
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


# ----------------------------------------------------------------------------------------------
# The PPO loop
# ----------------------------------------------------------------------------------------------
class PPO:
    """Proximal policy optimisation of an :class:`~rl.policy.ActorCritic` on a batched environment.

    Parameters
    ----------
    envs : gymnasium.vector.VectorEnv
        Batched environment with ``settings.num_envs`` environments in ``SAME_STEP`` autoreset
        mode, 1-D Box observations and a 1-D Box action space with finite bounds; it is reset
        (with ``settings.seed``) on the first update. None creates it with :func:`make_envs`.
    settings : PPOSettings, optional
        Hyperparameters (defaults: ``PPOSettings()``).

    Raises
    ------
    ValueError
        If ``envs`` does not fit the settings, or ``settings.init_policy`` is not a policy file
        whose network fits them (:func:`rl.policy.load_weights`).

    Notes
    -----
    Collection runs PyTorch on one thread and optimisation on ``settings.torch_threads``; the
    caller's thread count is restored after each (it is process-wide, and results can differ in
    the last bit between thread counts).
    Independent random streams for the initial weights, the action noise and the minibatch
    shuffling are derived from ``settings.seed`` with :class:`numpy.random.SeedSequence`; the
    global random states of NumPy and PyTorch are neither used nor changed.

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
        obs_space, act_space = _check_envs(self.envs, s.num_envs)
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

        Returns
        -------
        dict
            ``update`` (1-based), ``steps`` (environment steps so far), ``return_mean`` and
            ``length_mean`` (of the episodes that ended in this rollout; NaN if none),
            ``episodes``, ``reward_mean`` (raw reward per step), ``approx_kl``,
            ``clip_fraction``, ``explained_variance`` (of the rollout's values for the return
            targets), ``entropy``, ``policy_loss``, ``value_loss``, ``action_std`` (mean),
            ``learning_rate``, ``epochs``, ``info_<key>`` for each of ``settings.info_keys``
            found, and ``steps_per_s``.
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
            rollout = collect_rollout(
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
            rollout.rewards,
            rollout.values,
            rollout.next_values,
            rollout.terminated,
            rollout.done,
            s.gamma,
            s.gae_lambda,
        )
        batch = {
            "obs": rollout.obs.reshape(s.batch_size, -1),
            "actions": rollout.actions.reshape(s.batch_size, -1),
            "log_probs": rollout.log_probs.reshape(-1),
            "advantages": torch.from_numpy(advantages.reshape(-1)).float(),
            "returns": torch.from_numpy(returns.reshape(-1)).float(),
            "values": torch.from_numpy(rollout.values.reshape(-1)).float(),
        }
        with torch_threads(s.torch_threads):
            stats = ppo_update(self.network, self.optimizer, batch, s, self.rng)
        self.update_index += 1
        self.global_step += s.batch_size
        return {
            "update": self.update_index,
            "steps": self.global_step,
            "return_mean": _mean(rollout.episode_returns),
            "length_mean": _mean(rollout.episode_lengths),
            "episodes": len(rollout.episode_returns),
            "reward_mean": float(rollout.raw_rewards.reshape(-1).sum() / s.batch_size),
            "approx_kl": stats["approx_kl"],
            "clip_fraction": stats["clip_fraction"],
            "explained_variance": explained_variance(
                rollout.values.reshape(-1), returns.reshape(-1)
            ),
            "entropy": stats["entropy"],
            "policy_loss": stats["policy_loss"],
            "value_loss": stats["value_loss"],
            "action_std": self.network.log_std.exp().mean().item(),
            "learning_rate": lr,
            "epochs": stats["epochs"],
            **{f"info_{k}": v for k, v in rollout.info_means.items()},
            "steps_per_s": s.batch_size / (time.perf_counter() - tic),
        }

    def learn(self, callback: Any = None) -> list[dict[str, float]]:
        """Run the remaining updates; a ``callback(self, metrics)`` returning True stops early.

        Returns
        -------
        list of dict
            The metrics of each update run by this call (see :meth:`iterate`).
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


def _mean(values: list[float] | list[int]) -> float:
    return float(np.mean(values)) if len(values) else math.nan
