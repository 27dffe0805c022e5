"""The arm model: frames, hand-derived statics, dynamics consistency, limits, target load."""

import numpy as np
import pinocchio as pin
import pytest

from arm import ANATOMICAL_LIMITS, JOINTS, Anthropometry, Arm, world_joint_moment

G = 9.81
HALF_PI = np.pi / 2


@pytest.fixture(scope="module")
def person():
    # An extra 0.3 kg in the hand, so that the held-object path is exercised too.
    return Anthropometry.from_de_leva("male", 71.1, 0.275, 0.26, 0.21, 57.2, hand_extra_mass=0.3)


@pytest.fixture(scope="module")
def arm(person):
    return Arm(person)


def point_masses(p):
    """(mass, distance from the proximal joint) of each body, by hand from the anthropometry."""
    upper = [(p.upper_arm.mass, p.upper_arm.com)]
    lower = [
        (p.lower_arm.mass, p.lower_arm.com),
        (p.hand.mass, p.lower_arm.length + p.hand.com),
        (p.hand_extra_mass, p.lower_arm.length + p.hand.com),
    ]
    return upper, lower


def test_reduced_model_keeps_the_four_joints_with_the_urdf_limits(arm):
    assert arm.model.nq == arm.model.nv == 4
    assert tuple(arm.model.names[1:]) == JOINTS
    # Limits as written in human.urdf for right_shoulder_Z/X/Y and right_elbow_Z.
    np.testing.assert_array_equal(arm.lower, [-3.14159, -1.0472, -1.5708, 0.0])
    np.testing.assert_array_equal(arm.upper, [3.14159, 3.14159, 3.14159, 2.617991667])
    np.testing.assert_array_equal(arm.model.effortLimit, [57.2, 57.2, 57.2, 62.2])


def test_world_frame_and_joint_signs(arm, person):
    total = person.arm_length
    hanging = arm.positions(np.zeros(4))
    np.testing.assert_allclose(hanging.shoulder, 0.0)
    np.testing.assert_allclose(hanging.elbow, [0, 0, -person.upper_arm.length], atol=1e-15)
    np.testing.assert_allclose(
        hanging.wrist, [0, 0, -person.upper_arm.length - person.lower_arm.length], atol=1e-15
    )
    np.testing.assert_allclose(hanging.fingertip, [0, 0, -total], atol=1e-15)
    # Flexion raises the arm forward (+x), abduction to the right side (-y, y is left).
    np.testing.assert_allclose(
        arm.positions([HALF_PI, 0, 0, 0]).fingertip, [total, 0, 0], atol=1e-15
    )
    np.testing.assert_allclose(
        arm.positions([0, HALF_PI, 0, 0]).fingertip, [0, -total, 0], atol=1e-15
    )
    # Elbow flexion swings the forearm forward; positive humeral rotation turns it inward (+y).
    bent = arm.positions([0, 0, 0, HALF_PI])
    np.testing.assert_allclose(
        bent.wrist, [person.lower_arm.length, 0, -person.upper_arm.length], atol=1e-15
    )
    turned = arm.positions([0, 0, HALF_PI, HALF_PI])
    np.testing.assert_allclose(
        turned.wrist, [0, person.lower_arm.length, -person.upper_arm.length], atol=1e-15
    )


