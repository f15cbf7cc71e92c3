"""Recording a simulated run: exactly the samples its observer stack read, at their instants.

``add_recorder(builder, built)`` logs, for each channel of the scenario
(``diagrams.logs.channels.expected_channels``), the very port the observer stack and the filters
read (the sensors' held samples, the base commands), with a Drake ``VectorLogSink`` at the
channel's own period: the fast channels at the sample period, the star tracker and the camera at
theirs with the time each sample was taken (an outage records no sample). ``record_run``
simulates with it and returns the run, its ``MeasurementLog`` (with the converged filters' start
draws as metadata, so that an estimate from the log starts them as the run did) and its truth.
"""

from __future__ import annotations

import time

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, Multiplexer

from diagrams.build import _progress_monitor, add_scenario, logged_result, make_simulator
from diagrams.config.resolve import sample_period
from diagrams.logs.channels import ChannelSamples, MeasurementLog, expected_channels
from observers.filters.attitude_mekf import AttitudeMEKF
from observers.filters.base_velocity_kalman import BaseVelocityKalmanFilter

FILTER_STARTS = ((AttitudeMEKF, "attitude_filter_random_start"),
                 (BaseVelocityKalmanFilter, "velocity_filter_random_start"))


def _channel_ports(builder: DiagramBuilder, built) -> dict:
    """Each channel's port: ``(value, sample_time or None)``."""
    m = built.measurements
    ports = {"joint_positions": m.joint_positions, "joint_velocities": m.joint_velocities,
             "joint_torques": m.joint_torques, "base_force": m.base_force, "base_moment": m.base_moment,
             "gyro": m.extra["gyro"], "base_attitude": m.base_attitude,
             "base_linear_velocity": m.base_linear_velocity, "base_position": m.base_position}
    out = {name: (port, None) for name, port in ports.items()}
    if "accelerometer" in m.extra:
        out["accelerometer"] = (m.extra["accelerometer"], None)
    if "camera" in m.extra:
        out["camera"] = (m.extra["camera"], m.extra["camera_sample_time"])
    if "star_tracker" in m.extra:
        tracker = builder.GetSubsystemByName("star_tracker")
        out["star_tracker"] = (tracker.attitude_port, tracker.sample_time_port)
    return out


class Recorder:
    """The logger of ``add_recorder``; ``log(context)`` reads it after a run.

    One ``VectorLogSink`` at the sample period ``T`` logs every channel, the star tracker and
    the camera with their sample times. Drake publishes at ``t_k`` before the updates of
    ``t_k``: the row logged at ``t_k`` is the sample taken at ``t_{k-1}``, what the observer
    stack's updates at ``t_k`` read; the row of ``t = 0`` is the sensors' initialization
    sample, which the updates of ``t = 0`` read (the log's ``initial``). A fast channel's row
    ``k`` is so stamped ``t_{k-1}``;
    a stamped channel's sample is where its sample time moved, stamped with it (a sample the
    stack read is logged before the next update: none is missed, none taken after the run's
    last update is kept).
    """

    def __init__(self, builder: DiagramBuilder, built):
        self.channels = expected_channels(built.scenario, built.robot)
        ports = _channel_ports(builder, built)
        group, self._rows, start = [], [], 0
        for c in self.channels:
            value, sample_time = ports[c.name]
            group += [value] + ([sample_time] if sample_time is not None else [])
            self._rows.append((c, slice(start, start + c.size), sample_time is not None))
            start += c.size + (sample_time is not None)
        stack = builder.AddSystem(Multiplexer([p.size() for p in group]))
        stack.set_name("recorded_measurements")
        for k, p in enumerate(group):
            builder.Connect(p, stack.get_input_port(k))
        self._sink = LogVectorOutput(stack.get_output_port(), builder, sample_period(built.scenario))
        self._sink.set_name("record_measurements")

    def log(self, context, metadata: dict, path: str = "") -> MeasurementLog:
        log = self._sink.FindLog(context)
        t, data = log.sample_times(), log.data()
        out, initial = {}, {}
        for c, rows, stamped in self._rows:
            values = data[rows].T
            initial[c.name] = values[0].copy()  # logged at t = 0 before the update of t = 0
            if stamped:  # a new sample where its time moved, and the one of t = 0
                taken = data[rows.stop]
                new = np.concatenate([[False, True], np.diff(taken[1:]) != 0])
                out[c.name] = ChannelSamples(taken[new].copy(), values[new].copy())
            else:  # row k is the sample of t_{k-1} (class doc)
                out[c.name] = ChannelSamples(t[:-1].copy(), values[1:].copy())
        return MeasurementLog(path, out, metadata, initial)


def filter_start_draws(built, context) -> dict:
    """The standard normals the converged filters of ``built`` start from in ``context``."""
    out = {}
    for system in built.diagram.GetSystems():
        for kind, name in FILTER_STARTS:
            if isinstance(system, kind) and system.initialization == "converged":
                out[name] = system.random_start_port.Eval(system.GetMyContextFromRoot(context)).tolist()
    return out


def record_run(scenario, *, progress: bool = False):
    """Simulate ``scenario`` with a ``Recorder``: ``(SimulationResult, MeasurementLog, channels, robot)``."""
    builder = DiagramBuilder()
    built = add_scenario(builder, scenario)
    recorder = Recorder(builder, built)
    built.diagram = builder.Build()
    built.diagram.set_name("orbital_robot")
    simulator = make_simulator(built)
    metadata = filter_start_draws(built, simulator.get_context())
    bar = None
    if progress:
        monitor, bar = _progress_monitor(scenario.duration)
        simulator.set_monitor(monitor)
    start = time.perf_counter()
    try:
        simulator.Initialize()
        simulator.AdvanceTo(scenario.duration)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    result = logged_result(built, simulator.get_context(), scenario, wall)
    return result, recorder.log(simulator.get_context(), metadata), recorder.channels, built.robot


def check_record_path(path, scenario) -> None:
    """A ``--record`` file: ``.csv`` or ``.mcap`` (with the ``logs`` extra) in a directory that
    exists, of a sampled scenario; refused (``LogError``) before anything runs."""
    from pathlib import Path

    from diagrams.logs.channels import LogError

    p = Path(path)
    if scenario.sample_rate <= 0:
        raise LogError(f"--record {path}: sample_rate is {scenario.sample_rate:g}: a continuous run has no samples "
                       f"to record; give the scenario a sample_rate > 0")
    if p.suffix.lower() not in (".csv", ".mcap"):
        raise LogError(f"--record {path}: a log is .csv or .mcap, not {p.suffix or 'a file without suffix'!r}")
    if not p.parent.resolve().is_dir():
        raise LogError(f"--record {path}: the directory {p.parent} does not exist")
    if p.suffix.lower() == ".mcap":
        from diagrams.logs.mcap_format import _require

        _require()


def write_log(path, log: MeasurementLog, channels: list, scenario, robot) -> None:
    """``log`` to ``path``, CSV or MCAP by its suffix (topics: the scenario's ``recorded_log``)."""
    from pathlib import Path

    if Path(path).suffix.lower() == ".mcap":
        from diagrams.logs.estimate import log_config
        from diagrams.logs.mcap_format import write_mcap_log

        write_mcap_log(path, log, channels, log_config(scenario).topics, [j.name() for j in robot.joints])
    else:
        from diagrams.logs.csv_format import write_csv_log

        write_csv_log(path, log, channels)
