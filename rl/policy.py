"""The networks of :mod:`rl.ppo` and the deployable policy: what a trained agent is made of.

:class:`ActorCritic` holds the Gaussian policy, the value network and the observation
normaliser (its statistics are buffers, so they are saved with the weights); :class:`Policy`
wraps it as ``policy(observation) -> mean action``; :func:`load_policy` reads one back from a
policy file, a training checkpoint or a run folder of ``python -m rl.train``, as data only
(``torch.load(..., weights_only=True)``: a file from elsewhere cannot run code when loaded).
"""

from __future__ import annotations

import io
import math
import os
import pickle
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import ArrayLike
from torch import nn

from threecc.files import write_bytes

__all__ = [
    "ActorCritic",
    "Policy",
    "RunningMeanStd",
    "load_policy",
    "load_torch_data",
    "load_weights",
    "save_torch",
]

POLICY_FORMAT = "rl.ppo.policy/1"
CHECKPOINT_FORMAT = "rl.ppo.checkpoint/1"


# ----------------------------------------------------------------------------------------------
# Network
# ----------------------------------------------------------------------------------------------
class RunningMeanStd(nn.Module):
    """Running mean and (population) variance of a stream of samples, in float64.

    Batches are merged exactly with the parallel formula of Chan, Golub and LeVeque (1979), so
    after any sequence of :meth:`update` calls ``mean`` and ``var`` equal ``np.mean`` and
    ``np.var`` of all samples seen. The statistics are buffers: they travel with ``state_dict``.

    Parameters
    ----------
    shape : tuple of int
        Shape of one sample.
    """

    mean: torch.Tensor
    var: torch.Tensor
    count: torch.Tensor

    def __init__(self, shape: tuple[int, ...]) -> None:
        super().__init__()
        self.register_buffer("mean", torch.zeros(shape, dtype=torch.float64))
        self.register_buffer("var", torch.ones(shape, dtype=torch.float64))
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))

    def update(self, batch: ArrayLike) -> None:
        """Merge a batch of samples, shape ``(B, *shape)``; an empty batch changes nothing."""
        x = np.asarray(batch, dtype=np.float64)
        n = x.shape[0]
        if n == 0:
            return
        # NumPy on views of the buffers: a few microseconds, where torch's per-operation overhead
        # would dominate the rollout (this runs at every environment step).
        mean, var, count = self.mean.numpy(), self.var.numpy(), self.count.numpy()
        batch_mean = x.mean(0)
        deviation = x - batch_mean
        batch_var = (deviation * deviation).mean(0)  # two-pass; np.var costs twice as much
        total = count + n
        delta = batch_mean - mean
        m2 = var * count + batch_var * n + delta**2 * (count * n / total)
        mean += delta * (n / total)
        var[...] = m2 / total
        count[...] = total


def _linear(n_in: int, n_out: int, gain: float, generator: torch.Generator) -> nn.Linear:
    # nn.Linear's own initialisation would draw from the global RNG; keep the user's stream intact.
    with torch.random.fork_rng(devices=[]):
        layer = nn.Linear(n_in, n_out)
    nn.init.orthogonal_(layer.weight, gain, generator=generator)
    nn.init.zeros_(layer.bias)
    return layer


def _mlp(n_in: int, hidden: int, n_out: int, out_gain: float, g: torch.Generator) -> nn.Sequential:
    # Orthogonal initialisation with gain sqrt(2) on hidden layers (Huang et al. 2022, detail 2).
    return nn.Sequential(
        _linear(n_in, hidden, math.sqrt(2.0), g),
        nn.SiLU(),
        _linear(hidden, hidden, math.sqrt(2.0), g),
        nn.SiLU(),
        _linear(hidden, n_out, out_gain, g),
    )


