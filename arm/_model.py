"""The arm: example-robot-data's human model reduced to the right shoulder and elbow."""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from arm import _kernels
from arm._anthropometry import Anthropometry

#: The joints kept from the human model, in the order of ``q``: shoulder flexion (Z),
#: abduction (X), humeral rotation (Y), elbow flexion (Z).
JOINTS = ("right_shoulder_Z", "right_shoulder_X", "right_shoulder_Y", "right_elbow_Z")

#: Default passive viscous damping of every joint, N·m·s/rad. Small: at 3 rad/s it is
#: 0.15 N·m, under 0.3 % of a shoulder MVT, yet it bleeds off the energy that joint-space
#: oscillations near the Euler-angle singularity would otherwise keep.
DEFAULT_DAMPING = 0.05

#: Default reflected inertia added to each joint, kg·m² (Pinocchio's ``model.armature``). The
#: human model's shoulder is a Z-X-Y Euler chain: at 90° abduction the first and third axes
#: align and the mass matrix becomes singular. This regularises it; it is 0.03 % of the arm's
#: inertia about the shoulder and 0.2 % of its inertia about the humerus.
DEFAULT_ARMATURE = 1e-5

#: Joint limits within a person's range of motion, rad, in the order of :data:`JOINTS`:
#: shoulder flexion -60° (extension) to 180°, abduction -60° to 80°, humeral rotation -90° to
#: 90°, elbow 0° to 150°. The human model's own limits (flexion ±180°, abduction -60° to 180°,
#: rotation -90° to 180°) admit a second set of angles for most orientations of the upper arm,
#: ``(Z + 180°, 180° - X, Y + 180°)``: an arm can hang down with all three shoulder joints
#: against their stops. Abduction at most 80° excludes that alias (and keeps 10° from the
#: singularity at 90°); the flexion and rotation ranges are the usual clinical ones
#: (AAOS: flexion 180°, extension 60°, internal 70° and external rotation 90°).
ANATOMICAL_LIMITS = (
    np.radians([-60.0, -60.0, -90.0, 0.0]),
    np.radians([180.0, 80.0, 90.0, 150.0]),
)
#: Names an :class:`Arm` accepts for ``joint_limits`` (besides explicit ``(lower, upper)``).
JOINT_LIMITS = ("model", "anatomical")

_LIMIT_ITERATIONS = 200
_LIMIT_TOLERANCE = 1e-13


class ArmPositions(NamedTuple):
    """Joint and end positions in the world frame, m, each of shape (3,)."""

    shoulder: np.ndarray
    elbow: np.ndarray
    wrist: np.ndarray
    fingertip: np.ndarray


class SegmentState(NamedTuple):
    """Positions and velocities of the arm's segments in the world frame (see :meth:`Arm.segments`).

    Attributes
    ----------
    elbow, wrist, fingertip : ndarray, shape (3,)
        Positions relative to the shoulder centre (the world origin), m.
    upper_arm_velocity, lower_arm_velocity : ndarray, shape (3,)
        Linear velocities of the centres of mass of the upper arm and of the lower arm
        (forearm, hand and any held object as one rigid body), m/s.
    upper_arm_angular_velocity, lower_arm_angular_velocity : ndarray, shape (3,)
        Angular velocities, rad/s.
    """

    elbow: np.ndarray
    wrist: np.ndarray
    fingertip: np.ndarray
    upper_arm_velocity: np.ndarray
    lower_arm_velocity: np.ndarray
    upper_arm_angular_velocity: np.ndarray
    lower_arm_angular_velocity: np.ndarray


def fingertip_distances(
    anthropometry: Anthropometry, elbow_flexion: float = float(ANATOMICAL_LIMITS[1][3])
) -> tuple[float, float]:
    """Nearest and furthest the fingertip comes to the shoulder joint, m.

    The fingertip lies on the forearm's axis, so its distance depends on the elbow alone:
    the furthest with the elbow straight (the arm's length), the nearest with the elbow
    flexed to `elbow_flexion` (rad; default the anatomical stop, 150°), by the law of cosines
    over the upper arm and the forearm with the hand.

    Examples
    --------
    >>> near, far = fingertip_distances(Anthropometry.thesis("male"))
    >>> round(near, 4), round(far, 4)
    (0.2915, 0.795)
    """
    upper = anthropometry.upper_arm.length
    lower = anthropometry.lower_arm.length + anthropometry.hand.length
    near = math.sqrt(upper**2 + lower**2 - 2.0 * upper * lower * math.cos(math.pi - elbow_flexion))
    return near, upper + lower


