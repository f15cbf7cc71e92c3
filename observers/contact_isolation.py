"""Contact isolation on any link (paper Sect. 5), and force at the isolated point.

Both methods assume a pure force (eq. 27) at a point that does not move on
its link during the contact.

``all_residuals`` (Sect. 5.1): the force and moment residuals give the line
of action (eqs. 28-30), ``s = (-[f]^)^# m + d f/|f|`` about the observer's
moment reference (the system CM for the centroid-joints observer, the
base origin for the base-joints one). It is intersected with every link;
the candidate whose joint torques ``J^T f`` best match the joint residuals
wins.

``decoupled`` (Sect. 5.2): for each link i in turn, the moment and joint
residuals give the wrench at the link frame origin (eq. 32), hence a line
of action in that link (eqs. 33-34), intersected with that link only;
candidates are ranked by the mismatch of eq. 35. No base linear velocity
is involved. Where eq. 32 has rank 5 (link 2 of the paper's robot: 3
moment rows and 2 joint rows), the pure-force condition ``f . m = 0`` picks
the solutions on the null line. Where it has rank 4 or less (link 1
always; other links at some configurations) the link cannot be located
on: if some wrench on it fits the residuals it cannot be ruled out either,
and the answer is ``ill_conditioned``; otherwise it is ruled out.

At the chosen point the force is re-estimated from the decoupled rows
(eq. 25 with ``m = 0``). Status:

- ``isolated``: a candidate explains the residuals (mismatch below
  ``mismatch_tolerance`` of the residual norm plus ``mismatch_floor``)
  and the eq. 25/26 map at the point has a condition number below
  ``max_condition``;
- ``ill_conditioned``: eq. 32 for a link that fits the residuals, or the
  eq. 25/26 map at the chosen point, is rank-deficient or badly
  conditioned at this configuration: no point is given;
- ``no_intersection``: no line meets a link where the residuals can be
  explained.

Of the two intersections of a line with a convex link, the entry point
along the force direction is kept: there the force pushes into the
surface (``IsolationResult.surface == "entry"``).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.framework import LeafSystem

from observers.dynamics import FreeFloatingDynamics, contact_map, cross
from observers.geometry import entry_point, link_primitives
from observers.quaternions import rotation_matrix

METHODS = ("all_residuals", "decoupled")
STATUS = {"not_run": 0, "isolated": 1, "no_intersection": 2, "ill_conditioned": 3}


@dataclasses.dataclass
class IsolationResult:
    status: str
    link: int = -1  # index into robot.links
    link_name: str = ""
    point_in_link: np.ndarray = dataclasses.field(default_factory=lambda: np.full(3, np.nan))
    point_in_base: np.ndarray = dataclasses.field(default_factory=lambda: np.full(3, np.nan))
    force_in_base: np.ndarray = dataclasses.field(default_factory=lambda: np.full(3, np.nan))
    mismatch: float = np.nan
    condition_number: float = np.nan
    surface: str = "entry"
    ill_conditioned_links: tuple = ()


def _line(f, m):
    """Point of the line of action closest to the moment reference, and its direction."""
    f2 = f @ f
    return cross(f, m) / f2, f / np.sqrt(f2)


def _svd_solve(A, b):
    """Least squares ``A x = b`` and the condition number of ``A``."""
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    if s[-1] <= 0:
        return np.full(A.shape[1], np.nan), np.inf
    return Vt.T @ ((U.T @ b) / s), s[0] / s[-1]


class ContactLocator:
    """Isolates a contact from one observer's residuals.

    ``coordinates``: the observer kind (``base_joints`` or
    ``centroid_joints``). The geometry is the plant's collision geometry,
    read from ``scene_graph``. A candidate is accepted when its mismatch is
    at most ``mismatch_tolerance`` (fraction) of the norm of the residuals
    it is compared with plus ``mismatch_floor`` (N m, about the noise of
    paper-grade residuals); matrices with a condition number above
    ``max_condition`` count as rank-deficient; a line whose force is below
    ``min_force`` (N) is not followed.
    """

    def __init__(self, plant, scene_graph, robot=None, coordinates: str = "centroid_joints",
                 dynamics: FreeFloatingDynamics | None = None, max_condition: float = 1e3,
                 mismatch_tolerance: float = 0.1, mismatch_floor: float = 0.05,
                 min_force: float = 0.5):
        self.dynamics = dynamics if dynamics is not None else FreeFloatingDynamics(plant, robot)
        self.robot = self.dynamics.robot
        self.coordinates = coordinates
        self.max_condition = max_condition
        self.mismatch_tolerance, self.mismatch_floor, self.min_force = mismatch_tolerance, mismatch_floor, min_force
        self.shapes = [link_primitives(plant, scene_graph, link) for link in self.robot.links]

    # -- helpers ------------------------------------------------------------------
    def _link_pose(self, q, i):
        """(R_BL, p_BL): link i's frame in the base frame at joint angles q."""
        X = self.dynamics.body_pose_in_base(q, self.robot.links[i])
        return X.rotation().matrix(), X.translation()

    def _point_fit(self, q, i, p_L, residuals):
        """Force-only eq. 25 at point ``p_L`` of link i: (force in B, mismatch, condition number)."""
        A = contact_map(self.dynamics, q, self.robot.links[i], p_L, self.coordinates)[3:, :3]
        r = residuals[3:]
        f, condition = _svd_solve(A, r)
        return f, float(np.linalg.norm(A @ f - r)), condition

    def _candidate(self, q, i, line_point_B, direction_B, residuals, joint_rows_only):
        R, p = self._link_pose(q, i)
        point = entry_point(R.T @ (line_point_B - p), R.T @ direction_B, self.shapes[i])
        if point is None:
            return None
        f, mismatch, condition = self._point_fit(q, i, point, residuals)
        if joint_rows_only:  # Sect. 5.1 ranks by the joint residuals alone
            A = contact_map(self.dynamics, q, self.robot.links[i], point, self.coordinates)[6:, :3]
            mismatch = float(np.linalg.norm(A @ residuals[:3] - residuals[6:]))
        return dict(link=i, point_in_link=point, point_in_base=R @ point + p, force=f,
                    mismatch=mismatch, condition=condition)

    # -- the two methods ------------------------------------------------------------
    def isolate(self, residuals: np.ndarray, q: np.ndarray, method: str = "decoupled") -> IsolationResult:
        residuals = np.asarray(residuals, float)
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        candidates, ill = [], []
        if method == "all_residuals":
            f, m = residuals[:3], residuals[3:6]
            if np.linalg.norm(f) < self.min_force:
                return IsolationResult("no_intersection")
            ref = (self.dynamics.centroidal(q).p_bc
                   if self.coordinates == "centroid_joints" else np.zeros(3))
            p0, u = _line(f, m)
            for i in range(len(self.robot.links)):
                c = self._candidate(q, i, ref + p0, u, residuals, joint_rows_only=True)
                if c is not None:
                    candidates.append(c)
            scale = np.linalg.norm(residuals[6:])
        else:
            scale = np.linalg.norm(residuals[3:])
            for i, link in enumerate(self.robot.links):
                R, p = self._link_pose(q, i)
                A = contact_map(self.dynamics, q, link, np.zeros(3), self.coordinates)[3:]
                wrenches = self._link_wrenches(A, residuals[3:], self._tolerance(scale))
                if wrenches is None:
                    ill.append(i)
                    continue
                for f, m in wrenches:
                    if np.linalg.norm(f) < self.min_force:
                        continue
                    p0, u = _line(f, m)
                    c = self._candidate(q, i, p + p0, u, residuals, joint_rows_only=False)
                    if c is not None:
                        candidates.append(c)
        return self._choose(candidates, ill, scale)

    def _tolerance(self, scale: float) -> float:
        return self.mismatch_tolerance * scale + self.mismatch_floor

    def _link_wrenches(self, A, r, tolerance):
        """Wrenches [f; m] at a link origin (in B) explaining the rows (eq. 32).

        Rank 6: least squares. Rank 5: the solutions on the null line with
        f . m = 0 (pure force). Lower rank: if some wrench on the link still
        fits the residuals, the link can be neither located on nor ruled
        out: None (ill-conditioned); if none fits, the link is ruled out: [].
        """
        U, s, Vt = np.linalg.svd(A, full_matrices=False)
        rank = int(np.sum(s > s[0] / self.max_condition))
        if rank == 6:
            F = Vt.T @ ((U.T @ r) / s)
            return [(F[:3], F[3:])]
        if rank < 5:
            fit = np.linalg.norm(r - U[:, :rank] @ (U[:, :rank].T @ r))
            return None if fit <= tolerance else []
        F0 = Vt[:5].T @ ((U[:, :5].T @ r) / s[:5])
        n = Vt[5]
        a = n[:3] @ n[3:]
        b = F0[:3] @ n[3:] + n[:3] @ F0[3:]
        c = F0[:3] @ F0[3:]
        if abs(a) < 1e-12:
            alphas = [-c / b] if abs(b) > 1e-12 else []
        else:
            disc = b * b - 4 * a * c
            alphas = [] if disc < 0 else [(-b - np.sqrt(disc)) / (2 * a), (-b + np.sqrt(disc)) / (2 * a)]
        return [((F0 + al * n)[:3], (F0 + al * n)[3:]) for al in alphas]

    def _choose(self, candidates, ill, scale) -> IsolationResult:
        names = tuple(self.robot.links[i].name() for i in ill)
        if ill:  # a link that fits the residuals but cannot be located on: ambiguous
            return IsolationResult("ill_conditioned", ill_conditioned_links=names)
        accepted = [c for c in candidates if c["mismatch"] <= self._tolerance(scale)]
        if not accepted:
            return IsolationResult("no_intersection")
        best = min(accepted, key=lambda c: c["mismatch"])
        i = best["link"]
        result = IsolationResult(
            "isolated", link=i, link_name=self.robot.links[i].name(), point_in_link=best["point_in_link"],
            point_in_base=best["point_in_base"], force_in_base=best["force"], mismatch=best["mismatch"],
            condition_number=best["condition"], ill_conditioned_links=names)
        if best["condition"] > self.max_condition:
            return dataclasses.replace(result, status="ill_conditioned", point_in_link=np.full(3, np.nan),
                                       point_in_base=np.full(3, np.nan), force_in_base=np.full(3, np.nan))
        return result


