"""The Borg study: pipeline, protocol timing, ground truth, command-line errors."""

import base64
import hashlib
import json
import os
import re
import stat
import subprocess
import sys

import matplotlib
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import threecc
from rl import Schedule
from threecc.files import current_umask
from validation.borg_study import (
    BorgStudy,
    ConditionResult,
    pointing_period_ends,
    policy_provenance,
    read_ground_truth,
    rmse,
    spread,
    steady_load_ratings,
    study_report,
)
from validation.metrics import presentations
from validation.protocol import (
    CONDITIONS,
    SHIPPED_POLICY,
    borg_from_torque,
    draw_subjects,
    run_protocol,
)
from validation.recorded import default_recording
from validation.report import PNG_SIGNATURE, png_bytes

PARAMS = threecc.Params.preset("cheema2020")


def test_pipeline_equals_simulate_and_borg():
    t = np.arange(0.0, 120.0, 0.1)
    torque = np.column_stack([10 * np.sin(t), 20 + 5 * np.cos(0.3 * t), np.full(t.size, 3.0)])
    t_max = 54.9
    trajectory, rating = borg_from_torque(t, torque, t_max, PARAMS)
    load = np.sqrt((torque**2).sum(axis=1)) / t_max * 100.0
    expected = threecc.simulate(t, load, PARAMS)
    np.testing.assert_allclose(trajectory.MF, expected.MF, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(rating, 0.3 * expected.MF)


def test_pipeline_clips_torques_above_mvt():
    t = np.array([0.0, 1.0, 2.0])
    _, rating = borg_from_torque(t, [80.0, 80.0, 80.0], 40.0, PARAMS)
    _, at_max = borg_from_torque(t, [40.0, 40.0, 40.0], 40.0, PARAMS)
    np.testing.assert_array_equal(rating, at_max)
    with pytest.raises(ValueError, match="shoulder_mvt"):
        borg_from_torque(t, [1.0, 1.0, 1.0], 0.0, PARAMS)


def test_period_ends_of_both_groups():
    np.testing.assert_allclose(pointing_period_ends(Schedule.protocol("G1")), [60, 140, 205, 280])
    np.testing.assert_allclose(pointing_period_ends(Schedule.protocol("G2")), [60, 125, 195, 275])


def test_steady_load_without_rests_is_one_constant_load():
    # With the same load in the rests the schedule disappears: each period's end is rated as
    # one constant load held from the start (one threecc.simulate over that time).
    for group in ("G1", "G2"):
        ratings = steady_load_ratings(group, 12.0, 12.0)
        for end, rating in zip(
            pointing_period_ends(Schedule.protocol(group)), ratings, strict=True
        ):
            trajectory = threecc.simulate([0.0, end], [12.0, 12.0], PARAMS)
            assert rating == pytest.approx(0.3 * trajectory.MF[-1], rel=1e-9)


@settings(max_examples=25, deadline=None)
@given(pointing=st.floats(5.0, 40.0), rest=st.floats(0.0, 4.0))
def test_the_fatigue_model_rates_g1_above_g2_at_the_last_period(pointing, rest):
    # The model's own ordering of the rest groups (docs/pointing_agent.rst, the Borg study):
    # G2's 20 s rest comes just before its last period, G1's 15 s, and the recent rest
    # counts most; so for a shoulder loaded alike in both groups G1 ends above G2, against
    # the thesis's expectation (G2 more tiring). Both groups start alike.
    g1, g2 = steady_load_ratings("G1", pointing, rest), steady_load_ratings("G2", pointing, rest)
    assert g1[0] == g2[0]
    assert g1[-1] > g2[-1]


def test_steady_load_ratings_rises_with_less_rest_before_a_period():
    # After the second period, G1 has rested 20 s and G2 5 s: with nothing held at rest G2
    # is the more tired, the expected order.
    g1, g2 = steady_load_ratings("G1", 10.0), steady_load_ratings("G2", 10.0)
    assert g2[1] > g1[1] and g2[2] > g1[2]
    with pytest.raises(ValueError, match="pointing_load"):
        steady_load_ratings("G1", 120.0)
    with pytest.raises(ValueError, match="does not divide"):
        steady_load_ratings("G1", 10.0, dt=0.07)


@pytest.mark.parametrize("condition", list(CONDITIONS))
def test_protocol_timing_and_switch_counts(condition):
    zone, group = CONDITIONS[condition]
    subjects = draw_subjects(1, 0, seed=1)
    (run,) = run_protocol(
        lambda obs: np.zeros((len(obs), 4), np.float32), subjects, zone, group, progress=False
    )
    record = run.record
    dt = record.dt
    rests = {"G1": (20, 5, 15, 10), "G2": (5, 10, 20, 15)}[group]
    assert run.time[-1] == pytest.approx(240 + sum(rests))
    assert record.resting.sum() * dt == pytest.approx(sum(rests))
    # Per 60 s period a new target every 1.3 s: 46 full presentations and a last partial one.
    spans = presentations(record)
    assert len(spans) == 4 * 47
    lengths = np.array([b - a for a, b in spans]) * dt
    assert np.sum(np.isclose(lengths, 1.3)) == 4 * 46


def test_protocol_ignores_the_training_episode_options_of_a_policy():
    # A policy's settings carry its training episodes' options; the protocol's episode wins.
    subjects = draw_subjects(1, 0, seed=1)
    kwargs = {"max_episode_steps": 10, "stagger_starts": True, "random_initial_fatigue": True}
    (run,) = run_protocol(
        lambda obs: np.zeros((len(obs), 4), np.float32),
        subjects,
        "waist-bent",
        "G1",
        env_kwargs=kwargs,
        progress=False,
    )
    assert run.time[-1] == pytest.approx(240 + 50)


def result(name, final_values):
    time = np.array([0.0, 60.0, 140.0, 205.0, 280.0])
    borg = np.outer(final_values, [0.0, 0.25, 0.5, 0.75, 1.0])
    return ConditionResult(name, time, borg, np.array([60.0, 140.0, 205.0, 280.0]))


def test_table_and_checks():
    study = BorgStudy(
        {
            "H-G1": result("H-G1", [3.0, 5.0]),
            "H-G2": result("H-G2", [4.0, 6.0]),
            "L-G1": result("L-G1", [1.0, 2.0]),
            "L-G2": result("L-G2", [1.5, 2.5]),
        }
    )
    rows = study.table()
    # Two subjects, 3 and 5: SD sqrt(2), standard error 1, t(0.975, 1) = 12.706 (t table).
    assert (rows[3].pop("condition"), rows[3].pop("period")) == ("H-G1", 4)
    assert rows[3] == pytest.approx(
        {
            "time_s": 280.0,
            "borg_mean": 4.0,
            "borg_sd": np.sqrt(2.0),
            "borg_ci_low": 4.0 - 12.7062,
            "borg_ci_high": 4.0 + 12.7062,
            "borg_min": 3.0,
            "borg_max": 5.0,
            "n_beyond_scale": 0,
        },
        rel=1e-4,
    )
    assert all(study.checks().values()) and len(study.checks()) == 4
    flipped = BorgStudy({"H-G1": result("H-G1", [1.0]), "L-G1": result("L-G1", [2.0])})
    assert flipped.checks() == {"H more fatiguing than L (G1)": False}
    (row,) = flipped.expectations()
    assert (row["more"], row["less"], row["more_mean"], row["less_mean"]) == ("H-G1", "L-G1", 1, 2)


def test_spread_of_24_subjects_and_of_one():
    values = np.arange(24.0)  # mean 11.5, SD sqrt(50) = 7.0711
    out = spread(values)
    assert out["borg_sd"] == pytest.approx(np.sqrt(50.0))
    half = 2.0687 * np.sqrt(50.0) / np.sqrt(24.0)  # t(0.975, 23) = 2.0687 (t table)
    assert out["borg_ci_low"] == pytest.approx(11.5 - half, rel=1e-4)
    assert out["borg_ci_high"] == pytest.approx(11.5 + half, rel=1e-4)
    one = spread([4.0])
    assert one["borg_mean"] == one["borg_min"] == one["borg_max"] == 4.0
    assert np.isnan(one["borg_sd"]) and np.isnan(one["borg_ci_low"])


def report_of(study):
    """The report of `study` with an empty figure, the shipped policy and no recording."""
    fig = plt.figure()
    png = png_bytes(fig)
    plt.close(fig)
    return study_report(
        study,
        study.table(),
        None,
        None,
        {"borg_study.png": png},
        policy=policy_provenance(SHIPPED_POLICY),
        subjects=(2, 0, 7),
        recording=None,
        outputs=["borg_study.csv"],
    )


def test_report_marks_values_beyond_the_scale_and_defines_its_codes():
    study = BorgStudy({"H-G1": result("H-G1", [9.0, 15.0]), "L-G1": result("L-G1", [1.0, 2.0])})
    assert study.table()[3]["n_beyond_scale"] == 1
    report = report_of(study)
    page, markdown = report.html(), report.markdown()
    # The last period's maximum (15) and mean (12) are beyond the scale; the SD (4.24) is not.
    assert '<td class="number flag">15.00 (beyond the scale)</td>' in page
    assert '<td class="number flag">12.00 (beyond the scale)</td>' in page
    assert '<td class="number">4.24</td>' in page
    assert "**15.00 (beyond the scale)**" in markdown
    assert "H-G1 12.00 (beyond the scale) vs L-G1 1.50" in markdown
    for code, words in [
        ("H", "shoulder height"),
        ("L", "waist height"),
        ("G1", "[20, 5, 15, 10] s"),
        ("G2", "[5, 10, 20, 15] s"),
    ]:
        assert f"<dt>{code}</dt><dd>" in page and words in page
    revision = json.loads((SHIPPED_POLICY / "run.json").read_text())["git_revision"]
    assert f"<dt>trained at revision</dt><dd>{revision}</dd>" in page
    assert "(borg_study.png)" in markdown and "data:image/png;base64," in page
    assert "fatigue model alone" not in markdown  # no rest-group comparison was run


def test_report_says_the_rest_groups_order_at_the_end_is_the_models():
    study = BorgStudy({"H-G1": result("H-G1", [2.0, 3.0]), "H-G2": result("H-G2", [2.0, 3.1])})
    markdown = report_of(study).markdown()
    g1, g2 = steady_load_ratings("G1", 10.0), steady_load_ratings("G2", 10.0)
    assert "The fatigue model alone orders the rest groups" in markdown
    assert f"rates G1 {g1[-1]:.2f} and G2 {g2[-1]:.2f}" in markdown


def test_provenance_of_a_policy_without_a_readable_record(tmp_path):
    (tmp_path / "policy.pt").write_bytes(b"weights")
    (tmp_path / "run.json").write_text("[1, 2]")
    out = policy_provenance(tmp_path)
    assert out["policy file"] == f"policy.pt, SHA-256 {hashlib.sha256(b'weights').hexdigest()}"
    assert out["run record"].startswith("none (no readable run.json")
    assert "trained at revision" not in out


def test_rmse_against_hand_computed_values():
    rows = [{"condition": "H-G1", "period": p, "borg_mean": m} for p, m in [(1, 1.0), (2, 2.0)]]
    truth = [
        {"condition": "H-G1", "period": 1, "borg_mean": 2.0},
        {"condition": "H-G1", "period": 2, "borg_mean": 4.0},
    ]
    errors = rmse(rows, truth)
    assert errors["H-G1"] == pytest.approx(np.sqrt((1 + 4) / 2))
    assert errors["all"] == pytest.approx(np.sqrt((1 + 4) / 2))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("condition,borg_mean\nH-G1,2\n", "missing column"),
        ("condition,period,borg_mean\nX-G1,1,2\n", "unknown condition"),
        ("condition,period,borg_mean\nH-G1,1,two\n", "row 2, column borg_mean"),
        ("condition,period,borg_mean\nH-G1,7,2\n", "period"),
        ("condition,period,borg_mean\n", "no ratings"),
        ("condition,period,borg_mean\nH-G1,1,nan\n", "row 2, column borg_mean: must be finite"),
        ("condition,period,borg_mean\nH-G1,1,inf\n", "must be finite"),
    ],
)
def test_malformed_ground_truth(tmp_path, text, message):
    path = tmp_path / "truth.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        read_ground_truth(path)


