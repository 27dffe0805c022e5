"""Layouts: the targets of an interface, their order and timing, read from a file as data.

A :class:`Layout` is what a designer gives the in-silico user test: targets (centre and size),
the order in which they light up, how long each stays lit, and the pointing and rest periods.
Positions are relative to the right shoulder joint (``frame = "shoulder"``, the world frame of
:mod:`rl`: x forward, y to the person's left, z up, m) or to the eyes of the standing person
(``frame = "eye"``), so that one layout serves people of every stature: a menu 0.45 m in front
of the eyes sits higher above the shoulder of a tall person than of a short one.

The eye is placed from the stature by Drillis & Contini's (1966) proportions, as reproduced in
Winter (2009), *Biomechanics and Motor Control of Human Movement*, Fig. 4.1: eye height
0.936 H, shoulder height 0.818 H, shoulder width 0.259 H. The right shoulder joint is taken at
shoulder height, half the shoulder width to the right of the midline, in the eye's frontal
plane (no forward offset: a simplification of a few centimetres).

The file format (JSON; TOML too on Python >= 3.11) is documented in ``docs/layouts.rst``.
Reading a file never runs code: ``json.loads`` / ``tomllib.loads``, then checks that name the
field and the allowed range.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import arm as arm_pkg
from arm import THESIS_BODY_MASS, THESIS_LENGTHS, THESIS_SHOULDER_MVT, population
from rl._task import (
    AMPLITUDE,
    REACH_MARGIN,
    TARGET_WIDTH,
    TRAIN_DISTANCE,
    TRAIN_HEIGHT,
    TRAIN_SWITCH_TIME,
    Schedule,
    Zone,
    iso_sequence,
    outside_reach,
    target_positions,
)
from threecc.checks import in_range

#: The frames a layout's positions may be given in.
FRAMES = ("shoulder", "eye")
#: Drillis & Contini (1966) via Winter (2009) Fig. 4.1: heights and breadth / stature.
EYE_HEIGHT_RATIO = 0.936
SHOULDER_HEIGHT_RATIO = 0.818
SHOULDER_WIDTH_RATIO = 0.259
#: Order kinds: an explicit sequence, ISO 9241-9 reciprocal, random with a seed.
ORDERS = ("sequence", "iso", "random")
#: Allowed ranges of the file's fields (m, s): wide enough for any mid-air interface,
#: narrow enough to catch a unit slip (cm for m) or a typo.
WIDTH_RANGE = (0.01, 0.5)
COORDINATE_LIMIT = 2.0
MAX_TARGETS = 64
MAX_SEQUENCE = 100_000
SWITCH_RANGE = (0.1, 60.0)
PERIOD_MAX = 3600.0


def _three_sd(mean: float, sd: float) -> tuple[float, float]:
    return (mean - 3.0 * sd, mean + 3.0 * sd)


def _as_range(value) -> tuple[float, float]:
    """An environment option that is a number or a (low, high) pair, as a pair."""
    if isinstance(value, Sequence) and not isinstance(value, str):
        return (float(min(value)), float(max(value)))
    return (float(value), float(value))


def _body_ranges(bodies: str) -> dict[str, Mapping]:
    """TrainingRegion's body fields for an environment's ``bodies`` distribution: the sexes
    it draws, their body mass and strength ranges, and segment lengths from its statures."""
    spec = population.body_distribution(bodies)
    sexes = [s for s, p in (("male", spec.male), ("female", 1.0 - spec.male)) if p > 0]
    ranges = {sex: spec.ranges(sex) for sex in sexes}
    shortest = min(r["stature"][0] for r in ranges.values())
    tallest = max(r["stature"][1] for r in ranges.values())
    return {
        "body_mass": {sex: r["body_mass"] for sex, r in ranges.items()},
        "shoulder_mvt": {sex: _three_sd(*THESIS_SHOULDER_MVT[sex]) for sex in sexes},
        "lengths": {
            name: (ratio * shortest, ratio * tallest)
            for name, ratio in population.LENGTH_RATIOS.items()
        },
    }


def eye_from_shoulder(stature: float) -> np.ndarray:
    """Position of the eyes relative to the right shoulder joint, world frame, m.

    Examples
    --------
    >>> eye_from_shoulder(2.0).round(3)  # 0.259 H / 2 to the left, (0.936 - 0.818) H up
    array([0.   , 0.259, 0.236])
    """
    stature = float(stature)
    if not (math.isfinite(stature) and 1.0 <= stature <= 2.5):
        raise ValueError(f"stature must be 1.0 to 2.5 m, got {stature!r}")
    return np.array(
        [
            0.0,
            0.5 * SHOULDER_WIDTH_RATIO * stature,
            (EYE_HEIGHT_RATIO - SHOULDER_HEIGHT_RATIO) * stature,
        ]
    )


@dataclass(frozen=True)
class Layout:
    """Targets, their order and timing.

    Parameters
    ----------
    name : str
    positions : ndarray, shape (K, 3)
        Target centres in `frame`, m.
    widths : ndarray, shape (K,)
        Target diameters, m (a target is a sphere).
    order : tuple of int
        Target indices presented one after the other, each for ``schedule.switch_time``,
        cycled; the cycle starts again with every pointing period.
    schedule : rl.Schedule
        Switch time and pointing and rest periods (its ``first_target`` is unused).
    frame : {"shoulder", "eye"}
    labels : tuple of str
        One name per target.
    order_kind : {"sequence", "iso", "random"}
        How `order` was specified (reported; `order` is what runs).
    description : str

    Raises
    ------
    ValueError
        Naming the field and the allowed range.
    """

    name: str
    positions: np.ndarray
    widths: np.ndarray
    order: tuple[int, ...]
    schedule: Schedule
    frame: str = "shoulder"
    labels: tuple[str, ...] = ()
    order_kind: str = "sequence"
    description: str = ""
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        positions = np.array(self.positions, dtype=float)
        if positions.ndim != 2 or positions.shape[1] != 3 or not 1 <= len(positions):
            raise ValueError(f"positions: must be K x 3 (m), got shape {positions.shape}")
        if len(positions) > MAX_TARGETS:
            raise ValueError(f"targets: at most {MAX_TARGETS}, got {len(positions)}")
        for k, p in enumerate(positions):
            for axis, value in zip("xyz", p, strict=True):
                if not (math.isfinite(value) and abs(value) <= COORDINATE_LIMIT):
                    raise ValueError(
                        f"targets[{k}].position.{axis}: must be -{COORDINATE_LIMIT:g} to "
                        f"{COORDINATE_LIMIT:g} m, got {value!r}"
                    )
        widths = np.array(self.widths, dtype=float).reshape(-1)
        if widths.shape != (len(positions),):
            raise ValueError(
                f"widths: must be one per target ({len(positions)}), got {widths.size}"
            )
        for k, w in enumerate(widths):
            if not (math.isfinite(w) and WIDTH_RANGE[0] <= w <= WIDTH_RANGE[1]):
                raise ValueError(
                    f"targets[{k}].width: must be {WIDTH_RANGE[0]:g} to {WIDTH_RANGE[1]:g} m, "
                    f"got {w!r}"
                )
        positions.setflags(write=False)
        widths.setflags(write=False)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "widths", widths)
        if self.frame not in FRAMES:
            raise ValueError(f"frame: must be one of {', '.join(FRAMES)}, got {self.frame!r}")
        if self.order_kind not in ORDERS:
            raise ValueError(
                f"order.kind: must be one of {', '.join(ORDERS)}, got {self.order_kind!r}"
            )
        object.__setattr__(self, "order", _sequence(self.order, len(positions), "order"))
        if not isinstance(self.schedule, Schedule):
            raise ValueError(f"schedule: must be a rl.Schedule, got {type(self.schedule).__name__}")
        labels = tuple(self.labels) or tuple(f"T{k}" for k in range(len(positions)))
        if len(labels) != len(positions) or not all(isinstance(s, str) and s for s in labels):
            raise ValueError(f"labels: must be {len(positions)} non-empty strings, got {labels!r}")
        object.__setattr__(self, "labels", labels)
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"name: must be a non-empty string, got {self.name!r}")

    @property
    def n_targets(self) -> int:
        return len(self.positions)

    def shoulder_positions(self, stature: float | None = None) -> np.ndarray:
        """Target centres relative to the right shoulder joint (world frame), shape (K, 3), m.

        Parameters
        ----------
        stature : float, optional
            m; needed for ``frame = "eye"``.
        """
        if self.frame == "shoulder":
            return self.positions.copy()
        if stature is None:
            raise ValueError(f"layout {self.name!r} is relative to the eye: give the stature")
        return self.positions + eye_from_shoulder(stature)

    def env_targets(self, stature: float | None = None) -> dict:
        """The environment's ``"targets"`` reset option for a person of `stature`."""
        return {
            "positions": self.shoulder_positions(stature),
            "widths": self.widths.copy(),
            "order": np.array(self.order, dtype=np.int64),
        }


