"""The shape of the code: no import cycle among our modules, no private Drake API."""

import ast
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("observers", "diagrams", "models")


def _modules() -> dict:
    """``{module name: parsed file}`` of every module of our packages."""
    out = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = ast.parse(path.read_text(), filename=str(path))
    return out


def _imports(name: str, tree, known) -> set:
    """Our modules that ``name`` imports anywhere in its file (function-level imports too)."""
    found = set()
    for node in ast.walk(tree):
        targets = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            targets = [node.module] + [f"{node.module}.{alias.name}" for alias in node.names]
        for target in targets:
            if target in known and target != name:
                found.add(target)
    return found


def _cycles(graph: dict) -> list:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle_among_our_modules():
    modules = _modules()
    graph = {name: _imports(name, tree, modules) for name, tree in modules.items()}
    assert _cycles(graph) == []


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_private_drake_api():
    """No ``_name`` imported from pydrake, nor read from a name bound to a pydrake module."""
    uses = []
    for name, tree in _modules().items():
        drake_names = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.startswith("pydrake"):
                        drake_names.add(alias.asname or alias.name.split(".")[0])
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("pydrake"):
                for alias in node.names:
                    if alias.name.startswith("_"):
                        uses.append(f"{name}: from {node.module} import {alias.name}")
                    drake_names.add(alias.asname or alias.name)
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
                    and isinstance(node.value, ast.Name) and node.value.id in drake_names):
                uses.append(f"{name}:{node.lineno}: {node.value.id}.{node.attr}")
    assert uses == []


@pytest.mark.slow
def test_one_diagram_two_interleaved_contexts_give_the_outputs_of_two_diagrams():
    """Drake's contract: outputs are functions of the Context. Two simulators of one built
    diagram (Fig. 5: sensors, both filters, the observer, the detector and the isolator, whose
    window, noise model and answer must live in the Context; seeds 0 and 1), advanced in
    turns, log bit for bit what two separately built diagrams log with the same stops (the
    stops shape the steps), the isolator's answer included."""
    import dataclasses

    import numpy as np

    from diagrams.build import build_diagram, make_simulator
    from diagrams.config.loading import load_scenario

    base = load_scenario(ROOT / "diagrams" / "scenarios" / "paper_fig5.yaml")
    scenarios = [dataclasses.replace(base, random_seed=seed, duration=3.7) for seed in (0, 1)]
    stops = [min(0.5 + 0.4 * k, 3.7) for k in range(9)]
    shared = build_diagram(scenarios[0])
    simulators = []
    for scenario in scenarios:
        shared.scenario = scenario  # make_simulator seeds and sets the initial state from it
        simulators.append(make_simulator(shared))
    for simulator in simulators:
        simulator.Initialize()
    for t in stops:
        for simulator in simulators:
            simulator.AdvanceTo(t)
    for simulator, scenario in zip(simulators, scenarios):
        alone = build_diagram(scenario)
        alone_simulator = make_simulator(alone)
        alone_simulator.Initialize()
        for t in stops:
            alone_simulator.AdvanceTo(t)
        assert shared.loggers.keys() == alone.loggers.keys()
        for name, logger in shared.loggers.items():
            mine = logger.FindLog(simulator.get_context()).data()
            theirs = alone.loggers[name].FindLog(alone_simulator.get_context()).data()
            assert np.array_equal(mine, theirs, equal_nan=True), (scenario.random_seed, name)
        status = shared.loggers["isolator_status"].FindLog(simulator.get_context()).data()
        assert status[0, -1] == 1  # isolated by the end of the window: the answer was compared


