"""3D replay in a real browser, live-view binding, diagram picture, plot functions."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.multibody.tree import BodyIndex

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "diagrams" / "scenarios" / "smoke.yaml"
TWO_CONTACTS = ROOT / "diagrams" / "scenarios" / "two_sustained_contacts.yaml"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
# Flags that work on a closed network as root (see the machine notes); WebGL through SwiftShader.
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-quic", "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--use-angle=swiftshader",
                  "--enable-unsafe-swiftshader", "--window-size=1024,768"]


def cli(*args, timeout=300):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-m", "diagrams", *args], capture_output=True, text=True, env=env,
                          timeout=timeout)


def chromium(url, profile, *args):
    return subprocess.run([CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *args, url],
                          capture_output=True, text=True, timeout=120)


def run_replay(tmp_path_factory, scenario, name):
    """The replay page ``orbital-contact run --html`` writes for ``scenario``."""
    out = tmp_path_factory.mktemp("replay") / name
    proc = cli("run", str(scenario), "--out", str(out), "--html", "--quiet")
    assert proc.returncode == 0, proc.stderr
    return out / "replay.html"


@pytest.fixture(scope="module")
def replay(tmp_path_factory):
    return run_replay(tmp_path_factory, SMOKE, "smoke")


@pytest.fixture(scope="module")
def two_contact_replay(tmp_path_factory):
    return run_replay(tmp_path_factory, TWO_CONTACTS, "two")


def test_replay_is_self_contained(replay):
    page = replay.read_text()
    assert "orbital-contact-legend" in page and "m per N" in page
    # Everything is inline: no script or stylesheet tag that fetches a file.
    import re

    assert not re.search(r"<script[^>]*\bsrc=", page) and not re.search(r"<link[^>]*\bhref=", page)


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (Debian: apt-get install chromium); "
                                               ".ci/run installs it, so CI always runs this test")
def test_replay_renders_in_headless_chromium(replay, tmp_path):
    from PIL import Image

    shot = tmp_path / "replay.png"
    proc = chromium(replay.as_uri(), tmp_path / "profile-a", "--virtual-time-budget=1500", f"--screenshot={shot}")
    assert shot.exists(), proc.stderr[-2000:]
    pixels = np.asarray(Image.open(shot).convert("RGB")).reshape(-1, 3)
    assert len(np.unique(pixels, axis=0)) > 100  # a rendered scene, not a blank page
    dom = chromium(replay.as_uri(), tmp_path / "profile-b", "--virtual-time-budget=6000", "--dump-dom").stdout
    # One arrow for the true force and one per estimate of the smoke scenario (two).
    assert 'data-arrows-in-scene="3"' in dom


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (Debian: apt-get install chromium); "
                                               ".ci/run installs it, so CI always runs this test")
def test_two_contact_replay_has_an_arrow_per_true_and_per_listed_contact(two_contact_replay, tmp_path):
    """Two pushes in sequence, both isolated: a true arrow per contact and an arrow per contact of
    the isolator's list (two of its three rows: the unused one is not in the scene), each named
    in the legend."""
    page = two_contact_replay.read_text()
    for name in ("true force 0 (link4)", "true force 1 (link7)", "isolator&#x27;s contact 0", "isolator&#x27;s contact 1"):
        assert name in page, name
    assert "isolator&#x27;s contact 2" not in page
    dom = chromium(two_contact_replay.as_uri(), tmp_path / "profile", "--virtual-time-budget=6000", "--dump-dom").stdout
    assert 'data-arrows-in-scene="4"' in dom


def test_live_view_binds_to_localhost_unless_a_host_is_given():
    from diagrams.views.visualization import make_meshcat

    assert make_meshcat().web_url().startswith("http://localhost:")
    assert make_meshcat(host="127.0.0.1").web_url().startswith("http://127.0.0.1:")


@pytest.mark.slow
def test_live_view_from_the_command_line(tmp_path):
    proc = cli("run", str(SMOKE), "--out", str(tmp_path / "live"), "--meshcat", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "live view: http://localhost:" in proc.stdout


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("dot") is None, reason="Graphviz is not installed (Debian: apt-get install graphviz); "
                                                         ".ci/run installs it")
def test_diagram_picture_names_every_observer_and_estimator(tmp_path):
    from diagrams.config.loading import load_scenario

    scenario = ROOT / "diagrams" / "scenarios" / "paper_fig3_fig4.yaml"
    out = tmp_path / "diagram.svg"
    proc = cli("diagram", str(scenario), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    import re

    systems = set(re.findall(r">name=([^<]+)</text>", out.read_text()))  # every block's name label
    s = load_scenario(scenario)
    expected = {o.name for o in s.observers} | {e.name for e in s.estimates} | {
        "base_velocity_kalman_filter", "attitude_mekf", "plant", "camera", "star_tracker"}
    assert expected <= systems, expected - systems


@pytest.mark.slow
def test_diagram_without_graphviz_fails_clearly(tmp_path):
    env = dict(os.environ, PATH=str(Path(sys.executable).parent), PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-m", "diagrams", "diagram", str(SMOKE), "--out", str(tmp_path / "d.svg")],
                          capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 3 and "Graphviz" in proc.stderr
    assert not (tmp_path / "d.svg").exists()


@pytest.mark.slow
def test_every_plot_function_writes_a_png(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from diagrams.build import simulate
    from diagrams.campaigns.isolation_study import run_case
    from diagrams.views.plots import (
        plot_force_estimates,
        plot_isolated_force,
        plot_isolation_3d,
        plot_isolation_scatter,
        plot_residuals,
    )
    from diagrams.config.loading import load_scenario

    s = load_scenario(ROOT / "diagrams" / "scenarios" / "paper_fig5.yaml")
    s.duration = 3.6
    r = simulate(s)
    figures = {
        "forces": plot_force_estimates(r),
        "residuals": plot_residuals(r, "centroid_joints"),
        "isolation_3d": plot_isolation_3d(r, 3.4).figure,
        "isolated_force": plot_isolated_force(r, "cj_decoupled_true_point"),
        "scatter": plot_isolation_scatter([run_case((0, 5))]),
    }
    # The force figure draws the logged signals themselves: per component panel, the truth and
    # each estimate, labelled, over the log times.
    forces = figures["forces"]
    assert len(forces.axes) == 3
    for k, ax in enumerate(forces.axes):
        lines = {line.get_label(): line for line in ax.get_lines()}
        np.testing.assert_array_equal(lines["true"].get_ydata(), r["true_wrench"][:, k])
        for e in s.estimates:
            line = lines[f"{e.name} ({e.residuals})"]
            np.testing.assert_array_equal(line.get_xdata(), r.t)
            np.testing.assert_array_equal(line.get_ydata(), r[e.name][:, k])
    for name, fig in figures.items():
        path = tmp_path / f"{name}.png"
        fig.savefig(path)
        plt.close(fig)
        assert path.stat().st_size > 10_000, name  # rendered, not an empty canvas


@pytest.mark.slow
def test_contact_list_plot_marks_each_listed_contact(tmp_path):
    """Two pushes in sequence: the decoupled residual norm over the log times, and one labelled
    vertical line per contact of the isolator's list, at the time the list took it up, naming its
    body and status (its end: an unlabelled dashed line)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from diagrams.build import simulate
    from diagrams.config.loading import load_scenario
    from diagrams.views.plots import plot_contact_list
    from diagrams.views.summary import listed_contacts

    r = simulate(load_scenario(TWO_CONTACTS))
    listed = listed_contacts(r)
    assert [(c["index"], c["body"], c["status"]) for c in listed] == [(0, "link4", "isolated"), (1, "link7", "isolated")]
    assert 2.5 <= listed[0]["start"] < 2.6 and 3.5 <= listed[1]["start"] < 3.7  # taken up after each push began
    fig = plot_contact_list(r)
    lines = fig.axes[0].get_lines()
    norm = next(line for line in lines if line.get_label() == "decoupled residual norm")
    np.testing.assert_array_equal(norm.get_xdata(), r.t)
    np.testing.assert_allclose(norm.get_ydata(), np.linalg.norm(r["centroid_joints_residuals"][:, 3:], axis=1))
    marks = [line for line in lines if line.get_label().startswith("contact ")]
    assert [line.get_label().split(",")[0] for line in marks] == ["contact 0: link4 (isolated)",
                                                                   "contact 1: link7 (isolated)"]
    assert [line.get_xdata()[0] for line in marks] == [c["start"] for c in listed]
    ends = [line for line in lines if line.get_linestyle() == "--"]
    assert len(ends) == 2 and all(line.get_label().startswith("_") for line in ends)  # not in the legend
    path = tmp_path / "contact_list.png"
    fig.savefig(path)
    plt.close(fig)
    assert path.stat().st_size > 10_000