def test_ground_truth_written_by_a_spreadsheet_with_a_byte_order_mark(tmp_path):
    path = tmp_path / "truth.csv"
    path.write_bytes(b"\xef\xbb\xbfcondition,period,borg_mean\r\nH-G1,4,6.5\r\n")
    assert read_ground_truth(path) == [{"condition": "H-G1", "period": 4, "borg_mean": 6.5}]


def test_ground_truth_with_ranges(tmp_path):
    path = tmp_path / "truth.csv"
    path.write_text("condition,period,borg_mean,borg_min,borg_max\nL-G2,3,2.5,1,4\n")
    assert read_ground_truth(path) == [
        {"condition": "L-G2", "period": 3, "borg_mean": 2.5, "borg_min": 1.0, "borg_max": 4.0}
    ]


def cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "validation", *args], capture_output=True, text=True, timeout=600
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["borg-study", "--policy", "no/such/policy.pt"], "policy file not found"),
        (["borg-study", "--policy", "x", "--conditions", "H-G3"], "unknown condition"),
        (["borg-study", "--policy", "x", "--subjects", "22"], "--subjects"),
        (["borg-study", "--seed", "x"], "invalid int value"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(args, message, tmp_path):
    done = cli(*args, "--out", str(tmp_path)) if args[0] == "borg-study" else cli(*args)
    assert done.returncode == 2
    assert message in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())


