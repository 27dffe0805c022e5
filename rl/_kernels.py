"""Compiled per-step kernels of the pointing task: controller, schedule, reward and observation.

Each kernel handles all N environments in one call, so the single environment and the batched
one run the same code and the Python overhead per step does not grow with the task's logic.
:meth:`rl._core.PointingCore.step` calls them as named stages: :func:`activate` (action to joint
torque), the arm physics and the 3CC-r step, :func:`reward`, :func:`locate` (the task clock) and
:func:`observe`. Arrays are C-contiguous float64 unless noted; every kernel loops over the
first axis. The reward's settings are one record (:data:`REWARD_SETTINGS`) and what a step
yields per environment one structured array (:data:`STEP`); the kernels read and write their
fields by name (``out[i].reward``).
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

#: The reward's settings, one record (a 0-d array; :class:`rl.PointingEnv` documents each): the
#: field names are :class:`rl._core.PointingCore`'s attributes of the same meaning.
REWARD_SETTINGS = np.dtype(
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
        ("dt", np.float64),  # s, the control period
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
#: entries, then the reward and the shown target's radius (m; 0 while resting).
STEP = np.dtype([*_INFO_FIELDS, ("reward", np.float64), ("radius", np.float64)], align=True)


@njit(cache=True)
def locate(step, dt, bounds, nper, period, switch, order, order_len, targets, radii,
           target, radius, resting, index, presentation):  # fmt: skip
    """Target shown at time ``step * dt`` in each environment; updates `period` in place.

    Parameters
    ----------
    step : int64 (N,)
        Control steps taken so far.
    dt : float
        Control period, s.
    bounds : (N, C + 1)
        Period boundaries, s: period ``p`` runs from ``bounds[p]`` to ``bounds[p + 1]``;
        even ``p`` point, odd ``p`` rest.
    nper : int64 (N,)
        Number of valid periods.
    period : int64 (N,)
        Current period index, advanced in place (``nper`` once the schedule is over).
    switch : (N,)
        Switch time, s.
    order, order_len : int64 (N, L), int64 (N,)
        The targets presented one after the other in every pointing period (the first
        ``order_len[i]`` entries, cycled): the ISO 9241-9 reciprocal order by default.
    targets, radii : (N, K, 3), (N, K)
        Target centres, m, and radii (half the widths), m.
    target, radius, resting, index, presentation : outputs (N, 3), (N,), bool (N,), int64 (N,),
        int64 (N,)
        Position and radius of the shown target (zeros while resting), rest flag, target
        index (-1 while resting), and a number that changes with each presentation of a target
        (``PRESENTATIONS_PER_PERIOD * period + j``; -1 while resting).

    Returns
    -------
    int
        Number of environments whose schedule has at most one period left (the caller extends
        the endless training schedules).
    """
    n = step.shape[0]
    low = 0
    for i in range(n):
        t = step[i] * dt
        p = period[i]
        while p < nper[i] and t >= bounds[i, p + 1] - TIME_EPS:
            p += 1
        period[i] = p
        if nper[i] - p <= 1:
            low += 1
        if p < nper[i] and p % 2 == 0:
            j = int(np.floor((t - bounds[i, p]) / switch[i] + TIME_EPS))
            idx = order[i, j % order_len[i]]
            index[i] = idx
            presentation[i] = PRESENTATIONS_PER_PERIOD * p + j
            resting[i] = False
            radius[i] = radii[i, idx]
            for c in range(3):
                target[i, c] = targets[i, idx, c]
        else:
            index[i] = -1
            presentation[i] = -1
            resting[i] = True
            radius[i] = 0.0
            for c in range(3):
                target[i, c] = 0.0
    return low


@njit(cache=True)
def activate(action, noise, cursor, mvt, signal_noise, constant_noise, activation_time,
             deactivation_time, dt, activation, applied, previous, tau):  # fmt: skip
    """Joint torques of one control period from the action (N, 4): noise, then activation.

    Per joint: the action clipped to [-1, 1] (fractions of the MVT) gets motor noise,
    ``a' = a + signal_noise·|a|·ε₁ + constant_noise·ε₂`` (ε standard normal, read from
    ``noise[i, cursor[i]]``, whose cursor advances; signal-dependent and constant noise as in
    van Beers et al. 2004), clipped again (no more than the MVT). The activation ``u`` (in
    `activation`) follows ``du/dt = (a' - u) / τ`` with ``τ = activation_time`` while ``|u|``
    rises towards ``|a'|`` (or changes sign) and ``deactivation_time`` while it falls
    (first-order activation dynamics, Thelen 2003); held ``a'`` over the period, this is
    solved exactly, and the torque applied over the period is its mean
    ``a' + (u₀ - a')·(τ/dt)·(1 - e^(-dt/τ))``. ``activation_time = 0`` applies ``a'`` at
    once. `previous` receives the applied fractions of the last period, `applied` the new
    ones, `tau` the torques ``applied * mvt`` (N·m).

    Returns False, writing nothing, if `action` holds a NaN or an infinity.
    """
    n, m = action.shape
    for i in range(n):
        for j in range(m):
            if not np.isfinite(action[i, j]):
                return False
    noisy = signal_noise > 0.0 or constant_noise > 0.0
    for i in range(n):
        k = cursor[i]
        for j in range(m):
            a = min(max(action[i, j], -1.0), 1.0)
            if noisy:
                a += signal_noise * abs(a) * noise[i, k, j] + constant_noise * noise[i, k, m + j]
                a = min(max(a, -1.0), 1.0)
            u = activation[i, j]
            if activation_time > 0.0:
                rising = abs(a) > abs(u) or a * u < 0.0
                time_constant = activation_time if rising else deactivation_time
                decay = np.exp(-dt / time_constant)
                mean = a + (u - a) * (time_constant / dt) * (1.0 - decay)
                u = a + (u - a) * decay
            else:
                mean = a
                u = a
            activation[i, j] = u
            previous[i, j] = applied[i, j]
            applied[i, j] = mean
            tau[i, j] = mean * mvt[i, j]
        if noisy:
            cursor[i] = k + 1
    return True


@njit(cache=True)
def split_load(torque, tmax, load):
    """Target load of REFERENCES.md §4 into `load` (N, 6), %MVC: each world axis of the shoulder
    torque (N, 3) split into its positive and negative direction, over T_max, clipped at 100.

    The batched form of :meth:`arm.Arm.target_load` (one call for arms of different MVTs).
    """
    n = torque.shape[0]
    for i in range(n):
        scale = 100.0 / tmax[i]
        for c in range(3):
            x = torque[i, c] * scale
            load[i, 2 * c] = min(x, 100.0) if x > 0.0 else 0.0
            load[i, 2 * c + 1] = min(-x, 100.0) if x < 0.0 else 0.0


@njit(cache=True)
def effort(effort_mode, torque, load, active, tmax, out):
    """The effort E of the reward into ``out[i].effort`` (`out`: :data:`STEP` (N,)):
    ``||M_A - TL|| / 100`` over the six 3CC-r models (``EFFORT_3CCR``; %MVC) or
    ``||T|| / T_max`` (``EFFORT_INSTANTANEOUS``; N·m)."""
    n = torque.shape[0]
    for i in range(n):
        if effort_mode == EFFORT_3CCR:
            s = 0.0
            for c in range(load.shape[1]):
                e = 0.01 * (active[i, c] - load[i, c])
                s += e * e
            out[i].effort = np.sqrt(s)
        else:
            out[i].effort = (
                np.sqrt(torque[i, 0] ** 2 + torque[i, 1] ** 2 + torque[i, 2] ** 2) / tmax[i]
            )


@njit(cache=True)
def reward(fingertip, fingertip_before, applied, previous, settings, selected, out):
    """Reward of thesis eqs. 4.5-4.7, less the controller's costs, for the target of the step.

    `settings` is a :data:`REWARD_SETTINGS` record (0-d); `out` (:data:`STEP` (N,)) holds the
    target shown during the step (``target``, ``radius``, ``resting``) and the ``effort`` E,
    and receives ``reward``, ``reward_pointing`` (ρ_P), ``reward_fatigue`` (ρ_F),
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
    time near it: ``ρ_P = B`` at the first hit of each presentation (`selected`, bool (N,),
    is set then) and 0 otherwise (:func:`shape` adds the guidance towards the target).
    ``τ_F = 0`` is read as the limit ``τ_F -> 0+``: ``ρ_F = 1`` if ``E = 0`` else 0. The
    control cost ``c_u = control_cost · mean_j(u_j²)`` and the torque-change cost
    ``c_Δ = change_cost · mean_j((u_j - u_j⁻)²)`` are over the four joints' applied torques
    `applied` (fractions of the MVTs) and those of the previous step, `previous`.
    """
    s = settings[()]
    n = fingertip.shape[0]
    m = applied.shape[1]
    for i in range(n):
        o = out[i]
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
                for c in range(3):
                    s2 += (fingertip[i, c] - fingertip_before[i, c]) ** 2
                hit = np.sqrt(s2) <= s.hit_speed * s.dt
            if s.selection_bonus > 0.0:
                rho_p = s.selection_bonus if hit and not selected[i] else 0.0
                selected[i] = selected[i] or hit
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
            for j in range(m):
                control += applied[i, j] * applied[i, j]
                du = applied[i, j] - previous[i, j]
                change += du * du
            control *= s.control_cost / m
            change *= s.change_cost / m
        o.reward_pointing = rho_p
        o.reward_fatigue = rho_f
        o.cost_control = control
        o.cost_change = change
        o.reward = 0.01 * (s.omega_p * rho_p + s.omega_f * rho_f) - control - change


@njit(cache=True)
def shape(fingertip, target, resting, presentation, shown, selected, tau_p, scale, gamma,
          potential, out):  # fmt: skip
    """Potential-based shaping of the selection reward (Ng, Harada & Russell 1999), in place.

    After the clock has moved on: a new presentation (`presentation` differs from `shown`)
    clears `selected`; the potential of the new state is ``Φ = exp(-d² / τ_P²)`` towards the
    target shown next, 0 while resting or once it is selected; ``F = γ Φ' - Φ`` is added to
    the step's reward ``out[i].reward`` as ``scale · F`` and stored in
    ``out[i].reward_shaping`` (`out`: :data:`STEP` (N,)), and `potential` becomes ``Φ'``.
    With γ the learner's discount, F leaves the optimal policy unchanged and only guides
    learning.
    """
    n = fingertip.shape[0]
    for i in range(n):
        if presentation[i] != shown[i]:
            selected[i] = False
            shown[i] = presentation[i]
        phi = 0.0
        if not (resting[i] or selected[i]):
            d2 = 0.0
            for c in range(3):
                d2 += (target[i, c] - fingertip[i, c]) ** 2
            phi = np.exp(-d2 / (tau_p * tau_p))
        f = gamma * phi - potential[i]
        out[i].reward_shaping = f
        out[i].reward += scale * f
        potential[i] = phi


@njit(cache=True)
def observe(segments, target, resting, switch, applied, observe_torque, selected,
            observe_selected, radius, observe_width, low, high, obs):  # fmt: skip
    """The observations into `obs` (float32), clipped to the space's bounds.

    The 26 of thesis §4.4.1: `segments` (N, 21) is :meth:`arm.Arm.observe` (elbow, wrist and
    fingertip relative to the shoulder, m; linear velocities of the upper and lower arm's
    centres of mass, m/s; their angular velocities, rad/s; world axes), then the
    fingertip-to-target vector (zero while resting), the switch time and the rest flag. Then,
    with `observe_torque`, the four applied joint torques (fractions of the MVTs), and with
    `observe_selected` the selection flag (1 once the shown target is selected), and with
    `observe_width` the shown target's width (``2 radius``, m; 0 while resting).
    """
    n = segments.shape[0]
    size = obs.shape[1]
    for i in range(n):
        for j in range(21):
            obs[i, j] = segments[i, j]
        for c in range(3):
            obs[i, 21 + c] = 0.0 if resting[i] else target[i, c] - segments[i, 6 + c]
        obs[i, 24] = switch[i]
        obs[i, 25] = 1.0 if resting[i] else 0.0
        k = OBS_SIZE
        if observe_torque:
            for j in range(NJ):
                obs[i, k + j] = applied[i, j]
            k += NJ
        if observe_selected:
            obs[i, k] = 1.0 if selected[i] else 0.0
            k += 1
        if observe_width:
            obs[i, k] = 0.0 if resting[i] else 2.0 * radius[i]
        for j in range(size):
            x = obs[i, j]
            if x < low[j]:
                obs[i, j] = low[j]
            elif x > high[j]:
                obs[i, j] = high[j]
