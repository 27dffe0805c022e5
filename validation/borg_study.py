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
import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

import threecc
from arm import Anthropometry
from arm.population import JANG_PARTICIPANT
from rl import Schedule
from rl.progress import is_terminal, progress_bar
from threecc import BORG_ANCHORS
from threecc.checks import in_range, positive
from threecc.command_line import UsageError, check_output_folder
from validation import borg_scale
from validation.command_line import add_policy_argument, load_policy_or_fail
from validation.protocol import (
    BORG_SLOPE,
    CONDITIONS,
    SHIPPED_POLICY,
    ZONES,
    Policy,
    borg_from_torque,
    draw_subjects,
    run_protocol,
)
from validation.recorded import compare_with_recording, default_recording, read_recorded_task
from validation.report import Report, csv_text, png_bytes, write_file_set

#: Jang et al.'s 24 participants: 22 male, 2 female (REFERENCES.md §5).
N_MALE, N_FEMALE = 22, 2
STUDY_SEED = 2017


def pointing_period_ends(schedule: Schedule) -> np.ndarray:
    """Times (s from the start) at which each pointing period of `schedule` ends."""
    ends, clock = [], 0.0
    for k, pointing in enumerate(schedule.pointing):
        clock += pointing
        ends.append(clock)
        if k < len(schedule.rests):
            clock += schedule.rests[k]
    return np.array(ends)


def steady_load_ratings(
    group: str | Schedule,
    pointing_load: float,
    rest_load: float = 0.0,
    *,
    params: threecc.Params | None = None,
    slope: float = BORG_SLOPE,
    dt: float = 0.05,
) -> np.ndarray:
    """Borg CR10 at the end of each pointing period for a load held steady, without an agent.

    The fatigue model's own answer to the rest groups' question: one 3CC-r (exact) on
    `pointing_load` while pointing and `rest_load` while resting, rated ``slope · M_F`` as in
    the study. Whatever an agent does, its ratings order the groups like these when it
    loads its shoulder alike in both.

    Parameters
    ----------
    group : {"G1", "G2"} or rl.Schedule
    pointing_load, rest_load : float
        %MVC, in [0, 100].
    params : threecc.Params, optional
        Default the thesis's (``"cheema2020"``), the study's.
    slope : float
        Borg units per %MVC of M_F.
    dt : float
        Sampling of the load, s; the periods' ends must lie on it.

    Returns
    -------
    ndarray, shape (periods,)

    Raises
    ------
    ValueError
        For a load outside [0, 100], an unknown group or a `dt` the periods do not fit.
    """
    schedule = Schedule.protocol(group) if isinstance(group, str) else Schedule.coerce(group)
    pointing_load = in_range(pointing_load, "pointing_load", 0.0, 100.0, "%MVC")
    rest_load = in_range(rest_load, "rest_load", 0.0, 100.0, "%MVC")
    dt = positive(dt, "dt")
    params = threecc.Params.preset("cheema2020") if params is None else params
    durations = [
        d for k, p in enumerate(schedule.pointing) for d in (p, *schedule.rests[k : k + 1])
    ]
    steps = [round(d / dt) for d in durations]
    if any(
        not math.isclose(n * dt, d, rel_tol=1e-9, abs_tol=1e-9)
        for n, d in zip(steps, durations, strict=True)
    ):
        raise ValueError(f"dt = {dt} s does not divide the periods {durations}")
    load = np.concatenate(
        [np.full(n, pointing_load if k % 2 == 0 else rest_load) for k, n in enumerate(steps)]
    )
    t = dt * np.arange(load.size + 1)
    # The study's own pipeline: a load in %MVC is the torque of a shoulder whose MVT is 100.
    _, rating = borg_from_torque(t, np.append(load, load[-1]), 100.0, params, slope)
    ends = np.cumsum(steps)[0::2]
    return rating[ends]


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


