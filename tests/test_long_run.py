"""Ten minutes without contact: no false alarm, no drift, flat memory."""

from pathlib import Path

import numpy as np

from diagrams.build import build_diagram, make_simulator
from diagrams.scenario import load_scenario

SCENARIO = Path(__file__).resolve().parents[1] / "diagrams" / "scenarios" / "long_run_10min.yaml"


def rss_bytes() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS")


def test_ten_minutes_without_contact():
    s = load_scenario(SCENARIO)
    built = build_diagram(s)
    simulator = make_simulator(built)
    simulator.Initialize()
    memory = {}
    for minute in range(1, 11):
        simulator.AdvanceTo(60.0 * minute)
        memory[minute] = rss_bytes()
    context = simulator.get_context()
    logs = {name: logger.FindLog(context) for name, logger in built.loggers.items()}
    t = logs["detector_contact"].sample_times()
    assert t[-1] == s.duration

    # No false detection once calibrated.
    assert logs["detector_contact"].data().max() == 0

    # No drift: the last minute's mean within the first minute's noise, per decoupled channel.
    r = logs["centroid_joints_residuals"].data().T[:, 3:]
    first, last = r[(t >= 10) & (t < 70)], r[t >= 540]
    assert np.all(np.abs(last.mean(axis=0) - first.mean(axis=0)) <= first.std(axis=0)), (
        last.mean(axis=0), first.mean(axis=0), first.std(axis=0))

    # Memory: from minute 2 to 10 the process grows by no more than the logs that were asked for.
    columns = sum(log.data().shape[0] for log in logs.values())
    log_growth = columns * 8 * (8 * 60 / s.log_period)
    growth = memory[10] - memory[2]
    assert growth < log_growth + 20e6, (growth / 1e6, log_growth / 1e6)
