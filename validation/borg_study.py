"""The Borg CR10 study of Jang et al. (2017), reproduced without people (thesis §5.3).

Four conditions: zone high (H, shoulder height) or low (L, waist height), arm bent, and rest
group G1 [20, 5, 15, 10] s or G2 [5, 10, 20, 15] s between four 60 s pointing periods, switch
time 1.3 s. Per virtual subject and condition, the trained policy performs the task; the
shoulder torque of the simulated motion (RNEA) drives one 3CC-r on ``||T|| / T_max · 100 %``,
and Borg CR10 = slope · M_F.
"""

from __future__ import annotations

import argparse
import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

import threecc
from arm.mocap import fatigue_from_torque
from rl import Schedule
from validation.protocol import (
    CONDITIONS,
    ZONES,
    Policy,
    draw_subjects,
    run_protocol,
)

#: Jang et al.'s 24 participants: 22 male, 2 female (REFERENCES.md §5).
N_MALE, N_FEMALE = 22, 2
STUDY_SEED = 2017
BORG_SLOPE = 0.3


def borg_from_torque(t, torque, t_max: float, params: threecc.Params, slope: float = BORG_SLOPE):
    """Borg CR10 over time from a shoulder torque series: the pipeline of the study.

    :func:`arm.mocap.fatigue_from_torque`, the same pipeline as for recorded motion.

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


def pointing_period_ends(schedule: Schedule) -> np.ndarray:
    """Times (s from the start) at which each pointing period of `schedule` ends."""
    ends, clock = [], 0.0
    for k, pointing in enumerate(schedule.pointing):
        clock += pointing
        ends.append(clock)
        if k < len(schedule.rests):
            clock += schedule.rests[k]
    return np.array(ends)


@dataclass(frozen=True)
class ConditionResult:
    """Borg CR10 of every subject over time in one condition."""

    condition: str
    time: np.ndarray  # (n,) s, from the start of the protocol
    borg: np.ndarray  # (subjects, n)
    period_ends: np.ndarray  # (4,) s

    def at_period_ends(self) -> np.ndarray:
        """Borg of every subject at the end of each pointing period, shape (subjects, 4)."""
        index = np.searchsorted(self.time, self.period_ends - 1e-9)
        return self.borg[:, np.minimum(index, self.time.size - 1)]


def run_condition(
    policy: Policy,
    condition: str,
    subjects,
    *,
    env_kwargs: dict | None = None,
    params: threecc.Params | None = None,
    slope: float = BORG_SLOPE,
    seed: int = STUDY_SEED,
    progress: bool = True,
) -> ConditionResult:
    """Simulate every subject in `condition` and turn their shoulder torque into Borg CR10."""
    if condition not in CONDITIONS:
        raise ValueError(f"unknown condition {condition!r}; known: {', '.join(CONDITIONS)}")
    params = threecc.Params.preset("cheema2020") if params is None else params
    zone, group = CONDITIONS[condition]
    runs = run_protocol(
        policy, subjects, zone, group, env_kwargs=env_kwargs, seed=seed, progress=progress
    )
    # The first sample is the rested start; torques act from each step's start to its end.
    time = np.concatenate([[0.0], runs[0].time])
    ratings = []
    for run in runs:
        torque = np.vstack([run.record.shoulder_torque, run.record.shoulder_torque[-1:]])
        _, rating = borg_from_torque(time, torque, run.shoulder_mvt, params, slope)
        ratings.append(rating)
    schedule = Schedule.protocol(group)
    return ConditionResult(condition, time, np.array(ratings), pointing_period_ends(schedule))


@dataclass(frozen=True)
class BorgStudy:
    results: dict[str, ConditionResult]

    def table(self) -> list[dict]:
        """Rows ``condition, period, borg_mean, borg_min, borg_max`` over subjects."""
        rows = []
        for name, result in self.results.items():
            values = result.at_period_ends()
            for k in range(values.shape[1]):
                column = values[:, k]
                rows.append(
                    {
                        "condition": name,
                        "period": k + 1,
                        "borg_mean": float(column.mean()),
                        "borg_min": float(column.min()),
                        "borg_max": float(column.max()),
                    }
                )
        return rows

    def checks(self) -> dict[str, bool]:
        """The thesis's expected orderings, on the mean Borg at the end of the last period."""
        final = {name: float(r.at_period_ends()[:, -1].mean()) for name, r in self.results.items()}
        checks = {}
        for group in ("G1", "G2"):
            if {f"H-{group}", f"L-{group}"} <= set(final):
                checks[f"H more fatiguing than L ({group})"] = (
                    final[f"H-{group}"] > final[f"L-{group}"]
                )
        for zone in ("H", "L"):
            if {f"{zone}-G1", f"{zone}-G2"} <= set(final):
                checks[f"G1 less fatiguing than G2 ({zone})"] = (
                    final[f"{zone}-G1"] < final[f"{zone}-G2"]
                )
        return checks


