"""Compiled kernels of the arm: serial-chain kinematics, the joint-stop impulses, the batch physics.

Two paths use them. :class:`arm.Arm` computes its dynamics with Pinocchio and calls the small
kernels here around it (:func:`observe`, :func:`joint_stop`, ...): each is a few dozen
floating-point operations on 4-element arrays, about a microsecond compiled, ten times less than
the same arithmetic with NumPy. :class:`arm.ArmBatch` steps many arms in one call of
:func:`advance`, which computes the dynamics itself from the parameters in a table with one
row (:data:`ROW`) per arm. The Python side (``arm._model``, ``arm._batch``) takes the chain's
geometry from the Pinocchio model, so these kernels hold no physical constants, and the tests
compare them with Pinocchio.

:func:`advance`'s dynamics are those of :class:`Arm`, computed another way. Pinocchio's ABA
solves ``(M(q) + diag(armature)) a = tau - h(q, v)`` for the serial chain; here the mass matrix
comes from the composite-rigid-body algorithm and the bias ``h`` (Coriolis, centrifugal,
gravity) from the recursive Newton-Euler algorithm, both in world coordinates about the shoulder
centre (Featherstone, *Rigid Body Dynamics Algorithms*, 2008, ch. 5-6,
doi:10.1007/978-1-4899-7560-7), then an LDLᵀ factorisation solves the 4×4 system. The same
factorisation gives the inverse mass matrix of the joint-stop impulses (:func:`limit_velocity`,
shared by both paths), and the composite inertias give the shoulder's muscle torque
(:meth:`Arm.shoulder_torque` at the ABA acceleration of the muscle torques alone) without a
second pass. ``tests/arm/test_batch.py`` compares everything with Pinocchio.

All of the arm's kernels live in this one file: numba's cache is keyed on the file of the cached
function only, so a caller compiled against an edited callee in another file would keep the
stale machine code.
"""

from __future__ import annotations

import numba
import numpy as np

jit = numba.njit(cache=True, nogil=True, error_model="numpy")
# Arm's kernels, about a microsecond each, keep the GIL: releasing and taking it back around
# every call cost a good part of that (Arm.step with a joint stop and Arm.observe 1.2x slower).
_short = numba.njit(cache=True)
# Helpers are inlined into their callers by numba (same numbers; in `advance`, the call of each,
# with its array arguments, cost more than the few dozen operations inside: 1.8x overall).
_inline = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")

#: Length of the observation written by :func:`observe` and :func:`advance`: elbow, wrist and
#: fingertip positions (9), linear velocities of the upper- and lower-arm centres of mass (6),
#: angular velocities of the upper and lower arm (6).
OBSERVATION_SIZE = 21
#: Joints of the chain.
NJ = 4

#: One row of :class:`arm.ArmBatch`'s table, a NumPy structured array read by :func:`advance`:
#: an arm's parameters (from its Pinocchio model and the :class:`arm.Arm`), then what
#: :func:`advance` keeps of its last call. One table, so that a call passes one array for all of
#: it, not fifteen (numba's dispatch costs about 70 ns per array).
ROW = np.dtype(
    [
        # Placement of each joint in its parent's frame (the world's for joint 0).
        ("rotation", np.float64, (NJ, 3, 3)),
        ("translation", np.float64, (NJ, 3)),  # m
        ("axis", np.float64, (NJ, 3)),  # unit joint axes in the joint frames
        # Shortcuts of the kinematics: 1 where the placement rotation is the identity; k where
        # the axis is ±e_k, else -1 (numba reads no bool arrays in records).
        ("plain", np.int64, (NJ,)),
        ("aligned", np.int64, (NJ,)),
        ("mass", np.float64, (NJ,)),  # body masses, kg
        ("com", np.float64, (NJ, 3)),  # centres of mass in the joint frames, m
        ("inertia", np.float64, (NJ, 3, 3)),  # about the centres of mass, joint frames, kg·m²
        ("armature", np.float64, (NJ,)),  # kg·m²
        ("damping", np.float64, (NJ,)),  # N·m·s/rad
        ("lower", np.float64, (NJ,)),  # joint limits, rad
        ("upper", np.float64, (NJ,)),
        ("gravity", np.float64, (3,)),  # m/s²
        ("wrist", np.float64, (3,)),  # in the last joint's frame, m
        ("fingertip", np.float64, (3,)),
        # The configuration and velocities at the end of the last call, with the factorised
        # mass matrix (L D Lᵀ) and the bias there; NaN before the first call.
        ("last_q", np.float64, (NJ,)),
        ("last_v", np.float64, (NJ,)),
        ("last_L", np.float64, (NJ, NJ)),
        ("last_D", np.float64, (NJ,)),
        ("last_bias", np.float64, (NJ,)),
    ],
    align=True,
)
#: The fields of :data:`ROW` that :func:`advance` writes.
LAST = ("last_q", "last_v", "last_L", "last_D", "last_bias")

