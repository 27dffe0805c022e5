"""Compiled kernels: the closed-form 3CC-r solution and explicit Euler.

Within a regime the model is the linear system of :func:`threecc._model.coefficients`, so
``x(τ) = x* + exp(Aτ) (x(0) - x*)`` with the regime's equilibrium ``x*``
(``exp(Aτ) = c0·I + c1·(A - sI)`` for the 2×2 matrix, from its eigenvalues ``s ± sqrt(disc)``).
A held load crosses at most these regime surfaces:

- ``RELAX -> DRIVE`` when ``M_A`` falls to ``TL``. ``M_A`` is a single exponential there, so
  the switch time is closed-form.
- ``DRIVE <-> LIMITED`` when ``M_F`` crosses ``100 - TL``. ``M_F(τ)`` is a sum of two
  exponentials (or a damped oscillation). Between the zeros of ``dM_F/dτ``, which are
  closed-form, it is monotone, so the first crossing is bracketed exactly and bisected to the
  last representable time. A damped oscillation reaches the surface before its second
  extremum or never (:func:`surface_time`), so a step of any length, 1e50 s included, costs a
  few evaluations.

After a switch the state is put exactly on the surface and the next regime follows from the
direction of the flow there. The two regimes' flows agree on the surface, so a trajectory
crosses it only finitely often, and each half-turn of LIMITED's spiral shrinks it at least
230-fold (damping ratio >= sqrt(3)/2 for any positive rates). Many switches in one step
therefore happen only at an equilibrium that lies on the surface, where rounding flips the
regime back and forth without moving the state; :data:`MAX_SEGMENTS` bounds those, and the
last segment ends at that equilibrium to rounding. Every loop here has a fixed bound.

The regime logic is the one of :mod:`threecc._model`; numba compiles it and these kernels.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from threecc._model import (
    DRIVE,
    RELAX,
    coefficients,
    next_regime,
    regime,
    scalar_derivatives,
)
from threecc._model import jit as _jit

MAX_SEGMENTS = 16
#: Halvings that take any bracket in [0, 1.8e308] down to adjacent doubles (2098 would do).
MAX_BISECTIONS = 2200
OK, BAD_LOAD, BAD_DT, BAD_STATE, BAD_SUM = 0, 1, 2, 3, 4
#: How far from 100 %MVC a given state may sum, %MVC: float noise in other programs' output
#: (Jang et al.'s printed states sum to 100.0000039), far below any real mistake.
SUM_TOLERANCE = 1e-3


#: Largest ratio of two rates of a regime the closed form represents: scaled by
#: :func:`rate_scale`, every rate lies within [1e-150, 1e150] and every product of two is a
#: normal double.
MAX_RATE_SPREAD = 1e300


@_jit
def rate_scale(a11, a12, a21, a22):
    """Geometric mean of the regime's largest and smallest non-zero rate, 1/s.

    Rates such as 1e200 or 1e-200 are valid parameters, but their products overflow or
    underflow and turn the closed form into NaN. :func:`propagate` and :func:`critical_times`
    therefore measure time in units of ``1 / rate_scale``, where every rate of a spread up
    to :data:`MAX_RATE_SPREAD` stays between 1e-150 and 1e150.
    """
    largest = max(abs(a11), abs(a12), abs(a21), abs(a22))
    smallest = largest
    for rate in (abs(a11), abs(a12), abs(a21), abs(a22)):
        if 0.0 < rate < smallest:
            smallest = rate
    return math.sqrt(largest) * math.sqrt(smallest)


@_jit
def _exp_difference(a, b, tau):
    """``(exp(aτ) - exp(bτ)) / (a - b)`` (``τ exp(aτ)`` at ``a = b``) without overflow."""
    gap = a - b
    if gap == 0.0:
        return tau * math.exp(a * tau) if tau < math.inf else 0.0
    if gap < 0.0:
        return math.exp(b * tau) * (math.expm1(gap * tau) / gap)
    return math.exp(a * tau) * (-math.expm1(-gap * tau) / gap)


@_jit
def _propagate_triangular(MA, MF, a11, a21, a22, b1, tau):
    """:func:`propagate` for ``a12 = 0`` (DRIVE, RELAX), from the initial state, not ``x*``.

    ``M_A`` relaxes to its equilibrium alone; ``M_F`` is its convolution with
    ``exp(a22 τ)``. Unlike ``x* + exp(Aτ)(x0 - x*)``, this never subtracts the equilibrium
    ``M_F* = -a21 M_A* / a22``, which is ``100 F / R`` at most, and huge when F / R is.
    """
    MA_eq = -b1 / a11
    decay = math.exp(a11 * tau)
    MA_end = MA_eq + (MA - MA_eq) * decay
    # ∫0^τ exp(a22 (τ - u)) du, = τ at a22 = 0.
    held = tau if a22 == 0.0 else math.expm1(a22 * tau) / a22
    MF_end = MF * math.exp(a22 * tau) + a21 * (
        MA_eq * held + (MA - MA_eq) * _exp_difference(a11, a22, tau)
    )
    return MA_end, MF_end


@_jit
def propagate(MA, MF, a11, a12, a21, a22, b1, tau):
    """State after `tau` seconds in a fixed regime."""
    k = rate_scale(a11, a12, a21, a22)
    a11, a12, a21, a22, b1 = a11 / k, a12 / k, a21 / k, a22 / k, b1 / k
    tau = tau * k  # may overflow to inf: the state is then the equilibrium
    if a12 == 0.0:
        return _propagate_triangular(MA, MF, a11, a21, a22, b1, tau)
    det = a11 * a22 - a12 * a21
    MA_eq = -a22 * b1 / det
    MF_eq = a21 * b1 / det
    y1 = MA - MA_eq
    y2 = MF - MF_eq
    s = 0.5 * (a11 + a22)
    half_gap = 0.5 * (a11 - a22)
    disc = half_gap * half_gap + a12 * a21
    if disc >= 0.0:
        # Outside LIMITED the matrix is triangular and δ = |half_gap| needs no square root.
        delta = abs(half_gap) if a12 == 0.0 else math.sqrt(disc)
        # (exp((s+δ)τ) - exp((s-δ)τ)) / (2δ) without overflow or cancellation.
        phi = -math.expm1(-2.0 * delta * tau) / (2.0 * delta) if delta > 0.0 else tau
        # The slow eigenvalue s + δ from Vieta's det = λ1 λ2: no cancellation.
        e1 = math.exp(det / (s - delta) * tau)
        # e1 = 0: fully decayed (the products below could be 0 × inf).
        c0 = e1 * (1.0 - delta * phi) if e1 > 0.0 else 0.0
        c1 = e1 * phi if e1 > 0.0 else 0.0
    else:
        omega = math.sqrt(-disc)
        es = math.exp(s * tau)
        c0 = es * math.cos(omega * tau) if es > 0.0 else 0.0
        c1 = es * math.sin(omega * tau) / omega if es > 0.0 else 0.0
    return (
        MA_eq + c0 * y1 + c1 * (half_gap * y1 + a12 * y2),
        MF_eq + c0 * y2 + c1 * (a21 * y1 - half_gap * y2),
    )


@_jit
def critical_times(MA, MF, a11, a12, a21, a22, b1):
    """First positive zero of ``dM_F/dτ`` and the spacing of later zeros (inf if none)."""
    k = rate_scale(a11, a12, a21, a22)
    first, spacing = _critical_times(MA, MF, a11 / k, a12 / k, a21 / k, a22 / k, b1 / k)
    return first / k, spacing / k


@_jit
def _critical_times(MA, MF, a11, a12, a21, a22, b1):
    h0 = a21 * MA + a22 * MF
    h1 = a21 * (a11 * MA + a12 * MF + b1) + a22 * h0
    s = 0.5 * (a11 + a22)
    half_gap = 0.5 * (a11 - a22)
    disc = half_gap * half_gap + a12 * a21
    if disc >= 0.0:
        # dM_F/dτ = β1 exp(λ1 τ) + β2 exp(λ2 τ) with λ1 > λ2: one zero at most.
        delta = math.sqrt(disc)
        tau = math.inf
        if delta > 0.0:
            slow = (a11 * a22 - a12 * a21) / (s - delta)
            beta1 = h1 - (s - delta) * h0
            beta2 = slow * h0 - h1
            if beta1 != 0.0 and -beta2 / beta1 > 0.0:
                tau = math.log(-beta2 / beta1) / (2.0 * delta)
        elif h1 - s * h0 != 0.0:
            tau = -h0 / (h1 - s * h0)
        return (tau if tau > 0.0 else math.inf), math.inf
    # Complex pair s ± iω: dM_F/dτ ∝ exp(sτ) cos(ωτ - θ), zeros every π/ω.
    omega = math.sqrt(-disc)
    theta = math.atan2((h1 - s * h0) / omega, h0)
    first = ((theta + 0.5 * math.pi) % math.pi) / omega
    spacing = math.pi / omega
    if first <= 0.0:
        first += spacing
    return first, spacing


@_jit
def _crossed(mf, surface, rising):
    return mf >= surface if rising else mf < surface


@_jit
def surface_time(MA, MF, TL, rem, reg, a11, a12, a21, a22, b1, MF_end):
    """First time in ``(0, rem]`` where ``M_F`` reaches ``100 - TL`` (inf where it does not).

    ``M_F`` is monotone between the zeros of ``dM_F/dτ``. With real eigenvalues there is at
    most one zero. With a complex pair ``s ± iω`` (LIMITED only), the extrema of ``M_F`` sit
    ``π/ω`` apart and alternate about the equilibrium with an amplitude shrinking by
    ``exp(sπ/ω)`` (``s < 0``) from one to the next, so every later minimum lies above the
    first and every later maximum below the first. Hence the surface, if reached at all, is
    reached before the second extremum: two evaluations decide it for any `rem`, however
    many periods it spans, and a bisection of at most :data:`MAX_BISECTIONS` halvings of
    the bracket places the crossing to the last representable time.
    """
    surface = 100.0 - TL
    rising = reg == DRIVE
    first, spacing = critical_times(MA, MF, a11, a12, a21, a22, b1)
    lo = 0.0
    hi = rem
    found = False
    breakpoint = first
    for _ in range(2):
        if not breakpoint < rem:
            break
        mf = propagate(MA, MF, a11, a12, a21, a22, b1, breakpoint)[1]
        if _crossed(mf, surface, rising):
            hi = breakpoint
            found = True
            break
        lo = breakpoint
        breakpoint += spacing
    if not found and (breakpoint < rem or not _crossed(MF_end, surface, rising)):
        # Past both first extrema without a crossing: the damped oscillation never gets back.
        return math.inf
    for _ in range(MAX_BISECTIONS):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        mf = propagate(MA, MF, a11, a12, a21, a22, b1, mid)[1]
        if _crossed(mf, surface, rising):
            hi = mid
        else:
            lo = mid
    return hi


@_jit
def advance(MA, MF, TL, h, F, R, holding, resting, LD, LR):
    """Exact ``(M_A, M_F)`` after holding `TL` for `h` seconds."""
    relax_recovery = resting if TL == 0.0 else holding
    reg = regime(MA, MF, TL)
    rem = h
    for segment in range(MAX_SEGMENTS):
        a11, a12, a21, a22, b1 = coefficients(reg, TL, F, R, relax_recovery, LD, LR)
        MA_end, MF_end = propagate(MA, MF, a11, a12, a21, a22, b1, rem)
        if segment == MAX_SEGMENTS - 1:
            return MA_end, MF_end
        if reg == RELAX:
            # M_A falls monotonically towards its equilibrium below TL: it crossed TL in this
            # step exactly when it ends below TL.
            if TL <= 0.0 or MA_end >= TL:
                return MA_end, MF_end
            # M_A = M_eq + (M_A0 - M_eq) exp(-kτ) reaches TL, with TL - M_eq = F TL / k.
            k = -a11
            tau = math.log1p((MA - TL) * k / (F * TL)) / k
        elif reg == DRIVE and max(MF, MF_end) + a21 * 100.0 * rem < 100.0 - TL:
            # dM_F/dt <= F M_A <= 100 F: the surface is out of reach within this step.
            tau = math.inf
        else:
            tau = surface_time(MA, MF, TL, rem, reg, a11, a12, a21, a22, b1, MF_end)
        if not tau < rem:
            return MA_end, MF_end
        MA, MF = propagate(MA, MF, a11, a12, a21, a22, b1, tau)
        # Land exactly on the surface reached, then continue in the next regime.
        if reg == RELAX:
            MA = TL
        else:
            MF = 100.0 - TL
        reg = next_regime(reg, MF, TL)
        rem -= tau
    return MA, MF


@_jit
def project(MA, MF):
    """Clip rounding excursions: every compartment in [0, 100], the three summing to 100."""
    MA = min(max(MA, 0.0), 100.0)
    free = 100.0 - MA
    MF = min(max(MF, 0.0), free)
    return MA, MF, free - MF


@_jit
def check_state(MA, MF, MR):
    for x in (MA, MF, MR):
        if not (x >= 0.0 and x <= 100.0):
            return BAD_STATE
    if abs(MA + MF + MR - 100.0) > SUM_TOLERANCE:
        return BAD_SUM
    return OK


@_jit
def first_invalid(MA, MF, MR, TL, dt):
    """``(status, index)`` of the first invalid input of a step, ``(OK, 0)`` if none."""
    for i in range(dt.size):
        if not (dt[i] >= 0.0 and dt[i] < math.inf):
            return BAD_DT, i
    for i in range(MA.size):
        if not (TL[i] >= 0.0 and TL[i] <= 100.0):
            return BAD_LOAD, i
        status = check_state(MA[i], MF[i], MR[i])
        if status != OK:
            return status, i
    return OK, 0


@_jit
def step_serial(
    MA, MF, TL, dt, F, R, holding, resting, LD, LR, out_MA, out_MF, out_MR, start, stop
):
    """Exact step of elements ``start:stop`` of 1-D arrays, into ``out_*``.

    A scalar time step comes as an array of one element. No default arguments: numba's
    dispatch of omitted arguments would cost more than the step of a few models.
    """
    uniform = dt.size == 1
    for i in range(start, stop):
        h = dt[0] if uniform else dt[i]
        ma, mf = advance(MA[i], MF[i], TL[i], h, F, R, holding, resting, LD, LR)
        out_MA[i], out_MF[i], out_MR[i] = project(ma, mf)


@numba.njit(cache=True, nogil=True, error_model="numpy", parallel=True)
def step_parallel(MA, MF, TL, dt, F, R, holding, resting, LD, LR, out_MA, out_MF, out_MR, chunks):
    """:func:`step_serial` on all cores, in `chunks` contiguous pieces."""
    n = MA.size
    for c in numba.prange(chunks):
        step_serial(
            MA,
            MF,
            TL,
            dt,
            F,
            R,
            holding,
            resting,
            LD,
            LR,
            out_MA,
            out_MF,
            out_MR,
            c * n // chunks,
            (c + 1) * n // chunks,
        )


#: Batches at least this large are stepped on all cores (smaller ones lose to thread start-up).
PARALLEL_SIZE = 4096


@_jit
def check_and_step(MA, MF, MR, TL, dt, F, R, holding, resting, LD, LR, out_MA, out_MF, out_MR):
    """:func:`first_invalid`, then :func:`step_serial` if all is valid: one dispatch."""
    status, i = first_invalid(MA, MF, MR, TL, dt)
    if status == OK:
        step_serial(
            MA, MF, TL, dt, F, R, holding, resting, LD, LR, out_MA, out_MF, out_MR, 0, MA.size
        )
    return status, i


def step_many(MA, MF, MR, TL, dt, F, R, holding, resting, LD, LR, out_MA, out_MF, out_MR):
    """Validate, then step 1-D arrays exactly; returns ``(status, index)`` of a bad input.

    `dt` has one element per compartment or a single one for all.
    """
    if MA.size < PARALLEL_SIZE:
        return check_and_step(
            MA, MF, MR, TL, dt, F, R, holding, resting, LD, LR, out_MA, out_MF, out_MR
        )
    status, i = first_invalid(MA, MF, MR, TL, dt)
    if status == OK:
        if MA.size >= PARALLEL_SIZE:
            chunks = 8 * numba.get_num_threads()
            step_parallel(
                MA, MF, TL, dt, F, R, holding, resting, LD, LR, out_MA, out_MF, out_MR, chunks
            )
        else:
            step_serial(
                MA, MF, TL, dt, F, R, holding, resting, LD, LR, out_MA, out_MF, out_MR, 0, MA.size
            )
    return status, i


@_jit
def simulate(t, load, MA0, MF0, exact, F, R, holding, resting, LD, LR):
    """The state at the sample times `t` under the load held over each interval: propagated
    exactly and projected onto the feasible set (`exact`), or by one forward-Euler step."""
    n = t.size
    MA = np.empty(n)
    MF = np.empty(n)
    MA[0], MF[0] = MA0, MF0
    ma, mf = MA0, MF0
    for i in range(n - 1):
        dt = t[i + 1] - t[i]
        if exact:
            ma, mf = advance(ma, mf, load[i], dt, F, R, holding, resting, LD, LR)
            ma, mf, _ = project(ma, mf)
        else:
            dMA, dMF = scalar_derivatives(ma, mf, load[i], F, R, holding, resting, LD, LR)
            ma += dt * dMA
            mf += dt * dMF
        MA[i + 1], MF[i + 1] = ma, mf
    return MA, MF
