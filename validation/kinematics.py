"""How the arm moves: one set of measures for a recorded person and for a simulated agent.

Both sources become a :class:`Motion` (arm positions relative to the shoulder, the pointing
point's velocity, segment velocities, the arm's centre of mass, the shoulder torque and a rest
flag, over time): :func:`motion_from_record` from a policy's evaluation episode
(:class:`validation.metrics.Record`), :func:`motion_from_recording` from an :mod:`arm.mocap`
recording. Every measure below takes a :class:`Motion`, so a person and an agent are always
measured by the same code.

Movements
    Two segmentations. **Onset to stop** (both sources): the pointing point's speed above
    :data:`SPEED_THRESHOLD` (0.15 m/s), runs whose start-to-end displacement exceeds
    :data:`MIN_AMPLITUDE` (0.15 m), outside rests; a movement spans from its first sample
    above the threshold to the first sample back below it. **Target switch to arrival**
    (agents): from the state at the switch to the first step inside the target. Per movement
    (:class:`Movement`): movement time, peak speed, peak-to-mean speed ratio (minimum jerk:
    1.875), time of the peak as a fraction of the movement (minimum jerk: 0.5), path length
    over straight distance (straight: 1), and the number of submovements (speed peaks whose
    prominence is at least :data:`SUBMOVEMENT_PROMINENCE` of the movement's peak speed).
Shoulder torque (:func:`torque_measures`)
    ``||T||`` and its rate of change ``||ΔT|| / Δt`` between consecutive samples, median and
    maximum, over pointing (or any mask).
Rests (:class:`RestMeasures`)
    Elbow flexion and arm angle (of the whole arm's centre of mass from straight down) in
    degrees, shoulder torque, and the mean segment speed ``(v_UA + v_LA) / 2``.

Differentiation. The agent's velocities are exact (the environment's joint velocities mapped
through the arm's kinematics, :func:`fingertip_velocity`); at the 20 Hz control rate a finite
difference would cut a 0.2 s movement's peak (four samples). The person's come from a cubic
Savitzky-Golay derivative over :data:`SMOOTHING_WINDOW` (0.3 s, :func:`arm.mocap.derivatives`,
the filter behind its torque), which removes the Kinect's frame-to-frame jitter; on the
recording it changes the median peak hand speed by 1 % between 0.1 and 0.3 s windows, so it
does not bias the comparison. The torque rate is the same forward difference for both, of each
source's own torque series: the person's comes from smoothed kinematics, the agent's from the
simulated dynamics, or, with :func:`motion_from_record`'s ``body``, from its positions by the
person's code (the applied torque changes from one control step to the next with the motor
noise, which no estimate from positions shows).

The pointing point is the agent's fingertip and the Kinect's HandRight joint (the hand's
centre, about 10 cm nearer the elbow than a fingertip).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import find_peaks

from arm import Anthropometry, Arm, mocap
from validation.metrics import Record, presentations, segment_speed, segments

#: Speed (m/s) above which the pointing point is moving (onset and stop of a movement).
SPEED_THRESHOLD = 0.15
#: Smallest start-to-end displacement (m) of a movement; shorter runs are corrections.
MIN_AMPLITUDE = 0.15
#: A speed peak is a submovement if its prominence (its height above the higher of the two
#: lowest points that separate it from higher peaks, scipy's definition) is at least this
#: fraction of the movement's peak speed. The profile is padded with zero speed at both ends,
#: so a movement cut at its arrival while still fast counts its last peak.
SUBMOVEMENT_PROMINENCE = 0.2
#: Savitzky-Golay window for the recorded positions' derivatives, s.
SMOOTHING_WINDOW = mocap.DEFAULT_WINDOW
#: Minimum jerk's peak-to-mean speed ratio, 30/16 (Flash & Hogan 1985).
MINIMUM_JERK_PEAK_TO_MEAN = 1.875
#: A recorded hand this far below the shoulder (m) means the arm hangs: a rest.
REST_DEPTH = 0.35


# ------------------------------------------------------------------------------ the arm


def lower_arm_com_distance(anthropometry: Anthropometry) -> float:
    """Distance (m) from the elbow to the centre of mass of forearm, hand and held mass.

    The model's wrist is rigid, so the three lie on one line from the elbow.
    """
    a = anthropometry
    hand_mass = a.hand.mass + a.hand_extra_mass
    hand_at = a.lower_arm.length + a.hand.com
    mass = a.lower_arm.mass + hand_mass
    return (a.lower_arm.mass * a.lower_arm.com + hand_mass * hand_at) / mass


def _segment_coms(anthropometry: Anthropometry, elbow, wrist) -> tuple[np.ndarray, np.ndarray]:
    """Centres of mass of the upper arm and of forearm, hand and held mass, relative to the
    shoulder (m); `wrist` as in :func:`arm_centre_of_mass`."""
    a = anthropometry
    elbow = np.asarray(elbow, dtype=float)
    forearm = np.asarray(wrist, dtype=float) - elbow
    forearm /= np.linalg.norm(forearm, axis=-1, keepdims=True)
    upper_com = elbow * (a.upper_arm.com / a.upper_arm.length)
    return upper_com, elbow + forearm * lower_arm_com_distance(a)


def arm_centre_of_mass(anthropometry: Anthropometry, elbow, wrist) -> np.ndarray:
    """Centre of mass of the whole arm relative to the shoulder, m.

    Parameters
    ----------
    anthropometry : arm.Anthropometry
        Segment masses and centres of mass (a held mass at the hand's centre of mass).
    elbow : array_like, shape (n, 3)
        Relative to the shoulder, m.
    wrist : array_like, shape (n, 3)
        Any point beyond the elbow on the forearm's line (the direction is used), m.

    Returns
    -------
    ndarray, shape (n, 3)
    """
    return _arm_com(anthropometry, *_segment_coms(anthropometry, elbow, wrist))


def _arm_com(anthropometry: Anthropometry, upper_com, lower_com) -> np.ndarray:
    """The whole arm's centre of mass from those of its two parts (:func:`_segment_coms`)."""
    a = anthropometry
    upper_mass = a.upper_arm.mass
    lower_mass = a.lower_arm.mass + a.hand.mass + a.hand_extra_mass
    return (upper_mass * upper_com + lower_mass * lower_com) / (upper_mass + lower_mass)


def fingertip_velocity(elbow, fingertip, upper_angular_velocity, lower_angular_velocity):
    """Fingertip velocity of a chain fixed at the shoulder, from the segments' angular
    velocities: ``ω_UA × ShEl + ω_LA × ElFi`` (m/s), all in world axes.

    Parameters
    ----------
    elbow, fingertip : array_like, shape (n, 3)
        Relative to the shoulder, m.
    upper_angular_velocity, lower_angular_velocity : array_like, shape (n, 3)
        rad/s (the observation's ``[15:18]`` and ``[18:21]``).

    Returns
    -------
    ndarray, shape (n, 3)
    """
    elbow = np.asarray(elbow, dtype=float)
    return np.cross(upper_angular_velocity, elbow) + np.cross(
        lower_angular_velocity, np.asarray(fingertip, dtype=float) - elbow
    )


# ------------------------------------------------------------------------------ motion


@dataclass(frozen=True)
class Motion:
    """Arm motion over time, the common input of every measure.

    Attributes
    ----------
    label : str
    t : ndarray, shape (n,)
        s, increasing.
    elbow, wrist, tip : ndarray, shape (n, 3)
        Relative to the shoulder, m. `tip` is the pointing point (agent: fingertip; Kinect:
        the hand joint); `wrist` a point on the forearm's line beyond the elbow.
    tip_velocity : ndarray, shape (n, 3)
        m/s.
    upper_arm_velocity, lower_arm_velocity : ndarray, shape (n, 3)
        Centre-of-mass velocities of the upper arm and of forearm with hand, m/s.
    arm_com : ndarray, shape (n, 3)
        The whole arm's centre of mass relative to the shoulder, m.
    shoulder_torque : ndarray, shape (n, 3)
        N·m, world axes.
    resting : ndarray of bool, shape (n,)
    switches : ndarray of int, shape (k, 2)
        Per target presentation: the sample at the switch and that of the first hit (-1 if
        none). Empty for a recording (its targets are not recorded).
    """

    label: str
    t: np.ndarray
    elbow: np.ndarray
    wrist: np.ndarray
    tip: np.ndarray
    tip_velocity: np.ndarray
    upper_arm_velocity: np.ndarray
    lower_arm_velocity: np.ndarray
    arm_com: np.ndarray
    shoulder_torque: np.ndarray
    resting: np.ndarray
    switches: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=int))

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or t.size < 2 or not np.all(np.diff(t) > 0):
            raise ValueError("Motion.t must be 1-D, at least 2 samples, strictly increasing")
        n = t.size
        for name in (
            "elbow",
            "wrist",
            "tip",
            "tip_velocity",
            "upper_arm_velocity",
            "lower_arm_velocity",
            "arm_com",
            "shoulder_torque",
        ):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (n, 3) or not np.all(np.isfinite(value)):
                raise ValueError(f"Motion.{name} must be finite with shape ({n}, 3)")
        if np.shape(self.resting) != (n,):
            raise ValueError(f"Motion.resting must have shape ({n},)")
        switches = np.asarray(self.switches, dtype=int).reshape(-1, 2)
        if switches.size and (switches.min() < -1 or switches.max() >= n):
            raise ValueError("Motion.switches must index samples of the motion")
        object.__setattr__(self, "switches", switches)

    @property
    def speed(self) -> np.ndarray:
        """Speed of the pointing point, m/s."""
        return np.linalg.norm(self.tip_velocity, axis=1)


