"""The policy shipped in rl/policies still does what its README says on today's environment."""

import json

import numpy as np

import rl
from rl import Schedule
from validation.evaluate import policy_env_kwargs
from validation.metrics import summarize
from validation.protocol import SHIPPED_POLICY, ZONES, draw_subjects, run_protocol


def test_shipped_policy_has_its_provenance():
    run = json.loads((SHIPPED_POLICY / "run.json").read_text())
    settings = json.loads((SHIPPED_POLICY / "settings.json").read_text())
    assert len(run["git_revision"]) == 40 and run["git_dirty"] is False
    assert run["seed"] == settings["seed"]
    assert settings["env_kwargs"] == {"effort": "3cc-r", "tau_f": 0.1}
    assert (SHIPPED_POLICY / "policy.pt").stat().st_size < 500_000  # small, as promised


def test_shipped_policy_points_at_the_issue_standard():
    # Four subjects, two zones, 20 s of pointing: the issue asks for >= 80 % hits and a median
    # time to reach of at most 1.0 s at the 1.3 s switch time.
    policy = rl.load_policy(SHIPPED_POLICY)
    schedule = Schedule(pointing=(20.0,), rests=(), switch_time=1.3)
    records = []
    for zone in ("shoulder-bent", "waist-straight"):
        runs = run_protocol(
            policy,
            draw_subjects(2, 0, seed=11),
            ZONES[zone],
            schedule,
            env_kwargs=policy_env_kwargs(SHIPPED_POLICY),
            progress=False,
        )
        records += [r.record for r in runs]
    summary = summarize(records)
    assert summary.hit_rate >= 0.8
    assert summary.time_to_reach <= 1.0
    assert np.isfinite(summary.naturalness)