def spread(values) -> dict[str, float]:
    """Mean, standard deviation and 95 % confidence interval of the mean over subjects.

    The interval is Student's t: ``mean ± t(0.975, n - 1) · SD / sqrt(n)`` with the sample
    SD (``ddof=1``); SD and interval are NaN for a single subject.

    Returns
    -------
    dict
        ``borg_mean, borg_sd, borg_ci_low, borg_ci_high, borg_min, borg_max``.
    """
    values = np.asarray(values, float)
    if values.size == 0:
        raise ValueError("no values")
    low, high = t_interval(values)
    return {
        "borg_mean": float(values.mean()),
        "borg_sd": float(values.std(ddof=1)) if values.size > 1 else math.nan,
        "borg_ci_low": low,
        "borg_ci_high": high,
        "borg_min": float(values.min()),
        "borg_max": float(values.max()),
    }


def t_interval(values, level: float = 0.95) -> tuple[float, float]:
    """Student-t interval of the mean of `values`: ``mean ± t((1 + level) / 2, n - 1) · SD /
    sqrt(n)`` with the sample SD (``ddof=1``); NaN for fewer than two values."""
    values = np.asarray(values, dtype=float)
    if values.size < 2:
        return (math.nan, math.nan)
    half = stats.t.ppf(0.5 + 0.5 * level, values.size - 1) * values.std(ddof=1)
    half /= math.sqrt(values.size)
    mean = float(values.mean())
    return float(mean - half), float(mean + half)


#: The columns of :meth:`BorgStudy.table` that hold Borg CR10 values.
BORG_COLUMNS = ("borg_mean", "borg_ci_low", "borg_ci_high", "borg_min", "borg_max")


def borg_cell_flag(column: str, value) -> str | None:
    """A table's cell flag: "beyond the scale" for a Borg value above 10 (not for SDs)."""
    return borg_scale.flag(value) if column in BORG_COLUMNS else None


@dataclass(frozen=True)
class BorgStudy:
    results: dict[str, ConditionResult]

    def table(self) -> list[dict]:
        """One row per condition and pointing period: Borg CR10 at the period's end over subjects.

        Columns ``condition, period, time_s`` (the period's end), then :func:`spread`'s
        ``borg_mean, borg_sd, borg_ci_low, borg_ci_high, borg_min, borg_max``, and
        ``n_beyond_scale``, the subjects whose rating lies above 10.
        """
        rows = []
        for name, result in self.results.items():
            values = result.at_period_ends()
            for k in range(values.shape[1]):
                column = values[:, k]
                rows.append(
                    {
                        "condition": name,
                        "period": k + 1,
                        "time_s": float(result.period_ends[k]),
                        **spread(column),
                        "n_beyond_scale": int(np.sum(borg_scale.is_beyond(column))),
                    }
                )
        return rows

    def expectations(self) -> list[dict]:
        """The thesis's expected orderings, on the mean Borg at the end of the last period.

        Returns
        -------
        list of dict
            ``expectation`` (its name), ``more`` and ``less`` (the conditions expected to be
            more and less fatiguing), their means ``more_mean`` and ``less_mean``, and
            ``passed``. Only the orderings whose two conditions were run.
        """
        final = {name: float(r.at_period_ends()[:, -1].mean()) for name, r in self.results.items()}
        pairs = [
            (f"H more fatiguing than L ({group})", f"H-{group}", f"L-{group}")
            for group in ("G1", "G2")
        ] + [
            (f"G1 less fatiguing than G2 ({zone})", f"{zone}-G2", f"{zone}-G1")
            for zone in ("H", "L")
        ]
        return [
            {
                "expectation": name,
                "more": more,
                "less": less,
                "more_mean": final[more],
                "less_mean": final[less],
                "passed": final[more] > final[less],
            }
            for name, more, less in pairs
            if {more, less} <= set(final)
        ]

    def checks(self) -> dict[str, bool]:
        """``{expectation: passed}`` of :meth:`expectations`."""
        return {row["expectation"]: row["passed"] for row in self.expectations()}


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
    # The rollouts' own bars nest inside this one: on a terminal only (rl.progress).
    nested = progress and is_terminal()
    for condition in progress_bar(conditions, desc="Borg study", disable=not progress):
        results[condition] = run_condition(
            policy,
            condition,
            subjects,
            env_kwargs=env_kwargs,
            params=params,
            slope=slope,
            seed=seed,
            progress=nested,
        )
    return BorgStudy(results)