@pytest.mark.slow
def test_one_diagram_two_threads_log_what_sequential_runs_log():
    """Two threads, each simulating its own Context of ONE built diagram (Fig. 5: sensors, both
    filters, the observer, its estimate, the detector and the isolator; seeds 0 and 1), log
    bit for bit what the same two Contexts log when simulated one after the other.

    Measured on pydrake 1.51: ``Simulator.AdvanceTo`` releases the GIL (a C++-only diagram
    runs while another Python thread runs), so the Python callbacks of the two threads
    really interleave; the interpreter switches threads only every ``sys.getswitchinterval()``
    (5 ms by default), so the test sets it to 1 us: switches then land inside every block's
    Calc. With one scratch plant context and memo shared by the blocks of both Contexts (the
    design before the workspaces moved into the Context) this test fails: one thread's
    dynamics queries read the configuration the other thread just set."""
    import dataclasses
    import sys
    import threading

    import numpy as np

    from diagrams.build import build_diagram, make_simulator
    from diagrams.config.loading import load_scenario

    base = load_scenario(ROOT / "diagrams" / "scenarios" / "paper_fig5.yaml")
    scenarios = [dataclasses.replace(base, random_seed=seed, duration=3.7) for seed in (0, 1)]
    stops = [min(0.5 + 0.4 * k, 3.7) for k in range(9)]
    shared = build_diagram(scenarios[0])

    def simulators():
        out = []
        for scenario in scenarios:
            shared.scenario = scenario  # make_simulator seeds and sets the initial state from it
            out.append(make_simulator(shared))
        return out

    def run(simulator, errors):
        try:
            simulator.Initialize()
            for t in stops:
                simulator.AdvanceTo(t)
        except BaseException as error:  # noqa: BLE001 -- reported by the main thread
            errors.append(error)

    def logs(simulator):
        return {name: logger.FindLog(simulator.get_context()).data().copy()
                for name, logger in shared.loggers.items()}

    sequential = simulators()
    for simulator in sequential:
        run(simulator, errors := [])
        assert not errors, errors
    expected = [logs(simulator) for simulator in sequential]

    threaded, errors = simulators(), []
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        threads = [threading.Thread(target=run, args=(simulator, errors)) for simulator in threaded]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    finally:
        sys.setswitchinterval(interval)
    assert not errors, errors
    for simulator, want, scenario in zip(threaded, expected, scenarios):
        got = logs(simulator)
        assert got.keys() == want.keys()
        for name in want:
            assert np.array_equal(got[name], want[name], equal_nan=True), (scenario.random_seed, name)
        assert want["isolator_status"][0, -1] == 1  # isolated by the end: the isolator's answer was compared


def test_the_observer_stack_shares_one_workspace_per_robot_model():
    """Fig. 5's observer, estimators and isolator read one ``DynamicsWorkspaceSource``, so the
    dynamics at a sample are computed once. (That sharing changes no number is
    ``test_regression``: its stored outputs predate the workspaces and match to 1e-12.)"""
    from diagrams.build import build_diagram
    from diagrams.config.loading import load_scenario
    from observers.dynamics import DynamicsWorkspaceSource

    built = build_diagram(load_scenario(ROOT / "diagrams" / "scenarios" / "paper_fig5.yaml"))
    sources = [s for s in built.diagram.GetSystems() if isinstance(s, DynamicsWorkspaceSource)]
    assert len(sources) == 1 and sources[0].dynamics is built.observer_dynamics
    stack = [*built.observers.values(), *built.estimators.values(), built.isolator]
    context = built.diagram.CreateDefaultContext()
    shared = sources[0].workspace_port.Eval(sources[0].GetMyContextFromRoot(context))
    for block in stack:
        access = block._workspace if hasattr(block, "_workspace") else None
        assert access is not None and access.Eval(block.GetMyContextFromRoot(context)) is shared, block.get_name()