@functools.lru_cache(maxsize=1)
def _human_model() -> pin.Model:
    """example-robot-data's human, loaded once per process (parsing it takes ~0.5 s)."""
    import example_robot_data

    return example_robot_data.load("human").model


def _segment_inertia(mass: float, com: float, inertia) -> pin.Inertia:
    """A segment hanging along -y of its joint frame (x anterior, y up, z lateral; ISB axes).

    ``inertia`` is (sagittal, transverse, longitudinal): about x, z and y respectively.
    """
    sagittal, transverse, longitudinal = inertia
    return pin.Inertia(
        mass, np.array([0.0, -com, 0.0]), np.diag([sagittal, longitudinal, transverse])
    )


def world_joint_moment(model: pin.Model, data: pin.Data, q, v, a, joint_id: int) -> np.ndarray:
    """The moment transmitted through a joint, about its centre, in world axes (RNEA).

    Runs ``pinocchio.rnea`` for ``(q, v, a)`` and returns the angular part of the spatial force
    that the parent exerts on the subtree of `joint_id` (``data.f``), rotated from the joint's
    frame to the world's. Any model; :meth:`Arm.shoulder_torque` is its fast path for the arm.

    Returns
    -------
    ndarray, shape (3,)
        N·m.
    """
    pin.rnea(model, data, q, v, a)
    pin.forwardKinematics(model, data, q)  # RNEA fills liMi, not oMi
    return data.oMi[joint_id].rotation @ data.f[joint_id].angular


def _as_vector(value, name: str, size: int = 4) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {array.shape}")
    return array


