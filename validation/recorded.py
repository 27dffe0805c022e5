"""The people-free pipeline on real motion: Jang et al.'s Kinect recording beside the agent.

The recording (shipped as :func:`arm.data.jang2017_path`) is one person pointing at shoulder
height for five minutes with short rests. Its shoulder, elbow and hand positions go through
:mod:`arm.mocap` (inverse dynamics with the participant's anthropometry) to a shoulder torque,
then the same 3CC-r and Borg mapping as the Borg study. Beside it, the trained agent performs
the matching task (the zone and the pointing and rest periods read off the recording) twice: with
the participant's anthropometry, and as the thesis's average man (:meth:`arm.Anthropometry.thesis`).

The second is there because the participant lies outside the population the agent was trained
on (the thesis's: body mass N(80 kg, 1 kg), fixed segment lengths), 9 standard deviations lighter
and with shorter arms. A policy need not transfer that far: the thesis's agent moves jerkily with
that body, with torques above T_max; the shipped human-like one stays below its MVT but holds
the arm differently, so its prediction with that body reflects the policy's reach more than the
task. The average man is inside the population.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

import threecc
from arm import DE_LEVA, Anthropometry, Arm, mocap
from arm.data import jang2017_path
from arm.population import JANG_PARTICIPANT
from rl import Schedule, Zone
from validation.kinematics import REST_DEPTH
from validation.metrics import segments
from validation.protocol import BORG_SLOPE, Policy, borg_from_torque, run_protocol

#: The recorded participant (the data's README): male, 71.1 kg, segment lengths in m, T_max;
#: one home, :data:`arm.population.JANG_PARTICIPANT`.
PARTICIPANT = JANG_PARTICIPANT
#: The participant's fingertip beyond the Kinect's hand joint (the hand's centre), m: the hand
#: length from the wrist to the fingertip (0.21 m) less de Leva's centre of the hand at 0.3624
#: of it (REFERENCES.md §3), 0.134 m.
FINGERTIP_BEYOND_HAND = round((1.0 - DE_LEVA["male"]["hand"]["com"]) * PARTICIPANT["hand"], 3)
#: Shorter runs of rest or pointing are movement in and out of a rest, not periods.
MIN_PERIOD = 3.0


def default_recording() -> Path | None:
    """Jang et al.'s Kinect recording: the copy shipped as package data
    (:func:`arm.data.jang2017_path`), or None where an installation lacks it."""
    try:
        return jang2017_path("KinectSkeletonData.dat")
    except FileNotFoundError:
        return None


def participant() -> Anthropometry:
    """The recorded participant as an :class:`arm.Anthropometry` (de Leva 1996 segments)."""
    return Anthropometry.from_de_leva(**PARTICIPANT)


def matching_task(t, shoulder, hand, elbow=None) -> tuple[Zone, Schedule, float]:
    """The zone, the schedule and the start time (s) of the recording's pointing.

    Rests are where the hand hangs more than :data:`REST_DEPTH` below the shoulder; runs
    shorter than :data:`MIN_PERIOD` are merged into their neighbours. The zone is the median
    pointing position relative to the shoulder while pointing (height, distance in front).

    The Kinect's hand joint is the centre of the hand, the agent points with its fingertip.
    Given the `elbow` positions, the pointing position is the person's fingertip, estimated
    :data:`FINGERTIP_BEYOND_HAND` beyond the hand joint along the forearm (elbow to hand), so
    that the agent's arm takes the person's reach; without them, the hand joint itself.
    """
    t = np.asarray(t, float)
    hand = np.asarray(hand, float)
    if elbow is not None:
        forearm = hand - np.asarray(elbow, float)
        length = np.linalg.norm(forearm, axis=1, keepdims=True)
        hand = hand + FINGERTIP_BEYOND_HAND * forearm / np.where(length > 0, length, 1.0)
    rel = hand - np.asarray(shoulder, float)
    resting = rel[:, 2] < -REST_DEPTH
    runs = [
        (bool(resting[a]), float(t[a]), float(t[b - 1]))
        for a, b in segments(resting)
        if t[b - 1] - t[a] >= MIN_PERIOD
    ]
    merged: list[list] = []
    for is_rest, start, stop in runs:
        if merged and merged[-1][0] == is_rest:
            merged[-1][2] = stop
        else:
            merged.append([is_rest, start, stop])
    while merged and merged[0][0]:
        merged.pop(0)
    while merged and merged[-1][0]:
        merged.pop()
    if not merged:
        raise ValueError("the recording holds no pointing period")
    pointing = [stop - start for rest, start, stop in merged if not rest]
    rests = [stop - start for rest, start, stop in merged if rest]
    pointing_mask = ~resting
    zone = Zone(
        height=float(np.median(rel[pointing_mask, 2])),
        distance=float(np.median(rel[pointing_mask, 0])),
    )
    return zone, Schedule(pointing=tuple(pointing), rests=tuple(rests)), merged[0][1]


@dataclass(frozen=True)
class SimulatedAgent:
    """The agent on the matching task: shoulder torque norm (N·m) and Borg CR10 over time (s),
    and the body's shoulder MVT (N·m)."""

    label: str
    time: np.ndarray
    torque: np.ndarray
    borg: np.ndarray
    shoulder_mvt: float


