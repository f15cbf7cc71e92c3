"""Compiled surface search of one body for contact isolation (``ContactLocator._refine``).

A body's surface search (Gauss-Newton with variable projection from a few
dozen seeds, then a pattern search along burial edges) works on arrays of
tens of points: numpy spends its time dispatching the ~40 small calls of
each iteration, not on the arithmetic. ``refine`` does the same search in
one compiled call for bodies whose shapes, and those of the shapes that can
cover them, are primitives (sphere, cylinder, capsule, box); a body that has
or touches a mesh keeps the numpy search.

The twin, the reference, is ``ContactLocator._refine`` with ``_polish``
(numpy, in ``observers.contacts.isolation``); ``tests/test_isolation_kernels.py``
holds them equal to 1e-12 (points, forces, chi2). Both follow the same steps
in the same order, so the decisions (a step kept when it lowers chi2) are
the same; only the round-off of the sums differs. Compiled with
``observers.kernels.jit`` and used where ``observers.kernels.compiled()``.

Two contacts at once (``ContactLocator.isolate_pair``), kernel and twin:
``pair_grid_chi2`` (the grid seeds' chi2; ``ContactLocator._pair_grid_chi2``'s
numpy), ``pair_line_fits`` (the line seeds' pure-force fits; ``pure_force_fits``
in ``_pair_line_fits``; it skips fits that a lower bound shows are not among the
best, and makes the others with the same arithmetic as before, bit for bit),
``pair_descent`` (``_pair_steps``) and ``pair_sigmas`` (``_pair_sigmas``).

Shapes as arrays (``primitive_shapes``): a kind code (``KINDS``), the
parameters ``(radius, length, size_x, size_y, size_z)`` and the pose of the
geometry frame (``R``, ``p``) in the link frame (the body's own shapes) or
in the base frame (the shapes that can cover it, with the index of the
body's own shape they are, or -1 for another body's).
"""

from __future__ import annotations

import math

import numpy as np

from observers.kernels import jit

KINDS = {"sphere": 0, "cylinder": 1, "capsule": 2, "box": 3}


def primitive_shapes(shapes):
    """(kinds, parameters) of ``geometry.Shape``s, or None if one of them is not a primitive."""
    kinds = np.empty(len(shapes), np.int64)
    parameters = np.zeros((len(shapes), 5))
    for k, shape in enumerate(shapes):
        if shape.kind not in KINDS:
            return None
        kinds[k] = KINDS[shape.kind]
        parameters[k, :2] = shape.radius, shape.length
        parameters[k, 2:] = shape.size
    return kinds, parameters


@jit
def _unit_xy(x, y):
    rho = math.hypot(x, y)
    if rho < 1e-12:
        return 1.0, 0.0
    d = max(rho, 1e-300)
    return x / d, y / d


@jit
def _closest(x, kind, par, g, n):
    """``geometry.closest_surface_point`` of one point ``x`` (in G) into ``g``, ``n``."""
    if kind == 0:  # sphere
        norm = math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
        if norm < 1e-12:
            n[0], n[1], n[2] = 0.0, 0.0, 1.0
        else:
            d = max(norm, 1e-300)
            n[0], n[1], n[2] = x[0] / d, x[1] / d, x[2] / d
        for k in range(3):
            g[k] = par[0] * n[k]
    elif kind == 2:  # capsule
        half = par[1] / 2
        z = min(max(x[2], -half), half)
        w0, w1, w2 = x[0], x[1], x[2] - z
        norm = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        if norm < 1e-12:
            u0, u1 = _unit_xy(x[0], x[1])
            n[0], n[1], n[2] = u0, u1, 0.0
        else:
            d = max(norm, 1e-300)
            n[0], n[1], n[2] = w0 / d, w1 / d, w2 / d
        g[0], g[1], g[2] = par[0] * n[0], par[0] * n[1], z + par[0] * n[2]
    elif kind == 1:  # cylinder
        r, half = par[0], par[1] / 2
        u0, u1 = _unit_xy(x[0], x[1])
        rho = math.hypot(x[0], x[1])
        s0, s1, s2 = r * u0, r * u1, min(max(x[2], -half), half)
        sign = 1.0 if x[2] >= 0 else -1.0
        c = min(rho, r)
        c0, c1, c2 = c * u0, c * u1, sign * half
        dc = math.sqrt((x[0] - c0) ** 2 + (x[1] - c1) ** 2 + (x[2] - c2) ** 2)
        ds = math.sqrt((x[0] - s0) ** 2 + (x[1] - s1) ** 2 + (x[2] - s2) ** 2)
        if dc < ds:
            g[0], g[1], g[2] = c0, c1, c2
            n[0], n[1], n[2] = 0.0, 0.0, sign
        else:
            g[0], g[1], g[2] = s0, s1, s2
            n[0], n[1], n[2] = u0, u1, 0.0
    else:  # box
        best = np.inf
        inside = np.empty(3)
        for k in range(3):
            h = par[2 + k] / 2
            inside[k] = min(max(x[k], -h), h)
        q = np.empty(3)
        for k in range(3):
            for sign in (-1.0, 1.0):
                q[:] = inside
                q[k] = sign * (par[2 + k] / 2)
                d = math.sqrt((x[0] - q[0]) ** 2 + (x[1] - q[1]) ** 2 + (x[2] - q[2]) ** 2)
                if d < best:
                    best = d
                    g[:] = q
                    n[0], n[1], n[2] = 0.0, 0.0, 0.0
                    n[k] = sign


@jit
def _signed_distance(x, kind, par):
    """``geometry.signed_distance`` of one point ``x`` (in G) to a primitive."""
    if kind == 0:
        return math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]) - par[0]
    if kind == 1:
        dr = math.hypot(x[0], x[1]) - par[0]
        dz = abs(x[2]) - par[1] / 2
        return min(max(dr, dz), 0.0) + math.hypot(max(dr, 0.0), max(dz, 0.0))
    if kind == 2:
        half = par[1] / 2
        z = min(max(x[2], -half), half)
        w2 = x[2] - z
        return math.sqrt(x[0] * x[0] + x[1] * x[1] + w2 * w2) - par[0]
    d0, d1, d2 = abs(x[0]) - par[2] / 2, abs(x[1]) - par[3] / 2, abs(x[2]) - par[4] / 2
    a0, a1, a2 = max(d0, 0.0), max(d1, 0.0), max(d2, 0.0)
    return math.sqrt(a0 * a0 + a1 * a1 + a2 * a2) + min(max(d0, max(d1, d2)), 0.0)


