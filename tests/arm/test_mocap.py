"""arm.mocap: joint angles, derivatives, torque from motion, the Kinect reader, and Jang's data."""

import numpy as np
import pytest

import threecc
from arm import Anthropometry, Arm, mocap
from arm.data import JANG2017_FILES, jang2017_path


@pytest.fixture(scope="module")
def arm():
    return Arm(Anthropometry.thesis())


def trajectory(t):
    """A smooth 3-D pointing-like motion within the limits, with its exact derivatives."""
    w = np.array([1.3, 0.9, 1.1, 1.7])  # rad/s
    centre = np.array([1.2, 0.3, 0.4, 1.0])
    amplitude = np.array([0.5, 0.2, 0.4, 0.5])
    phase = w * t[:, None]
    q = centre + amplitude * np.sin(phase)
    v = amplitude * w * np.cos(phase)
    a = -amplitude * w**2 * np.sin(phase)
    return q, v, a


def recorded(arm, q, point="wrist"):
    positions = [arm.positions(row) for row in q]
    return (
        np.array([p.shoulder for p in positions]),
        np.array([p.elbow for p in positions]),
        np.array([getattr(p, point) for p in positions]),
    )


def exact_torques(arm, q, v, a):
    return np.array([arm.shoulder_torque(q[i], v[i], a[i]) for i in range(len(q))], dtype=float)


def test_joint_angles_invert_forward_kinematics(arm):
    rng = np.random.default_rng(0)
    # Away from the two singular poses (elbow straight, upper arm straight sideways).
    q = rng.uniform([-2.5, -0.9, -1.4, 0.3], [2.5, 1.2, 3.0, 2.5], (500, 4))
    shoulder, elbow, hand = recorded(arm, q, "fingertip")
    angles = mocap.joint_angles(arm, shoulder, elbow, hand)
    # Independent samples, so compare modulo 2π (joint_angles unwraps along time).
    difference = np.angle(np.exp(1j * (angles - q)))
    assert np.abs(difference).max() < 1e-12


def test_derivatives_are_exact_for_cubics_even_with_jitter():
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 4.0, 0.02)
    jittered = t + rng.uniform(-0.004, 0.004, t.size)
    jittered = np.delete(jittered, [50, 51, 120])  # dropped frames
    for times in (t, jittered):
        x = 0.3 * times**3 - times**2 + 2.0 * times - 1.0
        value, rate, acceleration = mocap.derivatives(times, np.column_stack([x, -x]))
        np.testing.assert_allclose(value[:, 0], x, atol=1e-9)
        np.testing.assert_allclose(rate[:, 0], 0.9 * times**2 - 2 * times + 2, atol=1e-8)
        np.testing.assert_allclose(acceleration[:, 0], 1.8 * times - 2, atol=1e-7)
        np.testing.assert_allclose(acceleration[:, 1], -(1.8 * times - 2), atol=1e-7)


def test_torque_from_positions_matches_rnea_on_the_true_motion(arm):
    t = np.arange(0.0, 6.0, 0.02)
    q, v, a = trajectory(t)
    truth = exact_torques(arm, q, v, a)
    shoulder, elbow, hand = recorded(arm, q)
    torque = mocap.shoulder_torque(arm, t, shoulder, elbow, hand)
    # A cubic Savitzky-Golay over 0.3 s on components up to 1.7 rad/s: relative derivative
    # errors ~ (ωW)^4 / 1000 ≈ 1e-5 in the interior; the ends are extrapolated.
    interior = slice(15, -15)
    scale = np.abs(truth).max()
    assert np.abs(torque[interior] - truth[interior]).max() < 1e-3 * scale
    assert np.abs(torque - truth).max() < 2e-2 * scale


def test_jittery_sampling_and_the_straight_arm(arm):
    rng = np.random.default_rng(2)
    t = np.sort(np.arange(0.0, 6.0, 1 / 30) + rng.uniform(-0.003, 0.003, 180))
    q, v, a = trajectory(t)
    # Straighten the elbow fully for a while: humeral rotation is then undetermined.
    q[:, 3] = np.clip(1.3 * np.sin(0.8 * t), 0.0, None)
    v[:, 3] = np.where(q[:, 3] > 0, 1.3 * 0.8 * np.cos(0.8 * t), 0.0)
    a[:, 3] = np.where(q[:, 3] > 0, -1.3 * 0.64 * np.sin(0.8 * t), 0.0)
    shoulder, elbow, hand = recorded(arm, q)
    angles = mocap.joint_angles(arm, shoulder, elbow, hand)
    assert np.all(np.isfinite(angles))
    assert np.abs(np.diff(angles[:, 2])).max() < 0.1  # rotation stays continuous
    straight = q[:, 3] < np.deg2rad(10)
    assert straight.sum() > 20
    np.testing.assert_allclose(angles[~straight], q[~straight], atol=1e-9)
    torque = mocap.shoulder_torque(arm, t, shoulder, elbow, hand)
    truth = exact_torques(arm, q, v, a)
    # The elbow's kink at 0 rad is smoothed by the filter; elsewhere the estimate is close.
    far = np.abs(t[:, None] - t[np.flatnonzero(np.diff(q[:, 3] > 0))][None, :]).min(1) > 0.4
    far &= (t > 0.3) & (t < t[-1] - 0.3)
    assert np.abs(torque[far] - truth[far]).max() < 0.02 * np.abs(truth).max()