def motion_from_record(
    record: Record,
    label: str = "agent",
    *,
    smoothing: float | None = None,
    body: Anthropometry | None = None,
) -> Motion:
    """The :class:`Motion` of a simulated episode (samples at the end of each control step).

    A presentation's switch sample is the step before its first (the state when the target
    changed); the episode's very first presentation has none and is left out of `switches`.

    Parameters
    ----------
    record : validation.metrics.Record
    label : str
    smoothing : float, optional
        By default the velocities are the exact ones at the end of each step. With a window
        (s), they are low-passed by the cubic Savitzky-Golay filter over that window that
        differentiates a recording's positions (:func:`motion_from_recording`, e.g.
        :data:`SMOOTHING_WINDOW`): it shows the movement a motion-capture system would see,
        without motion at the control rate (a policy that chatters between two postures every
        step moves fast at each step's end but gets nowhere).
    body : arm.Anthropometry, optional
        The agent's body; only with `smoothing`. The shoulder torque is then estimated from
        the record's elbow and wrist positions as a recording's is
        (:func:`arm.mocap.shoulder_torque` with this body and the same window) instead of
        being the torque the simulation applied: the load a motion-capture study would have
        measured of the agent, without the applied torque's changes from one control step to
        the next (motor noise) that positions cannot show, of a person or of an agent.

    Raises
    ------
    ValueError
        If `body` is given without `smoothing`.
    """
    if body is not None and smoothing is None:
        raise ValueError("body estimates the torque from smoothed positions: give smoothing too")
    n = len(record.resting)
    switches = []
    for start, stop in presentations(record):
        if start == 0:
            continue
        hits = np.flatnonzero(record.hit[start:stop])
        switches.append((start - 1, start + int(hits[0]) if hits.size else -1))
    t = (np.arange(n) + 1) * record.dt
    velocities = (record.fingertip_velocity, record.upper_arm_velocity, record.lower_arm_velocity)
    if smoothing is not None:
        # The filter's smoothing of the exact velocities is its derivative of the positions
        # wherever the motion is polynomial over the window, and needs no segment positions.
        smoothed, _, _ = mocap.derivatives(t, np.concatenate(velocities, axis=1), window=smoothing)
        velocities = (smoothed[:, 0:3], smoothed[:, 3:6], smoothed[:, 6:9])
    torque = record.shoulder_torque
    if body is not None:
        # The record's positions are relative to the shoulder; the hand is rigid on the
        # forearm, so the wrist gives the forearm's direction as the Kinect's hand joint does.
        shoulder = np.zeros_like(record.elbow)
        torque = mocap.shoulder_torque(
            Arm(body), t, shoulder, record.elbow, record.wrist, window=smoothing
        )
    return Motion(
        label=label,
        t=t,
        elbow=record.elbow,
        wrist=record.wrist,
        tip=record.fingertip,
        tip_velocity=velocities[0],
        upper_arm_velocity=velocities[1],
        lower_arm_velocity=velocities[2],
        arm_com=record.arm_com,
        shoulder_torque=torque,
        resting=np.asarray(record.resting, dtype=bool),
        switches=np.array(switches, dtype=int).reshape(-1, 2),
    )


