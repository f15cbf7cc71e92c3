"""Meshcat views of a run: the robot, the true contact force and every estimate as arrows.

``add_visualization(builder, built, meshcat)`` adds Drake's
``MeshcatVisualizer`` for the robot and a ``ForceArrows`` system that draws,
every frame:

- the true contact force (black) at its point of application, while the
  contact is on;
- one arrow per estimate (colours of ``diagrams.views.plots``) at the point it is
  estimated at (the estimate's body and point, placed with the true
  kinematics);
- the isolated contact point as a red sphere, when isolation runs, and the candidates of an
  ambiguous answer as orange spheres.

Arrows end at their point (the force pushes there); their length is
``scale`` metres per newton. With ``meshcat.StartRecording()`` before the
run and ``PublishRecording()`` after, ``replay_html`` returns a
self-contained page (``Meshcat.StaticHtml``: the viewer's scripts are
inlined, so it opens offline) with a legend and the scale printed on it.
"""

from __future__ import annotations

import html
import re

import numpy as np
from pydrake.geometry import Cylinder, Meshcat, MeshcatParams, MeshcatVisualizer, MeshcatVisualizerParams, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix

from pydrake.systems.primitives import MatrixGain

from diagrams.views.plots import estimate_color
from observers.leaf_system import WitnessFreeLeafSystem
from observers.scratch import PlantScratch, declare_scratch

FRAMES_PER_SECOND = 30.0
TRUE_COLOR = (0.0, 0.0, 0.0)
CANDIDATE_COLOR = (1.0, 0.55, 0.0)  # the candidate points of an ambiguous isolation


def make_meshcat(host: str | None = None, port: int | None = None) -> Meshcat:
    """A Meshcat server bound to ``localhost`` unless ``host`` is given explicitly.

    ``port=None`` picks a free port. (Drake's own default host is ``*``, every
    interface; we never use it implicitly.)
    """
    params = MeshcatParams()
    params.host = "localhost" if host is None else host
    params.port = 0 if port is None else port
    return Meshcat(params)


def _arrow_pose(point: np.ndarray, force: np.ndarray, length: float) -> RigidTransform:
    """Pose of a unit-length z cylinder scaled to ``length`` that ends at ``point``."""
    direction = force / np.linalg.norm(force)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, direction)
    s, c = np.linalg.norm(axis), z @ direction
    if s < 1e-12:
        R = RotationMatrix() if c > 0 else RotationMatrix.MakeXRotation(np.pi)
    else:
        from pydrake.common.eigen_geometry import AngleAxis

        R = RotationMatrix(AngleAxis(np.arctan2(s, c), axis / s))
    return RigidTransform(R, point - 0.5 * length * direction)


class ForceArrows(WitnessFreeLeafSystem):
    """Draws force arrows (and an isolated point) in Meshcat every frame.

    ``arrows``: list of ``(name, rgb)``; each gets input ports
    ``<name>_wrench`` (6, ``[f; m]`` in the world, N and N m; the force is
    drawn) and ``<name>_point`` (3, m, world).
    With ``isolated_point=True``: input ports ``isolated_point`` (3, m),
    ``isolation_status`` (1; the point is drawn when 1, isolated) and
    ``candidate_points`` (3 ``candidates``, m, world; an ambiguous answer's
    candidates, drawn as orange spheres when the status is 2; NaN pads).
    """

    def __init__(self, meshcat: Meshcat, arrows, scale: float, isolated_point: bool = False,
                 frames_per_second: float = FRAMES_PER_SECOND, radius: float = 0.02, candidates: int = 0):
        super().__init__()
        self.set_name("force_arrows")
        self._meshcat, self._scale, self._arrows = meshcat, scale, list(arrows)
        self._ports = []
        for name, rgb in self._arrows:
            path = f"/contact_forces/{name}"
            meshcat.SetObject(path, Cylinder(radius, 1.0), Rgba(*rgb, 1.0))
            meshcat.SetProperty(path, "visible", False)
            self._ports.append((path, self.DeclareVectorInputPort(f"{name}_wrench", 6),
                                self.DeclareVectorInputPort(f"{name}_point", 3)))
        self._isolated = None
        if isolated_point:
            meshcat.SetObject("/contact_forces/isolated_point", Sphere(0.03), Rgba(0.85, 0.1, 0.1, 1.0))
            meshcat.SetProperty("/contact_forces/isolated_point", "visible", False)
            self._isolated = (self.DeclareVectorInputPort("isolated_point", 3),
                              self.DeclareVectorInputPort("isolation_status", 1))
            self._candidates = [f"/contact_forces/candidate_{k}" for k in range(candidates)]
            for path in self._candidates:
                meshcat.SetObject(path, Sphere(0.025), Rgba(*CANDIDATE_COLOR, 1.0))
                meshcat.SetProperty(path, "visible", False)
            self._candidate_points = self.DeclareVectorInputPort("candidate_points", 3 * candidates)
        self.DeclarePeriodicPublishEvent(1.0 / frames_per_second, 0.0, self._publish)

    def _publish(self, context) -> None:
        t = context.get_time()
        for path, force_port, point_port in self._ports:
            force = force_port.Eval(context)[:3]
            magnitude = np.linalg.norm(force)
            visible = bool(np.isfinite(magnitude) and magnitude > 1e-3)
            self._meshcat.SetProperty(path, "visible", visible, t)
            if visible:
                length = self._scale * magnitude
                self._meshcat.SetTransform(path, _arrow_pose(point_port.Eval(context), force, length), t)
                self._meshcat.SetProperty(path, "scale", [1.0, 1.0, length], t)
        if self._isolated is not None:
            point_port, status_port = self._isolated
            shown = status_port.Eval(context)[0] == 1
            self._meshcat.SetProperty("/contact_forces/isolated_point", "visible", bool(shown), t)
            if shown:
                self._meshcat.SetTransform("/contact_forces/isolated_point",
                                           RigidTransform(point_port.Eval(context)), t)
            ambiguous = status_port.Eval(context)[0] == 2
            points = self._candidate_points.Eval(context).reshape(-1, 3)
            for path, point in zip(self._candidates, points):
                drawn = bool(ambiguous and np.all(np.isfinite(point)))
                self._meshcat.SetProperty(path, "visible", drawn, t)
                if drawn:
                    self._meshcat.SetTransform(path, RigidTransform(point), t)


