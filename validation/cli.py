"""``python -m validation``: evaluate a policy, run the Borg study, sweep tau_F.

Each subcommand writes its results as CSV into ``--out``. Bad input gives a one-line message
on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from threecc.command_line import ArgumentParser
from threecc.files import atomic_path
from validation.protocol import SHIPPED_POLICY


class UsageError(Exception):
    """Bad input: reported as one line on stderr with exit status 2."""


class _Parser(ArgumentParser):
    """threecc's: one-line errors, ``--version``, descriptions and defaults in ``--help``."""


def write_csv(path: Path, rows: Sequence[dict]) -> Path:
    """Write dict rows as CSV atomically (columns from the first row)."""
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


def load_policy_or_fail(path: str):
    """``(policy, env_kwargs)`` from a run folder or policy file, or UsageError."""
    from rl import load_policy
    from validation.evaluate import policy_env_kwargs

    if not Path(path).exists():
        raise UsageError(f"policy file not found: {path}")
    try:
        return load_policy(path), policy_env_kwargs(path)
    except (OSError, ValueError, RuntimeError, KeyError) as error:
        raise UsageError(f"cannot load policy {path}: {error}") from None


def env_kwargs_argument(text: str) -> dict:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise argparse.ArgumentTypeError(f"not JSON: {error}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError("must be a JSON object")
    return value


def check_out_folder(path: Path) -> Path:
    """`path` if it can be an output folder (absent, or a folder), else UsageError."""
    if path.exists() and not path.is_dir():
        raise UsageError(f"--out {path} is a file, not a folder; name a folder for the results")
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
    from validation.evaluate import evaluate, format_evaluation

    check_out_folder(args.out)
    if args.video is not None:
        from validation.video import check_video_path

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
        from validation.video import record_agent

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


def add_policy_argument(parser: argparse.ArgumentParser) -> None:
    """``--policy``, defaulting to the shipped policy (evaluate and borg-study)."""
    parser.add_argument(
        "--policy",
        default=str(SHIPPED_POLICY),
        help="run folder or policy file of rl.train (default: the shipped policy); read as "
        "data (weights only, never pickled code: a file from elsewhere cannot run code)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="python -m validation", description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    ev = commands.add_parser("evaluate", help="the thesis's measures of a policy in four zones")
    add_policy_argument(ev)
    ev.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    ev.add_argument("--per-zone", type=int, default=5, help="subjects per zone (default 5)")
    ev.add_argument("--seed", type=int, default=2020, help="seed of the subjects")
    ev.add_argument("--group", choices=("G1", "G2"), default="G1", help="rest group")
    ev.add_argument("--env-kwargs", type=env_kwargs_argument, help="JSON environment options")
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

    from validation import borg_study, generalist, humanlike, layout_study, sweep

    borg_study.add_parser(commands)
    sweep.add_parser(commands)
    layout_study.add_parser(commands)
    humanlike.add_parser(commands)
    generalist.add_parser(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except UsageError as error:
        print(f"python -m validation {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