def _sequence(values, n_targets: int, name: str) -> tuple[int, ...]:
    if isinstance(values, (str, bytes, Mapping)) or not isinstance(values, (Sequence, np.ndarray)):
        raise ValueError(f"{name}: must be a list of target indices, got {values!r}")
    if not 1 <= len(values) <= MAX_SEQUENCE:
        raise ValueError(f"{name}: must hold 1 to {MAX_SEQUENCE} indices, got {len(values)}")
    out = []
    for k, v in enumerate(values):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 0 <= v < n_targets:
            raise ValueError(f"{name}[{k}]: must be a target index 0 to {n_targets - 1}, got {v!r}")
        out.append(int(v))
    return tuple(out)


# --------------------------------------------------------------------------- reading
def _vector(value, name: str) -> list[float]:
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != 3:
        raise ValueError(f"{name}: must be [x, y, z] (m), got {value!r}")
    return [
        in_range(v, f"{name}.{axis}", -COORDINATE_LIMIT, COORDINATE_LIMIT, "m")
        for axis, v in zip("xyz", value, strict=True)
    ]


def _keys(data: Mapping, allowed: set[str], where: str) -> None:
    unknown = set(data) - allowed
    if unknown:
        prefix = f"{where}: " if where else ""
        raise ValueError(f"{prefix}unknown key(s) {sorted(unknown)}; allowed: {sorted(allowed)}")


