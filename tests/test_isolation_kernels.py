"""The compiled surface search (``observers.contacts.isolation_kernels``) against its numpy twin
(``ContactLocator._refine`` / ``_polish`` and the geometry queries they call)."""

import numpy as np
import pytest

import observers.kernels as kernels
from diagrams.campaigns.surface_contacts import study_locator, surface_contact
from observers.contacts import isolation_kernels
from observers.contacts.isolation import pure_force_fits
from observers.dynamics import contact_map

Q0 = np.radians([0, 40, 0, 110, 0, 45, 0])


@pytest.fixture(scope="module")
def locator():
    return study_locator("paper_robot")


def _numpy(monkeypatch, call):
    monkeypatch.setattr(kernels, "BACKEND", "numpy")
    try:
        return call()
    finally:
        monkeypatch.setattr(kernels, "BACKEND", "numba")


def test_the_paper_robot_searches_compiled(locator, monkeypatch):
    """Every body of the paper robot is primitives: the compiled search runs on all of them, none
    with the numpy backend."""
    R, p = locator._poses(Q0)
    near = locator._neighbours(R, p)
    monkeypatch.setattr(kernels, "BACKEND", "numba")
    assert all(locator._compiled_shapes(i, near) is not None for i in range(len(locator.bodies)))
    monkeypatch.setattr(kernels, "BACKEND", "numpy")
    assert all(locator._compiled_shapes(i, near) is None for i in range(len(locator.bodies)))


def test_geometry_and_fit_match_their_numpy_twins(locator):
    """Closest points, normals and shape ids, burial, the pushing-force fit (point by point and a
    grid at once) and the surface Jacobian, equal to the numpy ones to 1e-12 (ids and burial exactly)."""
    rng = np.random.default_rng(3)
    R, p = locator._poses(Q0)
    near = locator._neighbours(R, p)
    m = 13
    for i, surface in enumerate(locator.surfaces):
        shapes = locator._compiled_shapes(i, near)
        own, cover = shapes[:4], shapes[4:]
        points = np.vstack([rng.normal(0, 0.3, (40, 3)) + surface.centre, surface.points])
        g, n, ids = locator._project(i, points)
        buried = locator._buried(i, g, ids, R, p, near)
        assert buried.any() or i == 7  # the burial test is exercised (the hand's sphere touches nothing)
        Af, Am, r = rng.normal(size=(m, 3)), rng.normal(size=(m, 3)), rng.normal(size=m)
        chi2, f, e, A, G = locator._fit(Af, Am, r, g @ R[i].T, n @ R[i].T)
        J = locator._surface_jacobian(Am, R[i], n, f, A, G)[0]
        np.testing.assert_allclose(isolation_kernels.fit_chi2(Af, Am, r, g @ R[i].T, n @ R[i].T), chi2, rtol=1e-12,
                                   atol=1e-12)
        for k in range(len(points)):
            gk, nk = np.empty(3), np.empty(3)
            assert isolation_kernels._project(points[k], *own, gk, nk) == ids[k]
            np.testing.assert_allclose(gk, g[k], rtol=0, atol=1e-12)
            np.testing.assert_allclose(nk, n[k], rtol=0, atol=1e-12)
            assert isolation_kernels._buried(g[k], ids[k], R[i], p[i], *cover, locator.exposure_tolerance) == buried[k]
            Ak, Gk, fk, ek = np.empty((m, 3)), np.empty((3, 3)), np.empty(3), np.empty(m)
            ck = isolation_kernels._fit(Af, Am, r, g[k] @ R[i].T, n[k] @ R[i].T, Ak, Gk, fk, ek)
            assert ck == pytest.approx(chi2[k], rel=1e-12, abs=1e-12)
            np.testing.assert_allclose(fk, f[k], rtol=1e-12, atol=1e-12 * np.abs(f[k]).max())
            Jk, t1, t2 = np.empty((m, 2)), np.empty(3), np.empty(3)
            isolation_kernels._jacobian(Am, R[i], n[k], f[k], A[k], G[k], Jk, t1, t2)
            np.testing.assert_allclose(Jk, J[k], rtol=0, atol=1e-12 * np.abs(J[k]).max())