def run_study(
    policy: Policy,
    *,
    conditions=tuple(CONDITIONS),
    n_male: int = N_MALE,
    n_female: int = N_FEMALE,
    seed: int = STUDY_SEED,
    env_kwargs: dict | None = None,
    params: threecc.Params | None = None,
    slope: float = BORG_SLOPE,
    progress: bool = True,
) -> BorgStudy:
    """The whole study: the same seeded subjects in every condition."""
    subjects = draw_subjects(n_male, n_female, seed)
    results = {}
    for condition in tqdm(conditions, desc="Borg study", disable=not progress):
        results[condition] = run_condition(
            policy,
            condition,
            subjects,
            env_kwargs=env_kwargs,
            params=params,
            slope=slope,
            seed=seed,
            progress=progress,
        )
    return BorgStudy(results)


def read_ground_truth(path: str | Path) -> list[dict]:
    """Observed ratings: CSV with ``condition, period, borg_mean[, borg_min, borg_max]``.

    Raises
    ------
    ValueError
        If the file is missing, a column is missing, a condition or period is unknown, or a
        value is not a number (the message names the row and column).
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"ground-truth file not found: {path}")
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        columns = set(reader.fieldnames or [])
        missing = {"condition", "period", "borg_mean"} - columns
        if missing:
            raise ValueError(f"{path}: missing column(s) {', '.join(sorted(missing))}")
        rows = []
        for line, row in enumerate(reader, start=2):
            if row["condition"] not in CONDITIONS:
                raise ValueError(
                    f"{path} row {line}: unknown condition {row['condition']!r}; "
                    f"known: {', '.join(CONDITIONS)}"
                )
            parsed = {"condition": row["condition"]}
            for column in ("period", "borg_mean", "borg_min", "borg_max"):
                if column not in columns or row[column] in ("", None):
                    continue
                try:
                    parsed[column] = float(row[column])
                except ValueError:
                    raise ValueError(
                        f"{path} row {line}, column {column}: not a number: {row[column]!r}"
                    ) from None
            if parsed["period"] not in (1, 2, 3, 4):
                raise ValueError(f"{path} row {line}: period must be 1 to 4")
            parsed["period"] = int(parsed["period"])
            rows.append(parsed)
    if not rows:
        raise ValueError(f"{path}: no ratings")
    return rows


def rmse(study_rows: list[dict], truth: list[dict]) -> dict[str, float]:
    """RMSE of the predicted mean Borg to the observed means, per condition and ``"all"``."""
    predicted = {(r["condition"], r["period"]): r["borg_mean"] for r in study_rows}
    errors: dict[str, list[float]] = {}
    for row in truth:
        key = (row["condition"], row["period"])
        if key in predicted:
            errors.setdefault(row["condition"], []).append(predicted[key] - row["borg_mean"])
    if not errors:
        raise ValueError("the ground truth shares no condition and period with the study")
    out = {c: float(np.sqrt(np.mean(np.square(e)))) for c, e in errors.items()}
    out["all"] = float(np.sqrt(np.mean(np.square([x for e in errors.values() for x in e]))))
    return out


def plot_study(study: BorgStudy, truth: list[dict] | None = None):
    """Fig. 5.4: per condition, the band of subjects' Borg CR10 over time and their mean."""
    import matplotlib.pyplot as plt

    names = list(study.results)
    fig, axes = plt.subplots(
        1,
        len(names),
        figsize=(3.2 * len(names), 3.4),
        sharey=True,
        layout="constrained",
        squeeze=False,
    )
    top = max(float(r.borg.max()) for r in study.results.values())
    for ax, name in zip(axes[0], names, strict=True):
        result = study.results[name]
        ax.fill_between(
            result.time,
            result.borg.min(0),
            result.borg.max(0),
            alpha=0.3,
            color="tab:blue",
            lw=0,
            label="range over subjects",
        )
        ax.plot(result.time, result.borg.mean(0), color="tab:blue", label="mean prediction")
        ends = result.at_period_ends().mean(0)
        ax.plot(result.period_ends, ends, "o", color="tab:blue", ms=4)
        for row in truth or []:
            if row["condition"] == name:
                x = result.period_ends[row["period"] - 1]
                low = row["borg_mean"] - row.get("borg_min", row["borg_mean"])
                high = row.get("borg_max", row["borg_mean"]) - row["borg_mean"]
                ax.errorbar(
                    x,
                    row["borg_mean"],
                    yerr=[[low], [high]],
                    fmt="s",
                    color="k",
                    ms=4,
                    capsize=3,
                    label="observed" if row["period"] == 1 else None,
                )
        ax.set(title=name, xlabel="time (s)", ylim=(0, max(1.0, 1.1 * top)))
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("Borg CR10")
    axes[0, 0].legend(fontsize="small", loc="upper left")
    return fig