LAYOUT_KEYS = {
    "name",
    "description",
    "frame",
    "targets",
    "circle",
    "width",
    "order",
    "switch_time",
    "pointing",
    "rests",
}


def layout_from_dict(data: Mapping, *, name: str = "layout") -> Layout:
    """A :class:`Layout` from the parsed file (see ``docs/layouts.rst``).

    Parameters
    ----------
    data : mapping
        The file's object.
    name : str
        The layout's name where the data gives none (the file's stem).

    Raises
    ------
    ValueError
        Naming the field and the allowed range, e.g.
        ``targets[3].width: must be 0.01 to 0.5 m, got 0.9``.

    Examples
    --------
    >>> layout = layout_from_dict({
    ...     "targets": [{"position": [0.3, 0.0, 0.0]}, {"position": [0.3, -0.2, 0.0]}],
    ...     "width": 0.1, "order": [0, 1], "switch_time": 1.5, "pointing": [30], "rests": []})
    >>> layout.n_targets, layout.order, layout.schedule.duration
    (2, (0, 1), 30.0)
    """
    if not isinstance(data, Mapping):
        raise ValueError("the layout must be an object (JSON {...} or a TOML table)")
    _keys(data, LAYOUT_KEYS, "")
    layout_name = data.get("name", name)
    if not isinstance(layout_name, str) or not layout_name.strip():
        raise ValueError(f"name: must be a non-empty string, got {layout_name!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ValueError("description: must be a string")
    frame = data.get("frame", "shoulder")
    if frame not in FRAMES:
        raise ValueError(f"frame: must be one of {', '.join(FRAMES)}, got {frame!r}")
    default_width = None
    if "width" in data:
        default_width = in_range(data["width"], "width", *WIDTH_RANGE, "m")

    if ("targets" in data) == ("circle" in data):
        raise ValueError("give either 'targets' (a list) or 'circle' (an ISO 9241-9 circle)")
    if "circle" in data:
        positions, widths, labels = _circle(data["circle"], default_width)
    else:
        positions, widths, labels = _targets(data["targets"], default_width)

    # Without an order: ISO 9241-9 reciprocal round a circle, the listed order otherwise.
    default = "iso" if "circle" in data else list(range(len(positions)))
    order, order_kind = _order(data.get("order", default), len(positions))
    for key in ("switch_time", "pointing", "rests"):
        if key not in data:
            raise ValueError(f"{key}: missing")
    switch = in_range(data["switch_time"], "switch_time", *SWITCH_RANGE, "s")
    pointing = _periods(data["pointing"], "pointing", 0.5)
    rests = _periods(data["rests"], "rests", 0.0)
    schedule = Schedule(tuple(pointing), tuple(rests), switch)  # checks their counts
    return Layout(
        name=layout_name.strip(),
        positions=positions,
        widths=widths,
        order=order,
        schedule=schedule,
        frame=frame,
        labels=labels,
        order_kind=order_kind,
        description=description,
    )


def _targets(entries, default_width):
    if not isinstance(entries, Sequence) or isinstance(entries, str):
        raise ValueError("targets: must be a list of {position, width, label} objects")
    if not 1 <= len(entries) <= MAX_TARGETS:
        raise ValueError(f"targets: must hold 1 to {MAX_TARGETS} targets, got {len(entries)}")
    positions, widths, labels = [], [], []
    for k, entry in enumerate(entries):
        where = f"targets[{k}]"
        if not isinstance(entry, Mapping):
            raise ValueError(f"{where}: must be an object with position (and width, label)")
        _keys(entry, {"position", "width", "label"}, where)
        if "position" not in entry:
            raise ValueError(f"{where}.position: missing")
        positions.append(_vector(entry["position"], f"{where}.position"))
        if "width" in entry:
            widths.append(in_range(entry["width"], f"{where}.width", *WIDTH_RANGE, "m"))
        elif default_width is not None:
            widths.append(default_width)
        else:
            raise ValueError(f"{where}.width: missing (give it, or a layout-wide 'width')")
        label = entry.get("label", f"T{k}")
        if not isinstance(label, str) or not label.strip():
            raise ValueError(f"{where}.label: must be a non-empty string, got {label!r}")
        labels.append(label.strip())
    if len(set(labels)) != len(labels):
        raise ValueError(f"targets: labels must be unique, got {labels}")
    return np.array(positions), np.array(widths), tuple(labels)


def _circle(circle, default_width):
    if not isinstance(circle, Mapping):
        raise ValueError("circle: must be an object with centre, amplitude, count, width")
    _keys(circle, {"centre", "amplitude", "count", "width"}, "circle")
    if "centre" not in circle:
        raise ValueError("circle.centre: missing")
    x, y, z = _vector(circle["centre"], "circle.centre")
    if x <= 0:
        raise ValueError(f"circle.centre.x: must be > 0 m (in front), got {x!r}")
    amplitude = in_range(circle.get("amplitude", AMPLITUDE), "circle.amplitude", 0.02, 1.5, "m")
    count = circle.get("count", 7)
    if isinstance(count, bool) or not isinstance(count, int) or not 2 <= count <= MAX_TARGETS:
        raise ValueError(f"circle.count: must be an integer 2 to {MAX_TARGETS}, got {count!r}")
    if "width" in circle:
        width = in_range(circle["width"], "circle.width", *WIDTH_RANGE, "m")
    elif default_width is not None:
        width = default_width
    else:
        width = TARGET_WIDTH
    # rl's own circle, so that a layout of the thesis's zone presents exactly its targets.
    positions = target_positions(Zone(height=z, distance=x, lateral=y), amplitude, count)
    return positions, np.full(count, width), tuple(f"T{k}" for k in range(count))


def _order(value, n_targets: int) -> tuple[tuple[int, ...], str]:
    if isinstance(value, str):
        value = {"kind": value}
    elif isinstance(value, Sequence):
        value = {"kind": "sequence", "sequence": value}
    if not isinstance(value, Mapping):
        raise ValueError(
            "order: must be 'iso', a list of target indices, or an object with kind "
            f"({', '.join(ORDERS)}), got {value!r}"
        )
    kind = value.get("kind")
    if kind not in ORDERS:
        raise ValueError(f"order.kind: must be one of {', '.join(ORDERS)}, got {kind!r}")
    if kind == "sequence":
        _keys(value, {"kind", "sequence"}, "order")
        if "sequence" not in value:
            raise ValueError("order.sequence: missing")
        return _sequence(value["sequence"], n_targets, "order.sequence"), kind
    if kind == "iso":
        _keys(value, {"kind", "first"}, "order")
        if n_targets % 2 == 0 or n_targets < 3:
            raise ValueError(
                "order: 'iso' (ISO 9241-9 reciprocal) needs an odd number of targets, 3 or "
                f"more, got {n_targets}"
            )
        first = value.get("first", 0)
        if isinstance(first, bool) or not isinstance(first, int) or not 0 <= first < n_targets:
            raise ValueError(
                f"order.first: must be a target index 0 to {n_targets - 1}, got {first!r}"
            )
        return tuple(int(i) for i in iso_sequence(first, n_targets, n_targets)), kind
    _keys(value, {"kind", "seed", "length"}, "order")
    seed, length = value.get("seed"), value.get("length")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"order.seed: must be an integer >= 0, got {seed!r}")
    if isinstance(length, bool) or not isinstance(length, int) or not 1 <= length <= MAX_SEQUENCE:
        raise ValueError(f"order.length: must be an integer 1 to {MAX_SEQUENCE}, got {length!r}")
    return random_order(n_targets, length, seed), kind