@dataclass(frozen=True)
class RecordedComparison:
    """Borg CR10 over time: the recorded person and simulated agents on the same task.

    ``agents[0]`` has the participant's anthropometry, ``agents[1]`` the thesis's average man's.
    """

    recorded_time: np.ndarray
    recorded_torque: np.ndarray
    recorded_borg: np.ndarray
    agents: tuple[SimulatedAgent, ...]
    zone: Zone
    schedule: Schedule

    def figure(self, *, bin_width: float | None = None, zoom: tuple[float, float] | None = None):
        """Shoulder torque and Borg CR10 of the person and the agents, in three panels.

        Top: the torque norm of each trace over the whole task as its median (line) and
        interquartile range (band) in bins of `bin_width` seconds: an agent's torque jumps with
        every new target, and drawn raw it hides the person's steady hold. The
        y-range stops above the largest band; what lies above it (the raw maximum) is written
        on the panel. Middle: a few seconds of the raw torques (the window shaded on top), where
        single movements can be told apart. Bottom: Borg CR10, shaded above 10, where a value
        lies beyond the scale.

        Parameters
        ----------
        bin_width : float, optional
            Width of the bins of the top panel, s; default two target presentations
            (``2 · schedule.switch_time``), so that every bin holds the same movements.
        zoom : (float, float), optional
            Start and end of the middle panel's window, s; default 6 s from the middle of the
            first pointing period.

        Returns
        -------
        matplotlib.figure.Figure
        """
        import matplotlib.pyplot as plt

        from validation.borg_scale import describe, shade_beyond

        if bin_width is None:
            bin_width = 2.0 * self.schedule.switch_time
        if not (np.isfinite(bin_width) and bin_width > 0):
            raise ValueError(f"bin_width must be positive, got {bin_width!r}")
        traces = [
            (
                "recorded person (Kinect, arm.mocap)",
                self.recorded_time,
                self.recorded_torque,
                self.recorded_borg,
                "0.15",
            ),
        ] + [
            (agent.label, agent.time, agent.torque, agent.borg, color)
            for agent, color in zip(self.agents, ("tab:blue", "tab:orange"), strict=False)
        ]
        if zoom is None:
            first = float(self.agents[0].time[0]) if self.agents else float(self.recorded_time[0])
            middle = first + 0.5 * self.schedule.pointing[0]
            zoom = (middle - 3.0, middle + 3.0)
        fig, (whole, window, rating) = plt.subplots(
            3, 1, figsize=(9, 9), layout="constrained", height_ratios=(1.2, 1.0, 1.0)
        )
        top = 0.0
        for label, time, torque, _, color in traces:
            centres, q25, q50, q75 = _binned_quartiles(time, torque, bin_width)
            whole.fill_between(centres, q25, q75, color=color, alpha=0.25, lw=0)
            whole.plot(centres, q50, color=color, lw=1.4, label=label)
            top = max(top, float(np.nanmax(q75)))
        top *= 1.25
        mvts = sorted({agent.shoulder_mvt for agent in self.agents})
        for mvt in mvts:
            if mvt <= top:
                whole.axhline(mvt, color="0.5", lw=0.8, ls=":")
        if mvts:
            text = "shoulder MVT " + " / ".join(f"{m:.1f}" for m in mvts) + " N·m"
            if mvts[0] <= top:
                whole.text(
                    0.995,
                    mvts[0],
                    text,
                    transform=whole.get_yaxis_transform(),
                    ha="right",
                    va="bottom",
                    fontsize="x-small",
                    color="0.35",
                )
            else:  # in the legend: above the axes it would run into the title
                whole.plot([], [], " ", label=f"{text} (above this range)")
        clipped = [
            f"{label.removeprefix('simulated agent, ')}: {float(torque.max()):.0f} N·m at "
            f"{float(time[np.argmax(torque)]):.0f} s"
            for label, time, torque, _, _ in traces
            if torque.max() > top
        ]
        if clipped:
            whole.text(
                0.01,
                0.98,
                "raw maxima above this range: " + "; ".join(clipped),
                transform=whole.transAxes,
                va="top",
                fontsize="x-small",
                color="0.25",
                bbox={"facecolor": "white", "edgecolor": "0.8", "alpha": 0.9},
            )
        whole.axvspan(*zoom, color="tab:green", alpha=0.12, lw=0)
        whole.set(
            ylim=(0.0, top),
            ylabel="||T|| (N·m)",
            title=(
                f"Shoulder torque, median and interquartile range per {bin_width:.2g} s "
                f"(matching task: zone {self.zone.height:+.2f} m high, "
                f"{self.zone.distance:.2f} m in front)"
            ),
        )
        whole.title.set_fontsize("medium")
        whole.legend(fontsize="small", loc="upper right", framealpha=0.9)
        whole.grid(alpha=0.3)

        window_top = 0.0
        for label, time, torque, _, color in traces:
            inside = (time >= zoom[0]) & (time <= zoom[1])
            window.plot(time[inside], torque[inside], color=color, lw=1.0, label=label)
            if inside.any():
                window_top = max(window_top, float(torque[inside].max()))
        window.set(
            xlim=zoom,
            ylim=(0.0, 1.1 * window_top if window_top > 0 else 1.0),
            ylabel="||T|| (N·m)",
            title=(
                f"Raw torque, {zoom[0]:.0f} to {zoom[1]:.0f} s (shaded above; a new target "
                f"every {self.schedule.switch_time:g} s while pointing)"
            ),
        )
        window.title.set_fontsize("medium")
        window.grid(alpha=0.3)

        highest = 0.0
        for label, time, _, borg, color in traces:
            rating.plot(time, borg, color=color, lw=1.4, label=f"{label}: {describe(borg[-1])}")
            highest = max(highest, float(np.max(borg)))
        rating.set(
            ylim=(0.0, max(1.0, 1.08 * highest)),
            xlabel="time (s)",
            ylabel="Borg CR10 (3CC-r)",
            title="Borg CR10 over time (final value in the legend)",
        )
        rating.title.set_fontsize("medium")
        shade_beyond(rating)
        rating.legend(fontsize="small", loc="center right", framealpha=0.9)
        rating.grid(alpha=0.3)
        whole.sharex(rating)
        return fig


