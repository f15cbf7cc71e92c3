"""Meshcat views of a run: the robot, the true contact force and every estimate as arrows.

``add_visualization(builder, built, meshcat)`` adds Drake's
``MeshcatVisualizer`` for the robot and a ``ForceArrows`` system that draws,
every frame:

- the true contact force at its point of application, while the contact is
  on: one black arrow for a run with one contact; with several contacts, one
  arrow per contact, each with its own force at its own point, in a darker
  shade of its contact colour (``diagrams.views.plots.true_contact_color``);
  with the contact solver's contacts, one black arrow per robot body it
  touches, that body's force at its force-weighted contact point;
- one arrow per estimate (colours of ``diagrams.views.plots``) at the point it is
  estimated at (the estimate's body and point, placed with the true
  kinematics);
- when isolation runs: the isolated point of the newest contact as a red sphere and the
  candidates of an ambiguous answer as orange spheres; and one arrow and one sphere per
  contact of the isolator's list (its ``contacts`` port; ``contact_color`` of the row's index):
  the row's fitted force at its point in W, while the row has both (hidden otherwise).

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

from pydrake.multibody.tree import BodyIndex
from pydrake.systems.primitives import Demultiplexer

from diagrams.views.plots import contact_color, estimate_color, true_contact_color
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
    if params.host not in EVERY_INTERFACE:
        return Meshcat(params)
    # Drake logs "listening ... at http://localhost:PORT" even when every interface listens; the
    # command line prints the URLs that do reach it (live_view_line), so that line is held back.
    import logging

    drake_log = logging.getLogger("drake")
    level = drake_log.level
    drake_log.setLevel(logging.WARNING)
    try:
        return Meshcat(params)
    finally:
        drake_log.setLevel(level)


# The hosts that make Drake's server listen on every interface. Its ``web_url()`` then names
# ``localhost`` (for '*'), or the wildcard itself ('0.0.0.0', ':::PORT'), neither of which another
# machine can open.
EVERY_INTERFACE = ("*", "0.0.0.0", "::")


def machine_addresses() -> list[str]:
    """This machine's addresses that other machines may reach it at (best effort, stdlib only):
    its host name's, the source address of its default route per family, and on Linux each
    interface's. Loopback, link-local (needs a zone) and unspecified addresses are left out."""
    import ipaddress
    import socket

    found = []
    try:
        found += [info[4][0] for info in socket.getaddrinfo(socket.gethostname(), None)]
    except OSError:
        pass
    # connect() on a UDP socket sends nothing: it only picks the route, whose source address
    # getsockname() reads. The targets are documentation addresses (RFC 5737, RFC 3849).
    for family, target in ((socket.AF_INET, "192.0.2.1"), (socket.AF_INET6, "2001:db8::1")):
        try:
            with socket.socket(family, socket.SOCK_DGRAM) as s:
                s.connect((target, 9))
                found.append(s.getsockname()[0])
        except OSError:
            pass
    try:  # Linux: every interface's IPv4 address (SIOCGIFADDR), IPv6 from /proc
        import fcntl
        import struct

        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for _, name in socket.if_nameindex():
                try:
                    packed = fcntl.ioctl(s.fileno(), 0x8915, struct.pack("256s", name.encode()[:15]))
                    found.append(socket.inet_ntoa(packed[20:24]))
                except OSError:  # an interface without IPv4
                    pass
    except (ImportError, OSError, AttributeError):
        pass
    try:
        with open("/proc/net/if_inet6") as f:
            for line in f:
                hex_address = line.split()[0]
                found.append(str(ipaddress.IPv6Address(bytes.fromhex(hex_address))))
    except (OSError, ValueError, IndexError):
        pass
    addresses = []
    for a in found:
        try:
            ip = ipaddress.ip_address(a.split("%")[0])
        except ValueError:
            continue
        if not (ip.is_loopback or ip.is_link_local or ip.is_unspecified) and str(ip) not in addresses:
            addresses.append(str(ip))
    return sorted(addresses, key=lambda a: (":" in a, a))  # IPv4 first