def read_ground_truth(path: str | Path) -> list[dict]:
    """Observed ratings: CSV with ``condition, period, borg_mean[, borg_min, borg_max]``.

    Raises
    ------
    ValueError
        If the file is missing, a column is missing, a condition or period is unknown, or a
        value is not a finite number (the message names the row and column). A UTF-8 byte
        order mark (as spreadsheet programs write) is skipped.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"ground-truth file not found: {path}")
    with path.open(newline="", encoding="utf-8-sig") as f:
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
                if not math.isfinite(parsed[column]):
                    raise ValueError(
                        f"{path} row {line}, column {column}: must be finite, got {row[column]!r}"
                    )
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
        borg_scale.shade_beyond(ax, label=ax is axes[0, 0])
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("Borg CR10")
    axes[0, 0].legend(fontsize="small", loc="lower right")
    return fig


def add_parser(commands) -> None:
    parser = commands.add_parser(
        "borg-study",
        help="predict Borg CR10 in Jang et al.'s conditions",
        description="Predict Borg CR10 in Jang et al.'s four conditions with virtual subjects, "
        "beside the recorded person. Writes borg_study.csv, borg_study.png, "
        "recorded_vs_simulated.png, report.html (self-contained: figures embedded) and "
        "report.md (and borg_rmse.csv with --ground-truth) into --out, all or none; inputs are "
        "checked before the work.",
    )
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
        help="Jang et al. Kinect recording to compare with (default: the copy shipped with "
        "the package)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.set_defaults(run=_command)


def _command(args: argparse.Namespace) -> int:
    # Every input is checked before the minutes of simulation, and nothing is written until
    # everything is computed: a bad input or a failure leaves --out as it was.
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
    check_output_folder(args.out)
    try:
        truth = read_ground_truth(args.ground_truth) if args.ground_truth else None
    except ValueError as error:
        raise UsageError(str(error)) from None
    recording = args.recording or default_recording()
    task = None
    if recording is not None:
        try:
            task = read_recorded_task(recording)
        except (ValueError, OSError) as error:
            raise UsageError(f"cannot use the recording: {error}") from None
    policy, env_kwargs = load_policy_or_fail(args.policy)
    provenance = policy_provenance(args.policy)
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
    errors = None
    if truth is not None:
        try:
            errors = rmse(rows, truth)
        except ValueError as error:
            raise UsageError(str(error)) from None
    comparison = None
    if task is None:
        print(
            "no Jang et al. recording found (not installed with the package; give --recording): "
            "skipping the recorded-vs-simulated comparison"
        )
    else:
        comparison = compare_with_recording(
            policy, task, env_kwargs=env_kwargs, progress=not args.quiet and is_terminal()
        )

    files = {"borg_study.csv": csv_text(rows)}
    if errors is not None:
        files["borg_rmse.csv"] = csv_text([{"condition": k, "rmse": v} for k, v in errors.items()])
    figures = {"borg_study.png": png_bytes(plot_study(study, truth))}
    if comparison is not None:
        figures["recorded_vs_simulated.png"] = png_bytes(comparison.figure())
    files |= figures
    report = study_report(
        study,
        rows,
        errors,
        comparison,
        figures,
        policy=provenance,
        subjects=(n_male, n_female, args.seed),
        recording=recording,
        outputs=[*files, "report.html", "report.md"],
    )
    files["report.html"] = report.html()
    files["report.md"] = report.markdown()
    try:
        written = write_file_set(args.out, files)
    except (OSError, ValueError) as error:
        raise UsageError(f"cannot write the results into {args.out}: {error}") from None

    print(format_table(rows))
    for row in study.expectations():
        print(f"{'PASS' if row['passed'] else 'FAIL'}: {row['expectation']}")
    if errors is not None:
        print("RMSE to the observed means: " + ", ".join(f"{k} {v:.2f}" for k, v in errors.items()))
    if comparison is not None:
        print(
            f"recorded person: final Borg CR10 {borg_scale.describe(comparison.recorded_borg[-1])}"
        )
        for agent in comparison.agents:
            print(f"{agent.label}: final Borg CR10 {borg_scale.describe(agent.borg[-1])}")
    for path in written:
        print(f"wrote {path}")
    return 0


def _height(height: float) -> str:
    """A height relative to the shoulder joint, in words."""
    if abs(height) < 0.005:
        return "at the height of the shoulder joint"
    return f"{abs(height):.2f} m {'above' if height > 0 else 'below'} the shoulder joint"


def policy_provenance(path: str | Path) -> dict[str, str]:
    """What identifies a policy: its file and SHA-256, and its run's record where there is one.

    Reads ``run.json`` and ``settings.json`` of the run folder (or beside the policy file) as
    JSON, never as code; a missing or unreadable record is said so, not an error.

    Returns
    -------
    dict
        ``{what: text}`` in reading order, e.g. ``"trained at revision"``.
    """
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    weights = next(
        (f for f in (folder / "policy.pt", folder / "checkpoint.pt") if f.is_file()), None
    )
    if path.is_file():
        weights = path
    shipped = path.resolve() == SHIPPED_POLICY.resolve()
    out = {"policy": f"{path}" + (" (the policy shipped with the package)" if shipped else "")}
    if weights is not None:
        digest = hashlib.sha256(weights.read_bytes()).hexdigest()
        out["policy file"] = f"{weights.name}, SHA-256 {digest}"

    def record(name: str) -> dict:
        try:
            value = json.loads((folder / name).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return {}
        return value if isinstance(value, dict) else {}

    run, settings = record("run.json"), record("settings.json")
    if not run:
        out["run record"] = f"none (no readable run.json in {folder})"
    else:
        revision = str(run.get("git_revision", "unknown"))
        if run.get("git_dirty"):
            revision += " with uncommitted changes"
        out["trained at revision"] = revision
        if isinstance(run.get("command"), list):
            out["training command"] = " ".join(str(word) for word in run["command"])
        for key, label in (("seed", "training seed"), ("started", "training started")):
            if key in run:
                out[label] = str(run[key])
        if run.get("resumed"):
            out["resumed"] = f"{len(run['resumed'])} time(s)"
        versions = [f"{k} {run[k]}" for k in ("python", "numpy", "torch", "gymnasium") if k in run]
        if versions:
            out["trained with"] = ", ".join(versions)
    if "total_steps" in settings:
        out["training steps"] = f"{settings['total_steps']:,}"
    if isinstance(settings.get("env_kwargs"), dict):
        out["environment options"] = json.dumps(settings["env_kwargs"], sort_keys=True)
    return out


def study_report(
    study: BorgStudy,
    rows: list[dict],
    errors: dict[str, float] | None,
    comparison,
    figures: dict[str, bytes],
    *,
    policy: dict[str, str],
    subjects: tuple[int, int, int],
    recording: Path | None,
    outputs: list[str],
):
    """The study's report (:class:`validation.report.Report`): codes defined, the policy
    named, the ratings with their spread, the checks, the figures embedded.

    Parameters
    ----------
    study : BorgStudy
    rows : list of dict
        ``study.table()``.
    errors : dict, optional
        RMSE to the observed ratings (:func:`rmse`), or None.
    comparison : validation.recorded.RecordedComparison, optional
    figures : dict
        ``{"borg_study.png": png, "recorded_vs_simulated.png": png}`` (the second optional).
    policy : dict
        :func:`policy_provenance`.
    subjects : (int, int, int)
        Male and female subjects, and their seed.
    recording : Path, optional
        The recording of `comparison`.
    outputs : list of str
        The files written beside the report.
    """
    n_male, n_female, seed = subjects
    describe = borg_scale.describe
    report = Report("In-silico Borg CR10 study")
    report.paragraph(
        "Jang et al.'s (2017) four conditions reproduced without people: virtual subjects drawn "
        "from the thesis's agent distribution perform the pointing task with the trained policy; "
        "the shoulder torque of their simulated motion (inverse dynamics) drives one 3CC-r "
        "fatigue model (the thesis's parameters) on the load ||T|| / T_max · 100 %MVC, and "
        f"Borg CR10 = {BORG_SLOPE:g} · M_F."
    )
    report.heading("Definitions")
    high, low = ZONES["shoulder-bent"], ZONES["waist-bent"]
    g1, g2 = Schedule.protocol("G1"), Schedule.protocol("G2")

    def seconds(values) -> str:
        return "[" + ", ".join(f"{v:g}" for v in values) + "] s"

    anchors = ", ".join(f"{k:g} {v}" for k, v in BORG_ANCHORS.items())
    report.definitions(
        [
            (
                "H",
                f"targets high, at shoulder height: the target circle's centre "
                f"{_height(high.height)}, {high.distance:.2f} m in front (arm bent)",
            ),
            (
                "L",
                f"targets low, at waist height: the circle's centre {_height(low.height)}, "
                f"{low.distance:.2f} m in front (arm bent)",
            ),
            ("G1", f"rest group 1: rests of {seconds(g1.rests)} after the pointing periods"),
            ("G2", f"rest group 2: rests of {seconds(g2.rests)} after the pointing periods"),
            (
                "H-G1, H-G2, L-G1, L-G2",
                "the four conditions: zone, then rest group (Jang et al. 2017; the thesis §5.3)",
            ),
            (
                "period",
                f"the k-th of four {g1.pointing[0]:g} s pointing periods (a new target every "
                f"{g1.switch_time:g} s); a rating is taken at the period's end, time_s seconds "
                "after the start",
            ),
            (
                "Borg CR10",
                f"perceived exertion, 0 to {borg_scale.SCALE_MAX:g}: {anchors}. The model's "
                f"estimate has no such end; a value above {borg_scale.SCALE_MAX:g} is marked "
                f"'{borg_scale.BEYOND}': it is not a rating a person could give, but a sign "
                "that the model or the policy is outside its range",
            ),
            (
                "borg_mean, borg_sd",
                "mean and sample standard deviation over the subjects",
            ),
            (
                "borg_ci_low, borg_ci_high",
                "95 % confidence interval of the mean over the subjects (Student's t)",
            ),
            ("borg_min, borg_max", "the lowest and highest subject"),
            ("n_beyond_scale", f"subjects whose rating lies above {borg_scale.SCALE_MAX:g}"),
        ]
    )
    report.heading("Policy")
    report.definitions(policy)
    report.heading("Subjects")
    report.paragraph(
        f"{n_male + n_female} virtual subjects ({n_male} male, {n_female} female; Jang et al. "
        f"had 22 and 2) drawn from the thesis's agent distribution with seed {seed}; the same "
        "subjects in every condition."
    )
    report.heading("Predicted Borg CR10 at the end of each pointing period")
    report.table(rows, flag=borg_cell_flag)
    beyond = sum(r["n_beyond_scale"] for r in rows)
    if beyond:
        report.paragraph(
            f"{beyond} subject-period rating(s) lie beyond the scale (above "
            f"{borg_scale.SCALE_MAX:g}); the means, intervals and extremes above "
            f"{borg_scale.SCALE_MAX:g} are marked."
        )
    report.figure(
        figures["borg_study.png"],
        "borg_study.png",
        "Borg CR10 over time per condition: the band is the range over the subjects, the line "
        "their mean, the dots the mean at the end of each pointing period; shaded above 10, "
        "beyond the scale.",
    )
    report.heading("The thesis's expectations")
    expectations = study.expectations()
    if expectations:
        report.items(
            [
                f"{'PASSED' if row['passed'] else 'FAILED'}: {row['expectation']}: mean at the "
                f"end of the last period {row['more']} {describe(row['more_mean'])} vs "
                f"{row['less']} {describe(row['less_mean'])} (difference "
                f"{row['more_mean'] - row['less_mean']:+.2f})"
                for row in expectations
            ]
        )
    else:
        report.paragraph("The conditions run allow none of the thesis's comparisons.")
    if any(row["expectation"].startswith("G1 less") for row in expectations):
        g1, g2 = steady_load_ratings("G1", 10.0), steady_load_ratings("G2", 10.0)
        report.paragraph(
            "The fatigue model alone orders the rest groups at the last period. Holding a "
            "steady 10 %MVC while pointing and nothing while resting, with no agent, the "
            f"3CC-r (the thesis's parameters) rates G1 {g1[-1]:.2f} and G2 {g2[-1]:.2f} at the "
            "end of the fourth period, since G2 rests 20 s just before it and G1 15 s; after "
            f"the second period G2 is the more tired ({g2[1]:.2f} against {g1[1]:.2f}). It does "
            "so at every steady load from 5 to 40 %MVC "
            "(validation.borg_study.steady_load_ratings): a policy that loads the shoulder "
            "alike in both groups cannot rate G2 above G1 at the last period."
        )
    report.heading("Error to the observed ratings")
    if errors:
        report.items([f"RMSE {name}: {value:.2f}" for name, value in errors.items()])
        report.paragraph(
            "For scale: the thesis reports an RMSE of 0.66 to the human average ratings, and "
            "Jang et al.'s estimate from motion capture 0.58."
        )
    else:
        report.paragraph("No observed ratings were given (--ground-truth), so no RMSE is reported.")
    if comparison is not None:
        recorded = comparison.recorded_torque
        report.heading("Real motion beside the simulated agent")
        report.paragraph(
            f"Jang et al.'s Kinect recording ({recording}) through arm.mocap, and the agent on "
            f"the matching task (zone {comparison.zone.height:+.2f} m high, "
            f"{comparison.zone.distance:.2f} m in front; pointing periods "
            f"{', '.join(f'{p:.0f}' for p in comparison.schedule.pointing)} s, rests "
            f"{', '.join(f'{p:.0f}' for p in comparison.schedule.rests)} s). Final Borg CR10 of "
            f"the recorded person: {describe(comparison.recorded_borg[-1])}."
        )
        report.items(
            [
                f"{agent.label}: final Borg CR10 {describe(agent.borg[-1])}; median shoulder "
                f"torque simulated / recorded = {np.median(agent.torque) / np.median(recorded):.2f}"
                f"; {np.mean(agent.torque > agent.shoulder_mvt):.1%} of the samples above its "
                f"shoulder MVT ({agent.shoulder_mvt:.1f} N·m)"
                for agent in comparison.agents
            ]
        )
        average = Anthropometry.thesis("male")
        report.paragraph(
            f"The participant ({JANG_PARTICIPANT['body_mass']} kg, upper arm "
            f"{JANG_PARTICIPANT['upper_arm']} m, lower arm {JANG_PARTICIPANT['lower_arm']} m) is "
            "outside "
            f"the population the agent was trained on (body mass N({average.body_mass:g} kg, "
            f"1 kg), upper arm {average.upper_arm.length:g} m, lower arm "
            f"{average.lower_arm.length:g} m); the thesis's average man is inside it."
        )
        report.figure(
            figures["recorded_vs_simulated.png"],
            "recorded_vs_simulated.png",
            "Top: the shoulder torque of the person and the two agents, median and interquartile "
            "range per bin; middle: a few seconds of the raw torques; bottom: Borg CR10 over "
            "time, shaded above 10 (beyond the scale).",
        )
    report.heading("Files")
    report.items(outputs)
    return report


def format_table(rows: list[dict]) -> str:
    """The study's table for a terminal; a value beyond the scale is marked in its cell."""
    columns = ("borg_mean", "borg_sd", "borg_min", "borg_max")
    cells = [
        [r["condition"], str(r["period"])]
        + [
            borg_scale.describe(r[c]) if c in BORG_COLUMNS else borg_scale.format_value(r[c])
            for c in columns
        ]
        for r in rows
    ]
    header = ["condition", "period", "mean", "sd", "min", "max"]
    widths = [max(len(line[k]) for line in [header, *cells]) for k in range(len(header))]
    lines = ["Predicted Borg CR10 at the end of each pointing period (over subjects)"]
    for line in [header, *cells]:
        lines.append(
            f"{line[0]:<{widths[0] + 2}}"
            + "".join(f"{text:>{widths[k] + 2}}" for k, text in enumerate(line[1:], start=1))
        )
    return "\n".join(lines)


__all__ = [
    "CONDITIONS",
    "ZONES",
    "BorgStudy",
    "ConditionResult",
    "borg_cell_flag",
    "borg_from_torque",
    "format_table",
    "plot_study",
    "pointing_period_ends",
    "policy_provenance",
    "read_ground_truth",
    "rmse",
    "run_condition",
    "run_study",
    "spread",
    "study_report",
    "t_interval",
]