# Status codes of :func:`advance` (non-negative values are 4 * arm + joint of a q out of limits).
OK = -1
BAD_SHAPE = -2
BAD_STEP = -3
BAD_VALUE = -4


# ----------------------------------------------------------------------- small 3-D helpers
@_inline
def _axis_rotation(axis, angle, out):
    """Rodrigues' formula: the rotation by `angle` about the unit vector `axis`."""
    x, y, z = axis[0], axis[1], axis[2]
    c = np.cos(angle)
    s = np.sin(angle)
    t = 1.0 - c
    out[0, 0] = c + x * x * t
    out[0, 1] = x * y * t - z * s
    out[0, 2] = x * z * t + y * s
    out[1, 0] = y * x * t + z * s
    out[1, 1] = c + y * y * t
    out[1, 2] = y * z * t - x * s
    out[2, 0] = z * x * t - y * s
    out[2, 1] = z * y * t + x * s
    out[2, 2] = c + z * z * t


@_inline
def _matmul3(a, b, out):
    for i in range(3):
        for j in range(3):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]


@_inline
def _rotate(rotation, vector, out):
    for r in range(3):
        out[r] = (
            rotation[r, 0] * vector[0] + rotation[r, 1] * vector[1] + rotation[r, 2] * vector[2]
        )


@_inline
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@_inline
def _cross_add(a, b, out):
    """``out += a × b``."""
    out[0] += a[1] * b[2] - a[2] * b[1]
    out[1] += a[2] * b[0] - a[0] * b[2]
    out[2] += a[0] * b[1] - a[1] * b[0]


