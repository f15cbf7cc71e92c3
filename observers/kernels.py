"""Compiled kernels for the per-sample arithmetic of the observers, the estimators and the blocks around them.

Once per sensor sample (per new configuration) the observers and wrench
estimators need: the poses of the robot's bodies (forward kinematics), the
joint axes and subtree inertias, ``M`` and the closed-form ``dM/dq``
(``observers.dynamics``), the centroidal terms with their derivatives (eqs.
10-18, 54), both observers' momentum and rate (eqs. 5, 19-20), the contact
maps (eqs. 3, 22) and a least-squares solve with its rotation to W (eqs. 3,
24-25); the attitude MEKF and the base-velocity Kalman filter need their
prediction step (Sect. 6.2); the observers' sample updates their health
checks. The sensors' and controllers' kernels of the simulated robot live
with their blocks (``diagrams.systems.sensors``, ``measurements``,
``controllers``), compiled with this module's ``jit`` and picked by its
``compiled()``. The arrays
are 3 x 3 to (6+n) x (6+n): numpy and pydrake spend more time per call (1-4 us;
several times that inside a whole diagram) than on the arithmetic, so these kernels do it in
compiled loops (numba, ``cache=True``: compiled once per installation, then
loaded from ``__pycache__``; ``orbital-contact compile-kernels`` does it
ahead).

Each kernel has a twin, the reference, next to its caller: numpy
(``_mass_matrix_derivatives_numpy``, ``centroidal_terms_numpy``,
``base_joints_momentum_numpy``, ``centroid_joints_momentum_numpy``,
``centroid_contact_map_numpy``, ``pseudo_inverse_numpy``,
``WrenchEstimator._wrenches_numpy``, ``mekf_propagate_numpy``,
``kalman_propagate_numpy``; for the observers' sample updates their numpy
lines) or Drake's own queries (the body
poses, axes, inertias, ``M`` and point Jacobians of ``FreeFloatingDynamics``
and its ``_TreeStructure``); ``tests/test_kernels.py`` holds them equal to
1e-12. ``BACKEND`` picks the implementation the callers use: ``"numba"``
(default) or ``"numpy"``, also set by the environment variable
``ORBITAL_CONTACT_KERNELS`` before the first import.

Loops rather than ``@``: numba's matrix products and ``np.linalg`` need
SciPy's BLAS/LAPACK, and at these sizes plain loops are as fast. The
least-squares solve uses a one-sided Jacobi SVD (Hestenes), which is
accurate to round-off in every singular value, the small ones included.
"""

from __future__ import annotations

import math
import os

import numba
import numpy as np

BACKENDS = ("numba", "numpy")
BACKEND = os.environ.get("ORBITAL_CONTACT_KERNELS", "numba")
if BACKEND not in BACKENDS:
    raise ValueError(f"ORBITAL_CONTACT_KERNELS must be one of {BACKENDS}, got {BACKEND!r}")


def compiled() -> bool:
    """True when the callers use the compiled kernels."""
    return BACKEND == "numba"


jit = numba.njit(cache=True, nogil=True, error_model="numpy")

# No calls between kernels: numba links and re-optimizes a callee into every
# caller, which costs more compile time than the loops written out. The helpers
# below are small enough to inline cheaply.


