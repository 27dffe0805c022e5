"""The evaluation protocol: zones, Borg-study conditions, subjects, running a policy, rating it.

Numbers from ../shared/REFERENCES.md §5 (thesis ch. 5): switch time 1.3 s, four 60 s pointing
periods separated by rests of [20, 5, 15, 10] s (group G1) or [5, 10, 20, 15] s (G2).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import rl
import threecc
from arm import Anthropometry
from arm.mocap import fatigue_from_torque
from rl import PointingVectorEnv, Schedule, Zone, evaluation_kwargs
from rl.progress import progress_bar
from rl.threads import torch_threads
from validation.kinematics import arm_centre_of_mass, fingertip_velocity
from validation.metrics import Record

#: The four interaction zones of the evaluation, inside the training ranges (height -0.40 to
#: +0.20 m, distance +0.10 to +0.70 m). "Shoulder" puts the circle's centre at shoulder
#: height, "waist" 35 cm below it; "bent" 30 cm in front of the shoulder (elbow clearly
#: flexed), "straight" 60 cm (about 80 % of the arm's 79 cm reach, near full extension).
ZONES = {
    "shoulder-bent": Zone(height=0.0, distance=0.30),
    "shoulder-straight": Zone(height=0.0, distance=0.60),
    "waist-bent": Zone(height=-0.35, distance=0.30),
    "waist-straight": Zone(height=-0.35, distance=0.60),
}

#: Jang et al.'s four conditions of the Borg study: zone high (H, shoulder height) or low
#: (L, waist height), arm bent, and rest group G1 or G2.
CONDITIONS = {
    "H-G1": ("shoulder-bent", "G1"),
    "H-G2": ("shoulder-bent", "G2"),
    "L-G1": ("waist-bent", "G1"),
    "L-G2": ("waist-bent", "G2"),
}

Policy = Callable[[np.ndarray], np.ndarray]

#: The trained 3CC-r pointing policy shipped with the package (weights, normalisation
#: statistics, the settings it was trained with and the command, seed and revision of its run).
SHIPPED_POLICY = Path(rl.__file__).resolve().parent / "policies" / "pointing-3cc-r"
#: The thesis's agent: trained on the thesis's task (``model="thesis"``), shipped for comparison.
THESIS_POLICY = SHIPPED_POLICY.with_name("pointing-3cc-r-thesis")
#: The agent trained over targets anywhere in reach and bodies across a population
#: (:mod:`validation.generalist`): the layout command's.
GENERALIST_POLICY = SHIPPED_POLICY.with_name("pointing-generalist")


#: Borg CR10 units per %MVC of M_F (Jang et al. 2017; thesis §5.3).
BORG_SLOPE = 0.3


def borg_from_torque(t, torque, t_max: float, params: threecc.Params, slope: float = BORG_SLOPE):
    """Borg CR10 over time from a shoulder torque series: the pipeline of the study.

    :func:`arm.mocap.fatigue_from_torque`, the same pipeline for simulated and recorded motion
    (the Borg study, the layout study, :mod:`validation.recorded`).

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times, s (the torque is held from each sample to the next).
    torque : array_like, shape (n, 3) or (n,)
        Shoulder torque vectors (N·m) or their norms.
    t_max : float
        Shoulder maximum voluntary torque, N·m.
    params : threecc.Params
    slope : float
        Borg units per %MVC of M_F.

    Returns
    -------
    trajectory : threecc.Trajectory
        The 3CC-r on the load ``min(||T|| / t_max, 1) · 100`` %MVC.
    rating : ndarray, shape (n,)
        ``slope · M_F``.
    """
    _, _, trajectory, rating = fatigue_from_torque(
        t, torque, t_max, params=params, borg_slope=slope
    )
    return trajectory, rating


def draw_subjects(n_male: int, n_female: int, seed: int) -> list[Anthropometry]:
    """Virtual subjects from the thesis's agent distribution (Table 4.2), seeded.

    The same seed gives the same people to every model evaluated, so models are compared on
    identical populations.
    """
    rng = np.random.default_rng(seed)
    return [Anthropometry.sample(rng, "male") for _ in range(n_male)] + [
        Anthropometry.sample(rng, "female") for _ in range(n_female)
    ]


@dataclass(frozen=True)
class Run:
    """A policy's evaluation episode for one subject: the measures' record plus time."""

    subject: int
    zone: str
    group: str
    time: np.ndarray
    record: Record
    shoulder_mvt: float


def run_protocol(
    policy: Policy,
    subjects: Sequence[Anthropometry],
    zone: str | Zone,
    group: str | Schedule,
    *,
    env_kwargs: dict | None = None,
    seed: int = 0,
    progress: bool = True,
) -> list[Run]:
    """Run `policy` deterministically on the protocol for each subject, all in one batch.

    Parameters
    ----------
    policy : callable
        ``policy(observations[N, 26]) -> actions[N, 4]``, e.g. :func:`rl.load_policy`'s.
    subjects : sequence of arm.Anthropometry
    zone : str or rl.Zone
        A key of :data:`ZONES`, or any zone.
    group : {"G1", "G2"} or rl.Schedule
        Rest group of the protocol's schedule, or any schedule.
    env_kwargs : dict, optional
        Keyword arguments of the environment (``effort``, ``dt``, ...); the policy's own.
        Those of training episodes (``random_initial_fatigue``, ``max_episode_steps``,
        ``stagger_starts``) are ignored: the episode is the protocol's.
    seed : int
        Seed of the environments (the initial target); the subjects are given.
    progress : bool
        Show a progress bar.

    Returns
    -------
    list of Run
        One per subject, starting rested with the arm hanging.
    """
    if isinstance(zone, str) and zone not in ZONES:
        raise ValueError(f"unknown zone {zone!r}; known zones: {', '.join(ZONES)}")
    zone_name = zone if isinstance(zone, str) else "zone"
    zone = ZONES[zone] if isinstance(zone, str) else zone
    schedule = group if isinstance(group, Schedule) else Schedule.protocol(group)
    group_name = group if isinstance(group, str) else "schedule"
    options = [
        {"anthropometry": a, "zone": zone, "schedule": schedule, "initial_fatigue": "rest"}
        for a in subjects
    ]
    episodes = run_episodes(
        policy,
        options,
        schedule,
        env_kwargs=env_kwargs,
        seed=seed,
        label=f"{zone_name} {group_name}",
        progress=progress,
    )
    dt, stacked, arm_state = episodes.dt, episodes.columns, episodes.arm_state
    time = (np.arange(episodes.n_steps) + 1) * dt
    runs = []
    for i, subject in enumerate(subjects):
        elbow, wrist, tip = (arm_state[i, :, k : k + 3] for k in (0, 3, 6))
        record = Record(
            dt=dt,
            switch_time=schedule.switch_time,
            upper_arm=subject.upper_arm.length,
            resting=stacked["resting"][i].astype(bool),
            hit=stacked["hit"][i].astype(bool),
            distance=stacked["distance"][i],
            target_index=stacked["target_index"][i],
            elbow=elbow,
            wrist=wrist,
            fingertip=tip,
            shoulder_torque=stacked["shoulder_torque"][i],
            fingertip_velocity=fingertip_velocity(
                elbow, tip, arm_state[i, :, 15:18], arm_state[i, :, 18:21]
            ),
            upper_arm_velocity=arm_state[i, :, 9:12],
            lower_arm_velocity=arm_state[i, :, 12:15],
            arm_com=arm_centre_of_mass(subject, elbow, wrist),
        )
        runs.append(Run(i, zone_name, group_name, time, record, float(subject.shoulder_mvt)))
    return runs


#: The per-step info columns a protocol run keeps.
INFO_COLUMNS = ("resting", "hit", "distance", "target_index", "shoulder_torque")


@dataclass(frozen=True)
class Episodes:
    """What :func:`run_episodes` kept of a batch of episodes."""

    dt: float  # s, the control period
    n_steps: int
    #: Per-step info columns, each shaped (episodes, n_steps, ...).
    columns: dict[str, np.ndarray]
    #: The arm part of the observation after each step (positions, segment linear and angular
    #: velocities), shape (episodes, n_steps, 21); None unless asked for.
    arm_state: np.ndarray | None


def run_episodes(
    policy: Policy,
    options: Sequence[dict],
    schedule: Schedule,
    *,
    env_kwargs: dict | None = None,
    seed: int = 0,
    label: str = "",
    progress: bool = True,
    keys: Sequence[str] = INFO_COLUMNS,
    arm: bool = True,
) -> Episodes:
    """One deterministic episode of `schedule` per entry of `options`, all in one batch.

    The set-up every study shares: the environment of `env_kwargs` without the options of
    training episodes (:func:`rl.evaluation_kwargs`), episodes exactly as long as `schedule`,
    reset with `options` (one dict of :meth:`rl.PointingEnv.reset` options per episode, its
    ``"schedule"`` among them) and `seed`, then `policy` stepped on one PyTorch thread.

    Parameters
    ----------
    policy : callable
        ``policy(observations) -> actions`` (deterministic).
    options : sequence of dict
    schedule : rl.Schedule
        Sets the episodes' length.
    env_kwargs : dict, optional
    seed : int
    label : str
        Of the progress bar (nested: shown on a terminal only).
    progress : bool
    keys : sequence of str
        The per-step ``info`` entries kept.
    arm : bool
        Keep the arm part of the observations (:attr:`Episodes.arm_state`).
    """
    env_kwargs = evaluation_kwargs(env_kwargs)
    dt = PointingVectorEnv(1, random_initial_fatigue=False, **env_kwargs).dt
    n_steps = round(schedule.duration / dt)
    envs = PointingVectorEnv(
        len(options), max_episode_steps=n_steps + 1, random_initial_fatigue=False, **env_kwargs
    )
    columns = {k: [] for k in keys}
    arm_states = []
    try:
        obs, _ = envs.reset(seed=seed, options=list(options))
        # A forward pass of a small MLP on a few dozen observations takes microseconds on one
        # thread; torch's intra-op threads on a busy 2-core machine make it milliseconds.
        with torch_threads(1):
            steps = progress_bar(range(n_steps), desc=label, disable=not progress, nested=True)
            for _ in steps:
                obs, _, _, _, info = envs.step(policy(obs.astype(np.float32)))
                if arm:
                    final = info.get("_final_obs")
                    after = (
                        np.where(final[:, None], info["final_obs"], obs)
                        if final is not None
                        else obs
                    )
                    arm_states.append(after[:, :21].copy())
                for key in columns:
                    columns[key].append(np.asarray(info[key]).copy())
    finally:
        envs.close()
    return Episodes(
        dt=dt,
        n_steps=n_steps,
        columns={k: np.stack(v, axis=1) for k, v in columns.items()},
        arm_state=np.stack(arm_states, axis=1).astype(float) if arm else None,
    )