def test_analyse_chains_torque_load_and_fatigue(arm):
    t = np.arange(0.0, 30.0, 0.02)
    q, _, _ = trajectory(t)
    shoulder, elbow, hand = recorded(arm, q)
    params = threecc.Params.preset("jang2017")
    result = mocap.analyse(arm, t, shoulder, elbow, hand, params=params)
    torque = mocap.shoulder_torque(arm, t, shoulder, elbow, hand)
    np.testing.assert_array_equal(result.torque, torque)
    np.testing.assert_allclose(result.torque_norm, np.linalg.norm(torque, axis=1))
    np.testing.assert_allclose(result.load, result.torque_norm / arm.shoulder_mvt * 100)
    expected = threecc.simulate(t, result.load, params)
    np.testing.assert_array_equal(result.fatigue.MF, expected.MF)
    np.testing.assert_allclose(result.borg, 0.3 * expected.MF)
    assert result.clipped == 0


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (
            lambda arm: mocap.joint_angles(
                arm, np.zeros((3, 3)), np.zeros((3, 3)), np.ones((3, 3))
            ),
            "zero length",
        ),
        (
            lambda arm: mocap.joint_angles(
                arm, np.zeros((3, 2)), np.zeros((3, 3)), np.ones((3, 3))
            ),
            "shape",
        ),
        (
            lambda arm: mocap.joint_angles(
                "arm", np.zeros((3, 3)), np.ones((3, 3)), np.ones((3, 3))
            ),
            "arm.Arm",
        ),
        (lambda arm: mocap.derivatives([0.0, 0.0, 1.0], np.zeros(3)), "increasing"),
        (lambda arm: mocap.derivatives(np.arange(5) * 0.02, np.zeros(5)), "window"),
        (lambda arm: mocap.derivatives(np.arange(50) * 0.02, np.zeros(50), window=-1), "window"),
    ],
)
def test_invalid_input_raises(arm, call, message):
    with pytest.raises(ValueError, match=message):
        call(arm)


# ------------------------------------------------------------------ the Kinect recording


@pytest.fixture(scope="module")
def kinect_path():
    return jang2017_path("KinectSkeletonData.dat")


@pytest.fixture(scope="module")
def recording(kinect_path):
    return mocap.read_kinect_recording(kinect_path)


def test_read_kinect_recording_header_times_and_frame(recording):
    # Facts from the data README.
    assert recording.task == "Pointing_Task 0"
    assert len(recording) == 15040
    assert recording.t[0] == pytest.approx(25.160) and recording.t[-1] == pytest.approx(326.060)
    assert set(np.round(np.diff(recording.t), 6)) == {0.02, 0.06}
    # World frame: origin at the median right shoulder; the hand in front of it (x > 0) while
    # pointing; SpineMid (the camera data's origin) to the shoulder's left and below it.
    np.testing.assert_allclose(np.median(recording.shoulder, axis=0), 0.0, atol=1e-12)
    ahead = recording.hand[:, 0] - recording.shoulder[:, 0]
    assert 0.05 < np.median(ahead) < 0.6 and np.percentile(ahead, 99) < 0.6
    spine_mid = np.median(recording.joints[:, mocap.KINECT_JOINTS.index("SpineMid")], axis=0)
    assert spine_mid[1] == pytest.approx(0.16, abs=0.02)  # ShoulderRight x ≈ +0.16 m (camera)
    assert spine_mid[2] == pytest.approx(-0.185, abs=0.02)  # ShoulderRight y ≈ +0.185 m
    head = np.median(recording.joints[:, mocap.KINECT_JOINTS.index("Head")], axis=0)
    assert head[2] > 0.2  # up is up


def test_the_recording_ships_with_the_package():
    # Sizes from the README's format: the 15-byte text header, 3 + 1 int32, 15040 frames of
    # 11 x 3 float32 and two int32; result.dat: 15036 records of 5 float32.
    assert jang2017_path().stat().st_size == 15 + 16 + 15040 * (11 * 3 * 4 + 8)
    assert jang2017_path("result.dat").stat().st_size == 15036 * 5 * 4
    readme = jang2017_path("README.md").read_text(encoding="utf-8")
    assert "doi:10.1145/3025453.3025523" in readme and "CDesignGitHub" in readme
    assert all(jang2017_path(name).is_file() for name in JANG2017_FILES)
    assert mocap.read_kinect_recording().task == "Pointing_Task 0"
    with pytest.raises(ValueError, match="name must be one of"):
        jang2017_path("../../etc/passwd")


