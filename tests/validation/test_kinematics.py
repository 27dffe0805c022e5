"""Kinematic measures on hand-made trajectories with closed forms, and on the real recording."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arm import Anthropometry, Arm, mocap
from validation import kinematics as K
from validation.metrics import Record
from validation.recorded import default_recording, participant

RECORDING = default_recording()


def minimum_jerk(t, duration, start, end):
    """Position and velocity of the minimum-jerk movement (Flash & Hogan 1985)."""
    tau = np.clip(np.asarray(t) / duration, 0.0, 1.0)
    shape = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    rate = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / duration
    delta = np.asarray(end, float) - np.asarray(start, float)
    return start + shape[:, None] * delta, rate[:, None] * delta


def motion(t, tip, velocity, resting=None, torque=None):
    n = len(t)
    elbow = np.tile([0.0, 0.0, -0.3], (n, 1))
    return K.Motion(
        label="test",
        t=t,
        elbow=elbow,
        wrist=elbow + np.array([0.0, 0.0, -0.25]),
        tip=tip,
        tip_velocity=velocity,
        upper_arm_velocity=np.zeros((n, 3)),
        lower_arm_velocity=np.zeros((n, 3)),
        arm_com=np.tile([0.0, 0.0, -0.3], (n, 1)),
        shoulder_torque=np.zeros((n, 3)) if torque is None else torque,
        resting=np.zeros(n, bool) if resting is None else resting,
    )


@settings(max_examples=30, deadline=None)
@given(
    duration=st.floats(0.2, 2.0),
    distance=st.floats(0.05, 0.6),
    azimuth=st.floats(0, 2 * np.pi),
    elevation=st.floats(-1.5, 1.5),
)
def test_minimum_jerk_has_its_closed_form_measures(duration, distance, azimuth, elevation):
    # v(τ) = 30 τ²(1-τ)² D/T: peak 30/16 D/T at τ = 1/2, mean D/T, a straight path.
    direction = np.array(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            np.sin(elevation),
        ]
    )
    t = np.linspace(0.0, duration, 2001)
    start = np.array([0.3, 0.0, -0.1])
    position, velocity = minimum_jerk(t, duration, start, start + distance * direction)
    m = K.measure_movement(t, position, np.linalg.norm(velocity, axis=1), 0, len(t) - 1)
    assert m.peak_to_mean == pytest.approx(K.MINIMUM_JERK_PEAK_TO_MEAN, rel=1e-5)
    assert m.peak_time == pytest.approx(0.5, abs=1e-3)
    assert m.path_ratio == pytest.approx(1.0, abs=1e-9)
    assert m.peak_speed == pytest.approx(1.875 * distance / duration, rel=1e-6)
    assert m.duration == pytest.approx(duration)
    assert m.distance == pytest.approx(distance)
    assert m.submovements == 1


def test_semicircle_path_ratio_is_pi_over_two():
    theta = np.linspace(0.0, np.pi, 1001)
    t = theta / np.pi
    radius = 0.1
    position = np.column_stack([radius * np.cos(theta), radius * np.sin(theta), np.zeros_like(t)])
    speed = np.full(t.size, np.pi * radius)
    m = K.measure_movement(t, position, speed, 0, t.size - 1)
    assert m.path_ratio == pytest.approx(np.pi / 2, rel=1e-5)
    assert m.peak_to_mean == pytest.approx(1.0)


def test_two_peaked_speed_counts_two_submovements():
    t = np.linspace(0.0, 1.1, 1101)
    _, first = minimum_jerk(t, 0.6, [0, 0, 0], [0.2, 0, 0])
    _, second = minimum_jerk(t - 0.5, 0.6, [0, 0, 0], [0.1, 0, 0])
    # The second starts before the first ends: the speed dips to 0.09 m/s between peaks of
    # 0.625 and 0.31 m/s (prominence 0.22 m/s, over 20 % of the peak).
    speed = first[:, 0] + second[:, 0]
    assert K.count_submovements(speed) == 2
    # A ripple of 5 % of the peak is no submovement at the 20 % rule.
    single = np.linalg.norm(minimum_jerk(t, 1.0, [0, 0, 0], [0.3, 0, 0])[1], axis=1)
    rippled = single * (1 + 0.05 * np.sin(2 * np.pi * 8 * t))
    assert K.count_submovements(rippled) == 1
    # A movement cut while still fast counts its last peak.
    assert K.count_submovements(np.linspace(0.0, 2.0, 20)) == 1
    assert K.count_submovements(np.zeros(5)) == 0


def test_constant_torque_ramp_gives_its_slope():
    t = np.arange(0.0, 3.0, 0.05)
    slope = np.array([2.0, -3.0, 6.0])  # ||slope|| = 7 N·m/s
    torque = np.array([1.0, 5.0, -2.0]) + t[:, None] * slope
    tm = K.torque_measures(t, torque)
    assert tm.rate_median == pytest.approx(7.0)
    assert tm.rate_max == pytest.approx(7.0)
    assert tm.max == pytest.approx(np.linalg.norm(torque[-1]))
    # Only pairs of samples inside the mask count.
    mask = t < 1.0
    torque[~mask] = 0.0
    masked = K.torque_measures(t, torque, mask)
    assert masked.rate_max == pytest.approx(7.0)
    assert masked.samples == mask.sum()


def test_onset_segmentation_finds_the_threshold_crossings():
    # Rest, a 0.3 m minimum-jerk movement of 0.8 s, then hold: one movement, from the first
    # sample above 0.15 m/s to the first back below it (the crossings solve 30τ²(1-τ)² D/T =
    # 0.15, a quartic in τ).
    dt, duration, distance = 0.01, 0.8, 0.3
    t = np.arange(0.0, 2.0, dt) + dt
    position, velocity = minimum_jerk(t - 0.5, duration, [0.3, 0, 0], [0.3, distance, 0])
    m = motion(t, position, velocity)
    spans = K.onset_movements(m)
    assert len(spans) == 1
    roots = np.roots([30, -60, 30, 0, -K.SPEED_THRESHOLD * duration / distance]).real
    tau = np.sort(roots[(roots > 0) & (roots < 1)])
    measured = K.measure_movements(m, spans)[0]
    assert measured.duration == pytest.approx(duration * (tau[1] - tau[0]), abs=2 * dt)
    # Shorter than the minimum amplitude, or during a rest: not a movement.
    small, small_v = minimum_jerk(t - 0.5, duration, [0.3, 0, 0], [0.3, 0.1, 0])
    assert K.onset_movements(motion(t, small, small_v * 3)) == []
    assert K.onset_movements(motion(t, position, velocity, resting=t > 0.9)) == []


def test_rest_measures_of_hand_made_postures():
    t = np.arange(1, 11) * 0.1
    n = t.size
    hanging = motion(t, np.zeros((n, 3)), np.zeros((n, 3)), resting=np.ones(n, bool))
    rest = K.rest_measures(hanging)
    assert rest.elbow_flexion == pytest.approx(0.0, abs=1e-9)
    assert rest.arm_angle == pytest.approx(0.0, abs=1e-9)
    assert rest.samples == n
    # Forearm forward: a right angle; the arm's centre of mass straight forward: 90°.
    elbow = np.tile([0.0, 0.0, -0.3], (n, 1))
    assert K.elbow_flexion(elbow, elbow + np.array([0.25, 0, 0])) == pytest.approx(np.full(n, 90.0))
    assert K.arm_angle(np.tile([0.2, 0.0, 0.0], (n, 1))) == pytest.approx(np.full(n, 90.0))


def test_fingertip_velocity_and_arm_com_agree_with_pinocchio():
    body = Anthropometry.thesis(hand_extra_mass=0.3)
    arm = Arm(body)
    rng = np.random.default_rng(3)
    fid = arm.model.getFrameId("fingertip")
    for _ in range(5):
        q, v = rng.uniform(-1, 1, 4), rng.uniform(-3, 3, 4)
        obs = arm.observe(q, v)
        pin.forwardKinematics(arm.model, arm.data, q, v)
        pin.updateFramePlacements(arm.model, arm.data)
        expected = pin.getFrameVelocity(arm.model, arm.data, fid, pin.LOCAL_WORLD_ALIGNED).linear
        got = K.fingertip_velocity(
            obs[None, 0:3], obs[None, 6:9], obs[None, 15:18], obs[None, 18:21]
        )
        np.testing.assert_allclose(got[0], expected, atol=1e-12)
        com = K.arm_centre_of_mass(body, obs[None, 0:3], obs[None, 3:6])
        np.testing.assert_allclose(com[0], pin.centerOfMass(arm.model, arm.data, q), atol=1e-12)


def test_motion_from_record_switches_and_smoothing():
    # Two presentations of 4 steps at 0.1 s; the second target is hit on its third step.
    n, dt = 8, 0.1
    zeros = np.zeros((n, 3))
    tip = np.tile([0.3, 0.0, 0.0], (n, 1))
    tip[::2, 1] = 0.02  # chattering between two points 2 cm apart at the control rate
    velocity = np.zeros((n, 3))
    velocity[:, 1] = np.where(np.arange(n) % 2, -1.0, 1.0)  # fast at each step's end
    hit = np.zeros(n, bool)
    hit[6] = True
    record = Record(
        dt=dt,
        switch_time=0.4,
        upper_arm=0.29,
        resting=np.zeros(n, bool),
        hit=hit,
        distance=np.zeros(n),
        target_index=np.repeat([0, 1], 4),
        elbow=np.tile([0.0, 0.0, -0.29], (n, 1)),
        wrist=np.tile([0.25, 0.0, -0.29], (n, 1)),
        fingertip=tip,
        shoulder_torque=zeros,
        fingertip_velocity=velocity,
        upper_arm_velocity=zeros,
        lower_arm_velocity=zeros,
        arm_com=np.tile([0.1, 0.0, -0.25], (n, 1)),
    )
    m = K.motion_from_record(record)
    np.testing.assert_array_equal(m.switches, [[3, 6]])  # the first presentation has no switch
    np.testing.assert_allclose(m.t, dt * np.arange(1, n + 1))
    assert K.switch_movements(m) == [(3, 6)]
    assert m.speed.min() == pytest.approx(1.0)
    smoothed = K.motion_from_record(record, smoothing=0.7)
    assert smoothed.speed[3:-3].max() < 0.3  # the chatter averages out (away from the ends)


def test_motion_from_record_estimates_a_held_arms_torque_as_a_recordings():
    # Upper arm straight forward, forearm straight up, held still: the shoulder holds the
    # arm's weight at the horizontal distance of its centre of mass, by hand
    # g (m_UA c_UA + m_LA L_UA) with m_LA the forearm, hand and held mass; the record's own
    # torque (zeros here) is replaced.
    body = Anthropometry.thesis(hand_extra_mass=0.5)
    n, dt = 20, 0.05
    length = body.upper_arm.length
    zeros = np.zeros((n, 3))
    record = Record(
        dt=dt,
        switch_time=1.3,
        upper_arm=length,
        resting=np.zeros(n, bool),
        hit=np.zeros(n, bool),
        distance=np.zeros(n),
        target_index=np.zeros(n, int),
        elbow=np.tile([length, 0.0, 0.0], (n, 1)),
        wrist=np.tile([length, 0.0, 0.25], (n, 1)),
        fingertip=np.tile([length, 0.0, 0.4], (n, 1)),
        shoulder_torque=zeros,
        fingertip_velocity=zeros,
        upper_arm_velocity=zeros,
        lower_arm_velocity=zeros,
        arm_com=zeros,
    )
    lower_mass = body.lower_arm.mass + body.hand.mass + body.hand_extra_mass
    expected = 9.81 * (body.upper_arm.mass * body.upper_arm.com + lower_mass * length)
    m = K.motion_from_record(record, smoothing=K.SMOOTHING_WINDOW, body=body)
    norm = np.linalg.norm(m.shoulder_torque, axis=1)
    np.testing.assert_allclose(norm, expected, rtol=1e-9)
    # About the horizontal axis across the arm (world y); nothing about the others.
    np.testing.assert_allclose(m.shoulder_torque[:, [0, 2]], 0.0, atol=1e-9)
    assert K.motion_from_record(record).shoulder_torque is record.shoulder_torque
    with pytest.raises(ValueError, match="smoothing"):
        K.motion_from_record(record, body=body)


def test_fitts_fit_recovers_a_known_line():
    ids = np.array([1.0, 1.6, 2.3, 3.1, 4.0])
    fit = K.fit_fitts(ids, 0.2 + 0.15 * ids)
    assert (fit.a, fit.b, fit.r2) == pytest.approx((0.2, 0.15, 1.0))
    noisy = 0.2 + 0.15 * ids + np.array([0.02, -0.03, 0.01, 0.03, -0.02])
    worse = K.fit_fitts(ids, noisy)
    assert 0.9 < worse.r2 < 1.0
    assert K.index_of_difficulty(0.3, 0.1) == pytest.approx(2.0)
    with pytest.raises(ValueError, match="two distinct"):
        K.fit_fitts([2.0, 2.0], [0.5, 0.6])


def test_bad_motion():
    t = np.arange(3) * 0.1
    with pytest.raises(ValueError, match="increasing"):
        motion(np.zeros(3), np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="tip"):
        motion(t, np.zeros((2, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="start < stop"):
        K.measure_movement(t, np.zeros((3, 3)), np.zeros(3), 2, 1)


@pytest.fixture(scope="module")
def recorded_motion():
    if RECORDING is None:
        pytest.skip("the Jang et al. recording is not available")
    return K.motion_from_recording(mocap.read_kinect_recording(RECORDING), participant())


def test_recording_reproduces_the_issue_figures(recorded_motion):
    # Issue #11's measurement of Jang et al.'s person: hand movements over 15 cm segmented at
    # 0.15 m/s, median movement time 0.74 s and peak hand speed 0.54 m/s over ~0.28 m; the
    # shoulder torque over the whole recording median 8.7 N·m, max 10.9 N·m, median rate
    # 3.7 N·m/s. Tolerances: the issue's rounding for the torques (deterministic pipeline); for
    # the movement time two Kinect frames (40 ms: where a movement's ends fall is a convention,
    # and rests' in-and-out movements are left out here); for speed and distance 3 %, the
    # spread of the peak speed over Savitzky-Golay windows of 0.1-0.3 s (1 %) plus rounding.
    k = K.measure(recorded_motion).table()
    assert k["onset_movements"] > 150
    assert k["onset_duration_s"] == pytest.approx(0.74, abs=0.04)
    assert k["onset_peak_speed_m_s"] == pytest.approx(0.54, rel=0.03)
    assert k["onset_distance_m"] == pytest.approx(0.28, rel=0.03)
    whole = K.torque_measures(recorded_motion.t, recorded_motion.shoulder_torque)
    assert whole.median == pytest.approx(8.7, abs=0.05)
    assert whole.max == pytest.approx(10.9, abs=0.05)
    assert whole.rate_median == pytest.approx(3.7, abs=0.05)
    # A person's reaching: straight, one peak, the arm nearly straight and still at rest.
    assert k["onset_path_ratio"] < 1.1
    assert k["onset_submovements"] == 1
    assert k["rest_elbow_flexion_deg"] < 30
    assert k["rest_segment_speed_m_s"] < 0.06