def add_parser(commands) -> None:
    parser = commands.add_parser("borg-study", help="predict Borg CR10 in Jang et al.'s conditions")
    from validation.cli import add_policy_argument

    add_policy_argument(parser)
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    parser.add_argument(
        "--ground-truth", type=Path, help="CSV: condition, period, borg_mean[, borg_min, borg_max]"
    )
    parser.add_argument(
        "--conditions",
        default=",".join(CONDITIONS),
        help=f"comma-separated subset of {', '.join(CONDITIONS)}",
    )
    parser.add_argument(
        "--subjects",
        default=f"{N_MALE},{N_FEMALE}",
        help="male,female virtual subjects (default 22,2)",
    )
    parser.add_argument("--seed", type=int, default=STUDY_SEED, help="seed of the subjects")
    parser.add_argument(
        "--recording",
        type=Path,
        default=None,
        help="Jang et al. Kinect recording to compare with (default: the shipped "
        "../shared/data copy if present)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.set_defaults(run=_command)


def _command(args: argparse.Namespace) -> int:
    from threecc._io import save_figure
    from validation.cli import UsageError, load_policy_or_fail, write_csv

    conditions = [c.strip() for c in args.conditions.split(",") if c.strip()]
    unknown = [c for c in conditions if c not in CONDITIONS]
    if unknown or not conditions:
        raise UsageError(
            f"unknown condition {unknown[0] if unknown else ''!r}; known: {', '.join(CONDITIONS)}"
        )
    try:
        n_male, n_female = (int(x) for x in args.subjects.split(","))
        if n_male < 0 or n_female < 0 or n_male + n_female == 0:
            raise ValueError
    except ValueError:
        raise UsageError(
            f"--subjects must be 'male,female' counts, got {args.subjects!r}"
        ) from None
    try:
        truth = read_ground_truth(args.ground_truth) if args.ground_truth else None
    except ValueError as error:
        raise UsageError(str(error)) from None
    policy, env_kwargs = load_policy_or_fail(args.policy)
    import matplotlib

    matplotlib.use("Agg")
    study = run_study(
        policy,
        conditions=conditions,
        n_male=n_male,
        n_female=n_female,
        seed=args.seed,
        env_kwargs=env_kwargs,
        progress=not args.quiet,
    )
    rows = study.table()
    print(format_table(rows))
    written = [write_csv(args.out / "borg_study.csv", rows)]
    checks = study.checks()
    for name, ok in checks.items():
        print(f"{'PASS' if ok else 'FAIL'}: {name}")
    errors = None
    if truth is not None:
        try:
            errors = rmse(rows, truth)
        except ValueError as error:
            raise UsageError(str(error)) from None
        print("RMSE to the observed means: " + ", ".join(f"{k} {v:.2f}" for k, v in errors.items()))
        written.append(
            write_csv(
                args.out / "borg_rmse.csv", [{"condition": k, "rmse": v} for k, v in errors.items()]
            )
        )
    written.append(save_figure(plot_study(study, truth), args.out / "borg_study.png", dpi=120))
    comparison = None
    recording = args.recording or default_recording()
    if recording is None:
        print(
            "no Jang et al. recording found (../shared/data/jang2017_kinect or --recording): "
            "skipping the recorded-vs-simulated comparison"
        )
    elif not Path(recording).is_file():
        raise UsageError(f"recording not found: {recording}")
    else:
        from validation.recorded import compare_with_recording

        comparison = compare_with_recording(
            policy, recording, env_kwargs=env_kwargs, progress=not args.quiet
        )
        written.append(
            save_figure(comparison.figure(), args.out / "recorded_vs_simulated.png", dpi=120)
        )
    from validation.report import write_report

    written.append(
        write_report(
            args.out / "report.md",
            study,
            rows,
            checks,
            errors,
            comparison,
            [p.name for p in written],
        )
    )
    for path in written:
        print(f"wrote {path}")
    return 0


def default_recording() -> Path | None:
    """Jang et al.'s Kinect recording in ``../shared/data/jang2017_kinect`` beside the
    checkout, or None where it is not there (an installed package has no such folder)."""
    path = (
        Path(__file__).resolve().parents[2]
        / "shared"
        / "data"
        / "jang2017_kinect"
        / "KinectSkeletonData.dat"
    )
    return path if path.exists() else None


def format_table(rows: list[dict]) -> str:
    lines = [
        "Predicted Borg CR10 at the end of each pointing period (over subjects)",
        f"{'condition':<10}{'period':>7}{'mean':>8}{'min':>8}{'max':>8}",
    ]
    lines += [
        f"{r['condition']:<10}{r['period']:>7d}{r['borg_mean']:>8.2f}{r['borg_min']:>8.2f}"
        f"{r['borg_max']:>8.2f}"
        for r in rows
    ]
    return "\n".join(lines)


__all__ = [
    "CONDITIONS",
    "ZONES",
    "BorgStudy",
    "ConditionResult",
    "borg_from_torque",
    "plot_study",
    "pointing_period_ends",
    "read_ground_truth",
    "rmse",
    "run_condition",
    "run_study",
]
