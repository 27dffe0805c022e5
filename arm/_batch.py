"""Many arms stepped together: :class:`ArmBatch`, the compiled physics of the RL environment.

:meth:`Arm.step` costs a few microseconds per call, most of it in the Python and Pinocchio call
overhead around a few hundred floating-point operations. An environment that steps 64 arms four
times per control period pays that 256 times. :class:`ArmBatch` copies each arm's parameters
out of its Pinocchio model once (joint placements and axes, body inertias, armature, damping,
limits) into one row of a table (a NumPy structured array of :data:`arm._kernels.ROW`) and
advances all arms in one call of the compiled :func:`arm._kernels.advance`, whose module
docstring tells how it computes Pinocchio's dynamics another way.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from arm import _kernels, _model
from arm._kernels import NJ, OBSERVATION_SIZE, OK

_REVOLUTE = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}


def _joint_axis(joint) -> np.ndarray:
    name = joint.shortname()
    if name in _REVOLUTE:
        return np.eye(3)[_REVOLUTE[name]]
    if name == "JointModelRevoluteUnaligned":
        return np.asarray(joint.extract().axis, dtype=float)
    raise ValueError(f"ArmBatch needs revolute joints, got {name}")


class ArmBatch:
    """N arms (:class:`Arm`, each its own anthropometry) stepped together in compiled code.

    Holds every arm's parameters, taken once from its Pinocchio model (joint placements and
    axes, body masses, centres of mass and inertias, armature, gravity, the wrist and fingertip
    frames) and from the arm (damping, joint limits), in one table, a NumPy structured array
    with a row of named fields per arm. :meth:`advance` then runs :meth:`Arm.step` ``substeps``
    times, the muscle shoulder torque and :meth:`Arm.observe` for all N arms in one call. It
    agrees with the Pinocchio path to rounding: 1e-12 relative or better on random states, stop
    impacts and the Euler singularity included (``tests/arm/test_batch.py`` asks 1e-10). A
    sub-step away from the stops (kinematics, mass matrix, bias, factorisation, Euler) costs
    about a sixth of one ``pinocchio.aba`` call from Python; four sub-steps with torque and
    observation, on the states of an arm thrashing against its stops, take 6 to 10 times less
    than the same work through :class:`Arm` (``benchmarks/bench_arm.py``).

    The results of an arm do not depend on the other rows: arm i of a batch gives bit for bit
    what ``ArmBatch([arm_i])`` gives, so a single environment and a batch agree exactly. A
    pickled batch holds its arms only and builds its table anew, with the same results.

    Parameters
    ----------
    arms : iterable of Arm
        At least one. The same arm may appear several times.

    Attributes
    ----------
    arms : tuple of Arm
        The arms, in row order; replace one with ``batch[i] = arm``.
    lower, upper : ndarray, shape (N, 4)
        Joint limits of every arm, rad (read-only views).
    damping : ndarray, shape (N, 4)
        Passive joint damping, N·m·s/rad (read-only view).

    Examples
    --------
    Two people's arms raised forward, let go for 50 ms (four 12.5 ms sub-steps):

    >>> import numpy as np
    >>> from arm import Anthropometry, Arm, ArmBatch
    >>> female = Anthropometry.from_de_leva("female", 60.0, 0.28, 0.24, 0.18, 40.0)
    >>> batch = ArmBatch([Arm(), Arm(female)])
    >>> q = np.array([[np.pi / 2, 0.0, 0.0, 0.0]] * 2)
    >>> v, tau = np.zeros((2, 4)), np.zeros((2, 4))
    >>> torque, observation = np.empty((2, 3)), np.empty((2, 21))
    >>> batch.advance(q, v, tau, 0.0125, 4, torque, observation)
    >>> print(q[:, [0, 3]].round(3))  # shoulder and elbow flexion, rad: the arm falls
    [[1.505 0.078]
     [1.503 0.083]]
    >>> print(observation[:, 8].round(3))  # fingertip height, m
    [-0.013 -0.013]
    """

    def __init__(self, arms: Iterable[_model.Arm]) -> None:
        arms = list(arms)
        if not arms:
            raise ValueError("arms must hold at least one arm.Arm")
        n = len(arms)
        self._table = np.empty(n, dtype=_kernels.ROW)  # one row per arm
        self._arms: list[_model.Arm] = [None] * n  # type: ignore[list-item]
        self._iterations = int(_model._LIMIT_ITERATIONS)
        self._tolerance = float(_model._LIMIT_TOLERANCE)
        read: dict[int, np.ndarray] = {}  # an arm given several times is read once
        for i, arm in enumerate(arms):
            self._check_arm(arm)
            if id(arm) not in read:
                read[id(arm)] = self._row(arm)
            self._put(i, arm, read[id(arm)])

    # The table is what the arms give (its last_ fields only spare a recomputation of the same
    # numbers), so a pickle or an rl.snapshot holds the arms alone, plain data, and builds the
    # table anew: neither reads a structured array, nor physics parameters, from a file.
    def __getstate__(self) -> dict:
        return {"arms": list(self._arms)}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["arms"])

    # ------------------------------------------------------------------ rows
    def __len__(self) -> int:
        return len(self._arms)

    def __getitem__(self, i: int) -> _model.Arm:
        return self._arms[i]

    def __setitem__(self, i: int, arm: _model.Arm) -> None:
        """Put `arm` in row `i` (its parameters are copied; later changes to it are not seen)."""
        self._check_arm(arm)
        n = len(self._arms)
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not -n <= i < n:
            raise ValueError(f"index must be an integer in [-{n}, {n}), got {i!r}")
        self._put(int(i) % n, arm, self._row(arm))

    @staticmethod
    def _check_arm(arm) -> None:
        if not isinstance(arm, _model.Arm):
            raise ValueError(f"arms must be arm.Arm instances, got {type(arm).__name__}")

    def _put(self, i: int, arm: _model.Arm, row: np.ndarray) -> None:
        self._table[i] = row  # its last_ fields NaN: nothing to reuse
        self._arms[i] = arm

    @staticmethod
    def _row(arm: _model.Arm) -> np.ndarray:
        """The row of `arm` in the table (a 0-d array of :data:`arm._kernels.ROW`)."""
        model = arm.model
        if model.nq != NJ or model.nv != NJ or list(model.parents) != [0, 0, 1, 2, 3]:
            raise ValueError("ArmBatch needs the 4-joint serial chain of arm.Arm")
        joints = range(1, NJ + 1)
        points = []
        for name in ("wrist", "fingertip"):
            frame = model.frames[model.getFrameId(name)]
            if frame.parentJoint != NJ:
                raise ValueError(f"the {name} frame must hang on the last joint")
            points.append(frame.placement.translation)
        for j in joints:
            inertia = model.inertias[j]
            if inertia.mass == 0.0 and np.any(inertia.inertia != 0.0):
                # The kernel skips massless bodies (the virtual shoulder links).
                raise ValueError(f"body {j} has rotational inertia but no mass")
        rotations = [model.jointPlacements[j].rotation for j in joints]
        axes = [_joint_axis(model.joints[j]) for j in joints]
        aligned = []
        for axis in axes:
            nonzero = np.flatnonzero(axis)
            exact = len(nonzero) == 1 and abs(axis[nonzero[0]]) == 1.0
            aligned.append(int(nonzero[0]) if exact else -1)
        row = np.zeros((), dtype=_kernels.ROW)
        row["rotation"] = rotations
        row["translation"] = [model.jointPlacements[j].translation for j in joints]
        row["axis"] = axes
        row["plain"] = [np.array_equal(r, np.eye(3)) for r in rotations]
        row["aligned"] = aligned
        row["mass"] = [model.inertias[j].mass for j in joints]
        row["com"] = [model.inertias[j].lever for j in joints]
        row["inertia"] = [model.inertias[j].inertia for j in joints]
        row["armature"] = model.armature
        row["damping"] = arm.damping
        row["lower"] = arm.lower
        row["upper"] = arm.upper
        row["gravity"] = model.gravity.linear
        row["wrist"], row["fingertip"] = points
        for name in _kernels.LAST:
            row[name] = np.nan
        return row

    @property
    def arms(self) -> tuple[_model.Arm, ...]:
        """The arms, in row order."""
        return tuple(self._arms)

    @staticmethod
    def _view(array: np.ndarray) -> np.ndarray:
        view = array.view()
        view.flags.writeable = False
        return view

    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits, rad, shape (N, 4) (read-only view)."""
        return self._view(self._table["lower"])

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits, rad, shape (N, 4) (read-only view)."""
        return self._view(self._table["upper"])

    @property
    def damping(self) -> np.ndarray:
        """Passive joint damping, N·m·s/rad, shape (N, 4) (read-only view)."""
        return self._view(self._table["damping"])

    # ------------------------------------------------------------------ dynamics
    def advance(
        self,
        q: np.ndarray,
        v: np.ndarray,
        tau: np.ndarray,
        dt: float,
        substeps: int,
        torque: np.ndarray,
        observation: np.ndarray,
    ) -> None:
        """Step every arm `substeps` times under `tau`, in place, then its torque and
        observation (the fast path of :class:`rl.PointingEnv`).

        Per arm: ``substeps`` calls of :meth:`Arm.step` with time step `dt`, then
        :meth:`Arm.shoulder_torque` at the final ``(q, v)`` and the acceleration that `tau`
        alone produces there (``pinocchio.aba(model, data, q, v, tau)``: no passive damping,
        no joint stops, so the muscles' torque), and :meth:`Arm.observe` at the final
        ``(q, v)``.

        Parameters
        ----------
        q, v : ndarray, shape (N, 4), float64, C-contiguous
            Joint angles (rad, within the limits) and velocities (rad/s); advanced in place.
        tau : ndarray, shape (N, 4), float64
            Joint torques held over the step, N·m.
        dt : float
            Sub-step, s (> 0).
        substeps : int
            Number of sub-steps (>= 1).
        torque : ndarray, shape (N, 3), float64
            Written: the shoulder's muscle torque in world axes, N·m.
        observation : ndarray, shape (N, 21), float64
            Written: :meth:`Arm.observe` of every arm.

        Raises
        ------
        ValueError
            For wrong shapes, a bad `dt` or `substeps`, non-finite `v` or `tau`, or `q` outside
            the limits; nothing is changed then. Arrays of another dtype or layout are not
            checked and may compile another specialisation of the kernel.
        """
        status = _kernels.advance(
            self._table,
            q,
            v,
            tau,
            dt,
            substeps,
            self._iterations,
            self._tolerance,
            torque,
            observation,
        )
        if status != OK:
            raise ValueError(self._error(status, q, v, tau, dt, substeps, torque, observation))

    def step(
        self, q, v, tau, dt: float, substeps: int = 1
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`advance` on copies: returns ``(q_new, v_new, torque, observation)``.

        Parameters
        ----------
        q, v, tau : array_like, shape (N, 4)
            rad, rad/s, N·m.
        dt : float
            Sub-step, s.
        substeps : int, default 1

        Returns
        -------
        q_new, v_new : ndarray, shape (N, 4)
        torque : ndarray, shape (N, 3)
            N·m, world axes.
        observation : ndarray, shape (N, 21)
        """
        n = len(self._arms)
        arrays = []
        for name, value in (("q", q), ("v", v), ("tau", tau)):
            array = np.array(value, dtype=float, order="C")
            if array.shape != (n, NJ):
                raise ValueError(f"{name} must have shape ({n}, {NJ}), got {array.shape}")
            arrays.append(array)
        q, v, tau = arrays
        if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating)):
            raise ValueError(f"dt must be a positive finite time step in s, got {dt!r}")
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)):
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        torque = np.empty((n, 3))
        observation = np.empty((n, OBSERVATION_SIZE))
        self.advance(q, v, tau, float(dt), int(substeps), torque, observation)
        return q, v, torque, observation

    def _error(self, status, q, v, tau, dt, substeps, torque, observation) -> str:
        n = len(self._arms)
        if status == _kernels.BAD_SHAPE:
            shapes = ", ".join(
                f"{name} {np.shape(x)}"
                for name, x in (("q", q), ("v", v), ("tau", tau), ("torque", torque))
            )
            return (
                f"q, v, tau must have shape ({n}, 4), torque ({n}, 3) and observation "
                f"({n}, {OBSERVATION_SIZE}); got {shapes}, observation {np.shape(observation)}"
            )
        if status == _kernels.BAD_STEP:
            if not (isinstance(dt, (int, float, np.floating)) and 0.0 < dt < math.inf):
                return f"dt must be a positive finite time step in s, got {dt!r}"
            return f"substeps must be an integer >= 1, got {substeps!r}"
        if status == _kernels.BAD_VALUE:
            return "v and tau must be finite (no NaN or inf)"
        i, j = divmod(status, NJ)
        return (
            f"q[{i}, {j}] = {float(q[i, j])!r} rad ({_model.JOINTS[j]}) lies outside its joint "
            f"limits [{float(self._table['lower'][i, j])!r}, "
            f"{float(self._table['upper'][i, j])!r}]"
        )

    def __repr__(self) -> str:
        return f"ArmBatch({len(self._arms)} arms)"
