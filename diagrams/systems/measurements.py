"""Ideal measurements of a free-floating robot, in the paper's frames."""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import MatrixGain

from models import RobotHandles
from observers.quaternions import normalized, rotation_matrix


class FreeFloatingStateSensor(Diagram):
    """Splits a robot's plant state into the signals the observers read.

    Input port ``robot_state``: ``plant.get_state_output_port(robot.instance)``
    (or a zero-order hold of it, for sampled measurements).

    Output ports:

    - ``joint_positions`` (n, rad), ``joint_velocities`` (n, rad/s)
    - ``base_attitude`` (4): unit quaternion ``[w, x, y, z]`` of ``R_WB``
    - ``base_angular_velocity`` (3, rad/s, in B)
    - ``base_linear_velocity`` (3, m/s, of the B origin, in B)
    - ``base_position`` (3, m, B origin in W)

    The entries that are the state's own (joint angles and rates, base position) are
    selected by Drake ``MatrixGain``s (rows of the identity: the same doubles, and no Python);
    the base attitude and velocities in B by ``BaseMotionInBase``. The outputs have no state:
    sampling is done upstream.
    """

    def __init__(self, plant: MultibodyPlant, robot: RobotHandles):
        super().__init__()
        layout = _StateLayout(plant, robot)
        size = layout.size
        builder = DiagramBuilder()
        builder.ExportInput(builder.AddNamedSystem("base_motion", BaseMotionInBase(layout)).robot_state_port,
                            "robot_state")
        base_motion = builder.GetSubsystemByName("base_motion")
        selected = {}
        for name, index in (("joint_positions", layout.q), ("joint_velocities", layout.qd),
                            ("base_position", layout.position)):
            rows = np.eye(size)[index]
            selected[name] = builder.AddNamedSystem(name, MatrixGain(rows))
            builder.ConnectInput("robot_state", selected[name].get_input_port())
        for name in ("joint_positions", "joint_velocities"):
            builder.ExportOutput(selected[name].get_output_port(), name)
        builder.ExportOutput(base_motion.base_attitude_port, "base_attitude")
        builder.ExportOutput(selected["base_position"].get_output_port(), "base_position")
        builder.ExportOutput(base_motion.base_angular_velocity_port, "base_angular_velocity")
        builder.ExportOutput(base_motion.base_linear_velocity_port, "base_linear_velocity")
        builder.BuildInto(self)
        self.set_name("state_sensor")
        self.robot_state_port = self.get_input_port(0)


class _StateLayout:
    """Where a robot's signals are in its own state ``[q; v]`` (slices: views, not copies)."""

    def __init__(self, plant: MultibodyPlant, robot: RobotHandles):
        nq_i = plant.num_positions(robot.instance)
        self.size = nq_i + plant.num_velocities(robot.instance)
        # Full-plant position/velocity index -> index inside this instance's state.
        q_local = {int(i): k for k, i in enumerate(
            plant.GetPositionsFromArray(robot.instance, np.arange(plant.num_positions())))}
        v_local = {int(i): k for k, i in enumerate(
            plant.GetVelocitiesFromArray(robot.instance, np.arange(plant.num_velocities())))}
        floating = robot.base.floating_positions_start(), robot.base.floating_velocities_start_in_v()
        # Slices where the entries are consecutive (always, for a robot's own state).
        self.quaternion = _as_slice(np.array([q_local[floating[0] + k] for k in range(4)]))
        self.position = _as_slice(np.array([q_local[floating[0] + 4 + k] for k in range(3)]))
        self.angular_velocity = _as_slice(np.array([nq_i + v_local[floating[1] + k] for k in range(3)]))
        self.linear_velocity = _as_slice(np.array([nq_i + v_local[floating[1] + 3 + k] for k in range(3)]))
        self.q = _as_slice(np.array([q_local[j.position_start()] for j in robot.joints]))
        self.qd = _as_slice(np.array([nq_i + v_local[j.velocity_start()] for j in robot.joints]))


class BaseMotionInBase(LeafSystem):
    """The base attitude and velocities of a robot's state, in B.

    Input port ``robot_state`` (the robot's ``[q; v]``). Output ports: ``base_attitude`` (4,
    unit quaternion ``[w, x, y, z]`` of ``R_WB``), ``base_angular_velocity`` (3, rad/s, in B),
    ``base_linear_velocity`` (3, m/s, of the B origin, in B): ``R_WB^T`` times Drake's W
    vectors.
    """

    def __init__(self, layout: _StateLayout):
        super().__init__()
        self.set_name("base_motion")
        self._layout = layout
        self.robot_state_port = self.DeclareVectorInputPort("robot_state", layout.size)
        ticket = {self.input_port_ticket(self.robot_state_port.get_index())}
        self.base_attitude_port = self.DeclareVectorOutputPort(
            "base_attitude", 4, lambda c, o: o.SetFromVector(normalized(self._x(c)[layout.quaternion])),
            prerequisites_of_calc=ticket)
        self.base_angular_velocity_port = self.DeclareVectorOutputPort(
            "base_angular_velocity", 3, lambda c, o: o.SetFromVector(self._in_base(c, layout.angular_velocity)),
            prerequisites_of_calc=ticket)
        self.base_linear_velocity_port = self.DeclareVectorOutputPort(
            "base_linear_velocity", 3, lambda c, o: o.SetFromVector(self._in_base(c, layout.linear_velocity)),
            prerequisites_of_calc=ticket)

    def _x(self, context) -> np.ndarray:
        return self.robot_state_port.Eval(context)

    def _in_base(self, context, index) -> np.ndarray:
        """``R_WB^T u`` of the W vector ``u`` at ``index`` of the state."""
        x = self._x(context)
        return rotation_matrix(x[self._layout.quaternion]).T @ x[index]


def _as_slice(index: np.ndarray):
    """``index`` (ascending, consecutive) as a slice: a view, not numpy's fancy-index copy."""
    if len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        return slice(int(index[0]), int(index[0]) + len(index))
    return index
