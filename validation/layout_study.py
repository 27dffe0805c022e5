"""The designer's in-silico user test: layouts, a population, predicted fatigue, ranked.

``python -m validation layout LAYOUT [LAYOUT ...] --population SPEC --policy P --out DIR``
reads the layouts (:func:`rl.layout.read_layout`) and the people
(:func:`arm.population.parse_population`), checks every target against every person's reach
and the agent's training region (:func:`rl.layout.check_layout`: an error, or a warning with
``--allow-outside``), runs all people of a layout as one batch of
:class:`rl.PointingVectorEnv` with the policy, and turns each person's shoulder torque into:

- Borg CR10 over time: one 3CC-r (thesis parameters) on ``||T|| / T_max``, Borg = 0.3 M_F,
  exactly the Borg study's pipeline (:func:`validation.protocol.borg_from_torque`);
- the time until Borg 5 ("heavy");
- the mean shoulder load while pointing, and the endurance time of that load held
  (3CC-r closed form, :func:`threecc.endurance_time`);
- Consumed Endurance (Hincapié-Ramos et al. 2014; :func:`consumed_endurance`);
- the mean load while each target is shown (the effort map).

Layouts are ranked by the mean over people of the Borg CR10 at the end of the last pointing
period (the Borg study's measure), with a 95 % bootstrap interval of that mean and the
population's 5th to 95th percentile; every pair is compared on the same people (paired
differences, their mean, a 95 % t-interval and a paired bootstrap interval).
"""

from __future__ import annotations

import argparse
import math
import sys
import time as clock
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import threecc
from arm.population import Person, parse_population
from rl.layout import REACH_MARGIN, Layout, Problem, TrainingRegion, check_layout, read_layout
from rl.progress import is_terminal, progress_bar
from threecc.command_line import UsageError, check_output_folder
from validation.borg_scale import BEYOND, SCALE_MAX, flag, is_beyond, shade_beyond
from validation.borg_study import STUDY_SEED, pointing_period_ends, policy_provenance, t_interval
from validation.command_line import add_policy_argument, load_policy_or_fail
from validation.protocol import (
    BORG_SLOPE,
    GENERALIST_POLICY,
    Policy,
    borg_from_torque,
    run_episodes,
)
from validation.report import Report, csv_text, png_bytes, write_file_set

#: "heavy" on the Borg CR10 scale.
HEAVY = 5.0
#: A person's hit rate below which the agent is said not to have done the task (the report
#: warns: the fatigue predicted is then not the task's).
LOW_HIT_RATE = 0.5
#: Resamples of the bootstrap intervals, and their seed (the intervals reproduce).
BOOTSTRAP_RESAMPLES = 4000
BOOTSTRAP_SEED = 0
#: The per-step info columns the study keeps of a rollout.
_KEYS = ("resting", "hit", "target_index", "shoulder_torque")


def consumed_endurance(strength, duration: float) -> float:
    """Consumed Endurance (Hincapié-Ramos et al. 2014), %.

    ``CE = duration / E(S) · 100`` with the endurance ``E(S) = 1236.5 / (S - 15)^0.618 - 72.5``
    seconds at the strength ``S`` (% of the shoulder's maximum torque, REFERENCES.md §2); the
    interaction's strength is the mean of `strength` (the paper averages the torque over the
    interaction). Below 15 % the arm is taken to be held indefinitely: ``CE = 0``.

    Parameters
    ----------
    strength : array_like
        ``100 ||T|| / T_max`` over the interaction's samples, %.
    duration : float
        Length of the interaction, s.

    Examples
    --------
    >>> round(consumed_endurance([50.0], 60.0), 1)  # 35^0.618 = 9.00: E = 64.9 s
    92.5
    >>> consumed_endurance([10.0, 12.0], 60.0)
    0.0
    """
    s = float(np.mean(strength))
    if not math.isfinite(s):
        raise ValueError("strength must be finite")
    if s <= 15.0:
        return 0.0
    endurance = 1236.5 / (s - 15.0) ** 0.618 - 72.5
    # E(S) stays positive up to S = 100 (it reaches 0 near S = 113); kept for other inputs.
    return math.inf if endurance <= 0 else 100.0 * duration / endurance