def motion_from_recording(
    recording: mocap.Recording,
    anthropometry: Anthropometry,
    *,
    window: float = SMOOTHING_WINDOW,
    label: str = "person",
) -> Motion:
    """The :class:`Motion` of a recorded person (an :mod:`arm.mocap` recording).

    Positions are taken relative to the recorded shoulder (the arm model's shoulder is fixed,
    as in :func:`arm.mocap.shoulder_torque`); velocities are cubic Savitzky-Golay derivatives
    over `window` seconds; the shoulder torque is :func:`arm.mocap.shoulder_torque` with the
    person's `anthropometry` and the same window. Rests are where the hand hangs more than
    :data:`REST_DEPTH` below the shoulder (the rule of
    :func:`validation.recorded.matching_task`). The hand joint serves as both `wrist` (the
    forearm's direction) and `tip`.

    Parameters
    ----------
    recording : arm.mocap.Recording
    anthropometry : arm.Anthropometry
        The person's (e.g. :func:`validation.recorded.participant`).
    window : float
        Savitzky-Golay window, s.
    label : str
    """
    t = np.asarray(recording.t, dtype=float) - float(recording.t[0])
    shoulder = np.asarray(recording.shoulder, dtype=float)
    elbow = np.asarray(recording.elbow, dtype=float) - shoulder
    hand = np.asarray(recording.hand, dtype=float) - shoulder
    a = anthropometry
    upper_com, lower_com = _segment_coms(a, elbow, hand)
    points = np.concatenate([hand, upper_com, lower_com], axis=1)
    _, velocity, _ = mocap.derivatives(t, points, window=window)
    torque = mocap.shoulder_torque(
        Arm(a), t, recording.shoulder, recording.elbow, recording.hand, window=window
    )
    return Motion(
        label=label,
        t=t,
        elbow=elbow,
        wrist=hand,
        tip=hand,
        tip_velocity=velocity[:, 0:3],
        upper_arm_velocity=velocity[:, 3:6],
        lower_arm_velocity=velocity[:, 6:9],
        arm_com=_arm_com(a, upper_com, lower_com),
        shoulder_torque=torque,
        resting=hand[:, 2] < -REST_DEPTH,
    )


