"""threecc.command_line: the conventions every command line of the project shares."""

import argparse
import os
import subprocess
import sys

import pytest

import threecc
from threecc.command_line import (
    EXIT_INTERRUPTED,
    EXIT_USAGE,
    ArgumentParser,
    UsageError,
    check_output_folder,
    json_object,
    run_command,
)


def parser_with_subcommand():
    parser = ArgumentParser(prog="tool", description="A tool.")
    commands = parser.add_subparsers(dest="command", required=True)
    study = commands.add_parser("study", help="run the study")
    study.add_argument("--subjects", default="22,2", help="male,female counts")
    study.add_argument("--seed", type=int, default=7, help="seed of the subjects")
    study.add_argument("--per-zone", type=int, default=5, help="subjects per zone (default 5)")
    study.add_argument("--out", help="output folder")
    study.add_argument("--quiet", action="store_true", help="no progress bars")
    study.add_argument("--shift", type=float, help="a signed number")
    return parser


@pytest.mark.parametrize("value", ["-1,2", "-1", "-0.5", "-1e3", "-.5"])
def test_values_that_look_negative_are_values(value):
    args = parser_with_subcommand().parse_args(["study", "--subjects", value])
    assert args.subjects == value


def test_a_real_unknown_option_is_still_an_error(capsys):
    with pytest.raises(SystemExit) as caught:
        parser_with_subcommand().parse_args(["study", "--subjects", "--seed", "3"])
    assert caught.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == [
        "tool study: error: argument --subjects: expected one argument (see tool study --help)"
    ]


def test_version_on_the_command_and_its_subcommands(capsys):
    for argv, prog in ((["--version"], "tool"), (["study", "--version"], "tool study")):
        with pytest.raises(SystemExit) as caught:
            parser_with_subcommand().parse_args(argv)
        assert caught.value.code == 0
        assert capsys.readouterr().out == f"{prog} {threecc.__version__}\n"


def test_help_shows_the_description_and_the_defaults(capsys):
    with pytest.raises(SystemExit):
        parser_with_subcommand().parse_args(["study", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "run the study" in text.split("options:")[0]  # the help became the description
    assert "male,female counts (default: 22,2)" in text
    assert "seed of the subjects (default: 7)" in text
    assert "subjects per zone (default 5)" in text  # already named: not twice
    assert "(default: None)" not in text and "(default: False)" not in text


def run(*command):
    result = subprocess.run([sys.executable, *command], capture_output=True, text=True, timeout=300)
    return result


@pytest.mark.parametrize(
    ("command", "prog"),
    [
        (["-m", "threecc.cli"], "threecc"),
        (["-m", "threecc.cli", "simulate"], "threecc simulate"),
        (["-m", "validation"], "python -m validation"),
        (["-m", "validation", "evaluate"], "python -m validation evaluate"),
        (["-m", "validation", "borg-study"], "python -m validation borg-study"),
        (["-m", "validation", "sweep"], "python -m validation sweep"),
    ],
)
def test_every_command_answers_version(command, prog):
    result = run(*command, "--version")
    assert result.returncode == 0, result.stderr
    assert result.stdout == f"{prog} {threecc.__version__}\n"


@pytest.mark.parametrize("subcommand", ["evaluate", "borg-study", "sweep"])
def test_the_study_subcommands_describe_themselves_with_defaults(subcommand):
    result = run("-m", "validation", subcommand, "--help")
    assert result.returncode == 0, result.stderr
    blocks = result.stdout.split("\n\n")
    assert blocks[0].startswith("usage:")
    assert not blocks[1].startswith("options:"), "no description between usage and options"
    assert "(default: results" in " ".join(result.stdout.split())  # --out


def test_subjects_with_a_minus_sign_reach_the_subjects_check():
    result = run("-m", "validation", "borg-study", "--subjects", "-1,2", "--quiet")
    assert result.returncode == 2
    assert "--subjects" in result.stderr and "-1,2" in result.stderr
    assert "expected one argument" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_run_command_reports_a_usage_error_in_one_line(capsys):
    def fails(name):
        raise UsageError(f"--seed must be >= 0, got {name}")

    assert run_command("tool study", fails, "-1") == EXIT_USAGE
    assert capsys.readouterr().err == "tool study: error: --seed must be >= 0, got -1\n"


def test_run_command_passes_the_status_and_reports_an_interruption(capsys):
    assert run_command("tool study", lambda: 3) == 3

    def interrupted():
        raise KeyboardInterrupt

    assert run_command("tool study", interrupted) == EXIT_INTERRUPTED
    assert capsys.readouterr().err == "tool study: interrupted\n"


def test_run_command_lets_other_errors_through():
    def broken():
        raise RuntimeError("a bug")

    with pytest.raises(RuntimeError, match="a bug"):
        run_command("tool study", broken)


def test_json_object_accepts_only_an_object():
    assert json_object('{"tau_f": 0.1, "effort": "3cc-r"}') == {"tau_f": 0.1, "effort": "3cc-r"}
    with pytest.raises(argparse.ArgumentTypeError, match="not JSON"):
        json_object("{tau_f: 0.1}")
    with pytest.raises(argparse.ArgumentTypeError, match="must be a JSON object"):
        json_object("[0.1]")


def test_check_output_folder_takes_a_folder_to_be_made(tmp_path):
    assert check_output_folder(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # checked, not made
    assert check_output_folder(tmp_path) == tmp_path


def test_check_output_folder_refuses_a_file(tmp_path):
    (tmp_path / "results").write_text("keep me")
    with pytest.raises(UsageError, match="is a file, not a folder"):
        check_output_folder(tmp_path / "results")
    with pytest.raises(UsageError, match="is not a writable folder"):
        check_output_folder(tmp_path / "results" / "inside")


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into any folder")
def test_check_output_folder_refuses_a_read_only_parent(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    try:
        with pytest.raises(UsageError, match="is not a writable folder"):
            check_output_folder(locked / "results")
    finally:
        locked.chmod(0o700)