@_inline
def _cross3(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@_inline
def _sym_apply(stored, o, x, y, z):
    """``I (x, y, z)`` for the symmetric 3x3 ``I`` stored at ``stored[o:o+6]`` as xx, yy, zz,
    xy, xz, yz."""
    xx, yy, zz = stored[o], stored[o + 1], stored[o + 2]
    xy, xz, yz = stored[o + 3], stored[o + 4], stored[o + 5]
    return xx * x + xy * y + xz * z, xy * x + yy * y + yz * z, xz * x + yz * y + zz * z


# ----------------------------------------------------------------------- joint stops
@_inline
def limit_velocity(minv, v, low, high, iterations, tolerance, out):
    """Project `v` into the box ``[low, high]`` with impulses through the inverse mass matrix,
    into `out`.

    Solves the box-constrained linear complementarity problem of a perfectly inelastic joint
    stop: find impulses λ with ``v' = v + Minv λ``, ``low <= v' <= high``, ``λ_i >= 0`` only
    where ``v'_i = low_i`` and ``λ_i <= 0`` only where ``v'_i = high_i`` (projected
    Gauss-Seidel; ``Minv`` symmetric positive definite, so it converges). A single stop's
    impulse opposes the joint's motion and removes kinetic energy. ``out = v'`` (the last
    iterate is then clipped into the box, which moves it by at most `tolerance`).
    """
    n = v.shape[0]
    lam = np.zeros(n)
    for i in range(n):
        out[i] = v[i]
    for _ in range(iterations):
        change = 0.0
        for i in range(n):
            # Velocity of joint i with its own impulse removed, then the impulse that puts it
            # back into its box.
            free = out[i] - minv[i, i] * lam[i]
            target = free
            if free < low[i]:
                target = low[i]
            elif free > high[i]:
                target = high[i]
            new = (target - free) / minv[i, i]
            delta = new - lam[i]
            if delta != 0.0:
                for j in range(n):
                    out[j] += minv[j, i] * delta
                lam[i] = new
                change = max(change, abs(delta) * minv[i, i])
        if change < tolerance:
            break
    for i in range(n):
        out[i] = min(max(out[i], low[i]), high[i])


# ----------------------------------------------------------------------- Arm (one arm)
@_inline
def _chain(q, rotations, translations, axes, frame_rotations, origins):
    """World rotation and origin of each joint frame of a serial chain of revolute joints.

    ``rotations[i], translations[i]``: placement of joint i in its parent's frame (joint i - 1,
    or the world for i = 0); ``axes[i]``: its unit axis in its own frame.
    """
    joint = np.empty((3, 3))
    placed = np.empty((3, 3))
    parent = np.eye(3)
    parent_origin = np.zeros(3)
    for i in range(q.shape[0]):
        for r in range(3):
            origins[i, r] = parent_origin[r] + (
                parent[r, 0] * translations[i, 0]
                + parent[r, 1] * translations[i, 1]
                + parent[r, 2] * translations[i, 2]
            )
        _matmul3(parent, rotations[i], placed)
        _axis_rotation(axes[i], q[i], joint)
        _matmul3(placed, joint, frame_rotations[i])
        parent = frame_rotations[i]
        parent_origin = origins[i]


@_short
def positions(q, rotations, translations, axes, points, out):
    """World positions of the elbow, wrist and fingertip into ``out`` (3, 3).

    ``points`` (3, 3): the wrist, the fingertip and the lower-arm centre of mass in the last
    joint's frame (only the first two are used here). The elbow is the last joint's origin.
    """
    frame_rotations = np.empty((4, 3, 3))
    origins = np.empty((4, 3))
    _chain(q, rotations, translations, axes, frame_rotations, origins)
    point = np.empty(3)
    for k in range(3):
        out[0, k] = origins[3, k]
    for j in range(2):
        _rotate(frame_rotations[3], points[j], point)
        for k in range(3):
            out[j + 1, k] = origins[3, k] + point[k]


@_short
def observe(q, v, rotations, translations, axes, points, upper_com, out):
    """Segment positions and velocities in the world frame, into ``out`` (21,).

    ``out[0:9]``: elbow, wrist, fingertip positions relative to the shoulder (the world origin);
    ``out[9:12], out[12:15]``: linear velocities of the upper-arm and lower-arm centres of mass;
    ``out[15:18], out[18:21]``: angular velocities of the upper and lower arm. ``upper_com``:
    the upper-arm centre of mass in the frame of joint 3 (the humeral-rotation joint, whose
    body is the upper arm); ``points[2]``: the lower-arm centre of mass in the elbow frame.
    """
    frame_rotations = np.empty((4, 3, 3))
    origins = np.empty((4, 3))
    _chain(q, rotations, translations, axes, frame_rotations, origins)
    point = np.empty(3)
    omega = np.zeros(3)
    axis = np.empty(3)
    for i in range(4):
        if i == 3:
            for k in range(3):
                out[15 + k] = omega[k]
        _rotate(frame_rotations[i], axes[i], axis)
        for k in range(3):
            omega[k] += v[i] * axis[k]
    for k in range(3):
        out[18 + k] = omega[k]
    # Positions.
    for k in range(3):
        out[k] = origins[3, k]
    for j in range(2):
        _rotate(frame_rotations[3], points[j], point)
        for k in range(3):
            out[3 + 3 * j + k] = origins[3, k] + point[k]
    # The shoulder joints share one fixed centre (the world origin), so the upper arm's points
    # move with v = ω_upper × r; the lower arm's with v_elbow + ω_lower × (r - r_elbow).
    upper = out[15:18]
    lower = out[18:21]
    _rotate(frame_rotations[2], upper_com, point)
    for k in range(3):
        out[9 + k] = 0.0
    _cross_add(upper, point, out[9:12])
    elbow = out[0:3]
    for k in range(3):
        out[12 + k] = 0.0
    _cross_add(upper, elbow, out[12:15])
    _rotate(frame_rotations[3], points[2], point)
    _cross_add(lower, point, out[12:15])


@_short
def prepare_step(q, v, tau, damping, lower, upper, out):
    """``out = tau - damping * v``; returns the index of the first joint of `q` outside its
    limits, or -1."""
    outside = -1
    for i in range(q.shape[0]):
        out[i] = tau[i] - damping[i] * v[i]
        if outside < 0 and not (lower[i] <= q[i] <= upper[i]):
            outside = i
    return outside


@_short
def semi_implicit_euler(q, v, a, dt, lower, upper, q_new, v_new):
    """``v' = v + dt a``, ``q' = q + dt v'`` (``pin.integrate`` for revolute joints); returns
    whether ``q'`` is within the limits."""
    inside = True
    for i in range(q.shape[0]):
        v_new[i] = v[i] + dt * a[i]
        q_new[i] = q[i] + dt * v_new[i]
        if q_new[i] < lower[i] or q_new[i] > upper[i]:
            inside = False
    return inside


@_short
def joint_stop(minv, q, v_new, dt, lower, upper, iterations, tolerance, q_new):
    """Replace ``v_new`` by the velocities that end the step on the stops, and update
    ``q_new``: :func:`limit_velocity` on the box ``[(lower - q)/dt, (upper - q)/dt]``.

    `minv` may hold only its upper triangle (``pinocchio.computeMinverse``)."""
    n = q.shape[0]
    full = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            full[i, j] = minv[i, j] if i <= j else minv[j, i]
    low = np.empty(n)
    high = np.empty(n)
    for i in range(n):
        low[i] = (lower[i] - q[i]) / dt
        high[i] = (upper[i] - q[i]) / dt
    projected = np.empty(n)
    limit_velocity(full, v_new, low, high, iterations, tolerance, projected)
    for i in range(n):
        v_new[i] = projected[i]
        q_new[i] = min(max(q[i] + dt * projected[i], lower[i]), upper[i])


@_short
def target_load(torque, scale, load, overload):
    """The six-direction split of one torque 3-vector, clipped at 100.

    Returns 1 if an entry was clipped, 0 if none was, -1 for a non-finite torque."""
    clipped = 0
    for k in range(3):
        if not np.isfinite(torque[k]):
            return -1
        value = torque[k] * scale
        positive = value if value > 0.0 else 0.0
        negative = -value if value < 0.0 else 0.0
        load[2 * k] = min(positive, 100.0)
        load[2 * k + 1] = min(negative, 100.0)
        overload[2 * k] = positive - load[2 * k]
        overload[2 * k + 1] = negative - load[2 * k + 1]
        if positive > 100.0 or negative > 100.0:
            clipped = 1
    return clipped


# ----------------------------------------------------------------------- ArmBatch (many arms)
@_inline
def _kinematics(arm, q, R, p, s, ls, placed, joint):
    """World rotation `R` and origin `p` of every joint frame of `arm` (a :data:`ROW`), the
    world joint axes `s` and their moments ``ls = p × s``: joint j's motion subspace is the
    twist ``(s_j, p_j × s_j)`` (angular; linear velocity of the point at the world origin).

    ``R_j = R_{j-1} rotation_j Rot(axis_j, q_j)`` and ``p_j = p_{j-1} + R_{j-1} translation_j``
    as in :func:`observe`. Two shortcuts: ``plain[j]`` marks an identity placement rotation
    (skipped, exactly), ``aligned[j] = k >= 0`` an axis ``±e_k``, whose rotation turns two
    columns of the parent's frame only (``-e_k`` as ``e_k`` with the angle negated; Rodrigues'
    formula gives the same up to an ulp, e.g. ``c + (1 - c)`` for 1), so positions agree with
    :meth:`Arm.observe` to about 1e-15 m. `placed` and `joint` (3, 3) are work space.
    """
    rotation, translation, axis = arm.rotation, arm.translation, arm.axis
    plain, aligned = arm.plain, arm.aligned
    for j in range(NJ):
        if j == 0:
            # The parent is the world: identity rotation, zero origin.
            for r in range(3):
                p[0, r] = translation[0, r]
                for c in range(3):
                    placed[r, c] = rotation[0, r, c]
        else:
            for r in range(3):
                p[j, r] = p[j - 1, r] + (
                    R[j - 1, r, 0] * translation[j, 0]
                    + R[j - 1, r, 1] * translation[j, 1]
                    + R[j - 1, r, 2] * translation[j, 2]
                )
            if plain[j]:
                for r in range(3):
                    for c in range(3):
                        placed[r, c] = R[j - 1, r, c]
            else:
                _matmul3(R[j - 1], rotation[j], placed)
        k = aligned[j]
        if k < 0:
            _axis_rotation(axis[j], q[j], joint)
            _matmul3(placed, joint, R[j])
            _rotate(R[j], axis[j], s[j])
        else:
            sign = axis[j, k]
            angle = sign * q[j]
            c = np.cos(angle)
            sn = np.sin(angle)
            k1 = (k + 1) % 3
            k2 = (k + 2) % 3
            for r in range(3):
                R[j, r, k] = placed[r, k]
                R[j, r, k1] = placed[r, k1] * c + placed[r, k2] * sn
                R[j, r, k2] = placed[r, k2] * c - placed[r, k1] * sn
                s[j, r] = sign * placed[r, k]
        _cross(p[j], s[j], ls[j])


@_inline
def _dynamics(arm, v, R, p, s, ls, L, D, bias, cn, cf, base, bodies, work):
    """Mass matrix (factorised), bias forces and shoulder terms of `arm` at ``(q, v)``.

    Needs the kinematics (`R`, `p`, `s`, `ls`) at `q`. Writes

    - ``L`` (4, 4) unit lower triangular and ``D`` (4,): ``M + diag(armature) = L D Lᵀ``;
    - ``bias`` (4,): ``h(q, v)``, the joint torques of RNEA at zero acceleration under gravity;
    - ``cn, cf`` (4, 3): the spatial force (moment about the world origin, force) that unit
      acceleration of joint j alone needs on the bodies it carries, ``C_j S_j`` with the
      composite inertia ``C_j`` of bodies j..3;
    - ``base`` (3,): moment about the world origin transmitted through the first joint at zero
      acceleration (world axes), so that at acceleration ``a`` the shoulder's moment is
      ``base + Σ_j cn[j] a_j`` (RNEA's ``f[1]`` in world axes).

    Spatial inertias are kept about the world origin as ``(m, h = m c, I_O)``:
    ``f = m v_O + ω × h``, ``n_O = I_O ω + h × v_O`` for the twist ``(ω, v_O)``. Bodies without
    mass (the virtual links between the shoulder rotations, which have no inertia either) are
    skipped: their terms are exact zeros. 3-vectors are kept in local scalars (registers), not
    arrays. `bodies` (4, 18) and `work` (3, 3) are work space.
    """
    mass, com, inertia = arm.mass, arm.com, arm.inertia
    # Body inertias in world axes about the world origin: h = m c and, by the parallel axis
    # theorem, I_O = R I_c Rᵀ + m (|c|² 1 - c cᵀ); bodies[j] = h (3), I_O (xx yy zz xy xz yz).
    for j in range(NJ):
        m = mass[j]
        if m == 0.0:
            continue
        Rj = R[j]
        cj = com[j]
        cx = p[j, 0] + (Rj[0, 0] * cj[0] + Rj[0, 1] * cj[1] + Rj[0, 2] * cj[2])
        cy = p[j, 1] + (Rj[1, 0] * cj[0] + Rj[1, 1] * cj[1] + Rj[1, 2] * cj[2])
        cz = p[j, 2] + (Rj[2, 0] * cj[0] + Rj[2, 1] * cj[1] + Rj[2, 2] * cj[2])
        Ij = inertia[j]
        rc = work  # R I_c
        for r in range(3):
            for c in range(3):
                rc[r, c] = Rj[r, 0] * Ij[0, c] + Rj[r, 1] * Ij[1, c] + Rj[r, 2] * Ij[2, c]
        c2 = cx * cx + cy * cy + cz * cz
        b = bodies[j]
        b[0] = m * cx
        b[1] = m * cy
        b[2] = m * cz
        b[3] = rc[0, 0] * Rj[0, 0] + rc[0, 1] * Rj[0, 1] + rc[0, 2] * Rj[0, 2] + m * (c2 - cx * cx)
        b[4] = rc[1, 0] * Rj[1, 0] + rc[1, 1] * Rj[1, 1] + rc[1, 2] * Rj[1, 2] + m * (c2 - cy * cy)
        b[5] = rc[2, 0] * Rj[2, 0] + rc[2, 1] * Rj[2, 1] + rc[2, 2] * Rj[2, 2] + m * (c2 - cz * cz)
        b[6] = rc[0, 0] * Rj[1, 0] + rc[0, 1] * Rj[1, 1] + rc[0, 2] * Rj[1, 2] - m * cx * cy
        b[7] = rc[0, 0] * Rj[2, 0] + rc[0, 1] * Rj[2, 1] + rc[0, 2] * Rj[2, 2] - m * cx * cz
        b[8] = rc[1, 0] * Rj[2, 0] + rc[1, 1] * Rj[2, 1] + rc[1, 2] * Rj[2, 2] - m * cy * cz

    # Composite inertias, tip to base, and the columns C_j S_j: f = m ls + s × h,
    # n = I_O s + h × ls.
    cm = 0.0
    hx = hy = hz = 0.0
    cxx = cyy = czz = cxy = cxz = cyz = 0.0
    for j in range(NJ - 1, -1, -1):
        m = mass[j]
        if m != 0.0:
            b = bodies[j]
            cm += m
            hx += b[0]
            hy += b[1]
            hz += b[2]
            cxx += b[3]
            cyy += b[4]
            czz += b[5]
            cxy += b[6]
            cxz += b[7]
            cyz += b[8]
        sx, sy, sz = s[j, 0], s[j, 1], s[j, 2]
        lx, ly, lz = ls[j, 0], ls[j, 1], ls[j, 2]
        fx, fy, fz = _cross3(sx, sy, sz, hx, hy, hz)
        cf[j, 0] = cm * lx + fx
        cf[j, 1] = cm * ly + fy
        cf[j, 2] = cm * lz + fz
        nx, ny, nz = _cross3(hx, hy, hz, lx, ly, lz)
        cn[j, 0] = (cxx * sx + cxy * sy + cxz * sz) + nx
        cn[j, 1] = (cxy * sx + cyy * sy + cyz * sz) + ny
        cn[j, 2] = (cxz * sx + cyz * sy + czz * sz) + nz

    # Mass matrix (lower triangle: M[j, i] = S_i · C_j S_j for i <= j), armature on the
    # diagonal, then L D Lᵀ in place.
    armature = arm.armature
    for j in range(NJ):
        for i in range(j + 1):
            L[j, i] = (s[i, 0] * cn[j, 0] + s[i, 1] * cn[j, 1] + s[i, 2] * cn[j, 2]) + (
                ls[i, 0] * cf[j, 0] + ls[i, 1] * cf[j, 1] + ls[i, 2] * cf[j, 2]
            )
        L[j, j] += armature[j]
    for j in range(NJ):
        d = L[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k] * D[k]
        D[j] = d
        L[j, j] = 1.0
        for i in range(j + 1, NJ):
            x = L[i, j]
            for k in range(j):
                x -= L[i, k] * L[j, k] * D[k]
            L[i, j] = x / d
        for i in range(j):
            L[i, j] = 0.0

    # Bias forces: RNEA at zero acceleration with the base accelerating at -gravity.
    gravity = arm.gravity
    wx = wy = wz = 0.0  # spatial velocity (ω, v_O)
    ux = uy = uz = 0.0
    ax = ay = az = 0.0  # spatial acceleration
    bx, by, bz = -gravity[0], -gravity[1], -gravity[2]
    for j in range(NJ):
        qd = v[j]
        sx, sy, sz = s[j, 0] * qd, s[j, 1] * qd, s[j, 2] * qd
        lx, ly, lz = ls[j, 0] * qd, ls[j, 1] * qd, ls[j, 2] * qd
        wx += sx
        wy += sy
        wz += sz
        ux += lx
        uy += ly
        uz += lz
        # A += V × (S qd) = (ω × s qd, ω × ls qd + v_O × s qd)
        t0, t1, t2 = _cross3(wx, wy, wz, sx, sy, sz)
        ax += t0
        ay += t1
        az += t2
        t0, t1, t2 = _cross3(wx, wy, wz, lx, ly, lz)
        e0, e1, e2 = _cross3(ux, uy, uz, sx, sy, sz)
        bx += t0 + e0
        by += t1 + e1
        bz += t2 + e2
        m = mass[j]
        if m == 0.0:
            continue
        b = bodies[j]
        h0, h1, h2 = b[0], b[1], b[2]
        # F = I A + V ×* (I V); I (ω, v) = (I_O ω + h × v, m v + ω × h);
        # V ×* (n, f) = (ω × n + v_O × f, ω × f).
        n0, n1, n2 = _sym_apply(b, 3, ax, ay, az)
        t0, t1, t2 = _cross3(h0, h1, h2, bx, by, bz)
        n0 += t0
        n1 += t1
        n2 += t2
        t0, t1, t2 = _cross3(ax, ay, az, h0, h1, h2)
        f0, f1, f2 = m * bx + t0, m * by + t1, m * bz + t2
        k0, k1, k2 = _sym_apply(b, 3, wx, wy, wz)  # momentum I V: angular
        t0, t1, t2 = _cross3(h0, h1, h2, ux, uy, uz)
        k0 += t0
        k1 += t1
        k2 += t2
        t0, t1, t2 = _cross3(wx, wy, wz, h0, h1, h2)  # linear
        g0, g1, g2 = m * ux + t0, m * uy + t1, m * uz + t2
        t0, t1, t2 = _cross3(wx, wy, wz, k0, k1, k2)
        e0, e1, e2 = _cross3(ux, uy, uz, g0, g1, g2)
        b[12] = n0 + t0 + e0
        b[13] = n1 + t1 + e1
        b[14] = n2 + t2 + e2
        t0, t1, t2 = _cross3(wx, wy, wz, g0, g1, g2)
        b[15] = f0 + t0
        b[16] = f1 + t1
        b[17] = f2 + t2
    tn0 = tn1 = tn2 = tf0 = tf1 = tf2 = 0.0
    for j in range(NJ - 1, -1, -1):
        if mass[j] != 0.0:
            b = bodies[j]
            tn0 += b[12]
            tn1 += b[13]
            tn2 += b[14]
            tf0 += b[15]
            tf1 += b[16]
            tf2 += b[17]
        bias[j] = (s[j, 0] * tn0 + s[j, 1] * tn1 + s[j, 2] * tn2) + (
            ls[j, 0] * tf0 + ls[j, 1] * tf1 + ls[j, 2] * tf2
        )
    base[0] = tn0
    base[1] = tn1
    base[2] = tn2


@_inline
def _solve(L, D, b, x):
    """``x = (L D Lᵀ)⁻¹ b``."""
    for i in range(NJ):
        y = b[i]
        for k in range(i):
            y -= L[i, k] * x[k]
        x[i] = y
    for i in range(NJ):
        x[i] /= D[i]
    for i in range(NJ - 1, -1, -1):
        y = x[i]
        for k in range(i + 1, NJ):
            y -= L[k, i] * x[k]
        x[i] = y


@jit
def advance(table, q, v, tau, h, substeps, iterations, tolerance, torque, observation):
    """Advance every arm by `substeps` steps of :meth:`Arm.step`, then its shoulder torque and
    observation, in place.

    Per arm ``i`` (its parameters in ``table[i]``, a :data:`ROW`) and sub-step:
    ``a = (M + diag(armature))⁻¹ (tau - damping v - h(q, v))``, ``v' = v + h a``,
    ``q' = q + h v'``, and if ``q'`` leaves the limits the inelastic stop impulses of
    :meth:`Arm.step`. Then, at the final ``(q, v)``: ``torque[i]`` the shoulder's moment about
    its centre in world axes at the acceleration of `tau` alone (no damping, no stops; the
    muscle torque of :class:`rl.PointingEnv`), and ``observation[i]`` the 21 values of
    :meth:`Arm.observe`.

    The ``last_`` fields of ``table[i]`` receive the configuration, velocities, factorised mass
    matrix and bias of arm i at the end of the call: the next call's first sub-step starts from
    the same state and reuses them if ``q[i]`` and ``v[i]`` are still those (the same numbers
    as recomputing them; NaN marks an arm not advanced yet).

    Returns
    -------
    int
        ``OK`` (-1); ``4 * i + j`` if joint j of arm i starts outside its limits; ``BAD_SHAPE``,
        ``BAD_STEP`` (h or substeps) or ``BAD_VALUE`` (non-finite v or tau). Nothing is
        written unless the result is ``OK``.
    """
    n = q.shape[0]
    if (
        table.shape[0] != n
        or q.shape[1] != NJ
        or v.shape[0] != n
        or v.shape[1] != NJ
        or tau.shape[0] != n
        or tau.shape[1] != NJ
        or torque.shape[0] != n
        or torque.shape[1] != 3
        or observation.shape[0] != n
        or observation.shape[1] != OBSERVATION_SIZE
    ):
        return BAD_SHAPE
    if not (h > 0.0 and h < np.inf) or substeps < 1:
        return BAD_STEP
    for i in range(n):
        lower, upper = table[i].lower, table[i].upper
        for j in range(NJ):
            if not (lower[j] <= q[i, j] <= upper[j]):
                return NJ * i + j
            if not (np.isfinite(v[i, j]) and np.isfinite(tau[i, j])):
                return BAD_VALUE

    R = np.empty((NJ, 3, 3))
    p = np.empty((NJ, 3))
    s = np.empty((NJ, 3))
    ls = np.empty((NJ, 3))
    L = np.empty((NJ, NJ))
    D = np.empty(NJ)
    bias = np.empty(NJ)
    cn = np.empty((NJ, 3))
    cf = np.empty((NJ, 3))
    base = np.empty(3)
    bodies = np.empty((NJ, 18))
    work = np.empty((3, 3))
    placed = np.empty((3, 3))
    joint = np.empty((3, 3))
    b = np.empty(NJ)
    a = np.empty(NJ)
    q_new = np.empty(NJ)
    v_new = np.empty(NJ)
    minv = np.empty((NJ, NJ))
    unit = np.empty(NJ)
    column = np.empty(NJ)
    low = np.empty(NJ)
    high = np.empty(NJ)
    projected = np.empty(NJ)
    point = np.empty(3)
    omega = np.empty(3)
    for i in range(n):
        arm = table[i]
        damping, lower, upper = arm.damping, arm.lower, arm.upper
        qi = q[i]
        vi = v[i]
        ti = tau[i]
        for step in range(substeps):
            reuse = step == 0
            if reuse:
                for j in range(NJ):
                    reuse = reuse and arm.last_q[j] == qi[j] and arm.last_v[j] == vi[j]
            if reuse:
                for j in range(NJ):
                    D[j] = arm.last_D[j]
                    bias[j] = arm.last_bias[j]
                    for k in range(NJ):
                        L[j, k] = arm.last_L[j, k]
            else:
                _kinematics(arm, qi, R, p, s, ls, placed, joint)
                _dynamics(arm, vi, R, p, s, ls, L, D, bias, cn, cf, base, bodies, work)
            for j in range(NJ):
                b[j] = (ti[j] - damping[j] * vi[j]) - bias[j]
            _solve(L, D, b, a)
            # Semi-implicit Euler (pin.integrate of revolute joints is q + dt v).
            inside = True
            for j in range(NJ):
                v_new[j] = vi[j] + h * a[j]
                q_new[j] = qi[j] + h * v_new[j]
                if q_new[j] < lower[j] or q_new[j] > upper[j]:
                    inside = False
            if not inside:
                # The velocities that end the step on the stops (Arm.step), through impulses
                # Minv λ at the step's start configuration.
                for k in range(NJ):
                    for j in range(NJ):
                        unit[j] = 0.0
                    unit[k] = 1.0
                    _solve(L, D, unit, column)
                    for j in range(NJ):
                        minv[j, k] = column[j]
                for j in range(NJ):
                    low[j] = (lower[j] - qi[j]) / h
                    high[j] = (upper[j] - qi[j]) / h
                limit_velocity(minv, v_new, low, high, iterations, tolerance, projected)
                for j in range(NJ):
                    v_new[j] = projected[j]
                    q_new[j] = min(max(qi[j] + h * projected[j], lower[j]), upper[j])
            for j in range(NJ):
                qi[j] = q_new[j]
                vi[j] = v_new[j]

        # The muscle torque at the end of the step: RNEA at the ABA acceleration of tau alone.
        _kinematics(arm, qi, R, p, s, ls, placed, joint)
        _dynamics(arm, vi, R, p, s, ls, L, D, bias, cn, cf, base, bodies, work)
        for j in range(NJ):
            arm.last_q[j] = qi[j]
            arm.last_v[j] = vi[j]
            arm.last_D[j] = D[j]
            arm.last_bias[j] = bias[j]
            for k in range(NJ):
                arm.last_L[j, k] = L[j, k]
        for j in range(NJ):
            b[j] = ti[j] - bias[j]
        _solve(L, D, b, a)
        out_t = torque[i]
        for r in range(3):
            x = base[r]
            for j in range(NJ):
                x += cn[j, r] * a[j]
            out_t[r] = x

        # The observation (Arm.observe): positions, then velocities from the joint twists.
        out = observation[i]
        for r in range(3):
            omega[r] = 0.0
        for j in range(NJ):
            if j == NJ - 1:
                for r in range(3):
                    out[15 + r] = omega[r]
            for r in range(3):
                omega[r] += vi[j] * s[j, r]
        for r in range(3):
            out[18 + r] = omega[r]
        last = NJ - 1
        for r in range(3):
            out[r] = p[last, r]
        _rotate(R[last], arm.wrist, point)
        for r in range(3):
            out[3 + r] = p[last, r] + point[r]
        _rotate(R[last], arm.fingertip, point)
        for r in range(3):
            out[6 + r] = p[last, r] + point[r]
        # Centre-of-mass velocities v_O + ω × c of the upper arm (body 2) and the lower arm
        # (body 3), with v_O = Σ ls_j qd_j the velocity of the body point at the world origin.
        for body in (NJ - 2, NJ - 1):
            offset = 9 if body == NJ - 2 else 12
            w = out[15:18] if body == NJ - 2 else out[18:21]
            _rotate(R[body], arm.com[body], point)
            for r in range(3):
                point[r] += p[body, r]
                x = 0.0
                for j in range(body + 1):
                    x += ls[j, r] * vi[j]
                out[offset + r] = x
            _cross_add(w, point, out[offset : offset + 3])
    return OK
