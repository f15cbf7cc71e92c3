"""The replay of an estimate from a log: the robot as measured, the estimates and the isolation.

``add_log_visualization(builder, built, meshcat)`` draws, in the playback diagram
(``diagrams.systems.playback``), the robot at its measured configuration (joint encoders, the
base attitude the observers read, the logged base position; the origin when the log has none:
the base position is read only with an isolator) through Drake's
``MultibodyPositionToGeometryPose`` on a visual copy of the robot that is never simulated, and
``diagrams.views.visualization.ForceArrows`` for every estimate at its point, the isolated point
and the isolator's listed contacts. A log has no true force: none is drawn.
``replay_html`` (``diagrams.views.visualization``) makes the page.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, SceneGraph
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

from diagrams.config.resolve import robot_description
from diagrams.views.plots import estimate_color
from diagrams.views.visualization import (FRAMES_PER_SECOND, ForceArrows, PointsInWorld,
                                          connect_estimates_and_isolation, force_scale)
from models import add_robot
from observers.leaf_system import WitnessFreeLeafSystem


class MeasuredRobotState(WitnessFreeLeafSystem):
    """The robot's plant state ``[q; v]`` from measurements (``v`` = 0: only the pose is drawn).

    Input ports: ``joint_positions`` (n, rad), ``base_attitude`` (4, R_WB), ``base_position``
    (3, m, W; NaN: the origin). Output ports: ``positions`` (the plant's q), ``state`` ([q; 0]).
    """

    def __init__(self, plant: MultibodyPlant, robot):
        super().__init__()
        self.set_name("measured_robot_state")
        n = len(robot.joints)
        self._q_rows = np.array([j.position_start() for j in robot.joints])
        self._base = robot.base.floating_positions_start()
        self._nq, self._nv = plant.num_positions(), plant.num_velocities()
        self._joints = self.DeclareVectorInputPort("joint_positions", n)
        self._attitude = self.DeclareVectorInputPort("base_attitude", 4)
        self._position = self.DeclareVectorInputPort("base_position", 3)
        self.DeclareVectorOutputPort("positions", self._nq, lambda c, o: o.SetFromVector(self._q(c)))
        self.DeclareVectorOutputPort("state", self._nq + self._nv,
                                     lambda c, o: o.SetFromVector(np.concatenate([self._q(c), np.zeros(self._nv)])))

    def _q(self, context) -> np.ndarray:
        q = np.zeros(self._nq)
        q[self._q_rows] = self._joints.Eval(context)
        attitude = self._attitude.Eval(context)
        q[self._base:self._base + 4] = attitude / np.linalg.norm(attitude)
        position = self._position.Eval(context)
        q[self._base + 4:self._base + 7] = np.where(np.isfinite(position), position, 0.0)
        return q


def add_log_visualization(builder, built, meshcat) -> ForceArrows:
    """The robot as measured, the estimates and the isolation in ``meshcat`` (module doc)."""
    s, m = built.scenario, built.measurements
    scene_graph = builder.AddSystem(SceneGraph())
    scene_graph.set_name("replay_scene_graph")
    plant = MultibodyPlant(time_step=0.0)  # the robot's visual copy: it has no place in the diagram
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    robot = add_robot(plant, robot_description(s), collision_geometry=False)
    plant.Finalize()
    built.replay_plant = plant  # kept alive with the diagram that uses it
    measured = builder.AddSystem(MeasuredRobotState(plant, robot))
    builder.Connect(m.joint_positions, measured.GetInputPort("joint_positions"))
    builder.Connect(m.base_attitude, measured.GetInputPort("base_attitude"))
    builder.Connect(m.base_position, measured.GetInputPort("base_position"))
    to_pose = builder.AddSystem(MultibodyPositionToGeometryPose(plant))
    builder.Connect(measured.GetOutputPort("positions"), to_pose.get_input_port())
    builder.Connect(to_pose.get_output_port(), scene_graph.get_source_pose_port(plant.get_source_id()))
    meshcat.SetCameraPose([2.6, -2.6, 2.0], [0.5, 0.0, 1.0])
    MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat,
                                   MeshcatVisualizerParams(publish_period=1.0 / FRAMES_PER_SECOND))
    points = [(e.name, plant.GetBodyByName(e.body, robot.instance), e.point) for e in s.estimates]
    where = builder.AddSystem(PointsInWorld(plant, points))
    builder.Connect(measured.GetOutputPort("state"), where.GetInputPort("plant_state"))
    drawer = builder.AddSystem(ForceArrows(
        meshcat, [(e.name, estimate_color(s, e.name)) for e in s.estimates], force_scale(s),
        isolated_point=built.isolator is not None,
        candidates=len(built.locator.bodies) if built.locator is not None else 0,
        listed_contacts=built.isolator.max_contacts if built.isolator else 0))
    connect_estimates_and_isolation(builder, built, drawer, where)
    return drawer


def log_replay_html(meshcat, scenario, listed_contacts) -> str:
    """``replay_html`` of an estimate: its legend without the true force a log does not have."""
    from diagrams.views.visualization import TRUE_COLOR, replay_html

    page = replay_html(meshcat, scenario, force_scale(scenario), isolated_point=scenario.isolator is not None,
                       listed_contacts=listed_contacts)
    r, g, b = (int(255 * x) for x in TRUE_COLOR)
    page = page.replace("<title>orbital-contact replay: true force, ", "<title>orbital-contact replay: ", 1)
    return page.replace(f'<div><span style="display:inline-block;width:14px;height:14px;margin-right:6px;'
                        f'background:rgb({r},{g},{b})"></span>true force</div>', "", 1)