# ------------------------------------------------------------------------------ movements


@dataclass(frozen=True)
class Movement:
    """One movement of the pointing point, samples ``start`` to ``stop`` inclusive.

    Attributes
    ----------
    start, stop : int
    duration : float
        Movement time, s.
    distance : float
        Straight-line displacement from start to stop, m.
    path_length : float
        m.
    path_ratio : float
        ``path_length / distance`` (1 for a straight path).
    peak_speed, mean_speed : float
        m/s; the mean is the speed's time average (trapezoid rule).
    peak_to_mean : float
        Minimum jerk: 1.875.
    peak_time : float
        Time of the peak speed as a fraction of the movement (minimum jerk: 0.5).
    submovements : int
        Peaks of the speed profile (:func:`count_submovements`).
    """

    start: int
    stop: int
    duration: float
    distance: float
    path_length: float
    path_ratio: float
    peak_speed: float
    mean_speed: float
    peak_to_mean: float
    peak_time: float
    submovements: int


def count_submovements(speed, prominence: float = SUBMOVEMENT_PROMINENCE) -> int:
    """Number of peaks of a movement's speed profile.

    The profile is padded with zero speed at both ends; a peak counts if its prominence is at
    least `prominence` times the profile's maximum (:func:`scipy.signal.find_peaks`).

    Parameters
    ----------
    speed : array_like, shape (n,)
        m/s, over one movement.
    prominence : float
        Fraction of the peak speed, in (0, 1].
    """
    speed = np.asarray(speed, dtype=float)
    if not 0.0 < prominence <= 1.0:
        raise ValueError(f"prominence must be a fraction in (0, 1], got {prominence!r}")
    if speed.size == 0 or speed.max() <= 0.0:
        return 0
    padded = np.concatenate([[0.0], speed, [0.0]])
    peaks, _ = find_peaks(padded, prominence=prominence * speed.max())
    return int(peaks.size)


