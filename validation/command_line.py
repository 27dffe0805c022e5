"""What the subcommands of ``python -m validation`` share: the policy option and its loading.

Each subcommand's module (:mod:`validation.borg_study`, :mod:`validation.layout_study`,
:mod:`validation.humanlike`, ...) adds its parser with these, checks ``--out`` with
:func:`threecc.command_line.check_output_folder` and raises
:class:`threecc.command_line.UsageError` for input the user can fix; :func:`validation.cli.main`
reports it as one line with exit status 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rl import load_policy
from threecc.command_line import UsageError
from validation.evaluate import policy_env_kwargs
from validation.protocol import SHIPPED_POLICY, Policy

__all__ = ["add_policy_argument", "load_policy_or_fail"]


def add_policy_argument(
    parser: argparse.ArgumentParser,
    default: Path = SHIPPED_POLICY,
    what: str = "the shipped policy",
) -> None:
    """``--policy``, by default `default` (:data:`validation.protocol.SHIPPED_POLICY`)."""
    parser.add_argument(
        "--policy",
        default=str(default),
        help=f"run folder or policy file of rl.train (default: {what}); read as "
        "data (weights only, never pickled code: a file from elsewhere cannot run code)",
    )


def load_policy_or_fail(path: str) -> tuple[Policy, dict]:
    """``(policy, env_kwargs)`` from a run folder or policy file.

    Raises
    ------
    UsageError
        If `path` does not exist or does not hold a policy.
    """
    if not Path(path).exists():
        raise UsageError(f"policy file not found: {path}")
    try:
        return load_policy(path), policy_env_kwargs(path)
    except (OSError, ValueError, RuntimeError, KeyError) as error:
        raise UsageError(f"cannot load policy {path}: {error}") from None
