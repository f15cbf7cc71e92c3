"""The forces of several contacts at known points (eq. 3 / eqs. 22-25 with stacked maps).

Pure forces ``f_1 .. f_k`` (eq. 27) at points ``P_1 .. P_k`` give the
residual target ``sum_j A_j f_j``, ``A_j`` the force columns of the contact
map at ``P_j`` (eq. 3 for the base-joints observer, eq. 22 for the
centroid-joints one). Stacking the maps side by side, ``[A_1 .. A_k]``, the
forces are its least-squares solution on the rows the estimator is told to
use (``all``: 6+n; ``decoupled``: the 3+n moment and joint rows, no base
linear velocity for the centroid-joints observer), with the plain
Moore-Penrose pseudo-inverse in the paper's residual units, as
``WrenchEstimator`` does for one point. It is the estimate the isolator's
contact list makes at the points it isolated, as a block of its own for
points known in advance (a grasp's fingers, a docking probe and a bumper).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import ValueProducer

from observers.dynamics import FreeFloatingDynamics
from observers.leaf_system import WitnessFreeLeafSystem
from observers.momentum.wrench_estimator import check_estimate_arguments, estimate_map, pseudo_inverse_numpy
from observers.quaternions import rotation_matrix

ROUND_OFF = 1e-12  # relative singular value below which a direction gets no weight


class ContactForcesEstimator(WitnessFreeLeafSystem):
    """Forces of ``contacts`` (``(body name, point in the body frame, m)`` each) from an observer's residuals.

    Input ports: ``residuals`` (6+n, an observer's, of the kind ``coordinates``),
    ``joint_positions`` (n, rad), ``base_attitude`` (4, quaternion of ``R_WB``).
    Output ports: ``forces_in_base`` (3k, N, in B, contact by contact), ``forces_in_world``
    (3k, N, rotated by ``base_attitude``), ``valid`` (1: the stacked map has full rank 3k with
    a condition number at most ``max_condition``), ``condition_number`` (1).
    """

    def __init__(self, plant, robot, contacts, coordinates: str = "centroid_joints", residuals: str = "decoupled",
                 dynamics: FreeFloatingDynamics | None = None, max_condition: float = 1e3):
        super().__init__()
        self.set_name("contact_forces_estimator")
        check_estimate_arguments(coordinates, residuals)
        self.dynamics = dynamics if dynamics is not None else FreeFloatingDynamics(plant, robot)
        n = self.dynamics.n
        rows = 6 + n if residuals == "all" else 3 + n
        contacts = list(contacts)
        if not contacts or 3 * len(contacts) > rows:
            raise ValueError(f"contacts: between 1 and {rows // 3} contacts on the {rows} {residuals} rows, "
                             f"got {len(contacts)}")
        self._bodies, self._points = [], []
        for name, point in contacts:
            if not plant.HasBodyNamed(name):
                raise ValueError(f"contacts: no body named {name!r} in the plant")
            point = np.asarray(point, float)
            if point.shape != (3,) or not np.all(np.isfinite(point)):
                raise ValueError(f"contacts: the point on {name!r} must be 3 finite numbers (m), got {point}")
            self._bodies.append(plant.GetBodyByName(name))
            self._points.append(point)
        self.coordinates, self.residuals, self.max_condition = coordinates, residuals, max_condition
        self._first = 0 if residuals == "all" else 3
        k = len(contacts)
        self.residuals_port = self.DeclareVectorInputPort("residuals", 6 + n)
        self.joint_positions_port = self.DeclareVectorInputPort("joint_positions", n)
        self.base_attitude_port = self.DeclareVectorInputPort("base_attitude", 4)
        # The estimate once per change of the inputs: the four outputs read it.
        self._estimate = self.DeclareCacheEntry(
            "estimate", ValueProducer(allocate=lambda: AbstractValue.Make((None,) * 4),
                                      calc=lambda c, v: v.set_value(self.estimate(c))),
            prerequisites_of_calc={self.all_input_ports_ticket()})
        ticket = {self._estimate.ticket()}
        for name, size, k_ in (("forces_in_base", 3 * k, 0), ("forces_in_world", 3 * k, 1), ("valid", 1, 2),
                               ("condition_number", 1, 3)):
            self.DeclareVectorOutputPort(name, size, self._output(k_), prerequisites_of_calc=ticket)

    def _output(self, index):
        def calc(context, output):
            output.SetFromVector(np.atleast_1d(self._estimate.Eval(context)[index]))
        return calc

    def stacked_map(self, q: np.ndarray) -> np.ndarray:
        """The rows' map from the stacked forces (in B) at joint angles ``q``: ``[A_1 .. A_k]``."""
        return np.hstack([estimate_map(self.dynamics, q, body, point, self.coordinates, self.residuals,
                                       force_only=True) for body, point in zip(self._bodies, self._points)])

    def estimate(self, context):
        """(forces in B, forces in W, valid, condition number) from the inputs in ``context``."""
        q = self.joint_positions_port.Eval(context)
        r = self.residuals_port.Eval(context)[self._first:]
        R = rotation_matrix(self.base_attitude_port.Eval(context))
        k = len(self._bodies)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(r))):
            return np.full(3 * k, np.nan), np.full(3 * k, np.nan), 0.0, np.inf
        pinv, condition = pseudo_inverse_numpy(self.stacked_map(q), ROUND_OFF)
        forces = pinv @ r
        in_world = (forces.reshape(k, 3) @ R.T).ravel()
        return forces, in_world, float(np.isfinite(condition) and condition <= self.max_condition), float(condition)
