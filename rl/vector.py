"""`PointingVectorEnv`: N pointing environments stepped at once (gymnasium's vector API)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

import threecc
from rl._core import PointingCore
from rl._kernels import INFO_FIELDS
from rl._render import ready_renderer
from rl.env import ACTION_SIZE, check_action

AUTORESET_MODES = (AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP)
#: Registration's time limit, in control steps: 150 s at the default 20 Hz, so that a training
#: episode holds its first pointing period (30-90 s), the rest after it (5-20 s) and the
#: return to pointing. (The thesis's "time horizon 1000" is ML-Agents' trajectory length for
#: value bootstrapping, not an episode limit.) With 1000 steps (50 s) two of three episodes
#: never rest, and agents trained on them point well in the protocol's first period but
#: poorly after a rest: hit rate 0.48 against 0.99 with 3000 steps (seed 1, default PPO).
MAX_EPISODE_STEPS = 3000


#: Options of training episodes, which an evaluation's own episodes replace: the random
#: initial fatigue, the episode limit and its staggering.
TRAINING_OPTIONS = ("random_initial_fatigue", "max_episode_steps", "stagger_starts")


def evaluation_kwargs(env_kwargs: Mapping | None) -> dict:
    """A policy's environment keywords for evaluating it on tasks of the evaluation's own.

    Drops :data:`TRAINING_OPTIONS` and the training ranges of the ISO circle's size
    (``amplitude`` or ``target_width`` given as a ``(low, high)`` pair), so that the
    evaluation presents the targets it asks for; keeps the simulated user (``model``, its
    controller and costs) and the effort model.
    """
    kwargs = {k: v for k, v in dict(env_kwargs or {}).items() if k not in TRAINING_OPTIONS}
    for key in ("amplitude", "target_width"):
        if isinstance(kwargs.get(key), (list, tuple)):
            del kwargs[key]
    return kwargs


class PointingVectorEnv(gym.vector.VectorEnv):
    """`num_envs` independent :class:`rl.PointingEnv` tasks in one batched simulation.

    Environment ``i`` of a batch reset with ``seed=s`` runs exactly the episode of a
    :class:`rl.PointingEnv` reset with ``seed=s + i`` (the convention of gymnasium's
    ``SyncVectorEnv``), but the batch advances all arms in one call: the six 3CC-r models of
    every arm in one :func:`threecc.step`, the task, reward and observation in compiled
    kernels, no wrappers. The time limit is applied here (``max_episode_steps``), as is the
    end of a schedule given in the options; finished environments reset automatically.

    Parameters
    ----------
    num_envs : int, default 16
        Number of environments (>= 1).
    max_episode_steps : int, default 3000
        Truncation, in control steps (the registration's limit of the single environment).
    stagger_starts : bool, default True
        Spread the batch's episodes over their length: after :meth:`reset`, the first episode
        of each environment without a schedule in its options is truncated after a uniformly
        drawn ``1 ... max_episode_steps`` steps (from the batch's seed), later ones after
        ``max_episode_steps``. Without it all episodes start and end together, and each
        rollout of a learner sees every environment in the same phase of its episode (all
        pointing, or all resting after the first period). Episodes with a given schedule
        (evaluation) always run to its end or the time limit.
    autoreset_mode : {AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP}, default SAME_STEP
        ``SAME_STEP``: an environment that ends is reset within the same :meth:`step`; the
        returned observation is the new episode's first and ``info["final_obs"]`` (shape
        ``(num_envs, 26)``, valid where ``info["_final_obs"]``) holds the last one, for
        bootstrapping at truncations. ``NEXT_STEP``: gymnasium's default; the next
        :meth:`step` resets it instead (its action is ignored, reward 0).
    render_mode : {None, "rgb_array"}
        :meth:`render` returns the frame of every environment (a tuple of RGB arrays).
    **kwargs
        The keyword arguments of :class:`rl.PointingEnv` (``effort``, ``tau_f``, ``dt``, ...).

    Notes
    -----
    ``step`` returns ``info`` as a dict of arrays with a leading ``num_envs`` axis (and
    gymnasium's ``_key`` masks, all True): the keys of :class:`rl.PointingEnv`'s step
    info, describing the step just taken in every environment, including the last step of
    an episode that was then reset. ``info["fatigue"]`` is a :class:`threecc.State` of
    ``(num_envs, 6)`` arrays.

    ``reset(options=...)`` takes the options of :class:`rl.PointingEnv`, one dict for all
    environments or a sequence of ``num_envs`` dicts; automatic resets reuse them.

    Examples
    --------
    >>> import numpy as np
    >>> from rl import PointingVectorEnv
    >>> envs = PointingVectorEnv(4)
    >>> obs, info = envs.reset(seed=0)
    >>> obs.shape
    (4, 30)
    >>> obs, reward, terminated, truncated, info = envs.step(np.zeros((4, 4)))
    >>> info["target_load"].shape
    (4, 6)
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "autoreset_mode": AutoresetMode.SAME_STEP,
    }

    def __init__(
        self,
        num_envs: int = 16,
        *,
        max_episode_steps: int = MAX_EPISODE_STEPS,
        autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP,
        stagger_starts: bool = True,
        render_mode: str | None = None,
        **kwargs,
    ):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs}")
        if isinstance(max_episode_steps, bool) or not isinstance(
            max_episode_steps, (int, np.integer)
        ):
            raise ValueError(
                f"max_episode_steps must be an integer >= 1, got {max_episode_steps!r}"
            )
        if max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be an integer >= 1, got {max_episode_steps}")
        if not isinstance(stagger_starts, (bool, np.bool_)):
            raise ValueError(f"stagger_starts must be True or False, got {stagger_starts!r}")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            mode = None
        if mode not in AUTORESET_MODES:
            raise ValueError(
                "autoreset_mode must be AutoresetMode.SAME_STEP or AutoresetMode.NEXT_STEP, "
                f"got {autoreset_mode!r}"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.num_envs = int(num_envs)
        self.max_episode_steps = int(max_episode_steps)
        self.stagger_starts = bool(stagger_starts)
        self.autoreset_mode = mode
        self.render_mode = render_mode
        self._core = PointingCore(self.num_envs, **kwargs)
        self.metadata = {
            **self.metadata,
            "autoreset_mode": mode,
            "render_fps": 1.0 / self._core.dt,
        }
        self.single_observation_space = spaces.Box(
            self._core.obs_low, self._core.obs_high, dtype=np.float32
        )
        self.single_action_space = spaces.Box(-1.0, 1.0, (ACTION_SIZE,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._options: list[Mapping | None] = [None] * self.num_envs
        self._pending = np.zeros(self.num_envs, dtype=bool)  # NEXT_STEP: reset on next step
        self._limit = np.full(self.num_envs, self.max_episode_steps, dtype=np.int64)
        self._mask = np.ones(self.num_envs, dtype=bool)
        self._mask.flags.writeable = False  # shared by every "_key" entry of info
        self._renderer = None

    @property
    def dt(self) -> float:
        """Control period, s."""
        return self._core.dt

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: Mapping | Sequence[Mapping | None] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every environment.

        Parameters
        ----------
        seed : int or sequence of int, optional
            An int seeds environment ``i`` with ``seed + i``; a sequence gives each its seed.
        options : dict or sequence of dict, optional
            :class:`rl.PointingEnv`'s options, for all environments or one dict each;
            automatic resets reuse them.

        Returns
        -------
        observations : ndarray, shape (num_envs, 26), float32
        info : dict of arrays
        """
        n = self.num_envs
        if seed is None or isinstance(seed, (int, np.integer)):
            seeds = [None if seed is None else int(seed) + i for i in range(n)]
            self._np_random, self._np_random_seed = seeding.np_random(seed)
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed must be an int or a list of {n} seeds, got {len(seeds)}")
            if seeds[0] is not None:
                self._np_random, self._np_random_seed = seeding.np_random(int(seeds[0]))
        if options is None or isinstance(options, Mapping):
            per_env = [options] * n
        else:
            per_env = list(options)
            if len(per_env) != n:
                raise ValueError(
                    f"options must be a dict or a list of {n} dicts, got {len(per_env)}"
                )
        for i in range(n):
            rng, _ = seeding.np_random(seeds[i])
            self._core.reset(i, rng, per_env[i])
            self._options[i] = per_env[i]
        self._pending[:] = False
        self._limit[:] = self.max_episode_steps
        if self.stagger_starts:
            free = np.array([not (o and "schedule" in o) for o in per_env])
            draws = self.np_random.integers(1, self.max_episode_steps, n, endpoint=True)
            self._limit[free] = draws[free]
        core = self._core
        MA, MF, MR = core.fatigue
        task = core.task
        info = {
            "resting": task["resting"].copy(),
            "target": task["target"].copy(),
            "target_index": task["target_index"].copy(),
            "fatigue": threecc.State(MA.copy(), MF.copy(), MR.copy()),
            "fingertip": core.segments[:, 6:9].copy(),
            "q": core.q.copy(),
            "v": core.v.copy(),
        }
        return core.obs.copy(), self._with_masks(info)

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Hold `actions` (num_envs, 4) for one control period in every environment.

        Returns
        -------
        observations : ndarray, shape (num_envs, 26), float32
        rewards : ndarray, shape (num_envs,)
        terminations, truncations : bool ndarray, shape (num_envs,)
        info : dict of arrays
            See the class docstring (``final_obs`` under ``SAME_STEP`` autoreset).

        Raises
        ------
        ValueError
            If `actions` does not have shape (num_envs, 4) or holds NaN or infinite values.
        """
        core = self._core
        if core.arms[0] is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        a = check_action(actions, (self.num_envs, ACTION_SIZE))
        core.step(a)
        reward = core.outputs["reward"].copy()
        truncated = core.task["done"] | (core.task["steps"] >= self._limit)
        terminated = np.zeros(self.num_envs, dtype=bool)
        info = self._step_info()
        if self.autoreset_mode is AutoresetMode.NEXT_STEP:
            pending = self._pending
            if pending.any():
                for i in np.flatnonzero(pending):
                    self._reset_one(i)
                reward[pending] = 0.0
                truncated[pending] = False
            self._pending = truncated.copy()
            return core.obs.copy(), reward, terminated, truncated, info
        if truncated.any():
            final_obs = core.obs.copy()
            for i in np.flatnonzero(truncated):
                self._reset_one(i)
            info["final_obs"] = final_obs
            info["_final_obs"] = truncated.copy()
        return core.obs.copy(), reward, terminated, truncated, info

    def _reset_one(self, i: int) -> None:
        self._core.reset(i, self._core.rngs[i], self._options[i])
        self._limit[i] = self.max_episode_steps

    def _step_info(self) -> dict:
        core = self._core
        out = core.outputs
        info = {name: out[name].copy() for name in INFO_FIELDS}
        MA, MF, MR = core.fatigue
        info["time"] = core.task["steps"] * core.dt
        info["shoulder_torque"] = core.torque.copy()
        info["target_load"] = core.load.copy()
        info["fatigue"] = threecc.State(MA.copy(), MF.copy(), MR.copy())
        info["selected"] = core.task["selected"].copy()
        info["applied_torque"] = core.controller["applied"].copy()
        info["fingertip"] = core.segments[:, 6:9].copy()
        info["q"] = core.q.copy()
        info["v"] = core.v.copy()
        return self._with_masks(info)

    def _with_masks(self, info: dict) -> dict:
        for key in list(info):
            info["_" + key] = self._mask
        return info

    def render(self):
        """A tuple of every environment's frame (see :meth:`rl.PointingEnv.render`)."""
        self._renderer = ready_renderer(self.render_mode, self._core, self._renderer)
        if self._renderer is None:
            return None
        return tuple(self._renderer.draw(self._core, i) for i in range(self.num_envs))

    def close_extras(self, **kwargs):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
