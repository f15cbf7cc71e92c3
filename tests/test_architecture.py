"""The shape of the code: no import cycle among our modules, no private Drake API."""

import ast
from pathlib import Path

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