@jit
def _project(x_L, kinds, pars, R_LG, p_LG, g_out, n_out):
    """``ContactLocator._project`` of one point (body frame): closest point, normal, shape id."""
    best = np.inf
    shape = 0
    y = np.empty(3)
    g = np.empty(3)
    n = np.empty(3)
    gl = np.empty(3)
    nl = np.empty(3)
    for s in range(len(kinds)):
        for j in range(3):
            y[j] = (x_L[0] - p_LG[s, 0]) * R_LG[s, 0, j] + (x_L[1] - p_LG[s, 1]) * R_LG[s, 1, j] + \
                (x_L[2] - p_LG[s, 2]) * R_LG[s, 2, j]
        _closest(y, kinds[s], pars[s], g, n)
        d2 = 0.0
        for j in range(3):
            gl[j] = R_LG[s, j, 0] * g[0] + R_LG[s, j, 1] * g[1] + R_LG[s, j, 2] * g[2] + p_LG[s, j]
            nl[j] = R_LG[s, j, 0] * n[0] + R_LG[s, j, 1] * n[1] + R_LG[s, j, 2] * n[2]
            d2 += (gl[j] - x_L[j]) ** 2
        d = math.sqrt(d2)
        if s == 0 or d < best:
            best = d
            shape = s
            g_out[:] = gl
            n_out[:] = nl
    return shape


@jit
def _buried(x_L, own_shape, Ri, pi, near_own, near_kinds, near_pars, near_R, near_p, tolerance):
    """``ContactLocator._buried`` of one point of the body (body frame) with its shape id."""
    x = np.empty(3)
    for j in range(3):
        x[j] = Ri[j, 0] * x_L[0] + Ri[j, 1] * x_L[1] + Ri[j, 2] * x_L[2] + pi[j]
    y = np.empty(3)
    for s in range(len(near_kinds)):
        if near_own[s] >= 0 and near_own[s] == own_shape:
            continue
        for j in range(3):
            y[j] = (x[0] - near_p[s, 0]) * near_R[s, 0, j] + (x[1] - near_p[s, 1]) * near_R[s, 1, j] + \
                (x[2] - near_p[s, 2]) * near_R[s, 2, j]
        if _signed_distance(y, near_kinds[s], near_pars[s]) < tolerance:
            return True
    return False


@jit
def _solve3(G, b, x):
    """``x = G^-1 b`` (3 x 3) by LU with partial pivoting, as LAPACK's gesv."""
    a = G.copy()
    y = b.copy()
    for c in range(3):
        p = c
        for k in range(c + 1, 3):
            if abs(a[k, c]) > abs(a[p, c]):
                p = k
        if p != c:
            for j in range(3):
                a[c, j], a[p, j] = a[p, j], a[c, j]
            y[c], y[p] = y[p], y[c]
        for k in range(c + 1, 3):
            l = a[k, c] / a[c, c]
            for j in range(c + 1, 3):
                a[k, j] -= l * a[c, j]
            y[k] -= l * y[c]
    for c in range(2, -1, -1):
        s = y[c]
        for j in range(c + 1, 3):
            s -= a[c, j] * x[j]
        x[c] = s / a[c, c]


@jit
def _normal_equations(A, r, G, g):
    """``G = A' A`` and ``g = A' r`` for the first ``len(g)`` columns of ``A``."""
    m = len(r)
    for a in range(len(g)):
        for b in range(len(g)):
            s = 0.0
            for k in range(m):
                s += A[k, a] * A[k, b]
            G[a, b] = s
        s = 0.0
        for k in range(m):
            s += A[k, a] * r[k]
        g[a] = s


@jit
def _fit(Af, Am, r, D, N, A, G, f, e):
    """``ContactLocator._fit`` at one point ``D`` (from the body origin, in B), normal ``N`` (in B):
    fills the force map ``A``, its normal matrix ``G``, the force ``f`` and the error ``e``; returns chi2."""
    m = len(r)
    for i in range(m):
        A[i, 0] = Af[i, 0] + (Am[i, 1] * D[2] - Am[i, 2] * D[1])
        A[i, 1] = Af[i, 1] + (-Am[i, 0] * D[2] + Am[i, 2] * D[0])
        A[i, 2] = Af[i, 2] + (Am[i, 0] * D[1] - Am[i, 1] * D[0])
    g = np.zeros(3)
    _normal_equations(A, r, G, g)
    ridge = 1e-12 + 1e-12 * (G[0, 0] + G[1, 1] + G[2, 2])
    for a in range(3):
        G[a, a] += ridge
    _solve3(G, g, f)
    pull = f[0] * N[0] + f[1] * N[1] + f[2] * N[2]
    if pull > 0:  # the constrained optimum has the force in the tangent plane
        y = np.empty(3)
        _solve3(G, N, y)
        step = pull / (N[0] * y[0] + N[1] * y[1] + N[2] * y[2])
        for a in range(3):
            f[a] -= step * y[a]
    chi2 = 0.0
    for k in range(m):
        e[k] = A[k, 0] * f[0] + A[k, 1] * f[1] + A[k, 2] * f[2] - r[k]
        chi2 += e[k] * e[k]
    return chi2


@jit
def _tangents(n, t1, t2):
    """``isolation._tangents`` of one normal."""
    if abs(n[0]) < 0.9:
        a0, a1, a2 = 1.0, 0.0, 0.0
    else:
        a0, a1, a2 = 0.0, 1.0, 0.0
    s = a0 * n[0] + a1 * n[1] + a2 * n[2]
    t1[0], t1[1], t1[2] = a0 - s * n[0], a1 - s * n[1], a2 - s * n[2]
    norm = math.sqrt(t1[0] * t1[0] + t1[1] * t1[1] + t1[2] * t1[2])
    for k in range(3):
        t1[k] /= norm
    t2[0] = n[1] * t1[2] - n[2] * t1[1]
    t2[1] = n[2] * t1[0] - n[0] * t1[2]
    t2[2] = n[0] * t1[1] - n[1] * t1[0]


@jit
def _jacobian(Am, Ri, normal, f, A, G, J, t1, t2):
    """``ContactLocator._surface_jacobian`` at one point: ``J`` (m x 2) and the tangents."""
    m = Am.shape[0]
    _tangents(normal, t1, t2)
    tB = np.empty(3)
    c = np.empty(3)
    for col in range(2):
        t = t1 if col == 0 else t2
        for j in range(3):
            tB[j] = t[0] * Ri[j, 0] + t[1] * Ri[j, 1] + t[2] * Ri[j, 2]
        c[0] = tB[1] * f[2] - tB[2] * f[1]
        c[1] = tB[2] * f[0] - tB[0] * f[2]
        c[2] = tB[0] * f[1] - tB[1] * f[0]
        for k in range(m):
            J[k, col] = c[0] * Am[k, 0] + c[1] * Am[k, 1] + c[2] * Am[k, 2]
    # less what a change of force explains: J -= A G^-1 A' J
    b = np.empty(3)
    x = np.empty(3)
    X = np.empty((3, 2))
    for col in range(2):
        for a in range(3):
            s = 0.0
            for k in range(m):
                s += A[k, a] * J[k, col]
            b[a] = s
        _solve3(G, b, x)
        for a in range(3):
            X[a, col] = x[a]
    for k in range(m):
        for col in range(2):
            J[k, col] -= A[k, 0] * X[0, col] + A[k, 1] * X[1, col] + A[k, 2] * X[2, col]