def _binned_quartiles(time, values, width: float):
    """Bin centres and the 25th, 50th and 75th percentile of `values` in bins of `width` s
    (NaN for an empty bin)."""
    time = np.asarray(time, float)
    values = np.asarray(values, float)
    edges = np.arange(time[0], time[-1] + width, width)
    index = np.clip(np.searchsorted(edges, time, side="right") - 1, 0, edges.size - 2)
    quartiles = np.full((edges.size - 1, 3), np.nan)
    for k in np.unique(index):
        quartiles[k] = np.percentile(values[index == k], (25, 50, 75))
    return 0.5 * (edges[:-1] + edges[1:]), *quartiles.T


@dataclass(frozen=True)
class RecordedTask:
    """A recording read and turned into a shoulder torque, with the task it shows.

    ``time`` (s from the first frame), ``torque`` (n, 3) N·m by inverse dynamics with
    ``person``'s anthropometry, and the matching ``zone``, ``schedule`` and ``start`` (s) of
    :func:`matching_task`.
    """

    time: np.ndarray
    torque: np.ndarray
    person: Anthropometry
    zone: Zone
    schedule: Schedule
    start: float


def read_recorded_task(path: str | Path) -> RecordedTask:
    """Read a Jang et al. Kinect recording and find its shoulder torque and matching task.

    The part of :func:`compare_with_recording` that depends only on the file: a command calls
    it before any long work, so that a bad recording fails at once.

    Raises
    ------
    ValueError
        If the file is missing, truncated or not in the format, or holds no pointing period.
    """
    try:
        recording = mocap.read_kinect_recording(path)
    except FileNotFoundError as error:
        raise ValueError(str(error)) from None
    if recording.t.size < 2:
        raise ValueError(f"{path}: the recording holds fewer than two frames")
    person = participant()
    t = recording.t - recording.t[0]
    torque = mocap.shoulder_torque(
        Arm(person), t, recording.shoulder, recording.elbow, recording.hand
    )
    try:
        zone, schedule, start = matching_task(
            t, recording.shoulder, recording.hand, recording.elbow
        )
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None
    return RecordedTask(t, torque, person, zone, schedule, start)


