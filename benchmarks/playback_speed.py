"""Speed of estimation from a recorded log (issue 33): the paper_fig3_fig4 observer stack run on
its own recorded CSV log, against real time. No plant is integrated: the playback source, the
MEKF, the velocity filter, the four observers' and estimates' samples.

    .venv/bin/python benchmarks/playback_speed.py [--repeats 5]

Prints the wall time of the whole ``estimate_from_log`` (reading, policies, building, running)
and of the run alone, each as a real-time factor (medians of the repeats: the machine is
shared); then the run alone with the stack cut down (no estimates; the playback and the filters
only), which says where the time goes; then the floor of the observers and estimates: their
per-sample numerics (``M``, ``dM/dq``, the centroidal terms, both momenta, the contact maps,
the four pseudo-inverses) called directly on the log's joint angles, with no Drake and no
filters. No run of the stack can be faster than that floor plus the filters' numerics. Last, the
other floor: the same run with the observers' and estimates' callbacks reading their inputs and
writing zeros (no numerics at all), i.e. what the blocks' Drake callbacks, events and the
integrator of the observers' state cost by themselves."""

import argparse
import contextlib
import dataclasses
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

import observers.kernels as kernels
from diagrams.config.loading import load_scenario
from diagrams.config.resolve import robot_description
from diagrams.logs.channels import expected_channels
from diagrams.logs.estimate import estimate_from_log, grid_log, read_log
from diagrams.logs.recording import record_run, write_log
from diagrams.systems.robot import shared_orbital_plant
from observers import FreeFloatingDynamics
from observers.dynamics import contact_map
from observers.momentum.base_joints_observer import base_joints_momentum
from observers.momentum.centroid_joints_observer import centroid_joints_momentum
from observers.momentum.momentum_observer import MomentumObserver
from observers.momentum.wrench_estimator import ROUND_OFF, WrenchEstimator, pseudo_inverse_numpy

ROOT = Path(__file__).resolve().parents[1]


def numeric_floor(s, path) -> float:
    """Seconds of the observers' and estimates' per-sample numerics over the log at ``path``,
    called directly: each sample a new configuration, as the log's noisy joint angles are."""
    plant, _, robot = shared_orbital_plant(robot_description(s))
    dynamics = FreeFloatingDynamics(plant, robot)
    channels = expected_channels(s, robot)
    grids = grid_log(s, read_log(path, s, channels), channels)
    q_all, qdot_all, tau_all = (grids[n].values for n in ("joint_positions", "joint_velocities", "joint_torques"))
    zero = np.zeros(3)
    estimates = [(plant.GetBodyByName(e.body), np.asarray(e.point, float), e.residuals,
                  {o.name: o.kind for o in s.observers}[e.observer]) for e in s.estimates]
    workspace = dynamics.new_workspace()
    start = time.perf_counter()
    for q, qdot, tau in zip(q_all, qdot_all, tau_all):
        M, dM = dynamics.mass_matrix_and_derivatives(q, workspace)
        nu = np.concatenate([zero, zero, qdot])
        base_joints_momentum(M, dM, nu, np.concatenate([zero, zero, tau]), lambda: dynamics.bias(q, nu, workspace))
        centroid_joints_momentum(dynamics.centroidal(q, True, workspace), zero, zero, qdot, zero, zero, tau)
        for body, point, residuals, coordinates in estimates:
            A = contact_map(dynamics, q, body, point, coordinates, workspace)
            row = 0 if residuals == "all" else 3
            if kernels.compiled():
                kernels.pseudo_inverse(A, row, 6, ROUND_OFF)
            else:
                pseudo_inverse_numpy(A[row:, :6], ROUND_OFF)
    return time.perf_counter() - start


@contextlib.contextmanager
def callbacks_without_numerics():
    """The observers' sample and the estimates' outputs reduced to reading their inputs and writing
    zeros (a benchmark's floor only: the numbers are meaningless)."""
    saved = MomentumObserver._calc_sample, WrenchEstimator._calc_estimate

    def sample(self, context, value):
        for evaluate in self._input_evals:
            evaluate(context)
        zeros = np.zeros(6 + self.n)
        value.set_value((zeros, zeros, self._all_healthy, zeros, zeros, True))

    def estimate(self, context, output):
        self._matrix_q.value(context), self._residuals(context), self._base_attitude(context)
        output.get_mutable_value()[:] = 0.0

    MomentumObserver._calc_sample, WrenchEstimator._calc_estimate = sample, estimate
    try:
        yield
    finally:
        MomentumObserver._calc_sample, WrenchEstimator._calc_estimate = saved


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--scenario", default=str(ROOT / "diagrams" / "scenarios" / "paper_fig3_fig4.yaml"))
    args = parser.parse_args()
    s = load_scenario(args.scenario)
    median = statistics.median
    with tempfile.TemporaryDirectory() as d:
        result, log, channels, robot = record_run(s)
        path = Path(d) / "run.csv"
        write_log(path, log, channels, s, robot)
        print(f"{Path(args.scenario).name}: {s.duration:g} s; simulated and recorded in {result.wall_time:.2f} s "
              f"({s.duration / result.wall_time:.1f}x real time)")
        estimate_from_log(s, path)  # warm-up: the kernels' first calls, the robot's model
        totals, runs = [], []
        for _ in range(args.repeats):
            start = time.perf_counter()
            estimated, _ = estimate_from_log(s, path)
            totals.append(time.perf_counter() - start)
            runs.append(estimated.run_wall_time)
        total, run = median(totals), median(runs)
        print(f"estimate_from_log: {total:.3f} s wall ({s.duration / total:.1f}x real time); "
              f"the playback run alone {run:.3f} s ({s.duration / run:.1f}x real time); median of {args.repeats}")
        for name, cut in (("without the estimates", dataclasses.replace(s, estimates=[])),
                          ("the playback and the filters only",
                           dataclasses.replace(s, estimates=[], observers=[], detector=None, isolator=None))):
            run = median([estimate_from_log(cut, path)[0].run_wall_time for _ in range(args.repeats)])
            print(f"  {name}: the run {run:.3f} s ({s.duration / run:.1f}x real time)")
        numeric_floor(s, path)  # warm-up
        floor = median([numeric_floor(s, path) for _ in range(args.repeats)])
        print(f"  the observers' and estimates' numerics alone, no Drake: {floor:.3f} s "
              f"({s.duration / floor:.1f}x real time)")
        with callbacks_without_numerics():
            run = median([estimate_from_log(s, path)[0].run_wall_time for _ in range(args.repeats)])
        print(f"  the whole stack's run with no numerics in its blocks (their callbacks, events and "
              f"integrator only): {run:.3f} s ({s.duration / run:.1f}x real time)")


if __name__ == "__main__":
    main()
