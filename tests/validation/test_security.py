"""Files from elsewhere are data, bad input fails before the work, the sweep stays local.

``python -m validation evaluate`` and ``sweep`` on crafted or damaged files: one line on stderr
and exit status 2 before any evaluation or training; a pickle payload never runs; every write
of a sweep stays inside ``--out``; its local Ray instance listens on 127.0.0.1 only and goes
away with the sweep.
"""

from __future__ import annotations

import ipaddress
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import torch

from rl.policy import ActorCritic, Policy, _policy_payload
from validation import cli
from validation.protocol import SHIPPED_POLICY
from validation.sweep import (
    MAX_TAU_VALUES,
    MEASURES,
    SweepConfig,
    SweepPoint,
    _loopback_only,
    run_sweep,
)

REPO = Path(__file__).resolve().parents[2]


def _exit_status(argv):
    try:
        return cli.main(argv)
    except SystemExit as error:
        return error.code


def _fails_in_one_line(argv, capsys, *, within=20.0):
    tic = time.perf_counter()
    assert _exit_status(argv) == 2
    seconds = time.perf_counter() - tic
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    # Before the work: an evaluation or a training takes minutes, these checks a moment (the
    # bound is loose for a shared, loaded machine).
    assert seconds < within, seconds
    return err


class _Payload:
    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _policy_folder(folder: Path, **payload_changes) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    network = ActorCritic(26, 4, [-1.0] * 4, [1.0] * 4, hidden_units=8)
    payload = _policy_payload(network) | payload_changes
    torch.save(payload, folder / "policy.pt")
    return folder