def test_the_observers_dynamics_run_once_per_sample_not_per_integrator_stage(monkeypatch):
    """With sampled inputs every observer input changes only at samples, so each observer's
    momentum and rate (M, dM/dq, the centroidal terms) are computed once per sample, though the
    integrator evaluates the derivatives 3-4 times per step. An input wired to a signal that the
    plant recomputes at every stage (its net actuation, say) would make it 3-4 times."""
    import dataclasses

    from diagrams.build import simulate
    from diagrams.config.loading import load_scenario
    from observers.momentum.momentum_observer import MomentumObserver

    calls = []
    original = MomentumObserver._calc_sample  # the one cache entry that calls the dynamics
    monkeypatch.setattr(MomentumObserver, "_calc_sample",
                        lambda self, context, value: (calls.append(context.get_time()), original(self, context, value)))
    s = load_scenario(ROOT / "diagrams" / "scenarios" / "paper_fig3_fig4.yaml")
    simulate(dataclasses.replace(s, duration=0.5, contacts=[]))
    samples = 0.5 * s.sample_rate + 1
    assert len(calls) <= 1.1 * len(s.observers) * samples, len(calls) / samples


def test_between_samples_none_of_our_blocks_but_the_observers_integrators_runs():
    """The integrator evaluates the plant 3-4 times per sample (RK3's stages and error
    control): what the plant reads then must be Drake's C++ (the base thrusters, the
    multiplexers, the contact forces' state output port) or cached sampled signals. Counted per
    system instance and function, over 0.3 s of the comparison scenario: the sensors, filters,
    controllers, actuation and contact forces run once or twice per sample, none at every stage
    (the observers' derivatives, which must, are not counted: ``observers/momentum``)."""
    import collections
    import sys

    from pydrake.systems.framework import LeafSystem

    from diagrams.build import build_diagram, make_simulator
    from diagrams.config.loading import load_scenario

    s = load_scenario(ROOT / "diagrams" / "scenarios" / "paper_fig3_fig4.yaml")
    simulator = make_simulator(build_diagram(s))
    simulator.Initialize()
    simulator.AdvanceTo(0.3)
    ours = tuple(str(ROOT / d) for d in ("diagrams", "observers/filters", "observers/health.py",
                                          "observers/quaternions.py"))
    counts = collections.Counter()

    def count(frame, event, _):
        if event == "call" and frame.f_code.co_filename.startswith(ours):
            # The system a method or an output's closure belongs to (helpers run inside those).
            owner = next((v for v in frame.f_locals.values() if isinstance(v, LeafSystem)), None)
            if owner is not None:
                counts[(frame.f_code.co_name, frame.f_code.co_firstlineno, type(owner).__name__, id(owner))] += 1

    sys.setprofile(count)
    try:
        simulator.AdvanceTo(0.6)
    finally:
        sys.setprofile(None)
    samples = 0.3 * s.sample_rate
    per_sample = {key: n / samples for key, n in counts.items()}
    per_stage = {key[:3]: rate for key, rate in per_sample.items() if rate > 2.5}
    assert not per_stage, per_stage
    assert len(per_sample) > 20  # the counter sees the sampled systems too


@pytest.mark.parametrize("with_frame", [False, True])
def test_the_estimate_port_carries_the_other_outputs_of_a_wrench_estimator(with_frame):
    """Loggers read a ``WrenchEstimator``'s ``estimate`` (one call into Python per sample):
    it must be its other outputs, stacked as ``ESTIMATE_ROWS`` says, fresh and while held."""
    from pydrake.systems.framework import DiagramBuilder

    from diagrams.build import latch_sample_holds
    from diagrams.systems.robot import make_orbital_plant
    from observers import WrenchEstimator
    from observers.momentum.wrench_estimator import ESTIMATE_ROWS

    plant, robot = make_orbital_plant("paper_robot")
    builder = DiagramBuilder()
    estimator = builder.AddSystem(WrenchEstimator(
        plant, robot.links[-1], np.array([0.0, 0.0, 0.05]), coordinates="centroid_joints", residuals="all",
        robot=robot, sample_period=0.005, frame=robot.ee_frame if with_frame else None))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    own = estimator.GetMyMutableContextFromRoot(context)
    rng = np.random.default_rng(3)
    fixed = {name: estimator.GetInputPort(name).FixValue(own, value) for name, value in (
        ("residuals", rng.normal(0, 2, 13)), ("joint_positions", rng.uniform(-1, 1, 7)),
        ("base_attitude", np.array([0.9, 0.1, -0.3, 0.2]) / np.linalg.norm([0.9, 0.1, -0.3, 0.2])))}
    latch_sample_holds(diagram, context)
    names = ["wrench_in_base", "wrench_in_world", "valid", "condition_number"] + (
        ["wrench_in_frame"] if with_frame else [])

    def check():
        estimate = estimator.estimate_port.Eval(own)
        assert estimate.size == (20 if with_frame else 14)
        for name in names:
            np.testing.assert_array_equal(estimate[ESTIMATE_ROWS[name]], estimator.GetOutputPort(name).Eval(own))
        return estimate

    fresh = check()
    assert fresh[12] == 1.0 and 1 <= fresh[13] < np.inf and np.any(fresh[:6] != 0)
    fixed["base_attitude"].GetMutableData().get_mutable_value().SetFromVector(np.full(4, np.nan))
    held = check()  # the wrenches held at the latched values, not valid, the map's condition still known
    assert held[12] == 0.0 and held[13] == fresh[13]
    np.testing.assert_array_equal(held[:12], fresh[:12])