def test_cli_malformed_ground_truth(tmp_path):
    truth = tmp_path / "truth.csv"
    truth.write_text("condition,period\nH-G1,1\n")
    done = cli(
        "borg-study", "--policy", "x", "--ground-truth", str(truth), "--out", str(tmp_path / "out")
    )
    assert done.returncode == 2
    assert "missing column(s) borg_mean" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_cli_checks_the_recording_before_any_work_and_writes_nothing(tmp_path):
    recording = default_recording()
    if recording is None:
        pytest.skip("Jang et al.'s recording (arm.data) is not installed")
    truncated = tmp_path / "truncated.dat"
    truncated.write_bytes(recording.read_bytes()[:3000])
    for bad, message in [
        (tmp_path / "none.dat", "no Kinect recording"),
        (truncated, "truncated"),
    ]:
        out = tmp_path / "out"
        done = cli("borg-study", "--recording", str(bad), "--out", str(out), "--quiet")
        assert done.returncode == 2, done.stderr
        assert message in done.stderr
        assert len(done.stderr.strip().splitlines()) == 1
        assert not out.exists()


def test_cli_writes_a_whole_self_contained_report_with_mode_0644(tmp_path):
    recording = default_recording()
    if recording is None:
        pytest.skip("Jang et al.'s recording (arm.data) is not installed")
    out = tmp_path / "results"
    done = cli(
        "borg-study",
        "--subjects",
        "1,0",
        "--conditions",
        "H-G1,L-G1",
        "--recording",
        str(recording),
        "--out",
        str(out),
    )
    assert done.returncode == 0, done.stderr
    # Progress into a pipe: plain lines, no carriage returns or escape codes.
    assert "\x1b" not in done.stderr and "\r" not in done.stderr
    assert "Borg study: 100 % (2/2)" in done.stderr
    names = {
        "borg_study.csv",
        "borg_study.png",
        "recorded_vs_simulated.png",
        "report.html",
        "report.md",
    }
    assert {p.name for p in out.iterdir()} == names  # no temporary left
    for path in out.iterdir():
        assert stat.S_IMODE(os.stat(path).st_mode) == 0o666 & ~current_umask(), path.name
    page = (out / "report.html").read_text()
    images = [
        base64.b64decode(data) for data in re.findall(r'src="data:image/png;base64,([^"]+)"', page)
    ]
    assert len(images) == 2 and all(image.startswith(PNG_SIGNATURE) for image in images)
    assert images[0] == (out / "borg_study.png").read_bytes()
    assert "<dt>G2</dt>" in page and "<dt>trained at revision</dt>" in page
    # Driven by the shipped policy with the participant's light body, the agent's final
    # rating passes 10 (23.7 when this test was written); it must be flagged wherever shown.
    final = re.search(
        r"the participant&#x27;s body: final Borg CR10 ([0-9.]+)( \(beyond the scale\))?", page
    )
    assert final is not None
    assert (float(final.group(1)) > 10) == (final.group(2) is not None)
    assert "final Borg CR10" in done.stdout


