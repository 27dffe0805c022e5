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
from arm import population
from rl import _kernels as K
from rl._task import (
    AMPLITUDE,
    N_TARGETS,
    REACH_MARGIN,
    TARGET_WIDTH,
    TRAIN_DISTANCE,
    TRAIN_FATIGUE_DURATION,
    TRAIN_HEIGHT,
    TRAIN_SWITCH_TIME,
    Schedule,
    Zone,
    iso_sequence,
    outside_reach,
    sample_periods,
    target_positions,
)
from threecc import kernels as threecc_kernels
from threecc.kernels import model_constants
from threecc.kernels import step_error as _step_error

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
    "targets",
    "amplitude",
    "target_width",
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
# Bounds of the observations appended to the thesis's 26: the four applied joint torques
# (fractions of the MVTs) and the selection flag.
_TORQUE_HIGH = np.ones(4, dtype=np.float32)
_FLAG_HIGH = np.ones(1, dtype=np.float32)
_WIDTH_HIGH = np.full(1, 2.0, dtype=np.float32)  # m

#: The simulated user's configurations (``model=`` of :class:`rl.PointingEnv`); any keyword
#: given explicitly overrides the model's value. ``"thesis"`` is the thesis's task exactly: the
#: action is the joint torque, no noise, no cost on the torques beyond the reward's effort term,
#: a hit is the fingertip inside the target. ``"human"`` adds what makes the motion a person's
#: (docs/pointing_agent.rst gives the measured effect of each): first-order activation dynamics
#: (Thelen 2003; 30 ms up, 50 ms down), signal-dependent motor noise (van Beers et al. 2004's
#: 0.103), a control cost on all four joints and a torque-change cost (the minimum
#: torque-change model of reaching, Uno, Kawato & Suzuki 1989).
MODELS: dict[str, dict[str, float]] = {
    "thesis": {
        "activation_time": 0.0,
        "deactivation_time": 0.0,
        "signal_noise": 0.0,
        "constant_noise": 0.0,
        "control_cost": 0.0,
        "change_cost": 0.0,
        "hit_speed": math.inf,
        "selection_bonus": 0.0,
    },
    "human": {
        "activation_time": 0.03,
        "deactivation_time": 0.05,
        "signal_noise": 0.103,
        "constant_noise": 0.0,
        "control_cost": 30.0,
        "change_cost": 1200.0,
        "hit_speed": math.inf,
        "selection_bonus": 0.0,
    },
}
#: The fields of the step's record that are arrays (the shown target), copied into `info`.
_INFO_ARRAYS = tuple(name for name in K.INFO_FIELDS if K.STEP[name].shape)
#: Standard normals drawn at once per environment for the motor noise (8 per control step).
_NOISE_BLOCK = 256
# Draws of a zone before `within_reach` gives up on a body (a fit is rarely missed twice).
_REACH_TRIES = 1000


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


def _number_or_range(value, name, *, signed=False):
    """A positive length (any finite one with `signed`), or a ``(low, high)`` range of them
    (drawn per episode), m."""
    low = None if signed else 0
    if isinstance(value, (tuple, list)):
        if len(value) != 2:
            raise ValueError(f"{name} must be a number or a (low, high) pair (m), got {value!r}")
        lo, hi = (_check_number(v, name, low, low_open=not signed) for v in value)
        if lo > hi:
            raise ValueError(f"{name} range must have low <= high, got {value!r}")
        return (lo, hi)
    return _check_number(value, name, low, low_open=not signed)


def _draw(rng, value, *, log=False):
    """`value`, or a draw from its range: uniform, or log-uniform with `log`."""
    if not isinstance(value, tuple):
        return value
    low, high = value
    if log:
        return float(math.exp(rng.uniform(math.log(low), math.log(high))))
    return float(rng.uniform(low, high))