def _url(host: str, port: int) -> str:
    return f"http://[{host}]:{port}" if ":" in host else f"http://{host}:{port}"


def live_view_urls(host: str | None, port: int, hostname: str | None = None,
                   addresses: list[str] | None = None) -> list[str]:
    """The URLs that reach a Meshcat server bound to ``host`` (``make_meshcat``) on ``port``, best
    first. For every interface: the machine's name, each of its ``addresses`` (IPv4 only for
    '0.0.0.0', which binds no IPv6), then localhost; ``hostname`` and ``addresses`` default to
    this machine's."""
    if host is None or host == "localhost":
        return [_url("localhost", port)]
    if host not in EVERY_INTERFACE:
        return [_url(host, port)]
    import socket

    hostname = socket.gethostname() if hostname is None else hostname
    addresses = machine_addresses() if addresses is None else addresses
    if host == "0.0.0.0":
        addresses = [a for a in addresses if ":" not in a]
    urls = [_url(hostname, port)] if hostname and hostname != "localhost" else []
    urls += [_url(a, port) for a in addresses]
    return urls + [_url("localhost", port)]


def live_view_line(host: str | None, port: int, hostname: str | None = None,
                   addresses: list[str] | None = None) -> str:
    """The line ``run --meshcat`` prints: the live view's URLs, and for every interface a note
    that the server is open to the network."""
    urls = live_view_urls(host, port, hostname, addresses)
    if host in EVERY_INTERFACE:
        return (f"live view: {', '.join(urls)} (--host {host!r}: listening on every interface, "
                f"open to the network)")
    return f"live view: {urls[0]}"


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
    With ``listed_contacts`` > 0: input port ``isolator_contacts`` (``listed_contacts`` rows of
    ``CONTACT_SIZE + candidates``: the isolator's ``contacts``). Row ``k``'s force is drawn at
    its point in W (an arrow ``/contact_forces/listed_<k>`` and a sphere
    ``/contact_points/listed_<k>``, in ``contact_color(k)``) while both are finite. A row's
    objects are made the first time it has them (``listed_drawn``: those rows), so the scene
    holds the contacts the run listed and no empty rows.
    """

    def __init__(self, meshcat: Meshcat, arrows, scale: float, isolated_point: bool = False,
                 frames_per_second: float = FRAMES_PER_SECOND, radius: float = 0.02, candidates: int = 0,
                 listed_contacts: int = 0):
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
        self._radius = radius
        self._isolated = None
        self._listed, self.listed_drawn = None, set()
        if listed_contacts:
            from observers.contacts.isolator import CONTACT, CONTACT_SIZE

            self._listed_fields = (slice(*CONTACT["point_in_world"]), slice(*CONTACT["force_in_world"]))
            self._listed_shape = (listed_contacts, CONTACT_SIZE + candidates)
            self._listed = self.DeclareVectorInputPort("isolator_contacts",
                                                       listed_contacts * (CONTACT_SIZE + candidates))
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

    def _draw_arrow(self, path: str, force: np.ndarray, point: np.ndarray, t: float) -> None:
        """The arrow at ``path``: ``force`` ending at ``point`` (m, W), hidden for a force under 1 mN."""
        magnitude = np.linalg.norm(force)
        visible = bool(np.isfinite(magnitude) and magnitude > 1e-3)
        self._meshcat.SetProperty(path, "visible", visible, t)
        if visible:
            length = self._scale * magnitude
            self._meshcat.SetTransform(path, _arrow_pose(point, force, length), t)
            self._meshcat.SetProperty(path, "scale", [1.0, 1.0, length], t)

    def _make_listed(self, k: int) -> None:
        """The arrow and sphere of listed contact ``k``, hidden so far. In a recording too: before
        its first keyframe an animated object would show that keyframe's visibility."""
        rgba = Rgba(*contact_color(k), 1.0)
        for path, shape in ((f"/contact_forces/listed_{k}", Cylinder(self._radius, 1.0)),
                            (f"/contact_points/listed_{k}", Sphere(0.025))):
            self._meshcat.SetObject(path, shape, rgba)
            self._meshcat.SetProperty(path, "visible", False)
            self._meshcat.SetProperty(path, "visible", False, 0.0)
        self.listed_drawn.add(k)

    def _publish(self, context) -> None:
        t = context.get_time()
        for path, force_port, point_port in self._ports:
            self._draw_arrow(path, force_port.Eval(context)[:3], point_port.Eval(context), t)
        if self._listed is not None:
            at, along = self._listed_fields
            for k, row in enumerate(self._listed.Eval(context).reshape(self._listed_shape)):
                point, force = row[at], row[along]
                drawable = bool(np.all(np.isfinite(point)) and np.all(np.isfinite(force)))
                if k not in self.listed_drawn:
                    if not drawable:
                        continue
                    self._make_listed(k)
                sphere = f"/contact_points/listed_{k}"
                self._meshcat.SetProperty(sphere, "visible", drawable, t)
                if drawable:
                    self._meshcat.SetTransform(sphere, RigidTransform(point), t)
                    self._draw_arrow(f"/contact_forces/listed_{k}", force, point, t)
                else:
                    self._meshcat.SetProperty(f"/contact_forces/listed_{k}", "visible", False, t)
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


def true_arrows(scenario) -> list:
    """``(name, rgb, legend label)`` of the true force arrows of prescribed contacts: one
    ``true`` (black) for one contact, else ``true_<i>`` per contact (``true_contact_color``).
    With only the solver's contacts, the legend's one entry (``add_visualization`` draws an arrow
    ``true_<body>`` per robot body)."""
    if not scenario.contacts and scenario.objects:
        return [("true", TRUE_COLOR, "true force (the solver's, per robot body)")]
    if len(scenario.contacts) <= 1:
        return [("true", TRUE_COLOR, "true force")]
    return [(f"true_{i}", true_contact_color(i), f"true force {i} ({c.body})") for i, c in enumerate(scenario.contacts)]


def add_visualization(builder, built, meshcat: Meshcat) -> ForceArrows:
    """Robot, true forces, estimates, isolated point and listed contacts in ``meshcat`` (see
    module doc)."""
    s, plant = built.scenario, built.plant
    meshcat.SetCameraPose([2.6, -2.6, 2.0], [0.5, 0.0, 1.0])  # the whole arm of the paper robot in view
    MeshcatVisualizer.AddToBuilder(builder, built.scene_graph, meshcat,
                                   MeshcatVisualizerParams(publish_period=1.0 / FRAMES_PER_SECOND))
    points = [(f"contact{i}", c.body, c.point) for i, c in enumerate(built.contacts)]
    points += [(e.name, plant.GetBodyByName(e.body, built.robot.instance), e.point) for e in s.estimates]
    where = builder.AddSystem(PointsInWorld(plant, points))
    builder.Connect(plant.get_state_output_port(), where.GetInputPort("plant_state"))
    solver = built.solver_truth is not None and not built.contacts
    if solver:  # one arrow per robot body: two bodies touched at once are two contacts, not their mean
        truth = [(f"true_{plant.get_body(BodyIndex(b)).name()}", TRUE_COLOR, None)
                 for b in built.solver_truth.body_indices]
    else:
        truth = true_arrows(s)
    arrows = [(name, rgb) for name, rgb, _ in truth] + [(e.name, estimate_color(s, e.name)) for e in s.estimates]
    drawer = builder.AddSystem(ForceArrows(meshcat, arrows, force_scale(s), isolated_point=built.isolator is not None,
                                           candidates=len(built.locator.bodies) if built.locator is not None else 0,
                                           listed_contacts=built.isolator.max_contacts if built.isolator else 0))
    if solver:  # each body's [f; m; point] (zeros while it is not touched)
        split = builder.AddNamedSystem("solver_body_wrenches", Demultiplexer([6, 3] * len(truth)))
        builder.Connect(built.solver_truth.body_wrenches_port, split.get_input_port())
        for k, (name, _, _) in enumerate(truth):
            builder.Connect(split.get_output_port(2 * k), drawer.GetInputPort(f"{name}_wrench"))
            builder.Connect(split.get_output_port(2 * k + 1), drawer.GetInputPort(f"{name}_point"))
    elif len(truth) > 1:  # each contact's own force (zero while it does not act) at its own point
        split = builder.AddNamedSystem("true_contact_wrenches", Demultiplexer([6] * len(built.contacts)))
        builder.Connect(built.contact_source.contact_wrenches_port, split.get_input_port())
        for i, (name, _, _) in enumerate(truth):
            builder.Connect(split.get_output_port(i), drawer.GetInputPort(f"{name}_wrench"))
            builder.Connect(where.GetOutputPort(f"contact{i}"), drawer.GetInputPort(f"{name}_point"))
    else:
        builder.Connect(built.contact_source.true_wrench_port, drawer.GetInputPort("true_wrench"))
        active = builder.AddSystem(ActiveContactPoint(built.contacts))
        for i in range(len(built.contacts)):
            builder.Connect(where.GetOutputPort(f"contact{i}"), active.GetInputPort(f"contact{i}"))
        builder.Connect(active.get_output_port(), drawer.GetInputPort("true_point"))
    connect_estimates_and_isolation(builder, built, drawer, where)
    return drawer


def connect_estimates_and_isolation(builder, built, drawer: ForceArrows, where: PointsInWorld) -> None:
    """Each estimate's wrench at its point (``where``'s port of its name), and the isolator's
    point, status, candidates and listed contacts, into ``drawer``."""
    for e in built.scenario.estimates:
        builder.Connect(built.estimators[e.name].wrench_in_world_port, drawer.GetInputPort(f"{e.name}_wrench"))
        builder.Connect(where.GetOutputPort(e.name), drawer.GetInputPort(f"{e.name}_point"))
    if built.isolator is not None:
        builder.Connect(built.isolator.GetOutputPort("point_in_world"), drawer.GetInputPort("isolated_point"))
        builder.Connect(built.isolator.GetOutputPort("status"), drawer.GetInputPort("isolation_status"))
        builder.Connect(built.isolator.GetOutputPort("candidate_points_in_world"), drawer.GetInputPort("candidate_points"))
        builder.Connect(built.isolator.contacts_port, drawer.GetInputPort("isolator_contacts"))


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


def replay_html(meshcat: Meshcat, scenario, arrows_scale: float, isolated_point: bool = False,
                listed_contacts=()) -> str:
    """The recorded replay as one self-contained HTML page, with legend and scale.

    ``listed_contacts``: the indices of the isolator's listed contacts drawn (``ForceArrows``'s
    ``listed_drawn``), each named in the legend in its colour."""
    page = meshcat.StaticHtml()
    items = [(label, rgb) for _, rgb, label in true_arrows(scenario)]
    items += [(e.name, estimate_color(scenario, e.name)) for e in scenario.estimates]
    title = f"<title>orbital-contact replay: {html.escape(', '.join(n for n, _ in items))}</title>"
    items += [(f"isolator's contact {k} (arrow: its force, sphere: its point)", contact_color(k))
              for k in sorted(listed_contacts)]
    legend = "".join(
        f'<div><span style="display:inline-block;width:14px;height:14px;margin-right:6px;'
        f'background:rgb({int(255 * r)},{int(255 * g)},{int(255 * b)})"></span>{html.escape(name)}</div>'
        for name, (r, g, b) in items)
    overlay = (f'<div id="orbital-contact-legend" style="position:fixed;top:8px;left:8px;z-index:10;'
               f'background:rgba(255,255,255,0.85);padding:6px 10px;font:13px sans-serif">'
               f'<b>Contact forces</b>{legend}<div>arrow length: {arrows_scale:.4g} m per N</div>'
               + ('<div>red sphere: the newest contact\'s isolated point</div><div>orange spheres: the candidates of an '
                  'ambiguous answer</div>' if isolated_point else '') + '</div>')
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
