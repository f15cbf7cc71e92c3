"""Reconstruction of a contact wrench at a known point (Sect. 4).

For a wrench ``F = [f; m]`` (force, moment about the contact point P, both
in B) the external generalized force is ``Q_ext = J_P^T F`` (eq. 3, with
``J_P`` the 6 x (6+n) point Jacobian in paper coordinates). The observers
estimate ``Q_ext`` (base-joints, eq. 6) or ``W Q_ext`` (centroid-joints,
eqs. 21-23, ``W`` from ``CentroidalTerms.force_map``). The estimator
solves the linear least-squares problem of the rows it is told to use:

- ``residuals="all"``: every row, the pseudo-inverse of eq. 3 (base-joints)
  or eq. 24 (centroid-joints);
- ``residuals="decoupled"``: without the three force rows, i.e. eq. 3
  without its first block row, or eq. 25 (centroid-joints: moment about
  the CM and joint rows only, no dependence on the base linear velocity).

Weighting: the plain Moore-Penrose pseudo-inverse over the rows in the
paper's residual units (N, N m about the reference point, N m), as the
paper does.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import Body


import observers.kernels as kernels
from observers.dynamics import (COORDINATES, ContactMapKeys, FreeFloatingDynamics, SolverSpec, contact_map,
                                kept_contact_map)
from observers.health import LastGoodValue, finite
from observers.leaf_system import WitnessFreeLeafSystem
from observers.quaternions import rotation_matrix
from observers.sampling import LatchedInput

RESIDUAL_SETS = ("all", "decoupled")
# The rows of each output in the ``estimate`` output port.
ESTIMATE_ROWS = {"wrench_in_base": slice(0, 6), "wrench_in_world": slice(6, 12), "valid": slice(12, 13),
                 "condition_number": slice(13, 14), "wrench_in_frame": slice(14, 20)}
ROUND_OFF = 1e-12  # relative singular value below which a direction gets no weight


def estimate_map(dynamics: FreeFloatingDynamics, q: np.ndarray, body: Body, point, coordinates: str,
                 residuals: str, force_only: bool = False, workspace=None) -> np.ndarray:
    """The map a ``WrenchEstimator`` inverts: residual rows (``all``: 6+n; ``decoupled``: the
    3+n moment and joint rows) from the wrench ``[f; m]`` at ``point`` of ``body`` (in B, the
    moment about the point; ``force_only``: ``f`` alone), eqs. 3 and 22-25."""
    A = contact_map(dynamics, q, body, point, coordinates, workspace)
    return A[0 if residuals == "all" else 3:, :3 if force_only else 6]


def check_estimate_arguments(coordinates: str, residuals: str) -> None:
    """Raise ValueError naming the argument unless ``coordinates`` and ``residuals`` are known."""
    if coordinates not in COORDINATES:
        raise ValueError(f"coordinates must be one of {COORDINATES}, got {coordinates!r}")
    if residuals not in RESIDUAL_SETS:
        raise ValueError(f"residuals must be one of {RESIDUAL_SETS}, got {residuals!r}")


def rank_and_condition(A: np.ndarray, max_condition: float) -> tuple[int, float]:
    """Rank of ``A`` counting singular values above ``s_max / max_condition``, and its condition
    number ``s_max / s_min`` as a ``WrenchEstimator`` reports it: inf below round-off (1e-12),
    and inf for fewer rows than unknowns (the missing singular values are zero)."""
    s = np.linalg.svd(A, compute_uv=False)
    if not s[0] > 0:
        return 0, np.inf
    rank = int(np.sum(s > s[0] / max_condition))
    if len(s) < A.shape[1]:
        return rank, np.inf
    return rank, float(s[0] / s[-1]) if s[-1] > s[0] * ROUND_OFF else np.inf


def pseudo_inverse_numpy(A: np.ndarray, rcond: float) -> tuple[np.ndarray, float]:
    """Moore-Penrose pseudo-inverse of ``A`` and its condition number, by LAPACK's SVD.

    Directions with singular values at or below ``s_max rcond`` get no
    weight, and the condition number is then ``inf``. The reference of
    ``kernels.pseudo_inverse``.
    """
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    keep = s > s[0] * rcond
    if keep.all() and len(s) == A.shape[1]:  # a wide A (fewer rows than unknowns) leaves some unobserved
        return (Vt.T / s) @ U.T, s[0] / s[-1]
    return (Vt.T[:, keep] / s[keep]) @ U.T[keep], np.inf


class WrenchEstimator(WitnessFreeLeafSystem):
    """Estimate of the contact wrench at a known point from observer residuals.

    Input ports:

    - ``residuals`` (6+n): an observer's output, of the kind ``coordinates``
    - ``joint_positions`` (n, rad)
    - ``base_attitude`` (4): unit quaternion ``[w, x, y, z]`` of ``R_WB``

    Output ports:

    - ``wrench_in_base`` (6): ``[f (N); m (N m, about P)]`` in B
    - ``wrench_in_world`` (6): the same wrench expressed in the world frame
    - ``valid`` (1): 0 while an input is not finite (the wrench outputs then
      hold their last good value, with ``sample_period > 0``; zeros
      otherwise), and 0 while the condition number is above
      ``max_condition`` (the outputs are then the least-squares estimate,
      which amplifies the residuals' relative error that many times)
    - ``condition_number`` (1): of the least-squares matrix used; large
      values mean the point's wrench is poorly observable at this
      configuration, ``inf`` that part of it is not observable at all (the
      estimate is then the minimum-norm one), or no map while the joint
      angles are not finite

    - ``wrench_in_frame`` (6), with ``frame`` given: the same wrench (moment
      still about P) expressed in that frame of the plant, e.g. the
      end-effector frame E; the rotation ``R_FB`` comes from the measured
      joint angles (forward kinematics of the observers' model)
    - ``estimate`` (14, or 20 with ``frame``): all of the above in one vector,
      ``[wrench_in_base; wrench_in_world; valid; condition_number]`` then
      ``wrench_in_frame`` (``ESTIMATE_ROWS``), for loggers: one call into
      Python per sample instead of one per port

    ``force_only=True`` estimates a pure force at P (``m = 0``, the
    assumption of eq. 27): three unknowns instead of six.
    ``dynamics_period`` (s, a multiple of ``sample_period``): the contact
    map is evaluated at joint angles latched that often (``LatchedInput``).

    Scratch: ``dynamics`` is the immutable model; the plant context and the
    map, its solver and ``R_FB``, kept by configuration, live in a
    ``DynamicsWorkspace`` in the Context (the diagram's shared one on the
    ``dynamics_workspace`` input, else the block's own cache entry).
    """

    def __init__(self, plant, body: Body, point, coordinates: str = "centroid_joints",
                 residuals: str = "decoupled", force_only: bool = False, robot=None,
                 dynamics: FreeFloatingDynamics | None = None, sample_period: float = 0.0,
                 frame=None, dynamics_period: float = 0.0, max_condition: float = 1e3):
        super().__init__()
        check_estimate_arguments(coordinates, residuals)
        self.dynamics = dynamics if dynamics is not None else FreeFloatingDynamics(plant, robot)
        n = self.dynamics.n
        self.body, self.point = body, np.asarray(point, dtype=float).reshape(3)
        self.coordinates, self.residuals = coordinates, residuals
        self._rows = slice(0, 6 + n) if residuals == "all" else slice(3, 6 + n)
        self._columns = slice(0, 3) if force_only else slice(0, 6)
        self._rcond = ROUND_OFF
        self._map_keys = ContactMapKeys(body, self.point, coordinates)
        self._solver_key = (id(self), "least_squares_solver")  # results of this block, with the configuration
        # Made by a shared workspace with the configuration's other terms (connect_workspaces).
        self.workspace_solvers = (SolverSpec(self._map_keys, self._rows.start, self._columns.stop, self._solver_key,
                                             self._rcond),)
        if not max_condition >= 1:
            raise ValueError(f"max_condition must be >= 1, got {max_condition!r}")
        self.max_condition = float(max_condition)

        self.residuals_port = self.DeclareVectorInputPort("residuals", 6 + n)
        self.joint_positions_port = self.DeclareVectorInputPort("joint_positions", n)
        self.base_attitude_port = self.DeclareVectorInputPort("base_attitude", 4)
        self._matrix_q = LatchedInput(self, self.joint_positions_port, dynamics_period, sample_period)
        self._residuals, self._base_attitude = self.residuals_port.Eval, self.base_attitude_port.Eval  # bound once
        # The contact map and its solver at the latched joint angles, R_FB at the live ones: a
        # workspace keeps both configurations (DynamicsWorkspace.KEPT_CONFIGURATIONS).
        self._workspace = self.dynamics.declare_workspace(self)
        # All outputs are rows of `estimate`, computed once per change of the inputs; its wrench
        # rows are held while an input is bad (LastGoodValue).
        self._frame = frame
        size = self._estimate_size = 14 if frame is None else 20
        self._held = LastGoodValue(self, size - 2, sample_period)
        tickets = {self.all_input_ports_ticket(), self._matrix_q.ticket, self._held.ticket}
        self.estimate_port = self.DeclareVectorOutputPort("estimate", size, self._calc_estimate,
                                                          prerequisites_of_calc=tickets)
        self._held.hold(self.estimate_port, slice(0, 12) if frame is None else np.r_[0:12, 14:20])

        def rows_of_estimate(name):
            rows = ESTIMATE_ROWS[name]
            return self.DeclareVectorOutputPort(
                name, rows.stop - rows.start, lambda c, o: o.SetFromVector(self.estimate_port.Eval(c)[rows]),
                prerequisites_of_calc=tickets)

        self.wrench_in_base_port = rows_of_estimate("wrench_in_base")
        self.wrench_in_world_port = rows_of_estimate("wrench_in_world")
        self.valid_port = rows_of_estimate("valid")
        if frame is not None:
            self.wrench_in_frame_port = rows_of_estimate("wrench_in_frame")
        self.condition_number_port = rows_of_estimate("condition_number")

    def _calc_estimate(self, context, output) -> None:
        values = output.get_mutable_value()  # the output's own storage: every row is written below
        ok, condition = self._estimate(context, values)
        if ok:
            values[12] = float(condition <= self.max_condition)
        else:
            held = self._held.held(context)
            values[:12], values[14:], values[12] = held[:12], held[12:], 0.0
        values[13] = condition

    def _solve(self, q, workspace, memo):
        """``(pseudo-inverse, condition number)`` of the map at joint angles ``q`` (``memo``: theirs)."""
        A = kept_contact_map(self.dynamics, q, self._map_keys, workspace, memo)
        if kernels.compiled():
            return kernels.pseudo_inverse(A, self._rows.start, self._columns.stop, self._rcond)
        return pseudo_inverse_numpy(A[self._rows, self._columns], self._rcond)

    def _estimate(self, context, values):
        """``(ok, condition number)``: with ``ok``, ``[f; m]`` in B, in W and in the frame (if any)
        written to ``values``' rows of them (``ESTIMATE_ROWS``); not ``ok`` if an input is not finite."""
        q = self._matrix_q.value(context)
        workspace = self._workspace.Eval(context)
        # The solver is kept with the configuration (latched joint angles last several samples).
        memo = workspace.memo(q)
        kept = memo.get(self._solver_key)
        if kept is None:
            q_finite = memo.get("finite")  # (checked once per configuration for all its readers)
            if q_finite is None:
                q_finite = memo["finite"] = kernels.finite_vector(q) if kernels.compiled() else finite(q)
            if q_finite:  # the shared workspace's plan makes it with the configuration's terms, else here
                kept = self.dynamics.stack_solver(q, workspace, memo, self._solver_key)
                if kept is None:
                    kept = memo[self._solver_key] = self._solve(q, workspace, memo)
            else:
                kept = memo[self._solver_key] = (None, np.inf)
        solver, condition = kept
        if solver is None:
            return False, condition
        r = self._residuals(context)
        quat = self._base_attitude(context)
        if kernels.compiled():
            ok = kernels.wrench_estimate(solver, r, self._rows.start, quat, values)
        else:
            wrench, ok = self._wrenches_numpy(solver, r, quat)
            values[:12] = wrench
        if not ok:
            return False, condition
        if self._frame is not None:
            q = self.joint_positions_port.Eval(context)
            if not finite(q):
                return False, condition
            R_FB = workspace.kept(q, (self, "R_FB"), lambda: (
                self.dynamics.body_pose_in_base(q, self._frame.body(), workspace)
                @ self._frame.GetFixedPoseInBodyFrame()).rotation().matrix().T)
            values[14:17], values[17:20] = R_FB @ values[0:3], R_FB @ values[3:6]
        return True, condition

    def _wrenches_numpy(self, solver, r, quat):
        """``([f; m] in B; in W], ok)``: the reference of ``kernels.wrench_estimate``."""
        if not finite(r, quat) or not quat @ quat > 0:
            return np.zeros(12), False
        wrench = np.zeros(12)
        wrench[self._columns] = solver @ r[self._rows]
        R = rotation_matrix(quat)
        wrench[6:9], wrench[9:12] = R @ wrench[0:3], R @ wrench[3:6]
        return wrench, True

    def latch(self, context) -> None:
        self._matrix_q.latch(context)
        self._held.latch(context)