def _layout_targets(value):
    """Positions (K, 3), widths (K,) and order (L,) of ``options["targets"]``, checked."""
    if not isinstance(value, Mapping):
        raise ValueError(
            "options['targets'] must be a dict with 'positions' (K, 3) m, 'widths' (K,) m and "
            f"'order' (target indices), got {type(value).__name__}"
        )
    unknown = set(value) - {"positions", "widths", "order"}
    missing = {"positions", "widths", "order"} - set(value)
    if unknown or missing:
        raise ValueError(
            "options['targets'] needs exactly 'positions', 'widths' and 'order'"
            + (f"; unknown: {sorted(unknown)}" if unknown else "")
            + (f"; missing: {sorted(missing)}" if missing else "")
        )
    try:
        positions = np.array(value["positions"], dtype=float)
        widths = np.array(value["widths"], dtype=float)
        order = np.asarray(value["order"])
    except (TypeError, ValueError):
        raise ValueError("options['targets'] must hold arrays of numbers") from None
    if positions.ndim != 2 or positions.shape[1] != 3 or len(positions) == 0:
        raise ValueError(
            f"options['targets']['positions'] must have shape (K, 3), got {positions.shape}"
        )
    if not np.all(np.isfinite(positions)):
        raise ValueError("options['targets']['positions'] must be finite (m)")
    k = len(positions)
    if widths.shape != (k,) or not np.all(np.isfinite(widths)) or np.any(widths <= 0):
        raise ValueError(f"options['targets']['widths'] must be {k} positive numbers (m)")
    if (
        order.ndim != 1
        or len(order) == 0
        or not np.issubdtype(order.dtype, np.integer)
        or np.any(order < 0)
        or np.any(order >= k)
    ):
        raise ValueError(
            f"options['targets']['order'] must be a non-empty sequence of indices 0 to {k - 1}"
        )
    return positions, widths, order.astype(np.int64)


class _Setting:
    """A read-only attribute of the core: the field of the same name of its `settings` record
    (:data:`rl._kernels.SETTINGS`), the one place each setting is stored."""

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, core, owner=None):
        return self if core is None else core.settings[self.name].item()

    def __set__(self, core, value):
        raise AttributeError(f"{self.name} is a setting, fixed when the core is made")