def test_binned_quartiles_by_hand():
    from validation.recorded import _binned_quartiles

    time = np.arange(0.0, 4.0, 0.5)  # bins [0, 2) and [2, 4): four samples each
    centres, q25, q50, q75 = _binned_quartiles(time, [1, 2, 3, 4, 10, 10, 10, 50], 2.0)
    np.testing.assert_allclose(centres, [1.0, 3.0])
    np.testing.assert_allclose(q50, [2.5, 10.0])
    np.testing.assert_allclose(q25, [1.75, 10.0])
    np.testing.assert_allclose(q75, [3.25, 20.0])


def test_recorded_figure_clips_a_spike_and_says_so():
    from rl import Zone
    from validation.recorded import RecordedComparison, SimulatedAgent

    t = np.arange(0.0, 120.0, 0.05)
    steady = np.full(t.size, 10.0)
    spiky = 30.0 + 10.0 * (np.arange(t.size) % 26 < 5)
    spiky[1000] = 400.0
    agent = SimulatedAgent("simulated agent, test", t, spiky, np.linspace(0, 15, t.size), 55.0)
    comparison = RecordedComparison(
        t, steady, np.linspace(0, 6, t.size), (agent,), Zone(0.0, 0.5), Schedule((60.0,), ())
    )
    fig = comparison.figure()
    whole, window, rating = fig.axes
    assert whole.get_ylim()[1] < 100.0
    (note,) = [text for text in whole.texts if "raw maxima" in text.get_text()]
    assert "test: 400 N·m at 50 s" in note.get_text()
    assert window.get_xlim() == pytest.approx((27.0, 33.0))
    assert any("beyond the scale" in text.get_text() for text in rating.texts)
    legend = [text.get_text() for text in rating.get_legend().get_texts()]
    assert legend[1] == "simulated agent, test: 15.00 (beyond the scale)"
    plt.close(fig)