@dataclass(frozen=True)
class LayoutResult:
    """Every person's prediction for one layout.

    Attributes
    ----------
    layout : rl.layout.Layout
    people : tuple of arm.population.Person
    time : ndarray, shape (n + 1,)
        s, from the start; sample 0 is the rested start.
    torque : ndarray, shape (P, n + 1)
        ``||T||`` of the shoulder, N·m (held over each step; the last repeated).
    borg : ndarray, shape (P, n + 1)
        Borg CR10.
    resting : ndarray of bool, shape (P, n)
    target_index : ndarray of int, shape (P, n)
    hit : ndarray of bool, shape (P, n)
    """

    layout: Layout
    people: tuple[Person, ...]
    time: np.ndarray
    torque: np.ndarray
    borg: np.ndarray
    resting: np.ndarray
    target_index: np.ndarray
    hit: np.ndarray
    params: threecc.Params

    @property
    def dt(self) -> float:
        return float(self.time[1] - self.time[0])

    @property
    def load(self) -> np.ndarray:
        """Shoulder load ``min(100 ||T|| / T_max, 100)`` per step, %MVC, shape (P, n)."""
        mvt = np.array([p.anthropometry.shoulder_mvt for p in self.people])[:, None]
        return np.minimum(100.0 * self.torque[:, :-1] / mvt, 100.0)

    def final_borg(self) -> np.ndarray:
        """Borg CR10 at the end of the last pointing period, per person."""
        end = pointing_period_ends(self.layout.schedule)[-1]
        index = min(int(np.searchsorted(self.time, end - 1e-9)), self.time.size - 1)
        return self.borg[:, index]

    def time_to_heavy(self) -> np.ndarray:
        """s until Borg CR10 first reaches 5 ("heavy"), per person; inf where it never does."""
        reached = self.borg >= HEAVY
        first = np.argmax(reached, axis=1)
        return np.where(reached.any(axis=1), self.time[first], np.inf)

    def presentations(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per person, ``(targets, hit)``: the target of each presentation (a run of pointing
        steps showing one target) in order, and whether it was hit at least once."""
        pointing = ~self.resting
        out = []
        for i in range(len(self.people)):
            index = np.where(pointing[i], self.target_index[i], -1)
            start = np.flatnonzero(np.diff(np.concatenate([[-1], index])) != 0)
            shown = index[start] >= 0
            hits = np.add.reduceat(self.hit[i].astype(int), start) > 0
            out.append((index[start][shown], hits[shown]))
        return out

    def hit_rate(self) -> np.ndarray:
        """Fraction of target presentations hit at least once, per person."""
        return np.array([hit.mean() if hit.size else np.nan for _, hit in self.presentations()])

    def target_load(self) -> np.ndarray:
        """Mean load (%MVC) while each target is shown, shape (P, K); NaN if never shown."""
        load, pointing = self.load, ~self.resting
        out = np.full((len(self.people), self.layout.n_targets), np.nan)
        for k in range(self.layout.n_targets):
            shown = pointing & (self.target_index == k)
            counts = shown.sum(axis=1)
            sums = np.where(shown, load, 0.0).sum(axis=1)
            out[:, k] = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
        return out

    def rows(self) -> list[dict]:
        """One row per person: the measures of the module docstring."""
        final = self.final_borg()
        heavy = self.time_to_heavy()
        hits = self.hit_rate()
        load, pointing = self.load, ~self.resting
        rows = []
        for i, person in enumerate(self.people):
            mean_load = float(load[i][pointing[i]].mean()) if pointing[i].any() else 0.0
            t_pointing = float(pointing[i].sum()) * self.dt
            torque = self.torque[i, :-1][pointing[i]] if pointing[i].any() else np.zeros(1)
            rows.append(
                {
                    "layout": self.layout.name,
                    "person": person.label,
                    "borg_final": float(final[i]),
                    "borg_peak": float(self.borg[i].max()),
                    "beyond_scale": bool(is_beyond(self.borg[i].max())),
                    "time_to_borg5_s": float(heavy[i]),
                    "load_mean_pct": mean_load,
                    "torque_mean_Nm": float(torque.mean()),
                    "torque_max_Nm": float(torque.max()),
                    "endurance_s": float(threecc.endurance_time(mean_load, self.params)),
                    "consumed_endurance_pct": consumed_endurance(
                        load[i][pointing[i]] if pointing[i].any() else [0.0], t_pointing
                    ),
                    "hit_rate": float(hits[i]),
                }
            )
        return rows


def run_layout(
    policy: Policy,
    layout: Layout,
    people: Sequence[Person],
    *,
    env_kwargs: dict | None = None,
    params: threecc.Params | None = None,
    seed: int = STUDY_SEED,
    progress: bool = True,
) -> LayoutResult:
    """Every person performs `layout` with `policy`, all in one batch; their Borg CR10.

    Parameters
    ----------
    policy : callable
        ``policy(observations) -> actions`` (deterministic), e.g. :func:`rl.load_policy`'s.
    layout : rl.layout.Layout
    people : sequence of arm.population.Person
    env_kwargs : dict, optional
        The environment keyword arguments the policy was trained with; those of training
        episodes (``random_initial_fatigue``, ``max_episode_steps``, ``stagger_starts``) are
        ignored.
    params : threecc.Params, optional
        Of the Borg estimate; default the thesis's (``cheema2020``).
    seed : int
        Seed of the environments (as the Borg study's ``seed``).
    progress : bool

    Returns
    -------
    LayoutResult
    """
    params = threecc.Params.preset("cheema2020") if params is None else params
    people = tuple(people)
    if not people:
        raise ValueError("people: the population is empty")
    options = [
        {
            "anthropometry": p.anthropometry,
            "schedule": layout.schedule,
            "targets": layout.env_targets(p.stature),
            "initial_fatigue": "rest",
        }
        for p in people
    ]
    # Off a terminal the command prints a line per layout instead of the (nested) bar.
    episodes = run_episodes(
        policy,
        options,
        layout.schedule,
        env_kwargs=env_kwargs,
        seed=seed,
        label=layout.name,
        progress=progress,
        keys=_KEYS,
        arm=False,
    )
    stacked = episodes.columns
    time = np.arange(episodes.n_steps + 1) * episodes.dt
    torques, ratings = [], []
    for i, person in enumerate(people):
        # Torque acts from each step's start to its end; the last sample has no interval.
        torque = np.vstack([stacked["shoulder_torque"][i], stacked["shoulder_torque"][i][-1:]])
        _, rating = borg_from_torque(
            time, torque, person.anthropometry.shoulder_mvt, params, BORG_SLOPE
        )
        torques.append(np.linalg.norm(torque, axis=1))
        ratings.append(rating)
    return LayoutResult(
        layout=layout,
        people=people,
        time=time,
        torque=np.array(torques),
        borg=np.array(ratings),
        resting=stacked["resting"].astype(bool),
        target_index=stacked["target_index"].astype(int),
        hit=stacked["hit"].astype(bool),
        params=params,
    )


# --------------------------------------------------------------------------- statistics
def bootstrap_mean_interval(
    values, *, level: float = 0.95, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED
) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of `values` (seeded: it reproduces)."""
    values = np.asarray(values, dtype=float)
    if values.size < 2:
        return (math.nan, math.nan)
    rng = np.random.default_rng(seed)
    means = values[rng.integers(0, values.size, (resamples, values.size))].mean(axis=1)
    alpha = 0.5 * (1.0 - level)
    return float(np.quantile(means, alpha)), float(np.quantile(means, 1.0 - alpha))


def ranking(results: Sequence[LayoutResult]) -> list[dict]:
    """Layouts from most to least tiring by the mean final Borg CR10 over people."""
    rows = []
    for result in results:
        final = result.final_borg()
        low, high = bootstrap_mean_interval(final)
        rows.append(
            {
                "layout": result.layout.name,
                "people": len(final),
                "borg_mean": float(final.mean()),
                "borg_mean_ci_low": low,
                "borg_mean_ci_high": high,
                "borg_p5": float(np.percentile(final, 5)),
                "borg_p95": float(np.percentile(final, 95)),
                "borg_sd": float(final.std(ddof=1)) if final.size > 1 else math.nan,
            }
        )
    rows.sort(key=lambda r: -r["borg_mean"])
    for rank, row in enumerate(rows, start=1):
        row["rank"] = rank
    return rows


def paired_comparison(a: LayoutResult, b: LayoutResult) -> dict:
    """Final Borg CR10 of layout `a` minus `b`, person by person (the same people).

    Returns
    -------
    dict
        ``mean`` difference, its 95 % ``t_low``/``t_high`` and bootstrap ``boot_low``/
        ``boot_high`` interval, the share of people for whom `a` is more tiring, the
        population's spread (the larger SD of the two layouts' final Borg) and a ``verdict``.
    """
    if [p.label for p in a.people] != [p.label for p in b.people]:
        raise ValueError("a paired comparison needs the same people in both layouts")
    d = a.final_borg() - b.final_borg()
    t_low, t_high = t_interval(d)
    boot_low, boot_high = bootstrap_mean_interval(d)
    spread = max(
        float(a.final_borg().std(ddof=1)) if d.size > 1 else math.nan,
        float(b.final_borg().std(ddof=1)) if d.size > 1 else math.nan,
    )
    mean = float(d.mean())
    if d.size < 2:
        verdict = "one person: no interval"
    elif t_low > 0 or t_high < 0:
        more, less = (a, b) if mean > 0 else (b, a)
        verdict = f"{more.layout.name} tires more than {less.layout.name}"
        verdict += (
            " (the difference exceeds the spread over people)"
            if abs(mean) > spread
            else " (the difference is smaller than the spread over people)"
        )
    else:
        verdict = "no clear difference (the 95 % interval includes 0)"
    return {
        "a": a.layout.name,
        "b": b.layout.name,
        "people": int(d.size),
        "mean_difference": mean,
        "t_low": t_low,
        "t_high": t_high,
        "boot_low": boot_low,
        "boot_high": boot_high,
        "share_a_more": float(np.mean(d > 0)),
        "spread_sd": spread,
        "verdict": verdict,
    }


# --------------------------------------------------------------------------- figures
def plot_borg(results: Sequence[LayoutResult]):
    """Borg CR10 over time per layout: the band over people and their mean."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 3.6), layout="constrained")
    for k, result in enumerate(results):
        color = f"C{k % 10}"
        ax.fill_between(
            result.time, result.borg.min(0), result.borg.max(0), color=color, alpha=0.2, lw=0
        )
        ax.plot(result.time, result.borg.mean(0), color=color, label=result.layout.name)
    top = max(float(r.borg.max()) for r in results)
    ax.axhline(HEAVY, color="0.5", lw=0.7, ls=":")
    ax.set(
        xlabel="time (s)",
        ylabel="Borg CR10 (3CC-r)",
        ylim=(0, max(6.0, 1.08 * top)),
        title="Borg CR10 over time: mean over people (line) and range (band)",
    )
    shade_beyond(ax)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small", loc="lower right")
    return fig


def plot_effort_map(results: Sequence[LayoutResult]):
    """Each layout's targets seen from the person (their right to the right), coloured by the
    mean shoulder load while each is shown (%MVC, mean over people)."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    n = len(results)
    fig, axes = plt.subplots(
        1, n, figsize=(3.3 * n + 0.8, 3.4), squeeze=False, layout="constrained"
    )
    loads = [np.nanmean(r.target_load(), axis=0) for r in results]
    finite = np.concatenate([x[np.isfinite(x)] for x in loads] + [np.zeros(1)])
    vmax = max(float(finite.max()), 1.0)
    cmap = plt.get_cmap("viridis")
    for ax, result, load in zip(axes[0], results, loads, strict=True):
        # Positions for the population's median stature (eye-relative layouts move with it).
        stature = float(np.median([p.stature for p in result.people]))
        positions = result.layout.shoulder_positions(stature)
        for (_, y, z), w, value, label in zip(
            positions, result.layout.widths, load, result.layout.labels, strict=True
        ):
            color = "0.8" if not np.isfinite(value) else cmap(value / vmax)
            ax.add_patch(Circle((-y, z), 0.5 * w, color=color, ec="k", lw=0.5))
            ax.annotate(label, (-y, z), ha="center", va="center", fontsize=6, color="w")
        ax.plot(0, 0, "k+", ms=8)
        ax.annotate("shoulder", (0, 0), textcoords="offset points", xytext=(4, -10), fontsize=7)
        span = np.abs(np.concatenate([-positions[:, 1], positions[:, 2]])).max() + 0.15
        ax.set(
            xlim=(-span, span),
            ylim=(-span, span),
            aspect="equal",
            xlabel="to the right of the shoulder (m)",
            title=f"{result.layout.name}\n({_depth(positions)} in front)",
        )
        ax.title.set_fontsize("small")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("above the shoulder (m)")
    scale = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, vmax))
    fig.colorbar(scale, ax=axes[0, -1], label="mean shoulder load (%MVC)")
    return fig


