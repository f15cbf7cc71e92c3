"""Ideal measurements of a free-floating robot, in the paper's frames."""

from __future__ import annotations

import math
import numpy as np
from pydrake.multibody.plant import MultibodyPlant


from models import RobotHandles
from observers.kernels import compiled, jit
from observers.leaf_system import WitnessFreeLeafSystem
from observers.quaternions import normalized, rotation_matrix


# -- compiled kernels ---------------------------------------------------------------
# The state sensor's base attitude and velocities in B: one call per sample
# (``observers.kernels.jit``; ``compiled()`` picks them or the numpy twins named in each docstring).
# Inside a whole diagram each numpy call costs 2-4 us, several times its cost alone (the diagram's
# code and data do not stay in the caches between two calls). Same operations in the same order as
# the twins.


@jit
def _unit_quaternion(x, start):
    """``(w, x, y, z, n)``: ``x[start:start + 4]`` divided by its norm ``n``, as ``quaternions.normalized``
    does (all zero with ``n = 0`` for a zero quaternion)."""
    w, a, b, c = x[start], x[start + 1], x[start + 2], x[start + 3]
    n = math.sqrt(w * w + a * a + b * b + c * c)
    if n == 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0
    return w / n, a / n, b / n, c / n, n


@jit
def vector_in_base(x, quat_start, vector_start, out):
    """``out = R_WB^T u``: the W vector ``u = x[vector_start:vector_start + 3]`` in B.

    ``R_WB`` is ``quaternions.rotation_matrix`` of ``x[quat_start:quat_start + 4]``
    (normalized; ``out`` all NaN for a zero quaternion). Twin of
    ``FreeFloatingStateSensor._in_base_numpy``.
    """
    w, a, b, c, n = _unit_quaternion(x, quat_start)
    if n == 0.0:
        for i in range(3):
            out[i] = np.nan
        return
    u0, u1, u2 = x[vector_start], x[vector_start + 1], x[vector_start + 2]
    out[0] = (1 - 2 * (b * b + c * c)) * u0 + 2 * (a * b + w * c) * u1 + 2 * (a * c - w * b) * u2
    out[1] = 2 * (a * b - w * c) * u0 + (1 - 2 * (a * a + c * c)) * u1 + 2 * (b * c + w * a) * u2
    out[2] = 2 * (a * c + w * b) * u0 + 2 * (b * c - w * a) * u1 + (1 - 2 * (a * a + b * b)) * u2


@jit
def normalized_quaternion(x, start, out):
    """``out = x[start:start + 4] / |x[start:start + 4]|`` (all NaN for a zero quaternion), the
    operations of ``quaternions.normalized`` (its twin)."""
    w, a, b, c, n = _unit_quaternion(x, start)
    if n == 0.0:
        for i in range(4):
            out[i] = np.nan
        return
    out[0], out[1], out[2], out[3] = w, a, b, c


class FreeFloatingStateSensor(WitnessFreeLeafSystem):
    """Splits a robot's plant state into the signals the observers read.

    Input port ``robot_state``: ``plant.get_state_output_port(robot.instance)``
    (or a zero-order hold of it, for sampled measurements).

    Output ports:

    - ``joint_positions`` (n, rad), ``joint_velocities`` (n, rad/s)
    - ``base_attitude`` (4): unit quaternion ``[w, x, y, z]`` of ``R_WB``
    - ``base_angular_velocity`` (3, rad/s, in B)
    - ``base_linear_velocity`` (3, m/s, of the B origin, in B)
    - ``base_position`` (3, m, B origin in W)

    The outputs have no state: sampling is done upstream.
    """

    def __init__(self, plant: MultibodyPlant, robot: RobotHandles):
        super().__init__()
        self.set_name("state_sensor")
        nq_i = plant.num_positions(robot.instance)
        nv_i = plant.num_velocities(robot.instance)
        # Full-plant position/velocity index -> index inside this instance's state.
        q_local = {int(i): k for k, i in enumerate(
            plant.GetPositionsFromArray(robot.instance, np.arange(plant.num_positions())))}
        v_local = {int(i): k for k, i in enumerate(
            plant.GetVelocitiesFromArray(robot.instance, np.arange(plant.num_velocities())))}
        floating = robot.base.floating_positions_start(), robot.base.floating_velocities_start_in_v()
        # Slices where the entries are consecutive (always, for a robot's own state).
        self._quat = _as_slice(np.array([q_local[floating[0] + k] for k in range(4)]))
        self._pos = _as_slice(np.array([q_local[floating[0] + 4 + k] for k in range(3)]))
        self._w = _as_slice(np.array([nq_i + v_local[floating[1] + k] for k in range(3)]))
        self._v = _as_slice(np.array([nq_i + v_local[floating[1] + 3 + k] for k in range(3)]))
        if not all(isinstance(rows, slice) for rows in (self._quat, self._w, self._v)):  # a floating joint's are
            raise ValueError(f"{robot.base.name()}: its floating joint's state is not contiguous")
        # The joint angles' and rates' rows of the robot state, in the paper's q order: what sensors
        # that sample them straight from the plant's state select (WhiteNoiseSampler's rows).
        self.joint_position_rows = np.array([q_local[j.position_start()] for j in robot.joints], dtype=np.int64)
        self.joint_velocity_rows = np.array([nq_i + v_local[j.velocity_start()] for j in robot.joints],
                                            dtype=np.int64)
        self._q, self._qd = _as_slice(self.joint_position_rows), _as_slice(self.joint_velocity_rows)
        n = len(robot.joints)

        self.robot_state_port = self.DeclareVectorInputPort("robot_state", nq_i + nv_i)
        ticket = {self.input_port_ticket(self.robot_state_port.get_index())}
        q, qd, pos = self._q, self._qd, self._pos
        self.DeclareVectorOutputPort("joint_positions", n, lambda c, o: o.SetFromVector(self._x(c)[q]),
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("joint_velocities", n, lambda c, o: o.SetFromVector(self._x(c)[qd]),
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("base_attitude", 4, self._calc_quaternion, prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("base_position", 3, lambda c, o: o.SetFromVector(self._x(c)[pos]),
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("base_angular_velocity", 3, lambda c, o: self._calc_in_base(c, self._w, o),
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("base_linear_velocity", 3, lambda c, o: self._calc_in_base(c, self._v, o),
                                     prerequisites_of_calc=ticket)

    def _x(self, context) -> np.ndarray:
        return self.robot_state_port.Eval(context)

    def _calc_quaternion(self, context, output) -> None:
        if compiled():  # into the output's own storage
            normalized_quaternion(self._x(context), self._quat.start, output.get_mutable_value())
        else:
            output.SetFromVector(normalized(self._x(context)[self._quat]))

    def _calc_in_base(self, context, index, output) -> None:
        """``R_WB^T u`` of the W vector ``u`` at ``index`` of the state (``_w`` or ``_v``)."""
        if compiled():  # into the output's own storage
            vector_in_base(self._x(context), self._quat.start, index.start, output.get_mutable_value())
        else:
            output.SetFromVector(self._in_base_numpy(context, index))

    def _in_base_numpy(self, context, index) -> np.ndarray:
        """The reference of ``vector_in_base``."""
        x = self._x(context)
        return rotation_matrix(x[self._quat]).T @ x[index]


def _as_slice(index: np.ndarray):
    """``index`` (ascending, consecutive) as a slice: a view, not numpy's fancy-index copy."""
    if len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        return slice(int(index[0]), int(index[0]) + len(index))
    return index
