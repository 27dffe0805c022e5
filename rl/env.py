"""`PointingEnv`: the ISO 9241-9 mid-air pointing task on the simulated arm (Gymnasium)."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import threecc
from rl._core import PointingCore
from rl._render import ready_renderer

ACTION_SIZE = 4


def check_action(action, shape: tuple[int, ...]) -> np.ndarray:
    """`action` as a float64 array of `shape`, or ValueError (the step checks finiteness)."""
    a = np.asarray(action, dtype=np.float64)
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape}, got {a.shape}")
    return a


class PointingEnv(gym.Env):
    r"""Mid-air pointing with a simulated arm: ISO 9241-9 targets, rests and shoulder fatigue.

    The class docstring follows Gymnasium's environment pages (``pendulum.py``,
    ``reacher_v5.py``): description, spaces, rewards, starting state, episode end,
    arguments, version history.

    .. rubric:: Description

    A 4-DOF arm (three shoulder rotations and elbow flexion, rigid wrist; :class:`arm.Arm`)
    points at targets in front of the right shoulder, as in the thesis "In Silico User
    Testing for Mid-Air Interactions with Deep Reinforcement Learning" (Cheema et al., CHI
    2020, doi:10.1145/3313831.3376701). Seven targets of 10 cm width lie on a circle of
    30 cm diameter (the ISO 9241-9 amplitude: ID = log2(30/10 + 1) = 2 bits) in the vertical
    plane ``x = distance``, centred ``height`` above and ``lateral`` to the left of the
    shoulder (:class:`rl.Zone`). Targets light up in the ISO 9241-9 reciprocal order
    (0, 4, 1, 5, 2, 6, 3, ...: each movement goes nearly across the circle) and switch every
    ``switch_time`` seconds; a hit is the fingertip inside the target sphere. Pointing periods
    alternate with rests without a target (:class:`rl.Schedule`). Six 3CC-r models
    (:func:`threecc.step`) track the shoulder: each world axis of the shoulder torque is split
    into a positive and a negative direction (:meth:`arm.Arm.target_load`).

    Two simulated users (``model``): ``"thesis"`` is the thesis's task exactly (the action is
    the joint torque; the reward below without the costs). ``"human"``, the default, adds what
    makes the motion a person's, each measured against Jang et al.'s recorded person in
    ``docs/pointing_agent.rst``: first-order activation dynamics between the action and the
    torque, signal-dependent motor noise, a control cost on all four joints and a torque-change
    cost. Any of its keyword arguments below overrides the model's value. A layout of any
    targets (positions, sizes, order) replaces the ISO circle through ``options["targets"]``.

    The world frame has its origin at the right shoulder joint, x forward, y to the person's
    left, z up (metres). Time advances in control periods of ``dt`` seconds; the action is
    held for the period while the arm's forward dynamics (:meth:`arm.Arm.step`, computed by
    :class:`arm.ArmBatch`) run ``substeps`` times. A target appearing or disappearing takes
    effect at the next control step.

    .. rubric:: Action Space

    ``Box(-1, 1, (4,), float32)``: joint torques as fractions of the maximum voluntary torque
    (MVT), clipped to [-1, 1] (so capped at the MVTs).

    ===  ==============================================  ===  ===  ============
    Num  Action                                          Min  Max  Unit
    ===  ==============================================  ===  ===  ============
    0    torque of shoulder joint 1 (right_shoulder_Z)   -1   1    shoulder MVT
    1    torque of shoulder joint 2 (right_shoulder_X)   -1   1    shoulder MVT
    2    torque of shoulder joint 3 (right_shoulder_Y)   -1   1    shoulder MVT
    3    elbow flexion torque (right_elbow_Z)            -1   1    elbow MVT
    ===  ==============================================  ===  ===  ============

    .. rubric:: Observation Space

    ``Box(low, high, (26,), float32)`` for ``model="thesis"``, thesis §4.4.1; world axes,
    values clipped to the bounds (which the arm does not reach in normal use). The lower arm
    is the forearm with the rigid hand. After these 26 come, in this order: the four applied
    joint torques (fractions of the MVTs, -1 to 1) with activation dynamics or a
    torque-change cost (the human-like default: 30 in all), the selection flag (0 or 1)
    with ``selection_bonus``, and the shown target's width (m, 0 to 2; 0 while resting) with
    ``observe_width``.

    =====  ====================================================  ====  ===  =====
    Num    Observation                                           Min   Max  Unit
    =====  ====================================================  ====  ===  =====
    0-2    elbow position relative to the shoulder (x, y, z)     -1.5  1.5  m
    3-5    wrist position relative to the shoulder               -1.5  1.5  m
    6-8    fingertip position relative to the shoulder           -1.5  1.5  m
    9-11   linear velocity of the upper arm's centre of mass     -20   20   m/s
    12-14  linear velocity of the lower arm's centre of mass     -20   20   m/s
    15-17  angular velocity of the upper arm                     -60   60   rad/s
    18-20  angular velocity of the lower arm                     -60   60   rad/s
    21-23  target minus fingertip (zero while resting)           -3    3    m
    24     target switch time of the episode                     0     60   s
    25     rest flag (1 while resting, else 0)                   0     1
    =====  ====================================================  ====  ===  =====

    The observation returned by :meth:`step` shows the target of the *next* control step.

    .. rubric:: Rewards

    Thesis eqs. 4.5-4.7, for the target shown during the step and the state at its end:

    .. math::

        \rho = 0.01\,(\omega_P \rho_P + \omega_F \rho_F),\qquad
        \rho_P = \begin{cases} 1 & \text{hit } (d \le 0.05\,\mathrm{m})\\
                 e^{-d^2/\tau_P^2} & \text{otherwise}\end{cases},\qquad
        \rho_F = e^{-E^2/\tau_F^2}

    with :math:`d = \lVert p_\text{target} - p_\text{finger}\rVert` and :math:`\rho_P = 0`
    while resting (no pointing term). The effort :math:`E` is, for ``effort="3cc-r"``, the
    cumulative :math:`E_C = \lVert M_A/100 - TL/100\rVert` over the six 3CC-r models
    (:math:`M_A` after the step, :math:`TL` the target load of the step, both in %MVC) and,
    for ``effort="instantaneous"``, :math:`E_I = \lVert T\rVert / T_\text{max}` (shoulder torque
    over the shoulder MVT). ``tau_f = 0`` means the limit :math:`\tau_F \to 0^+`
    (:math:`\rho_F` is 1 at zero effort, else 0). The shoulder torque :math:`T` is the one
    the muscles exert: the action's joint torques as a world-axis vector (RNEA at the
    acceleration they alone produce, :meth:`arm.Arm.shoulder_torque`), without the passive
    damping or the joint stops, at the end of the step.

    The human-like model subtracts two costs of the applied joint torques ``u`` (fractions of
    the MVTs, four joints, ``u⁻`` those of the previous step):

    .. math::

        \rho \mathrel{-}= c_u\,\overline{u_j^2} + c_\Delta\,\overline{(u_j - u_j^-)^2}

    (``control_cost`` and ``change_cost``; the mean is over the joints; the minimum
    torque-change model of reaching, Uno, Kawato & Suzuki 1989). ``hit_speed`` counts a hit
    only when the fingertip moved at most that fast over the step; with ``selection_bonus``
    B > 0 the pointing term pays B once per presentation, at its first hit, plus the
    potential-based shaping :math:`\gamma\Phi' - \Phi`, :math:`\Phi = B e^{-d^2/\tau_P^2}`
    (Ng, Harada & Russell 1999), instead of :math:`\rho_P` at every step. ``info`` reports
    ``cost_control``, ``cost_change``, ``reward_shaping``, ``selected`` and
    ``applied_torque``.

    .. rubric:: Starting State

    Unless fixed by ``options``: an agent drawn by :meth:`arm.Anthropometry.sample` (sex
    male or female with equal probability, or the ``sex`` argument), a zone with height
    U(-0.40, 0.20) m and distance U(0.10, 0.70) m, switch time U(1, 2) s, first target
    uniform on 0-6, pointing periods U(30, 90) s and rests from {5, 10, 15, 20} s drawn
    without end (thesis Table 4.1), the random initial fatigue of thesis §4.5.1 (per
    shoulder axis a uniform load in [-T_max, T_max] held for U(0, 180) s from rest, via
    :func:`threecc.step`), and the arm hanging still (the model's neutral configuration) with
    each joint angle jittered by U(-0.05, 0.05) rad within its limits. Every draw comes from
    ``self.np_random``, in that order.

    ``reset(options=...)`` keys (unknown keys raise ``ValueError``):

    - ``"zone"``: a :class:`rl.Zone`, ``{"height": ..., "distance": ..., "lateral": ...}``
      or ``(height, distance)``, m;
    - ``"targets"``: any layout instead of the ISO circle, ``{"positions": (K, 3) m,
      "widths": (K,) m, "order": target indices presented one after the other, cycled in
      every pointing period}`` (world frame); needs ``"schedule"`` for the timing (its
      ``first_target`` is then unused); :class:`rl.Layout` files produce it;
    - ``"amplitude"``, ``"target_width"`` (m): fix the ISO circle's size for this episode;
    - ``"schedule"``: a :class:`rl.Schedule`, a dict of its fields, or ``"G1"`` / ``"G2"``
      for the thesis's evaluation protocol (:meth:`rl.Schedule.protocol`); the episode is
      truncated when it is over;
    - ``"switch_time"`` (s), ``"first_target"`` (0-6): fix these in the random schedule;
    - ``"anthropometry"``: an :class:`arm.Anthropometry`; or ``"sex"``: ``"male"`` /
      ``"female"`` for a drawn agent;
    - ``"initial_fatigue"``: ``"random"``, ``"rest"`` or a :class:`threecc.State` of six
      models (%MVC);
    - ``"q"``, ``"v"``: initial joint angles (rad, within the limits) and velocities (rad/s).

    .. rubric:: Episode End

    No termination. Truncation after ``max_episode_steps`` control steps (3000 from the
    registration: 150 s at the default ``dt``, a pointing period, its rest and the return to
    pointing; see ``rl.vector.MAX_EPISODE_STEPS``), and at the end of a schedule given in
    ``options`` (the evaluation protocol lasts 290 s: pass ``max_episode_steps=5800`` to
    :func:`gymnasium.make`, or use the class directly).

    .. rubric:: Info

    Every step: ``distance`` (fingertip to the target of the step, m; NaN while resting),
    ``hit`` (bool), ``resting`` (bool), ``target`` (3,) m and ``target_index`` (-1 while
    resting), ``time`` (s, at the end of the step), ``shoulder_torque`` (3,) N·m in world
    axes, ``target_load`` (6,) %MVC, ``fatigue`` (:class:`threecc.State` of six arrays, after
    the step), ``effort`` (E above), ``reward_pointing`` (ρ_P), ``reward_fatigue`` (ρ_F),
    ``fingertip`` (3,) m, ``q`` and ``v`` (4,) (joint angles, rad, and velocities, rad/s).
    :meth:`reset` returns the agent, zone, schedule and switch time, the initial fatigue,
    ``q``, ``v``, ``fingertip`` and the first target.

    Parameters
    ----------
    effort : {"3cc-r", "instantaneous"}, default "3cc-r"
        Effort model of the reward.
    tau_f : float, optional
        τ_F >= 0; default 0.1 for 3CC-r (the thesis's best) and 0.17 for instantaneous
        effort (the middle of the thesis's sweet spot 0.16-0.18).
    tau_p : float, default 0.15
        τ_P, m (> 0).
    tau_p_per_width : float, default 0
        k >= 0: τ_P is k times the shown target's width instead of `tau_p` (k = 1.5 gives
        the thesis's 0.15 m for its 10 cm targets), so that being near a 2 cm target pays
        as little as being equally far, in widths, from a 20 cm one; 0: `tau_p`.
    hit_bonus : float, default 0
        b >= 0: a hit pays :math:`\rho_P = 1 + b` instead of 1, so that entering a small
        target pays more than hovering next to it (where :math:`\rho_P` is nearly 1 too).
    omega_p, omega_f : float, default 100 and 0.01
        Weights ω_P and ω_F (>= 0), thesis §4.4.3.
    dt : float, default 0.05
        Control period, s (> 0, at most 10). Why 0.05 s (20 Hz): the arm is fast (the
        humeral rotation has under 0.05 kg·m² of inertia, so a tenth of the shoulder MVT
        turns it at over 100 rad/s²) and a torque held for 0.1 s is too coarse to steer it:
        an operational-space PD controller that reaches 10 of 10 targets in a median 0.35 s
        at 20 Hz reaches almost none at 10 Hz (``test_control_period_and_substeps`` in
        ``tests/rl/test_env.py``). 20 Hz leaves 26 decisions per target at the 1.3 s switch
        time, 2.5 times fewer than a decision per step of the thesis's 50 Hz physics, which
        shortens PPO's credit assignment.
    substeps : int, default 4
        Physics steps (:meth:`arm.Arm.step`: semi-implicit Euler with inelastic joint stops,
        run for all arms at once by :class:`arm.ArmBatch`) per control period: 12.5 ms each
        (80 Hz). Semi-implicit Euler overshoots the
        displacement under a held torque by ``1/substeps`` in the first period, so with one
        or two sub-steps the arm answers a torque up to twice as strongly as it should and
        the stiff PD controller above goes unstable; from four on, its reach times,
        distances and fatigue agree with 40 sub-steps to 0.05 s, 2 mm and 3 %. The cost of a
        sub-step per arm is measured by ``benchmarks/bench_arm.py``.
    fatigue_params : threecc.Params, optional
        3CC-r parameters; default ``threecc.Params.preset("cheema2020")``.
    sex : {None, "male", "female"}, default None
        Sex of the drawn agents; None draws it with equal probability.
    random_initial_fatigue : bool, default True
        Draw the initial fatigue (thesis §4.5.1); False starts rested.
    lateral_offset : float or (low, high), default 0.0
        Lateral position (m, +y to the left) of drawn zones' centres; a pair draws it per
        episode (uniform, after the distance). A zone given in ``reset``'s options without
        a lateral position takes this one, or the middle of its range.
    zone_height, zone_distance : float or (low, high), default (-0.40, 0.20) and (0.10, 0.70)
        Height above and distance in front of the shoulder (m) of drawn zones' centres,
        uniform per episode (the thesis's Table 4.1 by default).
    within_reach : bool, default False
        Draw the zone (and amplitude and width) again until every target can be reached as
        :func:`rl.layout.check_layout` has it: its near edge within the arm's length and its
        far edge beyond the nearest the fingertip comes (elbow at its stop,
        :func:`arm.fingertip_distances`), each with :data:`rl.layout.REACH_MARGIN` to spare.
        The thesis's training keeps the targets it cannot reach.
    bodies : str, default "thesis"
        The agents' bodies: ``"thesis"``, the thesis's distribution
        (:meth:`arm.Anthropometry.sample`: an 80 kg or 65 kg person of fixed segment lengths),
        or a distribution of :mod:`arm.population`, ``"male:F,stature=...,mass=..."`` (the
        fraction of men, stature and body mass as percentiles or values, segment lengths and
        masses by de Leva: :func:`arm.population.body_distribution`), one person drawn per
        episode.
    joint_damping : float, optional
        Passive viscous damping of every joint, N·m·s/rad (>= 0); default the arm's (0.05:
        a relaxed arm then swings for about a minute before it hangs still). The damping is
        explicit in each 12.5 ms sub-step: from about 0.7 the light humeral rotation of a
        straight arm oscillates with growing amplitude (a falling arm reaches 100 rad/s at
        0.7, 290 rad/s at 1.0; 4 rad/s at 0.6).
    joint_limits : {"anatomical", "model"}, default "anatomical"
        The arm's joint stops: :data:`arm.ANATOMICAL_LIMITS` (a person's range of motion) or
        the human model's own. With the model's, whose shoulder angles have a second set for
        most postures, one in three training seeds learned to hold all three shoulder joints
        against their stops (flexion and rotation at 180°) and pointed poorly.
    amplitude, target_width : float or (low, high), default 0.30 and 0.10
        Circle diameter and target diameter, m; a pair draws them per episode (amplitude
        uniform, width log-uniform), right after the zone. ``reset(options=...)`` may fix
        them (``"amplitude"``, ``"target_width"``).
    model : {"human", "thesis"}, default "human"
        The simulated user's configuration (:data:`rl.MODELS`); the keywords below
        override its values.
    activation_time, deactivation_time : float, optional
        Time constants (s) of the first-order activation dynamics (Thelen 2003): the applied
        torque ``u`` follows the action ``a`` as ``du/dt = (a - u) / τ``, with the first
        while ``|u|`` rises and the second while it falls; solved exactly over the control
        period, whose applied torque is u's mean. Both 0: the action is the torque.
    signal_noise, constant_noise : float, optional
        Standard deviations of the motor noise added to the action each step, as a fraction
        of ``|a|`` and of the MVT (van Beers, Haggard & Wolpert 2004), drawn from the
        environment's generator.
    control_cost, change_cost : float, optional
        Weights :math:`c_u` and :math:`c_\Delta` of the costs above (>= 0).
    hit_speed : float, optional
        Largest mean fingertip speed over a step (m/s) at which being inside the target
        counts as a hit; ``inf``: any.
    selection_bonus : float, optional
        B above; 0 keeps the thesis's per-step pointing term.
    shaping_gamma : float, default 0.99
        γ of the shaping, which should be the learner's discount.
    observe_width : bool, default False
        Append the shown target's width (m, 0 while resting) to the observation, so that a
        policy trained over target sizes can tell a 2 cm target from a 20 cm one.
    render_mode : {None, "rgb_array"}
        ``"rgb_array"``: :meth:`render` returns a matplotlib 3-D view of arm and targets
        (:func:`rl.record_episode` writes an episode to GIF or MP4).

    Raises
    ------
    ValueError
        For an argument out of range (the message names it); from :meth:`reset` for an
        unknown or invalid option; from :meth:`step` for an action of the wrong shape or
        with NaN or infinite values.

    Notes
    -----
    Version history: v0, the first version; the human-like model became the default within
    v0 (``model="thesis"`` reproduces the earlier environment to the bit).

    Examples
    --------
    >>> import gymnasium as gym
    >>> import numpy as np
    >>> import rl
    >>> env = gym.make("rl/MidAirPointing-v0", effort="3cc-r", tau_f=0.1)
    >>> obs, info = env.reset(seed=0, options={"schedule": "G1", "zone": (0.0, 0.4)})
    >>> obs.shape, info["switch_time"]  # the human-like user also observes its torques
    ((30,), 1.3)
    >>> obs, reward, terminated, truncated, info = env.step(np.zeros(4, dtype=np.float32))
    >>> info["resting"], bool(info["distance"] > 0.05)
    (False, True)
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, *, render_mode: str | None = None, **kwargs: Any):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        # The keywords are PointingCore's, documented above (one list, checked there).
        self._core = PointingCore(1, **kwargs)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": 1.0 / self._core.dt}
        self.observation_space = spaces.Box(
            self._core.obs_low, self._core.obs_high, dtype=np.float32
        )
        self.action_space = spaces.Box(-1.0, 1.0, (ACTION_SIZE,), dtype=np.float32)
        self._action = np.zeros((1, ACTION_SIZE))
        self._renderer = None

    @property
    def effort(self) -> str:
        """The effort model, ``"3cc-r"`` or ``"instantaneous"``."""
        return self._core.effort

    @property
    def tau_f(self) -> float:
        """τ_F of the reward."""
        return self._core.tau_f

    @property
    def dt(self) -> float:
        """Control period, s."""
        return self._core.dt

    @property
    def arm(self):
        """The :class:`arm.Arm` of the current episode (None before the first reset)."""
        return self._core.arms[0]

    @property
    def zone(self):
        """The :class:`rl.Zone` of the current episode."""
        return self._core.zone[0]

    @property
    def targets(self) -> np.ndarray:
        """Positions of the targets of the current episode, shape (K, 3), m (seven on the
        ISO 9241-9 circle unless ``options["targets"]`` gave others)."""
        core = self._core
        return core.targets[0, : core.task["n_targets"][0]].copy()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode; `options` can fix any random draw (see the class docstring).

        Parameters
        ----------
        seed : int, optional
            Seeds ``self.np_random`` (gymnasium's convention); otherwise its stream goes on.
        options : dict, optional
            ``zone``, ``targets``, ``amplitude``, ``target_width``, ``schedule``,
            ``switch_time``, ``first_target``, ``anthropometry``, ``sex``,
            ``initial_fatigue``, ``q``, ``v``.

        Returns
        -------
        observation : ndarray, shape ``observation_space.shape``, float32
        info : dict
            The episode's agent, zone, schedule and switch time, the initial fatigue,
            ``q``, ``v``, ``fingertip`` and the first target.

        Raises
        ------
        ValueError
            For an unknown option or an invalid value; the message names the option.
        """
        super().reset(seed=seed)
        core = self._core
        core.reset(0, self.np_random, options)
        MA, MF, MR = core.fatigue
        task = core.task
        info = {
            "resting": bool(task["resting"][0]),
            "target": task["target"][0].copy(),
            "target_index": int(task["target_index"][0]),
            "time": 0.0,
            "fatigue": threecc.State(MA[0].copy(), MF[0].copy(), MR[0].copy()),
            "fingertip": core.segments[0, 6:9].copy(),
            "q": core.q[0].copy(),
            "v": core.v[0].copy(),
            "anthropometry": core.anthropometry[0],
            "zone": core.zone[0],
            "schedule": core.schedule[0],
            "switch_time": float(task["switch_time"][0]),
        }
        return core.obs[0].copy(), info

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Hold `action` for one control period.

        Parameters
        ----------
        action : array_like, shape (4,)
            Joint torques as fractions of the MVTs; clipped to [-1, 1].

        Returns
        -------
        observation : ndarray, shape ``observation_space.shape``, float32
            Showing the target of the next step.
        reward : float
        terminated : bool
            Always False.
        truncated : bool
            True when a schedule given in the options is over.
        info : dict
            See the class docstring.

        Raises
        ------
        ValueError
            If `action` does not have shape (4,) or holds NaN or infinite values.
        gymnasium.error.ResetNeeded
            Before the first :meth:`reset`.
        """
        core = self._core
        if core.arms[0] is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        self._action[0] = check_action(action, (ACTION_SIZE,))
        core.step(self._action)
        truncated = bool(core.task["done"][0])
        return core.obs[0].copy(), core.outputs["reward"].item(0), False, truncated, core.info(0)

    def render(self):
        """The current frame as an RGB array (H, W, 3) uint8, for ``render_mode="rgb_array"``.

        A matplotlib 3-D view of the arm, a sketch of the body, the seven targets and the
        current one (red, green on a hit), titled with the time and the largest M_F.
        Without a render mode it warns and returns None.
        """
        self._renderer = ready_renderer(self.render_mode, self._core, self._renderer)
        if self._renderer is None:
            return None
        return self._renderer.draw(self._core, 0)

    def close(self):
        """Release the renderer's figure."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