@jit
def _point_fit(Af, Am, r, x_L, Ri, kinds, pars, R_LG, p_LG, pts, nrm, A, G, f, e, k):
    """Project ``x_L`` onto the surface and fit there, into row ``k`` of the arrays; returns (shape id, chi2)."""
    shape = _project(x_L, kinds, pars, R_LG, p_LG, pts[k], nrm[k])
    D = np.empty(3)
    N = np.empty(3)
    for j in range(3):
        D[j] = Ri[j, 0] * pts[k, 0] + Ri[j, 1] * pts[k, 1] + Ri[j, 2] * pts[k, 2]
        N[j] = Ri[j, 0] * nrm[k, 0] + Ri[j, 1] * nrm[k, 1] + Ri[j, 2] * nrm[k, 2]
    return shape, _fit(Af, Am, r, D, N, A[k], G[k], f[k], e[k])


@jit
def refine(Af, Am, r, seeds, exposed_only, Ri, pi, kinds, pars, R_LG, p_LG, near_own, near_kinds, near_pars,
           near_R, near_p, tolerance, iterations, step_limit, converged, offsets, rounds):
    """``ContactLocator._refine`` (Gauss-Newton from ``seeds``, then ``_polish`` on the seeds whose
    steps ran into a covered region) on a body of primitive shapes: returns (chi2, points, normals,
    forces, A, G), the last three at the points for their sigma (``_surface_jacobian``)."""
    n, m = len(seeds), len(r)
    pts, nrm = np.empty((n, 3)), np.empty((n, 3))
    A, G = np.empty((n, m, 3)), np.empty((n, 3, 3))
    f, e = np.empty((n, 3)), np.empty((n, m))
    ids = np.empty(n, np.int64)
    chi2 = np.empty(n)
    for k in range(n):
        ids[k], chi2[k] = _point_fit(Af, Am, r, seeds[k], Ri, kinds, pars, R_LG, p_LG, pts, nrm, A, G, f, e, k)
        if exposed_only[k] and _buried(pts[k], ids[k], Ri, pi, near_own, near_kinds, near_pars, near_R, near_p,
                                       tolerance):
            chi2[k] = np.inf
    touched = np.zeros(n, np.bool_)
    # trial arrays (one point)
    tp, tn = np.empty((1, 3)), np.empty((1, 3))
    tA, tG = np.empty((1, m, 3)), np.empty((1, 3, 3))
    tf, te = np.empty((1, 3)), np.empty((1, m))
    J = np.empty((m, 2))
    t1, t2 = np.empty(3), np.empty(3)
    step = np.empty((n, 3))
    x = np.empty(3)
    gain = np.empty(n)
    improved = np.empty(n, np.bool_)
    for _ in range(iterations):
        for k in range(n):
            _jacobian(Am, Ri, nrm[k], f[k], A[k], G[k], J, t1, t2)
            h00, h01, h11 = 0.0, 0.0, 0.0
            b0, b1 = 0.0, 0.0
            for i in range(m):
                h00 += J[i, 0] * J[i, 0]
                h01 += J[i, 0] * J[i, 1]
                h11 += J[i, 1] * J[i, 1]
                b0 += J[i, 0] * e[k, i]
                b1 += J[i, 1] * e[k, i]
            trace = h00 + h11
            a00 = h00 + 1e-9 * trace + 1e-18
            a11 = h11 + 1e-9 * trace + 1e-18
            a01 = h01 + 1e-18
            # 2 x 2 solve by LU with partial pivoting (gesv)
            if abs(a01) > abs(a00):
                l = a00 / a01
                u11 = a01 - l * a11
                d1 = (b0 - l * b1) / u11
                d0 = (b1 - a11 * d1) / a01
            else:
                l = a01 / a00
                u11 = a11 - l * a01
                d1 = (b1 - l * b0) / u11
                d0 = (b0 - a01 * d1) / a00
            d0, d1 = -d0, -d1
            norm = math.sqrt(d0 * d0 + d1 * d1)
            scale = min(1.0, step_limit / max(norm, 1e-300))
            d0, d1 = d0 * scale, d1 * scale
            for j in range(3):
                step[k, j] = d0 * t1[j] + d1 * t2[j]
            gain[k] = 0.0
            improved[k] = False
        for attempt in range(2):
            s = 1.0 if attempt == 0 else 0.25
            for k in range(n):
                for j in range(3):
                    x[j] = pts[k, j] + s * step[k, j]
                shape, c = _point_fit(Af, Am, r, x, Ri, kinds, pars, R_LG, p_LG, tp, tn, tA, tG, tf, te, 0)
                if exposed_only[k] and _buried(tp[0], shape, Ri, pi, near_own, near_kinds, near_pars, near_R,
                                               near_p, tolerance):
                    touched[k] = True
                    c = np.inf
                if c < chi2[k] and not improved[k]:
                    gain[k] = chi2[k] - c
                    pts[k], nrm[k], ids[k] = tp[0], tn[0], shape
                    chi2[k], f[k], e[k] = c, tf[0], te[0]
                    A[k], G[k] = tA[0], tG[0]
                    improved[k] = True
            if improved.all():
                break
        # Converged once the seeds still in the running (within 25 of the best seed) stop improving.
        best = np.min(chi2)
        done = True
        for k in range(n):
            if chi2[k] <= best + 25.0:
                g = gain[k] if np.isfinite(gain[k]) else np.inf
                if not g < converged * max(1.0, chi2[k]):
                    done = False
        if done:
            break
    if touched.any():
        _polish(Af, Am, r, touched, pts, chi2, f, Ri, pi, kinds, pars, R_LG, p_LG, near_own, near_kinds,
                near_pars, near_R, near_p, tolerance, step_limit, offsets, rounds)
        D, N = np.empty(3), np.empty(3)
        for k in range(n):
            if touched[k] and np.isfinite(chi2[k]):
                # The polished force stays; the normal, A and G at the point are for its sigma.
                _project(pts[k], kinds, pars, R_LG, p_LG, x, nrm[k])
                for j in range(3):
                    D[j] = Ri[j, 0] * pts[k, 0] + Ri[j, 1] * pts[k, 1] + Ri[j, 2] * pts[k, 2]
                    N[j] = Ri[j, 0] * nrm[k, 0] + Ri[j, 1] * nrm[k, 1] + Ri[j, 2] * nrm[k, 2]
                _fit(Af, Am, r, D, N, A[k], G[k], tf[0], te[0])
    for k in range(n):
        if not exposed_only[k] and _buried(pts[k], ids[k], Ri, pi, near_own, near_kinds, near_pars, near_R,
                                           near_p, tolerance):
            chi2[k] = np.inf
    return chi2, pts, nrm, f, A, G


