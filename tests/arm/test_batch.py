"""`arm.ArmBatch`: the compiled batch physics against Pinocchio, hand-derived statics, errors.

The references are computed here from Pinocchio itself (ABA, RNEA, frame kinematics, the inverse
mass matrix) or, for the joint stops, from `Arm.step`, whose impulses are Pinocchio's inverse
mass matrix through `arm._kernels`; `ArmBatch` computes the same quantities another way
(composite-rigid-body mass matrix, world-frame Newton-Euler, LDLᵀ).
"""

import pickle

import numpy as np
import pinocchio as pin
import pytest

from arm import JOINTS, Anthropometry, Arm, ArmBatch

G = 9.81
HALF_PI = np.pi / 2
RTOL = 1e-10  # agreement asked of the batch: relative to the size of each quantity


@pytest.fixture(scope="module")
def arms():
    rng = np.random.default_rng(0)
    return [
        Arm(),
        Arm(Anthropometry.sample(rng, "female"), damping=0.2),
        Arm(Anthropometry.from_de_leva("male", 71.1, 0.275, 0.26, 0.21, 57.2, hand_extra_mass=0.3)),
        Arm(Anthropometry.from_de_leva("male", 71.1, 0.275, 0.26, 0.21, 57.2, hand_mass=False)),
    ]


def close(actual, expected, rtol=RTOL):
    """|actual - expected| <= rtol (1 + |expected|), element-wise over the whole array."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    scale = 1.0 + np.abs(expected).max(initial=0.0)
    np.testing.assert_allclose(actual, expected, rtol=0, atol=rtol * scale)


def random_states(rng, arms, count, singular=False):
    """Joint angles within the limits (or at ±90° abduction, the Euler singularity, and up to
    1e-6 rad from it), velocities up to a few rad/s, torques up to the MVTs."""
    for _ in range(count):
        q = np.array([rng.uniform(a.lower, a.upper) for a in arms])
        if singular:
            q[:, 1] = rng.choice([-1.0, 1.0], len(arms)) * HALF_PI + rng.choice(
                [0.0, 1e-9, -1e-6, 1e-6], len(arms)
            )
            q[:, 1] = np.clip(q[:, 1], arms[0].lower[1], arms[0].upper[1])
        v = rng.normal(0.0, 2.0, (len(arms), 4))
        tau = rng.uniform(-1.0, 1.0, (len(arms), 4)) * np.array([a.mvt for a in arms])
        yield q, v, tau


def pinocchio_muscle_torque(arm, data, q, v, tau):
    """The shoulder's moment about its centre, world axes, at the ABA acceleration of `tau`
    (no damping): RNEA's spatial force through joint 1, rotated to the world."""
    a = pin.aba(arm.model, data, q, v, tau)
    pin.rnea(arm.model, data, q, v, a)
    pin.forwardKinematics(arm.model, data, q)
    return data.oMi[1].rotation @ data.f[1].angular


def pinocchio_observation(arm, q, v):
    """Elbow, wrist, fingertip positions and the segments' centre-of-mass and angular velocities
    from Pinocchio's frames (world axes)."""
    model = arm.model.copy()
    ids = []
    for joint in (3, 4):
        placement = pin.SE3(np.eye(3), model.inertias[joint].lever)
        ids.append(model.addFrame(pin.Frame(f"com{joint}", joint, 0, placement, pin.OP_FRAME)))
    data = model.createData()
    pin.forwardKinematics(model, data, q, v)
    pin.updateFramePlacements(model, data)
    positions = [data.oMf[model.getFrameId(n)].translation for n in ("elbow", "wrist", "fingertip")]
    velocities = [pin.getFrameVelocity(model, data, f, pin.LOCAL_WORLD_ALIGNED) for f in ids]
    return np.concatenate(
        positions + [w.linear for w in velocities] + [w.angular for w in velocities]
    )


def advance(batch, q, v, tau, dt, substeps):
    q, v = q.copy(), v.copy()
    torque, observation = np.empty((len(q), 3)), np.empty((len(q), 21))
    batch.advance(q, v, tau, dt, substeps, torque, observation)
    return q, v, torque, observation