def test_no_block_of_ours_misses_an_attribute_drake_looks_for():
    """Drake gathers the witness functions of every system after each unrestricted update (the
    ``RandomSource``s make one every sample). pybind11 remembers a lookup for a Python override
    only when it finds a C++ function, so a Python block without ``DoGetWitnessFunctions`` made
    and cleared an ``AttributeError`` per sample (``WitnessFreeLeafSystem`` names the C++ one).
    Counted over 0.2 s of the comparison scenario, on every block class of ours: no attribute
    looked up and missing."""
    import collections

    from diagrams.build import build_diagram, make_simulator
    from diagrams.config.loading import load_scenario

    built = build_diagram(load_scenario(ROOT / "diagrams" / "scenarios" / "paper_fig3_fig4.yaml"))
    classes = {type(system) for system in built.diagram.GetSystems()
               if type(system).__module__.split(".")[0] in ("diagrams", "observers")}
    assert len(classes) > 10
    missing = collections.Counter()

    def recorder(cls):
        def __getattr__(self, name):  # Python calls it only for an attribute not found
            missing[(cls.__name__, name)] += 1
            raise AttributeError(name)
        return __getattr__

    simulator = make_simulator(built)
    simulator.Initialize()
    simulator.AdvanceTo(0.1)
    for cls in classes:
        cls.__getattr__ = recorder(cls)
    try:
        simulator.AdvanceTo(0.3)
    finally:
        for cls in classes:
            del cls.__getattr__
    assert not missing, missing


def test_a_witness_free_block_may_still_declare_witness_functions():
    """``WitnessFreeLeafSystem`` only answers pybind11 for blocks without witness functions: a
    subclass that overrides ``DoGetWitnessFunctions`` in Python has its witness seen by the
    simulator (the step ends at the crossing, t = 0.3 s, and its event runs there)."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import PublishEvent, WitnessFunctionDirection

    from observers.leaf_system import WitnessFreeLeafSystem

    class Crossing(WitnessFreeLeafSystem):
        def __init__(self):
            super().__init__()
            self.DeclareContinuousState(1)
            self.times = []
            self.witness = self.MakeWitnessFunction(
                "t_minus_0.3", WitnessFunctionDirection.kCrossesZero, lambda c: c.get_time() - 0.3,
                PublishEvent(lambda c, e: self.times.append(c.get_time())))

        def DoCalcTimeDerivatives(self, context, derivatives):
            derivatives.SetFromVector([1.0])

        def DoGetWitnessFunctions(self, context):
            return [self.witness]

    block = Crossing()
    simulator = Simulator(block)
    simulator.get_mutable_context().SetAccuracy(1e-8)  # how finely the simulator isolates a crossing
    simulator.AdvanceTo(1.0)
    assert len(block.times) == 1 and abs(block.times[0] - 0.3) < 1e-6, block.times