@jit
def _polish(Af, Am, r, touched, pts, chi2, f, Ri, pi, kinds, pars, R_LG, p_LG, near_own, near_kinds, near_pars,
            near_R, near_p, tolerance, radius, offsets, rounds):
    """``ContactLocator._polish`` of the points ``touched`` with a finite chi2, in place."""
    m = len(r)
    width = len(offsets)
    tp, tn = np.empty((1, 3)), np.empty((1, 3))
    tA, tG = np.empty((1, m, 3)), np.empty((1, 3, 3))
    tf, te = np.empty((1, 3)), np.empty((1, m))
    g, normal, t1, t2, x = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    best_p, best_f = np.empty(3), np.empty(3)
    for k in range(len(pts)):
        if not (touched[k] and np.isfinite(chi2[k])):
            continue
        rad = radius
        for _ in range(rounds):
            _project(pts[k], kinds, pars, R_LG, p_LG, g, normal)
            _tangents(normal, t1, t2)
            best = np.inf
            for v in range(width):
                for u in range(width):
                    for j in range(3):
                        x[j] = pts[k, j] + rad * (offsets[u] * t1[j] + offsets[v] * t2[j])
                    shape, c = _point_fit(Af, Am, r, x, Ri, kinds, pars, R_LG, p_LG, tp, tn, tA, tG, tf, te, 0)
                    if _buried(tp[0], shape, Ri, pi, near_own, near_kinds, near_pars, near_R, near_p, tolerance):
                        c = np.inf
                    if c < best or (u == 0 and v == 0):
                        best = c
                        best_p[:] = tp[0]
                        best_f[:] = tf[0]
            if best < chi2[k]:
                pts[k], f[k], chi2[k] = best_p, best_f, best
            rad *= 0.3


@jit
def fit_chi2(Af, Am, r, D, N):
    """``ContactLocator._fit``'s chi2 at each point ``D[k]`` (from the body origin, in B) with normal
    ``N[k]`` (in B): a body's grid scored at once."""
    m = len(r)
    A, G = np.empty((m, 3)), np.empty((3, 3))
    f, e = np.empty(3), np.empty(m)
    out = np.empty(len(D))
    for k in range(len(D)):
        out[k] = _fit(Af, Am, r, D[k], N[k], A, G, f, e)
    return out


# -- two contacts at once (``ContactLocator._pair_descent``) ---------------------------------------------------

@jit
def _solve(G, B, X, a, y):
    """``X = G^-1 B`` (G n x n, B n x k) by LU with partial pivoting, as LAPACK's gesv; ``a``, ``y``:
    scratch of G's and B's shapes (the descent solves twice per seed and step: no allocations)."""
    a[:, :] = G
    y[:, :] = B
    _lu_solve(a, y, X)


@jit
def _lu_solve(a, y, X):
    """``X = a^-1 y`` (a n x n, y n x k) by LU with partial pivoting, overwriting ``a`` and ``y``."""
    n, k = y.shape
    for c in range(n):
        p = c
        for i in range(c + 1, n):
            if abs(a[i, c]) > abs(a[p, c]):
                p = i
        if p != c:
            for j in range(n):
                a[c, j], a[p, j] = a[p, j], a[c, j]
            for j in range(k):
                y[c, j], y[p, j] = y[p, j], y[c, j]
        for i in range(c + 1, n):
            l = a[i, c] / a[c, c]
            for j in range(c + 1, n):
                a[i, j] -= l * a[c, j]
            for j in range(k):
                y[i, j] -= l * y[c, j]
    for j in range(k):
        for c in range(n - 1, -1, -1):
            s = y[c, j]
            for i in range(c + 1, n):
                s -= a[c, i] * X[i, j]
            X[c, j] = s / a[c, c]


@jit
def _pair_fit(Ma, Mb, r, Da, Db, A, G, f, e, g, x, scratch_G, scratch_g):
    """``ContactLocator._pair_forces`` at one pair of points ``Da``, ``Db`` (from their body origins,
    in B): fills the stacked force map ``A`` (m x 6), its normal matrix ``G``, the six forces ``f``
    (unconstrained least squares) and the error ``e``; returns chi2. ``g``, ``x``, ``scratch_G``,
    ``scratch_g``: scratch (6 x 1, 6 x 1, 6 x 6, 6 x 1)."""
    m = len(r)
    for i in range(m):
        A[i, 0] = Ma[i, 0] + (Ma[i, 4] * Da[2] - Ma[i, 5] * Da[1])
        A[i, 1] = Ma[i, 1] + (-Ma[i, 3] * Da[2] + Ma[i, 5] * Da[0])
        A[i, 2] = Ma[i, 2] + (Ma[i, 3] * Da[1] - Ma[i, 4] * Da[0])
        A[i, 3] = Mb[i, 0] + (Mb[i, 4] * Db[2] - Mb[i, 5] * Db[1])
        A[i, 4] = Mb[i, 1] + (-Mb[i, 3] * Db[2] + Mb[i, 5] * Db[0])
        A[i, 5] = Mb[i, 2] + (Mb[i, 3] * Db[1] - Mb[i, 4] * Db[0])
    _normal_equations(A, r, G, g[:, 0])
    trace = 0.0
    for a in range(6):
        trace += G[a, a]
    ridge = 1e-12 + 1e-12 * trace
    for a in range(6):
        G[a, a] += ridge
    _solve(G, g, x, scratch_G, scratch_g)
    chi2 = 0.0
    for a in range(6):
        f[a] = x[a, 0]
    for k in range(m):
        s = 0.0
        for a in range(6):
            s += A[k, a] * f[a]
        e[k] = s - r[k]
        chi2 += e[k] * e[k]
    return chi2


@jit
def _rotate(R, x, out):
    for j in range(3):
        out[j] = R[j, 0] * x[0] + R[j, 1] * x[1] + R[j, 2] * x[2]


