"""Fitting 3CC-r parameters to Borg ratings or to fatigue series.

The fit is a weighted nonlinear least-squares problem in the logarithms of the free
parameters: rates are positive and span orders of magnitude, so the log scale both keeps every
trial value valid and conditions the problem (``F ≈ 0.01`` and ``L_D ≈ 10`` become numbers of
the same size). Two backends solve it:

- ``"scipy"``: :func:`scipy.optimize.least_squares` (trust-region reflective, bounds) around
  :func:`threecc.simulate`, with a finite-difference Jacobian. Any simulation method works.
- ``"casadi"``: the whole fit as one NLP for IPOPT, with exact first and second derivatives
  from CasADi's automatic differentiation (:mod:`threecc._fit_casadi`).

Uncertainty is the usual asymptotic one of nonlinear regression: the covariance of the log
parameters is ``s² (JᵀJ)⁻¹`` at the optimum with ``s² = Σe² / (m - k)``, and the confidence
interval is the Student-t interval on the log scale mapped back (so it stays positive).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from threecc._fit_problem import MODEL_PARAMETERS, Group, Outcome, Problem, Series
from threecc._params import Params
from threecc._simulate import METHODS, Trajectory, simulate
from threecc.checks import positive

#: Parameters that can be fitted: the 3CC-r rates and gains, and the Borg slope.
FIT_PARAMETERS = ("F", "R", "r", "LD", "LR", "slope")
#: What an observation can be: a Borg CR10 rating or one compartment, %MVC.
OBSERVABLES = ("borg", "MF", "MA", "MR")
BACKENDS = ("scipy", "casadi")
#: Hessians of the CasADi/IPOPT backend.
HESSIANS = ("exact", "gauss-newton")

#: Default search box of each parameter (rates and gains in 1/s, slope in Borg units per %MVC).
DEFAULT_BOUNDS = {
    "F": (1e-6, 1.0),
    "R": (1e-6, 1.0),
    "r": (1.0, 1000.0),
    "LD": (1e-2, 1000.0),
    "LR": (1e-2, 1000.0),
    "slope": (1e-3, 10.0),
}
#: A parameter whose standard error exceeds this fraction of its value is reported as not
#: identifiable: its 95 % interval then spans more than a factor of e² ≈ 7 either way.
MAX_RELATIVE_STDERR = 1.0
# Directions of the scaled Jacobian with singular values below this fraction of the largest
# are treated as exactly flat: the data do not depend on them at all.
_RANK_RTOL = 1e-10


class IdentifiabilityWarning(UserWarning):
    """The data cannot determine some fitted parameter (see :attr:`FitResult.identifiable`)."""


def _as_1d(value, name: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers") from None
    if array.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {array.shape}")
    return array


def _plain_number(value) -> float | None:
    """A float for JSON: ``None`` for inf and NaN, which JSON cannot hold."""
    value = float(value)
    return value if math.isfinite(value) else None


@dataclass(frozen=True, eq=False)
class Recording:
    """One recording: a load series and what was observed while it was held.

    Parameters
    ----------
    t : array_like, shape (n,)
        Strictly increasing sample times of the load, s.
    load : array_like, shape (n,)
        Target load at those times, %MVC in [0, 100], held until the next sample
        (the convention of :func:`threecc.simulate`).
    borg : array_like, shape (n,) or (m,), optional
        Borg CR10 ratings (>= 0); NaN where none was given.
    MF, MA, MR : array_like, shape (n,) or (m,), optional
        Observed compartments, %MVC in [0, 100]; NaN where not observed.
    t_obs : array_like, shape (m,), optional
        Times of the observations, s, within ``[t[0], t[-1]]``, when they are not the load's
        sample times (e.g. ratings asked between samples). Default: the observations are at `t`.
    state0 : tuple of float, optional
        ``(M_A, M_F, M_R)`` at ``t[0]``, %MVC; default rested ``(0, 0, 100)``.
    name : str, optional
        Label used in messages and plots; default ``"recording <i>"``.

    Raises
    ------
    ValueError
        If shapes disagree, times are not strictly increasing, loads or observations are out of
        range, or nothing is observed; the message names the argument.
    """

    t: np.ndarray
    load: np.ndarray
    borg: np.ndarray | None = None
    MF: np.ndarray | None = None
    MA: np.ndarray | None = None
    MR: np.ndarray | None = None
    t_obs: np.ndarray | None = None
    state0: tuple[float, float, float] | None = None
    name: str | None = None

    def __post_init__(self) -> None:
        label = f"Recording {self.name!r}" if self.name else "Recording"
        t = _as_1d(self.t, f"{label}: t")
        if t.size < 2:
            raise ValueError(f"{label}: t needs at least two samples, got {t.size}")
        if not np.all(np.isfinite(t)):
            raise ValueError(f"{label}: t must be finite")
        steps = np.diff(t)
        if np.any(steps <= 0.0):
            i = int(np.flatnonzero(steps <= 0.0)[0])
            raise ValueError(
                f"{label}: t must be strictly increasing; t[{i + 1}] = {float(t[i + 1])!r} "
                f"follows t[{i}] = {float(t[i])!r}"
            )
        load = _as_1d(self.load, f"{label}: load")
        if load.shape != t.shape:
            raise ValueError(f"{label}: load must have the shape of t {t.shape}, got {load.shape}")
        bad = ~(np.isfinite(load) & (load >= 0.0) & (load <= 100.0))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"{label}: load must be within [0, 100] %MVC, got load[{i}] = {float(load[i])!r}"
            )
        if self.t_obs is None:
            t_obs = None
            n_obs = t.size
        else:
            t_obs = _as_1d(self.t_obs, f"{label}: t_obs")
            n_obs = t_obs.size
            outside = ~(np.isfinite(t_obs) & (t_obs >= t[0]) & (t_obs <= t[-1]))
            if outside.any():
                i = int(np.flatnonzero(outside)[0])
                raise ValueError(
                    f"{label}: t_obs must lie within [t[0], t[-1]] = "
                    f"[{float(t[0])!r}, {float(t[-1])!r}] s, got t_obs[{i}] = {float(t_obs[i])!r}"
                )
        observed = 0
        for kind in OBSERVABLES:
            values = getattr(self, kind)
            if values is None:
                continue
            values = _as_1d(values, f"{label}: {kind}")
            if values.shape != (n_obs,):
                where = "t_obs" if t_obs is not None else "t"
                raise ValueError(
                    f"{label}: {kind} must have the shape of {where} ({n_obs},), got {values.shape}"
                )
            upper = math.inf if kind == "borg" else 100.0
            given = ~np.isnan(values)
            bad = given & ~(np.isfinite(values) & (values >= 0.0) & (values <= upper))
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                allowed = ">= 0" if kind == "borg" else "within [0, 100] %MVC"
                raise ValueError(
                    f"{label}: {kind} must be {allowed} (NaN where not observed), "
                    f"got {kind}[{i}] = {float(values[i])!r}"
                )
            observed += int(given.sum())
            object.__setattr__(self, kind, values)
        if observed == 0:
            raise ValueError(
                f"{label}: nothing is observed; give borg, MF, MA or MR values (not all NaN)"
            )
        if self.state0 is not None:
            state0 = tuple(float(c) for c in self.state0)
            if len(state0) != 3:
                raise ValueError(f"{label}: state0 must be (MA, MF, MR), got {self.state0!r}")
            object.__setattr__(self, "state0", state0)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "load", load)
        object.__setattr__(self, "t_obs", t_obs)


def _prepare(recording: Recording, name: str, sigma: Mapping[str, float]) -> Series:
    t, load = recording.t, recording.load
    if recording.t_obs is None:
        grid, grid_load, obs_index = t, load, np.arange(t.size)
    else:
        grid = np.union1d(t, recording.t_obs)
        # Zero-order hold: an observation time inside a sample interval sees that interval's load.
        grid_load = load[np.searchsorted(t, grid, side="right") - 1]
        obs_index = np.searchsorted(grid, recording.t_obs)
    obs_t = grid[obs_index]
    groups = []
    for kind in OBSERVABLES:
        values = getattr(recording, kind)
        if values is None:
            continue
        given = ~np.isnan(values)
        if given.any():
            index = obs_index[given]
            groups.append(Group(kind, index, obs_t[given], values[given], 1.0 / sigma[kind]))
    return Series(name, grid, grid_load, recording.state0, tuple(groups))


@dataclass(frozen=True, repr=False)
class FitResult:
    """Outcome of :func:`fit`.

    Attributes
    ----------
    params : Params
        The model parameters at the optimum (fitted and fixed ones).
    slope : float
        Borg slope at the optimum (fitted, or the fixed value), Borg units per %MVC.
    values : dict of str to float
        Every parameter by name (F, R, r, LD, LR, slope), fitted or fixed.
    free : tuple of str
        The fitted parameters, in the order of `covariance`.
    stderr : dict of str to float
        Standard error of each fitted parameter, in its own unit (first order:
        ``value × standard error of its logarithm``); ``inf`` where not identifiable.
    ci : dict of str to (float, float)
        Confidence interval of each fitted parameter at level `confidence`: Student t on the
        log scale (so always positive), intersected with the search bounds; the bounds
        themselves where the data do not depend on the parameter.
    confidence : float
        Level of `ci`, e.g. 0.95.
    covariance : ndarray, shape (k, k)
        Covariance of the fitted parameters (natural units, first order); NaN in the rows and
        columns of parameters that are not identifiable.
    identifiable : dict of str to bool
        False where the data cannot determine the parameter: the fit does not depend on it
        (e.g. ``r`` without any relaxation in the load), it trades off exactly against others,
        or its relative standard error exceeds :data:`MAX_RELATIVE_STDERR`.
    at_bound : dict of str to bool
        True where the optimum lies on the search bound (the interval is then not reliable).
    residuals : ndarray, shape (m,)
        Model minus data at every observation, in the data's unit (Borg or %MVC).
    data, times : ndarray, shape (m,)
        The observed values and their times, s.
    kinds : ndarray of str, shape (m,)
        What each observation is: ``"borg"``, ``"MF"``, ``"MA"`` or ``"MR"``.
    recording : ndarray of int, shape (m,)
        Index of the recording each observation belongs to.
    rmse : float
        Root-mean-square of `residuals`.
    rmse_by_kind : dict of str to float
        RMSE of each kind of observation (meaningful when kinds with different units are mixed).
    trajectories : tuple of Trajectory
        The fitted model on each recording's simulation grid (load samples and observation
        times).
    names : tuple of str
        Recording names, in the order of `trajectories`.
    success : bool
        Whether the optimiser converged (and, for the CasADi backend, its model agreed with
        the exact simulation at the optimum).
    message : str
        The optimiser's message.
    nfev : int
        Number of model evaluations: simulations of all recordings (SciPy, finite differences
        included), or evaluations of the objective, gradient and Hessian (CasADi).
    niter : int
        Optimiser iterations.
    backend, method : str
        Backend and simulation method used.
    time : float
        Wall-clock time of the fit, s.
    """

    params: Params
    slope: float
    values: dict[str, float]
    free: tuple[str, ...]
    stderr: dict[str, float]
    ci: dict[str, tuple[float, float]]
    confidence: float
    covariance: np.ndarray
    identifiable: dict[str, bool]
    at_bound: dict[str, bool]
    residuals: np.ndarray
    data: np.ndarray
    times: np.ndarray
    kinds: np.ndarray
    recording: np.ndarray
    rmse: float
    rmse_by_kind: dict[str, float]
    trajectories: tuple[Trajectory, ...]
    names: tuple[str, ...]
    success: bool
    message: str
    nfev: int
    niter: int
    backend: str
    method: str
    time: float = field(default=0.0)

    def __repr__(self) -> str:
        fitted = ", ".join(f"{name}={self.values[name]:.6g}" for name in self.free)
        return (
            f"FitResult({fitted}, rmse={self.rmse:.4g}, success={self.success}, "
            f"nfev={self.nfev}, backend={self.backend!r})"
        )

    @property
    def x(self) -> np.ndarray:
        """The fitted values as a vector, in the order of `free` (as SciPy's ``result.x``)."""
        return np.array([self.values[name] for name in self.free])

    def to_dict(self) -> dict:
        """The result as plain Python values, ready for :func:`json.dumps`.

        Keys: ``params`` (every parameter by name), ``recovery``, ``free``, ``x``,
        ``stderr``, ``ci``, ``confidence``, ``identifiable``, ``at_bound``, ``rmse``,
        ``rmse_by_kind``, ``n_observations``, ``success``, ``message``, ``nfev``, ``niter``,
        ``backend``, ``method``, ``time``. Infinite or NaN numbers (e.g. the standard error of
        a parameter that is not identifiable) become ``None``, which JSON can hold; the arrays
        of residuals and trajectories are left out.

        Examples
        --------
        >>> import json
        >>> from threecc import Params, Recording, fit, simulate
        >>> t = [0.0, 60.0, 90.0, 150.0]
        >>> truth = simulate(t, [30.0, 0.0, 30.0, 0.0], Params.preset("cheema2020"))
        >>> data = Recording(t, [30.0, 0.0, 30.0, 0.0], MF=truth.MF)
        >>> result = fit([data], ["F"], Params.preset("cheema2020", F=0.02))
        >>> round(json.loads(json.dumps(result.to_dict()))["params"]["F"], 4)
        0.0146
        """
        return {
            "params": {name: _plain_number(value) for name, value in self.values.items()},
            "recovery": self.params.recovery,
            "free": list(self.free),
            "x": [_plain_number(value) for value in self.x],
            "stderr": {name: _plain_number(value) for name, value in self.stderr.items()},
            "ci": {
                name: [_plain_number(low), _plain_number(high)]
                for name, (low, high) in self.ci.items()
            },
            "confidence": float(self.confidence),
            "identifiable": {name: bool(value) for name, value in self.identifiable.items()},
            "at_bound": {name: bool(value) for name, value in self.at_bound.items()},
            "rmse": _plain_number(self.rmse),
            "rmse_by_kind": {k: _plain_number(v) for k, v in self.rmse_by_kind.items()},
            "n_observations": int(self.residuals.size),
            "success": bool(self.success),
            "message": str(self.message),
            "nfev": int(self.nfev),
            "niter": int(self.niter),
            "backend": self.backend,
            "method": self.method,
            "time": float(self.time),
        }

    def predict(self, t, recording: int = 0, kind: str = "borg") -> np.ndarray:
        """The fitted model at any times of a recording.

        Parameters
        ----------
        t : array_like, shape (n,)
            Times within the recording, s.
        recording : int, default 0
            Index of the recording (order of `names`).
        kind : {"borg", "MF", "MA", "MR"}, default "borg"
            What to predict: the Borg rating ``slope * M_F`` or a compartment, %MVC.

        Returns
        -------
        ndarray, shape (n,)

        Notes
        -----
        The times are merged into the recording's simulation grid (the load held between
        samples), which leaves ``"exact"`` results unchanged but refines ``"euler"`` steps.
        """
        if kind not in OBSERVABLES:
            raise ValueError(f"kind must be one of {OBSERVABLES}, got {kind!r}")
        if not (isinstance(recording, (int, np.integer)) and 0 <= recording < len(self.names)):
            raise ValueError(f"recording must be in 0..{len(self.names) - 1}, got {recording!r}")
        traj = self.trajectories[recording]
        t = _as_1d(t, "t")
        if not np.all((t >= traj.t[0]) & (t <= traj.t[-1])):
            raise ValueError(
                f"t must lie within the recording, [{float(traj.t[0])!r}, {float(traj.t[-1])!r}] s"
            )
        grid = np.union1d(traj.t, t)
        load = traj.load[np.searchsorted(traj.t, grid, side="right") - 1]
        state0 = (traj.MA[0], traj.MF[0], traj.MR[0])
        sim = simulate(grid, load, self.params, method=self.method, state0=state0)
        index = np.searchsorted(grid, t)
        return self.slope * sim.MF[index] if kind == "borg" else getattr(sim, kind)[index]

    def summary(self) -> str:
        """A table of the fitted values with uncertainty, the fixed values and the RMSE."""
        level = f"{100 * self.confidence:g} % CI"
        rows = [("parameter", "value", "std. error", level, "")]
        for name in self.free:
            low, high = self.ci[name]
            note = [] if self.identifiable[name] else ["not identifiable"]
            if self.at_bound[name]:
                note.append("at bound")
            se = self.stderr[name]
            rows.append(
                (
                    name,
                    f"{self.values[name]:.6g}",
                    f"{se:.3g}" if math.isfinite(se) else "inf",
                    f"[{low:.6g}, {high:.6g}]",
                    ", ".join(note),
                )
            )
        widths = [max(len(row[i]) for row in rows) for i in range(4)]
        lines = [
            "  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=False))
            + ("  " + row[4] if row[4] else "")
            for row in rows
        ]
        fixed = [name for name in FIT_PARAMETERS if name not in self.free]
        lines.append("fixed: " + ", ".join(f"{name} = {self.values[name]:g}" for name in fixed))
        counts = {kind: int(np.sum(self.kinds == kind)) for kind in self.rmse_by_kind}
        lines.append(
            "RMSE "
            + ", ".join(
                f"{self.rmse_by_kind[kind]:.4g} ({counts[kind]} {kind} values)"
                for kind in self.rmse_by_kind
            )
        )
        status = "converged" if self.success else "did not converge"
        lines.append(
            f"{status} ({self.backend}, method {self.method!r}): {self.nfev} model "
            f"evaluations, {self.niter} iterations, {self.time:.3g} s; {self.message}"
        )
        return "\n".join(lines)


def _check_free(free) -> tuple[str, ...]:
    if isinstance(free, str):
        free = [name.strip() for name in free.split(",")]
    free = tuple(free)
    if not free:
        raise ValueError(f"free must name at least one of {FIT_PARAMETERS}")
    for name in free:
        if name not in FIT_PARAMETERS:
            raise ValueError(f"free: unknown parameter {name!r}; choose from {FIT_PARAMETERS}")
    if len(set(free)) != len(free):
        raise ValueError(f"free names a parameter twice: {free}")
    # A canonical order, so that results do not depend on how the caller listed them.
    return tuple(name for name in FIT_PARAMETERS if name in free)


def _bounds(free, bounds, method, series, start) -> tuple[np.ndarray, np.ndarray]:
    bounds = dict(bounds or {})
    for name in bounds:
        if name not in free:
            raise ValueError(f"bounds: {name!r} is not a free parameter (free: {free})")
    lower, upper = [], []
    for name in free:
        low, high = bounds.get(name, DEFAULT_BOUNDS[name])
        low = positive(low, f"bounds[{name!r}] lower")
        high = positive(high, f"bounds[{name!r}] upper")
        if not low < high:
            raise ValueError(f"bounds[{name!r}] must have lower < upper, got ({low}, {high})")
        if name == "r" and low < 1.0:
            raise ValueError(f"bounds['r'] lower must be >= 1 (r boosts recovery), got {low}")
        if not low <= start[name] <= high:
            raise ValueError(
                f"the starting value of {name} ({start[name]:g}) lies outside its bounds "
                f"[{low:g}, {high:g}]; pass start={{{name!r}: ...}} or wider bounds"
            )
        lower.append(low)
        upper.append(high)
    if method == "euler":
        _check_euler_box(free, lower, upper, start, series)
    return np.log(lower), np.log(upper)


def _check_euler_box(free, lower, upper, start, series) -> None:
    """Explicit Euler must stay stable over the whole search box, or the fit would stop."""
    high = dict(start)
    high.update(zip(free, upper, strict=True))
    dt = max(float(np.max(np.diff(s.t))) for s in series)
    fastest = max(high["LD"] + high["F"], high["LR"] + high["F"], high["r"] * high["R"])
    if fastest * dt > 1.0:
        culprits = [name for name in ("F", "R", "r", "LD", "LR") if name in free]
        raise ValueError(
            f"method='euler' is unstable for rates above 1/dt = {1 / dt:.4g} 1/s (longest step "
            f"{dt:.4g} s), but the search box reaches max(LD + F, LR + F, r R) = {fastest:.4g}; "
            f"lower the upper bounds of {', '.join(culprits)} or use method='exact'"
        )


def fit(
    recordings: Recording | Sequence[Recording],
    free: Sequence[str] | str = ("F", "R"),
    params: Params | str = "cheema2020",
    *,
    slope: float = 0.3,
    start: Mapping[str, float] | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    backend: str = "scipy",
    method: str = "exact",
    sigma: Mapping[str, float] | None = None,
    confidence: float = 0.95,
    hessian: str = "exact",
    max_iter: int | None = None,
    tol: float = 1e-10,
    callback: Callable[[int, float], object] | None = None,
) -> FitResult:
    """Fit 3CC-r parameters (and the Borg slope) to ratings or fatigue series.

    Parameters
    ----------
    recordings : Recording or sequence of Recording
        The data. Several recordings (subjects, conditions) share the fitted parameters, each
        with its own load series and initial state.
    free : sequence of str or comma-separated str, default ("F", "R")
        Parameters to fit, any of ``F, R, r, LD, LR, slope``; the others stay fixed.
    params : Params or str, default "cheema2020"
        Values of the fixed parameters and starting values of the free ones, or the name of a
        preset (:func:`threecc.presets`). Its `recovery` reading is kept.
    slope : float, default 0.3
        Borg CR10 units per %MVC of ``M_F`` (:func:`threecc.borg`): fixed value, or starting
        value if ``"slope"`` is free.
    start : mapping of str to float, optional
        Starting values of free parameters, replacing those from `params` and `slope`.
    bounds : mapping of str to (float, float), optional
        Search interval of free parameters; default :data:`DEFAULT_BOUNDS` (``r >= 1`` always).
    backend : {"scipy", "casadi"}, default "scipy"
        ``"scipy"``: :func:`scipy.optimize.least_squares` around :func:`threecc.simulate`, with
        finite differences; works with every simulation method. ``"casadi"``: one NLP solved by
        IPOPT with exact derivatives; methods ``"exact"`` and ``"euler"``. See Notes.
    method : {"exact", "euler", "scipy", "casadi"}, default "exact"
        Simulation method (:func:`threecc.simulate`). ``"euler"`` reproduces results computed
        with explicit Euler on the sample grid.
    sigma : mapping of str to float, optional
        Noise scale of each kind of observation (``borg``, ``MF``, ``MA``, ``MR``); residuals are
        divided by it. Only the ratios matter (the overall scale is estimated from the
        residuals), so it is needed only when kinds with different units are fitted together.
    confidence : float, default 0.95
        Level of the confidence intervals, in (0, 1).
    hessian : {"exact", "gauss-newton"}, default "exact"
        Hessian of the objective that the CasADi backend gives IPOPT: the exact one (second-order
        sensitivities), or ``JᵀJ`` (exact first derivatives only; cheaper per iteration, and
        exact at zero residual). The optimum is the same; only the path to it differs. The
        SciPy backend always works with its own Gauss-Newton model.
    max_iter : int, optional
        Limit on model evaluations (SciPy) or IPOPT iterations (CasADi); default 200 × (k + 1)
        and 200.
    tol : float, default 1e-10
        Convergence tolerance: ``ftol = xtol = gtol`` of SciPy; for IPOPT the ``tol`` of the
        final solve near a bound (its main solve uses at least IPOPT's default 1e-8, and stops
        too when the objective improves by less than 1e-8 over five iterations).
    callback : callable, optional
        ``callback(count, rmse)``, called after each model evaluation (SciPy) or IPOPT
        iteration (CasADi) with that count and the current RMSE of the weighted residuals;
        meant for progress reports.

    Returns
    -------
    FitResult

    Raises
    ------
    ValueError
        For unknown or repeated names, invalid bounds or starting values, a free ``slope``
        without Borg ratings, no more observations than free parameters, an unknown backend or
        method, or a method the backend does not support.

    Warns
    -----
    IdentifiabilityWarning
        When some fitted parameter is not identifiable from the data (see
        :attr:`FitResult.identifiable`).

    Notes
    -----
    **Which backend.** The SciPy backend is the robust default: any simulation method, no
    set-up cost, and each model evaluation is one compiled simulation; its Jacobian costs
    ``2k`` simulations. The CasADi backend differentiates the model exactly (forward
    sensitivities of the discretised model, first and second order), so its gradients and
    standard errors carry no finite-difference error and it needs fewer iterations; but each
    of its evaluations runs in CasADi's virtual machine, much slower than the compiled
    simulator, and with ``method="exact"`` the exact Hessian is the costly part
    (``hessian="gauss-newton"`` reaches the same optimum faster). The costs of both are
    measured by ``benchmarks/bench_fit.py`` and compared in the command line's documentation
    ("Which backend"). Prefer CasADi when derivative accuracy matters (many free parameters,
    standard errors to many digits) or to cross-check a fit. Its ``"exact"`` step follows
    every switch of the model in closed form, the resting pool running out included (that
    time by Newton's method, built only when the trajectory gets there), except a return from
    exhaustion inside one sample interval; the optimum is checked against
    :func:`threecc.simulate`, and a mismatch is reported as a failure that names the SciPy
    backend.

    **Kinks.** With sample-to-sample noise in the load, ``M_A`` sits 0.15 % under ``TL``
    while holding and every small load drop may or may not start a relaxation with the boosted
    recovery ``r R`` (thesis reading), depending on ``L_D`` and ``F``: the objective then has
    small kinks. Both optimisers stop where the objective no longer decreases, and poorly
    determined parameters may end a little apart between them, well within their error bars.

    **Identifiability.** A parameter the residuals do not depend on (a zero column of the
    Jacobian, e.g. ``r`` when the load never drops), or that trades off exactly against others,
    gets an infinite standard error; one whose relative standard error exceeds
    :data:`MAX_RELATIVE_STDERR` is also flagged. Either way a warning names it and
    ``identifiable[name]`` is False, rather than a value with a misleadingly small error bar.

    Examples
    --------
    >>> import numpy as np
    >>> from threecc import Params, Recording, fit, simulate
    >>> t = np.arange(0.0, 301.0, 1.0)
    >>> load = np.where(t % 100 < 60, 40.0, 0.0)  # 60 s at 40 %MVC, 40 s rest, three times
    >>> truth = simulate(t, load, Params.preset("cheema2020"))
    >>> result = fit(Recording(t, load, MF=truth.MF), ["F", "R"], "cheema2020",
    ...              start={"F": 0.01, "R": 0.005})
    >>> print(f"{result.values['F']:.4f} {result.values['R']:.4f}")
    0.0146 0.0022
    """
    started = time.perf_counter()
    if isinstance(recordings, Recording):
        recordings = [recordings]
    recordings = list(recordings)
    if not recordings or not all(isinstance(r, Recording) for r in recordings):
        raise ValueError("recordings must be a Recording or a non-empty sequence of them")
    free = _check_free(free)
    if isinstance(params, str):
        params = Params.preset(params)
    if not isinstance(params, Params):
        raise ValueError(f"params must be a threecc.Params or a preset name, got {params!r}")
    slope = positive(slope, "slope")
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if backend == "casadi" and method not in ("exact", "euler"):
        raise ValueError(
            f"backend='casadi' supports method 'exact' or 'euler', got {method!r} "
            "(use backend='scipy' for the numerical integrators)"
        )
    if hessian not in HESSIANS:
        raise ValueError(f"hessian must be one of {', '.join(HESSIANS)}, got {hessian!r}")
    if not (isinstance(confidence, (int, float)) and 0.0 < confidence < 1.0):
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    if not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol > 0):
        raise ValueError(f"tol must be positive, got {tol!r}")
    if max_iter is not None and (
        isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1
    ):
        raise ValueError(f"max_iter must be a positive integer, got {max_iter!r}")
    sigma = dict(sigma or {})
    for kind in sigma:
        if kind not in OBSERVABLES:
            raise ValueError(f"sigma: unknown observation {kind!r}; choose from {OBSERVABLES}")
        sigma[kind] = positive(sigma[kind], f"sigma[{kind!r}]")
    sigma = {kind: sigma.get(kind, 1.0) for kind in OBSERVABLES}

    series = tuple(
        _prepare(rec, rec.name or f"recording {i}", sigma) for i, rec in enumerate(recordings)
    )
    kinds = {g.kind for s in series for g in s.groups}
    if "slope" in free and "borg" not in kinds:
        raise ValueError("slope is free but no Borg ratings are given: nothing can determine it")

    start_values = {name: getattr(params, name) for name in MODEL_PARAMETERS}
    start_values["slope"] = slope
    for name, value in dict(start or {}).items():
        if name not in free:
            raise ValueError(f"start: {name!r} is not a free parameter (free: {free})")
        start_values[name] = positive(value, f"start[{name!r}]")
    lower, upper = _bounds(free, bounds, method, series, start_values)
    base = params.replace(**{name: start_values[name] for name in MODEL_PARAMETERS})
    problem = Problem(
        free, base, start_values["slope"], lower, upper, series, method, callback=callback
    )
    problem.box = {name: tuple(dict(bounds or {}).get(name, DEFAULT_BOUNDS[name])) for name in free}
    problem.box = {name: (float(low), float(high)) for name, (low, high) in problem.box.items()}
    k, m = len(free), problem.n_obs
    if m <= k:
        raise ValueError(
            f"{m} observations cannot determine {k} free parameters; give more than {k}"
        )
    q0 = np.log([start_values[name] for name in free])
    q0 = np.clip(q0, lower, upper)  # rounding of log/exp must not leave the box
    problem.simulate(q0)  # fails early, with the simulator's message, on e.g. a bad state0

    if backend == "scipy":
        outcome = _solve_scipy(problem, q0, max_iter, tol)
    else:
        # CasADi is an optional dependency: loaded only when its backend is asked for.
        from threecc._fit_casadi import solve

        outcome = solve(problem, q0, max_iter, tol, hessian)
    return _finish(problem, outcome, confidence, backend, time.perf_counter() - started)


