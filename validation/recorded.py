"""The people-free pipeline on real motion: Jang et al.'s Kinect recording beside the agent.

The recording (../shared/data/jang2017_kinect) is one person pointing at shoulder height for
five minutes with short rests. Its shoulder, elbow and hand positions go through
:mod:`arm.mocap` (inverse dynamics with the participant's anthropometry) to a shoulder torque,
then the same 3CC-r and Borg mapping as the Borg study. Beside it, the trained agent performs
the matching task (the zone and the pointing and rest periods read off the recording) twice: with
the participant's anthropometry, and as the thesis's average man (:meth:`arm.Anthropometry.thesis`).

The second is there because the participant lies outside the population the agent was trained
on (the thesis's: body mass N(80 kg, 1 kg), fixed segment lengths), 9 standard deviations lighter
and with shorter arms. A policy need not transfer that far, and the shipped one does so poorly:
with the participant's body it moves jerkily, with torques above T_max, so its prediction
reflects the policy's reach more than the task. The average man is inside the population.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

import threecc
from arm import Anthropometry, Arm, mocap
from rl import Schedule, Zone
from validation.borg_study import BORG_SLOPE, borg_from_torque
from validation.metrics import segments
from validation.protocol import Policy, run_protocol

#: The recorded participant (the data's README): male, 71.1 kg, segment lengths in m, T_max.
PARTICIPANT = {
    "sex": "male",
    "body_mass": 71.1,
    "upper_arm": 0.275,
    "lower_arm": 0.26,
    "hand": 0.21,
    "shoulder_mvt": 57.2,
}
#: A hand this far below the shoulder (m) means the arm hangs: a rest.
REST_DEPTH = 0.35
#: Shorter runs of rest or pointing are movement in and out of a rest, not periods.
MIN_PERIOD = 3.0


def participant() -> Anthropometry:
    """The recorded participant as an :class:`arm.Anthropometry` (de Leva 1996 segments)."""
    return Anthropometry.from_de_leva(**PARTICIPANT)


def matching_task(t, shoulder, hand) -> tuple[Zone, Schedule, float]:
    """The zone, the schedule and the start time (s) of the recording's pointing.

    Rests are where the hand hangs more than :data:`REST_DEPTH` below the shoulder; runs
    shorter than :data:`MIN_PERIOD` are merged into their neighbours. The zone is the median
    hand position relative to the shoulder while pointing (height, distance in front).
    """
    t = np.asarray(t, float)
    rel = np.asarray(hand, float) - np.asarray(shoulder, float)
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

    def figure(self):
        import matplotlib.pyplot as plt

        fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True, layout="constrained")
        top.plot(
            self.recorded_time,
            self.recorded_torque,
            lw=0.8,
            color="0.15",
            zorder=3,  # on top: the agents' denser traces would hide it
            label="recorded person (Kinect, arm.mocap)",
        )
        colors = ("tab:blue", "tab:orange")
        for agent, color in zip(self.agents, colors, strict=False):
            top.plot(agent.time, agent.torque, lw=0.6, color=color, alpha=0.8, label=agent.label)
        top.set(
            ylabel="||T|| (N·m)",
            title=(
                f"Matching task: zone {self.zone.height:+.2f} m high, {self.zone.distance:.2f} m "
                f"in front; pointing {', '.join(f'{p:.0f}' for p in self.schedule.pointing)} s"
            ),
        )
        top.legend(fontsize="small", loc="upper right")
        top.grid(alpha=0.3)
        bottom.plot(self.recorded_time, self.recorded_borg, color="0.15", label="recorded")
        for agent, color in zip(self.agents, colors, strict=False):
            bottom.plot(agent.time, agent.borg, color=color, label=agent.label)
        bottom.set(xlabel="time (s)", ylabel="Borg CR10 (3CC-r)")
        bottom.legend(fontsize="small", loc="upper left")
        bottom.grid(alpha=0.3)
        return fig


def compare_with_recording(
    policy: Policy,
    path: str | Path,
    *,
    env_kwargs: dict | None = None,
    params: threecc.Params | None = None,
    slope: float = BORG_SLOPE,
    progress: bool = True,
) -> RecordedComparison:
    """Borg CR10 of the recorded person and of the agent doing the matching task, as the
    participant and as the thesis's average man (see the module's documentation)."""
    params = threecc.Params.preset("cheema2020") if params is None else params
    recording = mocap.read_kinect_recording(path)
    person = participant()
    t = recording.t - recording.t[0]
    torque = mocap.shoulder_torque(
        Arm(person), t, recording.shoulder, recording.elbow, recording.hand
    )
    zone, schedule, start = matching_task(t, recording.shoulder, recording.hand)
    _, recorded_borg = borg_from_torque(t, torque, person.shoulder_mvt, params, slope)
    bodies = {
        "simulated agent, the participant's body": person,
        "simulated agent, the thesis's average man": Anthropometry.thesis("male"),
    }
    runs = run_protocol(
        policy, list(bodies.values()), zone, schedule, env_kwargs=env_kwargs, progress=progress
    )
    agents = []
    for (label, body), run in zip(bodies.items(), runs, strict=True):
        # The agent starts rested where the person starts pointing.
        sim_time = start + np.concatenate([[0.0], run.time])
        sim_torque = np.vstack([run.record.shoulder_torque, run.record.shoulder_torque[-1:]])
        _, borg = borg_from_torque(sim_time, sim_torque, body.shoulder_mvt, params, slope)
        norm = np.linalg.norm(sim_torque, axis=1)
        agents.append(SimulatedAgent(label, sim_time, norm, borg, float(body.shoulder_mvt)))
    return RecordedComparison(
        recorded_time=t,
        recorded_torque=np.linalg.norm(torque, axis=1),
        recorded_borg=recorded_borg,
        agents=tuple(agents),
        zone=zone,
        schedule=schedule,
    )