class PointingCore:
    """State and dynamics of `num_envs` pointing tasks; see :class:`rl.PointingEnv`.

    The state is kept in records, NumPy structured arrays that the kernels of
    :mod:`rl._kernels` read by field name: `settings` (:data:`~rl._kernels.SETTINGS`, whose
    fields are also read-only attributes: ``core.tau_f``), per environment `task`
    (:data:`~rl._kernels.TASK`), `controller` (:data:`~rl._kernels.CONTROLLER`) and the last
    step's `outputs` (:data:`~rl._kernels.STEP`); the arm's state (`q`, `v`, `tau`, `torque`,
    `segments`), the 3CC-r loads and compartments and the arrays that grow (`bounds`,
    `targets`, `radii`, `order`) are plain arrays.
    """

    tau_p = _Setting()
    tau_p_per_width = _Setting()
    hit_bonus = _Setting()
    tau_f = _Setting()
    omega_p = _Setting()
    omega_f = _Setting()
    control_cost = _Setting()
    change_cost = _Setting()
    hit_speed = _Setting()
    selection_bonus = _Setting()
    shaping_gamma = _Setting()
    activation_time = _Setting()
    deactivation_time = _Setting()
    signal_noise = _Setting()
    constant_noise = _Setting()
    dt = _Setting()
    effort_mode = _Setting()
    observe_torque = _Setting()
    observe_selected = _Setting()
    observe_width = _Setting()

    def __init__(
        self,
        num_envs: int,
        *,
        effort: str = "3cc-r",
        tau_f: float | None = None,
        tau_p: float = 0.15,
        tau_p_per_width: float = 0.0,
        hit_bonus: float = 0.0,
        omega_p: float = 100.0,
        omega_f: float = 0.01,
        dt: float = 0.05,
        substeps: int = 4,
        fatigue_params: threecc.Params | None = None,
        sex: str | None = None,
        random_initial_fatigue: bool = True,
        lateral_offset: float | tuple[float, float] = 0.0,
        zone_height: float | tuple[float, float] = TRAIN_HEIGHT,
        zone_distance: float | tuple[float, float] = TRAIN_DISTANCE,
        within_reach: bool = False,
        bodies: str = "thesis",
        joint_damping: float | None = None,
        joint_limits: str = "anatomical",
        amplitude: float | tuple[float, float] = AMPLITUDE,
        target_width: float | tuple[float, float] = TARGET_WIDTH,
        model: str = "human",
        activation_time: float | None = None,
        deactivation_time: float | None = None,
        signal_noise: float | None = None,
        constant_noise: float | None = None,
        control_cost: float | None = None,
        change_cost: float | None = None,
        hit_speed: float | None = None,
        selection_bonus: float | None = None,
        shaping_gamma: float = 0.99,
        observe_width: bool = False,
    ):
        if effort not in EFFORTS:
            raise ValueError(f"effort must be one of {sorted(EFFORTS)}, got {effort!r}")
        self.effort = effort
        # The settings the kernels read, checked here, then kept in one record (`settings`);
        # the read-only attributes of the same names read it.
        s = {"effort_mode": EFFORTS[effort]}
        s["tau_f"] = DEFAULT_TAU_F[effort] if tau_f is None else _check_number(tau_f, "tau_f", 0)
        s["tau_p"] = _check_number(tau_p, "tau_p", 0, low_open=True)
        s["tau_p_per_width"] = _check_number(tau_p_per_width, "tau_p_per_width", 0)
        s["hit_bonus"] = _check_number(hit_bonus, "hit_bonus", 0)
        s["omega_p"] = _check_number(omega_p, "omega_p", 0)
        s["omega_f"] = _check_number(omega_f, "omega_f", 0)
        s["dt"] = _check_number(dt, "dt", 0, 10.0, low_open=True)
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)):
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        if substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps}")
        self.substeps = int(substeps)
        self.h = s["dt"] / self.substeps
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
        self.lateral_offset = _number_or_range(lateral_offset, "lateral_offset", signed=True)
        self.zone_height = _number_or_range(zone_height, "zone_height", signed=True)
        self.zone_distance = _number_or_range(zone_distance, "zone_distance")
        if not isinstance(within_reach, (bool, np.bool_)):
            raise ValueError(f"within_reach must be True or False, got {within_reach!r}")
        self.within_reach = bool(within_reach)
        if not isinstance(bodies, str):
            raise ValueError(f"bodies must be 'thesis' or a body distribution, got {bodies!r}")
        self.bodies = bodies
        # None: the thesis's agents (arm.Anthropometry.sample); else one person per episode.
        self._body_spec = None if bodies == "thesis" else population.body_distribution(bodies)
        if not (isinstance(joint_limits, str) and joint_limits in arm_pkg.JOINT_LIMITS):
            raise ValueError(
                f"joint_limits must be one of {', '.join(arm_pkg.JOINT_LIMITS)}, "
                f"got {joint_limits!r}"
            )
        self.joint_limits = joint_limits
        self.joint_damping = (
            None if joint_damping is None else _check_number(joint_damping, "joint_damping", 0)
        )
        self.amplitude = _number_or_range(amplitude, "amplitude")
        self.target_width = _number_or_range(target_width, "target_width")
        if not (isinstance(model, str) and model in MODELS):
            raise ValueError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
        self.model = model
        given = {
            "activation_time": activation_time,
            "deactivation_time": deactivation_time,
            "signal_noise": signal_noise,
            "constant_noise": constant_noise,
            "control_cost": control_cost,
            "change_cost": change_cost,
            "selection_bonus": selection_bonus,
        }
        for name, value in given.items():
            value = MODELS[model][name] if value is None else value
            s[name] = _check_number(value, name, 0)
        if (s["activation_time"] > 0) != (s["deactivation_time"] > 0):
            raise ValueError(
                "activation_time and deactivation_time must both be > 0 (activation dynamics) "
                f"or both 0 (none), got {s['activation_time']} and {s['deactivation_time']}"
            )
        hit_speed = MODELS[model]["hit_speed"] if hit_speed is None else hit_speed
        if (
            isinstance(hit_speed, bool)
            or not isinstance(hit_speed, (int, float, np.floating, np.integer))
            or not float(hit_speed) > 0
        ):
            raise ValueError(f"hit_speed must be a number > 0 (m/s; inf: any), got {hit_speed!r}")
        s["hit_speed"] = float(hit_speed)
        # The policy sees the applied torques when they are part of the state: with activation
        # dynamics (the torque lags the action) or a torque-change cost (the last torque matters).
        s["observe_torque"] = s["activation_time"] > 0 or s["change_cost"] > 0
        # With the selection reward, whether the shown target is selected is part of the state.
        s["observe_selected"] = s["selection_bonus"] > 0
        s["shaping_gamma"] = _check_number(shaping_gamma, "shaping_gamma", 0, 1)
        if not isinstance(observe_width, (bool, np.bool_)):
            raise ValueError(f"observe_width must be True or False, got {observe_width!r}")
        s["observe_width"] = bool(observe_width)
        self.settings = np.array(tuple(s[name] for name in K.SETTINGS.names), dtype=K.SETTINGS)
        low, high = [OBS_LOW], [OBS_HIGH]
        if self.observe_torque:
            low.append(-_TORQUE_HIGH)
            high.append(_TORQUE_HIGH)
        if self.observe_selected:
            low.append(0 * _FLAG_HIGH)
            high.append(_FLAG_HIGH)
        if self.observe_width:
            low.append(0 * _WIDTH_HIGH)
            high.append(_WIDTH_HIGH)
        self.obs_low, self.obs_high = np.concatenate(low), np.concatenate(high)
        # What the step does beyond the thesis's task, decided once: draw motor noise, keep
        # the fingertip at the step's start (the slow-hit rule), shape the selection reward.
        self.noisy = s["signal_noise"] > 0 or s["constant_noise"] > 0
        self.slow_hits = s["hit_speed"] < math.inf
        self.shaped = s["selection_bonus"] > 0

        n = self.n = int(num_envs)
        # The arm of every environment: joint angles, velocities and torques, the shoulder's
        # torque and arm.Arm.observe, plain (N, k) arrays as arm.ArmBatch.advance takes them.
        self.q = np.zeros((n, 4))
        self.v = np.zeros((n, 4))
        self.tau = np.zeros((n, 4))
        self.torque = np.zeros((n, 3))
        self.segments = np.zeros((n, 21))
        # The controller (rl._kernels.CONTROLLER, read by activate), and each arm's motor noise
        # drawn in blocks from its generator (the next row to use: the record's `noise_row`).
        self.controller = np.zeros(n, dtype=K.CONTROLLER)
        self.noise = np.zeros((n, _NOISE_BLOCK if self.noisy else 1, 8))
        # The six 3CC-r models of every arm as flat (n * 6,) arrays, stepped in place by
        # threecc's kernel (see physics) under the target loads, with the step length of each.
        self._fatigue = threecc.State(np.zeros(6 * n), np.zeros(6 * n), np.full(6 * n, 100.0))
        self._fatigue_dt = np.array([self.dt])  # the kernel's form of one dt for all
        self.load = np.zeros((n, 6))
        # The task (rl._kernels.TASK, read by locate): clock, what is shown, selection; and
        # the arrays that grow with a longer schedule or a larger layout: the period
        # boundaries, the targets of every environment (the first `n_targets` rows), their
        # radii, and the order in which they are presented (the first `order_length` entries,
        # cycled).
        self.task = np.zeros(n, dtype=K.TASK)
        self.task["order_length"] = 1
        self.bounds = np.zeros((n, 2 * _PERIOD_CHUNK + 1))
        self.targets = np.zeros((n, N_TARGETS, 3))
        self.radii = np.zeros((n, N_TARGETS))
        self.order = np.zeros((n, N_TARGETS), dtype=np.int64)
        # Outputs of the last step: the observation, and per environment the target shown
        # during the step, the reward and its terms, the fingertip at its start (rl._kernels.STEP).
        self.obs = np.zeros((n, self.obs_low.size), dtype=np.float32)
        self.outputs = np.zeros(n, dtype=K.STEP)
        self.outputs["distance"] = np.nan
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
        # Into a fresh core (rl.snapshot.restore), a state that lacks some of its attributes
        # was saved by another layout of the core (older code): refuse it, rather than resume
        # from a mix of the saved state and the fresh one's.
        missing = set(self.__dict__) - set(state) - set(self._VIEWS)
        if missing:
            raise ValueError(
                f"the saved environment state has no {', '.join(sorted(missing))}: it was "
                "saved by another version of rl and cannot be restored by this one"
            )
        self.__dict__.update(state)
        self._make_views()

    def _make_views(self):
        self._load_flat = self.load.reshape(-1)
        self._active = self._fatigue.MA.reshape(self.n, 6)

    # ----------------------------------------------------------------- reset
    def _draw_circle(self, i, rng, options, anthropometry):
        """The ISO circle's target positions and widths: the zone, then amplitude and width,
        each drawn where `options` does not give it; with `within_reach`, drawn again until
        every target is within the arm's reach (as :func:`rl.layout.check_layout` has it)."""
        given = options.get("zone")
        lateral = self.lateral_offset
        if given is not None:
            # A given zone without a lateral offset takes the trained one (a range's middle).
            lateral = 0.5 * (lateral[0] + lateral[1]) if isinstance(lateral, tuple) else lateral
        fingertip = arm_pkg.fingertip_distances(anthropometry)
        for _ in range(_REACH_TRIES):
            if given is None:
                height = _draw(rng, self.zone_height)
                distance = _draw(rng, self.zone_distance)
                zone = Zone(height=height, distance=distance, lateral=_draw(rng, lateral))
            else:
                zone = Zone.coerce(given, lateral)
            amplitude = options.get("amplitude")
            amplitude = (
                _draw(rng, self.amplitude)
                if amplitude is None
                else _check_number(amplitude, "options['amplitude'] (m)", 0, low_open=True)
            )
            width = options.get("target_width")
            width = (
                _draw(rng, self.target_width, log=True)
                if width is None
                else _check_number(width, "options['target_width'] (m)", 0, low_open=True)
            )
            positions = target_positions(zone, amplitude)
            too_near, too_far = outside_reach(np.linalg.norm(positions, axis=1), width, fingertip)
            if given is not None or not self.within_reach or not (too_near.any() or too_far.any()):
                break
        else:
            raise ValueError(
                f"within_reach: no circle between {fingertip[0] + REACH_MARGIN:.3f} and "
                f"{fingertip[1] - REACH_MARGIN:.3f} m of the "
                f"shoulder in {_REACH_TRIES} draws; the zone ranges are out of reach of this body"
            )
        self.zone[i] = zone
        return positions, np.full(N_TARGETS, width)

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
            if self._body_spec is None:
                anthropometry = arm_pkg.Anthropometry.sample(rng, sex)
            else:
                anthropometry = self._body_spec.sample_person(rng, sex).anthropometry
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
        self.controller["mvt"][i] = (shoulder_mvt, shoulder_mvt, shoulder_mvt, elbow_mvt)

        # The targets: a layout given in the options, or the ISO 9241-9 circle in a zone.
        layout = options.get("targets")
        if layout is not None:
            clash = {"zone", "amplitude", "target_width", "switch_time", "first_target"}
            clash &= set(options)
            if clash:
                raise ValueError(f"options['targets'] replaces options {sorted(clash)}")
            if options.get("schedule") is None:
                raise ValueError("options['targets'] needs options['schedule'] (its timing)")
            positions, widths, order = _layout_targets(layout)
            self.zone[i] = None
        else:
            positions, widths = self._draw_circle(i, rng, options, anthropometry)
            order = None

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
            endless = False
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
            endless = True
        self.schedule[i] = schedule
        task = self.task
        task["endless"][i] = endless
        self._set_periods(i, periods)
        task["switch_time"][i] = switch
        if order is None:
            order = iso_sequence(first, N_TARGETS)
        self._set_targets(i, positions, widths, order)
        task["steps"][i] = 0
        task["period"][i] = 0
        task["done"][i] = False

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
        for name in ("activation", "applied", "previous"):
            self.controller[name][i] = 0.0
        if self.noisy:
            self._draw_noise(i)
        self.torque[i] = 0.0
        self.load[i] = 0.0
        arm.observe(self.q[i], self.v[i], self.segments[i])
        self._locate()
        task["shown"][i] = task["presentation"][i]
        task["selected"][i] = False
        task["potential"][i] = 0.0
        if not task["resting"][i]:
            d2 = float(np.sum((task["target"][i] - self.segments[i, 6:9]) ** 2))
            task["potential"][i] = math.exp(-d2 / self.tau_p**2)  # in units of the scale
        self._observe()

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

    def _set_targets(self, i, positions, widths, order):
        k, length = len(positions), len(order)
        if k > self.targets.shape[1]:
            grown = np.zeros((self.n, k, 3))
            grown[:, : self.targets.shape[1]] = self.targets
            self.targets = grown
            radii = np.zeros((self.n, k))
            radii[:, : self.radii.shape[1]] = self.radii
            self.radii = radii
        if length > self.order.shape[1]:
            grown = np.zeros((self.n, length), dtype=np.int64)
            grown[:, : self.order.shape[1]] = self.order
            self.order = grown
        self.targets[i] = 0.0
        self.targets[i, :k] = positions
        self.radii[i] = 0.0
        self.radii[i, :k] = 0.5 * np.asarray(widths)
        self.task["n_targets"][i] = k
        self.order[i, :length] = order
        self.task["order_length"][i] = length

    def _draw_noise(self, i):
        self.noise[i] = self.rngs[i].standard_normal(self.noise.shape[1:])
        self.controller["noise_row"][i] = 0

    def _set_periods(self, i, periods):
        needed = len(periods) + 1
        if needed > self.bounds.shape[1]:
            grown = np.zeros((self.n, needed))
            grown[:, : self.bounds.shape[1]] = self.bounds
            self.bounds = grown
        self.bounds[i, 0] = 0.0
        self.bounds[i, 1:needed] = np.cumsum(periods)
        self.task["n_periods"][i] = len(periods)

    def _extend(self):
        # Endless training schedules: draw more periods before the last one is reached.
        task = self.task
        for i in np.flatnonzero(task["endless"] & (task["n_periods"] - task["period"] <= 1)):
            start = task["n_periods"][i]
            periods = np.diff(self.bounds[i, : start + 1]).tolist()
            # Keep the parity: an even count, so the next drawn period is a pointing one.
            periods += sample_periods(self.rngs[i], 2 * _PERIOD_CHUNK)
            self._set_periods(i, periods)

    def _locate(self):
        low = K.locate(self.task, self.settings, self.bounds, self.order, self.targets, self.radii)
        if low and self.task["endless"].any():
            self._extend()

    def _observe(self):
        K.observe(
            self.segments,
            self.task,
            self.controller,
            self.settings,
            self.obs_low,
            self.obs_high,
            self.obs,
        )

    # ------------------------------------------------------------------ step
    def step(self, action: np.ndarray) -> None:
        """Advance every environment by one control period under `action` (N, 4) float64.

        The stages, in order: the controller (:meth:`control`), the arm physics and the 3CC-r
        models (:meth:`physics`), the reward of the target shown during the step
        (:meth:`score`), then the clock, the next step's target and the observation
        (:meth:`advance_clock`). Raises ValueError, before anything changes, if `action` holds
        NaN or infinite values.
        """
        self.control(action)
        self.physics()
        self.score()
        self.advance_clock()

    def control(self, action: np.ndarray) -> None:
        """Joint torques of the step from the action: noise and activation dynamics."""
        if self.noisy:
            spent = np.flatnonzero(self.controller["noise_row"] >= self.noise.shape[1])
            for i in spent:
                self._draw_noise(i)
        ok = K.activate(action, self.noise, self.controller, self.settings, self.tau)
        if not ok:
            raise ValueError("action must be finite (no NaN or inf); values are clipped to [-1, 1]")

    def physics(self) -> None:
        """All arms' `substeps` physics steps, their shoulder torque and load, the 3CC-r step."""
        if self.slow_hits:  # only the slow-arrival rule needs the step's start
            self.outputs["fingertip_before"] = self.segments[:, 6:9]
        # The torque the shoulder muscles exert in world axes (RNEA at the acceleration the
        # muscle torques alone produce, so the passive damping and the joint stops, ligament and
        # bone, stay out of the effort) and Arm.observe, at the end of the step.
        self._batch.advance(
            self.q, self.v, self.tau, self.h, self.substeps, self.torque, self.segments
        )
        K.split_load(self.torque, self.controller, self.load)
        # threecc's step kernel directly, in place (threecc.step would also check and convert
        # its arguments and allocate the new state every step). The kernel validates loads and
        # states as threecc.step does, before writing.
        MA, MF, MR = self._fatigue
        status, bad = threecc_kernels.step_many(
            MA, MF, MR, self._load_flat, self._fatigue_dt, *self._fatigue_constants, MA, MF, MR
        )
        if status != threecc_kernels.OK:
            raise ValueError(
                f"fatigue of arm {bad // 6}, model {bad % 6}: "
                + _step_error(status, MA[bad], MF[bad], MR[bad], self._load_flat[bad], self.dt)
            )

    def score(self) -> None:
        """The reward and its terms, for the target shown during the step (in `outputs`)."""
        out = self.outputs
        K.effort(self.torque, self.load, self._active, self.controller, self.settings, out)
        K.reward(self.segments[:, 6:9], self.controller, self.task, self.settings, out)

    def advance_clock(self) -> None:
        """One step on the clock, the target of the next step, `done`, the observation."""
        self.task["steps"] += 1
        self._locate()
        if self.shaped:
            K.shape(self.segments[:, 6:9], self.task, self.settings, self.outputs)
        self._observe()

    @property
    def fatigue(self) -> threecc.State:
        """The 3CC-r compartments of every arm, (N, 6) views, %MVC."""
        n = self.n
        return threecc.State(*(c.reshape(n, 6) for c in self._fatigue))

    def info(self, i: int) -> dict:
        """The `info` of environment `i` after a step (copies)."""
        # .tolist(), .item() and slices of the flat 3CC-r arrays: the cheapest way to fresh
        # Python objects (this dict is built every step). The record as a list is its values
        # in field order (the info fields first: zip stops after them), its array fields as
        # views, copied here.
        info = dict(zip(K.INFO_FIELDS, self.outputs[i : i + 1].tolist()[0], strict=False))
        for name in _INFO_ARRAYS:
            info[name] = info[name].copy()
        MA, MF, MR = self._fatigue
        j = 6 * i
        info["time"] = self.task["steps"].item(i) * self.dt
        info["shoulder_torque"] = self.torque[i].copy()
        info["target_load"] = self.load[i].copy()
        info["fatigue"] = threecc.State(
            MA[j : j + 6].copy(), MF[j : j + 6].copy(), MR[j : j + 6].copy()
        )
        info["selected"] = self.task["selected"].item(i)
        info["applied_torque"] = self.controller["applied"][i].copy()
        info["fingertip"] = self.segments[i, 6:9].copy()
        info["q"] = self.q[i].copy()
        info["v"] = self.v[i].copy()
        return info
