"""The ISO 9241-9 pointing task: target layout, schedules, interaction zones, training draws.

Everything here is independent of the arm: positions are in the world frame of DESIGN.md
(origin at the right shoulder joint, x forward, y to the person's left, z up), in metres.
Numbers come from ../shared/REFERENCES.md §4 (thesis §4.3-§4.5) and §5 (evaluation protocol).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

#: Number of targets on the ISO 9241-9 circle.
N_TARGETS = 7
#: Target width (sphere diameter), m.
TARGET_WIDTH = 0.10
#: Movement amplitude, m: the circle's diameter, so that ID = log2(0.30 / 0.10 + 1) = 2 bits.
AMPLITUDE = 0.30
#: Step through the circle between consecutive targets: (N + 1) / 2 places, i.e. nearly across.
ISO_STRIDE = (N_TARGETS + 1) // 2

# Training distribution (thesis Table 4.1, REFERENCES.md §4), all uniform.
TRAIN_HEIGHT = (-0.40, 0.20)  # m, circle centre above the shoulder
TRAIN_DISTANCE = (0.10, 0.70)  # m, circle centre in front of the shoulder
TRAIN_SWITCH_TIME = (1.0, 2.0)  # s
TRAIN_POINTING = (30.0, 90.0)  # s, one pointing period
REST_PERIODS = (5.0, 10.0, 15.0, 20.0)  # s, the "rest-period index 1 to 4"
TRAIN_FATIGUE_DURATION = (0.0, 180.0)  # s, random initial fatigue (thesis §4.5.1)

#: A target is out of reach when its nearest point (centre distance minus half its width) lies
#: further from the shoulder than the arm's fingertip reach (upper arm + lower arm + hand)
#: minus this margin, m: touching it would need the elbow locked straight, against the arm
#: model's anatomical stop.
REACH_MARGIN = 0.05


def outside_reach(
    distance, width, fingertip: tuple[float, float], margin: float = REACH_MARGIN
) -> tuple[np.ndarray, np.ndarray]:
    """Which targets a person cannot touch: ``(too_near, too_far)``, boolean arrays.

    A target (centre ``distance`` m from the shoulder, ``width`` m across) is too far when its
    near edge lies beyond the fingertip's furthest distance less ``margin``, and too near when
    its far edge lies inside the fingertip's nearest distance (elbow flexed to its stop) plus
    ``margin``; ``fingertip`` is that pair, as :func:`arm.fingertip_distances` gives it. The
    one rule of the training draws (``within_reach``) and of :func:`rl.layout.check_layout`.

    Examples
    --------
    >>> outside_reach([0.25, 0.5, 0.8], 0.1, (0.29, 0.795))
    (array([ True, False, False]), array([False, False,  True]))
    """
    d, w = np.asarray(distance, dtype=np.float64), np.asarray(width, dtype=np.float64)
    nearest, furthest = fingertip
    return d + 0.5 * w < nearest + margin, d - 0.5 * w > furthest - margin


# Evaluation protocol (thesis ch. 5, REFERENCES.md §5).
PROTOCOL_SWITCH_TIME = 1.3
PROTOCOL_POINTING = (60.0, 60.0, 60.0, 60.0)
PROTOCOL_RESTS = {"G1": (20.0, 5.0, 15.0, 10.0), "G2": (5.0, 10.0, 20.0, 15.0)}


def _positive_finite(value, name: str, *, allow_zero: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    ok = math.isfinite(x) and (x >= 0.0 if allow_zero else x > 0.0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound}, got {value!r}")
    return x


@dataclass(frozen=True)
class Zone:
    """Where the target circle is, relative to the right shoulder joint.

    The circle lies in the vertical plane ``x = distance`` (facing the person), centred at
    ``(distance, lateral, height)`` in the world frame.

    Parameters
    ----------
    height : float
        Height of the circle's centre above the shoulder joint, m (negative: below).
        Training range -0.40 to +0.20 (thesis Table 4.1).
    distance : float
        Distance of the circle's plane in front of the shoulder joint, m (> 0).
        Training range 0.10 to 0.70.
    lateral : float, default 0.0
        Offset of the centre to the person's left (+y), m; 0 puts it straight in front of the
        right shoulder, where the thesis's targets are presented to the right arm.

    Raises
    ------
    ValueError
        If a value is not finite, or `distance` is not positive.
    """

    height: float
    distance: float
    lateral: float = 0.0

    def __post_init__(self) -> None:
        for name in ("height", "lateral"):
            value = getattr(self, name)
            try:
                x = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"zone {name} must be a number (m), got {value!r}") from None
            if not math.isfinite(x):
                raise ValueError(f"zone {name} must be finite (m), got {value!r}")
            object.__setattr__(self, name, x)
        object.__setattr__(self, "distance", _positive_finite(self.distance, "zone distance (m)"))

    @property
    def centre(self) -> np.ndarray:
        """Centre of the target circle in the world frame, shape (3,), m."""
        return np.array([self.distance, self.lateral, self.height])

    @classmethod
    def sample(cls, rng: np.random.Generator, lateral: float = 0.0) -> Zone:
        """A zone from the training distribution (uniform height and distance, Table 4.1)."""
        height = rng.uniform(*TRAIN_HEIGHT)
        distance = rng.uniform(*TRAIN_DISTANCE)
        return cls(height=height, distance=distance, lateral=lateral)

    @classmethod
    def coerce(cls, value, lateral: float = 0.0) -> Zone:
        """A `Zone` from a `Zone`, a mapping of its fields or a ``(height, distance)`` pair."""
        if isinstance(value, Zone):
            return value
        if isinstance(value, Mapping):
            unknown = set(value) - {"height", "distance", "lateral"}
            if unknown:
                raise ValueError(
                    f"options['zone'] has unknown keys {sorted(unknown)}; "
                    "allowed: 'height', 'distance', 'lateral'"
                )
            if not {"height", "distance"} <= set(value):
                raise ValueError("options['zone'] needs 'height' and 'distance' (m)")
            return cls(**{"lateral": lateral, **value})
        if isinstance(value, Sequence) and not isinstance(value, str) and len(value) == 2:
            return cls(height=value[0], distance=value[1], lateral=lateral)
        raise ValueError(
            "options['zone'] must be a rl.Zone, a dict with 'height' and 'distance' (m) "
            f"or a (height, distance) pair, got {value!r}"
        )


def target_positions(
    zone: Zone, amplitude: float = AMPLITUDE, n_targets: int = N_TARGETS
) -> np.ndarray:
    """Centres of the targets on the circle, numbered clockwise as the person sees them.

    Target 0 is at the top; target ``k`` is at angle ``2πk/n`` clockwise from the top, seen
    from the person (looking along +x, with +y to the left, clockwise runs from the top to
    the person's right, that is towards -y).

    Parameters
    ----------
    zone : Zone
    amplitude : float, default 0.30
        Circle diameter, m (ISO 9241-9's movement amplitude).
    n_targets : int, default 7

    Returns
    -------
    ndarray, shape (n_targets, 3)
        World-frame positions, m.
    """
    phi = 2.0 * np.pi * np.arange(n_targets) / n_targets
    radius = 0.5 * amplitude
    out = np.empty((n_targets, 3))
    out[:, 0] = zone.distance
    out[:, 1] = zone.lateral - radius * np.sin(phi)
    out[:, 2] = zone.height + radius * np.cos(phi)
    return out


def iso_sequence(first: int, length: int, n_targets: int = N_TARGETS) -> np.ndarray:
    """Target indices in the ISO 9241-9 reciprocal order, starting at `first`.

    Each target is followed by the one ``(n + 1) / 2`` places further round the circle (for
    7 targets: 0, 4, 1, 5, 2, 6, 3, 0, ...), so every movement goes nearly across the circle
    and the sequence works its way round it, visiting each target once per `n` movements.
    """
    stride = (n_targets + 1) // 2
    return (first + stride * np.arange(length)) % n_targets


@dataclass(frozen=True)
class Schedule:
    """Pointing periods, each followed by a rest, and how fast the targets switch.

    During a pointing period the targets light up in the ISO 9241-9 order, each for
    `switch_time` seconds, starting again at `first_target` in every period; during a rest
    there is no target. The episode starts with the first pointing period.

    Parameters
    ----------
    pointing : sequence of float
        Durations of the pointing periods, s (> 0).
    rests : sequence of float
        Duration of the rest after each pointing period, s (>= 0); as many as `pointing`,
        or one fewer (then the schedule ends with a pointing period).
    switch_time : float, default 1.3
        Time each target stays highlighted, s (> 0).
    first_target : int, default 0
        Index (0 to 6) of the first target of each pointing period.

    Raises
    ------
    ValueError
        Naming the field and the allowed range.

    Examples
    --------
    >>> s = Schedule.protocol("G1")
    >>> s.pointing, s.rests, s.switch_time
    ((60.0, 60.0, 60.0, 60.0), (20.0, 5.0, 15.0, 10.0), 1.3)
    >>> s.duration
    290.0
    """

    pointing: tuple[float, ...]
    rests: tuple[float, ...]
    switch_time: float = PROTOCOL_SWITCH_TIME
    first_target: int = 0

    def __post_init__(self) -> None:
        pointing = self._durations(self.pointing, "pointing", allow_zero=False)
        rests = self._durations(self.rests, "rests", allow_zero=True)
        # Messages name the field as a layout file does (rl.layout builds its schedule here).
        if not pointing:
            raise ValueError("pointing: must hold at least one period (s)")
        if len(rests) not in (len(pointing), len(pointing) - 1):
            raise ValueError(
                f"rests: must have as many entries as pointing ({len(pointing)}) or one fewer, "
                f"got {len(rests)}"
            )
        object.__setattr__(self, "pointing", pointing)
        object.__setattr__(self, "rests", rests)
        object.__setattr__(
            self, "switch_time", _positive_finite(self.switch_time, "schedule switch_time (s)")
        )
        first = self.first_target
        if isinstance(first, bool) or not isinstance(first, (int, np.integer)):
            raise ValueError(f"schedule first_target must be an integer 0 to 6, got {first!r}")
        if not 0 <= int(first) < N_TARGETS:
            raise ValueError(f"schedule first_target must be 0 to {N_TARGETS - 1}, got {first}")
        object.__setattr__(self, "first_target", int(first))

    @staticmethod
    def _durations(values, name: str, allow_zero: bool) -> tuple[float, ...]:
        if isinstance(values, (str, bytes)) or not isinstance(values, (Sequence, np.ndarray)):
            raise ValueError(f"schedule {name} must be a sequence of durations (s), got {values!r}")
        return tuple(
            _positive_finite(v, f"schedule {name}[{i}] (s)", allow_zero=allow_zero)
            for i, v in enumerate(values)
        )

    @classmethod
    def protocol(cls, group: str = "G1", first_target: int = 0) -> Schedule:
        """The thesis's evaluation protocol: switch time 1.3 s, four 60 s pointing periods.

        Parameters
        ----------
        group : {"G1", "G2"}
            Rests after the periods: [20, 5, 15, 10] s (G1) or [5, 10, 20, 15] s (G2).
        first_target : int, default 0
        """
        if group not in PROTOCOL_RESTS:
            raise ValueError(f"group must be one of {sorted(PROTOCOL_RESTS)}, got {group!r}")
        return cls(PROTOCOL_POINTING, PROTOCOL_RESTS[group], PROTOCOL_SWITCH_TIME, first_target)

    @classmethod
    def coerce(cls, value) -> Schedule:
        """A `Schedule` from a `Schedule`, a mapping of its fields, or ``"G1"`` / ``"G2"``."""
        if isinstance(value, Schedule):
            return value
        if isinstance(value, str):
            if value not in PROTOCOL_RESTS:
                raise ValueError(
                    f"options['schedule'] as a string must be 'G1' or 'G2', got {value!r}"
                )
            return cls.protocol(value)
        if isinstance(value, Mapping):
            allowed = {"pointing", "rests", "switch_time", "first_target"}
            unknown = set(value) - allowed
            if unknown:
                raise ValueError(
                    f"options['schedule'] has unknown keys {sorted(unknown)}; "
                    f"allowed: {sorted(allowed)}"
                )
            return cls(**value)
        raise ValueError(
            "options['schedule'] must be a rl.Schedule, a dict of its fields or 'G1'/'G2', "
            f"got {value!r}"
        )

    @property
    def periods(self) -> list[float]:
        """Durations of the periods in order, pointing first, then alternating, s."""
        out: list[float] = []
        for i, p in enumerate(self.pointing):
            out.append(p)
            if i < len(self.rests):
                out.append(self.rests[i])
        return out

    @property
    def duration(self) -> float:
        """Total length of the schedule, s."""
        return float(sum(self.pointing) + sum(self.rests))


def sample_periods(rng: np.random.Generator, count: int) -> list[float]:
    """`count` training periods: pointing U(30, 90) s, then a rest from {5, 10, 15, 20} s."""
    out = []
    for i in range(count):
        if i % 2 == 0:
            out.append(float(rng.uniform(*TRAIN_POINTING)))
        else:
            out.append(REST_PERIODS[int(rng.integers(len(REST_PERIODS)))])
    return out
