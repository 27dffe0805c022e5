"""The tau_F sweep: grid, Pareto front, results, resume after a kill, retries, bad input.

A tiny configuration (two PPO updates, a 0.5 s control period, one agent per zone) keeps each
point to a few seconds. The reference sweep runs locally (backend "local"); the Ray Tune tests
share one local Ray instance with two CPUs (each start of Ray, and of each trial's worker, costs
seconds of CPU), and train for real only where they compare with the reference.
"""

import glob
import hashlib
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from rl import PPOSettings, load_policy
from rl.train import train
from validation import cli
from validation.evaluate import evaluate
from validation.sweep import (
    MEASURES,
    THESIS_TAU_F,
    TIMING_COLUMNS,
    SweepConfig,
    SweepPoint,
    _ray,
    pareto_front,
    read_sweep_csv,
    run_sweep,
    tau_grid,
)

REPO = Path(__file__).resolve().parents[2]
TINY_OVERRIDES = {
    "env_kwargs": {"dt": 0.5},
    "num_envs": 2,
    "num_steps": 32,
    "minibatch_size": 32,
    "update_epochs": 1,
}
TINY_SETTINGS = {"total_steps": 128, "seed": 3, **TINY_OVERRIDES}
TINY = PPOSettings(**TINY_SETTINGS)
CONFIG = SweepConfig(TINY, per_zone=1, checkpoint_every=1)
TAUS, EFFORTS = (0.1,), ("3cc-r", "instantaneous")
CLI_TINY = [
    "--tau-f", "0.1",
    "--total-steps", "128",
    "--seed", "3",
    "--settings", json.dumps(TINY_OVERRIDES),
    "--per-zone", "1",
    "--checkpoint-every", "1",
]  # fmt: skip


def exit_status(argv):
    """``python -m validation`` in this process: argparse's errors exit, the others return."""
    try:
        return cli.main(argv)
    except SystemExit as error:
        return error.code


def results(rows):
    """Rows without the columns that measure time."""
    return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in rows]


def absolute_results(rows):
    """:func:`results` without the columns relative to the whole sweep: v_A (and so η) divides
    by the largest resting speed over all its points (thesis eq. 5.6), so a sweep of one of
    the reference's points normalises differently; its rest_speed is absolute."""
    relative = {"v_A", "naturalness", "v_max"}
    return [{k: v for k, v in row.items() if k not in relative} for row in results(rows)]


@pytest.fixture(autouse=True, scope="module")
def own_trust_records(tmp_path_factory):
    # The ids of the Tune experiments a sweep started (and so may restore), recorded outside
    # --out: the tests' own, not the user's; the killed driver below inherits the variable.
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("XDG_STATE_HOME", str(tmp_path_factory.mktemp("state")))
        yield


@pytest.fixture(autouse=True, scope="module")
def one_torch_thread():
    # As in the sweep's workers: tiny policy calls are much slower on two busy cores.
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def ray_local():
    """The sweep's own local Ray instance (on loopback), started once for the module."""
    ray = pytest.importorskip("ray")
    with _ray(None, 2):
        yield ray