def compare_with_recording(
    policy: Policy,
    recording: str | Path | RecordedTask,
    *,
    env_kwargs: dict | None = None,
    params: threecc.Params | None = None,
    slope: float = BORG_SLOPE,
    progress: bool = True,
) -> RecordedComparison:
    """Borg CR10 of the recorded person and of the agent doing the matching task, as the
    participant and as the thesis's average man (see the module's documentation).

    Parameters
    ----------
    policy : callable
    recording : str, Path or RecordedTask
        The Kinect recording's file, or what :func:`read_recorded_task` made of it.
    env_kwargs : dict, optional
        The policy's environment options.
    params : threecc.Params, optional
        Default the thesis's (``"cheema2020"``).
    slope : float
        Borg units per %MVC of M_F.
    progress : bool

    Returns
    -------
    RecordedComparison

    Raises
    ------
    ValueError
        As :func:`read_recorded_task` for a bad recording.
    """
    params = threecc.Params.preset("cheema2020") if params is None else params
    task = recording if isinstance(recording, RecordedTask) else read_recorded_task(recording)
    person = task.person
    _, recorded_borg = borg_from_torque(task.time, task.torque, person.shoulder_mvt, params, slope)
    bodies = {
        "simulated agent, the participant's body": person,
        "simulated agent, the thesis's average man": Anthropometry.thesis("male"),
    }
    runs = run_protocol(
        policy,
        list(bodies.values()),
        task.zone,
        task.schedule,
        env_kwargs=env_kwargs,
        progress=progress,
    )
    agents = []
    for (label, body), run in zip(bodies.items(), runs, strict=True):
        # The agent starts rested where the person starts pointing.
        sim_time = task.start + np.concatenate([[0.0], run.time])
        sim_torque = np.vstack([run.record.shoulder_torque, run.record.shoulder_torque[-1:]])
        _, borg = borg_from_torque(sim_time, sim_torque, body.shoulder_mvt, params, slope)
        norm = np.linalg.norm(sim_torque, axis=1)
        agents.append(SimulatedAgent(label, sim_time, norm, borg, float(body.shoulder_mvt)))
    return RecordedComparison(
        recorded_time=task.time,
        recorded_torque=np.linalg.norm(task.torque, axis=1),
        recorded_borg=recorded_borg,
        agents=tuple(agents),
        zone=task.zone,
        schedule=task.schedule,
    )