@jit
def _cross_into(out, a, b):
    """``out = a x b`` for 3-vectors."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@jit
def mass_matrix_derivatives(S, Ic, phi_base, ancestors, ancestor_count, subtree, subtree_count):
    """``dM/dq`` (n, 6+n, 6+n) from joint axes ``S`` (n, 6) and subtree inertias ``Ic`` (n, 6, 6).

    The formula of ``FreeFloatingDynamics.mass_matrix_and_derivatives``;
    twin of ``observers.dynamics._mass_matrix_derivatives_numpy``. With
    ``X = S_k x = [[w^, 0], [v^, w^]]``: ``X [a; b] = [w x a; v x a + w x b]``
    and ``X^T [a; b] = [-w x a - v x b; -w x b]``. ``ancestors[k, :ancestor_count[k]]``:
    the columns of ``A_k`` (the base's and the strict ancestors' of joint ``k``), ascending;
    ``subtree[k, :subtree_count[k]]``: the joints in the subtree of ``k``
    (``_TreeStructure``). Only those columns enter ``dM/dq_k``, so only they are
    transformed (about two thirds of them on a serial arm).
    """
    n = S.shape[0]
    size = 6 + n
    Phi = np.empty((6, size))
    for i in range(6):
        for j in range(6):
            Phi[i, j] = phi_base[i, j]
        for j in range(n):
            Phi[i, 6 + j] = S[j, i]
    P = np.zeros((n, 6))  # S_j^T Ic_j
    for j in range(n):
        for b in range(6):
            acc = 0.0
            for a in range(6):
                acc += S[j, a] * Ic[j, a, b]
            P[j, b] = acc
    dM = np.zeros((n, size, size))
    XPhi = np.empty((6, size))
    GPhi = np.empty((6, size))
    y = np.empty(6)
    for k in range(n):
        w0, w1, w2, v0, v1, v2 = S[k, 0], S[k, 1], S[k, 2], S[k, 3], S[k, 4], S[k, 5]
        count = ancestor_count[k]
        for t in range(count):
            c = ancestors[k, t]
            a0, a1, a2, b0, b1, b2 = Phi[0, c], Phi[1, c], Phi[2, c], Phi[3, c], Phi[4, c], Phi[5, c]
            XPhi[0, c] = w1 * a2 - w2 * a1
            XPhi[1, c] = w2 * a0 - w0 * a2
            XPhi[2, c] = w0 * a1 - w1 * a0
            XPhi[3, c] = v1 * a2 - v2 * a1 + w1 * b2 - w2 * b1
            XPhi[4, c] = v2 * a0 - v0 * a2 + w2 * b0 - w0 * b2
            XPhi[5, c] = v0 * a1 - v1 * a0 + w0 * b1 - w1 * b0
            # G Phi = Ic (X Phi) + X^T (Ic Phi)
            for i in range(6):
                acc_z = 0.0
                acc_y = 0.0
                for r in range(6):
                    acc_z += Ic[k, i, r] * XPhi[r, c]
                    acc_y += Ic[k, i, r] * Phi[r, c]
                GPhi[i, c] = acc_z
                y[i] = acc_y
            GPhi[0, c] -= w1 * y[2] - w2 * y[1] + v1 * y[5] - v2 * y[4]
            GPhi[1, c] -= w2 * y[0] - w0 * y[2] + v2 * y[3] - v0 * y[5]
            GPhi[2, c] -= w0 * y[1] - w1 * y[0] + v0 * y[4] - v1 * y[3]
            GPhi[3, c] -= w1 * y[5] - w2 * y[4]
            GPhi[4, c] -= w2 * y[3] - w0 * y[5]
            GPhi[5, c] -= w0 * y[4] - w1 * y[3]
        for ta in range(count):
            a = ancestors[k, ta]
            for tb in range(count):
                b = ancestors[k, tb]
                acc = 0.0
                for i in range(6):
                    acc += Phi[i, a] * GPhi[i, b]
                dM[k, a, b] = -acc
        for tj in range(subtree_count[k]):  # (rows and columns apart from A_k's: each entry once)
            j = subtree[k, tj]
            for t in range(count):
                c = ancestors[k, t]
                acc = 0.0
                for b in range(6):
                    acc += P[j, b] * XPhi[b, c]
                dM[k, 6 + j, c] -= acc
                dM[k, c, 6 + j] -= acc
    return dM


@jit
def axes_and_composite_inertias(poses, joint_child, X_CM, axes_M, masses, coms, central, body_subtree):
    """Joint axes ``S`` (n, 6), subtree inertias ``Ic`` (n, 6, 6) and all bodies' inertia (6, 6), Plucker
    ``[w; v]`` at the world origin.

    ``poses`` (bodies, 3, 4): ``[R | p]`` of each moved body in W;
    ``joint_child[j]`` the row of joint ``j``'s child body, ``X_CM[j]`` its
    joint frame M there, ``axes_M[j]`` its axis in M; ``masses``, ``coms``
    (in the body frame) and ``central`` inertias (about the centre of mass,
    in the body frame) per body; ``body_subtree[k, b]`` 1 if joint ``k``
    moves body ``b``. ``S_j = [a; o x a]`` (axis ``a`` through point ``o``);
    a body's inertia about the origin is ``[[I_o, m [r]^], [-m [r]^, m 1]]``
    with ``r`` its centre of mass in W and ``I_o = R I_cm R^T + m (|r|^2 1 - r r^T)``.
    Twin of the Drake queries in ``_TreeStructure.axes_and_composite_inertias``.
    """
    nb = poses.shape[0]
    n = joint_child.shape[0]
    Ib = np.zeros((nb, 6, 6))
    for b in range(nb):
        m = masses[b]
        r = np.empty(3)
        for i in range(3):
            r[i] = poses[b, i, 3]
            for j in range(3):
                r[i] += poses[b, i, j] * coms[b, j]
        rr = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
        for i in range(3):
            for j in range(3):
                acc = 0.0  # (R I_cm R^T)_ij
                for k in range(3):
                    row = 0.0
                    for l in range(3):
                        row += central[b, k, l] * poses[b, j, l]
                    acc += poses[b, i, k] * row
                Ib[b, i, j] = acc + m * ((rr if i == j else 0.0) - r[i] * r[j])
            Ib[b, 3 + i, 3 + i] = m
        # m [r]^ top right, its transpose bottom left
        Ib[b, 0, 4], Ib[b, 0, 5], Ib[b, 1, 3] = -m * r[2], m * r[1], m * r[2]
        Ib[b, 1, 5], Ib[b, 2, 3], Ib[b, 2, 4] = -m * r[0], -m * r[1], m * r[0]
        for i in range(3):
            for j in range(3):
                Ib[b, 3 + j, i] = Ib[b, i, 3 + j]
    Ic = np.zeros((n, 6, 6))
    attached = np.zeros((6, 6))
    for b in range(nb):
        for i in range(6):
            for j in range(6):
                attached[i, j] += Ib[b, i, j]
        for k in range(n):
            if body_subtree[k, b] != 0.0:
                for i in range(6):
                    for j in range(6):
                        Ic[k, i, j] += Ib[b, i, j]
    S = np.empty((n, 6))
    for j in range(n):
        c = joint_child[j]
        for i in range(3):
            axis = 0.0
            origin = poses[c, i, 3]
            for k in range(3):
                R_WM_ik = 0.0
                for l in range(3):
                    R_WM_ik += poses[c, i, l] * X_CM[j, l, k]
                axis += R_WM_ik * axes_M[j, k]
                origin += poses[c, i, k] * X_CM[j, k, 3]
            S[j, i] = axis
            S[j, 3 + i] = origin  # o for now; v = o x a below
        o0, o1, o2, a0, a1, a2 = S[j, 3], S[j, 4], S[j, 5], S[j, 0], S[j, 1], S[j, 2]
        S[j, 3] = o1 * a2 - o2 * a1
        S[j, 4] = o2 * a0 - o0 * a2
        S[j, 5] = o0 * a1 - o1 * a0
    return S, Ic, attached


@jit
def point_jacobian(S, pose, p_B, moving):
    """6 x (6+n) map from ``nu`` to ``[v_P; w]`` in B of a point P fixed in a body, from the joint axes.

    ``S`` (n, 6): joint axes ``[a; v]`` (Plucker at the origin,
    ``axes_and_composite_inertias``); ``pose`` ``[R | p]`` of the body;
    ``p_B`` the point in the body frame; ``moving[j]`` 1 if joint ``j``
    moves the body. Base columns ``[[1, -[p_P]^], [0, 1]]``; joint ``j``:
    ``[v_j + a_j x p_P; a_j]``. Twin of Drake's ``CalcJacobianSpatialVelocity``
    (``FreeFloatingDynamics.point_jacobian``).
    """
    n = S.shape[0]
    p = np.empty(3)
    for i in range(3):
        p[i] = pose[i, 3] + pose[i, 0] * p_B[0] + pose[i, 1] * p_B[1] + pose[i, 2] * p_B[2]
    J = np.zeros((6, 6 + n))
    for i in range(3):
        J[i, i] = 1.0
        J[3 + i, 3 + i] = 1.0
    J[0, 4], J[0, 5], J[1, 3] = p[2], -p[1], -p[2]
    J[1, 5], J[2, 3], J[2, 4] = p[0], p[1], -p[0]
    for j in range(n):
        if moving[j] != 0.0:
            a0, a1, a2 = S[j, 0], S[j, 1], S[j, 2]
            J[0, 6 + j] = S[j, 3] + a1 * p[2] - a2 * p[1]
            J[1, 6 + j] = S[j, 4] + a2 * p[0] - a0 * p[2]
            J[2, 6 + j] = S[j, 5] + a0 * p[1] - a1 * p[0]
            J[3, 6 + j], J[4, 6 + j], J[5, 6 + j] = a0, a1, a2
    return J


@jit
def body_poses(q, order, parent, q_index, X_PF, X_FM, X_MB, axis):
    """``[R | p]`` (bodies, 3, 4) in W of the bodies attached to the base, the base at the origin.

    Row by row in ``order`` (parents first): ``X_WB = X_WP X_PF X_FM X_MB``
    with ``X_WP`` the parent's pose (identity for the base, ``parent = -1``)
    and ``X_FM`` the rotation by ``q[q_index]`` about ``axis`` (Rodrigues) for
    a revolute joint, the fixed ``X_FM`` for a weld (``q_index = -1``). The
    tables are ``dynamics._BodyKinematics``'; twin of Drake's ``EvalBodyPoseInWorld``.
    """
    count = order.shape[0]
    poses = np.zeros((count, 3, 4))
    A = np.empty((3, 4))
    B = np.empty((3, 4))
    for b in order:
        # A = X_WP X_PF
        for i in range(3):
            for j in range(4):
                if parent[b] < 0:
                    A[i, j] = X_PF[b, i, j]
                else:
                    acc = poses[parent[b], i, 3] if j == 3 else 0.0
                    for k in range(3):
                        acc += poses[parent[b], i, k] * X_PF[b, k, j]
                    A[i, j] = acc
        # B = X_FM
        if q_index[b] >= 0:
            angle = q[q_index[b]]
            c, s = math.cos(angle), math.sin(angle)
            x, y, z = axis[b, 0], axis[b, 1], axis[b, 2]
            t = 1.0 - c
            B[0, 0], B[0, 1], B[0, 2] = c + x * x * t, x * y * t - z * s, x * z * t + y * s
            B[1, 0], B[1, 1], B[1, 2] = y * x * t + z * s, c + y * y * t, y * z * t - x * s
            B[2, 0], B[2, 1], B[2, 2] = z * x * t - y * s, z * y * t + x * s, c + z * z * t
            B[0, 3], B[1, 3], B[2, 3] = 0.0, 0.0, 0.0
        else:
            for i in range(3):
                for j in range(4):
                    B[i, j] = X_FM[b, i, j]
        # X_WB = A B X_MB
        for i in range(3):
            for j in range(4):
                acc = A[i, 3] if j == 3 else 0.0
                for k in range(3):
                    acc += A[i, k] * B[k, j]
                poses[b, i, j] = acc
        for i in range(3):
            row0, row1, row2, row3 = poses[b, i, 0], poses[b, i, 1], poses[b, i, 2], poses[b, i, 3]
            for j in range(4):
                acc = row3 if j == 3 else 0.0
                acc += row0 * X_MB[b, 0, j] + row1 * X_MB[b, 1, j] + row2 * X_MB[b, 2, j]
                poses[b, i, j] = acc
    return poses


@jit
def mass_matrix(S, Ic, total, phi_base, below):
    """``M(q)`` (6+n, 6+n), paper order, by composite rigid bodies (Plucker ``[w; v]`` at the base origin).

    ``M_bb = Phi^T I_total Phi``, ``M_bj = Phi^T Ic_j S_j``, ``M_jk = S_j^T Ic_k S_k``
    with ``k`` joint ``j`` or below it (``below[j, k]``), zero for joints on
    different branches; ``Phi`` (``phi_base``) maps ``[v_b; w_b]`` to the base
    twist. Twin of Drake's ``CalcMassMatrix`` (``FreeFloatingDynamics.mass_matrix``).
    """
    n = S.shape[0]
    size = 6 + n
    M = np.zeros((size, size))
    cols = np.empty((6, size))  # Phi, then S_j
    for i in range(6):
        for j in range(6):
            cols[i, j] = phi_base[i, j]
        for j in range(n):
            cols[i, 6 + j] = S[j, i]
    y = np.empty(6)
    for a in range(6):  # base block
        for i in range(6):
            acc = 0.0
            for r in range(6):
                acc += total[i, r] * cols[r, a]
            y[i] = acc
        for b in range(6):
            acc = 0.0
            for i in range(6):
                acc += cols[i, b] * y[i]
            M[b, a] = acc
    for k in range(n):
        for i in range(6):  # y = Ic_k S_k
            acc = 0.0
            for r in range(6):
                acc += Ic[k, i, r] * S[k, r]
            y[i] = acc
        for a in range(size):  # the base rows, and each joint j with k = j or below it
            if a >= 6 and below[a - 6, k] == 0.0:
                continue
            acc = 0.0
            for i in range(6):
                acc += cols[i, a] * y[i]
            M[a, 6 + k] = acc
            M[6 + k, a] = acc
    return M


@jit
def configuration_terms(q, order, parent, q_index, X_PF, X_FM, X_MB, axis, joint_child, X_CM, axes_M,
                        masses, coms, central, body_subtree, base_inertia, phi_base, below,
                        ancestors, ancestor_count, subtree, subtree_count):
    """``(poses, S, Ic, total, M, dM)`` at joint angles ``q`` in one call: ``body_poses``, then
    ``axes_and_composite_inertias`` (``total``: ``base_inertia`` plus the attached bodies'),
    ``mass_matrix`` and ``mass_matrix_derivatives``, the same operations as those four called in turn
    (their twins are its twins). Once per sample, what both observers and their estimates share;
    one call saves three calls' cost, which inside a diagram is most of a small kernel's.

    The one exception to "no calls between kernels" (module comment): the compile time of the
    four again, once per installation, for one dispatch instead of four and no Python between
    them (12.6 us alone against 12.9 us for the four and their glue; more in a whole diagram,
    benchmarks/RESULTS.md).
    """
    poses = body_poses(q, order, parent, q_index, X_PF, X_FM, X_MB, axis)
    S, Ic, attached = axes_and_composite_inertias(poses, joint_child, X_CM, axes_M, masses, coms, central,
                                                  body_subtree)
    total = base_inertia + attached
    M = mass_matrix(S, Ic, total, phi_base, below)
    dM = mass_matrix_derivatives(S, Ic, phi_base, ancestors, ancestor_count, subtree, subtree_count)
    return poses, S, Ic, total, M, dM


@jit
def stack_terms(q, order, parent, q_index, X_PF, X_FM, X_MB, axis, joint_child, X_CM, axes_M,
                masses, coms, central, body_subtree, base_inertia, phi_base, below,
                ancestors, ancestor_count, subtree, subtree_count,
                map_rows, map_points, map_moving, base_pose, solver_maps, solver_centroid, solver_rows,
                solver_cols, rcond):
    """Everything an observer stack reads at joint angles ``q``, in one call: ``configuration_terms``,
    ``centroidal_terms_arrays``, the base-joints contact maps of the points ``map_points`` (on the
    bodies of rows ``map_rows`` of the poses, -1 the base at ``base_pose``; ``point_jacobian``
    transposed), and one ``pseudo_inverse`` per solver: of map ``solver_maps[i]`` (times ``W``,
    ``centroid_contact_map``, where ``solver_centroid[i]``), rows from ``solver_rows[i]``, columns
    ``:solver_cols[i]``.

    Returns ``(M, dM, m, p_bc, I_c, I_c_inv, J_v, J_w, M_star, dI_c_inv, dJ_w, dM_star, maps,
    centroid_maps, inverses, conditions)``: ``maps`` and ``centroid_maps`` (maps, 6+n, 6), the
    pseudo-inverses one after another in ``inverses`` (solver ``i``'s, cols x rows, row-major),
    their condition numbers in ``conditions``. The same operations as those kernels called in
    turn (their twins are its twins; ``tests/test_kernels.py`` holds them equal bit for bit): one
    dispatch and no Python between them, where the kernels called one by one from a diagram cost
    more in their calls, arguments and returned arrays than in their arithmetic.
    """
    poses, S, Ic, total, M, dM = configuration_terms(
        q, order, parent, q_index, X_PF, X_FM, X_MB, axis, joint_child, X_CM, axes_M, masses, coms, central,
        body_subtree, base_inertia, phi_base, below, ancestors, ancestor_count, subtree, subtree_count)
    m, p_bc, I_c, I_c_inv, J_v, J_w, M_star, dI_c_inv, dJ_w, dM_star = centroidal_terms_arrays(M, dM)
    size = M.shape[0]
    count = map_rows.shape[0]
    maps = np.empty((count, size, 6))
    centroid_maps = np.empty((count, size, 6))
    for i in range(count):
        row = map_rows[i]
        J = point_jacobian(S, poses[row] if row >= 0 else base_pose, map_points[i], map_moving[i])
        for a in range(size):
            for c in range(6):
                maps[i, a, c] = J[c, a]
        centroid_maps[i] = centroid_contact_map(maps[i], p_bc, J_v, J_w)
    solvers = solver_maps.shape[0]
    total_size = 0
    for i in range(solvers):
        total_size += solver_cols[i] * (size - solver_rows[i])
    inverses = np.empty(total_size)
    conditions = np.empty(solvers)
    start = 0
    for i in range(solvers):
        A = centroid_maps[solver_maps[i]] if solver_centroid[i] else maps[solver_maps[i]]
        pinv, conditions[i] = pseudo_inverse(A, solver_rows[i], solver_cols[i], rcond)
        cols, rows = pinv.shape
        for a in range(cols):
            for r in range(rows):
                inverses[start + a * rows + r] = pinv[a, r]
        start += cols * rows
    return (M, dM, m, p_bc, I_c, I_c_inv, J_v, J_w, M_star, dI_c_inv, dJ_w, dM_star, maps, centroid_maps,
            inverses, conditions)


@jit
def centroidal_terms_arrays(M, dM):
    """The fields of ``CentroidalTerms`` with derivatives, from ``M`` and ``dM/dq``.

    Returns ``(m, p_bc, I_c, I_c_inv, J_v, J_w, M_star, dI_c_inv, dJ_w,
    dM_star)``; twin of ``observers.dynamics.centroidal_terms_numpy``, whose
    steps these loops follow (blocks of ``M``: ``M_tr = M[0:3, 3:6]``,
    ``M_r = M[3:6, 3:6]``, ``M_tm = M[0:3, 6:]``, ``M_rm = M[3:6, 6:]``,
    ``M_m = M[6:, 6:]``).
    """
    size = M.shape[0]
    n = size - 6
    m = M[0, 0]
    p_bc = np.empty(3)
    p_bc[0] = 0.5 * (M[1, 5] - M[2, 4]) / m
    p_bc[1] = 0.5 * (M[2, 3] - M[0, 5]) / m
    p_bc[2] = 0.5 * (M[0, 4] - M[1, 3]) / m
    I_c = np.empty((3, 3))  # M_r - M_tr^T M_tr / m
    N = np.empty((3, n))  # M_rm - M_tr^T M_tm / m
    J_v = np.empty((3, n))
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for r in range(3):
                acc += M[r, 3 + i] * M[r, 3 + j]
            I_c[i, j] = M[3 + i, 3 + j] - acc / m
        for j in range(n):
            acc = 0.0
            for r in range(3):
                acc += M[r, 3 + i] * M[r, 6 + j]
            N[i, j] = M[3 + i, 6 + j] - acc / m
            J_v[i, j] = M[i, 6 + j] / m
    # I_c^-1 by the adjugate
    c00 = I_c[1, 1] * I_c[2, 2] - I_c[1, 2] * I_c[2, 1]
    c01 = I_c[1, 2] * I_c[2, 0] - I_c[1, 0] * I_c[2, 2]
    c02 = I_c[1, 0] * I_c[2, 1] - I_c[1, 1] * I_c[2, 0]
    det = I_c[0, 0] * c00 + I_c[0, 1] * c01 + I_c[0, 2] * c02
    I_c_inv = np.empty((3, 3))
    I_c_inv[0, 0] = c00 / det
    I_c_inv[1, 0] = c01 / det
    I_c_inv[2, 0] = c02 / det
    I_c_inv[0, 1] = (I_c[0, 2] * I_c[2, 1] - I_c[0, 1] * I_c[2, 2]) / det
    I_c_inv[1, 1] = (I_c[0, 0] * I_c[2, 2] - I_c[0, 2] * I_c[2, 0]) / det
    I_c_inv[2, 1] = (I_c[0, 1] * I_c[2, 0] - I_c[0, 0] * I_c[2, 1]) / det
    I_c_inv[0, 2] = (I_c[0, 1] * I_c[1, 2] - I_c[0, 2] * I_c[1, 1]) / det
    I_c_inv[1, 2] = (I_c[0, 2] * I_c[1, 0] - I_c[0, 0] * I_c[1, 2]) / det
    I_c_inv[2, 2] = (I_c[0, 0] * I_c[1, 1] - I_c[0, 1] * I_c[1, 0]) / det
    J_w = np.zeros((3, n))  # I_c^-1 N
    for i in range(3):
        for j in range(n):
            for r in range(3):
                J_w[i, j] += I_c_inv[i, r] * N[r, j]
    M_star = np.empty((n, n))  # M_m - m J_v^T J_v - N^T J_w
    for i in range(n):
        for j in range(n):
            acc_v = 0.0
            acc_w = 0.0
            for r in range(3):
                acc_v += J_v[r, i] * J_v[r, j]
                acc_w += N[r, i] * J_w[r, j]
            M_star[i, j] = M[6 + i, 6 + j] - m * acc_v - acc_w
    dI_c_inv = np.empty((n, 3, 3))
    dJ_w = np.empty((n, 3, n))
    dM_star = np.empty((n, n, n))
    A = np.empty((3, 3))
    dI_c = np.empty((3, 3))
    T = np.empty((3, 3))
    dN = np.empty((3, n))
    B = np.empty((n, n))
    dI_J = np.empty((3, n))
    for k in range(n):
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for r in range(3):
                    acc += dM[k, r, 3 + i] * M[r, 3 + j]
                A[i, j] = acc  # dM_tr^T M_tr
        for i in range(3):
            for j in range(3):
                dI_c[i, j] = dM[k, 3 + i, 3 + j] - (A[i, j] + A[j, i]) / m
        for i in range(3):  # T = I_c^-1 dI_c
            for j in range(3):
                acc = 0.0
                for r in range(3):
                    acc += I_c_inv[i, r] * dI_c[r, j]
                T[i, j] = acc
        for i in range(3):  # d(I_c^-1) = -I_c^-1 dI_c I_c^-1
            for j in range(3):
                acc = 0.0
                for r in range(3):
                    acc += T[i, r] * I_c_inv[r, j]
                dI_c_inv[k, i, j] = -acc
        for i in range(3):  # dN = dM_rm - (dM_tr^T M_tm + M_tr^T dM_tm) / m
            for j in range(n):
                acc = 0.0
                for r in range(3):
                    acc += dM[k, r, 3 + i] * M[r, 6 + j] + M[r, 3 + i] * dM[k, r, 6 + j]
                dN[i, j] = dM[k, 3 + i, 6 + j] - acc / m
        for i in range(3):  # dJ_w = dI_c^-1 N + I_c^-1 dN;  dI_J = dI_c J_w
            for j in range(n):
                acc = 0.0
                acc_i = 0.0
                for r in range(3):
                    acc += dI_c_inv[k, i, r] * N[r, j] + I_c_inv[i, r] * dN[r, j]
                    acc_i += dI_c[i, r] * J_w[r, j]
                dJ_w[k, i, j] = acc
                dI_J[i, j] = acc_i
        for i in range(n):  # B = dM_tm^T J_v + dN^T J_w
            for j in range(n):
                acc = 0.0
                for r in range(3):
                    acc += dM[k, r, 6 + i] * J_v[r, j] + dN[r, i] * J_w[r, j]
                B[i, j] = acc
        for i in range(n):  # dM* = dM_m - (B + B^T) + J_w^T dI_c J_w
            for j in range(n):
                acc = 0.0
                for r in range(3):
                    acc += J_w[r, i] * dI_J[r, j]
                dM_star[k, i, j] = dM[k, 6 + i, 6 + j] - (B[i, j] + B[j, i]) + acc
    return m, p_bc, I_c, I_c_inv, J_v, J_w, M_star, dI_c_inv, dJ_w, dM_star


@jit
def centroid_joints_momentum(m, p_bc, I_c, J_v, J_w, M_star, dI_c_inv, dJ_w, dM_star,
                             v_b, w_b, qdot, f_b, m_b, tau):
    """The centroid-joints momentum ``p`` and its rate ``beta`` (6+n each), eqs. 19-20.

    ``p = [m v_c; h_c^r; M* qdot]`` and ``beta = [f_c - m w_b x v_c;
    m_c - w_b x h_c^r; d(M* qdot)/dt]`` without external forces, with the
    actuation transformed by ``W`` (eqs. 13-14). Twin of
    ``CentroidJointsObserver._momentum_and_rate_numpy``.
    """
    n = qdot.shape[0]
    p = np.zeros(6 + n)
    beta = np.zeros(6 + n)
    # m_c = m_b - p_bc x f_b; tau_bar = tau - J_v^T f_b - J_w^T m_c
    m_c = np.empty(3)
    _cross_into(m_c, p_bc, f_b)
    for i in range(3):
        m_c[i] = m_b[i] - m_c[i]
    # v_c = v_b + w_b x p_bc + J_v qdot; h = I_c (w_b + J_w qdot)
    v_c = np.empty(3)
    _cross_into(v_c, w_b, p_bc)
    u = np.empty(3)
    for i in range(3):
        acc_v = v_b[i] + v_c[i]
        acc_u = w_b[i]
        for j in range(n):
            acc_v += J_v[i, j] * qdot[j]
            acc_u += J_w[i, j] * qdot[j]
        v_c[i] = acc_v
        u[i] = acc_u
    h = np.zeros(3)
    for i in range(3):
        for j in range(3):
            h[i] += I_c[i, j] * u[j]
    wxv = np.empty(3)
    _cross_into(wxv, w_b, v_c)
    wxh = np.empty(3)
    _cross_into(wxh, w_b, h)
    for i in range(3):
        p[i] = m * v_c[i]
        p[3 + i] = h[i]
        beta[i] = f_b[i] - m * wxv[i]
        beta[3 + i] = m_c[i] - wxh[i]
    for k in range(n):
        acc = 0.0
        for j in range(n):
            acc += M_star[k, j] * qdot[j]
        p[6 + k] = acc
        tau_bar = tau[k]
        for i in range(3):
            tau_bar -= J_v[i, k] * f_b[i] + J_w[i, k] * m_c[i]
        # Rows of eq. 18: qdot^T dM*_k qdot, h^T dI_c^-1_k h, h^T dJ_w_k qdot, (J_w_dot^T h)_k
        Mq = 0.0
        for i in range(n):
            row = 0.0
            for j in range(n):
                row += dM_star[k, i, j] * qdot[j]
            Mq += row * qdot[i]
        Iq = 0.0
        Jq = 0.0
        Jdot_h = 0.0
        JT_wxh = 0.0
        for i in range(3):
            row = 0.0
            for j in range(3):
                row += dI_c_inv[k, i, j] * h[j]
            Iq += row * h[i]
            row = 0.0
            for j in range(n):
                row += dJ_w[k, i, j] * qdot[j]
            Jq += row * h[i]
            row = 0.0
            for j in range(n):
                row += qdot[j] * dJ_w[j, i, k]
            Jdot_h += row * h[i]
            JT_wxh += J_w[i, k] * wxh[i]
        beta[6 + k] = tau_bar + 0.5 * Mq - (Jdot_h - JT_wxh + 0.5 * Iq - Jq)
    return p, beta


@jit
def base_joints_momentum(M, dM, v_b, w_b, qdot, f_b, m_b, tau):
    """The base-joints momentum ``p = M nu`` and its rate ``beta = applied + C^T nu`` (eq. 5),
    with ``nu = [v_b; w_b; qdot]`` and ``applied = [f_b; m_b; tau]`` (stacked here: the
    observer's inputs as they come).

    ``C^T nu`` in the form that needs no bias term: with ``p = [h_t; h_r;
    h_j]`` (base momenta in B, about the base origin), the base rows are
    Euler-Poincare's ``[-w_b x h_t; -w_b x h_r - v_b x h_t]`` (B turns and
    moves with the base) and the joint rows Lagrange's
    ``nu^T (dM/dq_k) nu / 2`` (``M`` depends on the joint angles only). It
    equals ``Mdot nu - c``, the twin's form
    (``base_joints_momentum_numpy``, with Drake's bias ``c``).
    """
    size = M.shape[0]
    n = size - 6
    nu = np.empty(size)
    beta = np.empty(size)
    for i in range(3):
        nu[i], nu[3 + i] = v_b[i], w_b[i]
        beta[i], beta[3 + i] = f_b[i], m_b[i]
    for j in range(n):
        nu[6 + j], beta[6 + j] = qdot[j], tau[j]
    p = np.zeros(size)
    for a in range(size):
        acc = 0.0
        for b in range(size):
            acc += M[a, b] * nu[b]
        p[a] = acc
    v0, v1, v2, w0, w1, w2 = nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]
    t0, t1, t2, r0, r1, r2 = p[0], p[1], p[2], p[3], p[4], p[5]
    beta[0] -= w1 * t2 - w2 * t1
    beta[1] -= w2 * t0 - w0 * t2
    beta[2] -= w0 * t1 - w1 * t0
    beta[3] -= w1 * r2 - w2 * r1 + v1 * t2 - v2 * t1
    beta[4] -= w2 * r0 - w0 * r2 + v2 * t0 - v0 * t2
    beta[5] -= w0 * r1 - w1 * r0 + v0 * t1 - v1 * t0
    for k in range(n):
        acc = 0.0
        for a in range(size):
            row = 0.0
            for b in range(size):
                row += dM[k, a, b] * nu[b]
            acc += nu[a] * row
        beta[6 + k] += 0.5 * acc
    return p, beta


@jit
def pseudo_inverse(A, row0, cols, rcond):
    """Moore-Penrose pseudo-inverse of the block ``A[row0:, :cols]`` (m x p) and its condition number.

    The block is copied here (a contact map is kept whole: its estimators take
    different rows and columns of it, and a slice made outside would be copied
    twice).

    One-sided Jacobi SVD: column pairs of ``U = A V`` are rotated until
    orthogonal, then ``s_k = |U_k|``. Directions with ``s_k <= s_max rcond``
    get no weight and the condition number is then ``inf`` (as
    ``observers.momentum.wrench_estimator.pseudo_inverse_numpy``).
    """
    U = A[row0:, :cols].copy()
    m, p = U.shape
    V = np.zeros((p, p))
    for i in range(p):
        V[i, i] = 1.0
    for _ in range(60):
        rotated = False
        for i in range(p - 1):
            for j in range(i + 1, p):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for r in range(m):
                    alpha += U[r, i] * U[r, i]
                    beta += U[r, j] * U[r, j]
                    gamma += U[r, i] * U[r, j]
                if gamma == 0.0 or abs(gamma) <= 1e-15 * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = (1.0 if zeta >= 0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for r in range(m):
                    ui, uj = U[r, i], U[r, j]
                    U[r, i] = c * ui - s * uj
                    U[r, j] = s * ui + c * uj
                for r in range(p):
                    vi, vj = V[r, i], V[r, j]
                    V[r, i] = c * vi - s * vj
                    V[r, j] = s * vi + c * vj
        if not rotated:
            break
    sigma = np.empty(p)
    s_max = 0.0
    for k in range(p):
        acc = 0.0
        for r in range(m):
            acc += U[r, k] * U[r, k]
        sigma[k] = math.sqrt(acc)
        s_max = max(s_max, sigma[k])
    pinv = np.zeros((p, m))
    if not s_max > 0.0:
        return pinv, math.inf
    s_min = s_max
    kept = 0
    for k in range(p):
        if sigma[k] > s_max * rcond:
            kept += 1
            s_min = min(s_min, sigma[k])
            # V_k s_k^-1 u_k^T with u_k = U_k / s_k
            scale = 1.0 / (sigma[k] * sigma[k])
            for a in range(p):
                vk = V[a, k] * scale
                for r in range(m):
                    pinv[a, r] += vk * U[r, k]
    # Finite only when every one of the p unknowns is observed: a wide block (m < p) leaves
    # p - m of them to the minimum-norm choice, however well the rest is conditioned.
    return pinv, (s_max / s_min if kept == p else math.inf)


@jit
def centroid_contact_map(A, p_bc, J_v, J_w):
    """``W A`` for a base-joints contact map ``A`` ((6+n) x k), ``W`` of ``CentroidalTerms.force_map``.

    ``[f; m - p_bc x f; tau - J_v^T f - J_w^T (m - p_bc x f)]`` column by column.
    """
    size, cols = A.shape
    n = size - 6
    out = np.empty((size, cols))
    f = np.empty(3)
    mc = np.empty(3)
    for c in range(cols):
        for i in range(3):
            f[i] = A[i, c]
        _cross_into(mc, p_bc, f)
        for i in range(3):
            mc[i] = A[3 + i, c] - mc[i]
            out[i, c] = f[i]
            out[3 + i, c] = mc[i]
        for k in range(n):
            acc = A[6 + k, c]
            for i in range(3):
                acc -= J_v[i, k] * f[i] + J_w[i, k] * mc[i]
            out[6 + k, c] = acc
    return out


@jit
def wrench_estimate(solver, r, row0, quat, out):
    """``[f; m]`` in B and in W from a least-squares solver and residuals into ``out[0:12]``; ``ok``.

    ``solver`` (6 or 3 x rows) times ``r[row0:]`` is the wrench in B (a pure
    force when it has 3 rows: ``m = 0``); ``quat`` (``[w, x, y, z]`` of
    ``R_WB``, normalized here) rotates it to W. Returns False, with ``out``
    untouched, when ``r`` or ``quat`` is not finite or ``quat`` is zero.
    ``out`` is the caller's (the estimate it stacks: one array, no copies).
    Twin of ``WrenchEstimator._wrenches_numpy``.
    """
    total = 0.0
    for i in range(r.shape[0]):
        total += r[i] * r[i]
    norm2 = quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3]
    if not (math.isfinite(total) and math.isfinite(norm2) and norm2 > 0.0):
        for i in range(r.shape[0]):  # a large finite residual may overflow the sum of squares
            if not math.isfinite(r[i]):
                return False
        for i in range(4):
            if not math.isfinite(quat[i]):
                return False
        if not norm2 > 0.0:
            return False
    for a in range(6):
        out[a] = 0.0
    for a in range(solver.shape[0]):
        acc = 0.0
        for i in range(solver.shape[1]):
            acc += solver[a, i] * r[row0 + i]
        out[a] = acc
    s = 1.0 / math.sqrt(norm2)
    w, x, y, z = quat[0] * s, quat[1] * s, quat[2] * s, quat[3] * s
    R00, R01, R02 = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    R10, R11, R12 = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    R20, R21, R22 = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    for o in (0, 3):
        a, b, c = out[o], out[o + 1], out[o + 2]
        out[6 + o] = R00 * a + R01 * b + R02 * c
        out[7 + o] = R10 * a + R11 * b + R12 * c
        out[8 + o] = R20 * a + R21 * b + R22 * c
    return True


@jit
def _take_if_finite(sample, last):
    """``last[:] = sample`` if every entry of ``sample`` is finite; whether it was (a filter's
    input sample: a non-finite one is not used, the last finite one stands in)."""
    for i in range(sample.shape[0]):
        if not math.isfinite(sample[i]):
            return False
    for i in range(sample.shape[0]):
        last[i] = sample[i]
    return True


@jit
def mekf_propagate(q, b, P, gyro, w_measured, dt, white_variance, walk_variance, finish, attitude_covariance):
    """The attitude MEKF's prediction over one step, in place; True if ``w_measured`` is finite.

    ``gyro`` (3) becomes ``w_measured`` when that is finite (else it is the
    last finite sample, which stands in); with ``w = gyro - b``, ``q`` (4)
    becomes ``q (x) exp(w dt / 2)`` and ``P`` (36, row-major 6 x 6)
    ``Phi P Phi^T + Q`` of ``attitude_mekf._prediction`` (the closed form,
    written out again here). With ``finish`` (no star-tracker update follows)
    ``q`` is normalized, ``P`` symmetrized and ``attitude_covariance`` (9) set
    to its 3 x 3 block. Twin of ``attitude_mekf.mekf_propagate_numpy``.
    """
    ok = _take_if_finite(w_measured, gyro)
    x, y, z = gyro[0] - b[0], gyro[1] - b[1], gyro[2] - b[2]
    xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
    s = xx + yy + zz
    h2, h3, t3 = dt * dt / 2, dt**3 / 6, dt**3 / 3
    a, c, d = 1.0 - s * h2, dt - s * h3, s * h3 - dt
    k, e = white_variance * t3, white_variance * dt + (white_variance * s + walk_variance) * t3
    g, u = -walk_variance * h2, walk_variance * dt
    Phi = np.zeros((6, 6))
    Phi[0, 0], Phi[0, 1], Phi[0, 2] = a + h2 * xx, h2 * xy + c * z, h2 * xz - c * y
    Phi[0, 3], Phi[0, 4], Phi[0, 5] = d - h3 * xx, -h2 * z - h3 * xy, h2 * y - h3 * xz
    Phi[1, 0], Phi[1, 1], Phi[1, 2] = h2 * xy - c * z, a + h2 * yy, h2 * yz + c * x
    Phi[1, 3], Phi[1, 4], Phi[1, 5] = h2 * z - h3 * xy, d - h3 * yy, -h2 * x - h3 * yz
    Phi[2, 0], Phi[2, 1], Phi[2, 2] = h2 * xz + c * y, h2 * yz - c * x, a + h2 * zz
    Phi[2, 3], Phi[2, 4], Phi[2, 5] = -h2 * y - h3 * xz, h2 * x - h3 * yz, d - h3 * zz
    Phi[3, 3], Phi[4, 4], Phi[5, 5] = 1.0, 1.0, 1.0
    Q = np.zeros((6, 6))
    Q[0, 0], Q[0, 1], Q[0, 2] = e - k * xx, -k * xy, -k * xz
    Q[1, 0], Q[1, 1], Q[1, 2] = -k * xy, e - k * yy, -k * yz
    Q[2, 0], Q[2, 1], Q[2, 2] = -k * xz, -k * yz, e - k * zz
    for i in range(3):
        Q[i, 3 + i] = g
        Q[3 + i, i] = g
        Q[3 + i, 3 + i] = u
    # q (x) exp(theta / 2), theta = w dt (quaternions._rotation_quaternion and _multiply)
    tx, ty, tz = x * dt, y * dt, z * dt
    angle = math.sqrt(tx * tx + ty * ty + tz * tz)
    if angle < 1e-12:
        w2, x2, y2, z2 = 1.0, 0.5 * tx, 0.5 * ty, 0.5 * tz
        n2 = math.sqrt(w2 * w2 + x2 * x2 + y2 * y2 + z2 * z2)
        w2, x2, y2, z2 = w2 / n2, x2 / n2, y2 / n2, z2 / n2
    else:
        sh = math.sin(angle / 2)
        w2, x2, y2, z2 = math.cos(angle / 2), sh * tx / angle, sh * ty / angle, sh * tz / angle
    w1, x1, y1, z1 = q[0], q[1], q[2], q[3]
    qw = w1 * w2 - (x1 * x2 + y1 * y2 + z1 * z2)
    qx = w1 * x2 + w2 * x1 + (y1 * z2 - z1 * y2)
    qy = w1 * y2 + w2 * y1 + (z1 * x2 - x1 * z2)
    qz = w1 * z2 + w2 * z1 + (x1 * y2 - y1 * x2)
    if finish:
        norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        if norm == 0.0:
            qw = qx = qy = qz = math.nan
        else:
            qw, qx, qy, qz = qw / norm, qx / norm, qy / norm, qz / norm
    q[0], q[1], q[2], q[3] = qw, qx, qy, qz
    # P <- Phi P Phi^T + Q
    T = np.empty((6, 6))
    for i in range(6):
        for j in range(6):
            acc = 0.0
            for l in range(6):
                acc += Phi[i, l] * P[6 * l + j]
            T[i, j] = acc
    R = np.empty((6, 6))
    for i in range(6):
        for j in range(6):
            acc = 0.0
            for l in range(6):
                acc += T[i, l] * Phi[j, l]
            R[i, j] = acc + Q[i, j]
    for i in range(6):
        for j in range(6):
            P[6 * i + j] = 0.5 * (R[i, j] + R[j, i]) if finish else R[i, j]
    if finish:
        for i in range(3):
            for j in range(3):
                attitude_covariance[3 * i + j] = P[6 * i + j]
    return ok


@jit
def kalman_propagate(x, P, imu, imu_measured, table, finish, velocity, velocity_covariance):
    """The base-velocity filter's prediction over one step, in place; True if ``imu_measured`` is finite.

    ``imu`` (6: gyro, accelerometer) becomes ``imu_measured`` when that is
    finite (else it is the last finite sample, which stands in); then with
    ``w, a = imu[:3], imu[3:]`` and ``(Phi, Q, G)`` the 20 rate monomials of
    ``w`` times ``table`` (``kalman.RateDiscretization``), ``x`` (n) becomes
    ``Phi x + G a`` and ``P`` (n n, row-major) ``Phi P Phi^T + Q``. With
    ``finish`` (no camera update follows) ``P`` is symmetrized, ``velocity``
    (3) set to ``x[3:6]`` and ``velocity_covariance`` (9) to ``P``'s 3 x 3
    block there. Twin of ``base_velocity_kalman.kalman_propagate_numpy``.
    """
    ok = _take_if_finite(imu_measured, imu)
    n = x.shape[0]
    nn = n * n
    m = (table.shape[1] - 2 * nn) // n
    wx, wy, wz = imu[0], imu[1], imu[2]
    xx, xy, xz, yy, yz, zz = wx * wx, wx * wy, wx * wz, wy * wy, wy * wz, wz * wz
    monomials = np.array([1.0, wx, wy, wz, xx, xy, xz, yy, yz, zz, xx * wx, xx * wy, xx * wz, xy * wy,
                          xy * wz, xz * wz, yy * wy, yy * wz, yz * wz, zz * wz])
    coefficients = np.zeros(table.shape[1])
    for r in range(20):
        mr = monomials[r]
        for col in range(table.shape[1]):
            coefficients[col] += mr * table[r, col]
    x_next = np.empty(n)
    for i in range(n):
        acc = 0.0
        for l in range(n):
            acc += coefficients[n * i + l] * x[l]
        for l in range(m):
            acc += coefficients[2 * nn + m * i + l] * imu[3 + l]
        x_next[i] = acc
    T = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for l in range(n):
                acc += coefficients[n * i + l] * P[n * l + j]
            T[i, j] = acc
    R = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for l in range(n):
                acc += T[i, l] * coefficients[n * j + l]
            R[i, j] = acc + coefficients[nn + n * i + j]
    for i in range(n):
        x[i] = x_next[i]
        for j in range(n):
            P[n * i + j] = 0.5 * (R[i, j] + R[j, i]) if finish else R[i, j]
    if finish:
        for i in range(3):
            velocity[i] = x[3 + i]
            for j in range(3):
                velocity_covariance[3 * i + j] = P[n * (3 + i) + 3 + j]
    return ok


@jit
def finite_vector(u):
    """True if every entry of the vector ``u`` is finite; twin: ``health.finite(u)``."""
    for i in range(u.shape[0]):
        if not math.isfinite(u[i]):
            return False
    return True


@jit
def observer_inputs_finite(q, qdot, w_b, v_b, tau, f_b, m_b):
    """True if every entry of an observer's seven inputs is finite; twin:
    ``health.finite(np.concatenate(inputs))``."""
    return (finite_vector(q) and finite_vector(qdot) and finite_vector(w_b) and finite_vector(v_b)
            and finite_vector(tau) and finite_vector(f_b) and finite_vector(m_b))


@jit
def latch_sample(xd, r, x):
    """A sampled observer's usual update at ``t_k`` (its discrete state ``xd`` =
    ``[x_k; held residual; offset of x; recovering]``, written in place): the residual of the
    sample that ends held, ``x_k = x + offset``. Twin: ``MomentumObserver._on_sample``'s numpy lines."""
    m = r.shape[0]
    for i in range(m):
        xd[m + i] = r[i]
        xd[i] = x[i] + xd[2 * m + i]


@jit
def sampled_residual(p, beta, K, x_k, r, rate):
    """A sampled observer's residual and integrator rate for the sample: ``r = K (p - x_k)`` and
    ``rate = beta + r`` (eqs. 6, 21), into ``r`` and ``rate``; False, with both untouched, if
    ``p`` or ``beta`` is not finite (``x_k``: the first ``len(p)`` entries are read).
    Twin: ``MomentumObserver._calc_sample``'s numpy lines."""
    if not (finite_vector(p) and finite_vector(beta)):
        return False
    for i in range(p.shape[0]):
        r[i] = K[i] * (p[i] - x_k[i])
        rate[i] = beta[i] + r[i]
    return True


@jit
def _closest_in_leaf(x0, x1, x2, k, best, best_face, a, e1, e2, normals, d00, d01, d11, d33, inv_den, centroids,
                     face_radius, leaf_faces, slack):
    """``closest_faces``' search of leaf ``k`` for point ``x``: the best (squared distance, face) so far."""
    for c in range(leaf_faces.shape[1]):
        f = leaf_faces[k, c]
        if f < 0:
            break
        h0, h1, h2 = x0 - centroids[f, 0], x1 - centroids[f, 1], x2 - centroids[f, 2]
        if best_face >= 0 and math.sqrt(h0 * h0 + h1 * h1 + h2 * h2) - face_radius[f] > math.sqrt(best) + slack:
            continue
        w0, w1, w2 = x0 - a[f, 0], x1 - a[f, 1], x2 - a[f, 2]
        pe1 = w0 * e1[f, 0] + w1 * e1[f, 1] + w2 * e1[f, 2]
        pe2 = w0 * e2[f, 0] + w1 * e2[f, 1] + w2 * e2[f, 2]
        ww = w0 * w0 + w1 * w1 + w2 * w2
        s = (d11[f] * pe1 - d01[f] * pe2) * inv_den[f]
        t = (d00[f] * pe2 - d01[f] * pe1) * inv_den[f]
        if s >= 0 and t >= 0 and s + t <= 1:
            wn = w0 * normals[f, 0] + w1 * normals[f, 1] + w2 * normals[f, 2]
            value = wn * wn
        else:
            s1 = min(max(pe1 / d00[f], 0.0), 1.0)
            value = ww - 2 * s1 * pe1 + s1 * s1 * d00[f]
            t2 = min(max(pe2 / d11[f], 0.0), 1.0)
            value = min(value, ww - 2 * t2 * pe2 + t2 * t2 * d11[f])
            b3 = pe2 - pe1 - d01[f] + d00[f]
            s3 = min(max(b3 / d33[f], 0.0), 1.0)
            value = min(value, ww - 2 * pe1 + d00[f] - 2 * s3 * b3 + s3 * s3 * d33[f])
        if value < best or (value == best and f < best_face):
            best, best_face = value, f
    return best, best_face


@jit
def closest_faces(p, a, e1, e2, normals, d00, d01, d11, d33, inv_den, centroids, face_radius,
                  leaf_faces, leaf_centres, leaf_radius, node_leaves, node_centres, node_radius, slack):
    """Per point of ``p`` (N x 3), the face of a triangle mesh closest to it (the face arrays of
    ``observers.contacts.geometry.TriangleMesh``; its leaves of faces and nodes of leaves, with
    their bounding spheres).

    Branch and bound: the node whose sphere is nearest first, and in it the nearest leaf; then
    every other leaf and node whose sphere comes within the best face so far (plus ``slack``, the
    rounding of the squared distances), each face skipped when its own sphere is farther. No face
    that could be closest, or tie, is skipped, so the answer does not depend on the order. Each
    face's value is the reference's (``geometry._closest_faces_numpy``): the squared distance to
    its plane where the point projects inside it, else to its nearest edge; ties go to the lowest
    face index."""
    n = p.shape[0]
    nodes = node_centres.shape[0]
    out = np.empty(n, np.int64)
    lower = np.empty(nodes)
    for i in range(n):
        x0, x1, x2 = p[i, 0], p[i, 1], p[i, 2]
        nearest = 0
        for k in range(nodes):
            g0, g1, g2 = x0 - node_centres[k, 0], x1 - node_centres[k, 1], x2 - node_centres[k, 2]
            lower[k] = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2) - node_radius[k]
            if lower[k] < lower[nearest]:
                nearest = k
        best, best_face = _closest_in_node(x0, x1, x2, nearest, math.inf, -1, a, e1, e2, normals, d00, d01, d11,
                                           d33, inv_den, centroids, face_radius, leaf_faces, leaf_centres,
                                           leaf_radius, node_leaves, slack)
        for k in range(nodes):
            if k != nearest and lower[k] <= math.sqrt(best) + slack:
                best, best_face = _closest_in_node(x0, x1, x2, k, best, best_face, a, e1, e2, normals, d00, d01,
                                                   d11, d33, inv_den, centroids, face_radius, leaf_faces,
                                                   leaf_centres, leaf_radius, node_leaves, slack)
        out[i] = best_face
    return out


@jit
def _closest_in_node(x0, x1, x2, node, best, best_face, a, e1, e2, normals, d00, d01, d11, d33, inv_den,
                     centroids, face_radius, leaf_faces, leaf_centres, leaf_radius, node_leaves, slack):
    """``closest_faces``' search of one node: its nearest leaf first, then those within the best."""
    size = node_leaves.shape[1]
    lower = np.empty(size)
    nearest = -1
    for c in range(size):
        k = node_leaves[node, c]
        if k < 0:
            lower[c] = math.inf
            continue
        g0, g1, g2 = x0 - leaf_centres[k, 0], x1 - leaf_centres[k, 1], x2 - leaf_centres[k, 2]
        lower[c] = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2) - leaf_radius[k]
        if nearest < 0 or lower[c] < lower[nearest]:
            nearest = c
    if best_face < 0 or lower[nearest] <= math.sqrt(best) + slack:
        best, best_face = _closest_in_leaf(x0, x1, x2, node_leaves[node, nearest], best, best_face, a, e1, e2,
                                           normals, d00, d01, d11, d33, inv_den, centroids, face_radius,
                                           leaf_faces, slack)
    for c in range(size):
        if c != nearest and node_leaves[node, c] >= 0 and lower[c] <= math.sqrt(best) + slack:
            best, best_face = _closest_in_leaf(x0, x1, x2, node_leaves[node, c], best, best_face, a, e1, e2,
                                               normals, d00, d01, d11, d33, inv_den, centroids, face_radius,
                                               leaf_faces, slack)
    return best, best_face