def _depth(positions: np.ndarray) -> str:
    low, high = positions[:, 0].min(), positions[:, 0].max()
    return f"{low:.2f} m" if np.isclose(low, high) else f"{low:.2f} to {high:.2f} m"


def plot_ranking(rank_rows: list[dict], results: Sequence[LayoutResult]):
    """Final Borg CR10 per layout: every person (dots), the mean and its 95 % interval."""
    import matplotlib.pyplot as plt

    by_name = {r.layout.name: r for r in results}
    fig, ax = plt.subplots(figsize=(7.0, 0.55 * len(rank_rows) + 1.4), layout="constrained")
    for k, row in enumerate(reversed(rank_rows)):
        final = by_name[row["layout"]].final_borg()
        jitter = np.random.default_rng(k).uniform(-0.12, 0.12, final.size)
        ax.plot(final, k + jitter, "o", color="0.6", ms=3)
        ax.errorbar(
            row["borg_mean"],
            k,
            xerr=[
                [row["borg_mean"] - row["borg_mean_ci_low"]],
                [row["borg_mean_ci_high"] - row["borg_mean"]],
            ]
            if np.isfinite(row["borg_mean_ci_low"])
            else None,
            fmt="D",
            color="C3",
            capsize=4,
        )
    ax.set_yticks(range(len(rank_rows)), [r["layout"] for r in reversed(rank_rows)])
    ax.set(xlabel="Borg CR10 at the end of the last pointing period")
    ax.axvline(SCALE_MAX, color="0.4", lw=0.8, ls="--")
    ax.grid(alpha=0.3, axis="x")
    return fig