def test_an_ambiguous_answer_draws_its_candidates_and_an_isolated_one_its_point():
    """ForceArrows with fixed inputs, drawing into a recorder of Meshcat calls: status 2 shows one
    orange sphere per finite candidate at its point and hides the isolated point; status 1 shows
    the isolated point and hides the candidates."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from diagrams.views.visualization import ForceArrows

    class Recorder:  # the three Meshcat calls ForceArrows makes, last value per path
        def __init__(self):
            self.visible, self.where = {}, {}

        def SetObject(self, path, shape, rgba):
            pass

        def SetProperty(self, path, name, value, time=None):
            self.visible[path] = value

        def SetTransform(self, path, X, time=None):
            self.where[path] = X.translation()

    meshcat = Recorder()
    builder = DiagramBuilder()
    drawer = builder.AddSystem(ForceArrows(meshcat, [("true", (0, 0, 0))], 0.05, isolated_point=True, candidates=3))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    inner = drawer.GetMyMutableContextFromRoot(context)
    drawer.GetInputPort("true_wrench").FixValue(inner, np.zeros(6))
    drawer.GetInputPort("true_point").FixValue(inner, np.zeros(3))
    drawer.GetInputPort("isolated_point").FixValue(inner, [0.1, 0.2, 0.3])
    drawer.GetInputPort("candidate_points").FixValue(inner, np.r_[[1.0, 2.0, 3.0], [-1.0, 0.5, 2.0], np.full(3, np.nan)])
    drawer.GetInputPort("isolation_status").FixValue(inner, [2.0])
    simulator = Simulator(diagram, context)
    simulator.Initialize()  # the first frame's periodic publish
    shown = {path for path, value in meshcat.visible.items() if value}
    assert shown == {"/contact_forces/candidate_0", "/contact_forces/candidate_1"}, shown
    assert np.allclose(meshcat.where["/contact_forces/candidate_1"], [-1.0, 0.5, 2.0])
    drawer.GetInputPort("isolation_status").FixValue(inner, [1.0])
    simulator.AdvanceTo(0.05)  # the next frame
    shown = {path for path, value in meshcat.visible.items() if value}
    assert shown == {"/contact_forces/isolated_point"}, shown
    assert np.allclose(meshcat.where["/contact_forces/isolated_point"], [0.1, 0.2, 0.3])


class MeshcatRecorder:
    """The Meshcat calls ForceArrows makes: the objects made, the last visibility and position per path."""

    def __init__(self):
        self.objects, self.visible, self.where, self.scale = set(), {}, {}, {}

    def SetObject(self, path, shape, rgba):
        self.objects.add(path)

    def SetProperty(self, path, name, value, time=None):
        (self.visible if name == "visible" else self.scale)[path] = value

    def SetTransform(self, path, X, time=None):
        self.where[path] = X.translation()


def test_listed_contacts_draw_an_arrow_and_a_point_while_their_row_has_both():
    """ForceArrows with the isolator's list as input: a row with a finite point and force shows an
    arrow of its force that ends at its point and a sphere there; a row without them (unused, or an
    ambiguous newest contact with no force yet) makes no object; a row that loses them is hidden."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from diagrams.views.visualization import ForceArrows
    from observers.contacts.isolator import CONTACT, CONTACT_SIZE

    bodies = 2
    rows = np.full((3, CONTACT_SIZE + bodies), np.nan)
    rows[0, slice(*CONTACT["point_in_world"])] = [1.0, 0.5, 1.2]
    rows[0, slice(*CONTACT["force_in_world"])] = [0.0, 0.0, -10.0]
    rows[2, slice(*CONTACT["point_in_world"])] = [0.3, 0.2, 0.1]  # a point, no force
    meshcat = MeshcatRecorder()
    builder = DiagramBuilder()
    drawer = builder.AddSystem(ForceArrows(meshcat, [("true", (0, 0, 0))], 0.05, isolated_point=True,
                                           candidates=bodies, listed_contacts=3))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    inner = drawer.GetMyMutableContextFromRoot(context)
    for port, value in (("true_wrench", np.zeros(6)), ("true_point", np.zeros(3)), ("isolated_point", np.zeros(3)),
                        ("isolation_status", [1.0]), ("candidate_points", np.full(3 * bodies, np.nan))):
        drawer.GetInputPort(port).FixValue(inner, value)
    drawer.GetInputPort("isolator_contacts").FixValue(inner, rows.ravel())
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    listed = {path for path in meshcat.objects if "listed" in path}
    assert listed == {"/contact_forces/listed_0", "/contact_points/listed_0"} and drawer.listed_drawn == {0}
    assert meshcat.visible["/contact_forces/listed_0"] and meshcat.visible["/contact_points/listed_0"]
    np.testing.assert_allclose(meshcat.where["/contact_points/listed_0"], [1.0, 0.5, 1.2])
    # 10 N down, 0.05 m/N: a 0.5 m cylinder centred 0.25 m above the point
    np.testing.assert_allclose(meshcat.where["/contact_forces/listed_0"], [1.0, 0.5, 1.45])
    assert meshcat.scale["/contact_forces/listed_0"] == [1.0, 1.0, 0.5]
    rows[0, slice(*CONTACT["force_in_world"])] = np.nan
    drawer.GetInputPort("isolator_contacts").FixValue(inner, rows.ravel())
    simulator.AdvanceTo(0.05)  # the next frame
    assert not meshcat.visible["/contact_forces/listed_0"] and not meshcat.visible["/contact_points/listed_0"]


