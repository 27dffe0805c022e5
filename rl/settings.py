"""The settings of a PPO training run (:class:`PPOSettings`) and its named presets.

Plain data, no torch: the command line, the sweep and the run folders read and check settings
without loading the learner (:mod:`rl.ppo`, which re-exports both names).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import typing
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["PRESETS", "PPOSettings"]


@dataclass(frozen=True)
class PPOSettings:
    """Everything that defines a PPO training run; each field's docstring is its ``--help`` text.

    The defaults learn the pointing task within minutes on two CPU cores (:ref:`ppo-defaults`);
    ``PPOSettings.preset("thesis")`` are the thesis's (:data:`PRESETS`). Invalid values raise
    :class:`ValueError` naming the field.
    """

    env_id: str = "rl/MidAirPointing-v0"
    """Gymnasium id of the environment; 'module:Id' imports the module first."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments of the environment (JSON on the command line), e.g. {"tau_f": 0.1}."""
    num_envs: int = 128
    """Number of environments stepped together (the batch of the vector environment)."""
    seed: int = 0
    """Seed of all randomness: environments (seed, seed+1, ...), weights, actions, shuffling."""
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
    """Clip the value loss around the rollout's values (with clip_coef), as ML-Agents does."""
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
    """Warm start from a policy.pt: its actor, critic, observation normalisation and action std
    (the optimiser, return normalisation, schedules and random streams start fresh)."""
    hidden_units: int = 128
    """Units in each of the two hidden SiLU layers of the policy and of the value network."""
    normalize_obs: bool = True
    """Normalise observations by their running mean and standard deviation."""
    obs_clip: float = 10.0
    """Clip normalised observations to [-obs_clip, obs_clip]."""
    normalize_reward: bool = True
    """Divide rewards by the running standard deviation of the discounted return."""
    info_keys: tuple[str, ...] = ("distance", "hit")
    """Numeric entries of the step infos whose means over each rollout are logged (if present)."""
    torch_threads: int = 1
    """PyTorch threads for the update (rollouts use one); more help only on an idle machine."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "env_kwargs", dict(self.env_kwargs))
        object.__setattr__(self, "info_keys", tuple(self.info_keys))
        if isinstance(self.init_policy, os.PathLike):
            object.__setattr__(self, "init_policy", os.fspath(self.init_policy))
        for name, hint in typing.get_type_hints(type(self)).items():
            if hint in _TYPES:
                value, (ok, allowed, convert) = getattr(self, name), _TYPES[hint]
                _check(ok(value), name, allowed, value)
                if value is not None:  # as the type, e.g. a NumPy integer as an int
                    object.__setattr__(self, name, convert(value))
        for names, ok, allowed in _RULES:
            for name in names.split():
                _check(ok(getattr(self, name)), name, allowed, getattr(self, name))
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
        """The settings :data:`PRESETS` names, with ``overrides``; ValueError for a bad name."""
        if name not in PRESETS:
            raise ValueError(f"preset must be one of {', '.join(PRESETS)}, got {name!r}")
        return cls(**{**PRESETS[name], **overrides})

    def to_dict(self) -> dict[str, Any]:
        """The settings as a JSON-serialisable dictionary (``PPOSettings(**d)`` restores them)."""
        return dataclasses.asdict(self) | {"info_keys": list(self.info_keys)}


def _check(ok: bool, name: str, allowed: str, value: Any) -> None:
    if not ok:
        raise ValueError(f"{name} must be {allowed}, got {value!r}")


def _number(v: Any) -> bool:
    return isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)


def _json_object(v: dict[str, Any]) -> bool:
    try:
        json.dumps(v)
    except (TypeError, ValueError):
        return False
    return all(isinstance(k, str) for k in v)


#: Type hint -> (test, what is allowed, conversion) of the fields with that hint.
_TYPES: dict[Any, tuple[Any, str, type]] = {
    bool: (lambda v: isinstance(v, bool), "true or false", bool),
    int: (lambda v: _number(v) and not isinstance(v, float | np.floating), "an integer", int),
    float: (_number, "a number", float),
    float | None: (lambda v: v is None or _number(v), "a number or none", float),
    str: (lambda v: isinstance(v, str), "a string", str),
    str | None: (lambda v: v is None or isinstance(v, str), "a path or none", str),
}
#: (fields, test, what is allowed): the values the fields accept, after their type check.
_RULES = [
    ("num_envs num_steps update_epochs hidden_units torch_threads", lambda v: v > 0, "at least 1"),
    ("seed", lambda v: v >= 0, "a non-negative integer"),
    ("learning_rate clip_coef init_action_std", lambda v: 0 < v < math.inf, "positive"),
    ("gamma", lambda v: 0 < v <= 1, "in (0, 1]"),
    ("gae_lambda", lambda v: 0 <= v <= 1, "in [0, 1]"),
    ("vf_coef ent_coef", lambda v: 0 <= v < math.inf, "non-negative"),
    ("max_grad_norm target_kl", lambda v: v is None or 0 < v < math.inf, "positive or none"),
    ("obs_clip", lambda v: 0 < v <= math.inf, "positive"),
    ("info_keys", lambda v: all(isinstance(k, str) for k in v), "a list of strings"),
    ("env_kwargs", _json_object, "JSON-serialisable, with string keys"),
]

PRESETS: dict[str, dict[str, Any]] = {
    "default": {},
    # The thesis (§4.5): ML-Agents 0.8's PPO defaults (trainer_config.yaml: learning rate 3e-4 with
    # linear decay, beta 5e-3, epsilon 0.2, lambda 0.95, two layers of 128 units, clipped value
    # loss weighted 0.5, no gradient clipping, initial log-std 0) with batch 2024, buffer 20240,
    # gamma 0.995, 3 epochs, 1e6 steps and normalised observations (ML-Agents clips them to +-5).
    # ML-Agents' buffer is our num_envs * num_steps; its batch our minibatch_size.
    "thesis": {
        # The thesis's simulated user too; an --env-kwargs given with the preset replaces it.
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
