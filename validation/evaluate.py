"""Evaluate a trained policy on the thesis's protocol in the four interaction zones (§5.2).

20 virtual subjects, 5 per zone, drawn with a fixed seed so that every model meets the same
people; each runs the protocol (switch time 1.3 s, four 60 s pointing periods, rests
[20, 5, 15, 10] s) deterministically, from rest with the arm hanging.

Naturalness uses the thesis's definitions (:mod:`validation.metrics`); its resting-stillness
term ``v_A`` is relative to the largest resting segment speed over the set compared, which for
one evaluation is all its subjects in every zone (or a ``v_max`` given by the caller, e.g. the
largest over a sweep). :attr:`Evaluation.v_max` says which was used.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rl import PointingVectorEnv
from validation.metrics import Summary, rest_speeds, summarize
from validation.protocol import ZONES, Policy, draw_subjects, run_protocol

#: Seed of the evaluation population, shared by every model evaluated.
EVALUATION_SEED = 2020
SUBJECTS_PER_ZONE = 5


@dataclass(frozen=True)
class Evaluation:
    """Measures per zone and over all subjects (medians over agents, pooled hit rate)."""

    zones: dict[str, Summary]
    overall: Summary

    @property
    def v_max(self) -> float:
        """The normaliser of ``v_A`` used in every zone, m/s."""
        return self.overall.v_max

    def rows(self) -> list[dict[str, float | str]]:
        """Table rows, one per zone and one ``"all"``."""
        items = [*self.zones.items(), ("all", self.overall)]
        return [{"zone": name, **summary.as_dict()} for name, summary in items]


def evaluation_subjects(per_zone: int = SUBJECTS_PER_ZONE, seed: int = EVALUATION_SEED):
    """``{zone: subjects}``: the thesis's population (11 male to 1 female), `per_zone` each."""
    total = per_zone * len(ZONES)
    n_female = max(1, round(total / 12)) if total >= 4 else 0
    subjects = draw_subjects(total - n_female, n_female, seed)
    order = np.random.default_rng(seed + 1).permutation(total)
    return {
        zone: [subjects[j] for j in order[k * per_zone : (k + 1) * per_zone]]
        for k, zone in enumerate(ZONES)
    }


def evaluate(
    policy: Policy,
    *,
    env_kwargs: dict | None = None,
    per_zone: int = SUBJECTS_PER_ZONE,
    seed: int = EVALUATION_SEED,
    group: str = "G1",
    progress: bool = True,
    v_max: float | None = None,
) -> Evaluation:
    """Run `policy` on the protocol in every zone and summarise the thesis's measures.

    Parameters
    ----------
    policy : callable
        ``policy(observations[N, 26]) -> actions[N, 4]`` (deterministic).
    env_kwargs : dict, optional
        The environment's keyword arguments the policy was trained with (``dt``, ...).
    per_zone : int
        Subjects per zone (the thesis: 5).
    seed : int
        Seed of the subjects.
    group : {"G1", "G2"}
        Rest group of the schedule.
    progress : bool
    v_max : float, optional
        Normaliser of ``v_A``, m/s (thesis eq. 5.6): the largest resting ``v_UA + v_LA``
        over every model and agent compared. Default: the largest over this evaluation's
        subjects.

    Returns
    -------
    Evaluation
    """
    if per_zone < 1:
        raise ValueError(f"per_zone must be >= 1, got {per_zone}")
    check_env_kwargs(env_kwargs)
    groups = evaluation_subjects(per_zone, seed)
    by_zone = {
        zone: [
            r.record
            for r in run_protocol(
                policy, subjects, zone, group, env_kwargs=env_kwargs, seed=seed, progress=progress
            )
        ]
        for zone, subjects in groups.items()
    }
    records = [r for zone_records in by_zone.values() for r in zone_records]
    if v_max is None:
        v_max = float(rest_speeds(records).max())
    zones = {zone: summarize(rs, v_max=v_max) for zone, rs in by_zone.items()}
    return Evaluation(zones=zones, overall=summarize(records, v_max=v_max))


def check_env_kwargs(env_kwargs: dict | None) -> None:
    """Raise :class:`ValueError` unless the pointing environment accepts `env_kwargs`.

    Builds one environment (no episode is run), so a misspelt option fails before any work.
    """
    if env_kwargs is None:
        return
    if not (isinstance(env_kwargs, dict) and all(isinstance(k, str) for k in env_kwargs)):
        raise ValueError(f"env_kwargs must be a dict of options, got {env_kwargs!r}")
    try:
        PointingVectorEnv(1, **env_kwargs)
    except TypeError as error:  # an unknown option: the environment names it
        raise ValueError(f"env_kwargs {env_kwargs}: {error}") from None


def policy_env_kwargs(policy_path: str | Path) -> dict:
    """The environment keyword arguments a policy was trained with, from its ``settings.json``.

    Looks in the run folder (or beside the policy file); ``{}`` if there is none. The file is
    read as JSON data.

    Raises
    ------
    ValueError
        If ``settings.json`` is not JSON, not an object, or its ``env_kwargs`` not an object.
    """
    path = Path(policy_path)
    folder = path if path.is_dir() else path.parent
    settings = folder / "settings.json"
    if not settings.exists():
        return {}
    try:
        saved = json.loads(settings.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"cannot read {settings}: {error}") from None
    if not isinstance(saved, dict):
        raise ValueError(
            f"{settings} must hold a JSON object of training settings, got a {type(saved).__name__}"
        )
    env_kwargs = saved.get("env_kwargs", {})
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"{settings}: env_kwargs must be a JSON object, got {env_kwargs!r}")
    return dict(env_kwargs)


def format_evaluation(evaluation: Evaluation) -> str:
    header = (
        f"{'zone':<18}{'agents':>7}{'distance m':>12}{'time s':>9}{'hit rate':>10}"
        f"{'d_E':>7}{'phi_E':>7}{'phi_A':>7}{'v_A':>7}{'eta':>7}"
    )
    lines = [header, "-" * len(header)]
    for row in evaluation.rows():
        lines.append(
            f"{row['zone']:<18}{row['n_agents']:>7d}{row['distance']:>12.3f}"
            f"{row['time_to_reach']:>9.2f}{row['hit_rate']:>10.2f}{row['d_E']:>7.2f}"
            f"{row['phi_E']:>7.2f}{row['phi_A']:>7.2f}{row['v_A']:>7.2f}"
            f"{row['naturalness']:>7.2f}"
        )
    lines.append(
        f"v_A = resting (v_UA + v_LA) / v_max with v_max = {evaluation.v_max:.4g} m/s "
        "(thesis eq. 5.6: the largest over the set compared)"
    )
    return "\n".join(lines)
