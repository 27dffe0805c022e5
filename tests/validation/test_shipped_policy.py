"""The policies shipped in rl/policies still do what their READMEs say on today's environment."""

import hashlib
import json

import numpy as np
import pytest

import arm
import rl
from rl import Schedule
from validation import kinematics
from validation.evaluate import policy_env_kwargs
from validation.humanlike import goal_met
from validation.metrics import summarize
from validation.protocol import (
    GENERALIST_POLICY,
    SHIPPED_POLICY,
    THESIS_POLICY,
    ZONES,
    draw_subjects,
    run_protocol,
)

#: The ranges of target sizes the shipped agent was trained over (its README's command).
TRAINING = {"amplitude": [0.2, 0.45], "target_width": [0.03, 0.2]}
#: The first stages: the generalist's (seed 0) and the shipped agent's (seed 1).
WARMUP = SHIPPED_POLICY.with_name("pointing-3cc-r-warmup")
WARMUP_SEED1 = SHIPPED_POLICY.with_name("pointing-3cc-r-warmup-s1")
#: What the shipped agent's second stage adds to the warm-up's settings (its README's command).
SECOND_STAGE = {"within_reach": True, "change_cost": 7200, "hit_bonus": 1.5}
#: The generalist's training draws (its README's command; docs/layouts.rst).
GENERALIST = {
    "effort": "3cc-r",
    "tau_f": 0.1,
    "amplitude": [0.1, 0.45],
    "target_width": [0.02, 0.2],
    "lateral_offset": [-0.2, 0.2],
    "zone_height": [-0.45, 0.3],
    "within_reach": True,
    "bodies": "male:0.5,stature=1.45-2.00,mass=40-120",
    "hit_bonus": 3.0,
}
#: Jang et al.'s recorded person through validation.kinematics (docs/humanlike.rst).
PERSON_PEAK_SPEED = 0.534  # m/s
PERSON_TORQUE_RATE = 4.25  # N·m/s, median while pointing


@pytest.mark.parametrize(
    ("folder", "env_kwargs", "seed"),
    [
        (SHIPPED_POLICY, {"effort": "3cc-r", "tau_f": 0.1, **TRAINING, **SECOND_STAGE}, 1),
        (WARMUP_SEED1, {"effort": "3cc-r", "tau_f": 0.1, **TRAINING}, 1),
        (WARMUP, {"effort": "3cc-r", "tau_f": 0.1, **TRAINING}, 0),
        (GENERALIST_POLICY, GENERALIST, 0),
        (THESIS_POLICY, {"effort": "3cc-r", "tau_f": 0.1, "model": "thesis"}, 0),
    ],
)
def test_shipped_policies_have_their_provenance(folder, env_kwargs, seed):
    run = json.loads((folder / "run.json").read_text())
    settings = json.loads((folder / "settings.json").read_text())
    assert len(run["git_revision"]) == 40 and run["git_dirty"] is False
    assert run["seed"] == settings["seed"] == seed
    assert settings["env_kwargs"] == env_kwargs
    assert (folder / "policy.pt").stat().st_size < 500_000  # small, as promised
    # A warm-started policy names the file it started from; a shipped one has its digest (an
    # intermediate run's file is retrained by the command in the policy's README).
    start = run.get("init_policy")
    if start is not None:
        assert settings["init_policy"] == start["path"] and len(start["sha256"]) == 64
        if start["path"].startswith("rl/policies/"):
            shipped = folder.parents[2] / start["path"]
            assert hashlib.sha256(shipped.read_bytes()).hexdigest() == start["sha256"]


def test_the_thesis_policy_points_at_its_issue_standard():
    # Four subjects, two zones, 20 s of pointing: >= 80 % hits and a median time to reach of at
    # most 1.0 s at the 1.3 s switch time (the PPO issue's standard).
    policy = rl.load_policy(THESIS_POLICY)
    schedule = Schedule(pointing=(20.0,), rests=(), switch_time=1.3)
    records = []
    for zone in ("shoulder-bent", "waist-straight"):
        runs = run_protocol(
            policy,
            draw_subjects(2, 0, seed=11),
            ZONES[zone],
            schedule,
            env_kwargs=policy_env_kwargs(THESIS_POLICY),
            progress=False,
        )
        records += [r.record for r in runs]
    summary = summarize(records)
    assert summary.hit_rate >= 0.8
    assert summary.time_to_reach <= 1.0
    assert np.isfinite(summary.naturalness)


