"""Contact isolation on any body (paper Sect. 5), with its uncertainty.

A contact is a pure force (eq. 27) at a point that does not move on its
body. Its residuals on the decoupled rows (moment and joints, eqs. 22-26;
no base linear velocity for the centroid-joints observer) are
``r = A_i(p) f``: ``A_i(p)`` is eq. 32's map for body ``i`` with the moment
of ``f`` about ``p``. A force along its line of action gives the same ``r``
at every point of the line, so the data fix a line; the contact point is
where the line enters the body's surface along the force.

``ContactLocator.isolate`` fits, for every candidate body (the base and
every link), a pushing force at a point of the body's *exposed* collision
surface (not inside any other collision shape: no contact can happen
there), minimising the eq. 35 mismatch in units of the residual noise::

    chi2_i = min over exposed p, f with f . n(p) <= 0 of |W (A_i(p) f - r)|^2,

with ``W`` the inverse square root of the noise covariance of ``r``
(``observers.contacts.residual_noise``), so directions the data observe weakly count
for what they are worth. Methods:

- ``surface_fit`` (default): per body, first the best pure force on any
  line (``pure_force_fits``: exact, global, all bodies at once); if that
  line enters the body's exposed surface along the force, its entry point
  is the body's answer, exactly. Otherwise (the line misses the body, or
  enters it where another body covers it) a search of the surface: seeds
  from a grid on the exposed surface and from the line, refined by
  Gauss-Newton with variable projection. The line's chi2 is a lower bound
  of the surface fit, so a body whose bound is out of reach of the best
  (by more than ``EXACT_MARGIN``) is not searched;
- ``decoupled`` (Sect. 5.2): only the entry point of the eq. 32-34 line of
  action of each body (unweighted eq. 32, as in the paper);
- ``all_residuals`` (Sect. 5.1): only the entry points of the eq. 30 line
  from the force and moment residuals, on every body.

All three score their candidates with the same ``chi2``. The answer:

- ``isolated``: the best body fits within the noise (``chi2`` below the
  ``fit_quantile`` quantile of a chi-square with ``m - 5`` degrees of
  freedom: 3 force and 2 surface parameters) and every other body misses by
  a margin ``sqrt(chi2_other - chi2_best)`` of at least
  ``ambiguity_margin`` noise standard deviations;
- ``ambiguous``: the best body fits but others are within the margin: the
  candidates within it are listed, best first, each with its point;
- ``no_fit``: no body's pushing force fits the residuals within the noise
  (a torque, two contacts, a model error larger than the noise).

Ranks, as measured on the paper robot at the Fig. 5 ``q0``: with the
centroid-joints rows eq. 32 has full rank 6 on every link (condition about
17 on link 1, 31 on link 2, 61 on link 3), because the transformed torques
of the joints beyond the contact also see the force. With the base-joints
rows it has rank 3 on link 1 and 4 on link 2, so contacts there come out
ambiguous, never as a wrong point. Links 2 and 3 have one or two weakly
observed directions: a matter of noise, which the weighting and the margin
account for.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from observers.dynamics import FreeFloatingDynamics, contact_map, cross
from observers.contacts.geometry import bounding_sphere, closest_surface_point, entry_point, entry_points, \
    isolation_body, link_shapes, surface_area, surface_grid, within
from observers.contacts import isolation_kernels
from observers.blas_threads import one_blas_thread
from observers.contacts.residual_noise import chi2_quantile
import observers.kernels as kernels

METHODS = ("surface_fit", "decoupled", "all_residuals")
ROWS = ("decoupled", "all")  # the residual rows a fit uses: without or with the force rows
STATUS = {"not_run": 0, "isolated": 1, "ambiguous": 2, "no_fit": 3}
SURFACE_PARAMETERS = 5  # a force (3) at a point of a surface (2)
EXACT_MARGIN = 3.0  # noise standard deviations: margins up to this are exact (every decision is), larger ones lower bounds
GRID_SEEDS = 8  # the best grid points a body's surface search starts from
# ... and where its fit could decide an answer, the search again from this many (a valley between grid
# points that the best 8 miss would overstate a margin; on the shipped robot 1-5 in 400-800 updates).
DECIDING_GRID_SEEDS = 64
# On a mesh the normal jumps at every edge, and with it the pushing constraint and the tangent plane:
# Gauss-Newton stalls at edges, short of the optimum (the Panda's link 3: at 17.4, 6 mm from 5.8). A
# mesh body that could decide is searched from DECIDING_GRID_SEEDS too, and then pattern-searched
# (``_polish``) at every place its seeds ended within MESH_POLISH_REACH in chi2 of its best where
# Gauss-Newton still predicts a gain above STALLED_GAIN. On the Panda (two in sequence, seed 21, cases
# 0-7, 44, 54, 56: 292 updates) every answer and margin is then that of 64 seeds on every body with
# every end pattern-searched; with the 64 seeds alone 24 were not (2 statuses, margins by up to 2.4).
MESH_POLISH_REACH = 25.0
STALLED_GAIN = 0.01
CONVERGED_CHI2 = 1e-3  # Gauss-Newton stops once no seed lowers its chi2 by more than this (relative above 1)
_POLISH_ROUNDS, _POLISH_WIDTH = 5, 7  # ``_polish``'s pattern search: shrinking rounds, points a side
_POLISH_OFFSETS = np.linspace(-1.0, 1.0, _POLISH_WIDTH)
# Where a mesh descent stalled: 4 rounds of the 7 x 7 pattern. On the Panda's 292 updates above the same
# answers and margins as 5 rounds at every end; the mesh arm's update 46-48 ms, 50-51 with 5.
MESH_POLISH_SHAPE = (4, _POLISH_WIDTH)


@dataclasses.dataclass(frozen=True)
class Candidate:
    """A body's best pushing force at a point of its exposed surface."""

    body: int  # index into ContactLocator.bodies
    body_name: str
    point_in_body: np.ndarray  # m, body frame
    point_in_base: np.ndarray  # m, from the base origin, in B
    force_in_base: np.ndarray  # N, in B
    chi2: float  # eq. 35 mismatch squared, in noise units
    point_sigma_m: float  # largest standard deviation of the point along the surface
    point_spread_m: float = 0.0  # how far other points of the body fit alike (a line entering it twice)
    point_covariance: np.ndarray | None = None  # m^2, body frame, 3 x 3, local (None: isotropic at point_sigma_m)
    point_offsets: np.ndarray | None = None  # m, body frame: to the other points that fit alike (k x 3)


@dataclasses.dataclass(frozen=True)
class IsolationResult:
    """What the residuals support. Point and force are NaN unless ``status == "isolated"``."""

    status: str
    body: int = -1
    body_name: str = ""
    point_in_body: np.ndarray = dataclasses.field(default_factory=lambda: np.full(3, np.nan))
    point_in_base: np.ndarray = dataclasses.field(default_factory=lambda: np.full(3, np.nan))
    force_in_base: np.ndarray = dataclasses.field(default_factory=lambda: np.full(3, np.nan))
    chi2: float = np.nan
    margin: float = np.nan  # sqrt(chi2 of the runner-up - chi2 of the best), noise standard deviations
    #                         (exact up to EXACT_MARGIN, a lower bound above)
    point_sigma_m: float = np.nan
    # m^2, body frame: the point's covariance, whose largest standard deviation is point_sigma_m (rank 2
    # along the surface where the data fix the point locally; wider along points that fit alike)
    point_covariance: np.ndarray | None = None
    candidates: tuple = ()  # every body that has a fit, best first
    ambiguous: tuple = ()  # with status ambiguous: the candidates within the margin, best first


@dataclasses.dataclass(frozen=True)
class KnownContact:
    """A contact already isolated: its point rides on its body, only its force is unknown.

    ``point_sigma`` (m) and ``force_in_base`` (N, in B; its last estimate): the point's own
    uncertainty, carried into the fits that hold it (``ContactLocator.held_point_covariance``);
    0 holds the point as exact. ``point_covariance`` (m^2, body frame; its isolation's
    ``IsolationResult.point_covariance``): the shape of that uncertainty (None: isotropic at
    ``point_sigma``)."""

    body: int  # index into ContactLocator.bodies
    point_in_body: np.ndarray  # m, body frame
    point_sigma: float = 0.0  # m
    force_in_base: np.ndarray | None = None  # N, in B
    point_covariance: np.ndarray | None = None  # m^2, body frame


@dataclasses.dataclass(frozen=True)
class ContactForces:
    """The forces of several contacts at known points, fitted jointly (eq. 3/22 with stacked maps)."""

    forces_in_base: np.ndarray  # (k, 3) N, in B
    covariance: np.ndarray  # (3k, 3k) N^2: of the stacked forces, from the residuals' noise
    chi2: float  # what the forces leave unexplained, in noise units
    dof: int  # rows less the 3k forces
    rank: int  # of the stacked whitened map (3k when every force is observed)

    def significance(self, k: int) -> float:
        """``f' C^-1 f`` of contact ``k``'s force: chi-square with 3 dof when its force is zero."""
        f, C = self.forces_in_base[k], self.covariance[3 * k:3 * k + 3, 3 * k:3 * k + 3]
        return float(f @ np.linalg.pinv(C) @ f)


@dataclasses.dataclass(frozen=True)
class PairResult:
    """Two contacts at once (``ContactLocator.isolate_pair``): the best pair of bodies, or why not."""

    status: str
    contacts: tuple = ()  # the best pair's two Candidates (each with its force and point sigma)
    chi2: float = np.nan
    margin: float = np.nan  # to the nearest other pair of bodies, noise sds (ContactLocator._model_margins)
    candidates: tuple = ()  # (chi2, Candidate, Candidate) per pair of bodies, best first
    ambiguous: tuple = ()  # with status ambiguous: the pairs within the margin, best first


@dataclasses.dataclass(frozen=True)
class _Surface:
    shapes: list  # geometry.Shape, in the body frame (the body's and its welded bodies')
    points: np.ndarray  # grid on the surface, body frame
    normals: np.ndarray
    shape_of_point: np.ndarray
    centre: np.ndarray  # bounding sphere of the body, body frame
    radius: float
    spacing: float


def _distinct(points: np.ndarray, chi2: np.ndarray, level: float, apart: float) -> np.ndarray:
    """Which of ``points`` have a ``chi2`` of at most ``level`` and are no closer than ``apart`` (m)
    to a better one of them: one per place that several seeds of a search ended at."""
    keep = np.zeros(len(points), bool)
    for k in np.argsort(chi2):
        if not chi2[k] <= level:
            break
        if not np.any(np.sum((points[keep] - points[k]) ** 2, axis=1) < apart ** 2):
            keep[k] = True
    return keep


