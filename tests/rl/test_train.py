"""Tests of the training command (rl.train): run folder, exact resume, command line."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from rl import load_policy
from rl.ppo import PPO, PPOSettings
from rl.train import TIMING_COLUMNS, field_docs, main, read_metrics, resume, train

REPO = Path(__file__).resolve().parents[2]

# Pendulum: built into gymnasium, 200-step episodes ending by truncation. Two environments of 64
# steps per update, 6 updates: episodes end inside updates 2, 4 and 6... of the 768 steps.
SETTINGS = PPOSettings(
    env_id="Pendulum-v1",
    num_envs=2,
    num_steps=64,
    total_steps=768,
    minibatch_size=32,
    update_epochs=2,
)
CLI = [
    "--env-id",
    "Pendulum-v1",
    "--num-envs",
    "2",
    "--num-steps",
    "64",
    "--total-steps",
    "768",
    "--minibatch-size",
    "32",
    "--update-epochs",
    "2",
    "--no-progress",
]


def _without_timing(rows):
    return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in rows]


def _assert_same_run(a: Path, b: Path):
    ra, rb = read_metrics(a / "metrics.csv"), read_metrics(b / "metrics.csv")
    assert len(ra) == len(rb) == SETTINGS.num_updates
    # Exact equality (assert_equal counts NaN, where no episode ended in an update, as equal).
    np.testing.assert_equal(_without_timing(ra), _without_timing(rb))
    pa, pb = torch.load(a / "policy.pt"), torch.load(b / "policy.pt")
    for name, tensor in pa["state_dict"].items():
        assert torch.equal(tensor, pb["state_dict"][name]), name


@pytest.fixture(scope="module")
def straight_run(tmp_path_factory):
    return train(SETTINGS, tmp_path_factory.mktemp("runs") / "straight", progress=False)


def test_run_folder_holds_everything(straight_run):
    run = straight_run
    assert json.loads((run / "settings.json").read_text()) == SETTINGS.to_dict()
    info = json.loads((run / "run.json").read_text())
    assert info["seed"] == 0 and "git_revision" in info and "git_dirty" in info
    rows = read_metrics(run / "metrics.csv")
    assert [r["update"] for r in rows] == [1, 2, 3, 4, 5, 6]
    assert [r["steps"] for r in rows] == [128 * k for k in range(1, 7)]
    for column in (
        "return_mean",
        "length_mean",
        "approx_kl",
        "clip_fraction",
        "explained_variance",
        "entropy",
        "steps_per_s",
        "time_s",
    ):
        assert column in rows[0], column
    # Each environment's first episode ends at step 200 (update 4), the second at 400 (update 7).
    assert [r["episodes"] for r in rows] == [0, 0, 0, 2, 0, 0]
    assert rows[3]["length_mean"] == 200
    assert (run / "learning_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(run.glob(".*tmp"))  # no temporary files left behind
    policy = load_policy(run)
    assert policy([1.0, 0.0, 0.0]).shape == (1,)


def test_resumed_run_reproduces_the_uninterrupted_one(straight_run, tmp_path):
    stopped = train(SETTINGS, tmp_path / "stopped", max_updates=2, progress=False)
    assert len(read_metrics(stopped / "metrics.csv")) == 2
    assert not (stopped / "policy.pt").exists()
    resume(stopped, progress=False)
    _assert_same_run(straight_run, stopped)


def test_interrupted_run_resumes_from_its_last_checkpoint(straight_run, tmp_path, monkeypatch):
    # A Ctrl-C during update 4, with checkpoints every 2 updates: the checkpoint holds update 2,
    # metrics.csv already 3 rows; resuming must redo update 3 exactly and drop the stale row.
    real_iterate = PPO.iterate
    calls = {"n": 0}

    def interrupted_iterate(self):
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt
        return real_iterate(self)

    monkeypatch.setattr(PPO, "iterate", interrupted_iterate)
    run = tmp_path / "interrupted"
    with pytest.raises(KeyboardInterrupt):
        train(SETTINGS, run, checkpoint_every=2, checkpoint_seconds=1e9, progress=False)
    monkeypatch.setattr(PPO, "iterate", real_iterate)
    assert len(read_metrics(run / "metrics.csv")) == 3
    assert torch.load(run / "checkpoint.pt", weights_only=False)["update_index"] == 2
    resume(run, progress=False)
    _assert_same_run(straight_run, run)


def test_cli_trains_and_resumes_in_fresh_processes(straight_run, tmp_path):
    run = tmp_path / "cli"
    env = {"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"}

    def cli(*args):
        return subprocess.run(
            [sys.executable, "-m", "rl.train", *args],
            capture_output=True,
            text=True,
            cwd=REPO,
            env=env,
            timeout=300,
        )

    first = cli(*CLI, "--run-dir", str(run), "--max-updates", "3")
    assert first.returncode == 0, first.stderr
    assert "--resume" in first.stderr  # tells how to continue
    second = cli("--resume", str(run), "--no-progress")
    assert second.returncode == 0, second.stderr
    assert second.stdout.strip() == str(run)
    _assert_same_run(straight_run, run)
    bad = cli(*CLI, "--gamma", "2")
    assert bad.returncode == 2
    assert bad.stderr.strip().splitlines() == [
        "python -m rl.train: error: gamma must be in (0, 1], got 2.0"
    ]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--no-such-option"], "unrecognized arguments: --no-such-option"),
        (["--num-envs", "two"], "argument --num-envs: invalid int value: 'two'"),
        (["--env-kwargs", "{bad json"], "argument --env-kwargs: not JSON"),
        (["--preset", "fast"], "argument --preset: invalid choice: 'fast'"),
    ],
)
def test_cli_rejects_bad_options_in_one_line(args, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(args)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and message in err


def test_cli_reports_bad_runs_in_one_line(straight_run, tmp_path, capsys):
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "checkpoint.pt").write_bytes(b"garbage")
    cases = [
        (["--resume", str(tmp_path / "missing")], "no checkpoint at"),
        (["--resume", str(junk)], "cannot read checkpoint"),
        (["--resume", str(straight_run), "--num-envs", "3"], "num_envs (run: 2, given: 3)"),
        (["--resume", str(straight_run), "--preset", "thesis"], "settings differ from the run"),
        ([*CLI, "--run-dir", str(straight_run)], "already holds a run"),
        ([*CLI, "--env-kwargs", '{"no_such_argument": 1}'], "cannot create 'Pendulum-v1'"),
        ([*CLI, "--env-id", "NoSuchEnv-v0"], "NoSuchEnv"),
        ([*CLI, "--minibatch-size", "100"], "minibatch_size must be a divisor of"),
        ([*CLI, "--max-updates", "0"], "max_updates must be at least 1"),
        ([*CLI, "--checkpoint-seconds", "-1"], "checkpoint_seconds must be at least 0"),
    ]
    for args, message in cases:
        assert main(args) == 2, args
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1, err
        assert err.startswith("python -m rl.train: error: ") and message in err, (args, err)


def test_resume_of_a_finished_run_changes_nothing(straight_run, capsys):
    before = (straight_run / "metrics.csv").read_text()
    assert main(["--resume", str(straight_run), "--no-progress"]) == 0
    assert (straight_run / "metrics.csv").read_text() == before
    assert capsys.readouterr().out.strip() == str(straight_run)


def test_every_setting_is_a_documented_option(capsys):
    docs = field_docs(PPOSettings)
    names = [f.name for f in dataclasses.fields(PPOSettings)]
    assert sorted(docs) == sorted(names)
    with pytest.raises(SystemExit):
        main(["--help"])
    out = " ".join(capsys.readouterr().out.split())
    for name in names:
        assert "--" + name.replace("_", "-") in out
        assert docs[name][:40] in out, name
    assert "--preset {default,thesis}" in out


def test_cli_parses_every_kind_of_value(tmp_path, capsys):
    run = tmp_path / "kinds"
    args = [*CLI, "--run-dir", str(run), "--max-updates", "1", "--target-kl", "none"]
    args += ["--max-grad-norm", "1.5", "--no-anneal-lr", "--info-keys", "a", "b"]
    args += ["--env-kwargs", '{"g": 9.81}']
    assert main(args) == 0, capsys.readouterr().err
    saved = PPOSettings(**json.loads((run / "settings.json").read_text()))
    expected = dataclasses.replace(
        SETTINGS,
        target_kl=None,
        max_grad_norm=1.5,
        anneal_lr=False,
        info_keys=("a", "b"),
        env_kwargs={"g": 9.81},
    )
    assert saved == expected
    row = read_metrics(run / "metrics.csv")[0]
    assert row["learning_rate"] == SETTINGS.learning_rate
    assert np.isnan(row["info_a"])


@pytest.mark.parametrize(
    ("options", "expected"),
    [
        ({}, [6]),
        ({"checkpoint_every": 2}, [2, 4, 6]),
        ({"checkpoint_seconds": 0}, [1, 2, 3, 4, 5, 6]),
    ],
)
def test_checkpoint_schedule(options, expected, tmp_path, monkeypatch):
    import rl.train

    saved = []
    real = rl.train._save_checkpoint

    def counting(agent, *args):
        saved.append(agent.update_index)
        real(agent, *args)

    monkeypatch.setattr(rl.train, "_save_checkpoint", counting)
    train(SETTINGS, tmp_path / "run", progress=False, **options)
    # The default, every 30 s, writes only the final checkpoint of this 2-second run.
    assert saved == expected


# ----------------------------------------------------------------------------------------------
# Warm start (init_policy)
# ----------------------------------------------------------------------------------------------
def test_a_warm_started_run_begins_with_the_policy_it_was_given(straight_run):
    source = straight_run / "policy.pt"
    policy = load_policy(source)
    agent = PPO(None, dataclasses.replace(SETTINGS, seed=7, init_policy=str(source)))
    obs = np.random.default_rng(3).uniform(-1, 1, (9, 3))
    obs[:, 2] *= 8.0  # Pendulum's angular velocity
    np.testing.assert_array_equal(agent.policy()(obs), policy(obs))
    for name, tensor in policy.network.state_dict().items():  # critic and statistics too
        assert torch.equal(agent.network.state_dict()[name], tensor), name
    cold = PPO(None, dataclasses.replace(SETTINGS, seed=7))
    assert not np.array_equal(cold.policy()(obs), policy(obs))  # the file made the difference
    # Everything else starts fresh: no optimiser moments, no return statistics.
    assert agent.optimizer.state_dict()["state"] == {} and float(agent.return_rms.count) == 0


def test_a_policy_file_that_does_not_fit_is_refused(straight_run, tmp_path, capsys):
    small = dataclasses.replace(SETTINGS, hidden_units=8)
    PPO(None, small).policy().save(tmp_path / "small.pt")
    with pytest.raises(ValueError, match=r"its network is 3 observations -> 2 x 8 units") as info:
        PPO(None, dataclasses.replace(SETTINGS, init_policy=str(tmp_path / "small.pt")))
    assert "this one is 3 observations -> 2 x 128 units -> 1 actions" in str(info.value)
    PPO(None, dataclasses.replace(SETTINGS, obs_clip=5.0)).policy().save(tmp_path / "clip.pt")
    with pytest.raises(ValueError, match=r"obs_clip=5\.0; this one is .* obs_clip=10\.0"):
        PPO(None, dataclasses.replace(SETTINGS, init_policy=str(tmp_path / "clip.pt")))
    with pytest.raises(ValueError, match="is not a policy file"):
        PPO(None, dataclasses.replace(SETTINGS, init_policy=str(straight_run)))
    with pytest.raises(ValueError, match=r"no such policy file: .*missing\.pt"):
        PPO(None, dataclasses.replace(SETTINGS, init_policy=str(tmp_path / "missing.pt")))
    args = [*CLI, "--run-dir", str(tmp_path / "run"), "--init-policy", str(tmp_path / "small.pt")]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "does not fit" in err
    assert not (tmp_path / "run" / "settings.json").exists()


def test_a_warm_started_run_records_its_policy_and_resumes_exactly(straight_run, tmp_path):
    init = tmp_path / "init.pt"
    init.write_bytes((straight_run / "policy.pt").read_bytes())
    warm = dataclasses.replace(SETTINGS, init_policy=str(init))
    straight = train(warm, tmp_path / "straight", progress=False)
    info = json.loads((straight / "run.json").read_text())
    digest = hashlib.sha256(init.read_bytes()).hexdigest()
    assert info["init_policy"] == {"path": str(init), "sha256": digest}
    # The CLI's --init-policy, stopped after 2 updates, then resumed without the file: the
    # checkpoint holds the network, so the warm start is not read again.
    stopped = tmp_path / "stopped"
    args = [*CLI, "--run-dir", str(stopped), "--max-updates", "2", "--init-policy", str(init)]
    assert main(args) == 0
    assert PPOSettings(**json.loads((stopped / "settings.json").read_text())) == warm
    init.unlink()
    assert main(["--resume", str(stopped), "--no-progress"]) == 0
    _assert_same_run(straight, stopped)
    cold = read_metrics(straight_run / "metrics.csv")
    assert _without_timing(read_metrics(straight / "metrics.csv")) != _without_timing(cold)
