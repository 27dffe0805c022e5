"""The least-squares problem of :func:`threecc.fit`, shared by its two backends.

:class:`Problem` holds what is free, its box, the data on their simulation grids and the fixed
values; each backend (:mod:`threecc._fit`'s SciPy solver, :mod:`threecc._fit_casadi`) returns an
:class:`Outcome` that :func:`threecc.fit` turns into its result.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from threecc._params import Params
from threecc._simulate import Trajectory, simulate

#: The 3CC-r parameters among the fitted ones (the Borg slope is the other).
MODEL_PARAMETERS = ("F", "R", "r", "LD", "LR")


@dataclass(frozen=True)
class Group:
    """Observations of one kind in one recording, as indices into its simulation grid."""

    kind: str
    index: np.ndarray  # int, into the recording's grid
    t: np.ndarray
    data: np.ndarray
    weight: float


@dataclass(frozen=True)
class Series:
    """A recording on its simulation grid (load samples and observation times merged)."""

    name: str
    t: np.ndarray
    load: np.ndarray
    state0: tuple[float, float, float] | None
    groups: tuple[Group, ...]


@dataclass
class Problem:
    """Everything both backends need: what is free, its box, the data, the fixed values."""

    free: tuple[str, ...]
    base: Params
    slope: float
    lower: np.ndarray  # log bounds of the free parameters
    upper: np.ndarray
    series: tuple[Series, ...]
    method: str
    evaluations: int = 0
    callback: Callable[[int, float], object] | None = None
    box: dict[str, tuple[float, float]] = field(default_factory=dict)  # the bounds as given

    @property
    def n_obs(self) -> int:
        return sum(g.index.size for s in self.series for g in s.groups)

    def values(self, q: np.ndarray) -> dict[str, float]:
        """Every parameter by name at log-parameters `q` of the free ones."""
        values = {name: getattr(self.base, name) for name in MODEL_PARAMETERS}
        values["slope"] = self.slope
        for name, value in zip(self.free, np.exp(q), strict=True):
            values[name] = float(value)
        return values

    def params(self, q: np.ndarray) -> Params:
        values = self.values(q)
        return self.base.replace(**{name: values[name] for name in MODEL_PARAMETERS})

    def simulate(self, q: np.ndarray) -> list[Trajectory]:
        params = self.params(q)
        return [
            simulate(s.t, s.load, params, method=self.method, state0=s.state0) for s in self.series
        ]

    def predictions(self, q: np.ndarray, trajectories=None) -> np.ndarray:
        """Model values at every observation, in data units, in the order of `observed`."""
        slope = self.values(q)["slope"]
        trajectories = self.simulate(q) if trajectories is None else trajectories
        out = []
        for series, traj in zip(self.series, trajectories, strict=True):
            for g in series.groups:
                column = traj.MF if g.kind == "borg" else getattr(traj, g.kind)
                out.append(column[g.index] * (slope if g.kind == "borg" else 1.0))
        return np.concatenate(out)

    def observed(self) -> tuple[np.ndarray, ...]:
        """``(data, weight, t, kind, recording)`` of every observation, concatenated."""
        parts = [
            (
                g.data,
                np.full(g.index.size, g.weight),
                g.t,
                np.full(g.index.size, g.kind, dtype=object),
                np.full(g.index.size, i),
            )
            for i, s in enumerate(self.series)
            for g in s.groups
        ]
        return tuple(np.concatenate(column) for column in zip(*parts, strict=True))

    def weighted_residuals(self, q: np.ndarray) -> np.ndarray:
        """``w (model - data)``: the vector whose squared norm the fit minimises."""
        data, weight, *_ = self._observed
        e = weight * (self.predictions(q) - data)
        self.evaluations += 1
        if self.callback is not None:
            self.callback(self.evaluations, float(np.sqrt(np.mean(e * e))))
        return e

    def __post_init__(self) -> None:
        self._observed = self.observed()


@dataclass(frozen=True)
class Outcome:
    q: np.ndarray
    jacobian: np.ndarray  # of the weighted residuals with respect to q, shape (m, k)
    success: bool
    message: str
    nfev: int
    niter: int
    trajectories: list[Trajectory] | None = None