@pytest.fixture
def by_value(ray_local):
    """Ray's workers cannot import this module: its point functions travel by value."""
    ray_local.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield
    ray_local.cloudpickle.unregister_pickle_by_value(sys.modules[__name__])


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The miniature sweep, both points trained and evaluated in this process (no Ray)."""
    out = tmp_path_factory.mktemp("sweep")
    return run_sweep(TAUS, EFFORTS, out=out, config=CONFIG, backend="local", progress=False)


# ----------------------------------------------------------------------------------------------
# Grid and Pareto front
# ----------------------------------------------------------------------------------------------
def test_thesis_grid_is_0_to_0_5_in_steps_of_0_02():
    assert len(THESIS_TAU_F) == 26
    assert THESIS_TAU_F == tuple(k / 50 for k in range(26))


def test_tau_grid_includes_a_stop_on_the_grid_and_rounds():
    assert tau_grid(0.0, 0.3, 0.1) == (0.0, 0.1, 0.2, 0.3)
    assert tau_grid(0.1, 0.35, 0.1) == (0.1, 0.2, 0.3)
    assert tau_grid(0.2, 0.2, 0.05) == (0.2,)


@pytest.mark.parametrize(
    ("args", "word"),
    [((-0.1, 0.5, 0.1), "start"), ((0.5, 0.1, 0.1), "stop"), ((0, 0.5, 0), "step"),
     ((0, math.inf, 0.1), "stop"), ((0, 0.5, math.nan), "step")],
)  # fmt: skip
def test_tau_grid_rejects_bad_bounds(args, word):
    with pytest.raises(ValueError, match=word):
        tau_grid(*args)


def test_sweep_point_validates_and_names_its_file():
    assert SweepPoint("3cc-r", 0.1).key == "3cc-r_tau0.1"
    assert SweepPoint("instantaneous", 0.0).key == "instantaneous_tau0"
    assert SweepPoint("3cc-r", 0.1 + 0.2) == SweepPoint("3cc-r", 0.3)
    with pytest.raises(ValueError, match="effort"):
        SweepPoint("3cc", 0.1)
    with pytest.raises(ValueError, match="tau_f"):
        SweepPoint("3cc-r", -0.02)


def test_pareto_front_by_hand():
    # (eta, cost): A (3.0, 0.10) best cost; B (3.5, 0.20) dominated by D (3.9, 0.20) (tie in
    # cost, better eta); C (3.2, 0.30) dominated by B and D; D best eta; E equals D exactly, so
    # neither dominates the other; F has a NaN.
    eta = [3.0, 3.5, 3.2, 3.9, 3.9, math.nan]
    cost = [0.10, 0.20, 0.30, 0.20, 0.20, 0.05]
    assert pareto_front(eta, cost).tolist() == [True, False, False, True, True, False]
    assert pareto_front([], []).tolist() == []
    with pytest.raises(ValueError, match="same length"):
        pareto_front([1.0, 2.0], [1.0])


# ----------------------------------------------------------------------------------------------
# The miniature sweep: its results, a killed driver resumed on Ray Tune, retries
# ----------------------------------------------------------------------------------------------
def test_sweep_writes_csv_and_figure_of_independently_evaluated_points(reference):
    out = reference.csv.parent
    assert [p.key for p in reference.trained] == ["3cc-r_tau0.1", "instantaneous_tau0.1"]
    assert read_sweep_csv(reference.csv) == reference.rows
    assert reference.figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert reference.figure.stat().st_size > 20_000
    for row in reference.rows:
        point = SweepPoint(row["effort"], row["tau_f"])
        run_dir = out / "runs" / point.key
        settings = json.loads((run_dir / "settings.json").read_text())
        assert settings["env_kwargs"] == {"dt": 0.5, "effort": row["effort"], "tau_f": 0.1}
        assert settings["torch_threads"] == 1
        assert not (run_dir / "checkpoint.pt").exists()
        # The same measures straight from the trained policy, without the sweep.
        env_kwargs = settings["env_kwargs"]
        # v_A is normalised by the largest resting speed over the whole sweep (thesis eq. 5.6).
        summary = evaluate(
            load_policy(run_dir),
            env_kwargs=env_kwargs,
            per_zone=1,
            progress=False,
            v_max=row["v_max"],
        )
        expected = summary.overall.as_dict()
        assert {m: row[m] for m in (*MEASURES, "naturalness")} == {
            m: expected[m] for m in (*MEASURES, "naturalness")
        }
        assert row["n_agents"] == 4 and row["total_steps"] == 128
        # Alone in its effort model, each point is its model's Pareto front.
        assert row["pareto_distance"] and row["pareto_time_to_reach"]


# A driver of the miniature sweep on the tests' Ray instance, two CPUs per point so that the
# points run one after the other: the first trains and is evaluated; the second waits for the
# kill (its worker dies with the driver: Ray ends the actors of a finished job).
_KILLED_DRIVER = textwrap.dedent(
    """
    import json, os, sys, time
    from pathlib import Path
    from rl import PPOSettings
    from validation.sweep import SweepConfig, run_point, run_sweep

    out, marks, address, settings = sys.argv[1:]

    def point(point, config, run_dir, marks=Path(marks)):  # sys.argv is the worker's there
        try:
            os.close(os.open(marks / "first", os.O_CREAT | os.O_EXCL))
        except FileExistsError:
            (marks / "second").touch()
            time.sleep(3600)
        return run_point(point, config, run_dir)

    config = SweepConfig(PPOSettings(**json.loads(settings)), per_zone=1, checkpoint_every=1)
    run_sweep(
        (0.1,), ("3cc-r", "instantaneous"), out=out, config=config, address=address,
        cpus_per_point=2, progress=False, point_fn=point,
    )
    """
)


def test_resume_after_kill_does_not_rerun_finished_points_and_gives_the_local_results(
    reference, ray_local, tmp_path
):
    out, marks = tmp_path / "sweep", tmp_path / "marks"
    marks.mkdir()
    address = ray_local.get_runtime_context().gcs_address
    settings = json.dumps(TINY_SETTINGS)
    driver = subprocess.Popen(
        [sys.executable, "-c", _KILLED_DRIVER, str(out), str(marks), address, settings],
        cwd=REPO,
        start_new_session=True,
        # Tune saves its experiment at every step here (by default at most every 10 s). The
        # tests' instance is in Ray's single-machine mode (on loopback), so its drivers too.
        env={
            **os.environ,
            "TUNE_GLOBAL_CHECKPOINT_S": "0",
            "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0",
        },
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        deadline = time.monotonic() + 600
        while not (marks / "second").exists():
            assert driver.poll() is None, driver.stderr.read().decode()
            assert time.monotonic() < deadline, "the second point did not start in 600 s"
            time.sleep(0.05)
    finally:
        os.killpg(driver.pid, signal.SIGKILL)
        driver.wait()
        driver.stderr.close()
    assert driver.returncode == -signal.SIGKILL
    assert not (out / "points").exists()  # the records come from Tune's results, at the end
    [first] = [Path(p).parent for p in glob.glob(str(out / "runs" / "*" / "policy.pt"))]
    [second] = {"3cc-r_tau0.1", "instantaneous_tau0.1"} - {first.name}
    assert not (out / "runs" / second).exists()  # it never started training
    assert (out / "tune" / "sweep" / first.name / "result.json").is_file()  # Tune's trial
    before = {path: (path.read_bytes(), path.stat().st_mtime_ns) for path in first.iterdir()}
    # On Ray, with the sweep's own point function: the second point trains in a worker.
    resumed = run_sweep(TAUS, EFFORTS, out=out, config=CONFIG, progress=False)
    # Tune restored the experiment: the finished trial kept its result and did not run again
    # (not even its evaluation), the other ran.
    assert [p.key for p in resumed.skipped] == [first.name]
    assert [p.key for p in resumed.trained] == [second]
    for path, (data, mtime) in before.items():  # its run folder untouched
        assert path.read_bytes() == data and path.stat().st_mtime_ns == mtime, path
    # Trained and evaluated in Ray's workers or in this process: the same numbers.
    assert results(resumed.rows) == results(reference.rows)
    assert results(read_sweep_csv(resumed.csv)) == results(reference.rows)


def test_interrupted_training_continues_from_its_checkpoint(reference, tmp_path):
    point = SweepPoint("3cc-r", 0.1)
    run_dir = tmp_path / "runs" / point.key
    train(CONFIG.settings_for(point), run_dir, max_updates=1, checkpoint_every=1, progress=False)
    assert (run_dir / "checkpoint.pt").exists() and not (run_dir / "policy.pt").exists()
    resumed = run_sweep(
        TAUS, ["3cc-r"], out=tmp_path, config=CONFIG, backend="local", progress=False
    )
    assert len(json.loads((run_dir / "run.json").read_text())["resumed"]) == 1
    assert absolute_results(resumed.rows) == absolute_results(reference.rows[:1])


def test_a_second_stage_trains_from_the_first_and_is_the_point(tmp_path):
    stage = {"env_kwargs": {"change_cost": 2400.0}, "total_steps": 64}
    config = SweepConfig(TINY, per_zone=1, second_stage=stage)
    result = run_sweep(
        (0.1,), ["3cc-r"], out=tmp_path, config=config, backend="local", progress=False
    )
    point = SweepPoint("3cc-r", 0.1)
    first, second = (tmp_path / "runs" / point.key / f"stage-{k}" for k in (1, 2))
    settings = json.loads((second / "settings.json").read_text())
    assert settings["env_kwargs"] == {
        "dt": 0.5,
        "change_cost": 2400.0,
        "effort": "3cc-r",
        "tau_f": 0.1,
    }
    assert settings["total_steps"] == 64 and settings["init_policy"] == str(first / "policy.pt")
    run = json.loads((second / "run.json").read_text())
    assert (
        run["init_policy"]["sha256"]
        == hashlib.sha256((first / "policy.pt").read_bytes()).hexdigest()
    )
    (row,) = result.rows
    assert row["total_steps"] == 128 + 64
    # The point is the second stage's agent, evaluated in its environment.
    summary = evaluate(
        load_policy(second), env_kwargs=settings["env_kwargs"], per_zone=1, progress=False,
        v_max=row["v_max"],
    )  # fmt: skip
    assert row["hit_rate"] == summary.overall.as_dict()["hit_rate"]
    # The fingerprint has the stage: a one-stage sweep's folder is not taken for it.
    with pytest.raises(ValueError, match="another configuration"):
        run_sweep((0.1,), ["3cc-r"], out=tmp_path, config=CONFIG, backend="local", progress=False)
    with pytest.raises(ValueError, match="without effort or tau_f"):
        SweepConfig(TINY, second_stage={"env_kwargs": {"tau_f": 0.2}, "total_steps": 64})
    with pytest.raises(ValueError, match="second_stage must be"):
        SweepConfig(TINY, second_stage={"total_steps": 64})


def flaky_point(point, config, run_dir):
    """Fails on its first two attempts, succeeds on the third."""
    attempts = Path(run_dir).parent
    attempts.mkdir(parents=True, exist_ok=True)
    n = len(list(attempts.glob(f"{point.key}.attempt*"))) + 1
    (attempts / f"{point.key}.attempt{n}").touch()
    if n <= 2:
        raise RuntimeError(f"boom {n}")
    measures = dict.fromkeys(MEASURES, 0.5)
    return {"overall": {**measures, "n_agents": 4, "naturalness": 2.0}}


def test_a_failed_point_is_retried_once_reported_and_tried_again_by_a_rerun(by_value, tmp_path):
    kwargs = {"out": tmp_path, "config": CONFIG, "progress": False, "point_fn": flaky_point}
    result = run_sweep(TAUS, ["3cc-r"], **kwargs)
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == [
        "3cc-r_tau0.1.attempt1",
        "3cc-r_tau0.1.attempt2",
    ]
    assert not result.trained and list(result.failed) == [SweepPoint("3cc-r", 0.1)]
    log = tmp_path / "tune" / "sweep" / "3cc-r_tau0.1" / "error.txt"  # Tune's
    assert list(result.failed.values()) == [f"RuntimeError: boom 2 (log: {log})"]
    assert "boom 2" in log.read_text()
    assert result.csv is None and not (tmp_path / "sweep.csv").exists()
    # A rerun tries the failed point again (Tune restores the experiment, errored trials anew).
    again = run_sweep(TAUS, ["3cc-r"], **kwargs)
    assert [p.key for p in again.trained] == ["3cc-r_tau0.1"] and not again.failed
    assert len(list((tmp_path / "runs").glob("3cc-r_tau0.1.attempt*"))) == 3
    assert [row["naturalness"] for row in read_sweep_csv(again.csv)] == [2.0]


def test_cli_reports_points_that_fail_and_exits_1(tmp_path, capsys):
    # A negative tau_P passes PPOSettings but fails when the environment is made: every point.
    # (The report is the same for both backends; local needs no Ray.)
    settings = json.dumps({**TINY_OVERRIDES, "env_kwargs": {"dt": 0.5, "tau_p": -1.0}})
    argv = ["sweep", "--out", str(tmp_path), *CLI_TINY, "--settings", settings, "--quiet"]
    argv += ["--backend", "local"]
    assert cli.main(argv) == 1
    captured = capsys.readouterr()
    assert "0 points trained, 0 already done, 2 failed" in captured.out
    failed = [line for line in captured.err.splitlines() if line.startswith("failed: ")]
    assert len(failed) == 2 and all("tau_p" in line for line in failed)
    assert not (tmp_path / "sweep.csv").exists()


# ----------------------------------------------------------------------------------------------
# Bad input: one line on stderr, exit status 2
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("args", "word"),
    [
        (["--effort", "3cc-r", "walking"], "effort must be one of 3cc-r, instantaneous"),
        (["--tau-grid", "0.5", "0", "0.02"], "stop"),
        (["--tau-grid", "0", "0.5", "0"], "step"),
        (["--tau-grid", "0", "0.5"], "--tau-grid"),
        (["--tau-f", "0.1", "-0.1"], "tau_f must be >= 0"),
        (["--tau-f", "0.1", "0.1"], "repeats"),
        (["--tau-f", "0.1", "--tau-grid", "0", "0.5", "0.1"], "not allowed with"),
        (["--settings", '{"no_such_field": 1}'], "no_such_field"),
        (["--settings", "[1]"], "JSON object"),
        (["--preset", "fast"], "preset"),
        (["--per-zone", "0"], "per_zone"),
        (["--max-points", "0"], "max_points"),
        (["--backend", "local", "--address", "auto"], "--address needs --backend ray"),
        (["--backend", "dask"], "invalid choice"),
    ],
)
def test_bad_input_exits_2_with_one_line(args, word, tmp_path, capsys):
    assert exit_status(["sweep", "--out", str(tmp_path), *args]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert word in err
    assert not any(tmp_path.iterdir())


def test_out_with_points_of_another_configuration_exits_2(reference, tmp_path, capsys):
    out = tmp_path / "sweep"
    (out / "points").mkdir(parents=True)
    for path in (reference.csv.parent / "points").glob("*.json"):
        (out / "points" / path.name).write_bytes(path.read_bytes())
    argv = ["sweep", "--out", str(out), *CLI_TINY, "--total-steps", "192", "--quiet"]
    assert exit_status(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert "another configuration" in err and "total_steps: saved 128, given 192" in err
    assert sorted(p.name for p in out.iterdir()) == ["points"]


def test_read_sweep_csv_rejects_other_files(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text("effort,tau_f\n3cc-r,0.1\n")
    with pytest.raises(ValueError, match="not a sweep CSV"):
        read_sweep_csv(path)
    path.write_text("effort,tau_f,naturalness,distance,time_to_reach\n3cc-r,0.1,high,0.1,1\n")
    with pytest.raises(ValueError, match="line 2"):
        read_sweep_csv(path)


def test_an_address_nobody_listens_on_exits_2_at_once(tmp_path, capsys):
    import socket

    with socket.socket() as s:  # a port that was free a moment ago
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    tic = time.monotonic()
    assert exit_status(["sweep", "--out", str(tmp_path), "--address", f"127.0.0.1:{port}"]) == 2
    assert time.monotonic() - tic < 10
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "no Ray cluster answers" in err


# Made-up measures per point, chosen so that the Pareto fronts are known by hand. For 3CC-r:
# tau 0.1 is the nearest (distance front) but slower and less natural than 0.2 (not on the time
# front); 0.2 is the fastest (time front) but farther and less natural than 0.3 (not on the
# distance front); 0.3 is the most natural (both fronts). For instantaneous effort, 0.3 beats
# the others in everything.
FAKE = {  # (effort, tau): (eta, distance, time)
    ("3cc-r", 0.1): (3.0, 0.05, 0.9),
    ("3cc-r", 0.2): (3.2, 0.09, 0.5),
    ("3cc-r", 0.3): (3.6, 0.08, 0.8),
    ("instantaneous", 0.1): (3.1, 0.20, 1.0),
    ("instantaneous", 0.2): (3.0, 0.30, 1.1),
    ("instantaneous", 0.3): (3.5, 0.10, 0.7),
}


def fake_point(point, config, run_dir):
    eta, distance, time_to_reach = FAKE[(point.effort, point.tau_f)]
    overall = dict.fromkeys(MEASURES, 0.0) | {"distance": distance, "time_to_reach": time_to_reach}
    return {"overall": overall | {"n_agents": 4, "naturalness": eta}, "train_s": 1.0}


def test_pareto_flags_per_effort_model_and_max_points(tmp_path):
    taus = (0.1, 0.2, 0.3)
    kwargs = {"out": tmp_path, "config": CONFIG, "backend": "local", "progress": False}
    first = run_sweep(taus, EFFORTS, max_points=2, point_fn=fake_point, **kwargs)
    assert [p.key for p in first.trained] == ["3cc-r_tau0.1", "3cc-r_tau0.2"]
    assert len(first.not_started) == 4 and len(read_sweep_csv(first.csv)) == 2
    rest = run_sweep(taus, EFFORTS, point_fn=fake_point, **kwargs)
    assert len(rest.skipped) == 2 and len(rest.trained) == 4
    rows = read_sweep_csv(rest.csv)
    flags = {
        (r["effort"], r["tau_f"]): (r["pareto_distance"], r["pareto_time_to_reach"]) for r in rows
    }
    assert flags == {
        ("3cc-r", 0.1): (True, False),
        ("3cc-r", 0.2): (False, True),
        ("3cc-r", 0.3): (True, True),
        ("instantaneous", 0.1): (False, False),
        ("instantaneous", 0.2): (False, False),
        ("instantaneous", 0.3): (True, True),
    }
    assert [(r["naturalness"], r["distance"]) for r in rows] == [v[:2] for v in FAKE.values()]


class _Payload:
    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_a_tune_experiment_this_user_did_not_start_here_is_not_restored(by_value, tmp_path):
    # Tune's experiment state is pickled: restoring a crafted one would run its code. This one
    # claims the configuration and points of the sweep, but no record outside --out names it.
    import pickle

    out, marker = tmp_path / "sweep", tmp_path / "payload-ran"
    (out / "tune" / "sweep").mkdir(parents=True)
    manifest = {
        "format": "validation.sweep.experiment/1",
        "id": "0123456789abcdef0123456789abcdef",
        "config": CONFIG.fingerprint(),
        "points": ["3cc-r_tau0.1"],
    }
    (out / "tune" / "sweep.json").write_text(json.dumps(manifest))
    for name in ("tuner.pkl", "trainable.pkl", "experiment_state-2026-01-01_00-00-00.json"):
        (out / "tune" / "sweep" / name).write_bytes(pickle.dumps(_Payload(marker)))
    result = run_sweep(TAUS, ["3cc-r"], out=out, config=CONFIG, progress=False, point_fn=fake_point)
    assert not marker.exists()
    assert [p.key for p in result.trained] == ["3cc-r_tau0.1"]
    assert json.loads((out / "tune" / "sweep.json").read_text())["id"] != manifest["id"]
    assert not (out / "tune" / "sweep" / "trainable.pkl").exists()  # the crafted one is gone
