"""A log's measurements as a Drake source, and the observer stack of a scenario wired on it.

``MeasurementPlayback`` outputs each channel of a log put on its grid
(``diagrams.logs.policies``) on a port named as the channel (``diagrams.logs.channels``: joint
positions, velocities and torques, gyro, accelerometer, star tracker, camera, base commands,
the truth sources), plus ``<channel>_sample_time`` (s) for the star tracker and the camera and
``<channel>_held`` (1 while the channel holds a missing or NaN sample). Each channel is a
discrete state updated by a periodic event of its own period at ``k T``, which it holds until
the next: the timing of the sensors it replaces (``diagrams.systems.sensors``), so the filters
and observers that update at the same instants read the same values. Before the update of
``t = 0`` it holds the channel's ``initial`` value (the sensors' initialization sample).

``build_playback_diagram(scenario, grids)`` wires the scenario's filters (MEKF, velocity Kalman
filter; ``diagrams.systems.measurement_chain``) and its observer stack
(``diagrams.build.add_observer_stack``) on the playback, exactly as ``build_diagram`` wires them
on the sensors. The robot model comes from the scenario (a shipped robot or a model file); its
plant is used for the model only: nothing integrates a plant state.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from diagrams.build import OrbitalRobotDiagram, add_observer_stack, observer_model
from diagrams.config.resolve import measurement_chain_config, robot_description, sample_period
from diagrams.logs.channels import STAMPED
from diagrams.systems.measurement_chain import (Measurements, apply_attitude_filter, apply_velocity_filter,
                                                attitude_filter_logs, velocity_filter_logs)
from diagrams.systems.observer_stack import Sampling
from diagrams.systems.robot import shared_orbital_plant
from observers import FreeFloatingDynamics
from observers.leaf_system import WitnessFreeLeafSystem


class MeasurementPlayback(WitnessFreeLeafSystem):
    """Zero-order hold of logged channels on their grids (module doc).

    ``grids``: ``ChannelGrid``s (``values`` (K, size) at ``k T``, ``fresh`` (K,)). Output ports per
    channel: ``<name>`` (its unit, ``diagrams.logs.channels``), ``<name>_held`` (1), and for the
    star tracker and camera ``<name>_sample_time`` (s, the instant of the sample held).
    """

    def __init__(self, grids: list):
        super().__init__()
        self.set_name("measurement_playback")
        by_period = {}
        for g in grids:
            c = g.channel
            last = len(g.fresh) - 1
            held = np.where(g.fresh, 0.0, 1.0)[:, None]
            value, held_index = self.DeclareDiscreteState(g.initial), self.DeclareDiscreteState(held[0])
            self.DeclareStateOutputPort(c.name, value)
            self.DeclareStateOutputPort(f"{c.name}_held", held_index)
            # Each state's row at every instant, made once: an update only copies rows.
            tables = by_period.setdefault(c.period, ([], []))
            tables[0].extend([(value, g.values, last), (held_index, held, last)])
            if c.name in STAMPED:
                time = self.DeclareDiscreteState([0.0])
                self.DeclareStateOutputPort(f"{c.name}_sample_time", time)
                tables[1].append((time, g.fresh, last))
        for period, (rows, stamps) in by_period.items():
            self.DeclarePeriodicDiscreteUpdateEvent(
                period, 0.0, lambda context, state, T=period, rows=tuple(rows), stamps=tuple(stamps):
                self._update(context, state, T, rows, stamps))

    @staticmethod
    def _update(context, state, T, rows, stamps) -> None:
        t = context.get_time()
        k = int(round(t / T))
        set_value = state.set_value
        for index, table, last in rows:
            set_value(index, table[k if k < last else last])
        for index, fresh, last in stamps:
            if fresh[k if k < last else last]:  # a held sample keeps its time: the filters see nothing new
                set_value(index, [t])


def build_playback_diagram(scenario, grids: dict, metadata: dict | None = None, visualize=None) -> OrbitalRobotDiagram:
    """The diagram of ``scenario``'s filters and observer stack on the playback of ``grids``
    (channel name -> ``ChannelGrid``). ``metadata``: a recorded run's filter start draws
    (``attitude_filter_random_start``, ``velocity_filter_random_start``); without them a
    converged filter draws its start from the scenario's seed. ``visualize(builder, built)``,
    if given, adds its systems before the diagram is built (``diagrams.logs.replay``)."""
    s, metadata = scenario, metadata or {}
    plant, _, robot = shared_orbital_plant(robot_description(s))
    dynamics = FreeFloatingDynamics(plant, robot)
    sampling = Sampling(sample_period(s), s.dynamics_period)
    builder = DiagramBuilder()
    playback = builder.AddSystem(MeasurementPlayback(list(grids.values())))
    port = playback.GetOutputPort
    chain = measurement_chain_config(s)

    def random_start(name):
        if name not in metadata:
            return None
        return builder.AddNamedSystem(name, ConstantVectorSource(np.asarray(metadata[name], float))).get_output_port()

    extra = {"gyro": port("gyro")}
    if s.attitude == "mekf":
        mekf = apply_attitude_filter(chain, builder, port("gyro"), port("star_tracker"),
                                     port("star_tracker_sample_time"), grids["star_tracker"].channel.period,
                                     random_start("attitude_filter_random_start"))
        attitude, angular_velocity = mekf.attitude_port, mekf.angular_velocity_port
        extra.update(star_tracker=port("star_tracker"), **attitude_filter_logs(mekf))
    else:
        attitude, angular_velocity = port("base_attitude"), port("gyro")
    if s.base_velocity == "kalman":
        kalman = apply_velocity_filter(chain, builder, port("gyro"), port("accelerometer"), port("camera"),
                                       port("camera_sample_time"), grids["camera"].channel.period,
                                       random_start("velocity_filter_random_start"))
        linear_velocity = kalman.base_linear_velocity_port
        extra.update(accelerometer=port("accelerometer"), camera=port("camera"),
                     camera_sample_time=port("camera_sample_time"), **velocity_filter_logs(kalman))
    else:
        linear_velocity = port("base_linear_velocity")
    if "base_position" in grids:
        base_position = port("base_position")
    else:  # read by the isolator only, which is not there
        base_position = builder.AddNamedSystem("no_base_position", ConstantVectorSource(np.full(3, np.nan))).get_output_port()
    measurements = Measurements(
        joint_positions=port("joint_positions"), joint_velocities=port("joint_velocities"),
        base_angular_velocity=angular_velocity, base_linear_velocity=linear_velocity, base_attitude=attitude,
        base_position=base_position, joint_torques=port("joint_torques"), base_force=port("base_force"),
        base_moment=port("base_moment"), extra=extra)
    model = observer_model(s.model_error, plant, robot, dynamics)
    built = OrbitalRobotDiagram(
        scenario=s, plant=plant, robot=robot, dynamics=dynamics, measurements=measurements, contacts=[],
        observers={}, estimators={}, loggers={}, joint_command_port=None, observer_dynamics=model.dynamics)
    logged = []

    def log(name, port_, rows=None):
        logged.append((name, port_) if rows is None else (name, port_, rows))

    log("base_moment", measurements.base_moment)
    for name, p in extra.items():
        log(name, p)
    for name in grids:
        log(f"log_held_{name}", port(f"{name}_held"))
    add_observer_stack(builder, built, model, sampling, log)
    built.add_logs(builder, logged)
    if visualize is not None:
        visualize(builder, built)
    built.diagram = builder.Build()
    built.diagram.set_name("orbital_robot_playback")
    return built