def test_read_jang2017_result_facts_and_errors(tmp_path):
    result = mocap.read_jang2017_result()
    # README: records from the fifth frame on (25160 ms + 4 x 20 ms), 15036 of them, the three
    # compartments of each summing to 100 %.
    assert len(result) == 15036 and result.t[0] == pytest.approx(25.240)
    np.testing.assert_allclose(result.MA + result.MF + result.MR, 100.0, atol=1e-3)
    with pytest.raises(FileNotFoundError, match=r"no Jang et al\. result"):
        mocap.read_jang2017_result(tmp_path / "missing.dat")
    truncated = tmp_path / "truncated.dat"
    truncated.write_bytes(jang2017_path("result.dat").read_bytes()[:-3])
    with pytest.raises(ValueError, match="whole number of 5-value float32 records"):
        mocap.read_jang2017_result(truncated)
    backwards = tmp_path / "backwards.dat"
    backwards.write_bytes(np.array([[2.0, 1, 0, 100, 0], [1.0, 1, 0, 100, 0]], "<f4").tobytes())
    with pytest.raises(ValueError, match="time stamps must increase"):
        mocap.read_jang2017_result(backwards)


def test_read_kinect_recording_errors(tmp_path, kinect_path):
    with pytest.raises(FileNotFoundError, match="no Kinect recording"):
        mocap.read_kinect_recording(tmp_path / "missing.dat")
    raw = kinect_path.read_bytes()
    truncated = tmp_path / "truncated.dat"
    truncated.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match="truncated"):
        mocap.read_kinect_recording(truncated)
    garbage = tmp_path / "garbage.dat"
    garbage.write_bytes(b"\x00\x01\x02")
    with pytest.raises(ValueError, match="header"):
        mocap.read_kinect_recording(garbage)
    wrong = tmp_path / "wrong.dat"
    header_end = raw.index(b"0") + 1
    wrong.write_bytes(raw[:header_end] + np.int32(12).tobytes() + raw[header_end + 4 :])
    with pytest.raises(ValueError, match="11 tracked points"):
        mocap.read_kinect_recording(wrong)


# ------------------------------------------------------------------ validation against Jang

JANG = Anthropometry.from_de_leva("male", 71.1, 0.275, 0.26, 0.21, 57.2)


@pytest.fixture(scope="module")
def jang_result():
    return mocap.read_jang2017_result()


def test_their_fatigue_follows_from_their_torque(jang_result):
    """Our reading of result.dat and of their 3CC: load = T / 57.2, explicit Euler, the load of
    frame i over the step ending at frame i (a zero-order hold shifted by one sample)."""
    t = jang_result.t
    load = jang_result.torque / 57.2 * 100.0
    held = np.append(load[1:], load[-1])
    MA, MF = jang_result.MA[0], jang_result.MF[0]
    state0 = (MA, MF, 100.0 - MA - MF)
    params = threecc.Params.preset("jang2017")
    euler = threecc.simulate(t, held, params, method="euler", state0=state0)
    assert np.abs(euler.MF - jang_result.MF).max() < 2e-4
    assert np.abs(euler.MA - jang_result.MA).max() < 2e-4
    exact = threecc.simulate(t, held, params, state0=state0)
    assert np.abs(exact.MF - jang_result.MF).max() < 1e-3


@pytest.fixture(scope="module")
def ours(recording):
    return mocap.analyse_recording(Arm(JANG), recording, params=threecc.Params.preset("jang2017"))


def test_torque_follows_theirs(ours, recording, jang_result):
    # Their records start at the fifth frame, at the same time stamps.
    np.testing.assert_allclose(recording.t[4:], jang_result.t, atol=1e-9)
    theirs = jang_result.torque
    mine = ours.torque_norm[4:]
    assert np.corrcoef(mine, theirs)[0, 1] >= 0.95


@pytest.fixture(scope="module")
def comparison(ours, jang_result):
    return _against_theirs(ours, jang_result)


def _against_theirs(result, jang_result):
    """Our torque and fatigue beside their library's output (theirs start at our fifth frame)."""
    theirs = jang_result.torque
    mine = result.torque_norm[4:]
    return {
        "correlation": np.corrcoef(mine, theirs)[0, 1],
        "median_ratio": np.median(mine / theirs),
        "final_MF_ratio": result.fatigue.MF[-1] / jang_result.MF[-1],
    }


@pytest.fixture(scope="module")
def two_link(recording, jang_result):
    """Their library's arm, as far as its output shows: upper arm and forearm, no hand mass."""
    person = Anthropometry.from_de_leva("male", 71.1, 0.275, 0.26, 0.21, 57.2, hand_mass=False)
    result = mocap.analyse_recording(
        Arm(person), recording, params=threecc.Params.preset("jang2017")
    )
    return _against_theirs(result, jang_result)


def test_full_arm_is_heavier_than_their_estimate(comparison):
    # The complete de Leva arm carries the hand's 0.43 kg at the longest lever (docs/arm_mocap.rst).
    assert comparison["correlation"] >= 0.95
    assert comparison["median_ratio"] > 1.1


def test_two_link_arm_matches_their_torque_and_fatigue(two_link):
    """The issue's criteria: r >= 0.95, median ratio ours/theirs within [0.9, 1.1], final M_F
    within 10 %."""
    assert two_link["correlation"] >= 0.95
    assert 0.9 <= two_link["median_ratio"] <= 1.1
    assert abs(two_link["final_MF_ratio"] - 1.0) <= 0.1
