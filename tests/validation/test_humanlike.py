"""``python -m validation humanlike`` end to end on the shipped policy, and its bad inputs."""

import csv
import stat

import numpy as np
import pytest

from validation.cli import main
from validation.humanlike import fitts_study, goal_met
from validation.recorded import default_recording

RECORDING = default_recording()
FILES = (
    "humanlike.csv",
    "humanlike.md",
    "kinematics.csv",
    "fitts.csv",
    "speed_profiles.png",
    "torque.png",
    "fitts.png",
    "rest_postures.png",
)


@pytest.mark.skipif(RECORDING is None, reason="Jang et al.'s recording (arm.data) is not installed")
def test_humanlike_on_the_shipped_policy(tmp_path, capsys):
    out = tmp_path / "humanlike"
    argv = ["humanlike", "--out", str(out), "--agents", "2", "--zones", "shoulder-bent"]
    assert main([*argv, "--quiet"]) == 0
    for name in FILES:
        path = out / name
        assert path.is_file(), name
        assert stat.S_IMODE(path.stat().st_mode) == 0o644
        if name.endswith(".png"):
            assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with (out / "humanlike.csv").open() as f:
        rows = {row["measure"]: row for row in csv.DictReader(f)}
    # The person's figures are those of the recording (tests/validation/test_kinematics.py).
    mt = rows["movement time: person onset to stop; agent switch to hit (ID 2)"]
    assert float(mt["person"]) == pytest.approx(0.72, abs=0.04)
    # The shipped human-like agent (docs/pointing_agent.rst): in this zone it hits, its arm
    # hangs at rest (the thesis's agent folds the elbow to 150°), and its first hit comes at
    # the goal's pace (the warm-up agent's after 0.35 s, the thesis's after 0.10 s).
    assert float(rows["hit rate (protocol, switch 1.3 s)"]["agent"]) >= 0.9
    assert goal_met(float(mt["agent"]), 0.4, 1.0) and mt["pass"] == "pass"
    peak = rows["peak speed, switch to hit (exact); person onset to stop"]
    # Over the four zones the peak meets the goal (1.07 m/s, twice the person's) by a hair
    # (docs/pointing_agent.rst); in this zone alone it is 1.14 m/s: a regression bound.
    assert float(peak["agent"]) <= 2.2 * float(peak["person"])
    rest = rows["rest: elbow flexion, median"]
    assert float(rest["agent"]) <= 30 and rest["pass"] == "pass"
    assert {r["pass"] for r in rows.values()} <= {"", "pass", "FAIL"}
    table = (out / "humanlike.md").read_text()
    assert "| measure | unit | person | agent | goal | pass |" in table
    assert "v_max" in table  # the v_A normaliser is stated
    # The person is in the set compared, so the default v_max keeps every v_A within [0, 1].
    (v_a,) = [row for measure, row in rows.items() if measure.startswith("v_A")]
    assert 0.0 < float(v_a["person"]) <= 1.0 and 0.0 < float(v_a["agent"]) <= 1.0
    with (out / "kinematics.csv").open() as f:
        sources = {row["source"]: row for row in csv.DictReader(f)}
    # Two independent estimates of the same load: the torque the simulation applied and the
    # one inverse dynamics finds from the agent's smoothed positions (as the person's) agree
    # in the median; the smoothing removes the motor noise's step-to-step changes.
    applied = sources["matching task, average man"]
    seen = sources["matching task, average man, as the person's"]
    assert float(seen["torque_median_Nm"]) == pytest.approx(
        float(applied["torque_median_Nm"]), rel=0.05
    )
    assert float(seen["torque_rate_median_Nm_s"]) < float(applied["torque_rate_median_Nm_s"])
    with (out / "fitts.csv").open() as f:
        fitts = list(csv.DictReader(f))
    assert [round(float(r["id_bits"]), 6) for r in fitts] == [1.0, 2.0, 3.0, 4.0]
    assert "wrote 8 files" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--policy", "/nonexistent/policy"], "policy file not found"),
        (["--recording", "/nonexistent.dat"], "recording not found"),
        (["--agents", "0"], "--agents"),
        (["--zones", "ceiling"], "unknown zone"),
        (["--v-max", "-1"], "--v-max"),
        (["--v-max", "0.01"], "the person's resting segment speed"),
    ],
)
@pytest.mark.skipif(RECORDING is None, reason="Jang et al.'s recording (arm.data) is not installed")
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, extra, message):
    out = tmp_path / "out"
    code = main(["humanlike", "--out", str(out), "--quiet", *extra])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()  # nothing written


def test_a_goal_met_but_for_the_rounding_of_sample_times_is_met():
    t = np.arange(0.0, 300.0, 0.05)  # sample times of an episode
    eight_steps = t[8:] - t[:-8]  # 0.4 s each, less a rounding for about a third of them
    assert eight_steps.min() < 0.4
    assert all(goal_met(x, 0.4, 1.0) for x in eight_steps) and goal_met(1.0000000001, 0.4, 1.0)
    assert not goal_met(0.3999, 0.4, 1.0) and not goal_met(1.001, 0.4, 1.0)
    assert not goal_met(float("nan"), 0.4, 1.0)


def test_fitts_study_needs_two_conditions():
    with pytest.raises(ValueError, match="two"):
        fitts_study(lambda obs: np.zeros((len(obs), 4)), [], conditions=[(0.3, 0.1)])


@pytest.mark.skipif(RECORDING is None, reason="Jang et al.'s recording (arm.data) is not installed")
def test_a_policy_that_does_not_point_gets_its_report_with_the_goals_failed(tmp_path):
    # No torque at all: the arm hangs, no target is ever reached, Fitts' law cannot be fitted.
    # The report still comes, every file of it, and says so.
    from validation.humanlike import run_humanlike, write_humanlike

    def limp(observations):
        return np.zeros((len(observations), 4), dtype=np.float32)

    result = run_humanlike(
        limp,
        RECORDING,
        env_kwargs={"effort": "3cc-r", "tau_f": 0.1},
        agents=1,
        zones=["shoulder-bent"],
        progress=False,
    )
    rows = {row["measure"]: row for row in result.table()}
    assert rows["hit rate (protocol, switch 1.3 s)"]["agent"] == 0.0
    assert rows["hit rate (protocol, switch 1.3 s)"]["pass"] == "FAIL"
    assert rows["Fitts slope b (MT = a + b ID)"]["pass"] == "FAIL"
    assert np.isnan(result.fitts.fit.r2)
    assert len(write_humanlike(result, tmp_path / "out")) == len(FILES)
