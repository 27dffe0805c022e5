"""The simulation behind :class:`rl.PointingEnv` and :class:`rl.PointingVectorEnv`, for N arms.

`PointingCore` holds the state of N independent pointing tasks in arrays (arm configuration,
3CC-r compartments, schedule) and advances them all in one call: the arm physics of all arms
(each its own anthropometry) in one :meth:`arm.ArmBatch.advance`, the six 3CC-r models of every
arm in one call of threecc's step kernel, and the task, reward and observation in compiled
kernels (:mod:`rl._kernels`). A single environment is the same code with N = 1, so it and a
batch agree to the last bit. Every random draw of environment ``i`` comes from the generator
passed to ``reset(i, rng, ...)``, in a fixed order, so a batch seeded ``seed + i`` reproduces
single environments seeded the same way.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pinocchio as pin

import arm as arm_pkg
import threecc
from rl import _kernels as K
from rl._task import (
    AMPLITUDE,
    ISO_STRIDE,
    N_TARGETS,
    TARGET_WIDTH,
    TRAIN_FATIGUE_DURATION,
    TRAIN_SWITCH_TIME,
    Schedule,
    Zone,
    sample_periods,
    target_positions,
)
from threecc import _kernels as threecc_kernels
from threecc._model import model_constants
from threecc._simulate import _step_error

EFFORTS = {"3cc-r": K.EFFORT_3CCR, "instantaneous": K.EFFORT_INSTANTANEOUS}
#: τ_F when not given: the thesis's best for 3CC-r, and the middle of its sweet spot
#: (0.16-0.18) for instantaneous effort (REFERENCES.md §4-§5).
DEFAULT_TAU_F = {"3cc-r": 0.1, "instantaneous": 0.17}
SEXES = ("male", "female")
#: Periods drawn at once for the endless training schedule (and added when it runs low).
_PERIOD_CHUNK = 8
#: Half-width of the uniform noise on the initial joint angles, rad.
INITIAL_ANGLE_NOISE = 0.05
OPTION_KEYS = (
    "zone",
    "schedule",
    "switch_time",
    "first_target",
    "anthropometry",
    "sex",
    "initial_fatigue",
    "q",
    "v",
)

# Observation bounds (finite, documented in PointingEnv): positions, velocities, target vector.
POSITION_BOUND = 1.5  # m; the arm reaches under 1 m
LINEAR_VELOCITY_BOUND = 20.0  # m/s
ANGULAR_VELOCITY_BOUND = 60.0  # rad/s
TARGET_VECTOR_BOUND = 3.0  # m
SWITCH_TIME_BOUND = 60.0  # s
OBS_HIGH = np.array(
    [POSITION_BOUND] * 9
    + [LINEAR_VELOCITY_BOUND] * 6
    + [ANGULAR_VELOCITY_BOUND] * 6
    + [TARGET_VECTOR_BOUND] * 3
    + [SWITCH_TIME_BOUND, 1.0],
    dtype=np.float32,
)
OBS_LOW = -OBS_HIGH
OBS_LOW[24] = 0.0
OBS_LOW[25] = 0.0


def _check_number(value, name, low=None, high=None, *, low_open=False):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    x = float(value)
    bad = not math.isfinite(x)
    if low is not None:
        bad |= x <= low if low_open else x < low
    if high is not None:
        bad |= x > high
    if bad:
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        bracket = "(" if low_open else "["
        raise ValueError(f"{name} must be finite and in {bracket}{lo}, {hi}], got {value!r}")
    return x


class PointingCore:
    """State and dynamics of `num_envs` pointing tasks; see :class:`rl.PointingEnv`."""

    def __init__(
        self,
        num_envs: int,
        *,
        effort: str = "3cc-r",
        tau_f: float | None = None,
        tau_p: float = 0.15,
        omega_p: float = 100.0,
        omega_f: float = 0.01,
        dt: float = 0.05,
        substeps: int = 4,
        fatigue_params: threecc.Params | None = None,
        sex: str | None = None,
        random_initial_fatigue: bool = True,
        lateral_offset: float = 0.0,
        joint_damping: float | None = None,
        joint_limits: str = "anatomical",
        amplitude: float = AMPLITUDE,
        target_width: float = TARGET_WIDTH,
    ):
        if effort not in EFFORTS:
            raise ValueError(f"effort must be one of {sorted(EFFORTS)}, got {effort!r}")
        self.effort = effort
        self.effort_mode = EFFORTS[effort]
        self.tau_f = DEFAULT_TAU_F[effort] if tau_f is None else _check_number(tau_f, "tau_f", 0)
        self.tau_p = _check_number(tau_p, "tau_p", 0, low_open=True)
        self.omega_p = _check_number(omega_p, "omega_p", 0)
        self.omega_f = _check_number(omega_f, "omega_f", 0)
        self.dt = _check_number(dt, "dt", 0, 10.0, low_open=True)
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)):
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        if substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps}")
        self.substeps = int(substeps)
        self.h = self.dt / self.substeps
        if fatigue_params is None:
            fatigue_params = threecc.Params.preset("cheema2020")
        if not isinstance(fatigue_params, threecc.Params):
            raise ValueError(
                f"fatigue_params must be a threecc.Params, got {type(fatigue_params).__name__}"
            )
        self.fatigue_params = fatigue_params
        self._fatigue_constants = model_constants(fatigue_params)
        if sex is not None and sex not in SEXES:
            raise ValueError(f"sex must be None (random), 'male' or 'female', got {sex!r}")
        self.sex = sex
        self.random_initial_fatigue = bool(random_initial_fatigue)
        self.lateral_offset = _check_number(lateral_offset, "lateral_offset")
        if not (isinstance(joint_limits, str) and joint_limits in arm_pkg.JOINT_LIMITS):
            raise ValueError(
                f"joint_limits must be one of {', '.join(arm_pkg.JOINT_LIMITS)}, "
                f"got {joint_limits!r}"
            )
        self.joint_limits = joint_limits
        self.joint_damping = (
            None if joint_damping is None else _check_number(joint_damping, "joint_damping", 0)
        )
        self.amplitude = _check_number(amplitude, "amplitude", 0, low_open=True)
        self.target_width = _check_number(target_width, "target_width", 0, low_open=True)
        self.radius = 0.5 * self.target_width

        n = self.n = int(num_envs)
        self.q = np.zeros((n, 4))
        self.v = np.zeros((n, 4))
        self.tau = np.zeros((n, 4))
        self.mvt = np.zeros((n, 4))
        self.tmax = np.zeros(n)
        # The six 3CC-r models of every arm as flat (n * 6,) arrays, stepped in place by
        # threecc's kernel (see step), with the step length of each.
        self._fatigue = threecc.State(np.zeros(6 * n), np.zeros(6 * n), np.full(6 * n, 100.0))
        self._fatigue_dt = np.array([self.dt])  # the kernel's form of one dt for all
        self.torque = np.zeros((n, 3))
        self.load = np.zeros((n, 6))
        self.segments = np.zeros((n, 21))  # arm.Arm.observe of every arm
        # Task state (see rl._kernels.locate).
        self.steps = np.zeros(n, dtype=np.int64)
        self.bounds = np.zeros((n, 2 * _PERIOD_CHUNK + 1))
        self.nper = np.zeros(n, dtype=np.int64)
        self.endless = np.zeros(n, dtype=bool)
        self.period = np.zeros(n, dtype=np.int64)
        self.switch = np.zeros(n)
        self.first = np.zeros(n, dtype=np.int64)
        self.targets = np.zeros((n, N_TARGETS, 3))
        self.target = np.zeros((n, 3))
        self.resting = np.zeros(n, dtype=bool)
        self.index = np.zeros(n, dtype=np.int64)
        # Outputs of the last step.
        self.obs = np.zeros((n, K.OBS_SIZE), dtype=np.float32)
        self.reward = np.zeros(n)
        self.rho_p = np.zeros(n)
        self.rho_f = np.zeros(n)
        self.effort_value = np.zeros(n)
        self.distance = np.full(n, np.nan)
        self.hit = np.zeros(n, dtype=bool)
        self.done = np.zeros(n, dtype=bool)  # a schedule given in the options is over
        self.step_target = np.zeros((n, 3))
        self.step_resting = np.zeros(n, dtype=bool)
        self.step_index = np.zeros(n, dtype=np.int64)
        # The arm of every environment (None before its first reset) and their batched
        # physics, created at the first reset.
        self.arms: list[arm_pkg.Arm | None] = [None] * n
        self._batch: arm_pkg.ArmBatch | None = None
        self.anthropometry: list = [None] * n
        self.zone: list[Zone | None] = [None] * n
        self.schedule: list[Schedule | None] = [None] * n
        self.rngs: list[np.random.Generator | None] = [None] * n
        self._make_views()

    # Views of other arrays (the flat 3CC-r load, the (N, 6) active compartments) are not kept
    # as views by pickle or copy.deepcopy: rebuild them after a copy.
    _VIEWS = ("_load_flat", "_active")

    def __getstate__(self):
        return {k: v for k, v in self.__dict__.items() if k not in self._VIEWS}

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._make_views()

    def _make_views(self):
        self._load_flat = self.load.reshape(-1)
        self._active = self._fatigue.MA.reshape(self.n, 6)

    # ----------------------------------------------------------------- reset
    def reset(self, i: int, rng: np.random.Generator, options: Mapping | None) -> None:
        """Start a new episode in environment `i`, drawing what `options` leaves open.

        Draws, in this order: the agent (sex, then ``Anthropometry.sample``), the zone, the
        switch time, the first target, the periods, the initial fatigue (three loads, then the
        duration), the initial joint angles.
        """
        options = {} if options is None else options
        if not isinstance(options, Mapping):
            raise ValueError(f"options must be a dict, got {type(options).__name__}")
        unknown = set(options) - set(OPTION_KEYS)
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {sorted(unknown)}; allowed: {', '.join(OPTION_KEYS)}"
            )
        self.rngs[i] = rng

        # The agent.
        anthropometry = options.get("anthropometry")
        if anthropometry is None:
            sex = options.get("sex", self.sex)
            if sex is None:
                sex = SEXES[int(rng.integers(2))]
            elif sex not in SEXES:
                raise ValueError(f"options['sex'] must be 'male' or 'female', got {sex!r}")
            anthropometry = arm_pkg.Anthropometry.sample(rng, sex)
        elif not isinstance(anthropometry, arm_pkg.Anthropometry):
            raise ValueError(
                "options['anthropometry'] must be an arm.Anthropometry, "
                f"got {type(anthropometry).__name__}"
            )
        arm = self.arms[i]
        if arm is None or self.anthropometry[i] is not anthropometry:
            damping = {} if self.joint_damping is None else {"damping": self.joint_damping}
            arm = arm_pkg.Arm(anthropometry, joint_limits=self.joint_limits, **damping)
            if self._batch is None:
                # Rows of environments not reset yet hold this arm too, until their reset.
                self._batch = arm_pkg.ArmBatch([arm] * self.n)
            else:
                self._batch[i] = arm
        self.arms[i] = arm
        self.anthropometry[i] = anthropometry
        shoulder_mvt = float(anthropometry.shoulder_mvt)
        elbow_mvt = float(anthropometry.elbow_mvt)
        self.mvt[i] = (shoulder_mvt, shoulder_mvt, shoulder_mvt, elbow_mvt)
        self.tmax[i] = shoulder_mvt

        # The targets.
        zone = options.get("zone")
        zone = (
            Zone.sample(rng, self.lateral_offset)
            if zone is None
            else Zone.coerce(zone, self.lateral_offset)
        )
        self.zone[i] = zone
        self.targets[i] = target_positions(zone, self.amplitude)

        # The schedule.
        schedule = options.get("schedule")
        if schedule is not None:
            if "switch_time" in options or "first_target" in options:
                raise ValueError(
                    "options 'switch_time' and 'first_target' apply to the random training "
                    "schedule; with options['schedule'] set them in the schedule"
                )
            schedule = Schedule.coerce(schedule)
            periods = schedule.periods
            switch, first = schedule.switch_time, schedule.first_target
            self.endless[i] = False
        else:
            switch = options.get("switch_time")
            switch = (
                rng.uniform(*TRAIN_SWITCH_TIME)
                if switch is None
                else _check_number(switch, "options['switch_time'] (s)", 0, low_open=True)
            )
            first = options.get("first_target")
            if first is None:
                first = int(rng.integers(N_TARGETS))
            elif (
                isinstance(first, bool)
                or not isinstance(first, (int, np.integer))
                or not 0 <= first < N_TARGETS
            ):
                raise ValueError(
                    f"options['first_target'] must be an integer 0 to {N_TARGETS - 1}, "
                    f"got {first!r}"
                )
            periods = sample_periods(rng, 2 * _PERIOD_CHUNK)
            self.endless[i] = True
        self.schedule[i] = schedule
        self._set_periods(i, periods)
        self.switch[i] = switch
        self.first[i] = first
        self.steps[i] = 0
        self.period[i] = 0
        self.done[i] = False

        # Initial fatigue (thesis §4.5.1): a uniform shoulder load in [-T_max, T_max] per axis,
        # held for U(0, 180) s from rest.
        fatigue = options.get("initial_fatigue")
        if fatigue is None:
            fatigue = "random" if self.random_initial_fatigue else "rest"
        MA, MF, MR = self.fatigue
        if isinstance(fatigue, str) and fatigue == "random":
            load = arm.target_load(rng.uniform(-1.0, 1.0, 3) * shoulder_mvt)
            duration = rng.uniform(*TRAIN_FATIGUE_DURATION)
            rested = threecc.State(np.zeros(6), np.zeros(6), np.full(6, 100.0))
            state = threecc.step(
                rested, np.asarray(load, dtype=float), duration, self.fatigue_params
            )
        elif isinstance(fatigue, str) and fatigue == "rest":
            state = (np.zeros(6), np.zeros(6), np.full(6, 100.0))
        elif isinstance(fatigue, str):
            raise ValueError(
                "options['initial_fatigue'] must be 'random', 'rest' or a threecc.State of "
                f"six models, got {fatigue!r}"
            )
        else:
            try:
                state = [np.broadcast_to(np.asarray(c, dtype=float), (6,)) for c in fatigue]
            except (TypeError, ValueError):
                raise ValueError(
                    "options['initial_fatigue'] must be 'random', 'rest' or a threecc.State "
                    "(MA, MF, MR) of six values each (%MVC)"
                ) from None
            if len(state) != 3:
                raise ValueError("options['initial_fatigue'] must hold three arrays (MA, MF, MR)")
            # Validated by threecc (ranges, sum 100) with a zero-length step.
            try:
                state = threecc.step(threecc.State(*state), np.zeros(6), 0.0, self.fatigue_params)
            except ValueError as err:
                raise ValueError(f"options['initial_fatigue']: {err}") from None
        MA[i], MF[i], MR[i] = state

        # Initial arm state: hanging at rest, joint angles jittered, still.
        model = arm.model
        lower, upper = model.lowerPositionLimit, model.upperPositionLimit
        q = options.get("q")
        if q is None:
            q0 = pin.neutral(model)
            q = np.clip(
                q0 + rng.uniform(-INITIAL_ANGLE_NOISE, INITIAL_ANGLE_NOISE, 4), lower, upper
            )
        else:
            q = self._joint_vector(q, "q")
            if np.any(q < lower) or np.any(q > upper):
                raise ValueError(
                    f"options['q'] must lie within the joint limits {lower.tolist()} to "
                    f"{upper.tolist()} rad, got {q.tolist()}"
                )
        v = options.get("v")
        v = np.zeros(4) if v is None else self._joint_vector(v, "v")
        self.q[i] = q
        self.v[i] = v
        self.tau[i] = 0.0
        self.torque[i] = 0.0
        self.load[i] = 0.0
        arm.observe(self.q[i], self.v[i], self.segments[i])
        self._locate()
        K.observe(
            self.segments,
            self.target,
            self.resting,
            self.switch,
            OBS_LOW,
            OBS_HIGH,
            self.obs,
        )

    @staticmethod
    def _joint_vector(value, name):
        try:
            x = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"options['{name}'] must be 4 numbers") from None
        if x.shape != (4,) or not np.all(np.isfinite(x)):
            raise ValueError(
                f"options['{name}'] must be 4 finite numbers (shoulder x3, elbow), got {value!r}"
            )
        return x

    def _set_periods(self, i, periods):
        needed = len(periods) + 1
        if needed > self.bounds.shape[1]:
            grown = np.zeros((self.n, needed))
            grown[:, : self.bounds.shape[1]] = self.bounds
            self.bounds = grown
        self.bounds[i, 0] = 0.0
        self.bounds[i, 1:needed] = np.cumsum(periods)
        self.nper[i] = len(periods)

    def _extend(self):
        # Endless training schedules: draw more periods before the last one is reached.
        for i in np.flatnonzero(self.endless & (self.nper - self.period <= 1)):
            start = self.nper[i]
            periods = np.diff(self.bounds[i, : start + 1]).tolist()
            # Keep the parity: an even count, so the next drawn period is a pointing one.
            periods += sample_periods(self.rngs[i], 2 * _PERIOD_CHUNK)
            self._set_periods(i, periods)

    def _locate(self):
        low = K.locate(
            self.steps,
            self.dt,
            self.bounds,
            self.nper,
            self.period,
            self.switch,
            self.first,
            ISO_STRIDE,
            self.targets,
            self.target,
            self.resting,
            self.index,
        )
        if low and self.endless.any():
            self._extend()

    # ------------------------------------------------------------------ step
    def step(self, action: np.ndarray) -> None:
        """Advance every environment by one control period under `action` (N, 4) float64.

        Raises ValueError, before anything changes, if `action` holds NaN or infinite values.
        """
        tau = self.tau
        if not K.scale_action(action, self.mvt, tau):
            raise ValueError("action must be finite (no NaN or inf); values are clipped to [-1, 1]")
        torque, segments = self.torque, self.segments
        # All arms: `substeps` Arm.step calls each, then the torque the shoulder muscles exert
        # in world axes (RNEA at the acceleration the muscle torques alone produce, so the
        # passive damping and the joint stops, ligament and bone, stay out of the effort) and
        # Arm.observe, at the end of the step.
        self._batch.advance(self.q, self.v, tau, self.h, self.substeps, torque, segments)
        K.split_load(torque, self.tmax, self.load)
        # threecc.step's kernel directly, in place: threecc.step also checks and converts its
        # arguments and allocates the new state, 5.3 µs per call for a single environment's
        # six models where the kernel takes 2.2 µs (one environment's step is about 20 µs).
        # The kernel validates loads and states as threecc.step does, before writing.
        MA, MF, MR = self._fatigue
        status, bad = threecc_kernels.step_many(
            MA, MF, MR, self._load_flat, self._fatigue_dt, *self._fatigue_constants, MA, MF, MR
        )
        if status != threecc_kernels.OK:
            raise ValueError(
                f"fatigue of arm {bad // 6}, model {bad % 6}: "
                + _step_error(status, MA[bad], MF[bad], MR[bad], self._load_flat[bad], self.dt)
            )
        # The reward is for the target shown during the step, the one the agent acted on.
        low = K.finish(
            segments,
            torque,
            self.load,
            self._active,
            self.tmax,
            self.effort_mode,
            self.tau_p,
            self.tau_f,
            self.omega_p,
            self.omega_f,
            self.radius,
            self.dt,
            ISO_STRIDE,
            self.steps,
            self.bounds,
            self.nper,
            self.endless,
            self.period,
            self.switch,
            self.first,
            self.targets,
            self.target,
            self.resting,
            self.index,
            self.step_target,
            self.step_resting,
            self.step_index,
            OBS_LOW,
            OBS_HIGH,
            self.reward,
            self.rho_p,
            self.rho_f,
            self.effort_value,
            self.distance,
            self.hit,
            self.done,
            self.obs,
        )
        if low and self.endless.any():
            self._extend()

    @property
    def fatigue(self) -> threecc.State:
        """The 3CC-r compartments of every arm, (N, 6) views, %MVC."""
        n = self.n
        return threecc.State(*(c.reshape(n, 6) for c in self._fatigue))

    def info(self, i: int) -> dict:
        """The `info` of environment `i` after a step (copies)."""
        # .item() and slices of the flat 3CC-r arrays: the cheapest way to fresh Python
        # objects (this dict is built every step).
        MA, MF, MR = self._fatigue
        j = 6 * i
        return {
            "distance": self.distance.item(i),
            "hit": self.hit.item(i),
            "resting": self.step_resting.item(i),
            "target": self.step_target[i].copy(),
            "target_index": self.step_index.item(i),
            "time": self.steps.item(i) * self.dt,
            "shoulder_torque": self.torque[i].copy(),
            "target_load": self.load[i].copy(),
            "fatigue": threecc.State(
                MA[j : j + 6].copy(), MF[j : j + 6].copy(), MR[j : j + 6].copy()
            ),
            "effort": self.effort_value.item(i),
            "reward_pointing": self.rho_p.item(i),
            "reward_fatigue": self.rho_f.item(i),
            "fingertip": self.segments[i, 6:9].copy(),
            "q": self.q[i].copy(),
            "v": self.v[i].copy(),
        }