@pytest.mark.parametrize("body", range(8))
def test_the_search_matches_its_numpy_twin(locator, monkeypatch, body):
    """The whole search (Gauss-Newton, the pattern search on burial edges, the final burial check)
    from random free and exposed-only seeds on a noiseless contact, against the numpy search.

    Not to 1e-12: a step solves a 2 x 2 system regularised at 1e-9 of its trace, which carries
    round-off into the points far above an ulp, so the numpy search itself moves when its
    residuals move by a few ulps. The compiled one must be as close to it as that, after one step
    from every seed (the same trials accepted or refused) and after all steps; and the seeds that
    reach the optimum reach the same one, the true point."""
    rng = np.random.default_rng(body)
    R, p = locator._poses(Q0)
    near = locator._neighbours(R, p)
    point, direction = surface_contact(rng, locator, locator.body_names[body], Q0)
    A = contact_map(locator.dynamics, Q0, locator.bodies[body], np.zeros(3), "centroid_joints")[3:] / 0.011
    Af, Am = A[:, :3], A[:, 3:]
    r = (Af + Am @ _skew(R[body] @ point)) @ (12.0 * R[body] @ direction)
    surface = locator.surfaces[body]
    seeds = np.vstack([surface.points[rng.choice(len(surface.points), 16, replace=False)], point + 0.01])
    flags = np.r_[np.zeros(12, bool), np.ones(5, bool)]
    for iterations in (1, locator.iterations):
        monkeypatch.setattr(locator, "iterations", iterations)
        compiled = locator._refine(body, Af, Am, r, seeds, flags, R, p, near)
        reference = _numpy(monkeypatch, lambda: locator._refine(body, Af, Am, r, seeds, flags, R, p, near))
        moved = _numpy(monkeypatch, lambda: locator._refine(body, Af, Am, r * (1 + 1e-15), seeds, flags, R, p, near))
        for a, b, c in zip(compiled, reference, moved):
            assert np.array_equal(np.isfinite(a), np.isfinite(b))
            finite = np.isfinite(b) & np.isfinite(c)
            scale = 1.0 + np.abs(b[finite])
            assert np.max(np.abs(a - b)[finite] / scale) <= 10 * np.max(np.abs(c - b)[finite] / scale) + 1e-12
    converged = reference[0] < 1e-12
    assert converged.any() and np.all(compiled[0][converged] < 1e-12)
    np.testing.assert_allclose(compiled[1][converged], reference[1][converged], rtol=0, atol=1e-9)
    assert np.linalg.norm(compiled[1][converged] - point, axis=1).max() < 1e-6


def _skew(d):
    return np.array([[0.0, -d[2], d[1]], [d[2], 0.0, -d[0]], [-d[1], d[0], 0.0]])


@pytest.mark.parametrize("bodies", [(3, 7), (0, 5), (1, 6)])
def test_the_pair_descent_matches_its_numpy_twin(locator, monkeypatch, bodies):
    """Two contacts at once: the compiled Levenberg-Marquardt on both surfaces
    (``isolation_kernels.pair_descent``) against its numpy twin (``ContactLocator._pair_steps``)
    from random seed pairs on a noiseless pair, all 13 rows. As close to the numpy steps as they are
    to themselves under a few-ulp change of the residuals (a step solves a damped 4 x 4 system,
    which carries round-off far above an ulp; the twins' projections agree to 1e-12, which the steps
    carry too), after one step and after all; the same seeds end
    buried; the seeds that reach an exact fit reach the same points, the seed beside the true points these."""
    a, b = bodies
    rng = np.random.default_rng(a + 10 * b)
    R, p = locator._poses(Q0)
    near = locator._neighbours(R, p)
    maps, r, truth = {}, np.zeros(13), []
    for i in bodies:
        point, direction = surface_contact(rng, locator, locator.body_names[i], Q0)
        maps[i] = contact_map(locator.dynamics, Q0, locator.bodies[i], np.zeros(3), "centroid_joints") / 0.011
        r += (maps[i][:, :3] + maps[i][:, 3:] @ _skew(R[i] @ point)) @ (12.0 * R[i] @ direction)
        truth.append(point)
    seeds = [np.vstack([locator.surfaces[i].points[rng.choice(len(locator.surfaces[i].points), 12, replace=False)],
                        x + 0.01]) for i, x in zip(bodies, truth)]

    def steps(iterations, residuals):
        return locator._pair_steps(a, b, *seeds, maps, residuals, R, p, near, iterations)

    for iterations in (1, 12):
        compiled = isolation_kernels.pair_descent(
            maps[a], R[a], p[a], *locator._compiled_shapes(a, near), maps[b], R[b], p[b],
            *locator._compiled_shapes(b, near), r, *seeds, iterations,
            min(locator.surfaces[a].spacing, locator.surfaces[b].spacing), 1e-3, locator.exposure_tolerance)
        reference, moved = steps(iterations, r), steps(iterations, r * (1 + 1e-15))
        assert np.array_equal(compiled[-1], reference[-1])
        for x, y, z in zip(compiled[:-1], reference[:-1], moved[:-1]):
            scale = 1.0 + np.abs(y)
            assert np.max(np.abs(x - y) / scale) <= 10 * np.max(np.abs(z - y) / scale) + 1e-11
    converged = reference[0] < 1e-12
    assert converged.any() and np.all(compiled[0][converged] < 1e-12)
    for k in (1, 3):
        np.testing.assert_allclose(compiled[k][converged], reference[k][converged], rtol=0, atol=1e-9)
    # (a force's line of action also leaves its body exactly: some seeds end there, free of the pushing constraint)
    at_truth = (np.linalg.norm(compiled[1] - truth[0], axis=1) < 1e-6) & \
        (np.linalg.norm(compiled[3] - truth[1], axis=1) < 1e-6)
    assert np.any(at_truth & converged)


