"""What every command line of the project is built on: its parser, its errors, its JSON options.

:class:`ArgumentParser` is :class:`argparse.ArgumentParser` with the project's conventions:

- a usage error is one line on stderr and exit status 2 (not argparse's usage block);
- ``--version`` on the command and on each subcommand, printing the distribution's version;
- a subcommand's ``help`` is also its description, so ``COMMAND --help`` says what it does;
- an option's default is shown in ``--help`` (unless it has none, or its help text names it);
- a value such as ``-1,2`` or ``-1e3`` is taken as the option's value (Python 3.13's rule), not
  as an unknown option, so it reaches the option's own check and its message.

A command raises :class:`UsageError` for input the user can fix, and its ``main`` calls it
through :func:`run_command`, which turns that error into the same one line and exit status 2
(and Ctrl-C into one line and status 130). :func:`json_object` is the ``type`` of an option
that takes a JSON object, such as ``--env-kwargs '{"tau_f": 0.1}'``; a command that writes its
results into a folder checks ``--out`` with :func:`check_output_folder` before its work.

Examples
--------
>>> parser = ArgumentParser(prog="tool")
>>> _ = parser.add_argument("--subjects", default="22,2", help="male,female")
>>> parser.parse_args(["--subjects", "-1,2"]).subjects
'-1,2'
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import typing
from collections.abc import Callable
from pathlib import Path

from threecc._version import __version__

__all__ = [
    "EXIT_INTERRUPTED",
    "EXIT_USAGE",
    "ArgumentParser",
    "HelpFormatter",
    "UsageError",
    "check_output_folder",
    "json_object",
    "run_command",
]

#: Exit status of bad input: argparse's, and every command's.
EXIT_USAGE = 2
#: Exit status after Ctrl-C (128 + SIGINT, as a shell reports it).
EXIT_INTERRUPTED = 130

# Python 3.13's test for "this looks like a negative number, not an option"; 3.10 to 3.12 take
# only plain numbers such as -1 or -0.5.
_NEGATIVE_NUMBER = re.compile(r"^-\.?\d")


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Appends ``(default: …)`` to an option's help unless it has no default or names it."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if default is None or default is False or default is argparse.SUPPRESS:
            return text
        if "default" in text:
            return text
        return super()._get_help_string(action)


class _SubcommandsAction(argparse._SubParsersAction):
    def add_parser(self, name: str, **kwargs):
        if "help" in kwargs and "description" not in kwargs:
            kwargs["description"] = kwargs["help"]
        return super().add_parser(name, **kwargs)


class ArgumentParser(argparse.ArgumentParser):
    """:class:`argparse.ArgumentParser` with the conventions of the module docstring.

    Subcommands made with ``add_subparsers().add_parser()`` are of the same class (argparse's
    default `parser_class`), and so follow the same conventions.
    """

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER
        self.register("action", "parsers", _SubcommandsAction)
        if self.add_help:
            self.add_argument(
                "--version",
                action="version",
                version=f"{self.prog} {__version__}",
                help="print the version and exit",
            )

    def error(self, message: str) -> typing.NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class UsageError(ValueError):
    """Bad input the user can fix; the message is one line, meant for the terminal.

    :func:`run_command` reports it as ``PROG: error: MESSAGE`` on stderr with exit status
    :data:`EXIT_USAGE`. A library function may raise it too: it is a :class:`ValueError`.
    """


def run_command(prog: str, command: Callable[..., int], *args) -> int:
    """``command(*args)``, with a :class:`UsageError` or Ctrl-C reported as one line on stderr.

    Parameters
    ----------
    prog : str
        The command as the user typed it, e.g. ``"python -m validation borg-study"``: the
        start of the line.
    command : callable
        Returns the exit status.

    Returns
    -------
    int
        `command`'s status; :data:`EXIT_USAGE` after a :class:`UsageError`,
        :data:`EXIT_INTERRUPTED` after Ctrl-C.

    Examples
    --------
    >>> def fails():
    ...     raise UsageError("--out results is a file, not a folder")
    >>> import contextlib, io
    >>> with contextlib.redirect_stderr(io.StringIO()) as err:
    ...     status = run_command("tool run", fails)
    >>> status, err.getvalue()
    (2, 'tool run: error: --out results is a file, not a folder\\n')
    """
    try:
        return command(*args)
    except UsageError as error:
        print(f"{prog}: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def json_object(text: str) -> dict:
    """An option's value read as a JSON object (the ``type`` of such an option).

    Raises
    ------
    argparse.ArgumentTypeError
        If `text` is not JSON or not an object: argparse's one-line usage error names the option.

    Examples
    --------
    >>> json_object('{"tau_f": 0.1}')
    {'tau_f': 0.1}
    >>> json_object("[1]")
    Traceback (most recent call last):
    ...
    argparse.ArgumentTypeError: must be a JSON object such as '{"tau_f": 0.1}'
    """
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise argparse.ArgumentTypeError(f"not JSON: {error}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError("must be a JSON object such as '{\"tau_f\": 0.1}'")
    return value


def check_output_folder(folder: str | os.PathLike) -> Path:
    """`folder` if it is, or can be made, a writable folder for a command's results.

    Checked before the work, so that minutes of simulation do not end in a refused write.

    Raises
    ------
    UsageError
        If `folder` exists and is not a folder, or its nearest existing ancestor is not a
        writable folder.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"--out {folder} is a file, not a folder; name a folder for the results")
    existing = folder
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
        raise UsageError(f"--out {folder}: {existing} is not a writable folder")
    return folder