@jit
def on_faces(p, face, a, e1, e2, d00, d01, d11, d33, inv_den, normals, corners, edge_normals, vertex_normals, closed):
    """``geometry._on_face`` in one compiled call (the same arithmetic, point by point): the closest
    points of faces ``face`` to ``p`` (N x 3), the distances, and for a closed mesh the pseudonormal
    of the feature each lies on (else the face normals)."""
    n = p.shape[0]
    points = np.empty((n, 3))
    distance = np.empty(n)
    normal = np.empty((n, 3))
    c = np.empty((4, 3))
    for i in range(n):
        f = face[i]
        w0, w1, w2 = p[i, 0] - a[f, 0], p[i, 1] - a[f, 1], p[i, 2] - a[f, 2]
        we1 = w0 * e1[f, 0] + w1 * e1[f, 1] + w2 * e1[f, 2]
        we2 = w0 * e2[f, 0] + w1 * e2[f, 1] + w2 * e2[f, 2]
        s = (d11[f] * we1 - d01[f] * we2) * inv_den[f]
        t = (d00[f] * we2 - d01[f] * we1) * inv_den[f]
        interior = s >= 0 and t >= 0 and s + t <= 1
        e30, e31, e32 = e2[f, 0] - e1[f, 0], e2[f, 1] - e1[f, 1], e2[f, 2] - e1[f, 2]
        u0 = min(max(we1 / d00[f], 0.0), 1.0)
        u1 = min(max(we2 / d11[f], 0.0), 1.0)
        u2 = min(max(((w0 - e1[f, 0]) * e30 + (w1 - e1[f, 1]) * e31 + (w2 - e1[f, 2]) * e32) / d33[f], 0.0), 1.0)
        for k in range(3):
            e3k = e2[f, k] - e1[f, k]
            c[0, k] = a[f, k] + s * e1[f, k] + t * e2[f, k]
            c[1, k] = a[f, k] + u0 * e1[f, k]
            c[2, k] = a[f, k] + u1 * e2[f, k]
            c[3, k] = a[f, k] + e1[f, k] + u2 * e3k
        pick, best = 0, math.inf
        for j in range(4):
            if j == 0 and not interior:
                continue
            g0, g1, g2 = p[i, 0] - c[j, 0], p[i, 1] - c[j, 1], p[i, 2] - c[j, 2]
            gap = g0 * g0 + g1 * g1 + g2 * g2
            if gap < best:
                pick, best = j, gap
        for k in range(3):
            points[i, k] = c[pick, k]
        g0, g1, g2 = p[i, 0] - points[i, 0], p[i, 1] - points[i, 1], p[i, 2] - points[i, 2]
        distance[i] = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
        for k in range(3):
            normal[i, k] = normals[f, k]
        if closed and pick > 0:
            # edges v0v1 (edge normal 0), v0v2 (2), v1v2 (1) by their parameter from their first vertex
            u = u0 if pick == 1 else u1 if pick == 2 else u2
            edge = 0 if pick == 1 else 2 if pick == 2 else 1
            start = 0 if pick != 3 else 1
            end = 1 if pick == 1 else 2
            for k in range(3):
                if 0 < u < 1:
                    normal[i, k] = edge_normals[f, edge, k]
                elif u == 0:
                    normal[i, k] = vertex_normals[corners[f, start], k]
                elif u == 1:
                    normal[i, k] = vertex_normals[corners[f, end], k]
    return points, distance, normal