def test_the_pair_line_seeds_fits_match_pure_force_fits(locator):
    """``isolation_kernels.pair_line_fits`` (the pair's line seeds: a body's best pure force on the rows
    projected off a held contact at each exposed grid point of another body, the eigenvectors by
    Jacobi rotations) against ``pure_force_fits(P @ A, P @ r)``: chi2 and wrenches
    as close as the numpy fits are to themselves under a few-ulp change of the residuals, or to 1e-10
    (the products and the Cholesky factor in another order: where the held contact's map nearly
    spans the moving body's, the projected normal matrix is regularised at 1e-12 of its trace), so
    the same grid points rank best; asked for the 6 best only, it skips fits (a lower bound of their
    chi2 above the 6th best), none of the 6 best, and makes the others bit for bit."""
    rng = np.random.default_rng(5)
    R, p = locator._poses(Q0)
    for held, moving in ((1, 6), (4, 0), (7, 3)):
        maps = {i: contact_map(locator.dynamics, Q0, locator.bodies[i], np.zeros(3), "centroid_joints") / 0.011
                for i in (held, moving)}
        D = locator.surfaces[held].points @ R[held].T
        F = maps[held][None, :, :3] + np.einsum("ik,nkj->nij", maps[held][:, 3:], _skew_rows(D))
        U = np.linalg.svd(F, full_matrices=False)[0]
        P = np.eye(13)[None] - np.einsum("nik,njk->nij", U, U)
        r = rng.normal(size=13) * 30
        chi2, wrenches = (x[0] for x in isolation_kernels.pair_line_fits(P, maps[moving][None], r, 0))
        pruned = isolation_kernels.pair_line_fits(P, maps[moving][None], r, 6)[0][0]
        reference = pure_force_fits(P @ maps[moving], P @ r, check=False)
        moved = pure_force_fits(P @ maps[moving], P @ (r * (1 + 1e-15)), check=False)
        best = np.argsort(reference[0])[:6]
        # The wrenches where the projected normal matrix is well conditioned (where it is not, a force along
        # what the projection leaves unseen is set by the 1e-12 ridge: round-off times its condition).
        PA = P @ maps[moving]
        seen = np.linalg.cond(np.einsum("kij,kil->kjl", PA, PA)) < 1e8
        assert seen.any()
        for x, y, z in ((chi2, reference[0], moved[0]), (wrenches[seen], reference[1][seen], moved[1][seen])):
            scale = 1.0 + np.abs(y)
            assert np.max(np.abs(x - y) / scale) <= 10 * np.max(np.abs(z - y) / scale) + 1e-10
        assert np.array_equal(np.argsort(chi2)[:6], best)
        # With count = 6, the fits skipped by the bound are not among the 6 best; the others are the same fits.
        skipped = ~np.isfinite(pruned)
        assert skipped.any() and np.all(reference[0][skipped] > np.sort(reference[0])[5])
        assert np.array_equal(pruned[~skipped], chi2[~skipped])


def _skew_rows(D):
    return np.array([_skew(d) for d in D])