class PointsInWorld(WitnessFreeLeafSystem):
    """World positions of fixed points on bodies, from the plant's true state.

    Input port ``plant_state``; one output port per point, named as given.
    """

    def __init__(self, plant, points):
        super().__init__()
        self.set_name("points_in_world")
        self._plant = plant
        self._scratch = declare_scratch(self, "plant_scratch", lambda: PlantScratch(plant))  # in the Context
        self._state = self.DeclareVectorInputPort("plant_state", plant.num_multibody_states())
        for name, body, point in points:
            self.DeclareVectorOutputPort(
                name, 3, lambda c, o, body=body, point=np.asarray(point, float): o.SetFromVector(self._position(c, body, point)),
                prerequisites_of_calc={self.input_port_ticket(self._state.get_index())})

    def _position(self, context, body, point):
        scratch = self._scratch.Eval(context).context
        self._plant.SetPositionsAndVelocities(scratch, self._state.Eval(context))
        return self._plant.CalcPointsPositions(scratch, body.body_frame(), point.reshape(3, 1),
                                               self._plant.world_frame()).ravel()


SOLVER_FORCE_SCALE = 0.5 / 50.0  # m per N with solver contacts: impacts peak at tens of newtons


def force_scale(scenario) -> float:
    """Metres per newton: the largest prescribed contact force is drawn 0.5 m long (50 N with
    only solver contacts)."""
    largest = max((np.linalg.norm(c.force) for c in scenario.contacts), default=0.0)
    if largest > 0:
        return 0.5 / largest
    return SOLVER_FORCE_SCALE if scenario.objects else 0.05