def measure_movement(
    t, position, speed, start: int, stop: int, *, prominence: float = SUBMOVEMENT_PROMINENCE
) -> Movement:
    """The measures of one movement, samples `start` to `stop` inclusive.

    Parameters
    ----------
    t : array_like, shape (n,)
        s.
    position : array_like, shape (n, 3)
        m.
    speed : array_like, shape (n,)
        m/s (the same samples; a velocity's norm, not recomputed from `position`).
    start, stop : int
        ``0 <= start < stop < n``.
    prominence : float
        Of :func:`count_submovements`.
    """
    t = np.asarray(t, dtype=float)
    position = np.asarray(position, dtype=float)
    speed = np.asarray(speed, dtype=float)
    if not 0 <= start < stop < len(t):
        raise ValueError(f"need 0 <= start < stop < {len(t)}, got {start} and {stop}")
    window = slice(start, stop + 1)
    duration = float(t[stop] - t[start])
    distance = float(np.linalg.norm(position[stop] - position[start]))
    path = float(np.sum(np.linalg.norm(np.diff(position[window], axis=0), axis=1)))
    s = speed[window]
    mean_speed = float(np.trapezoid(s, t[window]) / duration)
    peak = int(np.argmax(s))
    return Movement(
        start=start,
        stop=stop,
        duration=duration,
        distance=distance,
        path_length=path,
        path_ratio=path / distance if distance > 0 else float("nan"),
        peak_speed=float(s[peak]),
        mean_speed=mean_speed,
        peak_to_mean=float(s[peak] / mean_speed) if mean_speed > 0 else float("nan"),
        peak_time=float((t[start + peak] - t[start]) / duration),
        submovements=count_submovements(s, prominence),
    )


def onset_movements(
    motion: Motion,
    *,
    threshold: float = SPEED_THRESHOLD,
    min_amplitude: float = MIN_AMPLITUDE,
) -> list[tuple[int, int]]:
    """Movements from onset to stop: ``(start, stop)`` sample pairs, inclusive.

    Runs of speed above `threshold` (m/s) that touch no resting sample and move the pointing
    point more than `min_amplitude` (m) from their first sample to the first sample back below
    the threshold (the last sample if the motion ends moving).
    """
    moving = motion.speed > threshold
    last = len(motion.t) - 1
    spans = []
    for a, b in segments(moving):
        if not moving[a]:
            continue
        stop = min(b, last)
        if a == stop or motion.resting[a : stop + 1].any():
            continue
        if np.linalg.norm(motion.tip[stop] - motion.tip[a]) > min_amplitude:
            spans.append((a, stop))
    return spans


def switch_movements(motion: Motion) -> list[tuple[int, int]]:
    """Movements from a target switch to the first hit (reached presentations only)."""
    return [(int(a), int(b)) for a, b in motion.switches if b > a]


def measure_movements(
    motion: Motion, spans: Sequence[tuple[int, int]], *, prominence: float = SUBMOVEMENT_PROMINENCE
) -> list[Movement]:
    """:func:`measure_movement` for each ``(start, stop)`` of `spans`."""
    speed = motion.speed
    return [
        measure_movement(motion.t, motion.tip, speed, a, b, prominence=prominence) for a, b in spans
    ]


# ------------------------------------------------------------------------------ torque, rests


@dataclass(frozen=True)
class TorqueMeasures:
    """Shoulder torque ``||T||`` (N·m) and its rate of change ``||ΔT||/Δt`` (N·m/s)."""

    median: float
    max: float
    rate_median: float
    rate_max: float
    samples: int