class Arm:
    """A rigid-body model of one person's right arm: 3 shoulder rotations and elbow flexion.

    Built from example-robot-data's human model (``example_robot_data.load("human")``,
    ``robots/human_description/robots/human.urdf``): the joints ``right_shoulder_Z`` (flexion,
    positive forward), ``right_shoulder_X`` (abduction, positive away from the body),
    ``right_shoulder_Y`` (humeral rotation, positive inward) and ``right_elbow_Z`` (flexion,
    0 = straight) are kept, all others are locked in the anatomical pose (the wrist is rigid).
    With ``q = 0`` the arm hangs straight down, palm facing the body. Segment lengths, masses,
    centres of mass and inertias are replaced by those of `anthropometry`.

    World frame (DESIGN.md): origin at the shoulder joint centre, x forward, y to the
    person's left, z up, gravity 9.81 m/s² along -z. The shoulder centre is fixed.

    Parameters
    ----------
    anthropometry : Anthropometry, optional
        Default :meth:`Anthropometry.thesis` (the thesis's average man).
    damping : float or array_like of 4, default 0.05
        Passive viscous joint damping, N·m·s/rad, applied in :meth:`step`.
    armature : float, default 1e-5
        Reflected inertia per joint, kg·m², regularising the Euler-angle singularity at 90°
        abduction (see ``DEFAULT_ARMATURE``). It enters ABA and RNEA alike.
    joint_limits : {"model", "anatomical"} or (lower, upper), default "model"
        The human model's joint limits, :data:`ANATOMICAL_LIMITS` (a person's range of
        motion, without the Euler angles' aliases), or two arrays of 4 angles, rad, each lower
        below its upper. Limits are stops (:meth:`step`).

    Attributes
    ----------
    model : pinocchio.Model
        The reduced model, ``nq = nv = 4`` (shoulder Z, X, Y, elbow Z). Its joint limits are
        the human model's; ``model.effortLimit`` holds the MVTs.
    data : pinocchio.Data
        Work space of the methods below (one per arm: an arm is not thread-safe).
    anthropometry : Anthropometry
    lower, upper : ndarray, shape (4,)
        Joint limits, rad; the human model's: shoulder flexion [-180°, 180°], abduction
        [-60°, 180°], rotation [-90°, 180°], elbow [0°, 150°].
    damping : ndarray, shape (4,)
    mvt : ndarray, shape (4,)
        Torque caps, N·m: shoulder MVT for the three shoulder joints, elbow MVT.
    shoulder_mvt : float
        ``T_max`` of :meth:`target_load`, N·m.

    Examples
    --------
    >>> import numpy as np
    >>> arm = Arm(Anthropometry.thesis())
    >>> arm.model.nq, arm.model.nv
    (4, 4)
    >>> forward = np.array([np.pi / 2, 0.0, 0.0, 0.0])  # arm straight out in front
    >>> print(arm.positions(forward).fingertip.round(4) + 0.0)
    [0.795 0.    0.   ]
    >>> torque = arm.shoulder_torque(forward)  # holding it there: about the -y axis
    >>> round(float(torque[1]), 3)
    -12.139
    """

    def __init__(
        self,
        anthropometry: Anthropometry | None = None,
        *,
        damping=DEFAULT_DAMPING,
        armature: float = DEFAULT_ARMATURE,
        joint_limits="model",
    ) -> None:
        if anthropometry is None:
            anthropometry = Anthropometry.thesis()
        if not isinstance(anthropometry, Anthropometry):
            raise ValueError(
                f"anthropometry must be an arm.Anthropometry, got {type(anthropometry).__name__}"
            )
        damping = np.broadcast_to(np.asarray(damping, dtype=float), (4,)).copy()
        if not (np.all(np.isfinite(damping)) and np.all(damping >= 0.0)):
            raise ValueError(f"damping must be finite and >= 0 N·m·s/rad, got {damping}")
        if not (math.isfinite(armature) and armature >= 0.0):
            raise ValueError(f"armature must be finite and >= 0 kg·m², got {armature!r}")
        self.anthropometry = anthropometry
        self.damping = damping
        self.armature = float(armature)
        self.model = self._build(anthropometry, self.armature)
        self.data = self.model.createData()
        lower, upper = _joint_limits(joint_limits, self.model)
        self.model.lowerPositionLimit[:] = lower
        self.model.upperPositionLimit[:] = upper
        self.lower = self.model.lowerPositionLimit.copy()
        self.upper = self.model.upperPositionLimit.copy()
        self.mvt = anthropometry.mvt
        self.shoulder_mvt = anthropometry.shoulder_mvt
        self._prepare_kernels()
        # Live references into Data (Pinocchio updates them in place): reading them costs a
        # fraction of a microsecond, where indexing data.f[1] anew costs more.
        self._shoulder_force = self.data.f[1]
        self._shoulder_placement = self.data.liMi[1]  # parent is the world
        self._zeros = np.zeros(4)
        self._tau_buffer = np.empty(4)

    def __reduce__(self):
        # Rebuild rather than copy: the live references into Data (above) would otherwise
        # point into a detached copy after unpickling.
        limits = (self.lower.copy(), self.upper.copy())
        return (rebuild_arm, (self.anthropometry, self.damping.copy(), self.armature, limits))

    # ------------------------------------------------------------------ construction

    @staticmethod
    def _build(anthropometry: Anthropometry, armature: float) -> pin.Model:
        human = _human_model()
        ids = [human.getJointId(name) for name in JOINTS]
        if any(i >= human.njoints for i in ids):
            missing = [n for n, i in zip(JOINTS, ids, strict=True) if i >= human.njoints]
            raise RuntimeError(f"the human model lacks the joints {missing}")
        locked = [i for i in range(1, human.njoints) if i not in ids]
        # Lock everything else in the anatomical pose; example-robot-data's loader has already
        # oriented the free flyer so that the model's world is z up, x forward, y left.
        model = pin.buildReducedModel(human, locked, pin.neutral(human))
        if tuple(model.names[1:]) != JOINTS:
            raise RuntimeError(f"unexpected reduced joints {list(model.names[1:])}")
        upper, lower, hand = anthropometry.upper_arm, anthropometry.lower_arm, anthropometry.hand
        # Move the world origin to the shoulder centre, keeping the loader's orientation.
        shoulder = model.jointPlacements[1]
        model.jointPlacements[1] = pin.SE3(shoulder.rotation, np.zeros(3))
        model.jointPlacements[4] = pin.SE3(np.eye(3), np.array([0.0, -upper.length, 0.0]))
        # The virtual links between the three shoulder rotations carry no mass (as in the URDF).
        model.inertias[1] = pin.Inertia.Zero()
        model.inertias[2] = pin.Inertia.Zero()
        model.inertias[3] = _segment_inertia(upper.mass, upper.com, upper.inertia)
        # Forearm and hand are one rigid body (the wrist is locked straight); a held object is a
        # point mass at the hand's centre of mass.
        forearm = _segment_inertia(lower.mass, lower.com, lower.inertia)
        hand_body = _segment_inertia(hand.mass, lower.length + hand.com, hand.inertia)
        body = forearm + hand_body
        if anthropometry.hand_extra_mass > 0.0:
            body = body + pin.Inertia(
                anthropometry.hand_extra_mass,
                np.array([0.0, -(lower.length + hand.com), 0.0]),
                np.zeros((3, 3)),
            )
        model.inertias[4] = body
        model.armature[:] = armature
        model.effortLimit[:] = anthropometry.mvt
        model.gravity = pin.Motion(np.array([0.0, 0.0, -9.81]), np.zeros(3))
        for name, parent, offset in (
            ("shoulder", 1, 0.0),
            ("elbow", 4, 0.0),
            ("wrist", 4, lower.length),
            ("fingertip", 4, lower.length + hand.length),
        ):
            placement = pin.SE3(np.eye(3), np.array([0.0, -offset, 0.0]))
            frame = pin.Frame(
                name, parent, model.getFrameId(JOINTS[parent - 1]), placement, pin.OP_FRAME
            )
            model.addFrame(frame, False)
        return model

    def _prepare_kernels(self) -> None:
        model = self.model
        self._rotations = np.array([model.jointPlacements[i].rotation for i in range(1, 5)])
        self._translations = np.array([model.jointPlacements[i].translation for i in range(1, 5)])
        axes = []
        for i in range(1, 5):
            # The motion subspace of a revolute joint is its axis in the joint frame.
            subspace = model.joints[i].shortname()
            if subspace == "JointModelRevoluteUnaligned":
                axes.append(np.asarray(model.joints[i].extract().axis, dtype=float))
            else:
                axes.append(np.eye(3)["XYZ".index(subspace[-1])])
        self._axes = np.array(axes)
        a = self.anthropometry
        lower_com = self.model.inertias[4].lever
        self._points = np.array(
            [
                [0.0, -a.lower_arm.length, 0.0],
                [0.0, -(a.lower_arm.length + a.hand.length), 0.0],
                lower_com,
            ]
        )
        self._upper_com = self.model.inertias[3].lever.copy()
        self._positions_out = np.empty((3, 3))

    # ------------------------------------------------------------------ kinematics

    def positions(self, q) -> ArmPositions:
        """Shoulder, elbow, wrist and fingertip positions in the world frame.

        Parameters
        ----------
        q : array_like, shape (4,)
            Joint angles, rad.

        Returns
        -------
        ArmPositions
            Named tuple ``(shoulder, elbow, wrist, fingertip)`` of 3-vectors, m.
        """
        q = _as_vector(q, "q")
        out = np.empty((3, 3))
        _kernels.positions(q, self._rotations, self._translations, self._axes, self._points, out)
        return ArmPositions(np.zeros(3), out[0], out[1], out[2])

    def observe(self, q, v, out: np.ndarray | None = None) -> np.ndarray:
        """The arm part of the thesis's observation, as one flat array (fast path).

        Parameters
        ----------
        q, v : ndarray, shape (4,)
            Joint angles (rad) and velocities (rad/s), float64 arrays (not checked, for speed).
        out : ndarray, shape (21,), optional
            Written in place and returned.

        Returns
        -------
        ndarray, shape (21,)
            ``[0:9]`` elbow, wrist and fingertip positions relative to the shoulder, m;
            ``[9:12]`` upper-arm and ``[12:15]`` lower-arm centre-of-mass velocities, m/s;
            ``[15:18]`` upper-arm and ``[18:21]`` lower-arm angular velocities, rad/s; all in
            world axes. :meth:`segments` returns the same with names (the cost of both:
            ``benchmarks/bench_arm.py``).
        """
        if out is None:
            out = np.empty(_kernels.OBSERVATION_SIZE)
        _kernels.observe(
            q,
            v,
            self._rotations,
            self._translations,
            self._axes,
            self._points,
            self._upper_com,
            out,
        )
        return out

    def segments(self, q, v) -> SegmentState:
        """Positions, linear and angular velocities of the segments (the thesis's observation).

        Parameters
        ----------
        q : array_like, shape (4,)
            rad.
        v : array_like, shape (4,)
            rad/s.

        Returns
        -------
        SegmentState
        """
        q = _as_vector(q, "q")
        v = _as_vector(v, "v")
        o = self.observe(q, v)
        return SegmentState(o[0:3], o[3:6], o[6:9], o[9:12], o[12:15], o[15:18], o[18:21])

    def joint_axes(self, q) -> np.ndarray:
        """World directions of the four joint axes, shape (4, 3).

        The shoulder torque's projections on rows 0 to 2 are the shoulder joint torques. Rows 0
        and 2 are parallel at ±90° abduction (the Euler chain's singularity); elsewhere rows
        0-2 span the three rotations.
        """
        q = _as_vector(q, "q")
        pin.forwardKinematics(self.model, self.data, q)
        return np.array(
            [self.data.oMi[i].rotation @ self._axes[i - 1] for i in range(1, 5)], dtype=float
        )

    # ------------------------------------------------------------------ dynamics

    def shoulder_torque(self, q, v=None, a=None) -> np.ndarray:
        """Torque the shoulder exerts on the upper arm, N·m, in world axes.

        The angular part, about the shoulder centre, of the wrench that RNEA transmits through
        the first shoulder joint for the motion ``(q, v, a)`` under gravity: everything the
        shoulder provides (muscles and passive structures) to produce that motion. Its
        projections on the three shoulder joint axes (:meth:`joint_axes`) are the shoulder
        joint torques of ``pinocchio.rnea`` (less the armature's ``armature * a``, 1e-5 N·m
        per rad/s² by default); its norm is the ``||T||`` of the Borg estimate.

        Parameters
        ----------
        q : array_like, shape (4,)
            rad.
        v, a : array_like, shape (4,), optional
            Joint velocities (rad/s) and accelerations (rad/s²); default zero (statics).

        Returns
        -------
        ndarray, shape (3,)
        """
        q = _as_vector(q, "q")
        v = self._zeros if v is None else _as_vector(v, "v")
        a = self._zeros if a is None else _as_vector(a, "a")
        pin.rnea(self.model, self.data, q, v, a)
        return self._shoulder_placement.act(self._shoulder_force).angular

    def acceleration(self, q, v, tau) -> np.ndarray:
        """Joint accelerations (ABA) under `tau`, gravity and the passive damping, rad/s².

        ``pinocchio.aba(model, data, q, v, tau - damping * v)``; joint stops are not included
        (they act as impulses in :meth:`step`).
        """
        q = _as_vector(q, "q")
        v = _as_vector(v, "v")
        tau = _as_vector(tau, "tau")
        return pin.aba(self.model, self.data, q, v, tau - self.damping * v).copy()

    def _dynamics(self, q, v, tau, dt):
        """Checked inputs and the ABA acceleration of a step (shared by the step methods)."""
        if isinstance(dt, bool) or not (
            isinstance(dt, (int, float, np.floating)) and 0.0 < dt < math.inf
        ):
            raise ValueError(f"dt must be a positive finite time step in s, got {dt!r}")
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        tau = np.asarray(tau, dtype=float)
        if q.shape != (4,) or v.shape != (4,) or tau.shape != (4,):
            raise ValueError(
                f"q, v and tau must each have shape (4,), got {q.shape}, {v.shape}, {tau.shape}"
            )
        effective = self._tau_buffer
        outside = _kernels.prepare_step(q, v, tau, self.damping, self.lower, self.upper, effective)
        if outside >= 0:
            raise ValueError(
                f"q[{outside}] = {q[outside]!r} rad ({JOINTS[outside]}) lies outside its joint "
                f"limits [{self.lower[outside]!r}, {self.upper[outside]!r}]"
            )
        return q, v, pin.aba(self.model, self.data, q, v, effective)

    def _advance(self, q, v, a, dt):
        """Semi-implicit Euler with joint stops: v' = v + dt a, q' = q ⊕ dt v'."""
        q_new = np.empty(4)
        v_new = np.empty(4)
        if not _kernels.semi_implicit_euler(q, v, a, dt, self.lower, self.upper, q_new, v_new):
            # Velocities that land exactly on a stop at the end of the step, reached by
            # inelastic impulses through the inverse mass matrix at q.
            minv = pin.computeMinverse(self.model, self.data, q)
            _kernels.joint_stop(
                minv,
                q,
                v_new,
                dt,
                self.lower,
                self.upper,
                _LIMIT_ITERATIONS,
                _LIMIT_TOLERANCE,
                q_new,
            )
        return q_new, v_new

    def step(self, q, v, tau, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Advance the arm by one time step under joint torques.

        Semi-implicit (symplectic) Euler on the ABA acceleration ``a`` under `tau`, gravity
        and the passive damping: ``v' = v + dt a``, ``q' = pin.integrate(q, dt v')`` (for
        these four revolute joints that is ``q + dt v'``, computed in compiled code).

        Joint limits are perfectly inelastic stops: if ``q'`` would leave the limits, the
        velocities are replaced by those that end the step exactly on the stop, through
        impulses ``Minv(q) λ`` that only push outwards-moving joints back (a box-constrained
        LCP, solved by projected Gauss-Seidel to 1e-13 rad/s). The impulse of a single stop
        opposes the joint's motion and so removes kinetic energy; with the stops the scheme
        stays stable at any torque and step, and ``q'`` is always within the limits. Without
        contact the scheme is symplectic: energy errors are O(dt) and do not drift.

        Parameters
        ----------
        q : array_like, shape (4,)
            Joint angles, rad, within the limits.
        v : array_like, shape (4,)
            Joint velocities, rad/s.
        tau : array_like, shape (4,)
            Joint torques, N·m, held over the step (not capped here; cap them at
            :attr:`mvt` if they come from a policy).
        dt : float
            Step, s.

        Returns
        -------
        q_new, v_new : ndarray, shape (4,)

        Raises
        ------
        ValueError
            For wrong shapes, a non-positive or non-finite `dt`, or `q` outside the limits.
        """
        q, v, a = self._dynamics(q, v, tau, dt)
        return self._advance(q, v, a, dt)

    def step_with_torque(self, q, v, tau, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`step` and the shoulder torque of that step, in one call (fast path).

        The shoulder torque is :meth:`shoulder_torque` at the step's start ``(q, v)`` with the
        step's ABA acceleration: the torque that produces the smooth motion of the step, whose
        projections on the shoulder joint axes are ``tau[:3] - damping[:3] * v[:3]`` (less the
        armature term, see :meth:`shoulder_torque`). The
        reaction of a joint stop (an impulse) is not included: bone and ligament carry it,
        not muscle.

        Returns
        -------
        q_new, v_new : ndarray, shape (4,)
        shoulder_torque : ndarray, shape (3,)
            N·m, world axes.
        """
        q, v, a = self._dynamics(q, v, tau, dt)
        pin.rnea(self.model, self.data, q, v, a)
        torque = self._shoulder_placement.act(self._shoulder_force).angular
        q_new, v_new = self._advance(q, v, a, dt)
        return q_new, v_new, torque

    def energy(self, q, v) -> float:
        """Kinetic plus gravitational potential energy, J (armature included).

        The potential is zero with all centres of mass at the shoulder height.
        """
        q = _as_vector(q, "q")
        v = _as_vector(v, "v")
        mass_matrix = pin.crba(self.model, self.data, q)
        mass_matrix = np.triu(mass_matrix) + np.triu(mass_matrix, 1).T
        return float(
            0.5 * v @ mass_matrix @ v + pin.computePotentialEnergy(self.model, self.data, q)
        )

    # ------------------------------------------------------------------ load

    def target_load(self, torque, *, with_overload: bool = False):
        """The six-direction target load of the thesis (REFERENCES.md §4), %MVC.

        Each world axis of the shoulder torque is split into its positive and negative
        direction, ``TL = 100 [T1+, T1-, T2+, T2-, T3+, T3-] / T_max`` with ``T_max`` the
        shoulder MVT and the unused direction of each axis 0, then clipped at 100 %MVC.

        Parameters
        ----------
        torque : array_like, shape (3,) or (n, 3)
            Shoulder torque in world axes, N·m (from :meth:`shoulder_torque`).
        with_overload : bool, default False
            Also return how far each entry exceeded 100 %MVC before clipping (0 where it did
            not), so that callers can report or penalise the clipping.

        Returns
        -------
        load : ndarray, shape (6,) or (n, 6)
        overload : ndarray, same shape, only if `with_overload`

        Examples
        --------
        >>> arm = Arm()
        >>> arm.target_load([arm.shoulder_mvt, -0.5 * arm.shoulder_mvt, 0.0])
        array([100.,   0.,   0.,  50.,   0.,   0.])
        """
        torque = np.asarray(torque, dtype=float)
        if torque.shape == (3,):
            load = np.empty(6)
            overload = np.empty(6)
            if _kernels.target_load(torque, 100.0 / self.shoulder_mvt, load, overload) < 0:
                raise ValueError(f"torque must be finite, got {torque}")
            return (load, overload) if with_overload else load
        if torque.ndim != 2 or torque.shape[1] != 3:
            raise ValueError(f"torque must have shape (3,) or (n, 3), got {torque.shape}")
        if not np.all(np.isfinite(torque)):
            raise ValueError("torque must be finite")
        scaled = torque * (100.0 / self.shoulder_mvt)
        raw = np.empty((len(torque), 6))
        raw[:, 0::2] = np.maximum(scaled, 0.0)
        raw[:, 1::2] = np.maximum(-scaled, 0.0)
        load = np.minimum(raw, 100.0)
        if with_overload:
            return load, raw - load
        return load

    def __repr__(self) -> str:
        a = self.anthropometry
        return (
            f"Arm({a.sex}, {a.body_mass:.1f} kg, upper arm {a.upper_arm.length:.4f} m, "
            f"lower arm {a.lower_arm.length:.4f} m, hand {a.hand.length:.4f} m, "
            f"shoulder MVT {a.shoulder_mvt:.1f} N·m)"
        )


def rebuild_arm(
    anthropometry: Anthropometry, damping: np.ndarray, armature: float, limits=None
) -> Arm:
    """An :class:`Arm` built anew from the arguments of ``Arm.__reduce__``.

    How an arm is pickled, and how :mod:`rl.snapshot` saves one as data: rebuilt rather than
    copied, so that the live references into its Pinocchio data stay valid.

    Parameters
    ----------
    anthropometry : Anthropometry
    damping : ndarray, shape (4,)
        Passive joint damping, N·m·s/rad.
    armature : float
    limits : (ndarray, ndarray), optional
        Lower and upper joint limits, rad; default the model's.
    """
    return Arm(
        anthropometry,
        damping=damping,
        armature=armature,
        joint_limits="model" if limits is None else limits,
    )


def _joint_limits(value, model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    """``(lower, upper)`` of an :class:`Arm`'s ``joint_limits`` (`model`'s own for "model")."""
    named = {
        "model": (model.lowerPositionLimit, model.upperPositionLimit),
        "anatomical": ANATOMICAL_LIMITS,
    }
    try:
        if isinstance(value, str):
            lower, upper = named[value]
        else:
            lower, upper = value
        lower, upper = (np.array(v, dtype=float).reshape(-1) for v in (lower, upper))
    except (KeyError, TypeError, ValueError):
        raise ValueError(
            f"joint_limits must be one of {', '.join(JOINT_LIMITS)} or (lower, upper), "
            f"got {value!r}"
        ) from None
    if lower.shape != (4,) or upper.shape != (4,):
        raise ValueError("joint_limits (lower, upper) must hold 4 angles each, rad")
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper)) and np.all(lower < upper)):
        raise ValueError(
            f"joint_limits need finite lower < upper per joint, got {lower} and {upper}"
        )
    return lower, upper