def random_order(n_targets: int, length: int, seed: int) -> tuple[int, ...]:
    """`length` target indices drawn uniformly, never the same target twice in a row.

    Examples
    --------
    >>> random_order(3, 5, seed=0) == random_order(3, 5, seed=0)
    True
    """
    rng = np.random.default_rng(seed)
    if n_targets == 1:
        return (0,) * length
    out = [int(rng.integers(n_targets))]
    for _ in range(length - 1):
        # One of the other n - 1 targets, uniformly.
        step = int(rng.integers(1, n_targets))
        out.append((out[-1] + step) % n_targets)
    return tuple(out)


def _periods(values, name: str, low: float) -> list[float]:
    if not isinstance(values, Sequence) or isinstance(values, str):
        raise ValueError(f"{name}: must be a list of durations (s), got {values!r}")
    return [in_range(v, f"{name}[{k}]", low, PERIOD_MAX, "s") for k, v in enumerate(values)]


def read_layout(path: str | Path) -> Layout:
    """Read a layout file (``.json``, or ``.toml`` on Python >= 3.11) as data.

    Raises
    ------
    ValueError
        If the file is missing, is not JSON/TOML, or a field is wrong; the message starts
        with the path and names the field.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"layout file not found: {path}")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"{path}: cannot read: {error}") from None
    if path.suffix.lower() == ".toml":
        try:
            import tomllib
        except ModuleNotFoundError:  # Python 3.10
            raise ValueError(f"{path}: TOML layouts need Python >= 3.11; use JSON") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as error:
            raise ValueError(f"{path}: not TOML: {error}") from None
    else:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as error:
            raise ValueError(f"{path}: not JSON: {error}") from None
    try:
        layout = layout_from_dict(data, name=path.stem)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None
    object.__setattr__(layout, "source", str(path))
    return layout


# --------------------------------------------------------------------------- checks
@dataclass(frozen=True)
class TrainingRegion:
    """Where the targets of the agent's training episodes were.

    Training circles have their centre at ``height`` above and ``distance`` in front of the
    shoulder, ``lateral`` to the left (each a range of m), and a radius up to ``radius``;
    targets of width ``width`` (a range where the training drew widths), switching every
    ``switch_time``. A target is inside when it lies on some training circle.
    """

    height: tuple[float, float] = TRAIN_HEIGHT
    distance: tuple[float, float] = TRAIN_DISTANCE
    lateral: tuple[float, float] = (0.0, 0.0)
    radius: float = 0.5 * AMPLITUDE
    width: tuple[float, float] = (TARGET_WIDTH, TARGET_WIDTH)
    switch_time: tuple[float, float] = TRAIN_SWITCH_TIME
    #: Bodies of the training episodes: per sex trained, body mass (kg) and shoulder MVT
    #: (N·m) ranges, and segment length ranges (m). Default: the thesis's agent distribution
    #: (:meth:`arm.Anthropometry.sample`), means ± 3 standard deviations, its fixed lengths
    #: ± 5 mm.
    body_mass: Mapping = field(
        default_factory=lambda: {s: _three_sd(*THESIS_BODY_MASS[s]) for s in THESIS_BODY_MASS}
    )
    shoulder_mvt: Mapping = field(
        default_factory=lambda: {s: _three_sd(*THESIS_SHOULDER_MVT[s]) for s in THESIS_SHOULDER_MVT}
    )
    lengths: Mapping = field(
        default_factory=lambda: {k: (v - 0.005, v + 0.005) for k, v in THESIS_LENGTHS.items()}
    )

    @classmethod
    def from_env_kwargs(cls, env_kwargs: Mapping | None) -> TrainingRegion:
        """The region of a policy trained with these environment keyword arguments."""
        env_kwargs = dict(env_kwargs or {})
        amplitude = _as_range(env_kwargs.get("amplitude", AMPLITUDE))
        bodies = env_kwargs.get("bodies", "thesis")
        body_ranges = {} if bodies == "thesis" else _body_ranges(bodies)
        return cls(
            height=_as_range(env_kwargs.get("zone_height", TRAIN_HEIGHT)),
            distance=_as_range(env_kwargs.get("zone_distance", TRAIN_DISTANCE)),
            lateral=_as_range(env_kwargs.get("lateral_offset", 0.0)),
            radius=0.5 * amplitude[1],
            width=_as_range(env_kwargs.get("target_width", TARGET_WIDTH)),
            **body_ranges,
        )

    def body_outside(self, anthropometry) -> list[str]:
        """What puts a body outside the training's bodies: empty where it is inside."""
        a = anthropometry
        if self.body_mass and a.sex not in self.body_mass:
            return [f"sex {a.sex} (trained: {', '.join(sorted(self.body_mass))} only)"]
        reasons = []
        checks = [
            ("body mass", a.body_mass, self.body_mass.get(a.sex), "kg"),
            ("shoulder MVT", a.shoulder_mvt, self.shoulder_mvt.get(a.sex), "N·m"),
        ]
        checks += [
            (
                f"{name.replace('_', ' ')} length",
                getattr(a, name).length,
                self.lengths.get(name),
                "m",
            )
            for name in ("upper_arm", "lower_arm", "hand")
        ]
        for what, value, trained, unit in checks:
            if trained is not None and not trained[0] <= value <= trained[1]:
                reasons.append(
                    f"{what} {value:.3g} {unit} (trained {trained[0]:.3g} to {trained[1]:.3g})"
                )
        return reasons

    def contains(self, position, width: float, tol: float = 1e-9) -> list[str]:
        """What puts a target outside: empty where it is inside."""
        x, y, z = (float(v) for v in position)
        reasons = []
        if not self.distance[0] - tol <= x <= self.distance[1] + tol:
            reasons.append(
                f"{x:.3f} m in front of the shoulder (trained {self.distance[0]:g} to "
                f"{self.distance[1]:g})"
            )
        # How far the target lies sideways from the nearest trained circle centre.
        dy = max(self.lateral[0] - y, 0.0, y - self.lateral[1])
        if dy > self.radius + tol:
            reasons.append(
                f"{y:+.3f} m to the left of the shoulder (trained "
                f"{self.lateral[0] - self.radius:+.3f} to {self.lateral[1] + self.radius:+.3f})"
            )
        else:
            # On a circle of the largest radius at this lateral offset, z - centre = ±c; the
            # centre runs over the height range (exact while that range is at least c wide).
            c = math.sqrt(max(self.radius**2 - dy**2, 0.0))
            low, high = self.height[0] - c, self.height[1] + c
            if not low - tol <= z <= high + tol:
                reasons.append(
                    f"{z:+.3f} m above the shoulder (trained {low:+.3f} to {high:+.3f} here)"
                )
        if not self.width[0] - tol <= width <= self.width[1] + tol:
            trained = (
                f"{self.width[0]:g}"
                if self.width[0] == self.width[1]
                else f"{self.width[0]:g} to {self.width[1]:g}"
            )
            reasons.append(f"width {width:g} m (trained {trained})")
        return reasons