def test_positions_and_segment_velocities_match_pinocchio_frames(arm):
    model = arm.model.copy()
    ids = {}
    for name, joint in (("upper_com", 3), ("lower_com", 4)):
        placement = pin.SE3(np.eye(3), model.inertias[joint].lever)
        ids[name] = model.addFrame(pin.Frame(name, joint, 0, placement, pin.OP_FRAME), False)
    data = model.createData()
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(arm.lower, arm.upper)
        v = rng.normal(size=4)
        pin.forwardKinematics(model, data, q, v)
        pin.updateFramePlacements(model, data)
        state = arm.segments(q, v)
        positions = arm.positions(q)
        for name in ("elbow", "wrist", "fingertip"):
            expected = data.oMf[model.getFrameId(name)].translation
            np.testing.assert_allclose(getattr(state, name), expected, atol=1e-14)
            np.testing.assert_allclose(getattr(positions, name), expected, atol=1e-14)
        for name, linear, angular in (
            ("upper_com", state.upper_arm_velocity, state.upper_arm_angular_velocity),
            ("lower_com", state.lower_arm_velocity, state.lower_arm_angular_velocity),
        ):
            velocity = pin.getFrameVelocity(model, data, ids[name], pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(linear, velocity.linear, atol=1e-13)
            np.testing.assert_allclose(angular, velocity.angular, atol=1e-13)


def test_shoulder_axes_span_the_rotations_except_at_the_euler_singularity(arm):
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.uniform(arm.lower, arm.upper)
        axes = arm.joint_axes(q)
        np.testing.assert_allclose(np.linalg.norm(axes, axis=1), 1.0, rtol=1e-14)
        # Z-X-Y chain: the volume spanned by the three shoulder axes is |cos(abduction)|.
        assert abs(np.linalg.det(axes[:3])) == pytest.approx(abs(np.cos(q[1])), abs=1e-13)
    assert abs(np.linalg.det(arm.joint_axes([0.3, HALF_PI, 0.2, 1.0])[:3])) < 1e-15


def static_torque_y(masses, distances):
    """The shoulder's holding torque about +y for masses on the +x axis: -g Σ m x."""
    return -G * sum(m * x for m, x in zip(masses, distances, strict=True))


def test_statics_arm_straight_forward(arm, person):
    upper, lower = point_masses(person)
    L = person.upper_arm.length
    masses = [m for m, _ in upper + lower]
    levers = [d for _, d in upper] + [L + d for _, d in lower]
    expected = np.array([0.0, static_torque_y(masses, levers), 0.0])
    np.testing.assert_allclose(arm.shoulder_torque([HALF_PI, 0, 0, 0]), expected, rtol=0, atol=1e-9)


def test_statics_arm_straight_sideways(arm, person):
    upper, lower = point_masses(person)
    L = person.upper_arm.length
    # Masses at y = -d (the right side): torque g Σ m (y, -x, 0) = (-g Σ m d, 0, 0).
    moment = sum(m * d for m, d in upper) + sum(m * (L + d) for m, d in lower)
    expected = np.array([-G * moment, 0.0, 0.0])
    np.testing.assert_allclose(arm.shoulder_torque([0, HALF_PI, 0, 0]), expected, rtol=0, atol=1e-9)


def test_statics_hanging_and_elbow_at_right_angle(arm, person):
    np.testing.assert_allclose(arm.shoulder_torque(np.zeros(4)), 0.0, atol=1e-12)
    # Upper arm hanging, forearm horizontal forward: only the lower arm has a lever.
    _, lower = point_masses(person)
    expected = [0.0, static_torque_y([m for m, _ in lower], [d for _, d in lower]), 0.0]
    np.testing.assert_allclose(arm.shoulder_torque([0, 0, 0, HALF_PI]), expected, atol=1e-9)
    # Upper arm forward, forearm pointing up: the lower arm's lever is the upper-arm length.
    upper, lower = point_masses(person)
    L = person.upper_arm.length
    masses = [m for m, _ in upper + lower]
    levers = [d for _, d in upper] + [L] * len(lower)
    expected = [0.0, static_torque_y(masses, levers), 0.0]
    np.testing.assert_allclose(arm.shoulder_torque([HALF_PI, 0, 0, HALF_PI]), expected, atol=1e-9)


def test_shoulder_torque_projects_onto_the_joint_torques(arm):
    rng = np.random.default_rng(2)
    for _ in range(30):
        q = rng.uniform(arm.lower, arm.upper)
        v, a = rng.normal(size=4), rng.normal(size=4) * 5
        torque = arm.shoulder_torque(q, v, a)
        tau = pin.rnea(arm.model, arm.data, q, v, a)
        # RNEA's joint torques also drive the (tiny) armature, which the wrench does not carry.
        joint = tau - arm.model.armature * a
        np.testing.assert_allclose(arm.joint_axes(q)[:3] @ torque, joint[:3], atol=1e-10)
        np.testing.assert_allclose(torque, world_joint_moment(arm.model, arm.data, q, v, a, 1))


def test_aba_inverts_rnea(arm):
    rng = np.random.default_rng(3)
    for _ in range(30):
        q = rng.uniform(arm.lower, arm.upper)
        v, a = rng.normal(size=4), rng.normal(size=4) * 5
        tau = pin.rnea(arm.model, arm.data, q, v, a)
        np.testing.assert_allclose(pin.aba(arm.model, arm.data, q, v, tau), a, atol=1e-9)
        # arm.acceleration adds the passive damping to the applied torque.
        np.testing.assert_allclose(arm.acceleration(q, v, tau + arm.damping * v), a, atol=1e-9)


def test_step_is_semi_implicit_euler_with_pin_integrate(arm):
    q = np.array([0.7, 0.3, 0.2, 1.1])
    v = np.array([0.3, -0.2, 0.1, 0.4])
    tau = np.array([5.0, -3.0, 1.0, 2.0])
    dt = 0.01
    a = pin.aba(arm.model, arm.data, q, v, tau - arm.damping * v)
    v_expected = v + dt * a
    q_expected = pin.integrate(arm.model, q, dt * v_expected)
    q_new, v_new = arm.step(q, v, tau, dt)
    np.testing.assert_allclose(v_new, v_expected, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(q_new, q_expected, rtol=1e-15, atol=1e-15)
    q2, v2, torque = arm.step_with_torque(q, v, tau, dt)
    np.testing.assert_array_equal(q2, q_new)
    np.testing.assert_array_equal(v2, v_new)
    np.testing.assert_allclose(torque, arm.shoulder_torque(q, v, a), atol=1e-12)
    # Its shoulder-axis projections are the applied torques net of damping.
    net = tau - arm.damping * v - arm.model.armature * a
    np.testing.assert_allclose(arm.joint_axes(q)[:3] @ torque, net[:3], atol=1e-10)


def test_unactuated_undamped_swing_conserves_energy_to_first_order(person):
    free = Arm(person, damping=0.0)
    q0 = np.array([0.3, 0.2, 0.3, 1.4])
    v0 = np.array([1.0, 0.5, 0.5, 1.0])

    def worst_energy_error(dt, duration=0.25):
        q, v = q0.copy(), v0.copy()
        energy0 = free.energy(q, v)
        worst = 0.0
        for _ in range(round(duration / dt)):
            q, v = free.step(q, v, np.zeros(4), dt)
            assert np.all(q > free.lower + 0.1) and np.all(q < free.upper - 0.1)  # no stop hit
            worst = max(worst, abs(free.energy(q, v) - energy0))
        return worst

    coarse, fine = worst_energy_error(1e-3), worst_energy_error(5e-4)
    # Symplectic Euler: O(dt) energy error, halving with the step.
    assert fine < 0.02
    assert 1.8 < coarse / fine < 2.2


@pytest.mark.parametrize("joint_limits", ["model", "anatomical"])
def test_limits_hold_under_maximal_torques(person, joint_limits):
    arm = Arm(person, joint_limits=joint_limits)
    rng = np.random.default_rng(4)
    q, v = np.array([0.5, 0.2, 0.1, 0.5]), np.zeros(4)
    touched = np.zeros(4, bool)
    for i in range(1500):
        if i % 25 == 0:
            tau = arm.mvt * rng.choice([-1.0, 1.0], 4)
        q, v = arm.step(q, v, tau, 0.01)
        assert np.all(np.isfinite(v))
        assert np.all(q >= arm.lower) and np.all(q <= arm.upper)
        touched |= (q == arm.lower) | (q == arm.upper)
    assert touched.all()  # every joint met a stop, so the stops were exercised


def test_a_stop_is_inelastic_and_never_adds_energy(arm):
    # The elbow straightening at 5 rad/s into its stop at 0 rad.
    q = np.array([0.0, 0.0, 0.0, 0.02])
    v = np.array([0.0, 0.0, 0.0, -5.0])
    free = Arm(arm.anthropometry, damping=0.0)
    energy = free.energy(q, v)
    q_new, v_new = free.step(q, v, np.zeros(4), 0.01)
    assert q_new[3] == 0.0
    assert v_new[3] == pytest.approx(-2.0, abs=1e-9)  # lands on the stop: 0.02 rad in 0.01 s
    assert free.energy(q_new, v_new) < energy
    q_next, v_next = free.step(q_new, v_new, np.zeros(4), 0.01)
    assert q_next[3] == 0.0 and v_next[3] >= -1e-12


def test_target_load_splits_each_axis_by_sign(arm):
    T = arm.shoulder_mvt
    np.testing.assert_array_equal(arm.target_load([T, 0, 0]), [100, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(arm.target_load([-T, 0, 0]), [0, 100, 0, 0, 0, 0])
    load = arm.target_load([0.25 * T, -0.5 * T, 0.75 * T])
    np.testing.assert_allclose(load, [25, 0, 0, 50, 75, 0], rtol=1e-15)
    load, overload = arm.target_load([0.0, 0.0, -1.5 * T], with_overload=True)
    np.testing.assert_allclose(load, [0, 0, 0, 0, 0, 100])
    np.testing.assert_allclose(overload, [0, 0, 0, 0, 0, 50], rtol=1e-14)
    torques = np.random.default_rng(0).normal(scale=T, size=(50, 3))
    batch, batch_over = arm.target_load(torques, with_overload=True)
    single = np.array([arm.target_load(t) for t in torques])
    np.testing.assert_array_equal(batch, single)
    assert np.all(batch[:, 0::2] * batch[:, 1::2] == 0)  # one direction per axis
    raw = batch + batch_over
    np.testing.assert_allclose(raw[:, 0::2] - raw[:, 1::2], torques / T * 100, rtol=1e-12)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda arm: arm.step(np.zeros(3), np.zeros(4), np.zeros(4), 0.01), "shape"),
        (lambda arm: arm.step(np.zeros(4), np.zeros(4), np.zeros(4), 0.0), "dt"),
        (lambda arm: arm.step(np.zeros(4), np.zeros(4), np.zeros(4), float("nan")), "dt"),
        (lambda arm: arm.step(np.zeros(4), np.zeros(4), np.zeros(4), True), "dt"),
        (lambda arm: arm.step([0, 0, 0, -0.1], np.zeros(4), np.zeros(4), 0.01), r"q\[3\]"),
        (lambda arm: arm.shoulder_torque(np.zeros(5)), "q must have shape"),
        (lambda arm: arm.target_load([1.0, 2.0]), "torque"),
        (lambda arm: arm.target_load([np.nan, 0.0, 0.0]), "finite"),
        (lambda arm: Arm("tall"), "Anthropometry"),
        (lambda arm: Arm(damping=-1.0), "damping"),
        (lambda arm: Arm(joint_limits="loose"), "joint_limits"),
        (lambda arm: Arm(joint_limits=(np.zeros(3), np.ones(3))), "4 angles"),
        (lambda arm: Arm(joint_limits=(np.ones(4), np.zeros(4))), "lower < upper"),
    ],
)
def test_invalid_input_raises(arm, call, message):
    with pytest.raises(ValueError, match=message):
        call(arm)


def test_double_pendulum_against_the_two_link_equations():
    """example-robot-data's double_pendulum_simple: an independent check of the wrapper."""
    import example_robot_data

    model = example_robot_data.load("double_pendulum_simple").model
    data = model.createData()
    # From its URDF: two links rotating about x; link 1 has its COM 0.05 m up, link 2 is
    # attached 0.1 m up (and 0.0125 m along x) with its COM 0.1 m further up.
    m1, c1, I1 = 0.2, 0.05, model.inertias[1].inertia[0, 0]
    m2, l1, c2, I2 = 0.3, 0.1, 0.1, model.inertias[2].inertia[0, 0]
    offset = 0.0125
    rng = np.random.default_rng(6)
    for _ in range(20):
        q, v, a = rng.uniform(-3, 3, 2), rng.normal(size=2), rng.normal(size=2)
        s1, s12, cq2 = np.sin(q[0]), np.sin(q[0] + q[1]), np.cos(q[1])
        # Lagrange, angles from the upward vertical (V = g Σ m h):
        M11 = I1 + m1 * c1**2 + I2 + m2 * (l1**2 + c2**2 + 2 * l1 * c2 * cq2)
        M12 = I2 + m2 * (c2**2 + l1 * c2 * cq2)
        h = m2 * l1 * c2 * np.sin(q[1])
        gravity = -G * (m1 * c1 * s1 + m2 * (l1 * s1 + c2 * s12))
        tau1 = M11 * a[0] + M12 * a[1] - h * (2 * v[0] * v[1] + v[1] ** 2) + gravity
        moment = world_joint_moment(model, data, q, v, a, 1)
        assert moment[0] == pytest.approx(tau1, abs=1e-12)
        # At rest, the base also carries the moment of link 2's weight about y (its x offset).
        static = world_joint_moment(model, data, q, np.zeros(2), np.zeros(2), 1)
        assert static == pytest.approx([gravity * 1.0, -G * m2 * offset, 0.0], abs=1e-12)


def test_two_link_arm_leaves_the_hand_mass_out():
    full = Anthropometry.from_de_leva("male", 71.1, 0.275, 0.26, 0.21, 57.2)
    two_link = Anthropometry.from_de_leva("male", 71.1, 0.275, 0.26, 0.21, 57.2, hand_mass=False)
    assert two_link.hand.mass == 0.0 and two_link.hand.length == 0.21
    arm = Arm(two_link)
    # Straight forward (shoulder flexed 90°): the hand's lever no longer counts.
    lever = full.upper_arm.mass * full.upper_arm.com + full.lower_arm.mass * (
        0.275 + full.lower_arm.com
    )
    expected = np.array([0.0, -G * lever, 0.0])
    np.testing.assert_allclose(arm.shoulder_torque([HALF_PI, 0, 0, 0]), expected, atol=1e-9)


def test_massless_segment_needs_zero_inertia():
    from arm import Segment

    Segment(length=0.2, mass=0.0, com=0.07, inertia=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="massless"):
        Segment(length=0.2, mass=0.0, com=0.07, inertia=(1e-3, 1e-3, 1e-3))
    with pytest.raises(ValueError, match=r"Segment\.mass"):
        Segment(length=0.2, mass=-1.0, com=0.07, inertia=(1e-3, 1e-3, 1e-3))


def test_a_pickled_arm_computes_what_the_original_does(arm):
    import pickle

    copy = pickle.loads(pickle.dumps(arm))
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(arm.lower, arm.upper)
        v, a, tau = rng.normal(size=(3, 4))
        np.testing.assert_array_equal(copy.shoulder_torque(q, v, a), arm.shoulder_torque(q, v, a))
        for x, y in zip(copy.step(q, v, tau, 0.01), arm.step(q, v, tau, 0.01), strict=True):
            np.testing.assert_array_equal(x, y)


def test_the_model_limits_admit_a_second_set_of_shoulder_angles_the_anatomical_do_not(arm):
    # (Z + 180°, 180° - X, Y + 180°) turns the upper arm the same way: the same elbow, wrist
    # and fingertip. The human model's limits hold both sets; the anatomical ones only the first.
    q = np.array([0.3, 0.4, -0.3, 0.5])
    alias = np.array([q[0] - np.pi, np.pi - q[1], q[2] + np.pi, q[3]])
    for a, b in zip(arm.positions(q), arm.positions(alias), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-12)
    anatomical = Arm(joint_limits="anatomical")
    for limits, inside in (((arm.lower, arm.upper), True), (ANATOMICAL_LIMITS, False)):
        lower, upper = limits
        assert np.all((lower <= q) & (q <= upper))
        assert bool(np.all((lower <= alias) & (alias <= upper))) is inside
    np.testing.assert_array_equal(anatomical.lower, ANATOMICAL_LIMITS[0])
    np.testing.assert_array_equal(anatomical.model.upperPositionLimit, ANATOMICAL_LIMITS[1])


def test_anatomical_stops_survive_pickling():
    import pickle

    arm = pickle.loads(pickle.dumps(Arm(joint_limits="anatomical")))
    np.testing.assert_array_equal(arm.lower, np.radians([-60.0, -60.0, -90.0, 0.0]))
    np.testing.assert_array_equal(arm.upper, np.radians([180.0, 80.0, 90.0, 150.0]))


def test_the_human_model_is_parsed_once_per_process():
    # Parsing example-robot-data's URDF takes ~0.3 s; every episode's reset builds an Arm, so
    # a parse per Arm made training four times slower.
    from arm import _model

    assert _model._human_model() is _model._human_model()