def _solve_scipy(problem: Problem, q0, max_iter, tol) -> Outcome:
    from scipy.optimize import least_squares

    k = len(problem.free)
    solution = least_squares(
        problem.weighted_residuals,
        q0,
        # Central differences: the Jacobian also gives the standard errors, so its error
        # (about eps^(2/3) rather than eps^(1/2)) matters beyond convergence.
        jac="3-point",
        bounds=(problem.lower, problem.upper),
        method="trf",
        x_scale=1.0,
        ftol=tol,
        xtol=tol,
        gtol=tol,
        max_nfev=max_iter if max_iter is not None else 200 * (k + 1),
    )
    return Outcome(
        q=solution.x,
        jacobian=np.atleast_2d(solution.jac),
        success=bool(solution.success),
        message=str(solution.message),
        nfev=problem.evaluations,
        niter=int(solution.nfev),
    )


def _log_covariance(e: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Covariance of the log parameters and a mask of directions the data do not determine."""
    m, k = J.shape
    s2 = float(e @ e) / (m - k)
    _, singular, vt = np.linalg.svd(J, full_matrices=False)
    flat = singular <= _RANK_RTOL * max(float(singular[0]), np.finfo(float).tiny)
    # A parameter is undetermined if it takes part in a flat direction.
    undetermined = np.any(np.abs(vt[flat]) > 1e-6, axis=0) if flat.any() else np.zeros(k, bool)
    inv = np.where(flat, 0.0, 1.0 / np.where(flat, 1.0, singular) ** 2)
    covariance = s2 * (vt.T * inv) @ vt
    covariance[undetermined, :] = np.nan
    covariance[:, undetermined] = np.nan
    return covariance, undetermined


def _finish(problem: Problem, outcome: Outcome, confidence, backend, elapsed) -> FitResult:
    from scipy.stats import t as student

    q = outcome.q
    trajectories = outcome.trajectories or problem.simulate(q)
    data, weight, times, kinds, recording = problem._observed
    model = problem.predictions(q, trajectories)
    residuals = model - data
    e = weight * residuals
    free = problem.free
    k, m = len(free), residuals.size
    values = problem.values(q)
    covariance_log, undetermined = _log_covariance(e, outcome.jacobian)
    se_log = np.sqrt(np.where(undetermined, np.inf, np.diag(covariance_log)))
    quantile = float(student.ppf(0.5 * (1.0 + confidence), m - k))
    stderr, ci, identifiable, at_bound = {}, {}, {}, {}
    reasons = []
    for j, name in enumerate(free):
        value = values[name]
        stderr[name] = float(value * se_log[j])
        at_bound[name] = bool(
            np.isclose(q[j], problem.lower[j], rtol=0, atol=1e-8)
            or np.isclose(q[j], problem.upper[j], rtol=0, atol=1e-8)
        )
        if undetermined[j]:
            identifiable[name] = False
            ci[name] = problem.box[name]
            reasons.append(f"{name} (the data do not depend on it, or only through others)")
        else:
            identifiable[name] = bool(se_log[j] <= MAX_RELATIVE_STDERR)
            half = quantile * se_log[j]
            low, high = problem.box[name]
            with np.errstate(over="ignore"):
                ci[name] = (
                    float(max(value * np.exp(-half), low)),
                    float(min(value * np.exp(half), high)),
                )
            if not identifiable[name]:
                reasons.append(f"{name} (relative standard error {100 * se_log[j]:.0f} %)")
    scale = np.array([values[name] for name in free])
    covariance = covariance_log * np.outer(scale, scale)
    if reasons:
        flagged = [name for name in free if not identifiable[name]]
        hint = " (r needs rests or load drops)" if "r" in flagged else ""
        warnings.warn(
            "the data cannot determine "
            + "; ".join(reasons)
            + ": fix "
            + ("it" if len(flagged) == 1 else "them")
            + f" or add data that excite {'it' if len(flagged) == 1 else 'them'}{hint}",
            IdentifiabilityWarning,
            stacklevel=3,
        )
    rmse_by_kind = {
        kind: float(np.sqrt(np.mean(residuals[kinds == kind] ** 2)))
        for kind in OBSERVABLES
        if np.any(kinds == kind)
    }
    return FitResult(
        params=problem.params(q),
        slope=values["slope"],
        values=values,
        free=free,
        stderr=stderr,
        ci=ci,
        confidence=float(confidence),
        covariance=covariance,
        identifiable=identifiable,
        at_bound=at_bound,
        residuals=residuals,
        data=data,
        times=times,
        kinds=kinds.astype(str),
        recording=recording.astype(int),
        rmse=float(np.sqrt(np.mean(residuals**2))),
        rmse_by_kind=rmse_by_kind,
        trajectories=tuple(trajectories),
        names=tuple(s.name for s in problem.series),
        success=outcome.success,
        message=outcome.message,
        nfev=outcome.nfev,
        niter=outcome.niter,
        backend=backend,
        method=problem.method,
        time=elapsed,
    )