def _tangents(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t1 = a - np.sum(a * n, axis=1, keepdims=True) * n
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, _cross_rows(n, t1)


class ContactLocator:
    """Isolates a contact from one observer's residuals (see the module docstring).

    ``coordinates``: the observer kind (``base_joints`` or
    ``centroid_joints``); ``dynamics``: the observer's model (the same,
    possibly perturbed, model the observer runs on). The geometry is the
    collision geometry of ``plant`` in ``scene_graph``; bodies are the base
    and the robot's links (``bodies``). ``grid_spacing`` (m) is the finest
    seed grid, coarsened on large bodies to at most ``max_grid_points`` a
    body. A point counts as buried when it is within ``exposure_tolerance``
    (m) of the inside of another shape. ``max_condition``: eq. 32 counts as
    rank-deficient above this condition number (the paper's lines of action).
    """

    def __init__(self, plant, scene_graph, robot=None, coordinates: str = "centroid_joints",
                 dynamics: FreeFloatingDynamics | None = None, *, ambiguity_margin: float = 2.0,
                 fit_quantile: float = 0.9999, grid_spacing: float = 0.03, max_grid_points: int = 300,
                 min_grid_points: int = 150,
                 exposure_tolerance: float = 1e-6, gauss_newton_iterations: int = 8, max_condition: float = 1e3):
        self.dynamics = dynamics if dynamics is not None else FreeFloatingDynamics(plant, robot)
        self.robot = self.dynamics.robot
        self.coordinates = coordinates
        if not ambiguity_margin >= 0 or not 0 < fit_quantile < 1:
            raise ValueError("ambiguity_margin >= 0 and 0 < fit_quantile < 1 are required")
        self.ambiguity_margin, self.fit_quantile = ambiguity_margin, fit_quantile
        self.exposure_tolerance, self.iterations = exposure_tolerance, gauss_newton_iterations
        self.max_condition = max_condition  # rank threshold of eq. 32 for the paper's lines of action
        self.bodies = (self.robot.base,) + tuple(self.robot.links)
        self.body_names = tuple(b.name() for b in self.bodies)
        self.m = 3 + self.dynamics.n
        # Geometry is looked up by name: the observer's model plant (model errors) has none.
        # A link's surface holds the geometry of the bodies welded to it (``link_shapes``).
        geometry_bodies = [plant.GetBodyByName(body.name()) for body in self.bodies]
        self.surfaces = [self._surface(link_shapes(plant, scene_graph, body), grid_spacing, max_grid_points,
                                       min_grid_points)
                         for body in geometry_bodies]
        self._plant, self._geometry_bodies = plant, geometry_bodies
        self._faceted = [any(shape.kind == "mesh" for shape in surface.shapes) for surface in self.surfaces]
        # Per body: its shapes as the compiled search's arrays (None with a mesh: the numpy search).
        self._primitive_shapes = []
        for surface in self.surfaces:
            kinds = isolation_kernels.primitive_shapes(surface.shapes) if surface.shapes else None
            self._primitive_shapes.append(None if kinds is None else kinds + (
                np.array([shape.R_LG for shape in surface.shapes], float).reshape(-1, 3, 3),
                np.array([shape.p_LG for shape in surface.shapes], float).reshape(-1, 3)))

    def isolation_body(self, name: str) -> tuple[int, np.ndarray, np.ndarray]:
        """The body of the isolation's answers that the plant body ``name`` belongs to: itself, or the
        link (or base) it is welded to. Returns (index into ``bodies``, ``R_LB``, ``p_LB``): a point
        ``p_B`` of body ``name`` (its frame, m) is ``R_LB p_B + p_LB`` in that body's frame. Truth
        contacts on a welded body (a hand on the last link) are scored against this body.
        Raises ValueError for a body that is neither."""
        if name in self.body_names:
            return self.body_names.index(name), np.eye(3), np.zeros(3)
        if not self._plant.HasBodyNamed(name):
            raise ValueError(f"no body named {name!r} in the plant of the isolation's geometry")
        return isolation_body(self._plant, self._plant.GetBodyByName(name), self._geometry_bodies)

    @staticmethod
    def _surface(shapes, spacing, max_points, min_points) -> _Surface:
        if not shapes:
            return _Surface([], np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, int), np.zeros(3), 0.0, spacing)
        area = sum(surface_area(s) for s in shapes)
        # Coarser on large bodies, finer on small ones: a small link of a real arm (a few cm) would
        # otherwise get a few dozen seeds, too far apart for the search to find a narrow valley.
        spacing = max(min(spacing, float(np.sqrt(area / min_points))), float(np.sqrt(area / max_points)))
        points, normals, ids = [], [], []
        for k, shape in enumerate(shapes):
            p, n = surface_grid(shape, spacing)
            points.append(p @ shape.R_LG.T + shape.p_LG)
            normals.append(n @ shape.R_LG.T)
            ids.append(np.full(len(p), k))
        spheres = [bounding_sphere(s) for s in shapes]
        lo = np.min([c - r for c, r in spheres], axis=0)
        hi = np.max([c + r for c, r in spheres], axis=0)
        centre = (lo + hi) / 2
        radius = max(np.linalg.norm(c - centre) + r for c, r in spheres)
        return _Surface(shapes, np.vstack(points), np.vstack(normals), np.concatenate(ids), centre, radius, spacing)

    # -- configuration -----------------------------------------------------------------
    def _poses(self, q, workspace=None):
        poses = [self.dynamics.body_pose_in_base(q, body, workspace) for body in self.bodies]
        return [X.rotation().matrix() for X in poses], [X.translation() for X in poses]

    def _neighbours(self, R, p) -> list:
        """Per body, the shapes (in B) that can reach it at this configuration: (own shape id or -1, R_BG, p_BG, shape)."""
        centres = np.array([R[j] @ s.centre + p[j] for j, s in enumerate(self.surfaces)])
        radii = np.array([s.radius for s in self.surfaces])
        reach = np.linalg.norm(centres[:, None] - centres[None], axis=2) <= radii[:, None] + radii[None]
        poses = [[(R[j] @ shape.R_LG, R[j] @ shape.p_LG + p[j], shape) for shape in s.shapes] for j, s in enumerate(self.surfaces)]
        out = []
        for i, surface in enumerate(self.surfaces):
            near = []
            for j in np.flatnonzero(reach[i]) if surface.shapes else ():
                if j == i and len(poses[j]) == 1:
                    continue
                near += [(k if j == i else -1, R_BG, p_BG, shape) for k, (R_BG, p_BG, shape) in enumerate(poses[j])]
            out.append(near)
        return out

    def _buried(self, i, points_L, shape_ids, R, p, neighbours) -> np.ndarray:
        """Which points of body i (body frame) lie inside another collision shape at this configuration."""
        buried = np.zeros(len(points_L), bool)
        if not neighbours[i]:
            return buried
        x = points_L @ R[i].T + p[i]
        for own, R_BG, p_BG, shape in neighbours[i]:
            inside = within((x - p_BG) @ R_BG, shape, self.exposure_tolerance)
            buried |= inside & (shape_ids != own) if own >= 0 else inside
        return buried

    def exposed(self, body: int, points_in_body: np.ndarray, q: np.ndarray, workspace=None) -> np.ndarray:
        """Mask of the points of ``body`` (on its surface, body frame) not inside any other shape at ``q``."""
        points = np.atleast_2d(np.asarray(points_in_body, float))
        R, p = self._poses(q, workspace)
        return ~self._buried(body, points, self._project(body, points)[2], R, p, self._neighbours(R, p))

    def _project(self, i, points_L):
        """Closest points of body i's surface (body frame), their normals and shape ids."""
        best = None
        for k, shape in enumerate(self.surfaces[i].shapes):
            g, n = closest_surface_point((points_L - shape.p_LG) @ shape.R_LG, shape)
            g, n = g @ shape.R_LG.T + shape.p_LG, n @ shape.R_LG.T
            d = np.linalg.norm(g - points_L, axis=1)
            if best is None:
                best = [g, n, np.full(len(g), k), d]
            else:
                closer = d < best[3]
                best = [np.where(closer[:, None], g, best[0]), np.where(closer[:, None], n, best[1]),
                        np.where(closer, k, best[2]), np.minimum(d, best[3])]
        return best[0], best[1], best[2]

    # -- the fit ------------------------------------------------------------------------
    def _grid_chi2(self, Af, Am, r, D, N) -> np.ndarray:
        """``_fit``'s chi2 alone at many grid points (in one compiled call where the kernels are)."""
        if kernels.compiled():
            return isolation_kernels.fit_chi2(np.ascontiguousarray(Af), np.ascontiguousarray(Am),
                                              np.ascontiguousarray(r), D, N)
        return self._fit(Af, Am, r, D, N)[0]

    @staticmethod
    def _fit(Af, Am, r, D, N):
        """Pushing force at points ``D`` (from the body origin, in B) with normals ``N`` (in B).

        ``Af``, ``Am``: the whitened rows of the body-origin wrench map for
        force and moment. Returns (chi2, force in B, whitened error vectors,
        the whitened force maps at the points, their normal matrices).
        """
        A = Af[None] + np.einsum("ik,nkj->nij", Am, _skews(D))
        G = np.einsum("nki,nkj->nij", A, A)
        # Relative as well: maps projected off known contacts lose rank near them (a second point on a
        # known contact's body cannot tell a force along the line joining the two).
        G += (1e-12 + 1e-12 * np.trace(G, axis1=1, axis2=2))[:, None, None] * np.eye(3)
        g = np.einsum("nki,k->ni", A, r)
        f = np.linalg.solve(G, g[..., None])[..., 0]
        pull = np.sum(f * N, axis=1)
        if np.any(pull > 0):  # the constrained optimum has the force in the tangent plane
            y = np.linalg.solve(G, N[..., None])[..., 0]
            step = (np.maximum(pull, 0.0) / np.sum(N * y, axis=1))[:, None]
            f = f - step * y
        e = np.einsum("nij,nj->ni", A, f) - r
        return np.sum(e * e, axis=1), f, e, A, G

    def _refine(self, i, Af, Am, r, seeds_L, exposed_only, R, p, near, polish_ends: bool = False):
        """Gauss-Newton on body i's surface from ``seeds_L``: (chi2, points, forces, point covariances).

        Variable projection: the force is solved at each point, and the
        steps move the point along the surface with the Jacobian of the
        error projected off what a change of force explains. Seeds with
        ``exposed_only`` refuse steps into buried points (from exposed seeds
        they follow the burial boundary); the others step freely and get an
        infinite chi2 if they end buried. ``point covariances`` (body frame,
        3 x 3 each, rank 2 along the surface): from the same Jacobian.

        ``polish_ends``: on a mesh, also pattern-search (``_polish``) every place where seeds
        ended within ``MESH_POLISH_REACH`` of the best and Gauss-Newton still predicts a gain of
        more than ``STALLED_GAIN`` (its steps were refused: a mesh edge); the compiled search of
        primitive shapes has no such option.
        """
        Ri = R[i]
        compiled = self._compiled_shapes(i, near)
        if compiled is not None:  # the same search in one compiled call (observers.contacts.isolation_kernels)
            chi2, pts, normals, f, A, G = isolation_kernels.refine(
                np.ascontiguousarray(Af), np.ascontiguousarray(Am), np.ascontiguousarray(r),
                np.ascontiguousarray(seeds_L, float), np.asarray(exposed_only, bool), Ri, p[i], *compiled,
                self.exposure_tolerance, self.iterations, self.surfaces[i].spacing, CONVERGED_CHI2, _POLISH_OFFSETS,
                _POLISH_ROUNDS)
            return chi2, pts, f, _point_covariances(*self._surface_jacobian(Am, Ri, normals, f, A, G))
        pts, normals, ids, chi2, f, A, G, polished = self._descend(i, Af, Am, r, seeds_L, exposed_only, R, p, near)
        if polish_ends:
            # The pattern search slides over the mesh edges that Gauss-Newton stalls at: where its model
            # still predicts a gain (g' H^-1 g, its steps refused), not where it converged.
            e = np.einsum("nij,nj->ni", A, f) - r
            J = self._surface_jacobian(Am, Ri, normals, f, A, G)[0]
            g, H = np.einsum("nki,nk->ni", J, e), np.einsum("nki,nkj->nij", J, J)
            H += (1e-9 * np.trace(H, axis1=1, axis2=2) + 1e-18)[:, None, None] * np.eye(2)
            gain = np.einsum("ni,ni->n", g, np.linalg.solve(H, g[..., None])[..., 0])
            stalled = np.isfinite(chi2) & ~polished & (gain > STALLED_GAIN)
            k = np.flatnonzero(_distinct(pts, np.where(stalled, chi2, np.inf), np.min(chi2) + MESH_POLISH_REACH,
                                         0.5 * self.surfaces[i].spacing))
            self._polish_at(k, i, Af, Am, r, pts, normals, ids, chi2, f, A, G, R, p, near, MESH_POLISH_SHAPE)
        covariances = _point_covariances(*self._surface_jacobian(Am, Ri, normals, f, A, G))
        chi2 = np.where(~exposed_only & self._buried(i, pts, ids, R, p, near), np.inf, chi2)
        return chi2, pts, f, covariances

    def _descend(self, i, Af, Am, r, seeds_L, exposed_only, R, p, near):
        """``_refine``'s Gauss-Newton steps (numpy), and the pattern search where exposed-only seeds ran
        into a covered region: (points, normals, shape ids, chi2, forces, maps, normal matrices, polished)."""
        Ri = R[i]
        pts, normals, ids = self._project(i, seeds_L)
        chi2, f, e, A, G = self._fit(Af, Am, r, pts @ Ri.T, normals @ Ri.T)
        chi2 = np.where(exposed_only & self._buried(i, pts, ids, R, p, near), np.inf, chi2)
        step_limit = self.surfaces[i].spacing
        touched = np.zeros(len(pts), bool)  # exposed-only seeds whose steps ran into a covered region
        # A seed whose step was refused at both scales would take the same step again (its state is
        # unchanged): it stays where it is, and only the others step (the same answers, fewer queries).
        moving = np.ones(len(pts), bool)
        for _ in range(self.iterations):
            k = np.flatnonzero(moving)
            if not len(k):
                break
            J, t1, t2 = self._surface_jacobian(Am, Ri, normals[k], f[k], A[k], G[k])
            H = np.einsum("nki,nkj->nij", J, J)
            delta = -np.linalg.solve(H + 1e-9 * np.eye(2) * np.trace(H, axis1=1, axis2=2)[:, None, None] + 1e-18,
                                     np.einsum("nki,nk->ni", J, e[k])[..., None])[..., 0]
            norm = np.linalg.norm(delta, axis=1, keepdims=True)
            delta *= np.minimum(1.0, step_limit / np.maximum(norm, 1e-300))
            improved, gain = np.zeros(len(k), bool), np.zeros(len(pts))
            step = delta[:, :1] * t1 + delta[:, 1:] * t2
            for scale in (1.0, 0.25):
                trial, trial_n, trial_ids = self._project(i, pts[k] + scale * step)
                buried = exposed_only[k] & self._buried(i, trial, trial_ids, R, p, near)
                touched[k] |= buried
                c, tf, te, tA, tG = self._fit(Af, Am, r, trial @ Ri.T, trial_n @ Ri.T)
                c = np.where(buried, np.inf, c)
                better = (c < chi2[k]) & ~improved
                take = k[better]
                gain[take] = chi2[take] - c[better]
                pts[take], normals[take], ids[take] = trial[better], trial_n[better], trial_ids[better]
                chi2[take], f[take], e[take], A[take], G[take] = c[better], tf[better], te[better], tA[better], tG[better]
                improved |= better
                # With seeds at rest, scale 0.25 is tried all the same (its burial marks seeds that took 1.0).
                if improved.all() and len(k) == len(pts):
                    break
            moving[k] = improved
            # Converged once the seeds still in the running (within 25 of the best seed) stop improving.
            running = chi2 <= np.min(chi2) + 25.0
            if np.all((np.where(np.isfinite(gain), gain, np.inf) < CONVERGED_CHI2 * np.maximum(1.0, chi2))[running]):
                break
        polished = touched & np.isfinite(chi2)
        self._polish_at(np.flatnonzero(polished), i, Af, Am, r, pts, normals, ids, chi2, f, A, G, R, p, near)
        return pts, normals, ids, chi2, f, A, G, polished

    def _polish_at(self, k, i, Af, Am, r, pts, normals, ids, chi2, f, A, G, R, p, near,
                   shape=(_POLISH_ROUNDS, _POLISH_WIDTH)):
        """``_polish`` the search's points ``k``, in place (their normals, shape ids, maps too);
        ``shape``: its rounds and points a side."""
        if not len(k):
            return
        pts[k], chi2[k], f[k] = self._polish(i, Af, Am, r, pts[k], chi2[k], f[k], R, p, near, *shape)
        _, normals[k], ids[k] = self._project(i, pts[k])
        A[k], G[k] = self._fit(Af, Am, r, pts[k] @ R[i].T, normals[k] @ R[i].T)[3:]

    def _compiled_shapes(self, i, near):
        """The arguments of ``isolation_kernels.refine`` for body i's shapes and those that can cover it
        (``near[i]``), or None where the numpy search runs: the numpy backend, or a mesh among them."""
        own = self._primitive_shapes[i]
        if own is None or not kernels.compiled():
            return None
        near_shapes = isolation_kernels.primitive_shapes([shape for _, _, _, shape in near[i]])
        if near_shapes is None:
            return None
        count = len(near[i])
        R_BG = np.array([x[1] for x in near[i]]).reshape(count, 3, 3)
        p_BG = np.array([x[2] for x in near[i]]).reshape(count, 3)
        owner = np.array([x[0] for x in near[i]], np.int64)
        return own + (owner,) + near_shapes + (R_BG, p_BG)

    def _polish(self, i, Af, Am, r, pts, chi2, f, R, p, near, rounds: int = _POLISH_ROUNDS, width: int = _POLISH_WIDTH):
        """Pattern search on the exposed surface around ``pts``: where the optimum lies on the edge of a
        covered region, Gauss-Newton steps point into it and stall; a shrinking grid of exposed points
        slides along the edge. Returns (points, chi2, forces)."""
        Ri = R[i]
        radius = self.surfaces[i].spacing
        offsets = np.linspace(-1.0, 1.0, width)
        U, V = (a.ravel() for a in np.meshgrid(offsets, offsets))
        for _ in range(rounds):
            normals = self._project(i, pts)[1]
            t1, t2 = _tangents(normals)
            trial = (pts[:, None] + radius * (U[None, :, None] * t1[:, None] + V[None, :, None] * t2[:, None])).reshape(-1, 3)
            trial, trial_n, trial_ids = self._project(i, trial)
            c, tf = self._fit(Af, Am, r, trial @ Ri.T, trial_n @ Ri.T)[:2]
            c = np.where(self._buried(i, trial, trial_ids, R, p, near), np.inf, c).reshape(len(pts), -1)
            best = np.argmin(c, axis=1)
            rows = np.arange(len(pts))
            better = c[rows, best] < chi2
            pick = rows * c.shape[1] + best
            pts = np.where(better[:, None], trial[pick], pts)
            f = np.where(better[:, None], tf[pick], f)
            chi2 = np.where(better, c[rows, best], chi2)
            radius *= 0.3
        return pts, chi2, f

    @staticmethod
    def _surface_jacobian(Am, Ri, normals, f, A, G):
        """d(error)/d(point along two surface tangents), less what a change of force explains."""
        t1, t2 = _tangents(normals)
        J = np.stack([_cross_rows(t @ Ri.T, f) @ Am.T for t in (t1, t2)], axis=2)
        J -= np.einsum("nij,njk->nik", A, np.linalg.solve(G, np.einsum("nki,nkj->nij", A, J)))
        return J, t1, t2

    def _whitening(self, noise_covariance, rows: str = "decoupled"):
        m = self.rows_count(rows)
        if noise_covariance is None:
            return np.eye(m)
        S = np.asarray(noise_covariance, float)
        if S.shape != (m, m) or not np.all(np.isfinite(S)):
            raise ValueError(f"noise_covariance must be a finite {m} x {m} matrix ({rows} rows)")
        return np.linalg.inv(np.linalg.cholesky(0.5 * (S + S.T)))

    def rows_count(self, rows: str = "decoupled") -> int:
        """The residual rows a fit uses: ``decoupled`` (moment and joints, ``residuals[3:]``: 3+n)
        or ``all`` (with the force rows, which read the base linear velocity: 6+n)."""
        if rows not in ROWS:
            raise ValueError(f"rows must be one of {ROWS}, got {rows!r}")
        return self.m + (3 if rows == "all" else 0)

    def max_known_contacts(self, rows: str = "decoupled") -> int:
        """How many known contacts ``isolate`` can hold while a new one stays overdetermined: each
        known contact takes 3 rows (its force), the new one 5, and at least one must be left over."""
        return max(0, (self.rows_count(rows) - SURFACE_PARAMETERS - 1) // 3)

    def fit_rows(self, known: int = 0) -> str:
        """The rows a fit of a new contact with ``known`` contacts held uses (module ``fit_rows``)."""
        return fit_rows(self.dynamics.n, known)

    def force_maps(self, contacts, q: np.ndarray, workspace=None, rows: str = "decoupled") -> np.ndarray:
        """m x 3k: the ``rows``' maps of pure forces (in B) at ``contacts``
        (``KnownContact``s), side by side (eq. 22 or 3 at each point, force columns)."""
        first = 6 + self.dynamics.n - self.rows_count(rows)
        columns = []
        for c in contacts:
            point = np.asarray(c.point_in_body, float)
            if point.shape != (3,) or not np.all(np.isfinite(point)) or not 0 <= c.body < len(self.bodies):
                raise ValueError(f"a known contact needs a body index in [0, {len(self.bodies)}) and a finite "
                                 f"3-vector point, got body {c.body}, point {c.point_in_body}")
            columns.append(contact_map(self.dynamics, q, self.bodies[c.body], point, self.coordinates,
                                       workspace)[first:, :3])
        return np.hstack(columns) if columns else np.zeros((self.rows_count(rows), 0))

    def held_point_covariance(self, contacts, q: np.ndarray, workspace=None, rows: str = "decoupled") -> np.ndarray:
        """m x m: what the points' own uncertainty adds to the noise of residuals that hold them.

        A point off by ``d`` (in B) moves its force's moment by ``d x f``, so the rows move by
        ``-A_m [f]^ d`` (``A_m``: the body map's moment columns); with ``d`` of covariance ``E``,
        that adds ``A_m [f]^ E [f]^T A_m^T``. ``E`` is the contact's ``point_covariance`` (its
        isolation's, turned into B) where it has one: the directions its data fixed stay tight, so
        a well-placed point with one loose direction does not drown a new contact's signal;
        otherwise ``point_sigma^2`` in every direction (conservative; an ambiguous contact's point,
        infinite sigma, to within its body's bounding diameter). Linear in the point error, at the
        contact's last force estimate. Contacts without both a sigma and a force are held as exact."""
        m = self.rows_count(rows)
        first = 6 + self.dynamics.n - m
        C = np.zeros((m, m))
        for c in contacts:
            if not (c.point_sigma > 0 and c.force_in_base is not None and np.all(np.isfinite(c.force_in_base))):
                continue
            A_m = contact_map(self.dynamics, q, self.bodies[c.body], np.zeros(3), self.coordinates,
                              workspace)[first:, 3:]
            J = A_m @ _skews(np.asarray(c.force_in_base, float)[None])[0]
            if np.isfinite(c.point_sigma) and c.point_covariance is not None and np.all(np.isfinite(c.point_covariance)):
                R_BL = self.dynamics.body_pose_in_base(q, self.bodies[c.body], workspace).rotation().matrix()
                J = J @ R_BL
                C += J @ np.asarray(c.point_covariance, float) @ J.T
                continue
            sigma = c.point_sigma if np.isfinite(c.point_sigma) else 2.0 * self.surfaces[c.body].radius
            C += sigma ** 2 * (J @ J.T)
        return C

    @one_blas_thread
    def contact_forces(self, residuals: np.ndarray, q: np.ndarray, contacts, noise_covariance=None,
                       workspace=None, rows: str = "decoupled") -> ContactForces:
        """The forces of ``contacts`` (``KnownContact``s) that best explain the ``rows`` of
        ``residuals`` in noise units (``noise_covariance``: of those rows): the weighted least
        squares of the stacked maps, with its covariance ``(A' S^-1 A)^+`` and what it leaves
        unexplained. The points' own uncertainty (``held_point_covariance``) adds to the noise."""
        m = self.rows_count(rows)
        contacts = tuple(contacts)
        if noise_covariance is not None and any(c.point_sigma > 0 for c in contacts):
            # The points' uncertainty scales with their forces: those of a first pass where not given.
            first_pass = self.contact_forces(residuals, q, [dataclasses.replace(c, point_sigma=0.0) for c in contacts],
                                             noise_covariance, workspace, rows).forces_in_base
            contacts = tuple(c if c.force_in_base is not None and np.all(np.isfinite(c.force_in_base))
                             else dataclasses.replace(c, force_in_base=f) for c, f in zip(contacts, first_pass))
            noise_covariance = np.asarray(noise_covariance, float) + self.held_point_covariance(contacts, q, workspace,
                                                                                                rows)
        W = self._whitening(noise_covariance, rows)
        r = W @ np.asarray(residuals, float)[6 + self.dynamics.n - m:]
        A = W @ self.force_maps(contacts, q, workspace, rows)
        U, s, Vt = np.linalg.svd(A, full_matrices=False)
        rank = int(np.sum(s > (s[0] if len(s) else 0.0) * 1e-9))
        inverse = Vt[:rank].T / s[:rank]
        g = inverse @ (U[:, :rank].T @ r)
        e = A @ g - r
        return ContactForces(g.reshape(-1, 3), inverse @ inverse.T, float(e @ e), m - rank, rank)

    @one_blas_thread
    def isolate(self, residuals: np.ndarray, q: np.ndarray, noise_covariance: np.ndarray | None = None,
                method: str = "surface_fit", workspace=None, known: tuple = (),
                rows: str = "decoupled") -> IsolationResult:
        """Isolate from ``residuals`` (6+n, the observer's) at joint angles ``q``.

        ``noise_covariance``: the (3+n) x (3+n) covariance of the noise of the
        decoupled rows ``residuals[3:]`` (None: unit, unweighted).
        ``workspace``: the ``DynamicsWorkspace`` for the dynamics queries (a
        block passes the one in its Context; default: the dynamics' default
        workspace of the calling thread). The locator itself holds no mutable
        state, so one locator can serve several Contexts and threads.
        ``known``: contacts already isolated (``KnownContact``: a body and a point on it), whose
        forces are unknown and fitted jointly with the new contact's: the new contact is isolated
        on what they cannot explain (variable projection: every map and the residuals are
        projected off the span of the known contacts' whitened force maps, so each ``chi2`` is
        the joint minimum over every force). ``surface_fit`` only; at most
        ``max_known_contacts(rows)``.
        ``rows``: ``decoupled`` (default) or ``all``, the force rows too (``surface_fit`` only;
        ``noise_covariance`` then covers all 6+n rows): where the decoupled rows leave too few
        to spare (a third contact in sequence on a 7-joint arm).
        """
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        known = tuple(known)
        if known and method != "surface_fit":
            raise ValueError(f"isolation with known contacts needs method 'surface_fit', got {method!r}")
        m = self.rows_count(rows)
        if method == "decoupled" and self.rows_count("decoupled") - SURFACE_PARAMETERS < 1:
            raise ValueError(f"method 'decoupled' (Sect. 5.2) needs more than {SURFACE_PARAMETERS} decoupled rows "
                             f"(3 joints or more), this robot has {self.rows_count('decoupled')}")
        if m - SURFACE_PARAMETERS < 1:
            raise ValueError(f"the {m} {rows} residual rows do not overdetermine a contact's {SURFACE_PARAMETERS} "
                             f"unknowns: use rows='all' (fit_rows)")
        if len(known) > self.max_known_contacts(rows):
            raise ValueError(f"at most {self.max_known_contacts(rows)} known contacts leave a new contact "
                             f"overdetermined on {m} residual rows, got {len(known)}")
        residuals, q = np.asarray(residuals, float), np.asarray(q, float)
        first = 6 + self.dynamics.n - m
        if known and noise_covariance is not None:  # the known points' own uncertainty is noise to the new fit
            noise_covariance = np.asarray(noise_covariance, float) + self.held_point_covariance(known, q, workspace, rows)
        W = self._whitening(noise_covariance, rows)
        r = W @ residuals[first:]
        R, p = self._poses(q, workspace)
        near = self._neighbours(R, p)
        bodies = list(range(len(self.bodies)))
        span = known_basis(W @ self.force_maps(known, q, workspace, rows)) if known else None
        P = np.eye(len(r)) - span @ span.T if known else None
        if P is not None:
            r = P @ r
        maps = {}
        for i in bodies:
            A = contact_map(self.dynamics, q, self.bodies[i], np.zeros(3), self.coordinates, workspace)[first:]
            maps[i] = (A, W @ A if P is None else P @ (W @ A))
        # The best pure force on any line, per body: a lower bound on its surface fit, and that fit itself
        # when the line enters the body's exposed surface (the residuals depend on the line only).
        chi2_line, wrenches, solved = pure_force_fits(np.array([maps[i][1] for i in bodies]), r)
        bounds = dict(zip(bodies, chi2_line))
        lines = dict(zip(bodies, wrenches))
        fits, pending = [], []
        reach = max(EXACT_MARGIN, self.ambiguity_margin) ** 2
        for k in np.argsort(chi2_line):  # best line first: the rest stop mattering once one is exact
            i = bodies[k]
            if not self.surfaces[i].shapes:
                # A body without collision geometry has no surface to place a point on: it stays a candidate at
                # its best line's chi2 (a lower bound of whatever surface it has), so a contact on it cannot be
                # explained away by another body's confident answer; it is never isolated itself (no point).
                fits.append(Candidate(i, self.body_names[i], np.full(3, np.nan), np.full(3, np.nan), wrenches[k][:3],
                                      float(chi2_line[k]), np.nan))
                fits.sort(key=lambda c: c.chi2)
                continue
            if fits and chi2_line[k] > fits[0].chi2 + reach:
                pending.append(i)
                continue
            exact = self._line_candidate(i, wrenches[k], chi2_line[k], R, p, near) \
                if method == "surface_fit" and solved[k] else None
            if exact is not None:
                fits.append(exact)
                fits.sort(key=lambda c: c.chi2)
            else:
                pending.append(i)
        # The others need a search of their surface if they can matter: be the best, be within the
        # ambiguity margin of it (a candidate), or set the margin up to EXACT_MARGIN.
        def limit():
            if not fits:
                return np.inf
            runner_up = fits[1].chi2 if len(fits) > 1 else np.inf
            return max(min(runner_up, fits[0].chi2 + EXACT_MARGIN ** 2), fits[0].chi2 + self.ambiguity_margin ** 2)

        def search(j, grid_seeds=GRID_SEEDS, polish_ends=False):
            return self._body_fit(j, maps[j], r, residuals, q, R, p, near, method, lines[j], workspace,
                                  paper_lines=not known and rows == self.fit_rows(), grid_seeds=grid_seeds,
                                  polish_ends=polish_ends)

        searched = set()
        while pending and bounds[pending[0]] < limit():
            j = pending.pop(0)
            fit = search(j)
            searched.add(j)
            if fit is not None:
                fits.append(fit)
                fits.sort(key=lambda c: c.chi2)
        if method == "surface_fit" and fits:
            # A searched body that could decide the answer (its best line within MODEL_MARGIN_EXACT_BEYOND of
            # the best fit): a valley its search missed, or a mesh edge its descent stalled at, would overstate
            # a margin, or make another body the answer. Search it again: from more of its grid, or on a mesh
            # from where its descent ended.
            level = fits[0].chi2 + MODEL_MARGIN_EXACT_BEYOND ** 2
            for j in sorted(searched):
                if bounds[j] < level:
                    again = search(j, DECIDING_GRID_SEEDS, polish_ends=self._faceted[j])
                    k = next((k for k, c in enumerate(fits) if c.body == j), None)
                    if again is not None and (k is None or again.chi2 < fits[k].chi2):
                        fits = [c for c in fits if c.body != j] + [again]
            fits.sort(key=lambda c: c.chi2)
        margins = None
        if method == "surface_fit" and len(fits) > 1 and np.all(np.isfinite(fits[0].point_in_body)) and \
                self.ambiguity_margin ** 2 <= fits[1].chi2 - fits[0].chi2 < MODEL_MARGIN_EXACT_BEYOND ** 2:
            # A margin that could decide: the models' comparison (their tangent spaces can differ).
            margins = self._model_margins([(c.chi2, c) for c in fits], {c.body: maps[c.body][1] for c in fits}, R, span)
        result = self._decide(fits, min((bounds[i] for i in pending), default=np.inf),
                              dof=m - SURFACE_PARAMETERS - 3 * len(known), margins=margins)
        if result.status == "isolated" and not np.isfinite(result.point_sigma_m):
            # The exact line's point: its covariance from the surface Jacobian there, wider where the line
            # enters the body again at another exposed point (its spread, in every direction).
            covariance = self._point_covariance(result.body, maps[result.body][1], r, result.point_in_body, R, p)
            sigma = max(result.candidates[0].point_spread_m, largest_sigma(covariance))
            result = dataclasses.replace(result, point_sigma_m=sigma,
                                         point_covariance=widened_covariance(covariance, sigma))
        return result

    def surface_spread(self, result: IsolationResult, residuals: np.ndarray, q: np.ndarray,
                       noise_covariance: np.ndarray | None = None, workspace=None, rows: str = "decoupled") -> float:
        """How far from an isolated ``result``'s point the exposed grid points of its body that fit
        within the ambiguity margin of it lie (m; at most the body's bounding diameter).

        The profile of the fit over the body's surface, where the answer's local (Gauss-Newton)
        sigma is a linearization: on data whose signal is a few noise units (an impact's impulse),
        the valley of points that fit alike is wider than the local curvature says."""
        if result.status != "isolated":
            raise ValueError(f"surface_spread needs an isolated result, got {result.status!r}")
        i, m = result.body, self.rows_count(rows)
        first = 6 + self.dynamics.n - m
        W = self._whitening(noise_covariance, rows)
        r = W @ np.asarray(residuals, float)[first:]
        R, p = self._poses(np.asarray(q, float), workspace)
        surface = self.surfaces[i]
        grid = np.flatnonzero(~self._buried(i, surface.points, surface.shape_of_point, R, p, self._neighbours(R, p)))
        if not len(grid):
            return 0.0
        WA = W @ contact_map(self.dynamics, q, self.bodies[i], np.zeros(3), self.coordinates, workspace)[first:]
        chi2 = self._grid_chi2(WA[:, :3], WA[:, 3:], r, surface.points[grid] @ R[i].T, surface.normals[grid] @ R[i].T)
        alike = surface.points[grid][chi2 <= result.chi2 + self.ambiguity_margin ** 2]
        if not len(alike):
            return 0.0
        return float(min(np.max(np.linalg.norm(alike - result.point_in_body, axis=1)), 2.0 * surface.radius))

    @one_blas_thread
    def isolate_pair(self, residuals: np.ndarray, q: np.ndarray, noise_covariance: np.ndarray | None = None,
                     workspace=None, rows: str = "all", seeds_per_body: tuple = (16, 23), seeds_per_pair: int = 3,
                     iterations: int = 12, partners: int = 4, extra_starts: dict | None = None,
                     alternations: int = 2) -> "PairResult":
        """Isolate two contacts that act at once, on two distinct bodies.

        The same noise-weighted pushing-force fit as ``isolate``, extended to two points: for
        every pair of bodies, ``min |W (A_a(p_a) f_a + A_b(p_b) f_b - r)|^2`` over exposed points
        ``p_a``, ``p_b`` and forces pushing into their surfaces. Ten unknowns: on a 7-joint arm
        only all 13 rows (``rows="all"``, the default; ``noise_covariance`` is theirs) leave any
        to spare. Per pair: seeds from the best ``seeds_per_pair`` of ``n`` x ``n`` exposed grid
        points for each ``n`` of ``seeds_per_body`` (the six forces solved at each combination;
        two grids of different sizes restart the local search from other points, so that a pair
        of bodies whose best fit one grid's starts miss does not lose its place, and the margin,
        to another that they reach) and
        from the best of every exposed grid point's exact partner (``_pair_line_seeds``), then
        ``iterations`` of
        Levenberg-Marquardt on both points at once along their surfaces (variable projection:
        the six forces solved at every step). Each point's sigma comes from the joint Jacobian
        of both points (the forces re-solved).
        ``isolated``: the best pair fits (``chi2`` within the ``fit_quantile`` quantile of a
        chi-square with the rows less 10) and every other pair of bodies misses by
        ``ambiguity_margin``; ``ambiguous``: the pairs within it are listed; ``no_fit``: no pair
        fits. The pair searches are local: a margin is exact only as far as the seeds reach.
        ``extra_starts``: more seeds, ``{(a, b): [(point on a, point on b), ...]}`` (body indices,
        ``a < b``, body frames), where another search found a better start.
        The descents are local, so the best ``alternations`` pairs are checked: each of their
        contacts held at its point, the other is isolated on what is left (``isolate`` with it
        known: exact per body); a body that fits so better than its pair's descent found, and
        better than the runner-up, starts that pair's descent again from those points (noiseless
        pairs: 7 of 90 missed without, links 1 and 3 isolated as links 1 and 4 with a margin of 9).
        """
        from itertools import combinations

        m = self.rows_count(rows)
        first = 6 + self.dynamics.n - m
        residuals, q = np.asarray(residuals, float), np.asarray(q, float)
        W = self._whitening(noise_covariance, rows)
        r = W @ residuals[first:]
        R, p = self._poses(q, workspace)
        near = self._neighbours(R, p)
        maps, seeds = {}, {}
        for i in range(len(self.bodies)):
            surface = self.surfaces[i]
            if not surface.shapes:
                continue
            exposed = np.flatnonzero(~self._buried(i, surface.points, surface.shape_of_point, R, p, near))
            if not len(exposed):
                continue
            picks = [exposed[np.unique(np.linspace(0, len(exposed) - 1, count).astype(int))]
                     for count in np.atleast_1d(seeds_per_body)]
            WA = W @ contact_map(self.dynamics, q, self.bodies[i], np.zeros(3), self.coordinates, workspace)[first:]
            maps[i] = WA
            D = surface.points[exposed] @ R[i].T
            F = WA[None, :, :3] + np.einsum("ik,nkj->nij", WA[:, 3:], _skews(D))
            # Every exposed grid point for the exact partners (with the projector off each one's force map), a
            # subsample for the combinations.
            seeds[i] = (surface.points[exposed], F, [np.searchsorted(exposed, pick) for pick in picks], exposed)
        shapes = {i: self._compiled_shapes(i, near) for i in seeds}  # None: the numpy twins run
        line_fits = self._pair_line_fits(seeds, maps, r, partners)
        fits = []
        for a, b in combinations(sorted(seeds), 2):
            # Seeds: the best combinations of grid points (the six forces solved at each), and a grid point on
            # one body with the other's exact best point given it (its best line of action on what the held
            # contact leaves, where the line enters its exposed surface).
            (Pa_all, Fa_all, kas, _), (Pb_all, Fb_all, kbs, _) = seeds[a], seeds[b]
            starts = []
            for ka, kb in zip(kas, kbs):  # each grid of seeds_per_body: restarts from other grid points
                Pa, Fa, Pb, Fb = Pa_all[ka], Fa_all[ka], Pb_all[kb], Fb_all[kb]
                chi2 = self._pair_grid_chi2(Fa, Fb, r)
                starts += [(Pa[k // len(Fb)], Pb[k % len(Fb)]) for k in np.argsort(chi2)[:seeds_per_pair]]
            for held, moving in ((a, b), (b, a)):
                for p_held, p_moving, _ in self._pair_line_seeds(held, moving, seeds, line_fits, R, p, partners):
                    starts.append((p_held, p_moving) if held == a else (p_moving, p_held))
            starts += [tuple(np.asarray(x, float) for x in start) for start in (extra_starts or {}).get((a, b), ())]
            fits += self._pair_descent(a, b, np.array([x[0] for x in starts]), np.array([x[1] for x in starts]),
                                       maps, r, R, p, near, iterations, shapes)
        best_per_pair = _best_per_pair(fits)
        ranked = sorted(best_per_pair.values(), key=lambda f: f[0])
        again = self._pair_alternations(residuals, q, noise_covariance, workspace, rows, ranked[:alternations],
                                        best_per_pair, ranked[1][0] if len(ranked) > 1 else np.inf, set(seeds))
        for (a, b), starts in again.items():
            fits += self._pair_descent(a, b, np.array([x[0] for x in starts]), np.array([x[1] for x in starts]),
                                       maps, r, R, p, near, iterations, shapes)
        if again:
            best_per_pair = _best_per_pair(fits)
            ranked = sorted(best_per_pair.values(), key=lambda f: f[0])
        if not ranked:
            return PairResult("no_fit")
        chi2, first_contact, second_contact = ranked[0]
        margins = self._model_margins(ranked, maps, R)
        margin = min(margins[1:]) if len(ranked) > 1 else np.inf
        common = dict(chi2=float(chi2), margin=float(margin), contacts=(first_contact, second_contact),
                      candidates=tuple(ranked))
        if chi2 > chi2_quantile(self.fit_quantile, max(1, m - 2 * SURFACE_PARAMETERS)):
            return PairResult("no_fit", **common)
        if margin < self.ambiguity_margin:
            return PairResult("ambiguous", ambiguous=tuple(f for f, d in zip(ranked, margins)
                                                         if d < self.ambiguity_margin), **common)
        return PairResult("isolated", **common)

    def _model_margins(self, ranked, maps, R, span: np.ndarray | None = None) -> list:
        """Each fit's margin to the best (``ranked[0]``), in noise standard deviations: the normal
        deviate of the probability that, were that fit's contacts the truth, noise would make the
        best fit better than it by as much as it does (the tangent spaces of both models,
        linearised at their fits; ``_beaten_probability``), and never more than
        ``sqrt(chi2 - chi2_best)``. ``ranked``: ``(chi2, Candidate, ...)`` per fit, best first (one
        contact or a pair); ``maps``: each body's whitened map; ``span``: an orthonormal basis of
        what the known contacts' forces explain (projected off the residuals and the maps).

        Where two models' tangent spaces coincide (two bodies whose fits nearly coincide) the noise
        moves their chi2 difference by about twice the classical margin, and the two margins are
        equal. Where they differ (two pairs of 10 parameters on 13 rows, or two points on bodies
        that different joints see) the noise moves the difference like a difference of
        chi-squares: a wrong pair beat the true one by 2 in 3 of 22 study answers isolated with
        margins of 2 to 3 (seed 11: points 24-77 cm off, sigmas of 2-16 mm)."""
        from statistics import NormalDist

        best = ranked[0]
        y_best, V_best = self._linearisation(best, maps, R, span)
        n = _standard_normal_sample(len(y_best))
        n_best = n @ V_best
        margins = [0.0]
        for fit in ranked[1:]:
            classical = np.sqrt(max(fit[0] - best[0], 0.0))
            if classical >= MODEL_MARGIN_EXACT_BEYOND or not all(np.all(np.isfinite(c.point_in_body)) for c in fit[1:]):
                margins.append(classical)  # a tail the sample cannot resolve, or a body with no surface
                continue
            y, V = self._linearisation(fit, maps, R, span)
            beaten = _beaten_probability(n @ V, n_best + (y - y_best) @ V_best, fit[0] - best[0])
            deviate = np.inf if beaten == 0.0 else 0.0 if beaten >= 0.5 else NormalDist().inv_cdf(1.0 - beaten)
            margins.append(float(min(classical, max(deviate, 0.0))))
        return margins

    def _linearisation(self, fit, maps, R, span: np.ndarray | None = None):
        """A fit's whitened prediction (m) and an orthonormal basis (m x k) of what its model's
        tangent space at the fit leaves: each contact's force (3) and point along its surface (2),
        and ``span`` (the known contacts' forces)."""
        _, *contacts = fit
        columns, prediction = [] if span is None else [span], 0.0
        for c in contacts:
            A = self._point_force_map(c.body, c.point_in_body, maps, R, None)
            prediction = prediction + A @ c.force_in_base
            columns.append(A)
            normal = self._project(c.body, np.asarray(c.point_in_body, float)[None])[1]
            for t in _tangents(normal):  # a step t of the point moves the force's moment by (R t) x f
                columns.append((maps[c.body][:, 3:] @ cross(R[c.body] @ t[0], c.force_in_base))[:, None])
        U, sv, _ = np.linalg.svd(np.hstack(columns), full_matrices=True)
        rank = int(np.sum(sv > 1e-10 * sv[0]))
        return prediction, U[:, rank:]

    def _pair_alternations(self, residuals, q, noise_covariance, workspace, rows, pairs, best_per_pair,
                           runner_up: float, bodies: set) -> dict:
        """``isolate_pair``'s check of its best ``pairs``: ``{(a, b): [(point on a, point on b)]}``, the
        starts of the pairs whose descent missed a better fit, found by holding each contact of a
        pair and isolating the other on what is left."""
        again = {}
        for _, *contacts in pairs:
            for k, held in enumerate(contacts):
                alt = self.isolate(residuals, q, noise_covariance, workspace=workspace,
                                   known=(KnownContact(held.body, held.point_in_body),), rows=rows)
                for found in alt.candidates:
                    key = tuple(sorted((held.body, found.body)))
                    if found.body == held.body or found.body not in bodies or \
                            not np.all(np.isfinite(found.point_in_body)):
                        continue
                    listed = best_per_pair[key][0] if key in best_per_pair else np.inf
                    if found.chi2 < min(listed, runner_up) - 1e-9 * max(1.0, found.chi2):
                        points = {held.body: held.point_in_body, found.body: found.point_in_body}
                        again.setdefault(key, []).append((points[key[0]], points[key[1]]))
        return again

    def _pair_line_fits(self, seeds, maps, r, count) -> dict:
        """Per held body h and moving body j, ``pure_force_fits`` of j's map on the rows projected off the
        force map at each exposed grid point of h: ``{(h, j): (chi2, wrenches)}``. Compiled, one call per
        held body for all moving bodies (``isolation_kernels.pair_line_fits``), exact at the ``count`` best
        points of each (bit for bit the numpy fits' arithmetic) and inf where a lower bound shows a point
        is not among them; numpy: exact everywhere."""
        bodies = sorted(seeds)
        out = {}
        for h in bodies:
            others = [j for j in bodies if j != h]
            U = np.linalg.svd(seeds[h][1], full_matrices=False)[0]
            P = np.eye(len(r))[None] - np.einsum("nik,njk->nij", U, U)
            if kernels.compiled():
                chi2, wrenches = isolation_kernels.pair_line_fits(
                    P, np.ascontiguousarray(np.array([maps[j] for j in others])), np.ascontiguousarray(r), count)
                out.update({(h, j): (chi2[k], wrenches[k]) for k, j in enumerate(others)})
                continue
            for j in others:
                out[(h, j)] = pure_force_fits(P @ maps[j], P @ r, check=False)[:2]
        return out

    def _pair_line_seeds(self, held, moving, seeds, line_fits, R, p, count: int = 6) -> list:
        """(point on ``held``, point on ``moving``, chi2) for each of the ``count`` best seed points of
        ``held`` (``_pair_line_fits``): the moving body's point is where its best line of action (on the rows
        projected off the held contact) enters its exposed surface; the grid point nearest the line where
        it does not."""
        points = seeds[held][0]
        chi2, wrenches = line_fits[(held, moving)]
        surface = self.surfaces[moving]
        grid = seeds[moving][3]
        out = []
        for k in np.argsort(chi2)[:count]:
            f, m = wrenches[k][:3], wrenches[k][3:]
            if f @ f == 0:
                continue
            p_L, u_L = _line_in_body(R[moving], f, m)
            hit = entry_point(p_L, u_L, surface.shapes)
            if hit is None and len(grid):
                hit = surface.points[grid[np.argmin(_distance2_to_line(surface.points[grid], p_L, u_L))]]
            if hit is not None:
                out.append((points[k], hit, float(chi2[k])))
        return out

    @staticmethod
    def _pair_grid_chi2(Fa, Fb, r) -> np.ndarray:
        """The six forces' chi2 (``_pair_forces``'s least squares) at every combination of the force maps
        ``Fa[i]`` and ``Fb[j]`` (m x 3 each), as ``chi2[i * len(Fb) + j]``; compiled where the kernels are."""
        if kernels.compiled():
            return isolation_kernels.pair_grid_chi2(np.ascontiguousarray(Fa), np.ascontiguousarray(Fb),
                                                    np.ascontiguousarray(r))
        A = np.concatenate([np.repeat(Fa, len(Fb), axis=0), np.tile(Fb, (len(Fa), 1, 1))], axis=2)
        G = np.einsum("nki,nkj->nij", A, A)
        G += (1e-12 + 1e-12 * np.trace(G, axis1=1, axis2=2))[:, None, None] * np.eye(6)
        g = np.einsum("nki,k->ni", A, r)
        return r @ r - np.einsum("ni,ni->n", g, np.linalg.solve(G, g[..., None])[..., 0])

    def _pair_forces(self, a, b, pa, pb, maps, r, R):
        """Per seed, the six forces (unconstrained least squares) and the whitened error at points
        ``pa`` on body a and ``pb`` on body b (body frames, (S, 3) each)."""
        F = [maps[i][None, :, :3] + np.einsum("ik,nkj->nij", maps[i][:, 3:], _skews(x @ R[i].T))
             for i, x in ((a, pa), (b, pb))]
        A = np.concatenate(F, axis=2)
        G = np.einsum("nki,nkj->nij", A, A)
        G += (1e-12 + 1e-12 * np.trace(G, axis1=1, axis2=2))[:, None, None] * np.eye(6)
        f = np.linalg.solve(G, np.einsum("nki,k->ni", A, r)[..., None])[..., 0]
        return f, np.einsum("nij,nj->ni", A, f) - r, A, G

    def _pair_descent(self, a, b, seeds_a, seeds_b, maps, r, R, p, near, iterations, shapes=None) -> list:
        """Levenberg-Marquardt from each seed pair on both surfaces at once: [(chi2, Candidate a, Candidate b)].

        The Jacobian along each point's two surface tangents is the variable-projection one
        (Kaufman's: the error's change at fixed forces, projected off what the forces explain).
        A step that would take an exposed pair of points inside another body is refused (a descent
        that walked into a neighbour's cover dropped every start of links 4 and 7 in one study case,
        and the next pair got a margin of 15); a fit whose point ends buried (a start there) is dropped; one whose force pulls is refitted with that
        force in its tangent plane (the pushing constraint active)."""
        compiled = [self._compiled_shapes(i, near) if shapes is None else shapes[i] for i in (a, b)]
        if compiled[0] is not None and compiled[1] is not None:  # the same descent in one compiled call
            chi2, pa, na, pb, nb, f, buried = isolation_kernels.pair_descent(
                np.ascontiguousarray(maps[a]), R[a], p[a], *compiled[0], np.ascontiguousarray(maps[b]), R[b], p[b],
                *compiled[1], np.ascontiguousarray(r), np.ascontiguousarray(seeds_a, float),
                np.ascontiguousarray(seeds_b, float), iterations,
                min(self.surfaces[a].spacing, self.surfaces[b].spacing), CONVERGED_CHI2, self.exposure_tolerance)
        else:
            chi2, pa, na, pb, nb, f, buried = self._pair_steps(a, b, seeds_a, seeds_b, maps, r, R, p, near, iterations)
        return self._pair_answers(a, b, chi2, pa, na, pb, nb, f, buried, maps, r, R, p, compiled)

    def _pair_steps(self, a, b, seeds_a, seeds_b, maps, r, R, p, near, iterations):
        """``_pair_descent``'s steps in numpy (twin of ``isolation_kernels.pair_descent``): (chi2, points and
        normals on a, on b, the six forces, buried)."""
        def inside(xa, ids_a, xb, ids_b):
            return self._buried(a, xa, ids_a, R, p, near) | self._buried(b, xb, ids_b, R, p, near)

        pa, na, ids_a = self._project(a, seeds_a)
        pb, nb, ids_b = self._project(b, seeds_b)
        buried = inside(pa, ids_a, pb, ids_b)
        f, e, A, G = self._pair_forces(a, b, pa, pb, maps, r, R)
        chi2 = np.sum(e * e, axis=1)
        damping = np.full(len(pa), 1e-3)
        limit = min(self.surfaces[a].spacing, self.surfaces[b].spacing)
        for _ in range(iterations):
            ta, tb = _tangents(na), _tangents(nb)
            # A step t of a point moves its force's moment by t x f: the moment columns of its body's map.
            columns = [_cross_rows(t @ R[a].T, f[:, :3]) @ maps[a][:, 3:].T for t in ta]
            columns += [_cross_rows(t @ R[b].T, f[:, 3:]) @ maps[b][:, 3:].T for t in tb]
            J = np.stack(columns, axis=2)
            J -= np.einsum("nij,njk->nik", A, np.linalg.solve(G, np.einsum("nki,nkj->nij", A, J)))
            H = np.einsum("nki,nkj->nij", J, J)
            grad = np.einsum("nki,nk->ni", J, e)
            scale = np.einsum("nii->ni", H)
            step = -np.linalg.solve(H + (damping[:, None] * scale + 1e-18)[..., None] * np.eye(4),
                                    grad[..., None])[..., 0]
            for half in (step[:, :2], step[:, 2:]):
                norm = np.linalg.norm(half, axis=1, keepdims=True)
                half *= np.minimum(1.0, limit / np.maximum(norm, 1e-300))
            qa, ma, qids_a = self._project(a, pa + step[:, :1] * ta[0] + step[:, 1:2] * ta[1])
            qb, mb, qids_b = self._project(b, pb + step[:, 2:3] * tb[0] + step[:, 3:] * tb[1])
            qf, qe, qA, qG = self._pair_forces(a, b, qa, qb, maps, r, R)
            chi2_before = chi2
            trial = np.sum(qe * qe, axis=1)
            trial_inside = inside(qa, qids_a, qb, qids_b)
            better = (trial < chi2) & (buried | ~trial_inside)  # an exposed pair stays exposed
            buried = np.where(better, trial_inside, buried)
            keep = better[:, None]
            pa, na, pb, nb = (np.where(keep, x, y) for x, y in ((qa, pa), (ma, na), (qb, pb), (mb, nb)))
            f, e, chi2 = np.where(keep, qf, f), np.where(keep, qe, e), np.where(better, trial, chi2)
            A, G = np.where(keep[..., None], qA, A), np.where(keep[..., None], qG, G)
            gain = np.where(better, chi2_before - chi2, 0.0)
            damping = np.where(better, damping / 3.0, damping * 4.0)
            # Converged once the seeds still in the running (within 25 of the best) gain nothing worth a step.
            running = chi2 <= np.min(chi2) + 25.0
            if np.all((gain < CONVERGED_CHI2 * np.maximum(1.0, chi2))[running] & (damping[running] > 1.0)):
                break
        return chi2, pa, na, pb, nb, f, buried

    def _pair_pulls(self, a, b, k, na, nb, f, R) -> list:
        """Which of seed k's two forces pull (point out of their surfaces): 0 for body a's, 1 for b's."""
        normals = (R[a] @ na[k], R[b] @ nb[k])
        return [j for j in range(2) if f[k][3 * j:3 * j + 3] @ normals[j] > 0]

    def _pair_refit(self, a, b, k, pa, na, pb, nb, f, chi2, maps, r, R, p):
        """Seed k's chi2 and six forces with the pushing constraint: a force that pulls refitted in its
        tangent plane (least squares), the others free."""
        forces, c = f[k], float(chi2[k])
        normals = (R[a] @ na[k], R[b] @ nb[k])
        pulls = self._pair_pulls(a, b, k, na, nb, f, R)
        if pulls:  # the pushing constraint is active: that force in its tangent plane
            columns = [self._point_force_map(i, x, maps, R, p) for i, x in ((a, pa[k]), (b, pb[k]))]
            tangents = {j: np.stack(_tangents(normals[j][None]), axis=2)[0] for j in pulls}
            basis = [columns[j] @ tangents[j] if j in pulls else columns[j] @ np.eye(3) for j in range(2)]
            y = np.linalg.lstsq(np.hstack(basis), r, rcond=None)[0]
            c = float(np.sum((np.hstack(basis) @ y - r) ** 2))
            sizes = [b_.shape[1] for b_ in basis]
            parts = [y[:sizes[0]], y[sizes[0]:]]
            forces = np.concatenate([tangents[j] @ parts[j] if j in pulls else parts[j] for j in range(2)])
        return c, forces

    def _pair_answers(self, a, b, chi2, pa, na, pb, nb, f, buried, maps, r, R, p, compiled=(None, None)) -> list:
        """The best exposed end of ``_pair_descent``'s seeds, with the pushing constraint and sigmas.

        A refit with the pushing constraint active only raises a seed's chi2 (``_pair_refit``), so seeds
        are refitted in the order of their unconstrained chi2 until it exceeds the best refit's (up to a
        round-off slack): none later can be the best. Of the seeds within the ambiguity margin of it
        (whose spread widens the sigmas), one that pulls is refitted only where it lies farther from the
        best points than the spread found so far: elsewhere it cannot change the spread."""
        reach, slack = self.ambiguity_margin ** 2, 1e-9 * float(r @ r)
        order = [k for k in np.argsort(chi2, kind="stable") if not buried[k]]
        fitted, best = {}, None
        for k in order:
            if best is not None and chi2[k] > best[0] + slack:
                break
            fitted[k] = self._pair_refit(a, b, k, pa, na, pb, nb, f, chi2, maps, r, R, p)
            if best is None or (fitted[k][0], k) < (best[0], best[1]):
                best = (fitted[k][0], k, fitted[k][1])
        if best is None:
            return []
        c, k, forces = best
        distances = [np.linalg.norm(x - x[k], axis=1) for x in (pa, pb)]
        alike, pending = [], []
        for j in order:
            if chi2[j] > c + reach + slack:
                break
            if j in fitted:
                if fitted[j][0] <= c + reach:
                    alike.append(j)
            elif not self._pair_pulls(a, b, j, na, nb, f, R):
                if float(chi2[j]) <= c + reach:  # no refit: its chi2 stands
                    alike.append(j)
            else:
                pending.append(j)
        spread = [max(d[alike]) for d in distances]
        for j in pending:
            if distances[0][j] <= spread[0] and distances[1][j] <= spread[1]:
                continue
            if self._pair_refit(a, b, j, pa, na, pb, nb, f, chi2, maps, r, R, p)[0] <= c + reach:
                alike.append(j)
                spread = [max(s_, d[j]) for s_, d in zip(spread, distances)]
        out = [(c, k, forces)]
        results = []
        for c, k, forces in out:
            points = {a: pa[k], b: pb[k]}
            if compiled[0] is not None and compiled[1] is not None:
                sigmas = list(isolation_kernels.pair_sigmas(
                    np.ascontiguousarray(maps[a]), R[a], *compiled[0][:4], np.ascontiguousarray(maps[b]), R[b],
                    *compiled[1][:4], np.ascontiguousarray(r), np.ascontiguousarray(pa[k], float),
                    np.ascontiguousarray(pb[k], float), 1e-4, 2.0 * self.surfaces[a].radius,
                    2.0 * self.surfaces[b].radius))
            else:
                sigmas = self._pair_sigmas((a, b), points, maps, r, R, p)
            # Other seeds that end within the ambiguity margin elsewhere on the same bodies: a flat or
            # twin valley the local sigma does not see; the points are known to within them.
            spreads = [float(np.max(np.linalg.norm(x[alike] - x[k], axis=1))) for x in (pa, pb)]
            sigmas = [min(max(sg, sp), 2.0 * self.surfaces[i].radius) for sg, sp, i in zip(sigmas, spreads, (a, b))]
            results.append((c,) + tuple(Candidate(i, self.body_names[i], points[i], R[i] @ points[i] + p[i],
                                                  forces[3 * j:3 * j + 3], c, sigmas[j])
                                        for j, i in enumerate((a, b))))
        return results

    def _point_force_map(self, i, point_L, maps, R, p) -> np.ndarray:
        """The whitened map (m x 3) of a force at ``point_L`` (body i's frame)."""
        WA = maps[i]
        return WA[:, :3] + WA[:, 3:] @ _skews((R[i] @ point_L)[None])[0]

    def _pair_sigmas(self, bodies, points, maps, r, R, p, step: float = 1e-4) -> list:
        """Per point, the largest standard deviation along its surface, from the Jacobian of the
        variable-projection error of both points (finite differences along the surface tangents)."""
        def error(pts):
            A = np.hstack([self._point_force_map(i, pts[i], maps, R, p) for i in bodies])
            return A @ np.linalg.lstsq(A, r, rcond=None)[0] - r

        e0 = error(points)
        J = []
        for i in bodies:
            normal = self._project(i, points[i][None])[1]
            for t in _tangents(normal):
                moved = dict(points)
                moved[i] = self._project(i, (points[i] + step * t[0])[None])[0][0]
                J.append((error(moved) - e0) / step)
        J = np.array(J).T
        C = np.linalg.pinv(J.T @ J)
        radii = [2.0 * self.surfaces[i].radius for i in bodies]
        return [float(min(np.sqrt(max(np.linalg.eigvalsh(C[2 * k:2 * k + 2, 2 * k:2 * k + 2])[-1], 0.0)), radii[k]))
                for k in range(2)]

    def _line_candidate(self, i, wrench, chi2, R, p, near) -> Candidate | None:
        """Body i's fit from its best line of action, if that line enters its exposed surface."""
        f, m = wrench[:3], wrench[3:]
        if f @ f == 0:
            return None
        points = entry_points(*_line_in_body(R[i], f, m), self.surfaces[i].shapes)
        if not points:
            return None
        points = np.array(points)
        _, _, shape_ids = self._project(i, points)
        if self._buried(i, points[:1], shape_ids[:1], R, p, near)[0]:
            return None
        # A line that enters a non-convex body again later fits as well there, where that entry is exposed:
        # the data cannot tell the points apart, and the answer's sigma says so.
        exposed = points[~self._buried(i, points, shape_ids, R, p, near)]
        spread = float(np.max(np.linalg.norm(exposed - points[0], axis=1)))
        return Candidate(i, self.body_names[i], points[0], R[i] @ points[0] + p[i], f, float(chi2), np.nan,
                         min(spread, 2.0 * self.surfaces[i].radius))

    def _point_covariance(self, i, WA, r, point_L, R, p) -> np.ndarray:
        """The point's covariance along body i's surface (Gauss-Newton; body frame, 3 x 3)."""
        pts, normals, _ = self._project(i, np.asarray(point_L, float)[None])
        _, f, _, A, G = self._fit(WA[:, :3], WA[:, 3:], r, pts @ R[i].T, normals @ R[i].T)
        return _point_covariances(*self._surface_jacobian(WA[:, 3:], R[i], normals, f, A, G))[0]

    def _body_fit(self, i, maps, r, residuals, q, R, p, near, method, line=None, workspace=None,
                  paper_lines: bool = True, grid_seeds: int = GRID_SEEDS,
                  polish_ends: bool = False) -> Candidate | None:
        """Body i's best pushing force on its exposed surface, or None.

        ``line``: for ``surface_fit``, the body's best pure force on any line (``pure_force_fits``),
        which seeds the search where it passes. ``paper_lines``: also seed from the paper's lines
        of action (unweighted, of the raw residuals: not with known contacts, which they ignore).
        ``grid_seeds``: how many of the best grid points seed the search. ``polish_ends``:
        ``_refine``'s.
        """
        surface = self.surfaces[i]
        A, WA = maps
        Af, Am = WA[:, :3], WA[:, 3:]
        seeds = self._line_seeds(i, A, residuals, q, R, p, method, workspace) if paper_lines else []
        if method == "surface_fit":
            # Free steps find the optimum where it is exposed; steps that stay exposed find it on the burial
            # boundary otherwise (the best line entering just where another body covers this one). Seeds: the
            # lines of action, the best grid points, and the exposed grid point nearest the best line.
            grid = np.flatnonzero(~self._buried(i, surface.points, surface.shape_of_point, R, p, near))
            exposed_seeds = []
            grid_fit = None
            if len(grid):
                c = self._grid_chi2(Af, Am, r, surface.points[grid] @ R[i].T, surface.normals[grid] @ R[i].T)
                order = np.argsort(c)
                # Several of the best: where the map is ill-conditioned (a link whose contacts only a few
                # joints see) its valley is a thin curve, and the nearest grid points can sit in side valleys.
                seeds += [surface.points[grid[k]] for k in order[:grid_seeds]]
                exposed_seeds = [surface.points[grid[order[0]]]]
                grid_fit = (surface.points[grid], c)
                if not paper_lines:
                    # Known contacts can leave a second valley on the same body: seed its best grid point too.
                    far = np.linalg.norm(surface.points[grid] - surface.points[grid[order[0]]], axis=1) > \
                        3 * surface.spacing
                    if far.any():
                        seeds.append(surface.points[grid[np.flatnonzero(far)[np.argmin(c[far])]]])
                if line is not None and line[:3] @ line[:3] > 0:
                    p_L, u_L = _line_in_body(R[i], line[:3], line[3:])
                    entries = entry_points(p_L, u_L, surface.shapes)
                    hit = entries[0] if entries else None
                    # Nearest to where the line enters (buried there), else to the line itself.
                    gap = (np.sum((surface.points[grid] - hit) ** 2, axis=1) if hit is not None
                           else _distance2_to_line(surface.points[grid], p_L, u_L))
                    nearest = [surface.points[grid[k]] for k in np.argsort(gap)[:2]]
                    # every place the line enters (a non-convex link can take it in twice)
                    seeds += nearest[:1] + entries
                    exposed_seeds += nearest
                    if hit is None:
                        # A noisy line grazing past a thin part of the link: the surface points nearest to
                        # it, along its chord of the body's bounding sphere (finer than the grid).
                        seeds += list(self._project(i, _chord_points(p_L, u_L, surface.centre, surface.radius))[0])
            if not seeds:
                return None
            flags = np.r_[np.zeros(len(seeds), bool), np.ones(len(exposed_seeds), bool)]
            chi2, pts, forces, covariances = self._refine(i, Af, Am, r, np.array(seeds + exposed_seeds), flags, R, p,
                                                          near, polish_ends)
        else:
            if not seeds:
                return None
            pts, normals, ids = self._project(i, np.array(seeds))
            chi2, forces = self._fit(Af, Am, r, pts @ R[i].T, normals @ R[i].T)[:2]
            chi2 = np.where(self._buried(i, pts, ids, R, p, near), np.inf, chi2)
            covariances = None
        k = int(np.argmin(chi2))
        if not np.isfinite(chi2[k]):
            return None
        covariance = None if covariances is None else covariances[k]
        point_sigma = np.nan if covariance is None else largest_sigma(covariance)
        if method == "surface_fit":
            # One body can hold several separate points that fit alike: a line of action entering a
            # non-convex link twice, an ill-conditioned map (a link only a few joints see), or, with
            # known contacts, a force on a known contact making up the difference. The local sigma does
            # not see them. The point is only known to within the farthest point that fits within the
            # ambiguity margin (refined seeds, and grid points, whose chi2 is an upper bound of their
            # neighbourhood's), and never to worse than the body.
            level = chi2[k] + self.ambiguity_margin ** 2
            alike = [pts[np.isfinite(chi2) & (chi2 <= level)]]
            if grid_fit is not None:
                alike.append(grid_fit[0][grid_fit[1] <= level])
            offsets = np.vstack(alike) - pts[k]
            spread = float(np.max(np.linalg.norm(offsets, axis=1)))
            point_sigma = min(max(point_sigma, spread), 2.0 * surface.radius)
        else:
            offsets = None
        return Candidate(i, self.body_names[i], pts[k], R[i] @ pts[k] + p[i], forces[k], float(chi2[k]), point_sigma,
                         point_covariance=covariance, point_offsets=offsets)

    def _line_seeds(self, i, A, residuals, q, R, p, method, workspace=None) -> list:
        """Entry points on body i (body frame) of the paper's lines of action (Sects. 5.1-5.2)."""
        if method == "all_residuals":
            f, m = residuals[:3], residuals[3:6]
            if f @ f == 0:
                return []
            ref = self.dynamics.centroidal(q, workspace=workspace).p_bc if self.coordinates == "centroid_joints" else np.zeros(3)
            lines = [(ref + cross(f, m) / (f @ f), f / np.linalg.norm(f))]
        else:
            lines = [(p[i] + cross(f, m) / (f @ f), f / np.linalg.norm(f))  # A: the fit's rows, the last of all
                     for f, m in _pure_force_wrenches(A, residuals[len(residuals) - len(A):], self.max_condition)
                     if f @ f > 0]
        seeds = []
        surface = self.surfaces[i]
        for point_B, u_B in lines:
            p_L, u_L = R[i].T @ (point_B - p[i]), R[i].T @ u_B
            hits = entry_points(p_L, u_L, surface.shapes)
            hits = hits if method == "surface_fit" else hits[:1]  # the paper's methods: the first entry
            if hits:
                seeds += hits
            elif method == "surface_fit" and len(surface.points):
                # A noisy line can pass beside a thin link: start from the grid point nearest to it.
                seeds.append(surface.points[np.argmin(_distance2_to_line(surface.points, p_L, u_L))])
        return seeds

    def _decide(self, fits: list, unrefined: float, dof: int | None = None, margins: list | None = None) -> IsolationResult:
        """Status from the fits, best first; ``unrefined``: the lowest lower bound of the bodies not fitted;
        ``dof``: the degrees of freedom of the best fit's chi2 (default: one contact alone); ``margins``:
        each fit's to the best (``_model_margins``; default ``sqrt(chi2 - chi2_best)``)."""
        if not fits:
            return IsolationResult("no_fit")
        best = fits[0]
        if margins is None:
            margins = [np.sqrt(max(c.chi2 - best.chi2, 0.0)) for c in fits]
        margin = min(margins[1] if len(fits) > 1 else np.inf, np.sqrt(max(unrefined - best.chi2, 0.0)))
        common = dict(chi2=best.chi2, margin=float(margin), candidates=tuple(fits))
        dof = self.m - SURFACE_PARAMETERS if dof is None else dof
        if best.chi2 > chi2_quantile(self.fit_quantile, max(1, dof)):
            return IsolationResult("no_fit", **common)
        if margin < self.ambiguity_margin or not np.all(np.isfinite(best.point_in_body)):
            # Within the margin of another body, or the best body has no surface (no point to give).
            close = tuple(c for c, d in zip(fits, margins) if d < self.ambiguity_margin)
            return IsolationResult("ambiguous", ambiguous=close, **common)
        return IsolationResult("isolated", body=best.body, body_name=best.body_name, point_in_body=best.point_in_body,
                               point_in_base=best.point_in_base, force_in_base=best.force_in_base,
                               point_sigma_m=best.point_sigma_m, **common,
                               point_covariance=widened_covariance(best.point_covariance, best.point_sigma_m,
                                                                   best.point_offsets))


MODEL_MARGIN_EXACT_BEYOND = 6.0  # classical margins beyond this stand (their tail: below 1e-7)
MODEL_MARGIN_SAMPLES = 16384


def _beaten_probability(other_residuals, best_residuals, advantage: float) -> float:
    """The probability that a fit (one contact or a pair), were it the truth, is beaten by the best
    by at least ``advantage`` in chi2, linearised: with whitened noise ``n``, ``d`` its prediction
    less the best's and ``V`` each model's basis off its tangent space, ``|V_other' n|^2 - |V_best'
    (d + n)|^2 >= advantage``; ``other_residuals`` and ``best_residuals`` are those two projections over
    a fixed standard normal sample of ``n`` (the same every call, so answers are reproducible; it
    resolves probabilities down to about 1e-4)."""
    difference = np.sum(other_residuals ** 2, axis=1) - np.sum(best_residuals ** 2, axis=1)
    return float(np.mean(difference >= advantage))


_NORMAL_SAMPLES: dict = {}


def _standard_normal_sample(m: int) -> np.ndarray:
    """``MODEL_MARGIN_SAMPLES`` x m standard normal draws, fixed per m (an integration rule, not noise)."""
    if m not in _NORMAL_SAMPLES:
        _NORMAL_SAMPLES[m] = np.random.default_rng(2021).standard_normal((MODEL_MARGIN_SAMPLES, m))
    return _NORMAL_SAMPLES[m]


def _best_per_pair(fits: list) -> dict:
    """The best fit of each pair of bodies: ``{(a, b): (chi2, Candidate a, Candidate b)}``."""
    best = {}
    for fit in sorted(fits, key=lambda f: f[0]):
        best.setdefault((fit[1].body, fit[2].body), fit)
    return best


def fit_rows(joints: int, known: int = 0) -> str:
    """The rows a fit of a new contact uses on a robot of ``joints`` joints with ``known`` contacts
    held: the decoupled ones (3 + n) while they leave it overdetermined (the force rows read the
    base linear velocity: used only where needed), else all 6 + n. An arm of fewer than 3 joints
    has only 3 + n <= 5 decoupled rows, as many as one contact's unknowns: its every fit uses all
    rows, and the paper's ``decoupled`` method (Sect. 5.2) has none to spare."""
    for rows, count in (("decoupled", 3 + joints), ("all", 6 + joints)):
        if count - SURFACE_PARAMETERS - 3 * known >= 1:
            return rows
    raise ValueError(f"{known} known contacts leave no residual row to spare for a new one on {6 + joints} rows")


def known_basis(K: np.ndarray) -> np.ndarray:
    """An orthonormal basis of the span of the (whitened) maps ``K`` of the known contacts."""
    U, s, _ = np.linalg.svd(K, full_matrices=False)
    return U[:, s > (s[0] if len(s) else 0.0) * 1e-9]


_Q = 0.5 * np.block([[np.zeros((3, 3)), np.eye(3)], [np.eye(3), np.zeros((3, 3))]])  # w' Q w = f . m


def pure_force_fits(A: np.ndarray, r: np.ndarray, check: bool = True):
    """The best pure force ``[f; m]`` with ``f^T m = 0`` for each map ``A[k]`` (m x 6): ``min |A w - r|``
    (``r``: one vector for all maps, or one per map, ``r[k]``).

    A quadratic program with one quadratic equality: its global minimiser
    solves ``(A'A + lam Q) w = A'r`` for the one ``lam`` that keeps
    ``A'A + lam Q`` positive definite and meets the constraint, a root of a
    decreasing rational function of ``lam`` (the trust-region "secular
    equation"), found by safeguarded Newton steps, for all ``k`` at once.
    Returns (chi2, wrenches, solved); ``solved`` is False where the map is
    rank-deficient or the root lies on the boundary (the "hard case"), and everywhere without
    ``check``.
    """
    M = np.einsum("kij,kil->kjl", A, A)
    b = np.einsum("kij,i->kj", A, r) if r.ndim == 1 else np.einsum("kij,ki->kj", A, r)  # one r, or one per map
    scale = np.trace(M, axis1=1, axis2=2)[:, None, None]
    L = np.linalg.cholesky(M + 1e-12 * scale * np.eye(6))
    Li = np.linalg.inv(L)
    mu, V = np.linalg.eigh(Li @ _Q @ np.swapaxes(Li, 1, 2))
    c = np.einsum("kji,kj->ki", V, np.einsum("kij,kj->ki", Li, b))
    # M + lam Q > 0 for lam in (-1 / mu_max, -1 / mu_min); mu_min < 0 < mu_max.
    lo, hi = -1.0 / mu[:, -1], -1.0 / mu[:, 0]
    lam = _secular_roots(mu, c, lo, hi)
    z = c / (1.0 + lam[:, None] * mu)
    w = np.einsum("kji,kj->ki", Li, np.einsum("kij,kj->ki", V, z))
    e = np.einsum("kij,kj->ki", A, w) - r
    # Rank-deficient maps have a family of solutions, and a root on the boundary leaves the constraint unmet
    # (``check=False``: not asked, all False).
    if not check:
        return np.sum(e * e, axis=1), w, np.zeros(len(A), bool)
    solved = (np.linalg.cond(M) < 1e10) & (
        np.abs(np.einsum("ki,ki->k", w[:, :3], w[:, 3:])) <= 1e-6 * (1.0 + np.sum(w * w, axis=1)))
    return np.sum(e * e, axis=1), w, solved


def _secular_roots(mu, c, lo, hi):
    """``pure_force_fits``' roots ``lam`` (one per map; in one compiled call where the kernels are:
    ``isolation_kernels.secular_roots``, the same steps and roots)."""
    if kernels.compiled():
        return isolation_kernels.secular_roots(np.ascontiguousarray(mu), np.ascontiguousarray(c),
                                               np.ascontiguousarray(lo), np.ascontiguousarray(hi))
    return secular_roots_numpy(mu, c, lo, hi)


def secular_roots_numpy(mu, c, lo, hi):
    """The reference of ``isolation_kernels.secular_roots``: all maps at once."""
    lam = np.zeros(len(mu))
    for _ in range(100):
        d = 1.0 + lam[:, None] * mu
        terms = mu * c * c / d ** 2
        g = np.sum(terms, axis=1)
        done = np.abs(g) <= 1e-13 * np.sum(np.abs(terms), axis=1) + 1e-300
        if done.all():
            break
        dg = -2.0 * np.sum(mu * terms / d, axis=1)
        lo, hi = np.where(g > 0, lam, lo), np.where(g > 0, hi, lam)
        step = lam - g / dg
        lam = np.where(done, lam, np.where((step > lo) & (step < hi), step, 0.5 * (lo + hi)))
    return lam


def _line_in_body(R_Bb: np.ndarray, f: np.ndarray, m: np.ndarray):
    """Line of action of a pure force ``f`` with moment ``m`` about a body's origin (both in B): its
    point nearest the origin and its direction, in the body frame."""
    return R_Bb.T @ (cross(f, m) / (f @ f)), R_Bb.T @ (f / np.linalg.norm(f))


def _chord_points(p, u, centre, radius, count: int = 9) -> np.ndarray:
    """``count`` points of the line ``p + d u`` (u unit) spread over its chord of the sphere at
    ``centre`` of ``radius`` (over a sphere's diameter about its nearest point when it misses)."""
    d0 = float((centre - p) @ u)
    return p + np.outer(d0 + np.linspace(-radius, radius, count), u)


def _distance2_to_line(points: np.ndarray, point: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Squared distances of ``points`` to the line through ``point`` along unit ``direction``."""
    w = points - point
    return np.sum(w * w, axis=1) - (w @ direction) ** 2


def _point_covariances(J: np.ndarray, t1: np.ndarray, t2: np.ndarray) -> np.ndarray:
    """Per point, its covariance in the body frame (n x 3 x 3, rank 2): whitened errors have unit
    covariance, so that of the steps along the tangents ``t1``, ``t2`` is ``(J'J)^-1``
    (pseudo-inverse where a direction is unseen)."""
    T = np.stack([t1, t2], axis=2)
    return T @ np.linalg.pinv(np.einsum("nki,nkj->nij", J, J)) @ np.swapaxes(T, 1, 2)


def largest_sigma(covariance: np.ndarray) -> float:
    """The largest standard deviation of a point's 3 x 3 ``covariance`` (m)."""
    return float(np.sqrt(max(np.linalg.eigvalsh(covariance)[-1], 0.0)))


def widened_covariance(covariance: np.ndarray | None, sigma: float, offsets: np.ndarray | None = None):
    """A point's ``covariance`` (3 x 3) given a largest standard deviation of ``sigma``: widened
    along ``offsets`` (k x 3, to the other points that fit alike) where given, in every direction
    otherwise, by as much as makes its largest variance ``sigma^2``; variances beyond it (a
    direction the data hardly see, which the point's sigma caps at its body) cut to it. None (no
    shape known: isotropic at the point's sigma) stays None."""
    if covariance is None:
        return None
    w, V = np.linalg.eigh(0.5 * (np.asarray(covariance, float) + np.asarray(covariance, float).T))
    w = np.clip(w, 0.0, sigma ** 2)
    covariance = (V * w) @ V.T
    if not sigma ** 2 - w[-1] > 1e-12 * sigma ** 2:
        return covariance
    shape = np.eye(3) if offsets is None else np.asarray(offsets, float).T @ np.asarray(offsets, float)
    top = np.linalg.eigvalsh(shape)[-1]
    shape = shape / top if top > 0 else np.eye(3)
    # The largest eigenvalue of covariance + t shape grows with t, convexly: Newton's steps find the t
    # that makes it sigma^2 (from below the first step overshoots, then they close in from above).
    t = sigma ** 2 - w[-1]
    for _ in range(30):
        w, V = np.linalg.eigh(covariance + t * shape)
        gap = sigma ** 2 - w[-1]
        if abs(gap) <= 1e-9 * sigma ** 2:
            break
        t = max(t + gap / max(V[:, -1] @ shape @ V[:, -1], 1e-6), 0.0)
    return covariance + t * shape


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise ``a x b`` of (N, 3) arrays (``np.cross`` costs several times more on small arrays)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _skews(D: np.ndarray) -> np.ndarray:
    S = np.zeros((len(D), 3, 3))
    S[:, 0, 1], S[:, 0, 2], S[:, 1, 2] = -D[:, 2], D[:, 1], -D[:, 0]
    S[:, 1, 0], S[:, 2, 0], S[:, 2, 1] = D[:, 2], -D[:, 1], D[:, 0]
    return S


def _pure_force_wrenches(A: np.ndarray, r: np.ndarray, max_condition: float = 1e3) -> list:
    """Pure-force wrenches [f; m] at a body origin (in B) that explain ``r`` (eq. 32, unweighted).

    Rank 6: least squares. Rank 5: the solutions on the null line with
    ``f . m = 0``. Lower rank: none (the paper's method cannot place a line).
    Full ``Vt``: a map of 5 rows (3 + 2 joints) has its null line in the sixth row.
    """
    U, s, Vt = np.linalg.svd(A, full_matrices=True)
    rank = int(np.sum(s > s[0] / max_condition))
    if rank == 6:
        F = Vt.T @ ((U[:, :6].T @ r) / s)
        return [(F[:3], F[3:])]
    if rank < 5:
        return []
    F0 = Vt[:5].T @ ((U[:, :5].T @ r) / s[:5])
    n = Vt[5]
    a, b, c = n[:3] @ n[3:], F0[:3] @ n[3:] + n[:3] @ F0[3:], F0[:3] @ F0[3:]
    if abs(a) < 1e-12:
        alphas = [-c / b] if abs(b) > 1e-12 else []
    else:
        disc = b * b - 4 * a * c
        alphas = [] if disc < 0 else [(-b - np.sqrt(disc)) / (2 * a), (-b + np.sqrt(disc)) / (2 * a)]
    return [((F0 + al * n)[:3], (F0 + al * n)[3:]) for al in alphas]