class ContactIsolator(LeafSystem):
    """Runs ``ContactLocator.isolate`` during a detected contact.

    Every ``period`` (default 0.05 s), once the detector's flag has been up
    for ``settling_time`` (default 3 time constants of the slowest gain:
    the residuals are then within 5% of their final value), and again at
    every period while it stays up. The last result is held after the
    contact.

    Input ports: ``residuals`` (6+n), ``joint_positions`` (n, rad),
    ``base_attitude`` (4, ``R_WB``), ``base_position`` (3, m, in W; for
    reporting the point in the world), ``contact`` (1), ``detection_time`` (1).
    Output ports: ``status`` (1: 0 not run, 1 isolated, 2 no_intersection,
    3 ill_conditioned), ``link`` (1: index into the robot's links, -1 for
    none), ``point_in_link`` (3, m), ``point_in_world`` (3, m),
    ``force_in_world`` (3, N; eq. 25 at the point), ``mismatch`` (1, eq. 35).
    The point is where the line of action enters the link along the force:
    where the force pushes into the surface.
    Points and force are NaN unless the status is ``isolated``: no number
    stands in for a point that was not found.
    """

    def __init__(self, locator: ContactLocator, method: str = "decoupled", settling_time: float = 0.1,
                 period: float = 0.05):
        super().__init__()
        self.set_name("contact_isolator")
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        self.locator, self.method = locator, method
        self.settling_time, self.period = settling_time, period
        n = locator.dynamics.n
        self.residuals_port = self.DeclareVectorInputPort("residuals", 6 + n)
        self.joint_positions_port = self.DeclareVectorInputPort("joint_positions", n)
        self.base_attitude_port = self.DeclareVectorInputPort("base_attitude", 4)
        self.base_position_port = self.DeclareVectorInputPort("base_position", 3)
        self.contact_port = self.DeclareVectorInputPort("contact", 1)
        self.detection_time_port = self.DeclareVectorInputPort("detection_time", 1)
        # [status, link, point in link (3), point in world (3), force in world (3), mismatch]
        initial = np.concatenate([[0.0, -1.0], np.full(9, np.nan), [np.nan]])
        self._state = self.DeclareDiscreteState(initial)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        layout = {"status": (0, 1), "link": (1, 2), "point_in_link": (2, 5), "point_in_world": (5, 8),
                  "force_in_world": (8, 11), "mismatch": (11, 12)}
        for name, (a, b) in layout.items():
            self.DeclareVectorOutputPort(
                name, b - a, lambda c, o, a=a, b=b: o.SetFromVector(c.get_discrete_state(self._state).get_value()[a:b]),
                prerequisites_of_calc={self.xd_ticket()})

    def _update(self, context, discrete_state) -> None:
        if self.contact_port.Eval(context)[0] < 0.5:
            return
        if context.get_time() - self.detection_time_port.Eval(context)[0] < self.settling_time - 1e-12:
            return
        if not all(np.all(np.isfinite(port.Eval(context))) for port in (
                self.residuals_port, self.joint_positions_port, self.base_attitude_port, self.base_position_port)):
            return  # keep the last answer
        result = self.locator.isolate(self.residuals_port.Eval(context), self.joint_positions_port.Eval(context),
                                      self.method)
        quat = self.base_attitude_port.Eval(context)
        R = rotation_matrix(quat)
        value = np.concatenate([
            [STATUS[result.status], result.link], result.point_in_link,
            R @ result.point_in_base + self.base_position_port.Eval(context), R @ result.force_in_base,
            [result.mismatch]])
        discrete_state.get_mutable_vector(self._state).SetFromVector(value)