def _pair_setup(locator, bodies, seed, noise=0.0):
    """Whitened body-origin maps of ``bodies`` at Q0, the residuals of a pushing force on each (plus
    ``noise`` in noise units) and the true points."""
    rng = np.random.default_rng(seed)
    R, p = locator._poses(Q0)
    maps, r, truth = {}, np.zeros(13), []
    for i in bodies:
        point, direction = surface_contact(rng, locator, locator.body_names[i], Q0)
        maps[i] = contact_map(locator.dynamics, Q0, locator.bodies[i], np.zeros(3), "centroid_joints") / 0.011
        r += (maps[i][:, :3] + maps[i][:, 3:] @ _skew(R[i] @ point)) @ (12.0 * R[i] @ direction)
        truth.append(point)
    return R, p, maps, r + noise * rng.normal(size=13), truth, rng


@pytest.mark.parametrize("bodies", [(3, 7), (0, 1), (2, 5)])
def test_the_pair_grid_scores_and_sigmas_match_their_numpy_twins(locator, monkeypatch, bodies):
    """The pair's grid seeds (``isolation_kernels.pair_grid_chi2``: the six forces' chi2 at every
    combination of two grids, the cross blocks formed per combination) and the sigmas of a pair's
    answer (``pair_sigmas``: the finite-difference Jacobian of the variable-projection error, the
    forces re-solved by Householder QR instead of an SVD) against their numpy twins: chi2 to 1e-10
    of ``|r|^2`` (both subtract the explained part from it) with the same best combinations; sigmas
    to 1e-7 relative (a difference over a 1e-4 step of errors that agree to round-off)."""
    a, b = bodies
    for noise in (0.0, 1.0):
        R, p, maps, r, truth, rng = _pair_setup(locator, bodies, a + 10 * b, noise)
        F = {}
        for i in bodies:
            points = locator.surfaces[i].points[rng.choice(len(locator.surfaces[i].points), 16, replace=False)]
            F[i] = maps[i][None, :, :3] + np.einsum("ik,nkj->nij", maps[i][:, 3:], _skew_rows(points @ R[i].T))
        chi2 = locator._pair_grid_chi2(F[a], F[b], r)
        reference = _numpy(monkeypatch, lambda: locator._pair_grid_chi2(F[a], F[b], r))
        np.testing.assert_allclose(chi2, reference, rtol=0, atol=1e-10 * (r @ r))
        assert np.array_equal(np.argsort(chi2)[:3], np.argsort(reference)[:3])
        near = locator._neighbours(R, p)
        shapes = [locator._compiled_shapes(i, near)[:4] for i in bodies]
        for points in (truth, [x + 0.02 for x in truth]):
            points = [locator._project(i, x[None])[0][0] for i, x in zip(bodies, points)]
            sigmas = isolation_kernels.pair_sigmas(maps[a], R[a], *shapes[0], maps[b], R[b], *shapes[1], r,
                                                   points[0], points[1], 1e-4, 2.0 * locator.surfaces[a].radius,
                                                   2.0 * locator.surfaces[b].radius)
            reference = locator._pair_sigmas(bodies, dict(zip(bodies, points)), maps, r, R, p)
            np.testing.assert_allclose(sigmas, reference, rtol=1e-7, atol=1e-12)


def test_the_pure_force_fits_roots_are_their_numpy_twins_bit_for_bit(locator, monkeypatch, rng):
    """``isolation_kernels.secular_roots`` (the secular equation's Newton steps, one map at a time)
    gives ``pure_force_fits`` the very roots of its numpy loop, so chi2, wrenches and ``solved`` are
    bit for bit the same: the robot's whitened maps at random configurations, one residual vector
    or one per map, 13 rows and 10, signals from 1e-3 to 1e3 noise units."""
    for trial in range(40):
        q = rng.uniform(-np.pi, np.pi, locator.dynamics.n)
        rows = slice(0, None) if trial % 2 else slice(3, None)
        maps = np.array([contact_map(locator.dynamics, q, body, np.zeros(3), "centroid_joints")[rows]
                         for body in locator.bodies])
        maps = maps / rng.uniform(0.005, 0.05, maps.shape[1])[None, :, None]
        r = 10.0 ** rng.uniform(-3, 3) * rng.standard_normal(maps.shape[1] if trial % 3 else (len(maps), maps.shape[1]))
        monkeypatch.setattr(kernels, "BACKEND", "numba")
        compiled = pure_force_fits(maps, r)
        monkeypatch.setattr(kernels, "BACKEND", "numpy")
        reference = pure_force_fits(maps, r)
        for got, want in zip(compiled, reference):
            np.testing.assert_array_equal(got, want)
