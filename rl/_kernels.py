"""Compiled per-step kernels of the pointing task: controller, schedule, reward and observation.

Each kernel handles all N environments in one call, so the single environment and the batched
one run the same code and the Python overhead per step does not grow with the task's logic.
:meth:`rl._core.PointingCore.step` calls them as named stages: :func:`activate` (action to joint
torque), the arm physics and the 3CC-r step, :func:`effort` and :func:`reward`, :func:`locate`
(the task clock), :func:`shape` and :func:`observe`. The kernels take the state as records,
NumPy structured arrays whose fields they read and write by name (``task[i].target``): the
core's settings (:data:`SETTINGS`, 0-d), each environment's task (:data:`TASK`) and controller
(:data:`CONTROLLER`), and what a step yields (:data:`STEP`). The arm's state and outputs, the
3CC-r loads and the arrays that grow (period boundaries, targets, order) are plain C-contiguous
float64 arrays (int64 for the order); every kernel loops over the first axis.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Effort models, as codes for the kernels.
EFFORT_3CCR, EFFORT_INSTANTANEOUS = 0, 1
#: Slack on period and switch boundaries (s): absorbs the rounding of ``step * dt``.
TIME_EPS = 1e-9
#: Size of the thesis's observation vector (§4.4.1); the human-like controller appends the four
#: applied joint torques (fractions of the MVTs).
OBS_SIZE = 26
NJ = 4
#: Bound on the presentations of one pointing period, for numbering them (a period of a day at
#: a switch every 0.1 s has under a million).
PRESENTATIONS_PER_PERIOD = 1 << 32

#: The core's settings that the kernels read, one record (a 0-d array; :class:`rl.PointingEnv`
#: documents each): the field names are :class:`rl._core.PointingCore`'s read-only attributes of
#: the same meaning. The reward's (:func:`reward`, :func:`shape`), the controller's
#: (:func:`activate`), the effort model and the observation's options (:func:`observe`).
SETTINGS = np.dtype(
    [
        ("tau_p", np.float64),  # m
        ("tau_p_per_width", np.float64),
        ("hit_bonus", np.float64),
        ("tau_f", np.float64),
        ("omega_p", np.float64),
        ("omega_f", np.float64),
        ("control_cost", np.float64),
        ("change_cost", np.float64),
        ("hit_speed", np.float64),  # m/s; inf: any speed
        ("selection_bonus", np.float64),
        ("shaping_gamma", np.float64),
        ("activation_time", np.float64),  # s
        ("deactivation_time", np.float64),  # s
        ("signal_noise", np.float64),
        ("constant_noise", np.float64),
        ("dt", np.float64),  # s, the control period
        ("effort_mode", np.int64),  # EFFORT_3CCR or EFFORT_INSTANTANEOUS
        ("observe_torque", np.bool_),
        ("observe_selected", np.bool_),
        ("observe_width", np.bool_),
    ],
    align=True,
)
#: One environment's task (the record of a structured array of shape (N,)), read and written by
#: :func:`locate` and :func:`shape`: the clock and the schedule's length (the period boundaries,
#: the targets and their order are arrays of their own, they grow), what is shown at the
#: current step, and the selection reward's state.
TASK = np.dtype(
    [
        ("steps", np.int64),  # control steps taken
        ("period", np.int64),  # current period (n_periods once the schedule is over)
        ("n_periods", np.int64),  # periods in the boundaries
        ("endless", np.bool_),  # the random training schedule, extended as it runs
        ("done", np.bool_),  # a schedule given in the options is over
        ("switch_time", np.float64),  # s
        ("n_targets", np.int64),  # targets of the layout (rows of `targets`)
        ("order_length", np.int64),  # entries of `order`, cycled
        ("target", np.float64, (3,)),  # shown target's centre, m; zeros while resting
        ("radius", np.float64),  # its radius, m; 0 while resting
        ("resting", np.bool_),
        ("target_index", np.int64),  # -1 while resting
        ("presentation", np.int64),  # changes with each presentation of a target; -1 resting
        ("shown", np.int64),  # the presentation whose selection `selected` holds
        ("selected", np.bool_),  # the shown target has been selected
        ("potential", np.float64),  # the shaping potential of the state
    ],
    align=True,
)
#: One environment's controller (the record of a structured array of shape (N,)), read and
#: written by :func:`activate`: the joints' MVTs (N·m; the first, the shoulder's, is T_max of
#: the effort), the activation state, the torques applied in the last and the previous step
#: (fractions of the MVTs), and the next row of the motor noise to use.
CONTROLLER = np.dtype(
    [
        ("mvt", np.float64, (NJ,)),
        ("activation", np.float64, (NJ,)),
        ("applied", np.float64, (NJ,)),
        ("previous", np.float64, (NJ,)),
        ("noise_row", np.int64),
    ],
    align=True,
)
#: What one step yields per environment that is also an entry of the step's ``info``, under the
#: same name: the target shown during the step (:func:`locate`; position m, index -1 while
#: resting), the effort (:func:`effort`), the fingertip's distance to the target (m, NaN while
#: resting), the hit, the reward's terms (:func:`reward`) and the shaping (:func:`shape`).
_INFO_FIELDS = [
    ("distance", np.float64),
    ("hit", np.bool_),
    ("resting", np.bool_),
    ("target", np.float64, (3,)),
    ("target_index", np.int64),
    ("effort", np.float64),
    ("reward_pointing", np.float64),  # ρ_P
    ("reward_fatigue", np.float64),  # ρ_F
    ("cost_control", np.float64),
    ("cost_change", np.float64),
    ("reward_shaping", np.float64),
]
#: The fields of :data:`STEP` that are ``info`` entries of the same name, in order (the first).
INFO_FIELDS = tuple(field[0] for field in _INFO_FIELDS)
#: One environment's step (the record of a structured array of shape (N,)): the ``info``
#: entries, then the reward, the shown target's radius (m; 0 while resting) and the fingertip at
#: the step's start (m; written only under the slow-hit rule, a finite ``hit_speed``).
STEP = np.dtype(
    [
        *_INFO_FIELDS,
        ("reward", np.float64),
        ("radius", np.float64),
        ("fingertip_before", np.float64, (3,)),
    ],
    align=True,
)


@njit(cache=True)
def locate(task, settings, bounds, order, targets, radii):
    """Target shown at time ``steps * dt`` in each environment, into `task` (:data:`TASK` (N,)).

    Advances ``period`` (to ``n_periods`` once the schedule is over) and sets ``done`` (over,
    and not ``endless``), ``target``, ``radius`` (zeros while resting), ``resting``,
    ``target_index`` (-1 while resting) and ``presentation``, a number that changes with each
    presentation of a target (``PRESENTATIONS_PER_PERIOD * period + j``; -1 while resting).

    Parameters
    ----------
    task : :data:`TASK` (N,)
        Reads ``steps``, ``n_periods``, ``endless``, ``switch_time`` (s) and the layout's
        ``order_length``; the target ``j`` of a pointing period, counted from its start in
        switch times, is ``order[i, j % order_length]``.
    settings : :data:`SETTINGS` (0-d)
        Its ``dt``, the control period (s).
    bounds : (N, C + 1)
        Period boundaries, s: period ``p`` runs from ``bounds[p]`` to ``bounds[p + 1]``;
        even ``p`` point, odd ``p`` rest.
    order : int64 (N, L)
        The targets presented one after the other in every pointing period (the first
        ``order_length`` entries, cycled): the ISO 9241-9 reciprocal order by default.
    targets, radii : (N, K, 3), (N, K)
        Target centres, m, and radii (half the widths), m.

    Returns
    -------
    int
        Number of environments whose schedule has at most one period left (the caller extends
        the endless training schedules).
    """
    dt = settings[()].dt
    n = task.shape[0]
    low = 0
    for i in range(n):
        s = task[i]
        t = s.steps * dt
        p = s.period
        while p < s.n_periods and t >= bounds[i, p + 1] - TIME_EPS:
            p += 1
        s.period = p
        s.done = p >= s.n_periods and not s.endless
        if s.n_periods - p <= 1:
            low += 1
        if p < s.n_periods and p % 2 == 0:
            j = int(np.floor((t - bounds[i, p]) / s.switch_time + TIME_EPS))
            idx = order[i, j % s.order_length]
            s.target_index = idx
            s.presentation = PRESENTATIONS_PER_PERIOD * p + j
            s.resting = False
            s.radius = radii[i, idx]
            for c in range(3):
                s.target[c] = targets[i, idx, c]
        else:
            s.target_index = -1
            s.presentation = -1
            s.resting = True
            s.radius = 0.0
            for c in range(3):
                s.target[c] = 0.0
    return low


@njit(cache=True)
def activate(action, noise, controller, settings, tau):
    """Joint torques of one control period from the action (N, 4): noise, then activation.

    Per joint: the action clipped to [-1, 1] (fractions of the MVT) gets motor noise,
    ``a' = a + signal_noise·|a|·ε₁ + constant_noise·ε₂`` (ε standard normal, read from
    ``noise[i, noise_row]``, whose row advances; signal-dependent and constant noise as in
    van Beers et al. 2004), clipped again (no more than the MVT). The activation ``u``
    follows ``du/dt = (a' - u) / τ`` with ``τ = activation_time`` while ``|u|`` rises towards
    ``|a'|`` (or changes sign) and ``deactivation_time`` while it falls (first-order
    activation dynamics, Thelen 2003); held ``a'`` over the period, this is solved exactly,
    and the torque applied over the period is its mean
    ``a' + (u₀ - a')·(τ/dt)·(1 - e^(-dt/τ))``. ``activation_time = 0`` applies ``a'`` at
    once. `controller` (:data:`CONTROLLER` (N,)) holds the MVTs and receives the new
    ``activation``, the applied fractions of the last period in ``previous`` and the new ones
    in ``applied``; `tau` (N, 4) receives the torques ``applied * mvt`` (N·m). `settings`
    (:data:`SETTINGS`, 0-d) gives the noise, the time constants and ``dt``.

    Returns False, writing nothing, if `action` holds a NaN or an infinity.
    """
    n, m = action.shape
    for i in range(n):
        for j in range(m):
            if not np.isfinite(action[i, j]):
                return False
    s = settings[()]
    dt = s.dt
    noisy = s.signal_noise > 0.0 or s.constant_noise > 0.0
    for i in range(n):
        c = controller[i]
        k = c.noise_row
        for j in range(m):
            a = min(max(action[i, j], -1.0), 1.0)
            if noisy:
                a += (
                    s.signal_noise * abs(a) * noise[i, k, j] + s.constant_noise * noise[i, k, m + j]
                )
                a = min(max(a, -1.0), 1.0)
            u = c.activation[j]
            if s.activation_time > 0.0:
                rising = abs(a) > abs(u) or a * u < 0.0
                time_constant = s.activation_time if rising else s.deactivation_time
                decay = np.exp(-dt / time_constant)
                mean = a + (u - a) * (time_constant / dt) * (1.0 - decay)
                u = a + (u - a) * decay
            else:
                mean = a
                u = a
            c.activation[j] = u
            c.previous[j] = c.applied[j]
            c.applied[j] = mean
            tau[i, j] = mean * c.mvt[j]
        if noisy:
            c.noise_row = k + 1
    return True


@njit(cache=True)
def split_load(torque, controller, load):
    """Target load of REFERENCES.md §4 into `load` (N, 6), %MVC: each world axis of the shoulder
    torque (N, 3) split into its positive and negative direction, over T_max (the shoulder's
    MVT, ``controller[i].mvt[0]``), clipped at 100.

    The batched form of :meth:`arm.Arm.target_load` (one call for arms of different MVTs).
    """
    n = torque.shape[0]
    for i in range(n):
        scale = 100.0 / controller[i].mvt[0]
        for c in range(3):
            x = torque[i, c] * scale
            load[i, 2 * c] = min(x, 100.0) if x > 0.0 else 0.0
            load[i, 2 * c + 1] = min(-x, 100.0) if x < 0.0 else 0.0


@njit(cache=True)
def effort(torque, load, active, controller, settings, out):
    """The effort E of the reward into ``out[i].effort`` (`out`: :data:`STEP` (N,)):
    ``||M_A - TL|| / 100`` over the six 3CC-r models (``effort_mode`` of `settings`
    ``EFFORT_3CCR``; %MVC) or ``||T|| / T_max`` (``EFFORT_INSTANTANEOUS``; N·m; T_max the
    shoulder's MVT, ``controller[i].mvt[0]``)."""
    mode = settings[()].effort_mode
    n = torque.shape[0]
    for i in range(n):
        if mode == EFFORT_3CCR:
            s = 0.0
            for c in range(load.shape[1]):
                e = 0.01 * (active[i, c] - load[i, c])
                s += e * e
            out[i].effort = np.sqrt(s)
        else:
            out[i].effort = (
                np.sqrt(torque[i, 0] ** 2 + torque[i, 1] ** 2 + torque[i, 2] ** 2)
                / controller[i].mvt[0]
            )


@njit(cache=True)
def reward(fingertip, controller, task, settings, out):
    """Reward of thesis eqs. 4.5-4.7, less the controller's costs, for the target of the step.

    `settings` is a :data:`SETTINGS` record (0-d). The target shown during the step is read
    from `task` (:data:`TASK` (N,), before the clock moves on) and recorded in `out`
    (:data:`STEP` (N,): ``target``, ``radius``, ``resting``, ``target_index``); `out` holds
    the ``effort`` E and the fingertip at the step's start (``fingertip_before``), and
    receives ``reward``, ``reward_pointing`` (ρ_P), ``reward_fatigue`` (ρ_F),
    ``cost_control``, ``cost_change``, ``distance`` and ``hit``.

    ``ρ = (ω_P ρ_P + ω_F ρ_F) / 100 - c_u - c_Δ``: ``ρ_P = 1`` on a hit (fingertip within
    `radius` of the target centre, moving at most `hit_speed` m/s on average over the step
    from `fingertip_before`), else ``exp(-d² / τ_P²)``, and 0 while resting;
    ``ρ_F = exp(-E² / τ_F²)``. A
    `tau_p_per_width` k > 0 makes τ_P the target's width times k (``2 k radius``) instead of
    `tau_p`, so that nearness pays as much for a small target as for a large one. A
    `hit_bonus` b > 0 pays ``ρ_P = 1 + b`` on a hit, so that the last centimetres into a small
    target are worth more than being near it. With a
    `selection_bonus` B > 0, the pointing term pays for selecting the target instead of for
    time near it: ``ρ_P = B`` at the first hit of each presentation (``selected`` of `task`
    is set then) and 0 otherwise (:func:`shape` adds the guidance towards
    the target). ``τ_F = 0`` is read as the limit ``τ_F -> 0+``: ``ρ_F = 1`` if ``E = 0`` else
    0. The control cost ``c_u = control_cost · mean_j(u_j²)`` and the torque-change cost
    ``c_Δ = change_cost · mean_j((u_j - u_j⁻)²)`` are over the four joints' applied torques
    (``applied`` of `controller`, :data:`CONTROLLER` (N,); fractions of the MVTs) and those
    of the previous step (``previous``).
    """
    s = settings[()]
    n = fingertip.shape[0]
    for i in range(n):
        o = out[i]
        c = controller[i]
        t = task[i]
        o.resting = t.resting
        o.radius = t.radius
        o.target_index = t.target_index
        for k in range(3):
            o.target[k] = t.target[k]
        e = o.effort
        if s.tau_f > 0.0:
            rho_f = np.exp(-((e / s.tau_f) ** 2))
        else:
            rho_f = 1.0 if e == 0.0 else 0.0
        if o.resting:
            rho_p = 0.0
            o.distance = np.nan
            o.hit = False
        else:
            dx = o.target[0] - fingertip[i, 0]
            dy = o.target[1] - fingertip[i, 1]
            dz = o.target[2] - fingertip[i, 2]
            d2 = dx * dx + dy * dy + dz * dz
            d = np.sqrt(d2)
            hit = d <= o.radius
            if hit and s.hit_speed < np.inf:
                s2 = 0.0
                for k in range(3):
                    s2 += (fingertip[i, k] - o.fingertip_before[k]) ** 2
                hit = np.sqrt(s2) <= s.hit_speed * s.dt
            if s.selection_bonus > 0.0:
                rho_p = s.selection_bonus if hit and not t.selected else 0.0
                t.selected = t.selected or hit
            else:
                if s.tau_p_per_width > 0.0:
                    tau = 2.0 * s.tau_p_per_width * o.radius
                else:
                    tau = s.tau_p
                rho_p = 1.0 + s.hit_bonus if hit else np.exp(-d2 / (tau * tau))
            o.distance = d
            o.hit = hit
        control = 0.0
        change = 0.0
        if s.control_cost > 0.0 or s.change_cost > 0.0:
            for j in range(NJ):
                control += c.applied[j] * c.applied[j]
                du = c.applied[j] - c.previous[j]
                change += du * du
            control *= s.control_cost / NJ
            change *= s.change_cost / NJ
        o.reward_pointing = rho_p
        o.reward_fatigue = rho_f
        o.cost_control = control
        o.cost_change = change
        o.reward = 0.01 * (s.omega_p * rho_p + s.omega_f * rho_f) - control - change


@njit(cache=True)
def shape(fingertip, task, settings, out):
    """Potential-based shaping of the selection reward (Ng, Harada & Russell 1999), in place.

    After the clock has moved on (`task`, :data:`TASK` (N,)): a new presentation
    (``presentation`` differs from ``shown``) clears ``selected``; the potential of the new
    state is ``Φ = exp(-d² / τ_P²)`` towards the target shown next, 0 while resting or once it
    is selected; ``F = γ Φ' - Φ`` (γ the ``shaping_gamma`` of `settings`) is added to the
    step's reward ``out[i].reward`` as ``scale · F`` and stored in ``out[i].reward_shaping``
    (`out`: :data:`STEP` (N,)), and ``potential`` becomes ``Φ'``. The scale
    ``omega_p · selection_bonus / 100`` makes the potential worth the bonus at the target:
    guidance of the bonus's size. With γ the learner's discount, F leaves the optimal policy
    unchanged and only guides learning.
    """
    s = settings[()]
    tau_p = s.tau_p
    scale = 0.01 * s.omega_p * s.selection_bonus
    n = fingertip.shape[0]
    for i in range(n):
        t = task[i]
        if t.presentation != t.shown:
            t.selected = False
            t.shown = t.presentation
        phi = 0.0
        if not (t.resting or t.selected):
            d2 = 0.0
            for c in range(3):
                d2 += (t.target[c] - fingertip[i, c]) ** 2
            phi = np.exp(-d2 / (tau_p * tau_p))
        f = s.shaping_gamma * phi - t.potential
        out[i].reward_shaping = f
        out[i].reward += scale * f
        t.potential = phi


@njit(cache=True)
def observe(segments, task, controller, settings, low, high, obs):
    """The observations into `obs` (float32), clipped to the space's bounds `low`, `high`.

    The 26 of thesis §4.4.1: `segments` (N, 21) is :meth:`arm.Arm.observe` (elbow, wrist and
    fingertip relative to the shoulder, m; linear velocities of the upper and lower arm's
    centres of mass, m/s; their angular velocities, rad/s; world axes), then the
    fingertip-to-target vector (zero while resting), the switch time and the rest flag (of
    `task`, :data:`TASK` (N,)). Then, with ``observe_torque`` of `settings`, the four applied
    joint torques (``applied`` of `controller`; fractions of the MVTs), with
    ``observe_selected`` the selection flag (1 once the shown target is selected), and with
    ``observe_width`` the shown target's width (``2 radius``, m; 0 while resting).
    """
    s = settings[()]
    n = segments.shape[0]
    size = obs.shape[1]
    for i in range(n):
        t = task[i]
        for j in range(21):
            obs[i, j] = segments[i, j]
        for c in range(3):
            obs[i, 21 + c] = 0.0 if t.resting else t.target[c] - segments[i, 6 + c]
        obs[i, 24] = t.switch_time
        obs[i, 25] = 1.0 if t.resting else 0.0
        k = OBS_SIZE
        if s.observe_torque:
            for j in range(NJ):
                obs[i, k + j] = controller[i].applied[j]
            k += NJ
        if s.observe_selected:
            obs[i, k] = 1.0 if t.selected else 0.0
            k += 1
        if s.observe_width:
            obs[i, k] = 0.0 if t.resting else 2.0 * t.radius
        for j in range(size):
            x = obs[i, j]
            if x < low[j]:
                obs[i, j] = low[j]
            elif x > high[j]:
                obs[i, j] = high[j]