@jit
def pair_descent(Ma, Ra, pa0, kinds_a, pars_a, R_LG_a, p_LG_a, near_own_a, near_kinds_a, near_pars_a, near_R_a,
                 near_p_a, Mb, Rb, pb0, kinds_b, pars_b, R_LG_b, p_LG_b, near_own_b, near_kinds_b, near_pars_b,
                 near_R_b, near_p_b, r, seeds_a, seeds_b, iterations, limit, converged, tolerance):
    """``ContactLocator._pair_descent``'s Levenberg-Marquardt on two bodies of primitive shapes: from
    each seed pair (body frames), both points along their surfaces, the six forces solved at every
    step; a step that would take an exposed pair of points inside another shape is refused (as one
    that does not lower the chi2). Returns (chi2, points a, normals a, points b, normals b, forces
    (n, 6), buried): ``buried`` where either point ends inside another shape (a seed that started
    there)."""
    n, m = len(seeds_a), len(r)
    pa, na, pb, nb = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    A, G = np.empty((n, m, 6)), np.empty((n, 6, 6))
    f, e = np.empty((n, 6)), np.empty((n, m))
    chi2 = np.empty(n)
    Da, Db = np.empty(3), np.empty(3)
    sg, sx, sa, sy = np.empty((6, 1)), np.empty((6, 1)), np.empty((6, 6)), np.empty((6, 1))  # _pair_fit's scratch
    s64, s44, s41 = np.empty((6, 4)), np.empty((4, 4)), np.empty((4, 1))  # _solve's
    buried = np.zeros(n, np.bool_)
    for k in range(n):
        shape_a = _project(seeds_a[k], kinds_a, pars_a, R_LG_a, p_LG_a, pa[k], na[k])
        shape_b = _project(seeds_b[k], kinds_b, pars_b, R_LG_b, p_LG_b, pb[k], nb[k])
        buried[k] = _buried(pa[k], shape_a, Ra, pa0, near_own_a, near_kinds_a, near_pars_a, near_R_a, near_p_a,
                            tolerance) or \
            _buried(pb[k], shape_b, Rb, pb0, near_own_b, near_kinds_b, near_pars_b, near_R_b, near_p_b, tolerance)
        _rotate(Ra, pa[k], Da)
        _rotate(Rb, pb[k], Db)
        chi2[k] = _pair_fit(Ma, Mb, r, Da, Db, A[k], G[k], f[k], e[k], sg, sx, sa, sy)
    damping = np.full(n, 1e-3)
    gain = np.zeros(n)
    ta1, ta2, tb1, tb2 = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    tB, c = np.empty(3), np.empty(3)
    J = np.empty((m, 4))
    AJ, X = np.empty((6, 4)), np.empty((6, 4))
    H, step = np.empty((4, 4)), np.empty((4, 1))
    grad = np.empty((4, 1))
    xa, xb = np.empty(3), np.empty(3)
    qa, ma, qb, mb = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    tA, tG, tf, te = np.empty((m, 6)), np.empty((6, 6)), np.empty(6), np.empty(m)
    for _ in range(iterations):
        for k in range(n):
            _tangents(na[k], ta1, ta2)
            _tangents(nb[k], tb1, tb2)
            # A step t of a point moves its force's moment by t x f: the moment columns of its body's map.
            for col in range(4):
                t = ta1 if col == 0 else ta2 if col == 1 else tb1 if col == 2 else tb2
                R = Ra if col < 2 else Rb
                M = Ma if col < 2 else Mb
                o = 0 if col < 2 else 3
                _rotate(R, t, tB)
                c[0] = tB[1] * f[k, o + 2] - tB[2] * f[k, o + 1]
                c[1] = tB[2] * f[k, o] - tB[0] * f[k, o + 2]
                c[2] = tB[0] * f[k, o + 1] - tB[1] * f[k, o]
                for i in range(m):
                    J[i, col] = c[0] * M[i, 3] + c[1] * M[i, 4] + c[2] * M[i, 5]
            # Variable projection: less what a change of the forces explains, J -= A G^-1 A' J.
            for a in range(6):
                for col in range(4):
                    s = 0.0
                    for i in range(m):
                        s += A[k, i, a] * J[i, col]
                    AJ[a, col] = s
            _solve(G[k], AJ, X, sa, s64)
            for i in range(m):
                for col in range(4):
                    s = 0.0
                    for a in range(6):
                        s += A[k, i, a] * X[a, col]
                    J[i, col] -= s
            _normal_equations(J, e[k], H, grad[:, 0])
            for u in range(4):
                H[u, u] += damping[k] * H[u, u] + 1e-18
            _solve(H, grad, step, s44, s41)
            for half in range(2):
                s0, s1 = -step[2 * half, 0], -step[2 * half + 1, 0]
                norm = math.sqrt(s0 * s0 + s1 * s1)
                scale = min(1.0, limit / max(norm, 1e-300))
                step[2 * half, 0], step[2 * half + 1, 0] = s0 * scale, s1 * scale
            for j in range(3):
                xa[j] = pa[k, j] + step[0, 0] * ta1[j] + step[1, 0] * ta2[j]
                xb[j] = pb[k, j] + step[2, 0] * tb1[j] + step[3, 0] * tb2[j]
            shape_a = _project(xa, kinds_a, pars_a, R_LG_a, p_LG_a, qa, ma)
            shape_b = _project(xb, kinds_b, pars_b, R_LG_b, p_LG_b, qb, mb)
            _rotate(Ra, qa, Da)
            _rotate(Rb, qb, Db)
            trial = _pair_fit(Ma, Mb, r, Da, Db, tA, tG, tf, te, sg, sx, sa, sy)
            inside = False
            if trial < chi2[k]:
                inside = _buried(qa, shape_a, Ra, pa0, near_own_a, near_kinds_a, near_pars_a, near_R_a, near_p_a,
                                 tolerance) or \
                    _buried(qb, shape_b, Rb, pb0, near_own_b, near_kinds_b, near_pars_b, near_R_b, near_p_b, tolerance)
            if trial < chi2[k] and (buried[k] or not inside):
                buried[k] = inside
                gain[k] = chi2[k] - trial
                pa[k], na[k], pb[k], nb[k] = qa, ma, qb, mb
                chi2[k], f[k], e[k], A[k], G[k] = trial, tf, te, tA, tG
                damping[k] /= 3.0
            else:
                gain[k] = 0.0
                damping[k] *= 4.0
        # Converged once the seeds still in the running (within 25 of the best) gain nothing worth a step.
        best = np.min(chi2)
        done = True
        for k in range(n):
            if chi2[k] <= best + 25.0 and not (gain[k] < converged * max(1.0, chi2[k]) and damping[k] > 1.0):
                done = False
        if done:
            break
    return chi2, pa, na, pb, nb, f, buried


