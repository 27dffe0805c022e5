"""One agent's episode of the evaluation protocol as a video, to watch what a policy does.

The frames are :class:`rl.PointingEnv`'s own renderer (arm, target circle, current target,
fatigue in the title) through :func:`rl.record_episode`, which writes an animated GIF (Pillow)
or an MP4 (where the ``ffmpeg`` executable is on the PATH), in real time.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import rl
from validation.evaluate import EVALUATION_SEED, SUBJECTS_PER_ZONE, evaluation_subjects
from validation.protocol import ZONES, Policy

#: The video formats :func:`rl.write_video` writes.
VIDEO_SUFFIXES = (".gif", ".mp4")
#: Seconds recorded by default: about fifteen targets at the protocol's 1.3 s switch time.
DEFAULT_SECONDS = 20.0


def check_video_path(path: str | Path) -> Path:
    """`path` as a :class:`~pathlib.Path` if a video can be written there, else ValueError.

    Checked before any work: the suffix (``.gif`` or ``.mp4``), ``ffmpeg`` for an MP4, and a
    parent that is a folder (or can become one).
    """
    path = Path(path)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"a video must end in .gif or .mp4, got {path.name!r}")
    if path.suffix.lower() == ".mp4" and shutil.which("ffmpeg") is None:
        raise ValueError(
            "writing .mp4 needs the ffmpeg executable on the PATH (e.g. apt-get install "
            "ffmpeg); name a .gif instead"
        )
    if path.is_dir():
        raise ValueError(f"{path} is a folder; name the video file")
    parent = path.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"cannot write {path}: {parent} is not a folder")
    return path


def record_agent(
    policy: Policy,
    path: str | Path,
    *,
    env_kwargs: dict | None = None,
    zone: str = "shoulder-bent",
    group: str = "G1",
    seconds: float = DEFAULT_SECONDS,
    seed: int = EVALUATION_SEED,
) -> Path:
    """Write the first `seconds` of one evaluation subject's protocol episode to a video.

    The subject is the first of `zone` in the evaluation's population
    (:func:`validation.evaluate.evaluation_subjects` with `seed`), starting rested with the
    arm hanging, as in :func:`validation.evaluate.evaluate`.

    Parameters
    ----------
    policy : callable
        ``policy(observation) -> action`` (deterministic), e.g. :func:`rl.load_policy`'s.
    path : str or Path
        ``.gif`` or ``.mp4``; written atomically.
    env_kwargs : dict, optional
        The policy's environment options (its ``settings.json``).
    zone : str, default "shoulder-bent"
        A key of :data:`validation.protocol.ZONES`.
    group : {"G1", "G2"}
        Rest group of the protocol.
    seconds : float, default 20
        Length of the video (the protocol lasts 290 s; a frame takes tens of milliseconds).
    seed : int
        Seed of the evaluation population and of the environment.

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        For a bad path (:func:`check_video_path`), zone, group or `seconds`.
    """
    path = check_video_path(path)
    if zone not in ZONES:
        raise ValueError(f"unknown zone {zone!r}; known zones: {', '.join(ZONES)}")
    if not (isinstance(seconds, int | float) and 0 < seconds < float("inf")):
        raise ValueError(f"seconds must be positive, got {seconds!r}")
    schedule = rl.Schedule.protocol(group)
    kwargs = rl.evaluation_kwargs(env_kwargs)
    subject = evaluation_subjects(SUBJECTS_PER_ZONE, seed)[zone][0]
    env = rl.PointingEnv(render_mode="rgb_array", random_initial_fatigue=False, **kwargs)
    try:
        steps = max(1, round(min(seconds, schedule.duration) / env.dt))
        options = {
            "anthropometry": subject,
            "zone": ZONES[zone],
            "schedule": schedule,
            "initial_fatigue": "rest",
        }
        return rl.record_episode(env, path, policy, seed=seed, options=options, max_steps=steps)
    finally:
        env.close()