@dataclass(frozen=True)
class Problem:
    """A target that a person cannot reach, or that lies outside the agent's training."""

    # "reach", "training" (a target or the timing), "body" (the person) or, after the
    # simulation, "task" (the agent did not do it: validation.layout_study.undone_tasks)
    kind: str
    layout: str
    target: str
    person: str
    message: str


def check_layout(
    layout: Layout,
    people,
    region: TrainingRegion | None = None,
    *,
    reach_margin: float = REACH_MARGIN,
) -> list[Problem]:
    """Every target out of a person's reach or outside the agent's training region, and every
    person whose body lies outside the bodies the agent was trained with.

    Parameters
    ----------
    layout : Layout
    people : sequence of arm.population.Person
    region : TrainingRegion, optional
        Default: the shipped agent's (the thesis's training distribution).
    reach_margin : float
        m, subtracted from the fingertip reach (:data:`REACH_MARGIN`); a target is reached
        when its near edge (centre distance minus half its width) is within that.

    Returns
    -------
    list of Problem
        Empty when every target suits every person.
    """
    region = TrainingRegion() if region is None else region
    problems = []
    sw = layout.schedule.switch_time
    if not region.switch_time[0] <= sw <= region.switch_time[1]:
        problems.append(
            Problem(
                "training",
                layout.name,
                "all",
                "everyone",
                f"switch time {sw:g} s is outside the trained {region.switch_time[0]:g} to "
                f"{region.switch_time[1]:g} s",
            )
        )
    for person in people:
        reasons = region.body_outside(person.anthropometry)
        if reasons:
            problems.append(
                Problem(
                    "body",
                    layout.name,
                    "all",
                    person.label,
                    f"the body of {person.label} is outside the agent's training: "
                    + "; ".join(reasons),
                )
            )
        positions = layout.shoulder_positions(person.stature)
        fingertip = arm_pkg.fingertip_distances(person.anthropometry)
        nearest = fingertip[0]
        distances = np.linalg.norm(positions, axis=1)
        too_near, too_far = outside_reach(distances, layout.widths, fingertip, reach_margin)
        for k, (label, w) in enumerate(zip(layout.labels, layout.widths, strict=True)):
            distance = float(distances[k])
            where = f"target {label} is {distance:.3f} m from the shoulder of {person.label}"
            far_edge, near_edge = distance + 0.5 * float(w), distance - 0.5 * float(w)
            unreachable = []
            if too_near[k]:
                unreachable.append(
                    f"{where} (its far edge {far_edge:.3f} m), nearer than the fingertip comes "
                    f"with the elbow flexed to its stop, {nearest:.3f} m + {reach_margin:g} m "
                    "margin"
                )
            if too_far[k]:
                unreachable.append(
                    f"{where} (its near edge {near_edge:.3f} m), beyond the reach "
                    f"{person.reach:.3f} m - {reach_margin:g} m margin"
                )
            problems += [
                Problem("reach", layout.name, label, person.label, message)
                for message in unreachable
            ]
            reasons = region.contains(positions[k], float(w))
            if reasons:
                problems.append(
                    Problem(
                        "training",
                        layout.name,
                        label,
                        person.label,
                        f"target {label} for {person.label} is outside the agent's training: "
                        + "; ".join(reasons),
                    )
                )
    return problems


__all__ = [
    "EYE_HEIGHT_RATIO",
    "FRAMES",
    "ORDERS",
    "REACH_MARGIN",
    "SHOULDER_HEIGHT_RATIO",
    "SHOULDER_WIDTH_RATIO",
    "Layout",
    "Problem",
    "TrainingRegion",
    "check_layout",
    "eye_from_shoulder",
    "layout_from_dict",
    "outside_reach",
    "random_order",
    "read_layout",
]