@jit
def _symmetric_eigen(S, mu, V):
    """Eigenvalues ``mu`` (ascending) and eigenvectors (columns of ``V``) of the symmetric ``S`` by
    cyclic Jacobi rotations (accurate to round-off; ``np.linalg.eigh``'s up to signs and order). ``S`` is
    overwritten (no copy: this runs once per grid point)."""
    n = len(S)
    a = S
    for i in range(n):
        for j in range(n):
            V[i, j] = 1.0 if i == j else 0.0
    for _ in range(50):
        off = 0.0
        for i in range(n):
            for j in range(i + 1, n):
                off += a[i, j] * a[i, j]
        diagonal = 0.0
        for i in range(n):
            diagonal += a[i, i] * a[i, i]
        if off <= 1e-36 * (1.0 + diagonal):
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                if a[p, q] == 0.0:
                    continue
                theta = (a[q, q] - a[p, p]) / (2.0 * a[p, q])
                t = (1.0 if theta >= 0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):
                    akp, akq = a[k, p], a[k, q]
                    a[k, p], a[k, q] = c * akp - s * akq, s * akp + c * akq
                for k in range(n):
                    apk, aqk = a[p, k], a[q, k]
                    a[p, k], a[q, k] = c * apk - s * aqk, s * apk + c * aqk
                for k in range(n):
                    vkp, vkq = V[k, p], V[k, q]
                    V[k, p], V[k, q] = c * vkp - s * vkq, s * vkp + c * vkq
    for i in range(n):
        mu[i] = a[i, i]
    for i in range(1, n):  # ascending, the vectors along
        j = i
        while j > 0 and mu[j - 1] > mu[j]:
            mu[j - 1], mu[j] = mu[j], mu[j - 1]
            for k in range(n):
                V[k, j - 1], V[k, j] = V[k, j], V[k, j - 1]
            j -= 1


@jit
def _times(M, v, out, transposed):
    """``out = M v`` (or ``M' v``) for a square ``M``, without allocating."""
    n = len(out)
    for i in range(n):
        s = 0.0
        for k in range(n):
            s += (M[k, i] if transposed else M[i, k]) * v[k]
        out[i] = s


@jit
def _normal_matrix(PA, Pr, M, b):
    """``M = PA' PA`` and ``b = PA' Pr`` (no ridge); returns the trace of ``M``."""
    m = len(Pr)
    trace = 0.0
    for i in range(6):
        for j in range(6):
            s = 0.0
            for k in range(m):
                s += PA[k, i] * PA[k, j]
            M[i, j] = s
        trace += M[i, i]
        s = 0.0
        for k in range(m):
            s += PA[k, i] * Pr[k]
        b[i] = s
    return trace