class ActorCritic(nn.Module):
    """Gaussian policy and value network, with the observation normaliser inside.

    The policy is ``N(mu(s), diag(exp(log_std))^2)`` with a state-dependent mean ``mu`` and a
    learned state-independent ``log_std``; the value network ``v(s)`` is separate. Both are two
    hidden layers of ``hidden_units`` SiLU ("Swish") units, orthogonally initialised (gain
    sqrt(2); 0.01 on the policy output so the first actions are near zero; 1 on the value output).

    Parameters
    ----------
    obs_size, action_size : int
        Sizes of observation and action vectors.
    action_low, action_high : array_like, shape (action_size,)
        Bounds of the action space (used to clip deterministic actions).
    hidden_units : int
        Width of the hidden layers.
    init_action_std : float
        Initial standard deviation of every action component.
    normalize_obs : bool
        Whether :meth:`normalize` standardises observations with the running statistics
        ``obs_rms``.
    obs_clip : float
        Bound of normalised observations.
    generator : torch.Generator, optional
        Source of the initial weights (a fresh generator seeded 0 if omitted).
    """

    log_std: nn.Parameter
    action_low: torch.Tensor
    action_high: torch.Tensor

    def __init__(
        self,
        obs_size: int,
        action_size: int,
        action_low: ArrayLike,
        action_high: ArrayLike,
        *,
        hidden_units: int = 128,
        init_action_std: float = 1.0,
        normalize_obs: bool = True,
        obs_clip: float = 10.0,
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__()
        g = generator if generator is not None else torch.Generator().manual_seed(0)
        self.config = {
            "obs_size": int(obs_size),
            "action_size": int(action_size),
            "hidden_units": int(hidden_units),
            "init_action_std": float(init_action_std),
            "normalize_obs": bool(normalize_obs),
            "obs_clip": float(obs_clip),
        }
        self.obs_rms = RunningMeanStd((obs_size,))
        self.actor_mean = _mlp(obs_size, hidden_units, action_size, 0.01, g)
        self.log_std = nn.Parameter(torch.full((action_size,), math.log(init_action_std)))
        self.critic = _mlp(obs_size, hidden_units, 1, 1.0, g)
        low = torch.as_tensor(np.asarray(action_low, dtype=np.float32).reshape(action_size))
        high = torch.as_tensor(np.asarray(action_high, dtype=np.float32).reshape(action_size))
        self.register_buffer("action_low", low.clone())
        self.register_buffer("action_high", high.clone())

    def normalize(self, obs: ArrayLike) -> torch.Tensor:
        """Float32 network input from raw observations, shape ``(..., obs_size)``.

        ``clip((obs - mean) / sqrt(var + 1e-8), -obs_clip, obs_clip)`` with the running
        statistics ``obs_rms`` (computed in float64), or just ``obs`` if ``normalize_obs`` is off.
        """
        obs = np.asarray(obs, dtype=np.float64)
        if self.config["normalize_obs"]:
            mean, var = self.obs_rms.mean.numpy(), self.obs_rms.var.numpy()
            clip = self.config["obs_clip"]
            obs = np.clip((obs - mean) / np.sqrt(var + 1e-8), -clip, clip)
        return torch.from_numpy(obs.astype(np.float32))

    def value(self, x: torch.Tensor) -> torch.Tensor:
        """State value of normalised observations ``x``, shape ``(B,)``."""
        return self.critic(x).squeeze(-1)

    def log_prob(self, x: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Log-density of ``action`` (shape ``(B, action_size)``) under the policy at ``x``."""
        return _gaussian_log_prob(self.actor_mean(x), self.log_std, action)

    def entropy(self) -> torch.Tensor:
        """Entropy of the Gaussian policy (state-independent), in nats."""
        return _gaussian_entropy(self.log_std)


_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


def _gaussian_log_prob(mean: torch.Tensor, log_std: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    # Diagonal Gaussian, summed over action components; written out, it is cheaper than
    # torch.distributions.Normal and reads the same.
    z = (x - mean) * torch.exp(-log_std)
    return (-0.5 * z**2 - log_std - _LOG_SQRT_2PI).sum(-1)


def _gaussian_entropy(log_std: torch.Tensor) -> torch.Tensor:
    return (0.5 + _LOG_SQRT_2PI + log_std).sum()


# ----------------------------------------------------------------------------------------------
# The deployable policy
# ----------------------------------------------------------------------------------------------
class Policy:
    """Deterministic policy: the Gaussian's mean action, observation normalisation included.

    Parameters
    ----------
    network : ActorCritic
        The trained network (kept in evaluation mode; not copied).

    Examples
    --------
    >>> policy = load_policy("runs/my-run")  # doctest: +SKIP
    >>> action = policy(observation)  # doctest: +SKIP
    """

    def __init__(self, network: ActorCritic) -> None:
        self.network = network.eval()

    @property
    def observation_size(self) -> int:
        """Length of an observation vector."""
        return self.network.config["obs_size"]

    @property
    def action_size(self) -> int:
        """Length of an action vector."""
        return self.network.config["action_size"]

    def __call__(self, observation: ArrayLike) -> np.ndarray:
        """Mean action for ``observation``, clipped to the action space.

        Parameters
        ----------
        observation : array_like, shape (obs_size,) or (B, obs_size)
            Raw observations, as the environment returns them.

        Returns
        -------
        numpy.ndarray of float32, shape (action_size,) or (B, action_size)

        Raises
        ------
        ValueError
            If the shape is wrong or an entry is not finite.
        """
        obs = np.asarray(observation, dtype=np.float64)
        if obs.ndim not in (1, 2) or obs.shape[-1] != self.observation_size:
            raise ValueError(
                f"observation must have shape ({self.observation_size},) or "
                f"(B, {self.observation_size}), got {obs.shape}"
            )
        if not np.all(np.isfinite(obs)):
            raise ValueError("observation must be finite (it contains NaN or inf)")
        with torch.inference_mode():
            x = self.network.normalize(obs)
            mean = self.network.actor_mean(x)
            action = torch.clamp(mean, self.network.action_low, self.network.action_high)
        return action.numpy()

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the weights and normalisation statistics to ``path`` (atomically)."""
        save_torch(_policy_payload(self.network), path)


def _policy_payload(network: ActorCritic) -> dict[str, Any]:
    return {
        "format": POLICY_FORMAT,
        "config": dict(network.config),
        "state_dict": {k: v.detach().clone() for k, v in network.state_dict().items()},
    }


def save_torch(obj: Any, path: str | os.PathLike[str]) -> None:
    """``torch.save`` `obj` to `path` atomically (:func:`threecc.files.write_bytes`)."""
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    write_bytes(path, buffer.getvalue())


def load_torch_data(path: str | os.PathLike[str], what: str) -> Any:
    """Read a ``torch.save`` file as data: tensors and plain values only, never code.

    ``torch.load(..., weights_only=True)`` refuses every pickled object other than tensors,
    their storages and plain Python values, so a crafted file cannot run code while it loads.
    There is no fallback to a full unpickling.

    Parameters
    ----------
    path : path-like
    what : str
        What the file should be, for the messages ("policy file", "checkpoint").

    Raises
    ------
    ValueError
        If the file is missing or unreadable, or holds anything but tensors and plain values
        (the message says so: such a file is not loaded at all).
    """
    try:
        with warnings.catch_warnings():
            # torch warns about pickle protocols of files it did not write: the error says it.
            warnings.simplefilter("ignore", UserWarning)
            return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as error:
        reason = _weights_only_reason(error)
        if "GLOBAL" in reason:
            raise ValueError(
                f"{path} is not loaded: the {what} holds pickled objects other than tensors and "
                f"plain values ({reason}), and loading those could run code from the file; "
                "files of rl.train hold none, so this one is crafted or of an older format"
            ) from None
        raise ValueError(
            f"cannot read {what} {path}: not a file torch.save wrote, or damaged ({reason})"
        ) from None
    except Exception as error:  # torch raises RuntimeError, EOFError, ... on damaged files
        raise ValueError(f"cannot read {what} {path}: {_one_line(error)}") from None


def _weights_only_reason(error: BaseException) -> str:
    # torch's message wraps the reason in advice to load with weights_only=False, which is
    # exactly what must not be done with a file from elsewhere: keep only the reason.
    text = str(error)
    found = re.search(r"GLOBAL ([\w.]+)", text)
    if found:
        return f"GLOBAL {found.group(1)}"
    found = re.search(r"WeightsUnpickler error:\s*([^\n]+)", text)
    return found.group(1).strip()[:200] if found else "unreadable pickle"


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split())[:300] or type(error).__name__


#: The ``config`` entries of a policy file and their types.
_CONFIG_TYPES: dict[str, type | tuple[type, ...]] = {
    "obs_size": int,
    "action_size": int,
    "hidden_units": int,
    "init_action_std": (int, float),
    "normalize_obs": bool,
    "obs_clip": (int, float),
}


def load_policy(path: str | os.PathLike[str]) -> Policy:
    """Load a deterministic :class:`Policy` from a policy file, a checkpoint or a run folder.

    The file is read as data (:func:`load_torch_data`: tensors and plain values, never pickled
    code), and every entry it needs is checked before use.

    Parameters
    ----------
    path : str or path-like
        A ``policy.pt`` written by :meth:`Policy.save` or ``python -m rl.train``, a training
        ``checkpoint.pt``, or a run folder (its ``policy.pt``, else its ``checkpoint.pt``).

    Returns
    -------
    Policy
        ``policy(observation)`` is the mean action with the saved normalisation applied.

    Raises
    ------
    ValueError
        If the file is missing, unreadable, holds anything but tensors and plain values, or is
        not a policy (a missing or mistyped entry is named).
    """
    path = Path(path)
    if path.is_dir():
        candidates = [path / "policy.pt", path / "checkpoint.pt"]
        found = [p for p in candidates if p.is_file()]
        if not found:
            raise ValueError(f"{path} holds neither policy.pt nor checkpoint.pt")
        path = found[0]
    payload = load_torch_data(path, "policy file")
    if isinstance(payload, dict) and payload.get("format") == CHECKPOINT_FORMAT:
        payload = payload.get("policy")
    if not isinstance(payload, dict) or payload.get("format") != POLICY_FORMAT:
        raise ValueError(f"{path} is not a PPO policy file (expected format {POLICY_FORMAT!r})")
    config, state = payload.get("config"), payload.get("state_dict")
    if not isinstance(config, dict):
        raise ValueError(f"{path}: 'config' must be a dict of network sizes, got {config!r}")
    for key, kind in _CONFIG_TYPES.items():
        value = config.get(key)
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            raise ValueError(f"{path}: config[{key!r}] is missing or mistyped, got {value!r}")
    if not (isinstance(state, dict) and all(isinstance(v, torch.Tensor) for v in state.values())):
        raise ValueError(f"{path}: 'state_dict' must be a dict of tensors")
    for key in ("action_low", "action_high"):
        if key not in state:
            raise ValueError(f"{path}: state_dict lacks {key!r}")
    try:
        network = ActorCritic(
            config["obs_size"],
            config["action_size"],
            state["action_low"].numpy(),
            state["action_high"].numpy(),
            hidden_units=config["hidden_units"],
            init_action_std=config["init_action_std"],
            normalize_obs=config["normalize_obs"],
            obs_clip=config["obs_clip"],
        )
        network.load_state_dict(state)
    except (RuntimeError, ValueError, TypeError) as error:  # sizes that disagree with tensors
        raise ValueError(f"{path}: the weights do not fit its config: {_one_line(error)}") from None
    return Policy(network)


def load_weights(network: ActorCritic, path: str | os.PathLike[str]) -> None:
    """Copy a policy file's weights and normalisation statistics into `network` (a warm start).

    The file is read like :func:`load_policy` reads it (as data, every entry checked); its
    action standard deviation replaces the network's too.

    Raises
    ------
    ValueError
        If `path` is not a policy file, or its network differs from `network` in shape
        (observation, hidden and action sizes), normalisation or action bounds: the message
        gives both.
    """
    path = Path(path)
    if not path.exists():
        raise ValueError(f"no such policy file: {path}")
    if not path.is_file():
        raise ValueError(f"{path} is not a policy file (a policy.pt of rl.train or Policy.save)")
    source = load_policy(path).network
    theirs, ours = _describe(source), _describe(network)
    if theirs != ours:
        raise ValueError(
            f"the policy file {path} does not fit: its network is {theirs}; this one is {ours}"
        )
    network.load_state_dict(source.state_dict())


def _describe(network: ActorCritic) -> str:
    c = network.config
    low, high = network.action_low.tolist(), network.action_high.tolist()
    return (
        f"{c['obs_size']} observations -> 2 x {c['hidden_units']} units -> {c['action_size']} "
        f"actions in {low}..{high}, normalize_obs={c['normalize_obs']}, obs_clip={c['obs_clip']}"
    )