def test_free_step_is_pinocchio_aba_with_semi_implicit_euler(arms):
    # A step short enough that no stop is reached: v' = v + dt ABA(q, v, tau - d v),
    # q' = pin.integrate(q, dt v').
    batch = ArmBatch(arms)
    rng = np.random.default_rng(1)
    dt = 1e-4
    checked = 0
    for singular in (False, True):
        for q, v, tau in random_states(rng, arms, 40, singular):
            q_new, v_new, _, _ = advance(batch, q, v, tau, dt, 1)
            for i, arm in enumerate(arms):
                a = pin.aba(arm.model, arm.data, q[i], v[i], tau[i] - arm.damping * v[i])
                v_ref = v[i] + dt * a
                q_ref = pin.integrate(arm.model, q[i], dt * v_ref)
                if np.any(q_ref <= arm.lower) or np.any(q_ref >= arm.upper):
                    continue  # a stop: tested below
                close(v_new[i], v_ref)
                close(q_new[i], q_ref)
                checked += 1
    assert checked > 250


def substeps_match_arm_step(arms, states) -> int:
    """Four 12.5 ms sub-steps of the batch equal four :meth:`Arm.step` calls per arm; returns
    how many of the runs ended at a stop."""
    batch = ArmBatch(arms)
    stops = 0
    for q, v, tau in states:
        q_new, v_new, _, _ = advance(batch, q, v, tau, 0.0125, 4)
        for i, arm in enumerate(arms):
            qi, vi = q[i], v[i]
            for _ in range(4):
                qi, vi = arm.step(qi, vi, tau[i], 0.0125)
            close(q_new[i], qi)
            close(v_new[i], vi)
            stops += np.any((qi == arm.lower) | (qi == arm.upper))
    return stops


def test_substeps_with_joint_stops_match_arm_step(arms):
    # Under torques up to the MVT most of these runs hit a stop.
    rng = np.random.default_rng(2)
    stops = sum(
        substeps_match_arm_step(arms, random_states(rng, arms, 40, singular))
        for singular in (False, True)
    )
    assert stops > 100


def test_a_stop_impulse_solves_the_inelastic_contact_problem(arms):
    # Independently of Arm.step: v' = v_free + Minv λ with Pinocchio's inverse mass matrix,
    # λ_j = 0 for joints that end inside their limits, v'_j landing on the stop otherwise,
    # and impulses only pushing back into the range. Away from the Euler singularity
    # (|abduction| <= 1 rad), where projected Gauss-Seidel (Arm.step's and the batch's)
    # converges within its 200 sweeps; near it two coupled stops can use them all and end short
    # of the solution, which test_substeps_with_joint_stops_match_arm_step covers.
    batch = ArmBatch(arms)
    rng = np.random.default_rng(3)
    dt = 0.0125
    hits = 0
    for q, v, tau in random_states(rng, arms, 80):
        q[:, 1] = rng.uniform(-1.0, 1.0, len(arms))
        v = 10.0 * v  # fast: most steps reach a stop
        q_new, v_new, _, _ = advance(batch, q, v, tau, dt, 1)
        for i, arm in enumerate(arms):
            a = pin.aba(arm.model, arm.data, q[i], v[i], tau[i] - arm.damping * v[i])
            v_free = v[i] + dt * a
            minv = pin.computeMinverse(arm.model, arm.data, q[i])
            minv = np.triu(minv) + np.triu(minv, 1).T
            lam = np.linalg.solve(minv, v_new[i] - v_free)
            # On a stop: q + dt (limit - q) / dt may miss the limit by an ulp.
            at_lower = q_new[i] - arm.lower <= 1e-12
            at_upper = arm.upper - q_new[i] <= 1e-12
            if not (at_lower | at_upper).any():
                continue
            hits += 1
            scale = 1e-9 * (1.0 + np.abs(lam).max())
            free = ~(at_lower | at_upper)
            assert np.all(np.abs(lam[free]) <= scale)
            assert np.all(lam[at_lower] >= -scale) and np.all(lam[at_upper] <= scale)
            close(v_new[i][at_lower], ((arm.lower - q[i]) / dt)[at_lower])
            close(v_new[i][at_upper], ((arm.upper - q[i]) / dt)[at_upper])
            assert np.all(q_new[i] >= arm.lower) and np.all(q_new[i] <= arm.upper)
    assert hits > 80


def test_muscle_torque_is_rnea_at_the_aba_acceleration_of_the_torques(arms):
    batch = ArmBatch(arms)
    data = [arm.model.createData() for arm in arms]
    rng = np.random.default_rng(4)
    for singular in (False, True):
        for q, v, tau in random_states(rng, arms, 40, singular):
            q_new, v_new, torque, _ = advance(batch, q, v, tau, 0.0125, 3)
            for i, arm in enumerate(arms):
                # At the end of the step, with the torques held over it.
                expected = pinocchio_muscle_torque(arm, data[i], q_new[i], v_new[i], tau[i])
                close(torque[i], expected)