# --------------------------------------------------------------------------- report
#: Every code the report prints, defined in it.
DEFINITIONS = {
    "rank, people": "Place in the ranking (1 = most tiring) and the number of people.",
    "a, b, verdict": "The two layouts of a paired comparison, and what the comparison concludes.",
    "borg_final": "Borg CR10 at the end of the last pointing period: 0.3 M_F of one 3CC-r "
    "(thesis parameters F 0.0146, R 0.0022, r 7.5) on the shoulder load, as in the Borg study.",
    "borg_peak": "The highest Borg CR10 over the layout.",
    f"({BEYOND})": f"Above {SCALE_MAX:g} ('extremely strong'), the top of the Borg CR10 scale: "
    "no rating a person could give; the prediction is outside the scale's meaning.",
    "time_to_borg5_s": "Seconds from the start until Borg CR10 first reaches 5 ('heavy'); "
    "inf if it never does.",
    "load_mean_pct": "Mean shoulder load while pointing, min(100 ||T|| / T_max, 100) %MVC.",
    "torque_mean_Nm, torque_max_Nm": "Mean and largest shoulder torque ||T|| while pointing, N·m.",
    "endurance_s": "How long the mean pointing load could be held from rest before failure "
    "(3CC-r closed form); inf = held indefinitely.",
    "consumed_endurance_pct": "Consumed Endurance (Hincapié-Ramos et al. 2014): pointing time "
    "over the endurance E(S) = 1236.5 / (S - 15)^0.618 - 72.5 s of the mean strength S "
    "(= load_mean_pct), %; 0 below S = 15 %.",
    "hit_rate": "Fraction of target presentations in which the fingertip entered the target.",
    "borg_mean, borg_mean_ci_low, borg_mean_ci_high": "Mean over people of borg_final and its "
    f"95 % percentile-bootstrap interval ({BOOTSTRAP_RESAMPLES} resamples, seed "
    f"{BOOTSTRAP_SEED}).",
    "borg_p5, borg_p95": "5th and 95th percentile of borg_final over people: the population's "
    "spread.",
    "mean_difference, t_low, t_high, boot_low, boot_high": "Paired comparison: borg_final of "
    "layout a minus layout b for each person; the mean, its 95 % Student-t interval and its "
    "paired-bootstrap interval. A difference is called clear when the t-interval excludes 0.",
    "share_a_more": "Fraction of people for whom layout a is more tiring than b.",
    "spread_sd": "The larger of the two layouts' standard deviations of borg_final over people.",
    "effort map": "Each target drawn where it is, seen from the person (their right to the "
    "right; eye-relative layouts at the population's median stature), coloured by the mean "
    "shoulder load while it is shown, averaged over people.",
}
#: Columns of the per-person table.
PERSON_COLUMNS = (
    "layout",
    "person",
    "borg_final",
    "borg_peak",
    "time_to_borg5_s",
    "load_mean_pct",
    "torque_mean_Nm",
    "torque_max_Nm",
    "endurance_s",
    "consumed_endurance_pct",
    "hit_rate",
)
_BORG_COLUMNS = {"borg_final", "borg_peak", "borg_mean", "borg_p5", "borg_p95"}