@jit
def _cholesky6(M, L):
    """``M = L L'`` for a symmetric 6 x 6 ``M`` (lower triangle of ``L`` written); whether every
    pivot was positive (where one is not, ``L`` holds NaN from there on)."""
    positive = True
    for j in range(6):
        s = M[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        positive = positive and s > 0.0
        L[j, j] = math.sqrt(s) if s >= 0.0 else np.nan
        for i in range(j + 1, 6):
            s = M[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    return positive


@jit
def _pure_force_fit(PA, Pr, M0, trace, M, L, Li, S, V, mu, b, x, c, z, w):
    """``isolation.pure_force_fits`` of one map ``PA`` (m x 6) and residuals ``Pr``, with its normal
    matrix ``M0`` of trace ``trace`` and ``b`` from ``_normal_matrix``: the best pure force ``[f; m]``
    into ``w`` (the secular equation's root by the same safeguarded Newton steps, the eigenvectors by
    Jacobi rotations); returns (chi2, the root ``lam``: ``(M0 + ridge + lam Q) w = b``)."""
    m = len(Pr)
    for i in range(6):
        for j in range(6):
            M[i, j] = M0[i, j]
    for i in range(6):
        M[i, i] += 1e-12 * trace
    # Cholesky M = L L', then Li = L^-1
    _cholesky6(M, L)
    for j in range(6):
        Li[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, 6):
            s = 0.0
            for k in range(j, i):
                s -= L[i, k] * Li[k, j]
            Li[i, j] = s / L[i, i]
    # S = Li Q Li' with Q = [[0, I], [I, 0]] / 2: S_ij = (Li_i,:3 . Li_j,3: + Li_i,3: . Li_j,:3) / 2
    for i in range(6):
        for j in range(6):
            s = 0.0
            for k in range(3):
                s += Li[i, k] * Li[j, k + 3] + Li[i, k + 3] * Li[j, k]
            S[i, j] = 0.5 * s
    _symmetric_eigen(S, mu, V)
    _times(Li, b, x, False)
    _times(V, x, c, True)
    # M + lam Q > 0 for lam in (-1 / mu_max, -1 / mu_min); mu_min < 0 < mu_max.
    lam = _secular_root(mu, c, -1.0 / mu[5], -1.0 / mu[0])
    for i in range(6):
        z[i] = c[i] / (1.0 + lam * mu[i])
    _times(V, z, x, False)
    _times(Li, x, w, True)
    e2 = 0.0
    for i in range(m):
        s = -Pr[i]
        for k in range(6):
            s += PA[i, k] * w[k]
        e2 += s * s
    return e2, lam


@jit
def _dual_bound(M0, b, Pr2, lam, shift, K, L, y):
    """A lower bound of the pure-force fit's chi2 (weak duality): ``Pr2 - b' (M0 + lam Q - shift I)^-1 b``
    where that matrix is positive definite (checked by its Cholesky factorisation; ``shift`` keeps the
    factorisation's round-off on the safe side: below ``M0 + lam Q``), else -inf."""
    for i in range(6):
        for j in range(6):
            K[i, j] = M0[i, j]
        K[i, i] -= shift
    for i in range(3):
        K[i, i + 3] += 0.5 * lam
        K[i + 3, i] += 0.5 * lam
    if not _cholesky6(K, L):
        return -np.inf
    for i in range(6):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    d = Pr2
    for i in range(6):
        d -= y[i] * y[i]  # b' K^-1 b = |L^-1 b|^2
    return d


@jit
def pair_line_fits(P, maps, r, count):
    """The pair's line seeds (``ContactLocator._pair_line_fits``): for each projector ``P[n]`` (m x m, off
    a held point's force map) and each moving body's map ``maps[j]`` (m x 6),
    ``isolation.pure_force_fits(P[n] @ maps[j], P[n] @ r, check=False)``: chi2 ``(len(maps), N)`` and the
    wrenches ``[f; m]`` ``(len(maps), N, 6)``; all moving bodies of one held body in one call.

    Only the ``count`` best held points of each moving body are used, so a point's fit (its 6 x 6
    eigenproblem) is skipped, chi2 = inf and wrench 0, where a lower bound of its chi2 exceeds the
    ``count``-th best exact chi2 by more than a round-off slack: weak duality,
    ``chi2 >= Pr2 - b' (M + lam Q)^-1 b`` for every ``lam`` with ``M + lam Q`` positive definite
    (``M = PA' PA``, ``b = PA' Pr``, ``Pr2 = |Pr|^2``; ``Q``: ``w' Q w = f . m``), at ``lam = 0`` and at
    the root of the last point fitted. Points in the order of the ``lam = 0`` bound (the best come first);
    the fits made are the same arithmetic as without the bound, so the ``count`` best are the same,
    bit for bit. ``count`` <= 0: every point fitted."""
    N, B, m = len(P), len(maps), len(r)
    chi2, wrenches = np.full((B, N), np.inf), np.zeros((B, N, 6))
    Pr, PA = np.empty((N, m)), np.empty((m, 6))
    Pr2 = np.empty(N)
    M0s, bs, traces, bound0 = np.empty((N, 6, 6)), np.empty((N, 6)), np.empty(N), np.empty(N)
    M, L, Li = np.empty((6, 6)), np.zeros((6, 6)), np.zeros((6, 6))
    S, V, mu = np.empty((6, 6)), np.empty((6, 6)), np.empty(6)
    b, x, c, z, w = np.empty(6), np.empty(6), np.empty(6), np.empty(6), np.empty(6)
    K, y = np.empty((6, 6)), np.empty(6)
    best = np.empty(max(count, 1))
    for n in range(N):
        s2 = 0.0
        for i in range(m):
            s = 0.0
            for k in range(m):
                s += P[n, i, k] * r[k]
            Pr[n, i] = s
            s2 += s * s
        Pr2[n] = s2
    for j in range(B):
        A = maps[j]
        for n in range(N):
            for i in range(m):
                for u in range(6):
                    s = 0.0
                    for k in range(m):
                        s += P[n, i, k] * A[k, u]
                    PA[i, u] = s
            traces[n] = _normal_matrix(PA, Pr[n], M0s[n], bs[n])
            bound0[n] = _dual_bound(M0s[n], bs[n], Pr2[n], 0.0, 1e-10 * traces[n], K, L, y) if count > 0 else -np.inf
        found, lam_last = 0, 0.0
        for n in np.argsort(bound0):
            if found >= count > 0:
                threshold = best[count - 1] * (1.0 + 1e-9) + 1e-12 * Pr2[n]
                if bound0[n] > threshold:
                    break  # the bounds ascend: no point left can be among the count best
                if _dual_bound(M0s[n], bs[n], Pr2[n], lam_last, 1e-10 * traces[n], K, L, y) > threshold:
                    continue
            for i in range(m):
                for u in range(6):
                    s = 0.0
                    for k in range(m):
                        s += P[n, i, k] * A[k, u]
                    PA[i, u] = s
            for u in range(6):
                b[u] = bs[n, u]
            c2, lam_last = _pure_force_fit(PA, Pr[n], M0s[n], traces[n], M, L, Li, S, V, mu, b, x, c, z, w)
            chi2[j, n] = c2
            for u in range(6):
                wrenches[j, n, u] = w[u]
            if count <= 0:
                continue
            if found < count:  # the count best so far, ascending
                best[found] = c2
                found += 1
                i = found - 1
            elif c2 < best[count - 1]:
                best[count - 1] = c2
                i = count - 1
            else:
                continue
            while i > 0 and best[i - 1] > best[i]:
                best[i - 1], best[i] = best[i], best[i - 1]
                i -= 1
    return chi2, wrenches


@jit
def _lu_solve_in_place(a, y, x):
    """``x = a^-1 y`` (one right-hand side) by LU with partial pivoting, as LAPACK's gesv; overwrites
    ``a`` and ``y`` (scratch: no copies)."""
    _lu_solve(a, y.reshape((len(y), 1)), x.reshape((len(x), 1)))


@jit
def pair_grid_chi2(Fa, Fb, r):
    """The pair's grid seeds (``ContactLocator.isolate_pair``): chi2 of the six forces (unconstrained
    least squares, the normal matrix ridged at 1e-12 as ``_pair_forces``) at every combination of the
    force maps ``Fa[i]`` (m x 3, a point of body a) and ``Fb[j]``, as ``chi2[i * len(Fb) + j]``.
    The blocks of each point's normal matrix are formed once; a combination adds its cross block."""
    na, nb, m = len(Fa), len(Fb), len(r)
    Ga, ga = np.empty((na, 3, 3)), np.empty((na, 3))
    Gb, gb = np.empty((nb, 3, 3)), np.empty((nb, 3))
    for F, G, g in ((Fa, Ga, ga), (Fb, Gb, gb)):
        for n in range(len(F)):
            for u in range(3):
                for v in range(3):
                    s = 0.0
                    for k in range(m):
                        s += F[n, k, u] * F[n, k, v]
                    G[n, u, v] = s
                s = 0.0
                for k in range(m):
                    s += F[n, k, u] * r[k]
                g[n, u] = s
    rr = 0.0
    for k in range(m):
        rr += r[k] * r[k]
    out = np.empty(na * nb)
    G, y, x, rhs = np.empty((6, 6)), np.empty(6), np.empty(6), np.empty(6)
    for i in range(na):
        for j in range(nb):
            for u in range(3):
                for v in range(3):
                    G[u, v] = Ga[i, u, v]
                    G[3 + u, 3 + v] = Gb[j, u, v]
                    s = 0.0
                    for k in range(m):
                        s += Fa[i, k, u] * Fb[j, k, v]
                    G[u, 3 + v] = s
                    G[3 + v, u] = s
                rhs[u], rhs[3 + u] = ga[i, u], gb[j, u]
            trace = 0.0
            for u in range(6):
                trace += G[u, u]
            ridge = 1e-12 + 1e-12 * trace
            for u in range(6):
                G[u, u] += ridge
                y[u] = rhs[u]
            _lu_solve_in_place(G, y, x)
            s = 0.0
            for u in range(6):
                s += rhs[u] * x[u]
            out[i * nb + j] = rr - s
    return out


@jit
def _point_force_map(M, R, x_L, out, column):
    """Columns ``column .. column + 2`` of ``out``: the whitened map of a force at ``x_L`` (body
    frame) on the body whose body-origin wrench map is ``M`` (m x 6) and rotation ``R``."""
    D = np.empty(3)
    _rotate(R, x_L, D)
    for i in range(len(M)):
        out[i, column] = M[i, 0] + (M[i, 4] * D[2] - M[i, 5] * D[1])
        out[i, column + 1] = M[i, 1] + (-M[i, 3] * D[2] + M[i, 5] * D[0])
        out[i, column + 2] = M[i, 2] + (M[i, 3] * D[1] - M[i, 4] * D[0])


@jit
def _least_squares_error(A, r, e):
    """``e = A x - r`` for the least-squares ``x`` (``A`` m x n of full column rank, overwritten), by
    Householder QR: ``-(I - Q Q') r``, the part of ``r`` the columns do not explain."""
    m, n = A.shape
    y = r.copy()
    v = np.empty((n, m))
    for c in range(n):
        s = 0.0
        for i in range(c, m):
            s += A[i, c] * A[i, c]
        alpha = -math.sqrt(s) if A[c, c] >= 0 else math.sqrt(s)
        for i in range(m):
            v[c, i] = A[i, c] if i > c else 0.0
        v[c, c] = A[c, c] - alpha
        vv = 0.0
        for i in range(c, m):
            vv += v[c, i] * v[c, i]
        if vv == 0.0:
            continue
        for j in range(c, n):
            s = 0.0
            for i in range(c, m):
                s += v[c, i] * A[i, j]
            s *= 2.0 / vv
            for i in range(c, m):
                A[i, j] -= s * v[c, i]
        s = 0.0
        for i in range(c, m):
            s += v[c, i] * y[i]
        s *= 2.0 / vv
        for i in range(c, m):
            y[i] -= s * v[c, i]
    for i in range(n):
        y[i] = 0.0
    for c in range(n - 1, -1, -1):  # back to the original rows: e = -Q [0; y_n:]
        vv = 0.0
        for i in range(c, m):
            vv += v[c, i] * v[c, i]
        if vv == 0.0:
            continue
        s = 0.0
        for i in range(c, m):
            s += v[c, i] * y[i]
        s *= 2.0 / vv
        for i in range(c, m):
            y[i] -= s * v[c, i]
    for i in range(m):
        e[i] = -y[i]


@jit
def pair_sigmas(Ma, Ra, kinds_a, pars_a, R_LG_a, p_LG_a, Mb, Rb, kinds_b, pars_b, R_LG_b, p_LG_b, r, pa, pb,
                step, radius_a, radius_b):
    """``ContactLocator._pair_sigmas`` on two bodies of primitive shapes: per point, the largest
    standard deviation along its surface from the finite-difference Jacobian (``step`` along each
    surface tangent, the point projected back) of the variable-projection error of both points
    (the six forces re-solved by least squares), capped at the body's ``radius``."""
    m = len(r)
    A, e0, e = np.empty((m, 6)), np.empty(m), np.empty(m)
    J = np.empty((m, 4))
    g, normal, t1, t2, x, moved = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    _point_force_map(Ma, Ra, pa, A, 0)
    _point_force_map(Mb, Rb, pb, A, 3)
    _least_squares_error(A, r, e0)
    col = 0
    for body in range(2):
        if body == 0:
            _project(pa, kinds_a, pars_a, R_LG_a, p_LG_a, g, normal)
        else:
            _project(pb, kinds_b, pars_b, R_LG_b, p_LG_b, g, normal)
        _tangents(normal, t1, t2)
        for t in (t1, t2):
            if body == 0:
                for j in range(3):
                    x[j] = pa[j] + step * t[j]
                _project(x, kinds_a, pars_a, R_LG_a, p_LG_a, moved, normal)
                _point_force_map(Ma, Ra, moved, A, 0)
                _point_force_map(Mb, Rb, pb, A, 3)
            else:
                for j in range(3):
                    x[j] = pb[j] + step * t[j]
                _project(x, kinds_b, pars_b, R_LG_b, p_LG_b, moved, normal)
                _point_force_map(Ma, Ra, pa, A, 0)
                _point_force_map(Mb, Rb, moved, A, 3)
            _least_squares_error(A, r, e)
            for i in range(m):
                J[i, col] = (e[i] - e0[i]) / step
            col += 1
    H, mu, V = np.empty((4, 4)), np.empty(4), np.empty((4, 4))
    for u in range(4):
        for v in range(4):
            s = 0.0
            for i in range(m):
                s += J[i, u] * J[i, v]
            H[u, v] = s
    # The pseudo-inverse (np.linalg.pinv's cutoff: 1e-15 of the largest singular value, here eigenvalue).
    _symmetric_eigen(H, mu, V)
    cutoff = 1e-15 * max(abs(mu[0]), abs(mu[3]))
    C = np.zeros((4, 4))
    for k in range(4):
        if abs(mu[k]) > cutoff:
            for u in range(4):
                for v in range(4):
                    C[u, v] += V[u, k] * V[v, k] / mu[k]
    out = np.empty(2)
    for k in range(2):
        a, b, d = C[2 * k, 2 * k], C[2 * k, 2 * k + 1], C[2 * k + 1, 2 * k + 1]
        largest = 0.5 * (a + d) + math.sqrt(0.25 * (a - d) ** 2 + b * b)
        out[k] = min(math.sqrt(max(largest, 0.0)), radius_a if k == 0 else radius_b)
    return out


@jit
def _secular_root(mu, c, lo, hi):
    """The root ``lam`` in ``(lo, hi)`` of ``sum_i mu_i c_i^2 / (1 + lam mu_i)^2 = 0`` (one map's
    secular equation, ``isolation.pure_force_fits``): safeguarded Newton steps from 0, in the
    arithmetic order of its numpy loop, until the sum is within 1e-13 of its terms' (at most 100)."""
    lam = 0.0
    for _ in range(100):
        g, size, dg = 0.0, 0.0, 0.0
        for i in range(len(mu)):
            d = 1.0 + lam * mu[i]
            term = mu[i] * c[i] * c[i] / d ** 2
            g += term
            size += abs(term)
            dg += mu[i] * term / d
        if abs(g) <= 1e-13 * size + 1e-300:
            break
        dg *= -2.0
        if g > 0:
            lo = lam
        else:
            hi = lam
        step = lam - g / dg
        lam = step if lo < step < hi else 0.5 * (lo + hi)
    return lam


@jit
def secular_roots(mu, c, lo, hi):
    """``isolation.pure_force_fits``' root of the secular equation for each map ``k``
    (``_secular_root`` of row ``k``): bit for bit the roots of its numpy loop, which steps all maps
    at once (each stops changing once its own test is met)."""
    lam = np.zeros(mu.shape[0])
    for k in range(mu.shape[0]):
        lam[k] = _secular_root(mu[k], c[k], lo[k], hi[k])
    return lam
