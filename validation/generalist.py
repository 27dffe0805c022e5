"""Does one agent serve every body and every layout? The generalist's goals (issue #14).

A designer's layout puts targets anywhere in reach, for people of every size; an agent
trained on the thesis's task (ISO circles in its zones, the thesis's 80 kg man and 65 kg
woman) serves that question only inside its training. The generalist is trained over targets
anywhere in reach, sizes of 2-20 cm and bodies across a population
(``rl.PointingEnv(bodies=..., within_reach=True, ...)``). Three measures, each for the
generalist beside the specialist it must not fall behind:

1. **The thesis's protocol** (:func:`validation.evaluate.evaluate`: G1, the four zones, the
   thesis's agents): hit rate and time to reach, the generalist within 10 % of the specialist.
2. **Held-out random layouts** (:func:`random_layouts`): targets drawn uniformly inside the
   generalist's training region and inside every person's reach, 2-20 cm wide, shown in a
   random order, for a population sampled with its own seed: hit rate >= 0.9.
3. **Jang et al.'s participant** doing the matching task
   (:func:`validation.recorded.compare_with_recording`) with his own body: no shoulder torque
   sample above his MVT, and a final Borg CR10 within ±1.5 of the recording's.

``python -m validation generalist --policy P --specialist S --out DIR`` writes the table
(Markdown and CSV) and a figure.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from arm.population import Person, parse_population
from rl.layout import REACH_MARGIN, Layout, TrainingRegion, check_layout, layout_from_dict
from threecc.command_line import UsageError, check_output_folder
from validation.command_line import add_policy_argument, load_policy_or_fail
from validation.evaluate import evaluate
from validation.layout_study import run_layout
from validation.protocol import GENERALIST_POLICY, SHIPPED_POLICY, Policy
from validation.recorded import RecordedComparison, compare_with_recording, default_recording
from validation.report import csv_text, png_bytes, table_markdown, write_file_set

#: The held-out people: a population neither agent was trained on (its own seed).
HELD_OUT_POPULATION = "male:0.5,stature=p5-p95,mass=p5-p95,n=8,seed=1414"
#: Seed of the held-out layouts.
HELD_OUT_SEED = 1414
#: Goals of the issue.
HIT_GOAL = 0.9
PROTOCOL_TOLERANCE = 0.10
BORG_TOLERANCE = 1.5
#: Target widths of the held-out layouts, m (log-uniform).
WIDTHS = (0.02, 0.20)
#: The bins of the held-out presentations in the table: target width (m), and the distance of
#: the target's centre from the shoulder as a fraction of the person's reach.
WIDTH_BINS = {"2-5 cm": (0.0, 0.05), "5-10 cm": (0.05, 0.10), "10-20 cm": (0.10, math.inf)}
REACH_BINS = {"under 60 %": (0.0, 0.6), "60-80 %": (0.6, 0.8), "over 80 %": (0.8, math.inf)}
#: ... the height of the centre above the shoulder (m), and its side: for the right arm, to
#: the left of the shoulder is across the body.
HEIGHT_BINS = {
    "over 0.2 m below the shoulder": (-math.inf, -0.2),
    "within 0.2 m of the shoulder's height": (-0.2, 0.2),
    "over 0.2 m above the shoulder": (0.2, math.inf),
}
SIDE_BINS = {
    "over 0.1 m right of the shoulder": (-math.inf, -0.1),
    "within 0.1 m of the shoulder, sideways": (-0.1, 0.1),
    "over 0.1 m left of the shoulder (across the body)": (0.1, math.inf),
}


def random_layouts(
    n: int,
    people: Sequence[Person],
    region: TrainingRegion,
    *,
    seed: int = HELD_OUT_SEED,
    pointing: float = 30.0,
) -> list[Layout]:
    """`n` layouts of 3 to 8 targets where the training put targets, within everyone's reach.

    Each target is a point of a circle the training could have drawn (its centre uniform over
    the region's height, distance and lateral ranges, its radius uniform up to the region's,
    at a uniform angle), so the layouts are spread as the training's targets are but lie on
    no circle and are shown in no ISO order; its width is log-uniform over :data:`WIDTHS`
    (within the region's widths). A target is drawn again until :func:`rl.layout.check_layout`
    finds nothing wrong with it for anyone. The order is random (no target twice in a row),
    the switch time uniform over the region's, one pointing period of `pointing` s.

    Raises
    ------
    ValueError
        If `n` is not a positive integer, a person's body is outside the region's bodies, or
        no target fits after many draws (the people cannot reach the region).
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    for person in people:
        outside = region.body_outside(person.anthropometry)
        if outside:
            raise ValueError(f"{person.label} is outside the training's bodies: {outside[0]}")
    rng = np.random.default_rng(seed)
    width_low, width_high = max(WIDTHS[0], region.width[0]), min(WIDTHS[1], region.width[1])
    layouts = []
    for k in range(n):
        targets = []
        for _ in range(int(rng.integers(3, 9))):
            for _attempt in range(10_000):
                centre = [rng.uniform(*region.distance), rng.uniform(*region.lateral)]
                centre.append(rng.uniform(*region.height))
                radius, angle = rng.uniform(0.0, region.radius), rng.uniform(0.0, 2 * math.pi)
                position = np.array(centre) + radius * np.array(
                    [0.0, math.sin(angle), math.cos(angle)]
                )
                width = math.exp(rng.uniform(math.log(width_low), math.log(width_high)))
                target = {"position": position.round(4).tolist(), "width": round(width, 4)}
                trial = _layout([target, target], f"held-out-{k + 1}", [0, 1], 1.5, pointing)
                if not check_layout(trial, people, region):
                    targets.append(target)
                    break
            else:
                raise ValueError("no target inside the region is within everyone's reach")
        order = [int(rng.integers(len(targets)))]
        while len(order) < 200:
            step = int(rng.integers(1, len(targets)))
            order.append((order[-1] + step) % len(targets))
        switch = float(rng.uniform(*region.switch_time))
        layouts.append(_layout(targets, f"held-out-{k + 1}", order, round(switch, 3), pointing))
    return layouts


def _layout(targets, name, order, switch, pointing) -> Layout:
    return layout_from_dict(
        {
            "name": name,
            "targets": targets,
            "order": order,
            "switch_time": switch,
            "pointing": [pointing],
            "rests": [],
        }
    )


@dataclass(frozen=True)
class AgentResult:
    """One agent's three measures."""

    label: str
    protocol_hit_rate: float
    protocol_time_to_reach: float
    #: (layouts, people) hit rates on the held-out layouts.
    held_out_hit_rate: np.ndarray
    matching: RecordedComparison
    #: Every held-out presentation: the target's width (m), its centre relative to the
    #: person's shoulder (m, world axes: x forward, y to the left, z up), that centre's
    #: distance as a fraction of the person's reach, and whether it was hit.
    held_out_width: np.ndarray
    held_out_position: np.ndarray
    held_out_reach: np.ndarray
    held_out_hit: np.ndarray

    def hit_rate_where(self, **ranges: tuple[float, float]) -> tuple[float, int]:
        """Hit rate and number of the held-out presentations whose ``width``, ``reach``,
        ``height`` (z) or ``left`` (y) lies in the given ``[low, high)``; NaN where none do."""
        values = {
            "width": self.held_out_width,
            "reach": self.held_out_reach,
            "height": self.held_out_position[:, 2],
            "left": self.held_out_position[:, 1],
        }
        inside = np.ones(self.held_out_hit.shape, bool)
        for name, (low, high) in ranges.items():
            inside &= (values[name] >= low) & (values[name] < high)
        count = int(inside.sum())
        return (float(self.held_out_hit[inside].mean()) if count else math.nan), count

    @property
    def participant(self):
        """The matching task with the participant's own body (a SimulatedAgent)."""
        return self.matching.agents[0]


@dataclass(frozen=True)
class GeneralistResult:
    """The generalist beside the specialist (:func:`run_generalist`)."""

    generalist: AgentResult
    specialist: AgentResult
    layouts: tuple[Layout, ...]
    people: tuple[Person, ...]

    def table(self) -> list[dict[str, object]]:
        """Rows ``measure, generalist, specialist, goal, pass``."""
        g, s = self.generalist, self.specialist
        recorded = float(g.matching.recorded_borg[-1])
        rows = []

        def add(measure, gv, sv, goal="", ok=None):
            rows.append(
                {
                    "measure": measure,
                    "generalist": gv,
                    "specialist": sv,
                    "goal": goal,
                    "pass": "" if ok is None else ("pass" if ok else "FAIL"),
                }
            )

        hit_ratio = g.protocol_hit_rate / s.protocol_hit_rate
        add(
            "protocol: hit rate",
            g.protocol_hit_rate,
            s.protocol_hit_rate,
            "within 10 % of the specialist",
            hit_ratio >= 1 - PROTOCOL_TOLERANCE,
        )
        time_ratio = g.protocol_time_to_reach / s.protocol_time_to_reach
        add(
            "protocol: time to reach (s)",
            g.protocol_time_to_reach,
            s.protocol_time_to_reach,
            "within 10 % of the specialist",
            time_ratio <= 1 + PROTOCOL_TOLERANCE,
        )
        gh, sh = float(np.mean(g.held_out_hit_rate)), float(np.mean(s.held_out_hit_rate))
        add(
            f"held-out layouts: hit rate ({len(self.layouts)} layouts x {len(self.people)} people)",
            gh,
            sh,
            f">= {HIT_GOAL}",
            gh >= HIT_GOAL,
        )
        add(
            "held-out layouts: worst layout's hit rate",
            float(np.min(np.mean(g.held_out_hit_rate, axis=1))),
            float(np.min(np.mean(s.held_out_hit_rate, axis=1))),
        )
        mvt = g.participant.shoulder_mvt
        gp, sp = g.participant, s.participant
        add(
            "participant's body, matching task: largest shoulder torque (N·m)",
            float(np.max(gp.torque)),
            float(np.max(sp.torque)),
            f"<= MVT {mvt:g}",
            float(np.max(gp.torque)) <= mvt,
        )
        add(
            f"participant's body, matching task: final Borg CR10 (recording {recorded:.2f})",
            float(gp.borg[-1]),
            float(sp.borg[-1]),
            f"{recorded - BORG_TOLERANCE:.2f} to {recorded + BORG_TOLERANCE:.2f}",
            abs(float(gp.borg[-1]) - recorded) <= BORG_TOLERANCE,
        )
        add(
            "average man, matching task: final Borg CR10",
            float(g.matching.agents[1].borg[-1]),
            float(s.matching.agents[1].borg[-1]),
        )
        # Where the held-out misses are: by target width, distance in reach, height and side.
        for name, bins, where in (
            ("targets {} wide", WIDTH_BINS, "width"),
            ("centre {} of the reach away", REACH_BINS, "reach"),
            ("centre {}", HEIGHT_BINS, "height"),
            ("centre {}", SIDE_BINS, "left"),
        ):
            for label, edges in bins.items():
                (gv, count), (sv, _) = (a.hit_rate_where(**{where: edges}) for a in (g, s))
                add(f"held-out: {name.format(label)}, hit rate ({count} presentations)", gv, sv)
        return rows

    def markdown(self) -> str:
        return (
            "# Does one agent serve every body and layout?\n\n"
            f"Generalist: {self.generalist.label}. Specialist: {self.specialist.label}. "
            f"Held-out people: {HELD_OUT_POPULATION}; held-out layouts: seed {HELD_OUT_SEED}, "
            f"targets {WIDTHS[0]:g}-{WIDTHS[1]:g} m wide inside the generalist's training "
            f"region and everyone's reach (less {REACH_MARGIN:g} m). Goals of issue #14.\n\n"
            + table_markdown(self.table(), digits=3)
            + "\n"
        )

    def figure(self):
        """Held-out hit rate per layout, and the matching task's Borg CR10 over time."""
        import matplotlib.pyplot as plt

        fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
        x = np.arange(len(self.layouts))
        for offset, agent, colour in (
            (-0.2, self.generalist, "C0"),
            (0.2, self.specialist, "C1"),
        ):
            rates = agent.held_out_hit_rate
            left.bar(x + offset, rates.mean(axis=1), 0.4, color=colour, label=agent.label)
            left.plot(np.repeat(x + offset, rates.shape[1]), rates.ravel(), ".", color="k", ms=3)
        left.axhline(HIT_GOAL, color="0.4", ls="--", lw=1, label=f"goal {HIT_GOAL}")
        left.set(
            xticks=x,
            xticklabels=[str(k + 1) for k in x],
            xlabel="held-out layout",
            ylabel="hit rate (bars: mean; dots: people)",
            ylim=(0, 1.05),
            title="Held-out random layouts",
        )
        left.legend(loc="lower left", fontsize=8)
        m = self.generalist.matching
        right.plot(m.recorded_time, m.recorded_borg, color="k", lw=2, label="recorded person")
        for agent, colour in ((self.generalist, "C0"), (self.specialist, "C1")):
            p = agent.participant
            right.plot(p.time, p.borg, color=colour, label=f"{agent.label}, participant's body")
        recorded = float(m.recorded_borg[-1])
        right.axhspan(
            recorded - BORG_TOLERANCE,
            recorded + BORG_TOLERANCE,
            color="0.85",
            zorder=0,
            label="goal: recording ± 1.5",
        )
        right.set(
            xlabel="time (s)",
            ylabel="Borg CR10",
            title="Jang et al.'s matching task",
        )
        right.legend(loc="upper left", fontsize=8)
        return fig


def _agent_result(
    label: str,
    policy: Policy,
    env_kwargs: dict,
    layouts: Sequence[Layout],
    people: Sequence[Person],
    recording,
    per_zone: int,
    progress: bool,
) -> AgentResult:
    protocol = evaluate(policy, env_kwargs=env_kwargs, per_zone=per_zone, progress=progress)
    held_out, width, position, reach, hit = [], [], [], [], []
    for layout in layouts:
        result = run_layout(policy, layout, people, env_kwargs=env_kwargs, progress=progress)
        held_out.append(result.hit_rate())
        for person, (targets, hits) in zip(people, result.presentations(), strict=True):
            centres = layout.shoulder_positions(person.stature)[targets]
            width.append(np.asarray(layout.widths)[targets])
            position.append(centres.reshape(-1, 3))
            reach.append(np.linalg.norm(centres, axis=-1) / person.reach)
            hit.append(hits)
    matching = compare_with_recording(policy, recording, env_kwargs=env_kwargs, progress=progress)
    return AgentResult(
        label,
        protocol.overall.hit_rate,
        protocol.overall.time_to_reach,
        np.array(held_out),
        matching,
        np.concatenate(width),
        np.concatenate(position),
        np.concatenate(reach),
        np.concatenate(hit),
    )


def run_generalist(
    generalist: tuple[str, Policy, dict],
    specialist: tuple[str, Policy, dict],
    recording,
    *,
    n_layouts: int = 8,
    population: str = HELD_OUT_POPULATION,
    per_zone: int = 5,
    progress: bool = True,
) -> GeneralistResult:
    """Measure the generalist and the specialist on the three measures of the module.

    Parameters
    ----------
    generalist, specialist : (label, policy, env_kwargs)
        Each agent, with the environment options it was trained with; the held-out layouts
        lie inside the generalist's training region (:class:`rl.layout.TrainingRegion`).
    recording : str, Path or validation.recorded.RecordedTask
        Jang et al.'s recording.
    n_layouts : int
    population : str
        The held-out people (:func:`arm.population.parse_population`).
    per_zone : int
        The protocol's agents per zone.
    progress : bool

    Returns
    -------
    GeneralistResult
    """
    people = parse_population(population)
    region = TrainingRegion.from_env_kwargs(generalist[2])
    layouts = random_layouts(n_layouts, people, region)
    results = [
        _agent_result(label, policy, kwargs, layouts, people, recording, per_zone, progress)
        for label, policy, kwargs in (generalist, specialist)
    ]
    return GeneralistResult(results[0], results[1], tuple(layouts), tuple(people))


def write_generalist(result: GeneralistResult, out: str | Path) -> list[Path]:
    """Write ``generalist.md``, ``generalist.csv`` and ``generalist.png`` (all or none)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig = result.figure()
    try:
        png = png_bytes(fig, dpi=120)
    finally:
        plt.close(fig)
    files = {
        "generalist.md": result.markdown(),
        "generalist.csv": csv_text(result.table()),
        "generalist.png": png,
    }
    return write_file_set(out, files)


def add_parser(commands) -> None:
    parser = commands.add_parser(
        "generalist",
        help="does one agent serve every body and layout? the generalist beside a specialist",
    )
    add_policy_argument(parser, GENERALIST_POLICY, "the shipped generalist")
    parser.add_argument(
        "--specialist",
        default=str(SHIPPED_POLICY),
        help="run folder or policy file of the specialist it is compared with (default: the "
        "shipped human-like agent)",
    )
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    parser.add_argument("--layouts", type=int, default=8, help="held-out layouts")
    parser.add_argument("--population", default=HELD_OUT_POPULATION, help="held-out people")
    parser.add_argument("--per-zone", type=int, default=5, help="protocol agents per zone")
    parser.add_argument("--recording", type=Path, default=None, help="Jang et al.'s recording")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(run=_command)


def _command(args: argparse.Namespace) -> int:
    if args.layouts < 1 or args.per_zone < 1:
        raise UsageError("--layouts and --per-zone must be at least 1")
    recording = args.recording if args.recording is not None else default_recording()
    if recording is None or not Path(recording).is_file():
        raise UsageError(f"recording not found: {recording}")
    check_output_folder(args.out)
    agents = []
    for path in (args.policy, args.specialist):
        policy, env_kwargs = load_policy_or_fail(path)
        folder = Path(path) if Path(path).is_dir() else Path(path).parent
        agents.append((folder.name, policy, env_kwargs))
    try:
        result = run_generalist(
            agents[0],
            agents[1],
            recording,
            n_layouts=args.layouts,
            population=args.population,
            per_zone=args.per_zone,
            progress=not args.quiet,
        )
    except ValueError as error:
        raise UsageError(str(error)) from None
    print(result.markdown())
    try:
        paths = write_generalist(result, args.out)
    except (OSError, ValueError) as error:
        raise UsageError(f"cannot write into {args.out}: {error}") from None
    print(f"wrote {len(paths)} files into {args.out}")
    return 0