def _borg_flag(column: str, value) -> str | None:
    return flag(value) if column in _BORG_COLUMNS else None


def population_rows(people: Sequence[Person]) -> list[dict]:
    """One row per person: who they are (the report's population table)."""
    return [
        {
            "person": p.label,
            "sex": p.anthropometry.sex,
            "stature_m": p.stature,
            "body_mass_kg": p.anthropometry.body_mass,
            "reach_m": p.reach,
            "shoulder_mvt_Nm": p.anthropometry.shoulder_mvt,
            "elbow_mvt_Nm": p.anthropometry.elbow_mvt,
        }
        for p in people
    ]


def build_report(
    results: Sequence[LayoutResult],
    rank_rows: list[dict],
    pairs: list[dict],
    problems: list[Problem],
    policy: dict,
    figures: dict[str, bytes],
) -> Report:
    """The study's report: policy, checks, ranking, comparisons, figures, tables, definitions."""
    report = Report("In-silico user test of layouts")
    report.paragraph(
        "Each person of the population performs each layout with the trained policy; the "
        "shoulder torque of the simulated motion drives a 3CC-r fatigue model whose fatigued "
        "compartment gives a Borg CR10 estimate. These are predictions of a simulated user, "
        "not ratings of people."
    )
    report.heading("Policy")
    report.definitions(policy)
    report.heading("Checks before any number")
    reach = [p for p in problems if p.kind == "reach"]
    training = [p for p in problems if p.kind == "training"]
    bodies = {p.person for p in problems if p.kind == "body"}
    undone = [p for p in problems if p.kind == "task"]
    beyond = [r.layout.name for r in results if is_beyond(r.borg.max())]
    report.items(
        [
            ("PASSED" if not reach else f"NOT MET ({len(reach)} cases, run with --allow-outside)")
            + f": every target within every person's reach (near edge within fingertip reach "
            f"minus {REACH_MARGIN:g} m)",
            (
                "PASSED"
                if not training
                else f"NOT MET ({len(training)} cases, run with --allow-outside)"
            )
            + ": every target inside the agent's training region (position, width, switch time)",
            (
                "PASSED"
                if not bodies
                else f"NOT MET ({len(bodies)} people, run with --allow-outside)"
            )
            + ": every person's body inside the bodies the agent was trained with (body mass, "
            "shoulder MVT, segment lengths)",
            (
                f"Borg CR10 beyond the scale (> {SCALE_MAX:g}) in: {', '.join(beyond)}"
                if beyond
                else f"PASSED: no Borg CR10 value beyond the scale's {SCALE_MAX:g}"
            ),
            ("PASSED" if not undone else f"NOT MET ({len(undone)} people and layouts)")
            + f": the agent hit at least {LOW_HIT_RATE:.0%} of the targets shown to every "
            "person (below that its fatigue is not the task's)",
        ]
    )
    if problems:
        report.paragraph("Warnings (numbers for these targets are extrapolations):")
        shown = [f"{p.layout}: {p.message}" for p in problems[:30]]
        if len(problems) > 30:
            shown.append(f"... and {len(problems) - 30} more (checks.csv)")
        report.items(shown)
    report.heading("Ranking by predicted fatigue")
    report.table(
        rank_rows,
        [
            "rank",
            "layout",
            "people",
            "borg_mean",
            "borg_mean_ci_low",
            "borg_mean_ci_high",
            "borg_p5",
            "borg_p95",
        ],
        _borg_flag,
    )
    report.figure(
        figures["ranking"],
        "ranking.png",
        "Final Borg CR10 per layout: every "
        "person (grey), the mean and its 95 % bootstrap interval (red).",
    )
    report.heading("Paired comparisons (the same people)")
    if pairs:
        report.table(pairs)
    else:
        report.paragraph("One layout: nothing to compare.")
    report.heading("Borg CR10 over time")
    report.figure(figures["borg"], "borg.png", "Mean over people (line) and range (band).")
    report.heading("Effort map")
    report.figure(figures["effort_map"], "effort_map.png", DEFINITIONS["effort map"])
    report.heading("Layouts")
    items = []
    for result in results:
        layout, s = result.layout, result.layout.schedule
        items.append(
            f"{layout.name}: {layout.description} {layout.n_targets} targets relative to the "
            f"{layout.frame}, order {layout.order_kind} ({len(layout.order)} entries), switch "
            f"{s.switch_time:g} s, pointing {', '.join(f'{p:g}' for p in s.pointing)} s, rests "
            f"{', '.join(f'{p:g}' for p in s.rests) or 'none'} s"
            + (f"; file {layout.source}" if layout.source else "")
        )
    report.items(items)
    report.heading("Per person")
    report.table([row for r in results for row in r.rows()], list(PERSON_COLUMNS), _borg_flag)
    report.heading("Population")
    report.table(population_rows(results[0].people))
    report.heading("Definitions")
    report.definitions(DEFINITIONS)
    return report


