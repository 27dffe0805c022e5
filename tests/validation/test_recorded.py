"""The recorded-vs-simulated comparison on Jang et al.'s Kinect recording."""

import numpy as np
import pytest

from validation.recorded import compare_with_recording, default_recording

RECORDING = default_recording()


@pytest.mark.skipif(RECORDING is None, reason="Jang et al.'s recording (arm.data) is not installed")
def test_relaxed_agents_beside_the_recording():
    # An agent that never acts lets its arm hang: no shoulder moment, no fatigue. The person
    # holds the arm up for four minutes: a clearly positive rating.
    comparison = compare_with_recording(
        lambda obs: np.zeros((len(obs), 4), np.float32), RECORDING, progress=False
    )
    assert [a.label for a in comparison.agents] == [
        "simulated agent, the participant's body",
        "simulated agent, the thesis's average man",
    ]
    assert [a.shoulder_mvt for a in comparison.agents] == [57.2, 54.9]  # participant, thesis
    schedule = comparison.schedule
    assert len(schedule.pointing) == 4 and len(schedule.rests) == 3
    assert 0.3 < comparison.zone.distance < 0.7 and abs(comparison.zone.height) < 0.2
    for agent in comparison.agents:
        span = agent.time[-1] - agent.time[0]
        assert span == pytest.approx(schedule.duration, abs=0.06)
        assert agent.time[0] >= comparison.recorded_time[0]
        assert agent.torque.max() < 0.05 * np.median(comparison.recorded_torque)
        assert agent.borg.max() < 0.05
    assert comparison.recorded_borg[-1] > 3.0