# ---------------------------------------------------------------------------- evaluate
def test_evaluate_with_an_unknown_environment_option(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["evaluate", "--policy", str(SHIPPED_POLICY), "--out", str(out)]
    err = _fails_in_one_line([*argv, "--env-kwargs", '{"foo": 1}', "--quiet"], capsys)
    assert "foo" in err and err.startswith("python -m validation evaluate: error:")
    assert not out.exists()


def test_evaluate_a_policy_whose_settings_json_holds_a_list(tmp_path, capsys):
    folder = _policy_folder(tmp_path / "policy")
    (folder / "settings.json").write_text("[1, 2]")
    err = _fails_in_one_line(["evaluate", "--policy", str(folder), "--quiet"], capsys)
    assert "must hold a JSON object" in err and "list" in err


def test_evaluate_a_policy_file_with_config_none(tmp_path, capsys):
    folder = _policy_folder(tmp_path / "policy", config=None)
    err = _fails_in_one_line(["evaluate", "--policy", str(folder), "--quiet"], capsys)
    assert "'config' must be a dict" in err


def test_evaluate_out_naming_an_existing_file(tmp_path, capsys):
    out = tmp_path / "results.csv"
    out.write_text("keep me")
    argv = ["evaluate", "--policy", str(SHIPPED_POLICY), "--out", str(out), "--quiet"]
    err = _fails_in_one_line(argv, capsys)
    assert "is a file, not a folder" in err
    assert out.read_text() == "keep me"


def test_evaluate_a_crafted_policy_does_not_run_its_payload(tmp_path, capsys):
    marker = tmp_path / "marker"
    folder = _policy_folder(tmp_path / "policy", extra=_Payload(marker))
    err = _fails_in_one_line(["evaluate", "--policy", str(folder), "--quiet"], capsys)
    assert "not loaded" in err and "could run code" in err
    assert not marker.exists()


def test_a_clean_policy_saved_by_policy_save_passes_the_checks(tmp_path):
    from rl import load_policy

    path = tmp_path / "policy.pt"
    Policy(ActorCritic(26, 4, [-1.0] * 4, [1.0] * 4, hidden_units=8)).save(path)
    assert load_policy(path).action_size == 4
    assert oct(path.stat().st_mode & 0o777) == "0o644"


# ---------------------------------------------------------------------------- sweep input
def test_sweep_out_naming_a_file(tmp_path, capsys):
    out = tmp_path / "sweep.txt"
    out.write_text("keep me")
    err = _fails_in_one_line(["sweep", "--out", str(out), "--backend", "local"], capsys)
    assert "is a file, not a folder" in err and out.read_text() == "keep me"


def test_a_sweep_folder_holding_a_link_is_refused_before_any_write(tmp_path, capsys):
    out, elsewhere = tmp_path / "sweep", tmp_path / "elsewhere"
    (out / "runs").mkdir(parents=True)
    elsewhere.mkdir()
    (out / "runs" / "3cc-r_tau0.1").symlink_to(elsewhere, target_is_directory=True)
    argv = ["sweep", "--out", str(out), "--tau-f", "0.1", "--effort", "3cc-r", "--backend", "local"]
    err = _fails_in_one_line(argv, capsys)
    assert "symbolic link (runs/3cc-r_tau0.1)" in err
    assert not any(elsewhere.iterdir()) and not (out / "points").exists()


def test_sweep_grid_of_1e18_points_is_refused_at_once(tmp_path, capsys):
    argv = ["sweep", "--out", str(tmp_path), "--tau-grid", "0", "1e9", "1e-9"]
    err = _fails_in_one_line(argv, capsys, within=5.0)
    assert f"at most {MAX_TAU_VALUES}" in err and "1e+18 values" in err
    assert not any(tmp_path.iterdir())


def test_sweep_point_record_without_config(tmp_path, capsys):
    (tmp_path / "points").mkdir()
    record = {"format": "validation.sweep.point/1", "effort": "3cc-r", "tau_f": 0.1}
    (tmp_path / "points" / "3cc-r_tau0.1.json").write_text(json.dumps(record))
    argv = ["sweep", "--out", str(tmp_path), "--tau-f", "0.1", "--effort", "3cc-r"]
    err = _fails_in_one_line([*argv, "--backend", "local", "--quiet"], capsys)
    assert "3cc-r_tau0.1.json is damaged" in err and "'config'" in err and "delete it" in err


def _fake_point(point, config, run_dir):
    measures = dict.fromkeys(MEASURES, 0.5)
    return {"overall": {**measures, "naturalness": 2.0, "n_agents": 1}}


def _incomplete_point(point, config, run_dir):
    return {"overall": {"distance": 0.1}, "files": {"../../escaped.txt": "outside"}}


def test_a_point_record_is_data_and_an_incomplete_one_fails_its_point(tmp_path):
    # Trials write their run folders themselves, inside --out; what a record carries back is
    # only data for the point's JSON (no file shipped back, so no path to follow).
    out = tmp_path / "a" / "sweep"
    result = run_sweep(
        (0.1,), ("3cc-r",), out=out, backend="local", progress=False, point_fn=_incomplete_point
    )
    [message] = result.failed.values()
    assert message.startswith("ValueError: the point's record lacks the measures time_to_reach")
    assert not [p for p in tmp_path.rglob("*") if p.is_file()]


def test_stale_temporaries_of_the_sweep_are_removed_at_start(tmp_path):
    (tmp_path / "points").mkdir()
    stale = [tmp_path / ".sweep.csv.0a1b2c3d4e5f.tmp", tmp_path / "points" / ".x.json.abc.tmp"]
    for path in stale:
        path.write_text("half")
    kept = tmp_path / "points" / "notes.tmp"
    kept.write_text("mine")
    run_sweep(
        (0.1,), ("3cc-r",), out=tmp_path, backend="local", progress=False, max_points=1,
        point_fn=_fake_point,
    )  # fmt: skip
    assert not any(p.exists() for p in stale) and kept.exists()


# ---------------------------------------------------------------------------- sweep checkpoints
TINY = {
    "env_kwargs": {"dt": 0.5},
    "num_envs": 2,
    "num_steps": 32,
    "minibatch_size": 32,
    "update_epochs": 1,
    "total_steps": 128,
    "seed": 3,
}


def test_a_point_whose_checkpoint_lacks_settings_restarts(tmp_path):
    # Before, resume raised KeyError('settings'), which the sweep did not expect: the point
    # failed on every attempt. Now the checkpoint is refused as damaged and the point trains
    # from the start. (A checkpoint with a pickle payload is refused the same way, before
    # anything in it is created: tests/rl/test_policy_security.py.)
    from rl import PPOSettings
    from rl.train import train

    config = SweepConfig(PPOSettings(**TINY), per_zone=1, checkpoint_every=1)
    point = SweepPoint("3cc-r", 0.1)
    run_dir = tmp_path / "runs" / point.key
    train(config.settings_for(point), run_dir, max_updates=1, progress=False)
    state = torch.load(run_dir / "checkpoint.pt", weights_only=True)
    del state["settings"]
    torch.save(state, run_dir / "checkpoint.pt")
    result = run_sweep(
        (0.1,), ("3cc-r",), out=tmp_path, config=config, backend="local", progress=False
    )
    assert not result.failed and [p.key for p in result.trained] == [point.key]
    assert json.loads((run_dir / "run.json").read_text())["resumed"] == []  # a fresh start


# ---------------------------------------------------------------------------- Ray on loopback
def _descendants(pid: int) -> set[int]:
    table = subprocess.run(["ps", "-eo", "pid=,ppid="], capture_output=True, text=True).stdout
    children: dict[int, list[int]] = {}
    for line in table.splitlines():
        child, parent = map(int, line.split())
        children.setdefault(parent, []).append(child)
    found, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            if child not in found:
                found.add(child)
                todo.append(child)
    return found


def _listening(pids: set[int]) -> list[tuple[str, str]]:
    """(address, process) of every listening TCP socket of `pids`, from ``ss -ltnpH``."""
    table = subprocess.run(["ss", "-ltnpH"], capture_output=True, text=True).stdout
    sockets = []
    for line in table.splitlines():
        owners = {int(p) for p in re.findall(r"pid=(\d+)", line)}
        if owners & pids:
            local = line.split()[3]
            sockets.append((local.rpartition(":")[0].strip("[]"), line.split("users:")[-1]))
    return sockets


def _is_loopback(address: str) -> bool:
    ip = ipaddress.ip_address(address)
    ip = getattr(ip, "ipv4_mapped", None) or ip
    return ip.is_loopback


def test_the_single_machine_switch_is_set_only_while_a_local_instance_starts(monkeypatch):
    # The switch that keeps a local Ray instance on 127.0.0.1 is inherited by the processes
    # the instance starts, and the caller's environment is restored afterwards.
    ray = pytest.importorskip("ray")
    from ray._private import ray_constants

    monkeypatch.delenv("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", raising=False)
    constant = ray_constants.ENABLE_RAY_CLUSTER
    with _loopback_only(ray):
        assert os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] == "0"
        assert ray_constants.ENABLE_RAY_CLUSTER is False
    assert "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER" not in os.environ
    assert ray_constants.ENABLE_RAY_CLUSTER == constant