# --------------------------------------------------------------------------- command
def add_parser(commands) -> None:
    parser = commands.add_parser(
        "layout",
        help="predict how tiring layouts are for a population, ranked with uncertainty",
        description="Run a population through layout files with the trained policy and write "
        "the predicted fatigue (CSV), figures and a self-contained HTML report into --out.",
    )
    parser.add_argument("layouts", nargs="+", type=Path, help="layout files (.json or .toml)")
    parser.add_argument(
        "--population",
        default="thesis:24",
        help="people: thesis:N, average-man, average-woman, jang-participant, "
        "male:F,stature=p5-p95,mass=p5-p95,n=N,seed=S, A+B, or a .json file "
        "(default thesis:24, the Borg study's)",
    )
    add_policy_argument(parser, GENERALIST_POLICY, "the shipped generalist")
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    parser.add_argument("--seed", type=int, default=STUDY_SEED, help="seed of the environments")
    parser.add_argument(
        "--allow-outside",
        action="store_true",
        help="warn instead of refusing targets out of reach or outside the agent's training",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.set_defaults(run=_command)


def _command(args: argparse.Namespace) -> int:
    if args.seed < 0:
        raise UsageError(f"--seed must be >= 0, got {args.seed}")
    # Before the minutes of simulation, not when the results are written.
    check_output_folder(args.out)
    try:
        layouts = [read_layout(path) for path in args.layouts]
        people = parse_population(args.population)
    except ValueError as error:
        raise UsageError(str(error)) from None
    names = [layout.name for layout in layouts]
    if len(set(names)) != len(names):
        raise UsageError(f"layout names must differ, got {names}")
    policy, env_kwargs = load_policy_or_fail(args.policy)
    region = TrainingRegion.from_env_kwargs(env_kwargs)
    problems = [p for layout in layouts for p in check_layout(layout, people, region)]
    # The gravest first: a target nobody can reach, then the agent's training, then bodies.
    problems.sort(key=lambda p: ("reach", "training", "body").index(p.kind))
    if problems and not args.allow_outside:
        first = problems[0]
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise UsageError(
            f"{first.layout}: {first.message}{more}; move the target, narrow the population, "
            "or pass --allow-outside to run anyway"
        )
    for problem in problems[:10]:
        print(f"warning: {problem.layout}: {problem.message}")
    if len(problems) > 10:
        print(f"warning: ... and {len(problems) - 10} more (see checks.csv)")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    results = []
    terminal = is_terminal()
    bar = progress_bar(
        layouts, desc="layouts", disable=args.quiet or not terminal or len(layouts) < 2
    )
    for k, layout in enumerate(bar):
        started = clock.perf_counter()
        try:
            results.append(
                run_layout(
                    policy,
                    layout,
                    people,
                    env_kwargs=env_kwargs,
                    seed=args.seed,
                    progress=not args.quiet,
                )
            )
        except ValueError as error:
            raise UsageError(f"{layout.name}: {error}") from None
        if not (args.quiet or terminal):
            print(
                f"layout {k + 1}/{len(layouts)} {layout.name}: {len(people)} people, "
                f"{layout.schedule.duration:g} s simulated in "
                f"{clock.perf_counter() - started:.1f} s",
                file=sys.stderr,
            )
    problems += undone_tasks(results)
    for problem in problems:
        if problem.kind == "task":
            print(f"warning: {problem.layout}: {problem.message}")
    rank_rows = ranking(results)
    pairs = [
        paired_comparison(results[i], results[j])
        for i in range(len(results))
        for j in range(i + 1, len(results))
    ]
    print(format_ranking(rank_rows))
    for pair in pairs:
        print(
            f"{pair['a']} - {pair['b']}: {pair['mean_difference']:+.2f} "
            f"[{pair['t_low']:+.2f}, {pair['t_high']:+.2f}]: {pair['verdict']}"
        )
    figures = {
        "borg": plot_borg(results),
        "effort_map": plot_effort_map(results),
        "ranking": plot_ranking(rank_rows, results),
    }
    pngs = {name: png_bytes(figure, dpi=110) for name, figure in figures.items()}
    for figure in figures.values():
        plt.close(figure)
    report = build_report(results, rank_rows, pairs, problems, policy_provenance(args.policy), pngs)
    check_rows = [
        {
            "kind": p.kind,
            "layout": p.layout,
            "target": p.target,
            "person": p.person,
            "message": p.message,
        }
        for p in problems
    ]
    files = {
        "people.csv": csv_text([row for r in results for row in r.rows()]),
        "ranking.csv": csv_text(rank_rows),
        "checks.csv": csv_text(check_rows, ["kind", "layout", "target", "person", "message"]),
        "population.csv": csv_text(population_rows(people)),
    }
    if pairs:
        files["paired.csv"] = csv_text(pairs)
    files.update({f"{name}.png": data for name, data in pngs.items()})
    files["report.html"] = report.html()
    files["report.md"] = report.markdown()
    try:
        written = write_file_set(args.out, files)
    except (OSError, ValueError) as error:  # ValueError: an output name is a folder
        raise UsageError(f"cannot write into {args.out}: {error}") from None
    for path in written:
        print(f"wrote {path}")
    return 0


def undone_tasks(results: Sequence[LayoutResult], low: float = LOW_HIT_RATE) -> list[Problem]:
    """A ``"task"`` :class:`rl.layout.Problem` for each person and layout whose hit rate is
    below `low`: the agent did not do the task, so the fatigue predicted is not the task's."""
    return [
        Problem(
            "task",
            result.layout.name,
            "all",
            person.label,
            f"the agent hit {rate:.0%} of the targets shown to {person.label}: its fatigue "
            "is not the task's (look at the hit rate per person)",
        )
        for result in results
        for person, rate in zip(result.people, result.hit_rate(), strict=True)
        if not rate >= low
    ]


def format_ranking(rows: list[dict]) -> str:
    lines = [
        "Layouts by predicted fatigue: Borg CR10 at the end of the last pointing period",
        f"{'rank':>4}  {'layout':<28}{'mean':>8}{'95 % CI of the mean':>22}{'p5-p95':>16}",
    ]
    for r in rows:
        ci = f"[{r['borg_mean_ci_low']:.2f}, {r['borg_mean_ci_high']:.2f}]"
        spread = f"{r['borg_p5']:.2f}-{r['borg_p95']:.2f}"
        mark = " *" if is_beyond(r["borg_p95"]) else ""
        lines.append(
            f"{r['rank']:>4}  {r['layout']:<28}{r['borg_mean']:>8.2f}{ci:>22}{spread:>16}{mark}"
        )
    if any(is_beyond(r["borg_p95"]) for r in rows):
        lines.append(f"* some values beyond the scale (> {SCALE_MAX:g}, 'extremely strong')")
    return "\n".join(lines)


__all__ = [
    "DEFINITIONS",
    "LayoutResult",
    "bootstrap_mean_interval",
    "build_report",
    "consumed_endurance",
    "paired_comparison",
    "plot_borg",
    "plot_effort_map",
    "plot_ranking",
    "ranking",
    "run_layout",
]
