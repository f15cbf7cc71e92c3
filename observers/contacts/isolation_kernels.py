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
    for s in range(len(kinds)):
        for j in range(3):
            y[j] = (x_L[0] - p_LG[s, 0]) * R_LG[s, 0, j] + (x_L[1] - p_LG[s, 1]) * R_LG[s, 1, j] + \
                (x_L[2] - p_LG[s, 2]) * R_LG[s, 2, j]
        _closest(y, kinds[s], pars[s], g, n)
        d2 = 0.0
        gl = np.empty(3)
        nl = np.empty(3)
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
def _fit(Af, Am, r, D, N, A, G, f, e):
    """``ContactLocator._fit`` at one point ``D`` (from the body origin, in B), normal ``N`` (in B):
    fills the force map ``A``, its normal matrix ``G``, the force ``f`` and the error ``e``; returns chi2."""
    m = len(r)
    for i in range(m):
        A[i, 0] = Af[i, 0] + (Am[i, 1] * D[2] - Am[i, 2] * D[1])
        A[i, 1] = Af[i, 1] + (-Am[i, 0] * D[2] + Am[i, 2] * D[0])
        A[i, 2] = Af[i, 2] + (Am[i, 0] * D[1] - Am[i, 1] * D[0])
    g = np.zeros(3)
    for a in range(3):
        for b in range(3):
            s = 0.0
            for k in range(m):
                s += A[k, a] * A[k, b]
            G[a, b] = s
        s = 0.0
        for k in range(m):
            s += A[k, a] * r[k]
        g[a] = s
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