def add_visualization(builder, built, meshcat: Meshcat) -> ForceArrows:
    """Robot, true force, estimates and isolated point in ``meshcat`` (see module doc)."""
    s, plant = built.scenario, built.plant
    meshcat.SetCameraPose([2.6, -2.6, 2.0], [0.5, 0.0, 1.0])  # the whole arm of the paper robot in view
    MeshcatVisualizer.AddToBuilder(builder, built.scene_graph, meshcat,
                                   MeshcatVisualizerParams(publish_period=1.0 / FRAMES_PER_SECOND))
    points = [(f"contact{i}", c.body, c.point) for i, c in enumerate(built.contacts)]
    points += [(e.name, plant.GetBodyByName(e.body, built.robot.instance), e.point) for e in s.estimates]
    where = builder.AddSystem(PointsInWorld(plant, points))
    builder.Connect(plant.get_state_output_port(), where.GetInputPort("plant_state"))
    arrows = [("true", TRUE_COLOR)] + [(e.name, estimate_color(s, e.name)) for e in s.estimates]
    drawer = builder.AddSystem(ForceArrows(meshcat, arrows, force_scale(s), isolated_point=built.isolator is not None,
                                           candidates=len(built.locator.bodies) if built.locator is not None else 0))
    if built.solver_truth is not None and not built.contacts:  # the true arrow where the solver puts it
        builder.Connect(built.solver_truth.wrench_on_robot_port, drawer.GetInputPort("true_wrench"))
        point = builder.AddNamedSystem("solver_contact_point", MatrixGain(np.eye(3, 4)))  # drawn only in contact
        builder.Connect(built.solver_truth.contact_point_port, point.get_input_port())
        builder.Connect(point.get_output_port(), drawer.GetInputPort("true_point"))
    else:
        builder.Connect(built.contact_source.true_wrench_port, drawer.GetInputPort("true_wrench"))
        active = builder.AddSystem(ActiveContactPoint(built.contacts))
        for i in range(len(built.contacts)):
            builder.Connect(where.GetOutputPort(f"contact{i}"), active.GetInputPort(f"contact{i}"))
        builder.Connect(active.get_output_port(), drawer.GetInputPort("true_point"))
    for e in s.estimates:
        builder.Connect(built.estimators[e.name].wrench_in_world_port, drawer.GetInputPort(f"{e.name}_wrench"))
        builder.Connect(where.GetOutputPort(e.name), drawer.GetInputPort(f"{e.name}_point"))
    if built.isolator is not None:
        builder.Connect(built.isolator.GetOutputPort("point_in_world"), drawer.GetInputPort("isolated_point"))
        builder.Connect(built.isolator.GetOutputPort("status"), drawer.GetInputPort("isolation_status"))
        builder.Connect(built.isolator.GetOutputPort("candidate_points_in_world"), drawer.GetInputPort("candidate_points"))
    return drawer


class ActiveContactPoint(WitnessFreeLeafSystem):
    """World point of the contact active now (the first one if none is).

    Input ports ``contact<i>`` (3, m); output port ``point`` (3, m).
    """

    def __init__(self, contacts):
        super().__init__()
        self.set_name("active_contact_point")
        self._contacts = list(contacts)
        self._inputs = [self.DeclareVectorInputPort(f"contact{i}", 3) for i in range(len(self._contacts))]
        self.DeclareVectorOutputPort("point", 3, self._calc)

    def _calc(self, context, output):
        if not self._inputs:
            output.SetFromVector(np.zeros(3))
            return
        t = context.get_time()
        index = next((i for i, c in enumerate(self._contacts) if c.active(t)), 0)
        output.SetFromVector(self._inputs[index].Eval(context))


def inline_replay(page: str, height: int = 500):
    """The replay page as an ``IPython.display.HTML`` iframe, for notebooks."""
    from IPython.display import HTML

    return HTML(f'<iframe srcdoc="{html.escape(page, quote=True)}" style="width:100%;height:{height}px;border:0">'
                "</iframe>")


def replay_html(meshcat: Meshcat, scenario, arrows_scale: float, isolated_point: bool = False) -> str:
    """The recorded replay as one self-contained HTML page, with legend and scale."""
    page = meshcat.StaticHtml()
    items = [("true force", TRUE_COLOR)] + [(e.name, estimate_color(scenario, e.name)) for e in scenario.estimates]
    legend = "".join(
        f'<div><span style="display:inline-block;width:14px;height:14px;margin-right:6px;'
        f'background:rgb({int(255 * r)},{int(255 * g)},{int(255 * b)})"></span>{html.escape(name)}</div>'
        for name, (r, g, b) in items)
    overlay = (f'<div id="orbital-contact-legend" style="position:fixed;top:8px;left:8px;z-index:10;'
               f'background:rgba(255,255,255,0.85);padding:6px 10px;font:13px sans-serif">'
               f'<b>Contact forces</b>{legend}<div>arrow length: {arrows_scale:.4g} m per N</div>'
               + ('<div>red sphere: isolated contact point</div><div>orange spheres: the candidates of an '
                  'ambiguous answer</div>' if isolated_point else '') + '</div>')
    title = f"<title>orbital-contact replay: {html.escape(', '.join(n for n, _ in items))}</title>"
    page = re.sub(r"<title>.*?</title>", title, page, count=1) if "<title>" in page else title + page
    page = page.replace("<body>", "<body>" + overlay, 1) if "<body>" in page else page + overlay
    # Once the recorded commands have run, note on the legend how many arrows the
    # 3D scene holds (a check for tests and for anyone reading the page source).
    census = ("<script>setTimeout(function () {"
              "var node = viewer.scene_tree.find(['contact_forces']);"
              "var names = Object.keys(node.children || {}).filter(function (n) {"
              " return n !== 'isolated_point' && n.indexOf('candidate_') !== 0; });"
              "document.getElementById('orbital-contact-legend').setAttribute('data-arrows-in-scene', names.length);"
              "}, 2000);</script>")
    return page.replace("</body>", census + "</body>", 1)
