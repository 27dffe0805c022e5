"""The layout study: its statistics, the checks before any number, the command, and agreement
with the Borg study on the thesis's conditions."""

from __future__ import annotations

import dataclasses
import json
import math
import stat
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

import threecc
import validation
from arm.population import from_stature, parse_population
from rl import Schedule
from rl.layout import layout_from_dict, read_layout
from validation.borg_study import t_interval
from validation.cli import main
from validation.layout_study import (
    LayoutResult,
    bootstrap_mean_interval,
    consumed_endurance,
    paired_comparison,
    ranking,
    run_layout,
)
from validation.protocol import GENERALIST_POLICY, SHIPPED_POLICY

LAYOUTS = Path(validation.__file__).parent / "layouts"


@pytest.fixture(scope="module")
def shipped():
    from rl import load_policy
    from validation.evaluate import policy_env_kwargs

    return load_policy(SHIPPED_POLICY), policy_env_kwargs(SHIPPED_POLICY)


# ------------------------------------------------------------------------------ statistics
def test_consumed_endurance_by_hand():
    # S = 40 %: 25^0.618 = exp(0.618 ln 25) = 7.3102; E = 1236.5 / 7.3102 - 72.5 = 96.65 s.
    assert math.isclose(consumed_endurance([40.0], 30.0), 100 * 30.0 / 96.65, rel_tol=1e-3)
    # The mean strength counts: 30 % and 50 % average to 40 %.
    assert consumed_endurance([30.0, 50.0], 30.0) == consumed_endurance([40.0], 30.0)
    assert consumed_endurance([15.0], 100.0) == 0.0


def test_t_interval_is_scipys():
    values = np.array([0.3, -0.1, 0.8, 0.5, 0.2, 0.9])
    low, high = t_interval(values)
    expected = stats.t.interval(0.95, 5, loc=values.mean(), scale=stats.sem(values))
    np.testing.assert_allclose((low, high), expected)


def test_bootstrap_interval_covers_the_mean_and_reproduces():
    values = np.random.default_rng(1).normal(2.0, 1.0, 30)
    low, high = bootstrap_mean_interval(values)
    assert low < values.mean() < high
    assert (low, high) == bootstrap_mean_interval(values)
    # Close to the normal-theory interval for 30 normal draws.
    t_low, t_high = t_interval(values)
    assert abs((high - low) - (t_high - t_low)) < 0.25 * (t_high - t_low)


def fake_result(name: str, final: np.ndarray) -> LayoutResult:
    """A result whose Borg is `final` from the end of its only pointing period on."""
    layout = layout_from_dict(
        {
            "name": name,
            "targets": [{"position": [0.3, 0, 0], "width": 0.1}],
            "order": [0],
            "switch_time": 1.3,
            "pointing": [1.0],
            "rests": [],
        }
    )
    people = tuple(from_stature("male", 1.75, 75.0, 54.9, label=f"p{i}") for i in range(len(final)))
    time = np.linspace(0, 1.0, 21)
    borg = np.outer(final, time)  # rises linearly to `final` at t = 1 s
    n = len(final)
    return LayoutResult(
        layout,
        people,
        time,
        np.ones((n, 21)),
        borg,
        np.zeros((n, 20), bool),
        np.zeros((n, 20), int),
        np.ones((n, 20), bool),
        threecc.Params.preset("cheema2020"),
    )


def test_ranking_and_paired_verdicts():
    rng = np.random.default_rng(0)
    base = rng.uniform(2.0, 8.0, 20)
    low = fake_result("low", base)
    high = fake_result("high", base + 0.5 + rng.normal(0, 0.05, 20))
    same = fake_result("same", base + rng.normal(0, 0.5, 20))
    assert [r["layout"] for r in ranking([low, high])] == ["high", "low"]
    pair = paired_comparison(high, low)
    # A consistent +0.5 on every person is clear, though smaller than the people's spread.
    assert pair["verdict"].startswith("high tires more than low")
    assert "smaller than the spread" in pair["verdict"]
    assert pair["share_a_more"] == 1.0 and pair["t_low"] > 0.4
    assert paired_comparison(same, low)["verdict"].startswith("no clear difference")


