"""`simulate` and `step`: the 3CC-r under a piecewise-constant target load."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from threecc import _kernels
from threecc._borg import borg
from threecc._csv import format_trajectories
from threecc._model import RELAX, State, model_constants, next_regime, regime, rhs
from threecc._params import Params
from threecc.files import write_text
from threecc.kernels import step_error

METHODS = ("exact", "scipy", "casadi", "euler")
REST_STATE = (0.0, 0.0, 100.0)


@dataclass(frozen=True)
class Trajectory:
    """Compartment sizes over time, as returned by :func:`simulate`.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times, s.
    MA, MF, MR : ndarray, shape (n,)
        Active, fatigued and resting motor units at those times, %MVC.
    load : ndarray, shape (n,)
        Target load held from each sample to the next, %MVC.
    params : Params
    method : str
    """

    t: np.ndarray
    MA: np.ndarray
    MF: np.ndarray
    MR: np.ndarray
    load: np.ndarray
    params: Params
    method: str

    @property
    def state(self) -> State:
        """The compartments as a :class:`State` of arrays."""
        return State(self.MA, self.MF, self.MR)

    def borg(self, slope: float = 0.3) -> np.ndarray:
        """Borg CR10 estimate at each sample, ``slope * M_F`` (:func:`threecc.borg`).

        Examples
        --------
        >>> from threecc import Params, simulate
        >>> traj = simulate([0.0], 0.0, Params.preset("cheema2020"), state0=(0.0, 10.0, 90.0))
        >>> traj.borg(slope=0.3).tolist()  # 0.3 × 10 %MVC
        [3.0]
        """
        return borg(self.MF, slope)

    def as_table(self, slope: float = 0.3) -> dict[str, np.ndarray]:
        """The columns ``time, load, MA, MF, MR, borg`` by name (e.g. for a pandas DataFrame).

        Parameters
        ----------
        slope : float, default 0.3
            Of the ``borg`` column (:meth:`borg`).

        Examples
        --------
        >>> from threecc import Params, simulate
        >>> table = simulate([0.0, 1.0], 30.0, Params.preset("cheema2020")).as_table()
        >>> list(table)
        ['time', 'load', 'MA', 'MF', 'MR', 'borg']
        """
        return {
            "time": self.t,
            "load": self.load,
            "MA": self.MA,
            "MF": self.MF,
            "MR": self.MR,
            "borg": self.borg(slope),
        }

    def to_csv(self, path, *, slope: float = 0.3) -> Path:
        """Write :meth:`as_table` as CSV, atomically, in the format of ``threecc simulate``.

        Every number is written exactly; :func:`threecc.read_csv` reads the file back (the
        compartments as observations).

        Parameters
        ----------
        path : str or os.PathLike
        slope : float, default 0.3

        Returns
        -------
        pathlib.Path
        """
        return write_text(path, format_trajectories([self], slope=slope))

    def __len__(self) -> int:
        return len(self.t)


def _check_params(params) -> None:
    if not isinstance(params, Params):
        raise ValueError(
            f"params must be a threecc.Params (e.g. Params.preset('cheema2020')), "
            f"got {type(params).__name__}"
        )


def _check_rate_spread(params: Params) -> None:
    """Refuse rates too far apart for the closed form (:data:`_kernels.MAX_RATE_SPREAD`)."""
    rates = model_constants(params)
    orders = math.log10(max(rates)) - math.log10(min(rates))  # the ratio itself may overflow
    if not orders <= math.log10(_kernels.MAX_RATE_SPREAD):
        raise ValueError(
            f"the rates F, R, r R, LD, LR of {params} span {orders:.1f} orders of magnitude; "
            f"the exact solver represents at most {math.log10(_kernels.MAX_RATE_SPREAD):.0f} "
            "(double precision)"
        )


def _check_load(load: np.ndarray, name: str = "load") -> None:
    if load.size and not (np.all(np.isfinite(load)) and load.min() >= 0.0 and load.max() <= 100.0):
        bad = load[~(np.isfinite(load) & (load >= 0.0) & (load <= 100.0))].flat[0]
        raise ValueError(f"{name} must be finite and within [0, 100] %MVC, got {bad!r}")


def _check_state(state, name: str = "state0"):
    """``(M_A, M_F)`` of a valid state, renormalised to sum to exactly 100 %MVC."""
    MA, MF, MR = (np.asarray(c, dtype=float) for c in state)
    for label, c in zip(("MA", "MF", "MR"), (MA, MF, MR), strict=True):
        if not (np.all(np.isfinite(c)) and np.all(c >= 0.0) and np.all(c <= 100.0)):
            raise ValueError(f"{name}: {label} must be finite and within [0, 100] %MVC")
    total = MA + MF + MR
    if np.any(np.abs(total - 100.0) > _kernels.SUM_TOLERANCE):
        worst = total.flat[np.argmax(np.abs(total - 100.0))]
        raise ValueError(
            f"{name}: MA + MF + MR must be 100 %MVC (within {_kernels.SUM_TOLERANCE:g}), "
            f"got {worst!r}"
        )
    scale = 100.0 / total  # float noise in a given state shared out
    return MA * scale, MF * scale


def simulate(
    t,
    load,
    params: Params,
    *,
    method: str = "exact",
    state0=None,
    rtol: float | None = None,
    atol: float | None = None,
) -> Trajectory:
    """Simulate the 3CC-r for a target load held constant between samples.

    Parameters
    ----------
    t : array_like, shape (n,)
        Strictly increasing sample times, s.
    load : array_like, shape (n,) or scalar
        Target load at those times, %MVC in [0, 100]; held from each sample to the next
        (zero-order hold). The last value has no interval.
    params : Params
    method : {"exact", "scipy", "casadi", "euler"}
        ``"exact"``: closed form per regime, switch times located exactly (the reference).
        ``"scipy"``: :func:`scipy.integrate.solve_ivp` (DOP853) with events at the regime
        switches. ``"casadi"``: CasADi's CVODES over each hold interval. ``"euler"``: explicit
        Euler on the sample grid (the scheme of earlier implementations, first order).
    state0 : tuple of float, optional
        ``(M_A, M_F, M_R)`` at ``t[0]`` in %MVC, summing to 100; default ``(0, 0, 100)``.
        A sum within 1e-3 %MVC of 100, float noise such as that of printed output, is
        accepted and the three are scaled by ``100 / sum``; a sum further off is an error.
    rtol, atol : float, optional
        Tolerances of the ``"scipy"`` and ``"casadi"`` integrators. Defaults: 1e-10 for SciPy
        and 1e-12 for CasADi (CVODES steps across the regime kinks, so it needs the tighter
        setting to stay within 1e-6 %MVC of the exact solution). Both resolve ``M_A`` only
        to `atol`, so for loads below about ``1e4 * atol`` %MVC the switch at ``M_A = TL``
        is misplaced: lower `atol` there, or use ``"exact"``.

    Returns
    -------
    Trajectory
        ``t, MA, MF, MR`` of the same length as `t`.

    Raises
    ------
    ValueError
        For times that are not finite and strictly increasing, loads outside [0, 100] or not
        finite, an invalid `state0`, an unknown `method`, an Euler step too long to be stable,
        or (``"exact"``) rates more than 1e300 apart, beyond double precision.

    Examples
    --------
    >>> import numpy as np
    >>> from threecc import Params, simulate
    >>> t = np.arange(0.0, 150.5, 0.5)
    >>> traj = simulate(t, np.full(t.shape, 50.0), Params.preset("cheema2020"))
    >>> round(float(traj.MF[-1]), 2)
    76.52
    """
    _check_params(params)
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"t must be a non-empty 1-D array of times, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("t must be finite")
    if np.any(np.diff(t) <= 0.0):
        i = int(np.flatnonzero(np.diff(t) <= 0.0)[0])
        raise ValueError(
            f"t must be strictly increasing; t[{i + 1}] = {t[i + 1]!r} follows t[{i}] = {t[i]!r}"
        )
    load = np.asarray(load, dtype=float)
    if load.ndim == 0:
        load = np.full(t.shape, float(load))
    if load.shape != t.shape:
        raise ValueError(f"load must have the shape of t {t.shape}, got {load.shape}")
    _check_load(load)
    MA0, MF0 = _check_state(REST_STATE if state0 is None else state0)
    if MA0.ndim or MF0.ndim:
        raise ValueError("state0 must be three numbers (MA, MF, MR)")
    default_tolerance = 1e-12 if method == "casadi" else 1e-10
    rtol = default_tolerance if rtol is None else rtol
    atol = default_tolerance if atol is None else atol
    for name, tol in (("rtol", rtol), ("atol", atol)):
        if not (np.isfinite(tol) and tol > 0):
            raise ValueError(f"{name} must be positive, got {tol!r}")
    solver = {
        "exact": _simulate_exact,
        "scipy": _simulate_scipy,
        "casadi": _simulate_casadi,
        "euler": _simulate_euler,
    }[method]
    if method == "exact":
        _check_rate_spread(params)
    MA, MF = solver(t, load, params, float(MA0), float(MF0), rtol, atol)
    if not (np.all(np.isfinite(MA)) and np.all(np.isfinite(MF))):
        # Never a silent NaN: a bug or an integrator's failure, to be reported as such.
        raise RuntimeError(f"method={method!r} produced non-finite compartments for {params}")
    MA = np.clip(MA, 0.0, 100.0)
    MF = np.clip(MF, 0.0, 100.0 - MA)
    MR = (100.0 - MA) - MF
    return Trajectory(t=t, MA=MA, MF=MF, MR=MR, load=load, params=params, method=method)


def _simulate_exact(t, load, params, MA0, MF0, rtol, atol):
    return _kernels.simulate(t, load, MA0, MF0, True, *model_constants(params))


def _simulate_euler(t, load, params, MA0, MF0, rtol, atol):
    dt = np.diff(t)
    stable = 1.0 / max(params.LD + params.F, params.LR + params.F, params.r * params.R)
    if dt.size and dt.max() > stable:
        raise ValueError(
            f"method='euler' is unstable for steps longer than {stable:.4g} s "
            f"(1/(L + F)); the longest step is {dt.max():.4g} s. Use method='exact' "
            "or a finer time grid."
        )
    return _kernels.simulate(t, load, MA0, MF0, False, *model_constants(params))


def _simulate_scipy(t, load, params, MA0, MF0, rtol, atol):
    from scipy.integrate import solve_ivp

    def leaves_relax(_, y, TL, *args):
        return y[0] - TL

    def crosses_surface(_, y, TL, *args):
        return y[1] - (100.0 - TL)

    leaves_relax.terminal = crosses_surface.terminal = True
    leaves_relax.direction = -1.0

    n = t.size
    MA = np.empty(n)
    MF = np.empty(n)
    MA[0], MF[0] = MA0, MF0
    y = np.array([MA0, MF0, 100.0 - MA0 - MF0])
    for i in range(n - 1):
        TL = float(load[i])
        start, end = t[i], t[i + 1]
        reg = int(regime(y[0], y[1], TL))
        # As in the exact kernel: switches beyond the bound are rounding at an equilibrium on
        # the surface, and the last segment runs without events.
        for segment in range(_kernels.MAX_SEGMENTS):
            if segment == _kernels.MAX_SEGMENTS - 1:
                events = []
            elif reg == RELAX:
                events = [leaves_relax] if TL > 0 else []
            else:
                crosses_surface.direction = 1.0 if reg == 0 else -1.0
                events = [crosses_surface]
            sol = solve_ivp(
                rhs,
                (start, end),
                y,
                method="DOP853",
                args=(TL, params, reg),
                events=events,
                rtol=rtol,
                atol=atol,
            )
            if not sol.success:
                raise RuntimeError(f"solve_ivp failed on [{start}, {end}]: {sol.message}")
            y = sol.y[:, -1].copy()
            if sol.status != 1:
                break
            # A switch: land on the surface exactly and continue in the next regime.
            start = float(sol.t_events[0][0])
            if reg == RELAX:
                y[0] = TL
            else:
                y[1] = 100.0 - TL
            y[2] = 100.0 - y[0] - y[1]
            reg = int(next_regime(reg, y[1], TL))
            if start >= end:
                break
        MA[i + 1], MF[i + 1] = y[0], y[1]
    return MA, MF


def _simulate_casadi(t, load, params, MA0, MF0, rtol, atol):
    from threecc._casadi import hold_integrator, numeric_parameters

    integrator = hold_integrator(params.recovery, rtol, atol)
    steps = integrator.mapaccum(t.size - 1)
    p = np.vstack([load[:-1], np.diff(t), np.tile(numeric_parameters(params), (t.size - 1, 1)).T])
    try:
        out = steps(x0=np.array([MA0, MF0]), p=p)
    except RuntimeError as error:
        reason = str(error).strip().splitlines()[-1]
        raise RuntimeError(
            f"CVODES failed ({reason}); method='exact' has no such limitation"
        ) from None
    xf = np.asarray(out["xf"]).reshape(2, -1)
    return np.concatenate([[MA0], xf[0]]), np.concatenate([[MF0], xf[1]])


def step(state, load, dt, params: Params) -> State:
    """Advance many 3CC-r compartments by one interval of constant load, exactly.

    The batched stepper of the RL environment: arrays of any (broadcastable) shape, regime
    switches inside the step located in closed form, so any `dt` is exact and no compartment
    ever goes negative or loses mass.

    Parameters
    ----------
    state : State or tuple of array_like
        ``(M_A, M_F, M_R)`` in %MVC, each summing to 100 (within 1e-3 %MVC: such float
        noise is removed by scaling the three by ``100 / sum``).
    load : array_like
        Target load over the step, %MVC in [0, 100]; broadcasts against the state.
    dt : float or array_like
        Step length, s (>= 0).
    params : Params

    Returns
    -------
    State
        The compartments after `dt`, arrays of the broadcast shape.

    Raises
    ------
    ValueError
        For loads outside [0, 100], negative or non-finite `dt`, an invalid state, or rates
        more than 1e300 apart (beyond double precision).

    Examples
    --------
    >>> import numpy as np
    >>> from threecc import Params, State, step
    >>> s = State(np.zeros(6), np.zeros(6), np.full(6, 100.0))
    >>> s = step(s, np.array([0, 10, 20, 30, 40, 50.0]), 1.0, Params.preset("cheema2020"))
    >>> np.round(s.MA, 3)
    array([ 0.   ,  9.985, 19.97 , 29.955, 39.94 , 49.925])
    """
    _check_params(params)
    _check_rate_spread(params)
    if len(state) != 3:
        raise ValueError(f"state must be three arrays (MA, MF, MR), got {len(state)} items")
    MA, MF, MR, load = (np.asarray(x, dtype=float) for x in (*state, load))
    dt = np.asarray(dt, dtype=float)
    shape = MA.shape
    if len(shape) != 1 or MF.shape != shape or MR.shape != shape or load.shape != shape:
        try:
            shape = np.broadcast_shapes(shape, MF.shape, MR.shape, load.shape, dt.shape)
        except ValueError:
            shapes = ", ".join(str(a.shape) for a in (MA, MF, MR, load, dt))
            raise ValueError(f"state, load and dt must broadcast together, got {shapes}") from None
        MA, MF, MR, load = (
            np.ascontiguousarray(np.broadcast_to(a, shape)).ravel() for a in (MA, MF, MR, load)
        )
    if dt.size != 1:
        dt = np.ascontiguousarray(np.broadcast_to(dt, shape)).ravel()
    dt = dt.reshape(-1)
    total = MA + MF + MR
    if np.any(total != 100.0):
        # Float noise is shared out; states further off (and NaN) reach the kernel's check.
        noise = np.abs(total - 100.0) <= _kernels.SUM_TOLERANCE
        scale = np.where(noise, 100.0 / np.where(noise, total, 100.0), 1.0)
        MA, MF, MR = MA * scale, MF * scale, MR * scale
    out = np.empty((3, MA.size))
    status, i = _kernels.step_many(
        MA, MF, MR, load, dt, *model_constants(params), out[0], out[1], out[2]
    )
    if status != _kernels.OK:
        j = 0 if status == _kernels.BAD_DT and dt.size == 1 else i
        raise ValueError(step_error(status, MA[i], MF[i], MR[i], load[i], dt[j]))
    if len(shape) == 1:
        return State(out[0], out[1], out[2])
    return State(out[0].reshape(shape), out[1].reshape(shape), out[2].reshape(shape))
