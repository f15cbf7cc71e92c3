"""Speed of the simulation, of the observers per sensor sample, and of isolation, on one core.

    python benchmarks/run.py [--repeats 5] [--out benchmarks/results/timing.json]

Measures (each the median of ``--repeats`` runs, with the min-max spread;
times are the process's CPU time, which is what one core delivers even when
the machine is shared):

1. real-time factor (simulated s per wall s) of the Sect. 6.3 comparison
   diagram with the paper's sensors (``paper_fig3_fig4.yaml``: plant, both
   observers, four estimates, all sensors, both filters, controllers), and
   of the same plant with its controllers only (fed by noiseless 200 Hz
   sample holds: no observers, estimators, noisy sensors or filters), and
   of the impact scenario (``impact_tumbling_target.yaml``: Drake's contact
   solver makes the contact), in the same process;
2. per-sample cost of both observers with their four estimates: a harness
   diagram of just those blocks, fed a new sample every step (the inputs
   fixed on its ports), through what a simulation asks of them per sample:
   the sample-instant discrete update, three derivative evaluations (the
   integrator's stages) and every output. The cost of fixing the inputs
   alone is measured and subtracted. Against Drake's own
   ``CalcMassMatrix`` + ``CalcBiasTerm`` in the same process;
3. the same per-sample cost for generated chain arms of 3, 7, 14 and 28
   joints, with the fitted growth exponent (least squares on log-log);
4. one isolation update on the 7-joint robot (one contact per body, settled-window noise), per method;
   and with several contacts: a second with one known, a third with two known, two at once;
   and on an arm of 50k-triangle mesh links, full and simplified (``benchmarks/mesh_isolation.py``);
5. the framework floor of the design: the same two measurements with
   every one of our blocks replaced by a block that computes nothing
   (``NullBlock``: a periodic update copying its input, a state output, and
   for the observers a continuous state with a zero derivative, the only
   ones overriding ``DoCalcTimeDerivatives``), so the
   same number of Python ``LeafSystem``s, with the same sample rate,
   continuous states and loggers, around the same plant. No arithmetic of
   ours can make a diagram faster than its floor. Also the plant alone
   (held actuation, no Python block), hence what one Python block costs
   per sample, and the Drake dynamics queries the observers make per
   sample, timed alone;
6. Drake's calls into our Python per sample of the comparison diagram, per
   block class (exact counts, ``benchmarks/callbacks.py --census``);
7. start-up: a fresh process to its first 50 ms of the comparison scenario,
   with numba's kernel cache warm (as ``make`` leaves it), cold, and with
   the numpy kernels.

Writes the JSON file and prints a table. ``benchmarks/RESULTS.md`` holds the
before/after table of the performance work (these measurements, run on
both commits).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import subprocess
import time
from pathlib import Path

import numpy as np
from pydrake.systems.framework import LeafSystem

try:  # the base of our blocks, so that the null blocks cost the framework what ours do
    from observers.leaf_system import WitnessFreeLeafSystem as BlockBase
except ImportError:  # a checkout before it (measured as "before"): its blocks were plain LeafSystems
    BlockBase = LeafSystem

ROOT = Path(__file__).resolve().parents[1]

import mesh_isolation  # noqa: E402  (beside this file: python benchmarks/run.py puts its folder on the path)


def spread(values) -> dict:
    return {"median": float(np.median(values)), "min": float(min(values)), "max": float(max(values))}


def real_time_factors(repeats: int) -> tuple[dict, float]:
    """The real-time factors, and what one Python block computing nothing costs per sample (us)."""
    from diagrams.build import build_diagram, make_simulator
    from diagrams.config.loading import load_scenario
    from diagrams.systems.sensors import SENSOR_PRESETS

    full = load_scenario(ROOT / "diagrams" / "scenarios" / "paper_fig3_fig4.yaml")
    variants = {
        "comparison diagram (paper_fig3_fig4)": full,
        "plant and controllers only": dataclasses.replace(
            full, observers=[], estimates=[], sensors="ideal", sensor_parameters=SENSOR_PRESETS["ideal"](),
            base_velocity="truth", attitude="truth"),
        # Drake's contact solver at work: a box hits link 4 (point contact, continuous plant)
        "impact_tumbling_target (solver contacts)": load_scenario(
            ROOT / "diagrams" / "scenarios" / "impact_tumbling_target.yaml"),
    }
    out = {}
    for name, scenario in variants.items():
        factors = []
        for _ in range(repeats):
            simulator = make_simulator(build_diagram(scenario))
            start = time.process_time()
            simulator.Initialize()
            simulator.AdvanceTo(scenario.duration)
            factors.append(scenario.duration / (time.process_time() - start))
        out[name] = spread(factors)
    structure = comparison_diagram_structure(full)
    blocks = structure["python_blocks"]
    floor = out[f"framework floor: plant, {blocks} null blocks, {structure['loggers']} loggers"] = \
        null_diagram_real_time_factor(full, structure, repeats)
    structure["callbacks"] = callbacks_per_sample()["total"]
    out[f"callback floor: the same, with the diagram's {structure['callbacks']:.0f} Python callbacks per "
        f"sample"] = null_diagram_real_time_factor(full, structure, repeats)
    del structure["callbacks"]
    plant = out["plant alone (C++ only: held actuation, same integrator)"] = null_diagram_real_time_factor(
        full, {"python_blocks": 0, "continuous_blocks": 0, "loggers": 0}, repeats)
    # What one null block adds per sample: the floor's CPU time over the plant's, per block.
    block_us = (1.0 / floor["median"] - 1.0 / plant["median"]) / blocks / full.sample_rate * 1e6
    return out, block_us


class NullBlock(BlockBase):
    """A block that computes nothing, with the event structure of one of ours.

    One input port per entry of ``input_sizes``; a periodic update copies
    the inputs into the state, which is the output ``y``; ``flags`` more
    outputs of one entry, calculated from the state (as our ``valid``
    ports); with ``continuous_size`` also a continuous state of that size
    with a zero derivative (as an observer's momentum estimate).
    """

    def __init__(self, input_sizes, period: float, continuous_size: int = 0, flags: int = 0):
        super().__init__()
        self.inputs = [self.DeclareVectorInputPort(f"u{k}", size) for k, size in enumerate(input_sizes)]
        held = self.DeclareDiscreteState(sum(input_sizes))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._sample)
        self.DeclareStateOutputPort("y", held)
        self.flag_outputs = [self.DeclareVectorOutputPort(
            f"flag{k}", 1, lambda context, out: out.SetAtIndex(0, context.get_discrete_state_vector()[0]),
            prerequisites_of_calc={self.xd_ticket()}) for k in range(flags)]
        if continuous_size:
            self.DeclareContinuousState(continuous_size)
        self._zero = np.zeros(continuous_size)

    def _sample(self, context, discrete_state):
        discrete_state.get_mutable_vector().SetFromVector(
            np.concatenate([port.Eval(context) for port in self.inputs]))

    @staticmethod
    def make(input_sizes, period: float, continuous_size: int = 0, flags: int = 0) -> "NullBlock":
        """A ``NullBlock``, or a ``ContinuousNullBlock`` when it has a continuous state.

        Only a block with continuous state overrides ``DoCalcTimeDerivatives``:
        pydrake calls a Python override at every integrator stage even when
        the block has no continuous state, which our blocks without one do not pay.
        """
        kind = ContinuousNullBlock if continuous_size else NullBlock
        return kind(input_sizes, period, continuous_size, flags)


class ContinuousNullBlock(NullBlock):
    """A ``NullBlock`` with a continuous state of zero derivative (as an observer's momentum estimate)."""

    def DoCalcTimeDerivatives(self, context, derivatives):
        derivatives.get_mutable_vector().SetFromVector(self._zero)


def comparison_diagram_structure(scenario) -> dict:
    """How many of our (Python) blocks, continuous-state blocks and loggers the scenario's diagram has."""
    from pydrake.systems.framework import Diagram

    from diagrams.build import build_diagram

    def leaves(diagram):
        for system in diagram.GetSystems():
            yield from leaves(system) if isinstance(system, Diagram) else [system]

    systems = list(leaves(build_diagram(scenario).diagram))
    ours = [s for s in systems if type(s).__module__.split(".")[0] in ("observers", "diagrams")]
    return {"python_blocks": len(ours),
            "continuous_blocks": sum(s.num_continuous_states() > 0 for s in ours),
            "loggers": sum(type(s).__name__ == "VectorLogSink" for s in systems)}


def null_diagram_real_time_factor(scenario, structure: dict, repeats: int) -> dict:
    """RTF of the plant with ``structure``'s count of ``NullBlock``s and loggers, same integrator.

    With ``structure["callbacks"]`` (Drake's calls into our Python per sample, the census of the
    real diagram) the null blocks have as many: flag outputs read every sample by a logger make up
    what one update per block and the continuous blocks' derivatives do not.
    """
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, Multiplexer, ZeroOrderHold

    from diagrams.config.resolve import robot_description
    from diagrams.systems.robot import add_orbital_plant

    period = 1.0 / scenario.sample_rate
    builder = DiagramBuilder()
    plant, _, _ = add_orbital_plant(builder, robot_description(scenario), collision_geometry=False)  # as built
    command = builder.AddSystem(ZeroOrderHold(period, plant.num_actuated_dofs()))
    builder.Connect(builder.AddSystem(ConstantVectorSource(np.zeros(plant.num_actuated_dofs()))).get_output_port(),
                    command.get_input_port())
    builder.Connect(command.get_output_port(), plant.get_actuation_input_port())
    state = plant.get_state_output_port()
    count, continuous = structure["python_blocks"], structure["continuous_blocks"]
    # Callbacks per sample of the null blocks: one update each, ~3.3 derivative stages per continuous
    # block; the rest of the diagram's count (its census) as flag outputs that a logger reads.
    stages = 3.3
    flags = max(0, round(structure.get("callbacks", 0) - count - stages * continuous))
    blocks = [builder.AddSystem(NullBlock.make([state.size()], period, state.size() if k < continuous else 0,
                                               flags // count + (k < flags % count)))
              for k in range(count)]
    for block in blocks:
        builder.Connect(state, block.inputs[0])
    if structure["loggers"] and not blocks:
        raise ValueError("loggers need at least one null block to log")
    flag_ports = [port for block in blocks for port in block.flag_outputs]
    if flag_ports:  # one stack of all flags into a logger, as the diagram's stacked logger reads its signals
        stack = builder.AddSystem(Multiplexer([1] * len(flag_ports)))
        for k, port in enumerate(flag_ports):
            builder.Connect(port, stack.get_input_port(k))
        LogVectorOutput(stack.get_output_port(), builder, scenario.log_period)
    for k in range(structure["loggers"] - bool(flag_ports)):
        LogVectorOutput(blocks[k % len(blocks)].get_output_port(0), builder, scenario.log_period)
    diagram = builder.Build()
    factors = []
    for _ in range(repeats):
        simulator = Simulator(diagram)
        ApplySimulatorConfig(scenario.simulator, simulator)
        context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
        plant.SetVelocities(context, np.r_[np.zeros(6), np.full(plant.num_velocities() - 6, 0.05)])
        start = time.process_time()
        simulator.Initialize()
        simulator.AdvanceTo(scenario.duration)
        factors.append(scenario.duration / (time.process_time() - start))
    return spread(factors)


def chain_plant(n: int):
    """A generated free-floating chain of ``n`` joints (axes z, y, x, ... with lateral offsets)."""
    from diagrams.systems.robot import orbital_plant_from_urdf
    from models.chain import BaseSpec, LinkSpec, chain_urdf

    links = [LinkSpec(0.3, 4.0 - 3.0 * k / n, (0.03, 0.03, 0.01), "zyx"[k % 3], 0.04) for k in range(n)]
    offsets = [(0.02 * ((k % 2) * 2 - 1), 0.01, 0.0) for k in range(n - 1)]
    urdf = chain_urdf(f"chain{n}", BaseSpec(300.0, (200.0, 150.0, 180.0), (1.0, 1.0, 1.0)), links,
                      (0.0, 0.0, 0.5), offsets)
    return orbital_plant_from_urdf(urdf, f"chain{n}")


class ObserverHarness:
    """Both observers and their four estimates (all/decoupled at the tip), inputs on ports, outputs as
    the diagram logs them."""

    INPUTS = ("joint_positions", "joint_velocities", "base_angular_velocity", "base_linear_velocity",
              "joint_torques", "base_force", "base_moment")

    def __init__(self, plant, robot, period: float = 0.005):
        from pydrake.systems.framework import DiagramBuilder

        from observers import BaseJointsObserver, CentroidJointsObserver, FreeFloatingDynamics, WrenchEstimator
        from observers.dynamics import connect_workspaces

        builder = DiagramBuilder()
        dynamics = FreeFloatingDynamics(plant, robot)
        observers = [builder.AddSystem(kind(plant, robot, sample_period=period, dynamics=dynamics))
                     for kind in (BaseJointsObserver, CentroidJointsObserver)]
        tip = robot.links[-1]
        estimators = [builder.AddSystem(WrenchEstimator(
            plant, tip, np.zeros(3), coordinates=coordinates, residuals=residuals, dynamics=dynamics,
            sample_period=period))
            for coordinates in ("base_joints", "centroid_joints") for residuals in ("all", "decoupled")]
        self.ports = {}
        for name in self.INPUTS:
            index = builder.ExportInput(observers[0].GetInputPort(name), name)
            builder.ConnectInput(index, observers[1].GetInputPort(name))
            self.ports[name] = index
        for estimator in estimators:
            builder.ConnectInput(self.ports["joint_positions"], estimator.GetInputPort("joint_positions"))
        self.ports["base_attitude"] = builder.ExportInput(estimators[0].GetInputPort("base_attitude"),
                                                          "base_attitude")
        for k, estimator in enumerate(estimators):
            if k:
                builder.ConnectInput(self.ports["base_attitude"], estimator.GetInputPort("base_attitude"))
            builder.Connect(observers[k // 2].GetOutputPort("residuals"), estimator.GetInputPort("residuals"))
        connect_workspaces(builder, observers + estimators)  # as build_diagram: one workspace for the stack
        outputs = [(system, "residuals") for system in observers]
        # What the diagram logs of an estimate: its stacked `estimate` port (wrenches, valid and
        # condition number in one call), or, in a checkout before that port, its wrench and valid.
        logged = ("estimate",) if estimators[0].HasOutputPort("estimate") else ("wrench_in_world", "valid")
        outputs += [(system, name) for system in estimators for name in logged]
        indices = [builder.ExportOutput(system.GetOutputPort(name), f"{system.get_name()}_{k}_{name}")
                   for k, (system, name) in enumerate(outputs)]
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.outputs = [self.diagram.get_output_port(i) for i in indices]
        self.n = len(robot.joints)
        self.period = period
        self._fixed = None

    def samples(self, count: int, seed: int = 0) -> list[dict]:
        rng = np.random.default_rng(seed)
        n = self.n
        q0 = rng.uniform(-1, 1, n)
        out = []
        for k in range(count):
            t = k * self.period
            out.append({
                "joint_positions": q0 + 0.3 * np.sin(0.5 * t + np.arange(n)),
                "joint_velocities": 0.15 * np.cos(0.5 * t + np.arange(n)) + rng.normal(0, 1e-3, n),
                "base_angular_velocity": rng.normal(0, 1e-3, 3),
                "base_linear_velocity": rng.normal(0, 1e-3, 3),
                "joint_torques": rng.normal(0, 1.0, n),
                "base_force": np.zeros(3), "base_moment": rng.normal(0, 0.1, 3),
                "base_attitude": np.array([1.0, 0.0, 0.0, 0.0]),
            })
        return out

    def _fix(self, sample: dict) -> None:
        # Writing into fixed values (rather than fixing new ones) invalidates what depends
        # on them, as a sample hold's update does, without allocating.
        if not self._fixed:
            self._fixed = {name: self.diagram.get_input_port(index).FixValue(self.context, sample[name])
                           for name, index in self.ports.items()}
        for name, fixed in self._fixed.items():
            fixed.GetMutableData().get_mutable_value().SetFromVector(sample[name])

    def run(self, samples: list[dict]) -> tuple[float, float]:
        """(us per sample including fixing the inputs, us per sample for fixing them alone)."""
        diagram, context = self.diagram, self.context
        self._fix(samples[0])
        from diagrams.build import latch_sample_holds

        latch_sample_holds(diagram, context)  # sampled observers refuse to start unlatched
        diagram.ExecuteInitializationEvents(context)
        discrete = diagram.AllocateDiscreteVariables()
        derivatives = diagram.AllocateTimeDerivatives()
        start = time.process_time()
        for k, sample in enumerate(samples):
            # The update at t_k sees the sample that ends; then the new sample arrives.
            diagram.CalcForcedDiscreteVariableUpdate(context, discrete)
            context.SetDiscreteState(discrete)
            context.SetTime(k * self.period)
            self._fix(sample)
            for _ in range(3):
                diagram.CalcTimeDerivatives(context, derivatives)
            for port in self.outputs:
                port.Eval(context)
        total = time.process_time() - start
        start = time.process_time()
        for sample in samples:
            self._fix(sample)
        fixing = time.process_time() - start
        return total / len(samples) * 1e6, fixing / len(samples) * 1e6


class NullHarness(ObserverHarness):
    """``ObserverHarness`` with its six blocks replaced by ``NullBlock``s with the same inputs.

    The two observers keep a continuous state of ``6 + n``; each estimator
    reads the joint angles, the attitude and its observer's output, and has
    two outputs (as ``wrench_in_world`` and ``valid``). Run
    through the same per-sample calls, it measures what the framework costs
    before any computation of ours.
    """

    def __init__(self, n: int, period: float = 0.005):
        from pydrake.systems.framework import DiagramBuilder

        sizes = {"joint_positions": n, "joint_velocities": n, "base_angular_velocity": 3,
                 "base_linear_velocity": 3, "joint_torques": n, "base_force": 3, "base_moment": 3,
                 "base_attitude": 4}
        builder = DiagramBuilder()
        observers = [builder.AddSystem(NullBlock.make([sizes[name] for name in self.INPUTS], period, 6 + n))
                     for _ in range(2)]
        size = observers[0].get_output_port().size()
        estimators = [builder.AddSystem(NullBlock.make([n, 4, size], period, flags=1)) for _ in range(4)]
        self.ports = {name: builder.ExportInput(observers[0].inputs[k], name) for k, name in enumerate(self.INPUTS)}
        self.ports["base_attitude"] = builder.ExportInput(estimators[0].inputs[1], "base_attitude")
        for k, name in enumerate(self.INPUTS):
            builder.ConnectInput(self.ports[name], observers[1].inputs[k])
        for k, estimator in enumerate(estimators):
            builder.ConnectInput(self.ports["joint_positions"], estimator.inputs[0])
            if k:
                builder.ConnectInput(self.ports["base_attitude"], estimator.inputs[1])
            builder.Connect(observers[k // 2].get_output_port(), estimator.inputs[2])
        # The same outputs as ObserverHarness evaluates: residuals; wrench_in_world and valid.
        outputs = [block.get_output_port(0) for block in observers]
        outputs += [port for block in estimators for port in (block.get_output_port(0), block.flag_outputs[0])]
        indices = [builder.ExportOutput(port, f"y{k}") for k, port in enumerate(outputs)]
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.outputs = [self.diagram.get_output_port(i) for i in indices]
        self.n, self.period, self._fixed = n, period, None


def drake_queries_us(plant, robot, samples: list[dict], repeats: int) -> dict:
    """Per sample, the dynamics queries our blocks make for one new configuration, timed alone.

    With the compiled kernels (``observers.kernels``): none of Drake's; the
    kernels' forward kinematics, axes, inertias and ``M`` of
    ``FreeFloatingDynamics`` (``mass_matrix``, which computes them). Before
    them (a checkout without ``observers.kernels``, or
    ``ORBITAL_CONTACT_KERNELS=numpy``): Drake's ``CalcMassMatrix``, the bias
    (``SetVelocities``, ``CalcBiasTerm``), a Jacobian per leaf, a
    ``CalcSpatialInertia`` per joint and one point Jacobian, each after its ``SetPositions``.
    """
    from observers import FreeFloatingDynamics

    try:
        from observers.kernels import compiled
    except ImportError:
        compiled = lambda: False  # noqa: E731
    dynamics = FreeFloatingDynamics(plant, robot)
    workspace = dynamics.new_workspace()
    tree = dynamics._tree
    tip, point = robot.links[-1], np.zeros(3)
    kernels = compiled()
    times = []
    for _ in range(repeats):
        start = time.process_time()
        for sample in samples:
            q = sample["joint_positions"]
            if kernels:
                dynamics.mass_matrix(q, workspace)
                continue
            nu = np.r_[sample["base_linear_velocity"], sample["base_angular_velocity"], sample["joint_velocities"]]
            plant.CalcMassMatrix(dynamics.set_q(q, workspace))
            plant.CalcBiasTerm(dynamics.set_q_nu(q, nu, workspace))
            tree.axes_and_composite_inertias(plant, dynamics.set_q(q, workspace))
            dynamics.point_jacobian(q, tip, point, workspace)
        times.append((time.process_time() - start) / len(samples) * 1e6)
    return spread(times)


def per_sample_costs(repeats: int, joints=(3, 7, 14, 28), count: int = 400) -> dict:
    out = {}
    for n in joints:
        plant, robot = chain_plant(n)
        harness = ObserverHarness(plant, robot)
        samples = harness.samples(count)
        net, fixing = [], []
        for _ in range(repeats):
            total, fix = harness.run(samples)
            net.append(total - fix)
            fixing.append(fix)
        context = plant.CreateDefaultContext()
        drake = []
        for _ in range(repeats):
            start = time.process_time()
            for _ in range(count):
                plant.CalcMassMatrix(context)
                plant.CalcBiasTerm(context)
            drake.append((time.process_time() - start) / count * 1e6)
        out[n] = {"observers_and_estimates_us": spread(net), "fixing_inputs_us": spread(fixing),
                  "drake_mass_matrix_and_bias_us": spread(drake),
                  "ratio": float(np.median(net) / np.median(drake))}
    ns = np.array(sorted(out))
    costs = np.array([out[n]["observers_and_estimates_us"]["median"] for n in ns])
    exponent = float(np.polyfit(np.log(ns), np.log(costs), 1)[0])
    return {"by_joints": {str(n): v for n, v in out.items()}, "growth_exponent": exponent}


def paper_robot_per_sample(repeats: int, count: int = 400) -> dict:
    """Per-sample cost on the paper robot, and the framework floor (``NullHarness``) of the same calls."""
    from diagrams.systems.robot import make_orbital_plant

    plant, robot = make_orbital_plant("paper_robot")
    harnesses = {"observers_and_estimates": ObserverHarness(plant, robot),
                 "framework_floor": NullHarness(len(robot.joints))}
    samples = harnesses["observers_and_estimates"].samples(count)  # the same inputs for all three
    out = {}
    for name, harness in harnesses.items():
        net = []
        for _ in range(repeats):
            total, fix = harness.run(samples)
            net.append(total - fix)
        out[name] = spread(net)
    out["drake_queries"] = drake_queries_us(plant, robot, samples, repeats)
    return out


def isolation_costs(repeats: int) -> dict:
    """One isolation update on the paper robot, per method: microseconds per call.

    Eight contacts, one on each body (the base and links 1-7), drawn by the
    isolation study's sampler at the Fig. 5 ``q0``, with residual noise of
    the settled-window mean (0.011 N m per row, about what the study's
    windows average to) and that noise covariance.
    """
    from diagrams.campaigns.surface_contacts import study_locator, surface_contact
    from observers.dynamics import contact_map

    locator = study_locator("paper_robot")
    q = np.radians([0, 40, 0, 110, 0, 45, 0])
    rng = np.random.default_rng(0)
    sigma = 0.011
    covariance = sigma ** 2 * np.eye(locator.m)
    cases = []
    for i, name in enumerate(locator.body_names):
        point, direction = surface_contact(rng, locator, name, q)
        R = locator.dynamics.body_pose_in_base(q, locator.bodies[i]).rotation().matrix()
        residuals = contact_map(locator.dynamics, q, locator.bodies[i], point, "centroid_joints") @ np.r_[
            12.0 * R @ direction, 0.0, 0.0, 0.0]
        residuals[3:] += rng.normal(0, sigma, locator.m)
        cases.append(residuals)
    out = {}
    for method in ("surface_fit", "decoupled", "all_residuals"):
        times = []
        for _ in range(repeats):
            start = time.process_time()
            for residuals in cases:
                locator.isolate(residuals, q, covariance, method)
            times.append((time.process_time() - start) / len(cases) * 1e6)
        out[method] = spread(times)
    out.update(multi_contact_isolation_costs(repeats))
    return out


def multi_contact_isolation_costs(repeats: int) -> dict:
    """Isolation updates with several contacts, microseconds per call (median, min, max over the
    calls): a second contact with one known, on the decoupled rows and on all 13 rows (the
    isolator searches a second contact's point on all rows where the force rows' noise is
    calibrated), a third with two known (all 13 rows), and two at once (``isolate_pair``, all
    rows). Eight draws each on distinct random bodies at the Fig. 5 ``q0``, forces as in
    ``isolation_costs``, noise of a settled mean (0.011 N m per row; the force rows 0.05 N)."""
    from diagrams.campaigns.surface_contacts import study_locator, surface_contact
    from observers.contacts.isolation import KnownContact
    from observers.dynamics import contact_map

    locator = study_locator("paper_robot")
    q = np.radians([0, 40, 0, 110, 0, 45, 0])
    rng = np.random.default_rng(1)
    sigmas = np.r_[np.full(3, 0.05), np.full(locator.m, 0.011)]

    def draw(count):
        bodies = rng.choice(len(locator.bodies), count, replace=False)
        contacts, residuals = [], np.zeros(6 + locator.dynamics.n)
        for i in bodies:
            point, direction = surface_contact(rng, locator, locator.body_names[i], q)
            R = locator.dynamics.body_pose_in_base(q, locator.bodies[i]).rotation().matrix()
            residuals += contact_map(locator.dynamics, q, locator.bodies[i], point, "centroid_joints") @ np.r_[
                12.0 * R @ direction, 0.0, 0.0, 0.0]
            contacts.append(KnownContact(int(i), point))
        return contacts, residuals + rng.normal(0, sigmas)

    second, third, at_once = [draw(2) for _ in range(8)], [draw(3) for _ in range(8)], [draw(2) for _ in range(8)]
    calls = {
        "second_contact_one_known": lambda c, r: locator.isolate(r, q, np.diag(sigmas[3:] ** 2), known=c[:1]),
        "second_contact_one_known_all_rows": lambda c, r: locator.isolate(r, q, np.diag(sigmas ** 2), known=c[:1],
                                                                          rows="all"),
        "third_contact_two_known": lambda c, r: locator.isolate(r, q, np.diag(sigmas ** 2), known=c[:2], rows="all"),
        "two_at_once": lambda c, r: locator.isolate_pair(r, q, np.diag(sigmas ** 2)),
    }
    out = {}
    for (name, call), cases in zip(calls.items(), (second, second, third, at_once)):
        times = []  # per call: an ambiguous answer searches more bodies than an isolated one
        for _ in range(repeats if name != "two_at_once" else 1):
            for contacts, residuals in cases:
                start = time.process_time()
                call(contacts, residuals)
                times.append((time.process_time() - start) * 1e6)
        out[name] = spread(times)
    return out


def callbacks_per_sample(duration: float = 2.0) -> dict:
    """Drake's calls into our Python per 5 ms sample of the comparison diagram, in all and per block class.

    Exact counts (``benchmarks/callbacks.py --census``: cProfile's call counts of
    our functions called from pydrake's simulator loop or ``Eval``).
    """
    from callbacks import census

    blocks, total = census(ROOT / "diagrams" / "scenarios" / "paper_fig3_fig4.yaml", duration)
    return {"total": total, "by_block": {block: sum(functions.values()) for block, functions in blocks.items()}}


START_UP = """
import time
start = time.perf_counter()
from diagrams.build import build_diagram, make_simulator
from diagrams.config.loading import load_scenario
simulator = make_simulator(build_diagram(load_scenario({scenario!r})))
simulator.Initialize()
simulator.AdvanceTo(0.05)
print(time.perf_counter() - start)
"""


def start_up_s(repeats: int) -> dict:
    """Wall time (s) of a fresh process to its first 50 ms of the comparison scenario, imports included.

    ``warm``: numba's cache of the kernels filled (what ``make`` leaves);
    ``cold``: an empty numba cache (a first run that compiles the kernels);
    ``numpy``: ``ORBITAL_CONTACT_KERNELS=numpy``. A commit without
    ``observers.kernels`` gives the same number for all three.
    """
    import os
    import sys
    import tempfile

    script = START_UP.format(scenario=str(ROOT / "diagrams" / "scenarios" / "paper_fig3_fig4.yaml"))
    out = {}
    for name in ("warm", "cold", "numpy"):
        times = []
        for _ in range(repeats):
            with tempfile.TemporaryDirectory() as empty:
                env = dict(os.environ)
                if name == "cold":
                    env["NUMBA_CACHE_DIR"] = empty
                if name == "numpy":
                    env["ORBITAL_CONTACT_KERNELS"] = "numpy"
                # cwd away from any checkout: "python -c" puts the cwd first on sys.path
                done = subprocess.run([sys.executable, "-c", script], env=env, cwd=empty, capture_output=True,
                                      text=True, check=True)
            times.append(float(done.stdout.strip().splitlines()[-1]))
        out[name] = spread(times)
    return out


def commit() -> str:
    """The commit of the imported checkout (another one's, first on ``PYTHONPATH``, for a before run)."""
    import diagrams

    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=Path(diagrams.__file__).resolve().parents[1],
                              capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "timing.json")
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    factors, python_block = real_time_factors(args.repeats)
    results = {
        "commit": commit(), "machine": platform.platform(), "python": platform.python_version(),
        "repeats": args.repeats,
        "real_time_factor": factors,
        "python_block_us": python_block,
        "per_sample_paper_robot_us": paper_robot_per_sample(args.repeats),
        "scaling": per_sample_costs(args.repeats),
        "isolation_us": isolation_costs(args.repeats),
        "mesh_isolation": mesh_isolation.measure(min(args.repeats, 3)),
        "callbacks_per_sample": callbacks_per_sample(),
        "start_up_s": start_up_s(min(args.repeats, 3)),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"commit {results['commit']}, {args.repeats} repeats (median [min, max])")
    for name, v in results["real_time_factor"].items():
        print(f"  real-time factor, {name:55s}: {v['median']:7.2f}x [{v['min']:.2f}, {v['max']:.2f}]")
    print(f"  one Python block computing nothing, per sample: {results['python_block_us']:.1f} us")
    v, floor, drake = (results["per_sample_paper_robot_us"][k]
                       for k in ("observers_and_estimates", "framework_floor", "drake_queries"))
    print(f"  per sample, both observers + 4 estimates, paper robot: {v['median']:7.1f} us "
          f"[{v['min']:.1f}, {v['max']:.1f}]")
    print(f"  per sample, the same six blocks computing nothing: {floor['median']:11.1f} us "
          f"[{floor['min']:.1f}, {floor['max']:.1f}]")
    print(f"  per sample, the dynamics queries they make (Drake's, or the kernels'), alone: {drake['median']:5.1f} us "
          f"[{drake['min']:.1f}, {drake['max']:.1f}]")
    for n, v in results["scaling"]["by_joints"].items():
        c, d = v["observers_and_estimates_us"], v["drake_mass_matrix_and_bias_us"]
        print(f"  per sample, chain of {n:>2s} joints: {c['median']:8.1f} us [{c['min']:.1f}, {c['max']:.1f}]"
              f"   Drake M + bias {d['median']:6.1f} us   ratio {v['ratio']:6.1f}")
    print(f"  growth exponent (3-28 joints): {results['scaling']['growth_exponent']:.2f}")
    for method, v in results["isolation_us"].items():
        print(f"  isolation, {method:13s}: {v['median']:8.1f} us [{v['min']:.1f}, {v['max']:.1f}]")
    mesh = results["mesh_isolation"]
    for name in ("full", "simplified"):
        v = mesh[name]["update_ms"]
        print(f"  isolation on {mesh['faces_per_link']}-face links, {name:10s} surface: {v['median']:7.1f} ms "
              f"[{v['min']:.1f}, {v['max']:.1f}]")
    print(f"  {mesh['simplification_note']}")
    calls = results["callbacks_per_sample"]
    print(f"  Drake's calls into our Python per sample: {calls['total']:.1f}, " + ", ".join(
        f"{block} {count:.1f}" for block, count in sorted(calls["by_block"].items(), key=lambda kv: -kv[1])))
    for name, v in results["start_up_s"].items():
        print(f"  start-up to the first 50 ms, {name:5s}: {v['median']:5.2f} s [{v['min']:.2f}, {v['max']:.2f}]")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
