"""The observer stack of a scenario run on a recorded log: ``estimate_from_log``.

Reads the log (``.csv``: ``diagrams.logs.csv_format``; ``.mcap``: ``diagrams.logs.mcap_format``),
checks its channels against the scenario's robot, puts every channel on its grid
(``diagrams.logs.policies``), plays it back into the scenario's filters and observer stack
(``diagrams.systems.playback``) over the scenario's duration, and returns a
``SimulationResult`` with the same signals as a run's (plus ``log_held_<channel>``), the
truth's signals added when there is a truth file, and each channel's health.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from diagrams.build import SimulationResult, latch_sample_holds, logged_result
from diagrams.config.resolve import robot_description
from diagrams.config.validation import validate_scenario
from diagrams.logs.channels import LogError, check_joint_limits, expected_channels
from diagrams.logs.config import RecordedLogConfig
from diagrams.logs.policies import grid_channel, time_origin
from diagrams.systems.robot import shared_orbital_plant

FORMATS = (".csv", ".mcap")


def log_config(scenario) -> RecordedLogConfig:
    return scenario.recorded_log or RecordedLogConfig()


def read_log(path, scenario, channels):
    """The ``MeasurementLog`` of ``channels`` in the file at ``path`` (its format by suffix)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        from diagrams.logs.csv_format import read_csv_log

        return read_csv_log(path, channels)
    if suffix == ".mcap":
        from diagrams.logs.mcap_format import read_mcap_log

        return read_mcap_log(path, channels, log_config(scenario).topics)
    raise LogError(f"--log {path}: a log is {' or '.join(FORMATS)}, not {suffix or 'a file without suffix'!r}")


def grid_log(scenario, log, channels) -> dict:
    """Each channel of ``log`` on its grid over the scenario's duration (``policies``)."""
    config = log_config(scenario)
    specs = {c.name: c for c in channels}
    t0 = time_origin(log.channels, specs)
    grids = {c.name: grid_channel(c, log.channels[c.name], t0, scenario.duration, config.max_held_samples,
                                  config.max_jitter_fraction, log.initial.get(c.name)) for c in channels}
    return grids


def estimate_from_log(scenario, log_path, truth_path=None, visualize=None) -> tuple[SimulationResult, dict]:
    """``(result, health)`` of ``scenario``'s observer stack on the log at ``log_path`` (module doc).
    Refusals are ``LogError`` (a ``ScenarioError``): one line naming the channel and the time.
    ``visualize``: as for ``build_playback_diagram`` (the replay)."""
    from diagrams.systems.playback import build_playback_diagram

    validate_scenario(scenario)
    _, _, robot = shared_orbital_plant(robot_description(scenario))
    channels = expected_channels(scenario, robot)
    start = time.perf_counter()
    log = read_log(log_path, scenario, channels)
    lower, upper = (np.array([getattr(j, f"position_{side}_limits")()[0] for j in robot.joints])
                    for side in ("lower", "upper"))
    check_joint_limits(channels[0], log.channels["joint_positions"], lower, upper)
    grids = grid_log(scenario, log, channels)
    built = build_playback_diagram(scenario, grids, log.metadata, visualize)
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    built.diagram.SetRandomContext(context, RandomGenerator(scenario.random_seed))
    ApplySimulatorConfig(scenario.simulator, simulator)
    latch_sample_holds(built.diagram, context)
    run_start = time.perf_counter()
    simulator.Initialize()
    simulator.AdvanceTo(scenario.duration)
    result = logged_result(built, simulator.get_context(), scenario, time.perf_counter() - start)
    result.run_wall_time = time.perf_counter() - run_start  # s: the playback run alone (benchmarks)
    if truth_path is not None:
        from diagrams.logs.truth import read_truth

        result.signals.update(read_truth(truth_path, result.t))
    health = {name: g.health for name, g in grids.items()}
    return result, health
