"""``python -m validation``: evaluate a policy, run the Borg study, sweep tau_F.

Each subcommand writes its results as CSV into ``--out``. Bad input gives a one-line message
on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import csv
from collections.abc import Sequence
from pathlib import Path

from threecc.command_line import (
    ArgumentParser,
    UsageError,
    check_output_folder,
    json_object,
    run_command,
)
from threecc.files import atomic_path
from validation import borg_study, generalist, humanlike, layout_study, sweep
from validation.command_line import add_policy_argument, load_policy_or_fail
from validation.evaluate import evaluate, format_evaluation
from validation.video import check_video_path, record_agent


def write_csv(path: Path, rows: Sequence[dict]) -> Path:
    """Write dict rows as CSV atomically (columns from the first row)."""
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


def _positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text}")
    return value


def _evaluate(args: argparse.Namespace) -> int:
    check_output_folder(args.out)
    if args.video is not None:
        try:
            check_video_path(args.video)
        except ValueError as error:
            raise UsageError(f"--video: {error}") from None
    policy, env_kwargs = load_policy_or_fail(args.policy)
    env_kwargs.update(args.env_kwargs or {})
    try:
        evaluation = evaluate(  # checks env_kwargs first, before the evaluation's minutes
            policy,
            env_kwargs=env_kwargs,
            per_zone=args.per_zone,
            seed=args.seed,
            group=args.group,
            progress=not args.quiet,
            v_max=args.v_max,
        )
    except ValueError as error:
        raise UsageError(str(error)) from None
    print(format_evaluation(evaluation))
    if args.video is not None:
        try:
            video = record_agent(
                policy,
                args.video,
                env_kwargs=env_kwargs,
                group=args.group,
                seconds=args.video_seconds,
                seed=args.seed,
            )
        except (ValueError, RuntimeError, OSError) as error:
            raise UsageError(f"--video: {error}") from None
        print(f"wrote {video}")
    path = write_csv(args.out / "evaluation.csv", evaluation.rows())
    print(f"wrote {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(prog="python -m validation", description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)

    ev = commands.add_parser("evaluate", help="the thesis's measures of a policy in four zones")
    add_policy_argument(ev)
    ev.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    ev.add_argument("--per-zone", type=int, default=5, help="subjects per zone (default 5)")
    ev.add_argument("--seed", type=int, default=2020, help="seed of the subjects")
    ev.add_argument("--group", choices=("G1", "G2"), default="G1", help="rest group")
    ev.add_argument("--env-kwargs", type=json_object, help="JSON environment options")
    ev.add_argument(
        "--v-max",
        type=float,
        help="normaliser of v_A in m/s, to compare policies on one scale (default: the largest "
        "resting segment speed among the agents evaluated)",
    )
    ev.add_argument("--quiet", action="store_true", help="no progress bars")
    ev.add_argument(
        "--video",
        type=Path,
        metavar="PATH",
        help="also write one agent's episode (the first shoulder-bent subject) as a .gif, or "
        ".mp4 where ffmpeg is installed",
    )
    ev.add_argument(
        "--video-seconds",
        type=_positive_seconds,
        default=20.0,
        metavar="S",
        help="length of the --video, s (default 20; a frame takes tens of milliseconds)",
    )
    ev.set_defaults(run=_evaluate)

    borg_study.add_parser(commands)
    sweep.add_parser(commands)
    layout_study.add_parser(commands)
    humanlike.add_parser(commands)
    generalist.add_parser(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run_command(f"python -m validation {args.command}", args.run, args)