def test_several_contacts_draw_each_true_force_at_its_own_point():
    """With two prescribed contacts, one true arrow per contact: its own force (zero while it does
    not act) at its own point; the one-contact arrow ``true`` is not there."""
    from pydrake.geometry import Meshcat
    from pydrake.systems.framework import DiagramBuilder

    from diagrams.build import add_scenario
    from diagrams.config.loading import load_scenario
    from diagrams.views.analysis import true_point_in_world
    from diagrams.views.visualization import add_visualization

    s = load_scenario(TWO_CONTACTS)
    builder = DiagramBuilder()
    built = add_scenario(builder, s)
    drawer = add_visualization(builder, built, Meshcat())
    built.diagram = builder.Build()
    assert not drawer.HasInputPort("true_wrench")
    context = built.diagram.CreateDefaultContext()
    built.set_initial_state(context)
    inner = drawer.GetMyContextFromRoot(context)
    state = built.plant.GetPositionsAndVelocities(built.plant.GetMyContextFromRoot(context), built.robot.instance)
    for time, acting in ((3.0, [True, False]), (4.0, [True, True])):
        context.SetTime(time)
        for i, c in enumerate(s.contacts):
            force = drawer.GetInputPort(f"true_{i}_wrench").Eval(inner)[:3]
            np.testing.assert_allclose(force, c.force if acting[i] else np.zeros(3))
            np.testing.assert_allclose(drawer.GetInputPort(f"true_{i}_point").Eval(inner),
                                       true_point_in_world(s.model, state, c.body, c.point), atol=1e-12)