def test_observation_matches_pinocchio_frames(arms):
    batch = ArmBatch(arms)
    rng = np.random.default_rng(5)
    for q, v, tau in random_states(rng, arms, 15):
        q_new, v_new, _, observation = advance(batch, q, v, tau, 0.0125, 2)
        for i, arm in enumerate(arms):
            close(observation[i], pinocchio_observation(arm, q_new[i], v_new[i]), 1e-13)
            # Arm.observe: the same computation of positions and angular velocities.
            close(observation[i], arm.observe(q_new[i], v_new[i]), 1e-14)


def test_holding_the_arm_straight_forward_against_gravity(arms):
    # Statics by hand: the arm straight forward (+x) held by the shoulder torque about -y that
    # balances gravity, -g Σ m x. With that joint torque the arm stays put and the muscle
    # torque is that moment.
    batch = ArmBatch(arms)
    q = np.tile([HALF_PI, 0.0, 0.0, 0.0], (len(arms), 1))
    tau = np.zeros((len(arms), 4))
    expected = np.zeros((len(arms), 3))
    for i, arm in enumerate(arms):
        p = arm.anthropometry
        length = p.upper_arm.length
        moment = p.upper_arm.mass * p.upper_arm.com
        for mass, lever in (
            (p.lower_arm.mass, p.lower_arm.com),
            (p.hand.mass, p.lower_arm.length + p.hand.com),
            (p.hand_extra_mass, p.lower_arm.length + p.hand.com),
        ):
            moment += mass * (length + lever)
        expected[i, 1] = -G * moment
        # Shoulder flexion (joint 0) turns about world -y in this pose: its torque is G·moment.
        tau[i, 0] = G * moment
        lever = p.lower_arm.mass * p.lower_arm.com + (p.hand.mass + p.hand_extra_mass) * (
            p.lower_arm.length + p.hand.com
        )
        tau[i, 3] = G * lever  # the elbow holds the forearm straight (flexion about -y)
    q_new, v_new, torque, observation = advance(batch, q, np.zeros((len(arms), 4)), tau, 0.01, 5)
    np.testing.assert_allclose(torque, expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(v_new, 0.0, atol=1e-9)
    np.testing.assert_allclose(q_new, q, atol=1e-11)
    for i, arm in enumerate(arms):
        total = arm.anthropometry.arm_length
        np.testing.assert_allclose(observation[i, 6:9], [total, 0.0, 0.0], atol=1e-9)


def test_rows_are_independent_and_reuse_is_exact(arms):
    # Arm i of a batch gives bit for bit what it gives alone, and a call that reuses the state
    # kept from the last call (the next step starts where the last ended) gives bit for bit
    # what a fresh batch computes.
    rng = np.random.default_rng(6)
    q, v, tau = next(random_states(rng, arms, 1))
    batch = ArmBatch(arms)
    first = advance(batch, q, v, tau, 0.0125, 4)
    for i, arm in enumerate(arms):
        alone = advance(ArmBatch([arm]), q[i : i + 1], v[i : i + 1], tau[i : i + 1], 0.0125, 4)
        for x, y in zip(first, alone, strict=True):
            np.testing.assert_array_equal(x[i], y[0])
    q1, v1 = first[0].copy(), first[1].copy()
    tau2 = -tau
    batch.advance(first[0], first[1], tau2, 0.0125, 4, first[2], first[3])  # reuses
    fresh = advance(ArmBatch(arms), q1, v1, tau2, 0.0125, 4)
    for x, y in zip(first, fresh, strict=True):
        np.testing.assert_array_equal(x, y)


def test_replacing_an_arm_takes_its_parameters(arms):
    batch = ArmBatch([arms[0]] * 3)
    assert len(batch) == 3 and batch.arms == (arms[0],) * 3
    rng = np.random.default_rng(7)
    q, v, tau = next(random_states(rng, arms[:3], 1))
    advance(batch, q, v, tau, 0.0125, 2)
    batch[1] = arms[1]
    assert batch[1] is arms[1]
    np.testing.assert_array_equal(batch.damping[1], arms[1].damping)
    np.testing.assert_array_equal(batch.lower, [a.lower for a in (arms[0], arms[1], arms[0])])
    result = advance(batch, q, v, tau, 0.0125, 2)
    fresh = advance(ArmBatch([arms[0], arms[1], arms[0]]), q, v, tau, 0.0125, 2)
    for x, y in zip(result, fresh, strict=True):
        np.testing.assert_array_equal(x, y)
    with pytest.raises(ValueError, match="read-only"):
        batch.lower[0, 0] = 0.0


def test_a_pickled_batch_continues_bit_for_bit(arms):
    # A pickle holds the arms only: the copy builds its table anew, without the state kept
    # from the last call, and computes the same numbers as the original, which reuses it.
    rng = np.random.default_rng(8)
    q, v, tau = next(random_states(rng, arms, 1))
    batch = ArmBatch([arms[0]] * len(arms))
    batch[2] = arms[2]
    q1, v1, _, _ = advance(batch, q, v, tau, 0.0125, 4)
    copy = pickle.loads(pickle.dumps(batch))
    assert [a.anthropometry for a in copy.arms] == [a.anthropometry for a in batch.arms]
    for x, y in zip(
        advance(copy, q1, v1, -tau, 0.0125, 4), advance(batch, q1, v1, -tau, 0.0125, 4), strict=True
    ):
        np.testing.assert_array_equal(x, y)


def test_step_returns_new_arrays(arms):
    batch = ArmBatch(arms[:2])
    q = np.array([[0.3, 0.4, 0.1, 1.0], [0.0, 0.2, 0.0, 0.5]])
    v = np.zeros((2, 4))
    q_new, v_new, torque, observation = batch.step(q.tolist(), v, np.zeros((2, 4)), 0.01, 2)
    assert q_new is not q and q[0, 0] == 0.3
    expected = advance(batch, q, v, np.zeros((2, 4)), 0.01, 2)
    for x, y in zip((q_new, v_new, torque, observation), expected, strict=True):
        np.testing.assert_array_equal(x, y)


def test_invalid_input_raises_and_changes_nothing(arms):
    batch = ArmBatch(arms[:2])
    q = np.array([[0.3, 0.4, 0.1, 1.0], [0.0, 0.2, 0.0, 3.0]])  # elbow beyond 150°
    v, tau = np.zeros((2, 4)), np.zeros((2, 4))
    torque, observation = np.zeros((2, 3)), np.zeros((2, 21))
    before = q.copy()
    with pytest.raises(ValueError, match=rf"q\[1, 3\] = 3.0 rad \({JOINTS[3]}\) lies outside"):
        batch.advance(q, v, tau, 0.01, 1, torque, observation)
    np.testing.assert_array_equal(q, before)
    assert not torque.any() and not observation.any()
    q[1, 3] = 1.0
    with pytest.raises(ValueError, match="must have shape"):
        batch.advance(q, v, tau, 0.01, 1, torque, np.zeros((2, 20)))
    with pytest.raises(ValueError, match="must have shape"):
        batch.advance(q[:1], v[:1], tau[:1], 0.01, 1, torque[:1], observation[:1])
    with pytest.raises(ValueError, match="dt must be a positive"):
        batch.advance(q, v, tau, 0.0, 1, torque, observation)
    with pytest.raises(ValueError, match="dt must be a positive"):
        batch.advance(q, v, tau, np.inf, 1, torque, observation)
    with pytest.raises(ValueError, match="substeps must be an integer >= 1"):
        batch.advance(q, v, tau, 0.01, 0, torque, observation)
    with pytest.raises(ValueError, match="finite"):
        batch.advance(q, v, np.full((2, 4), np.nan), 0.01, 1, torque, observation)
    with pytest.raises(ValueError, match="q must have shape"):
        batch.step(q[0], v, tau, 0.01)
    with pytest.raises(ValueError, match="substeps must be an integer"):
        batch.step(q, v, tau, 0.01, 1.5)
    with pytest.raises(ValueError, match="at least one"):
        ArmBatch([])
    with pytest.raises(ValueError, match=r"arm\.Arm"):
        ArmBatch([arms[0], "arm"])
    with pytest.raises(ValueError, match="index must be an integer"):
        batch[2] = arms[0]


def test_anatomical_stops_match_arm_step():
    arms = [Arm(joint_limits="anatomical"), Arm(Anthropometry.thesis("female"))]
    np.testing.assert_array_equal(ArmBatch(arms).upper[0], arms[0].upper)
    rng = np.random.default_rng(6)
    assert substeps_match_arm_step(arms, random_states(rng, arms, 40)) > 10