def _alive(pids: set[int]) -> set[int]:
    alive = set()
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":  # a zombie has exited; only its parent's wait is missing
            alive.add(pid)
    return alive


_DRIVER = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    from validation.sweep import run_sweep

    def point(point, config, run_dir, started=sys.argv[2]):  # sys.argv is the worker's there
        Path(started).touch()
        time.sleep(600)

    run_sweep((0.1,), ("3cc-r",), out=sys.argv[1], num_cpus=1, progress=False, point_fn=point)
    """
)


@pytest.mark.skipif(shutil.which("ss") is None, reason="needs ss (iproute2)")
def test_a_local_sweep_listens_on_loopback_only_and_sigterm_leaves_no_ray_process(tmp_path):
    # One Ray start for both: the driver's instance is watched until its trial runs (Ray's
    # servers, agents and the trial's worker are all up by then), then the driver is killed.
    pytest.importorskip("ray")
    started = tmp_path / "started"
    driver = subprocess.Popen(
        [sys.executable, "-c", _DRIVER, str(tmp_path / "out"), str(started)],
        cwd=REPO,
        env={**os.environ, "XDG_STATE_HOME": str(tmp_path / "state")},  # not the user's
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    seen: list[tuple[str, str]] = []
    processes: set[int] = set()

    def watch():
        mine = _descendants(driver.pid)
        processes.update(mine)
        seen.extend(_listening(mine | {driver.pid}))

    try:
        deadline = time.monotonic() + 600.0
        while not started.exists() and time.monotonic() < deadline and driver.poll() is None:
            watch()
            time.sleep(0.5)
        assert started.exists(), driver.stderr.read() if driver.poll() is not None else ""
        watch()
        names = " ".join(owner for _, owner in seen)
        assert "gcs_server" in names and "raylet" in names, seen  # the watch saw Ray's servers
        outside = sorted({(a, o) for a, o in seen if not _is_loopback(a)})
        assert not outside, outside
        driver.send_signal(signal.SIGTERM)
        driver.wait(timeout=120)
        deadline = time.monotonic() + 60.0
        while _alive(processes) and time.monotonic() < deadline:
            time.sleep(0.5)
        assert not _alive(processes), _alive(processes)
    finally:
        if driver.poll() is None:
            driver.kill()
            driver.wait()