def test_with_solver_contacts_the_true_arrows_are_the_solvers_per_body():
    """A scenario whose contacts come from Drake's solver draws a true arrow per robot body, from
    the solver's per-body wrenches at each body's contact point (two bodies touched at once are
    two arrows); the objects are in the scene (SceneGraph), and the scale suits impacts of tens
    of newtons."""
    from pydrake.geometry import Meshcat
    from pydrake.systems.framework import DiagramBuilder

    from diagrams.build import add_scenario, make_simulator
    from diagrams.config.loading import load_scenario
    from diagrams.views.visualization import SOLVER_FORCE_SCALE, add_visualization, force_scale

    s = load_scenario(ROOT / "diagrams" / "scenarios" / "impact_tumbling_target.yaml")
    builder = DiagramBuilder()
    built = add_scenario(builder, s)
    drawer = add_visualization(builder, built, Meshcat())
    sources = {(system, port): (source, out) for (system, port), (source, out) in builder.connection_map().items()}
    names = [built.plant.get_body(BodyIndex(b)).name() for b in built.solver_truth.body_indices]
    assert not drawer.HasInputPort("true_wrench") and "link4" in names
    split = set()
    for k, name in enumerate(names):
        for port, output in ((f"true_{name}_wrench", 2 * k), (f"true_{name}_point", 2 * k + 1)):
            source, out = sources[(drawer, drawer.GetInputPort(port).get_index())]
            assert out == source.get_output_port(output).get_index(), port
            split.add(source)
    (split,) = split
    assert sources[(split, split.get_input_port().get_index())] == (
        built.solver_truth, built.solver_truth.body_wrenches_port.get_index())
    assert force_scale(s) == SOLVER_FORCE_SCALE
    built.diagram = builder.Build()
    simulator = make_simulator(built)
    simulator.AdvanceTo(0.05)  # it runs, publishing frames
    assert built.plant.HasBodyNamed("target")