def test_time_to_heavy_and_final_borg():
    result = fake_result("ramp", np.array([10.0, 4.0]))
    np.testing.assert_allclose(result.final_borg(), [10.0, 4.0])
    heavy = result.time_to_heavy()
    assert heavy[0] == pytest.approx(0.5) and heavy[1] == math.inf  # 10 t reaches 5 at 0.5 s


# ----------------------------------------------------------------------------- the command
def write(tmp_path: Path, name: str, data: dict) -> Path:
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps({"name": name, **data}))
    return path


SHORT = {"switch_time": 1.3, "pointing": [8.0], "rests": [], "width": 0.1}


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"targets": [{"position": [0.3, 0, 0], "width": 0.9}]}, "targets[0].width: must be 0.01"),
        ({"targets": [{"position": [0.3, 0, 0]}], "switch_time": -1}, "switch_time: must be"),
        ({"targets": [{"position": "front"}]}, "targets[0].position: must be [x, y, z]"),
    ],
)
def test_schema_errors_exit_2_name_the_field_and_write_nothing(tmp_path, capsys, change, field):
    path = write(tmp_path, "bad", {**SHORT, **change})
    out = tmp_path / "out"
    assert main(["layout", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert field in err and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


def test_bad_population_exits_2(tmp_path, capsys):
    path = write(tmp_path, "ok", {**SHORT, "targets": [{"position": [0.3, 0, 0]}]})
    assert main(["layout", str(path), "--population", "male:2", "--out", str(tmp_path / "o")]) == 2
    assert "male: must be 0 to 1" in capsys.readouterr().err


@pytest.mark.parametrize(("stature", "sex"), [(1.50, "female"), (1.95, "male")])
def test_out_of_reach_is_refused_naming_target_and_person(tmp_path, capsys, stature, sex):
    person = from_stature(sex, stature, 70.0, 40.0)
    people = tmp_path / "people.json"
    people.write_text(
        json.dumps({"people": [{"label": "P", "sex": sex, "stature": stature, "body_mass": 70}]})
    )
    # Just beyond this person's reach (near edge past reach - 0.05 m), straight ahead.
    x = person.reach - 0.05 + 0.05 + 0.01
    path = write(tmp_path, "far", {**SHORT, "targets": [{"label": "F", "position": [x, 0, 0]}]})
    out = tmp_path / "out"
    code = main(["layout", str(path), "--population", str(people), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "target F" in err and "of P" in err and "--allow-outside" in err
    assert not out.exists()


def test_the_command_writes_a_self_contained_report(tmp_path, capsys):
    near = write(tmp_path, "near", {**SHORT, "targets": [{"position": [0.3, 0, -0.3]}]})
    high = write(tmp_path, "shelf", {**SHORT, "targets": [{"position": [0.3, 0, 0.6]}]})
    out = tmp_path / "out"
    args = ["layout", str(near), str(high), "--population", "average-man+average-woman"]
    assert main([*args, "--out", str(out), "--quiet"]) == 2  # 0.6 m up: the generalist to 0.525
    assert "outside the agent's training" in capsys.readouterr().err
    assert main([*args, "--out", str(out), "--allow-outside"]) == 0
    captured = capsys.readouterr()
    assert "warning: shelf" in captured.out
    # Progress off a terminal: plain lines, no carriage returns or cursor escapes.
    assert "layout 2/2 shelf: 2 people" in captured.err
    assert "\r" not in captured.err and "\x1b" not in captured.err
    names = {p.name for p in out.iterdir()}
    assert {"report.html", "report.md", "people.csv", "ranking.csv", "paired.csv"} <= names
    assert {"checks.csv", "borg.png", "effort_map.png", "ranking.png"} <= names
    for path in out.iterdir():
        assert stat.S_IMODE(path.stat().st_mode) & 0o644 == 0o644
    # The report names the policy the command used: by default the generalist.
    page = (out / "report.html").read_text()
    revision = json.loads((GENERALIST_POLICY / "run.json").read_text())["git_revision"]
    assert revision in page and "data:image/png;base64," in page
    assert "consumed_endurance_pct" in page and "Definitions" in page
    assert "NOT MET" in page and 'src="http' not in page
    rows = (out / "people.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 2


# --------------------------------------------------------------------- with the real policy
def test_far_at_shoulder_tires_more_than_near_at_waist_for_everyone(shipped):
    policy, env_kwargs = shipped
    timing = {"switch_time": 1.3, "pointing": [60.0], "rests": [], "order": "iso"}
    far = layout_from_dict(
        {"name": "far-shoulder", "circle": {"centre": [0.60, 0, 0.0], "width": 0.1}, **timing}
    )
    near = layout_from_dict(
        {"name": "near-waist", "circle": {"centre": [0.25, 0, -0.35], "width": 0.1}, **timing}
    )
    people = parse_population("male:0.5,stature=p10-p90,mass=p10-p90,n=8,seed=4")
    people = [p for p in people if p.reach > 0.70]  # the far circle's near edge is at 0.57 m
    assert len(people) >= 4
    a = run_layout(policy, far, people, env_kwargs=env_kwargs, progress=False)
    b = run_layout(policy, near, people, env_kwargs=env_kwargs, progress=False)
    assert np.all(a.final_borg() > b.final_borg())
    assert paired_comparison(a, b)["verdict"].startswith("far-shoulder tires more")


@pytest.mark.parametrize(
    ("condition", "file", "population"),
    [
        ("H-G1", "thesis-shoulder-bent", "thesis:24"),
        ("L-G2", "jang-L-G2", "thesis:24"),
        # The other two with fewer of the same subjects, to keep the suite short.
        ("H-G2", "jang-H-G2", "thesis:6"),
        ("L-G1", "thesis-waist-bent", "thesis:6"),
    ],
)
def test_thesis_conditions_match_the_borg_study(shipped, condition, file, population):
    from validation.borg_study import STUDY_SEED, run_condition

    policy, env_kwargs = shipped
    people = parse_population(population)
    study = run_condition(
        policy,
        condition,
        [p.anthropometry for p in people],
        env_kwargs=env_kwargs,
        seed=STUDY_SEED,
        progress=False,
    )
    result = run_layout(
        policy,
        read_layout(LAYOUTS / f"{file}.json"),
        people,
        env_kwargs=env_kwargs,
        seed=STUDY_SEED,
        progress=False,
    )
    np.testing.assert_array_equal(result.time, study.time)
    np.testing.assert_allclose(result.borg, study.borg, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.final_borg(), study.at_period_ends()[:, -1], atol=1e-9)
    assert result.layout.schedule == Schedule.protocol(condition[-2:])


def test_a_person_for_whom_the_agent_does_not_point_is_flagged():
    from validation.layout_study import undone_tasks

    layout = layout_from_dict(
        {
            "targets": [{"position": [0.45, 0.0, -0.1]}, {"position": [0.45, -0.2, -0.1]}],
            "width": 0.1,
            "switch_time": 1.5,
            "pointing": [15],
            "rests": [],
        }
    )
    people = parse_population("average-man")
    idle = run_layout(
        lambda obs: np.zeros((len(obs), 4), dtype=np.float32), layout, people, progress=False
    )
    problems = undone_tasks([idle])
    assert [(p.kind, p.person) for p in problems] == [("task", "average-man")]
    assert "hit 0% of the targets" in problems[0].message
    assert undone_tasks([idle], low=0.0) == []  # 0 >= 0: only a rate below the bar counts


def test_presentations_are_runs_of_one_shown_target():
    result = fake_result("runs", np.array([1.0]))
    # Steps: target 0 (hit once), rest, target 0 again (missed), target 1 (hit twice), rest.
    index = np.array([0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0])
    resting = np.zeros(20, bool)
    resting[5:7] = resting[15:] = True
    hit = np.zeros(20, bool)
    hit[2] = hit[11] = hit[13] = hit[6] = True  # the hit during the rest does not count
    runs = dataclasses.replace(
        result, target_index=index[None], resting=resting[None], hit=hit[None]
    )
    ((targets, hits),) = runs.presentations()
    assert targets.tolist() == [0, 0, 1] and hits.tolist() == [True, False, True]
    assert runs.hit_rate().tolist() == [pytest.approx(2 / 3)]