def _shipped_kinematics(zones, per_zone, pointing=30.0, rest=10.0):
    """The shipped agent's measures as the thesis's average man: ``(exact, low_passed)``, the
    second measured as the person is (velocities and torque low-passed as a recording's;
    docs/humanlike.rst)."""
    policy = rl.load_policy(SHIPPED_POLICY)
    schedule = Schedule(pointing=(pointing, pointing), rests=(rest,), switch_time=1.3)
    body = arm.Anthropometry.thesis()
    records = []
    for zone in zones:
        runs = run_protocol(
            policy,
            [body] * per_zone,
            ZONES[zone],
            schedule,
            env_kwargs=policy_env_kwargs(SHIPPED_POLICY),
            seed=3,
            progress=False,
        )
        records += [r.record for r in runs]
    exact = [kinematics.motion_from_record(r) for r in records]
    seen = [
        kinematics.motion_from_record(r, smoothing=kinematics.SMOOTHING_WINDOW, body=body)
        for r in records
    ]
    return kinematics.measure(exact).table(), kinematics.measure(seen).table()


def test_the_shipped_policy_moves_like_a_person_where_it_was_shown_to():
    # What the human-like user achieved (docs/pointing_agent.rst; 20 agents there, 4 here), as
    # regression bounds with a margin; the thesis's agent fails all but the hit rate and the
    # path (peak speed 8.2 m/s, torque rate 102 N·m/s, elbow 150° at rest), the warm-up agent
    # the speed (first hit 0.35 s after the switch, peak 1.34 m/s). The slowed agent misses
    # some far targets of the waist-straight zone (0.72-0.74 hit there with 10 agents).
    row, seen = _shipped_kinematics(("shoulder-bent", "waist-straight"), 2)
    assert row["hit_fraction"] >= 0.7
    assert row["switch_duration_s"] >= 0.4
    assert row["switch_path_ratio"] <= 1.3
    assert row["switch_peak_speed_m_s"] <= 2.2 * PERSON_PEAK_SPEED
    for measured in (row, seen):  # the torque applied, and as a recording would show it
        assert measured["torque_rate_median_Nm_s"] <= 3 * PERSON_TORQUE_RATE
        assert measured["rest_segment_speed_m_s"] <= 0.06
    assert row["rest_elbow_flexion_deg"] <= 30.0


def test_the_shipped_policy_meets_the_human_like_issues_protocol_goals():
    # The issue's goals on the protocol in full (four zones, G1) as the thesis's average man
    # (5 per zone). The peak speed is judged as the person's is measured, low-passed (1.01 m/s
    # here; 1.08 exact, above twice the person's 0.534); the resting speed both ways. η is not
    # met, nor by the recorded person (docs/humanlike.rst).
    row, seen = _shipped_kinematics(tuple(ZONES), 5, pointing=60.0, rest=20.0)
    assert row["hit_fraction"] >= 0.9
    assert goal_met(row["switch_duration_s"], 0.4, 1.0)
    assert 0.5 * PERSON_PEAK_SPEED <= seen["switch_peak_speed_m_s"] <= 2 * PERSON_PEAK_SPEED
    assert row["switch_path_ratio"] <= 1.3
    assert row["rest_elbow_flexion_deg"] <= 30.0
    assert row["rest_segment_speed_m_s"] <= 0.05 and seen["rest_segment_speed_m_s"] <= 0.05


def test_the_shipped_policy_hits_the_thesis_populations_targets():
    # The hit-rate goal for the 20 agents of `python -m validation evaluate` (the thesis's
    # population: 5 per zone, two women among them), protocol G1.
    from validation.evaluate import evaluate

    result = evaluate(
        rl.load_policy(SHIPPED_POLICY), env_kwargs=policy_env_kwargs(SHIPPED_POLICY), progress=False
    )
    assert result.overall.n_agents == 20
    assert result.overall.hit_rate >= 0.9


def test_the_shipped_generalist_meets_every_goal_of_the_layout_issue():
    # The layout issue's goals for the generalist (validation.generalist): within 10 % of the
    # specialist on the protocol, >= 0.9 of the held-out layouts' targets hit, the participant's
    # body under his MVT and within 1.5 of the recording's final Borg CR10 (docs/layouts.rst).
    from validation.generalist import run_generalist
    from validation.recorded import default_recording

    agents = [
        (str(path), rl.load_policy(path), policy_env_kwargs(path))
        for path in (GENERALIST_POLICY, SHIPPED_POLICY)
    ]
    rows = run_generalist(*agents, default_recording(), progress=False).table()
    assert all(row["pass"] != "FAIL" for row in rows), [r["measure"] for r in rows]