def torque_rate(t, torque, mask=None) -> tuple[np.ndarray, np.ndarray]:
    """``(||T||, ||ΔT||/Δt)`` of the samples in `mask` (default all).

    The rate is the forward difference between consecutive samples, kept where both are in
    `mask`.
    """
    t = np.asarray(t, dtype=float)
    torque = np.asarray(torque, dtype=float)
    mask = np.ones(len(t), dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    if torque.shape != (len(t), 3) or mask.shape != t.shape:
        raise ValueError(f"torque must have shape ({len(t)}, 3) and mask ({len(t)},)")
    rate = np.linalg.norm(np.diff(torque, axis=0), axis=1) / np.diff(t)
    return np.linalg.norm(torque[mask], axis=1), rate[mask[1:] & mask[:-1]]


def _torque_measures(norms: np.ndarray, rates: np.ndarray) -> TorqueMeasures:
    def stat(f, x):
        return float(f(x)) if x.size else float("nan")

    return TorqueMeasures(
        median=stat(np.median, norms),
        max=stat(np.max, norms),
        rate_median=stat(np.median, rates),
        rate_max=stat(np.max, rates),
        samples=int(norms.size),
    )


def torque_measures(t, torque, mask=None) -> TorqueMeasures:
    """Median and maximum of ``||T||`` and of ``||ΔT||/Δt`` over `mask` (see
    :func:`torque_rate`)."""
    return _torque_measures(*torque_rate(t, torque, mask))


def elbow_flexion(elbow, wrist) -> np.ndarray:
    """Elbow flexion, degrees: the angle between upper arm and forearm (0 straight)."""
    elbow = np.asarray(elbow, dtype=float)
    return _angle_deg(elbow, np.asarray(wrist, dtype=float) - elbow)


def arm_angle(arm_com) -> np.ndarray:
    """Angle of the shoulder-to-arm-centre-of-mass line from straight down, degrees."""
    arm_com = np.asarray(arm_com, dtype=float)
    return _angle_deg(arm_com, np.broadcast_to([0.0, 0.0, -1.0], arm_com.shape))


def _angle_deg(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    cross = np.linalg.norm(np.cross(u, v), axis=-1)
    return np.degrees(np.arctan2(cross, np.einsum("ij,ij->i", u, v)))


@dataclass(frozen=True)
class RestMeasures:
    """Medians over the resting samples: elbow flexion and arm angle (degrees), shoulder
    torque (N·m); and the mean over them of the segment speed ``(v_UA + v_LA) / 2`` (m/s)."""

    elbow_flexion: float
    arm_angle: float
    shoulder_torque: float
    segment_speed: float
    samples: int


def _rest_columns(motion: Motion) -> dict[str, np.ndarray]:
    rest = np.asarray(motion.resting, dtype=bool)
    return {
        "elbow_flexion": elbow_flexion(motion.elbow[rest], motion.wrist[rest]),
        "arm_angle": arm_angle(motion.arm_com[rest]),
        "shoulder_torque": np.linalg.norm(motion.shoulder_torque[rest], axis=1),
        "segment_speed": 0.5
        * segment_speed(motion.upper_arm_velocity[rest], motion.lower_arm_velocity[rest]),
    }


def _rest_measures(columns: dict[str, np.ndarray]) -> RestMeasures:
    n = columns["arm_angle"].size
    if n == 0:
        nan = float("nan")
        return RestMeasures(nan, nan, nan, nan, 0)
    return RestMeasures(
        elbow_flexion=float(np.median(columns["elbow_flexion"])),
        arm_angle=float(np.median(columns["arm_angle"])),
        shoulder_torque=float(np.median(columns["shoulder_torque"])),
        segment_speed=float(np.mean(columns["segment_speed"])),
        samples=n,
    )


def rest_measures(motion: Motion) -> RestMeasures:
    """:class:`RestMeasures` of one motion."""
    return _rest_measures(_rest_columns(motion))


# ------------------------------------------------------------------------------ summary


@dataclass(frozen=True)
class Kinematics:
    """The measures of one or more motions of one source (a person, a policy's agents), pooled.

    Attributes
    ----------
    label : str
    onset : list of Movement
        Onset-to-stop movements of all motions.
    switch : list of Movement
        Target-switch-to-arrival movements (agents only).
    presentations : int
        Target presentations with a switch sample (agents only).
    pointing_torque : TorqueMeasures
        Over the pointing samples of all motions.
    rest : RestMeasures
    """

    label: str
    onset: list[Movement]
    switch: list[Movement]
    presentations: int
    pointing_torque: TorqueMeasures
    rest: RestMeasures

    def table(self) -> dict[str, float]:
        """Named figures with units in the names: medians over movements of each movement
        measure (``onset_...`` and ``switch_...``), the pointing torque and the rests."""
        row: dict[str, float] = {}
        for kind, moves in (("onset", self.onset), ("switch", self.switch)):
            row[f"{kind}_movements"] = float(len(moves))
            for name, unit in MOVEMENT_FIELDS:
                values = np.array([getattr(m, name) for m in moves], dtype=float)
                key = f"{kind}_{name}" + (f"_{unit}" if unit else "")
                row[key] = float(np.nanmedian(values)) if values.size else float("nan")
        row["hit_fraction"] = (
            len(self.switch) / self.presentations if self.presentations else float("nan")
        )
        tq = self.pointing_torque
        row |= {
            "torque_median_Nm": tq.median,
            "torque_max_Nm": tq.max,
            "torque_rate_median_Nm_s": tq.rate_median,
            "torque_rate_max_Nm_s": tq.rate_max,
            "rest_elbow_flexion_deg": self.rest.elbow_flexion,
            "rest_arm_angle_deg": self.rest.arm_angle,
            "rest_torque_Nm": self.rest.shoulder_torque,
            "rest_segment_speed_m_s": self.rest.segment_speed,
        }
        return row


#: Movement measures in :meth:`Kinematics.table`, with the unit suffix of their names.
MOVEMENT_FIELDS = (
    ("duration", "s"),
    ("peak_speed", "m_s"),
    ("peak_to_mean", ""),
    ("peak_time", ""),
    ("path_ratio", ""),
    ("distance", "m"),
    ("submovements", ""),
)


def measure(motions: Motion | Sequence[Motion], label: str | None = None) -> Kinematics:
    """Every measure of this module over one motion or several of one source, pooled.

    Movements of all motions are pooled (medians over movements), as are the pointing
    torque samples and the resting samples.
    """
    motions = [motions] if isinstance(motions, Motion) else list(motions)
    if not motions:
        raise ValueError("measure needs at least one motion")
    onset, switch, norms, rates, rests = [], [], [], [], []
    shown = 0
    for m in motions:
        onset += measure_movements(m, onset_movements(m))
        switch += measure_movements(m, switch_movements(m))
        shown += len(m.switches)
        n, r = torque_rate(m.t, m.shoulder_torque, ~np.asarray(m.resting, dtype=bool))
        norms.append(n)
        rates.append(r)
        rests.append(_rest_columns(m))
    rest = {k: np.concatenate([c[k] for c in rests]) for k in rests[0]}
    return Kinematics(
        label=motions[0].label if label is None else label,
        onset=onset,
        switch=switch,
        presentations=shown,
        pointing_torque=_torque_measures(np.concatenate(norms), np.concatenate(rates)),
        rest=_rest_measures(rest),
    )


# ------------------------------------------------------------------------------ Fitts' law


def index_of_difficulty(amplitude, width):
    """Shannon's index of difficulty ``log2(A / W + 1)``, bits (ISO 9241-9)."""
    amplitude = np.asarray(amplitude, dtype=float)
    width = np.asarray(width, dtype=float)
    if np.any(amplitude <= 0) or np.any(width <= 0):
        raise ValueError("amplitude and width must be positive")
    return np.log2(amplitude / width + 1.0)


@dataclass(frozen=True)
class FittsFit:
    """``MT = a + b·ID``: intercept `a` (s), slope `b` (s/bit) and R²."""

    a: float
    b: float
    r2: float


def fit_fitts(index, movement_time) -> FittsFit:
    """Least-squares fit of ``MT = a + b·ID``.

    Parameters
    ----------
    index : array_like, shape (k,)
        Indices of difficulty, bits (at least two distinct).
    movement_time : array_like, shape (k,)
        s.

    Returns
    -------
    FittsFit
        R² is ``1 - SS_res / SS_tot`` (1 for a perfect fit; nan if all times are equal).
    """
    x = np.asarray(index, dtype=float)
    y = np.asarray(movement_time, dtype=float)
    if x.ndim != 1 or x.shape != y.shape:
        raise ValueError(
            f"index and movement_time must be 1-D of one length, got {x.shape}, {y.shape}"
        )
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("index and movement_time must be finite")
    if np.unique(x).size < 2:
        raise ValueError("Fitts' law needs at least two distinct indices of difficulty")
    b, a = np.polyfit(x, y, 1)
    residual = float(np.sum((y - (a + b * x)) ** 2))
    total = float(np.sum((y - y.mean()) ** 2))
    return FittsFit(float(a), float(b), 1.0 - residual / total if total > 0 else float("nan"))
