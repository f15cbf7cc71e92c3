"""A robot of the user's own: a URDF or SDF file made into a free-floating revolute tree.

``RobotDescription`` says where the robot comes from (a shipped name, or a
model file with the scenario's ``robot:`` keys); ``add_robot_from_file``
parses it into a ``MultibodyPlant`` and makes it what the observers need:

- package:// URIs resolve through ``package_paths``, the ``package.xml``
  files in the model file's folder and above it, and the
  robot-description packages installed in this Python environment by
  cmeel wheels (``example-robot-data``), each under its ``package.xml`` name
  and its folder name (example-robot-data's URIs use the folder name);
- collision meshes Drake cannot make convex (STL, DAE) are converted to OBJ
  once per process (``trimesh``), so SceneGraph takes them and contact
  isolation reads the same triangles;
- a joint that welds the robot to the world is removed (orbit has no world
  to hold on to); ``weld_joints`` (prismatic, mimic or unwanted joints) are
  locked at their default position; ``mount`` welds an arm alone onto a
  box-shaped bus that becomes the free base;
- URDF viscous joint damping is removed: the observers' model has no joint
  friction, and an unmodelled torque looks like a contact;
- every revolute joint gets an actuator, in the observers' joint order.

What it did is returned as notes, which the command line prints. What the
toolkit cannot do (a ball, prismatic or floating joint inside the arm, a
coupler constraint, an unknown body or frame) raises ``ModelError``, whose
message starts with the scenario key at fault.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import hashlib
import math
import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

MODEL_FILE_SUFFIXES = (".urdf", ".sdf", ".dmd.yaml")  # the last: Drake model directives (models.directives)
# Mesh formats SceneGraph can make convex for point contact; others are converted.
CONVEX_HULL_FORMATS = (".obj", ".vtk", ".gltf")
ROS_ONLY_JOINT_TAGS = ("safety_controller", "calibration")


from models.errors import ModelError  # noqa: E402  (here for its many importers)


@dataclasses.dataclass(frozen=True)
class Mount:
    """A box-shaped bus for an arm alone: the bus is the free base, the arm's
    ``arm_root`` body is welded to it at ``xyz`` (m) and ``rpy_deg`` (deg, roll-pitch-yaw)
    in the bus frame (at the bus centre of mass, edges along its axes)."""

    arm_root: str
    mass: float = 200.0  # kg
    inertia_diagonal: tuple = (30.0, 30.0, 30.0)  # kg m^2, about the bus CM
    size: tuple = (1.0, 1.0, 1.0)  # m, box edges along x, y, z
    xyz: tuple = (0.0, 0.0, 0.5)  # m
    rpy_deg: tuple = (0.0, 0.0, 0.0)  # deg


@dataclasses.dataclass(frozen=True)
class RobotDescription:
    """Where a robot comes from: hashable, so it keys the per-process caches, and
    picklable, so it travels to campaign workers with the scenario.

    ``model``: a shipped model name, or a URDF or SDF file: an absolute path or a
    package:// URI (the other fields apply only to a file). ``package_paths``: ``(name, folder)``
    pairs. ``base_body``: the free-floating base of a model that has one (empty:
    the model's one body without a parent). ``end_effector_frame``: a frame or body
    of the model (empty: the frame ``ee`` if there is one, else the last link's
    body frame). ``weld_joints``: joints locked at their default position.
    """

    model: str = "paper_robot"
    package_paths: tuple = ()
    mount: Mount | None = None
    base_body: str = ""
    end_effector_frame: str = ""
    weld_joints: tuple = ()

    @property
    def is_file(self) -> bool:
        return self.model.lower().endswith(MODEL_FILE_SUFFIXES)

    @property
    def label(self) -> str:
        """How messages name the model: the shipped name or the file's name."""
        return Path(self.model).name if self.is_file else self.model


def as_description(model) -> RobotDescription:
    """``model`` (a shipped name or a ``RobotDescription``) as a ``RobotDescription``."""
    return model if isinstance(model, RobotDescription) else RobotDescription(model=model)


# -- packages -------------------------------------------------------------------------------

@functools.lru_cache(maxsize=None)
def installed_packages() -> tuple:
    """``(name, folder)`` of the robot-description packages that cmeel wheels installed in
    this Python environment (``site-packages/cmeel.prefix/share/*/package.xml``), under
    the ``package.xml`` name and, where it differs, the folder name."""
    found = []
    for entry in sys.path:
        share = Path(entry) / "cmeel.prefix" / "share"
        if not share.is_dir():
            continue
        for xml in sorted(share.glob("*/package.xml")):
            folder = xml.parent
            try:
                name = ET.parse(xml).getroot().findtext("name", "").strip()
            except ET.ParseError:
                continue
            for key in dict.fromkeys(n for n in (name, folder.name) if n):
                found.append((key, str(folder)))
    return tuple(found)


def populate_package_map(package_map, description: RobotDescription) -> Path:
    """Add the description's packages to a Drake ``PackageMap`` (first given wins) and return
    the model file (``description.model`` may itself be a package:// URI)."""
    for name, folder in description.package_paths:
        if not Path(folder).is_dir():
            raise ModelError(f"robot.package_paths.{name}: no such folder {folder}")
        if not package_map.Contains(name):
            package_map.Add(name, folder)
    for name, folder in installed_packages():
        if not package_map.Contains(name):
            package_map.Add(name, folder)
    if description.model.startswith("package://"):
        path = resolve_uri(description.model, package_map, Path.cwd(), "the scenario", key="model")
    else:
        path = Path(description.model)
        if not path.is_file():
            raise ModelError(f"model: no such file {path}")
    for folder in path.resolve().parents:  # package.xml files above the model
        xml = folder / "package.xml"
        if xml.is_file():
            try:
                name = ET.parse(xml).getroot().findtext("name", "").strip()
            except ET.ParseError:
                continue
            if name and not package_map.Contains(name):
                package_map.AddPackageXml(str(xml))
    return path


def resolve_uri(uri: str, package_map, directory: Path, where: str, key: str = "robot.package_paths") -> Path:
    """The file a URI names: ``package://pkg/rest``, ``file://``, or a path relative to
    the model file's ``directory``."""
    if uri.startswith("package://"):
        package, _, rest = uri[len("package://"):].partition("/")
        if not package_map.Contains(package):
            known = ", ".join(sorted(package_map.GetPackageNames())) or "(none)"
            raise ModelError(f"{key}: {where} refers to unknown package {package!r} "
                             f"({uri}); known packages: {known}; give its folder as "
                             f"robot.package_paths: {{{package}: FOLDER}}")
        root = Path(package_map.GetPath(package))
        path = root / rest
        # A package URI names a file inside its package: `..` (or an absolute rest, which
        # Path's `/` would take as is) must not reach files elsewhere. Checked on the
        # normalized text, not through symlinks, so a package that links its meshes from
        # another folder still loads.
        top = os.path.normpath(str(root))
        if os.path.isabs(rest) or os.path.commonpath([os.path.normpath(os.path.join(top, rest)), top]) != top:
            raise ModelError(f"model: {where} names {uri}, which "
                             f"leaves package {package!r} (folder {root}); a package:// URI must name a file "
                             f"inside its package")
    elif uri.startswith("file://"):
        path = Path(uri[len("file://"):])
    else:
        path = directory / uri
    if not path.is_file():
        raise ModelError(f"model: {where} names {uri}, which is not a file ({path})")
    return path.resolve()


def stl_problem(data: bytes) -> str | None:
    """Why ``data`` is not an STL file, or None if it looks like one.

    A binary STL is an 80-byte header, a triangle count and 50 bytes per triangle, so its
    size is exact; an ASCII one is text starting with ``solid``. Checked before trimesh
    reads it: trimesh takes anything that is not a binary STL for ASCII and, when the bytes
    are not UTF-8, guesses their encoding with an optional package (``charset_normalizer``),
    so a corrupt file failed as a missing module rather than as a bad file.
    """
    if len(data) >= 84:
        count = int.from_bytes(data[80:84], "little")
        if len(data) == 84 + 50 * count:
            return None if count else "a binary STL with no triangles"
    try:  # UTF-8, as trimesh reads it first (ASCII is a part of it)
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        expected = f", its header's triangle count needs {84 + 50 * int.from_bytes(data[80:84], 'little')}" \
            if len(data) >= 84 else ""
        return (f"{len(data)} bytes that are neither a binary STL (80-byte header, triangle count, 50 bytes per "
                f"triangle{expected}) nor ASCII (UTF-8) text")
    if not text.lstrip().startswith("solid"):
        return "text that does not start with 'solid' (an ASCII STL does)"
    return None


def convex_hull_ready_mesh(path: Path, where: str = "a link") -> Path:
    """``path`` if SceneGraph can use it for proximity, else an OBJ copy of its triangles
    (made once per process, in the temporary folder, under the hash of the file).
    ``where`` (``link 'l2'``) says in messages who names the file."""
    if path.suffix.lower() in CONVEX_HULL_FORMATS:
        return path
    import trimesh

    data = path.read_bytes()
    is_stl = path.suffix.lower() == ".stl"
    kind = "STL" if is_stl else f"{path.suffix.lstrip('.').upper() or 'mesh'} file"
    if is_stl and (problem := stl_problem(data)) is not None:
        raise ModelError(f"model: collision mesh {path} ({where}) is not a valid STL: {problem}")
    digest = hashlib.sha256(data).hexdigest()[:20]
    folder = Path(tempfile.gettempdir()) / "orbital-contact-meshes"
    target = folder / f"{path.stem}-{digest}.obj"
    if not target.is_file():
        try:
            mesh = trimesh.load(path, force="mesh")
        except ImportError as e:  # a reader trimesh needs for this format (pycollada for DAE)
            raise ModelError(f"model: collision mesh {path} ({where}) cannot be read: trimesh needs the "
                             f"Python module {e.name or e}, which is not installed") from None
        except Exception as e:  # trimesh raises many kinds for a bad file
            raise ModelError(f"model: collision mesh {path} ({where}) is not a valid {kind}: "
                             f"{type(e).__name__}: {e}") from None
        if len(getattr(mesh, "faces", ())) == 0:
            raise ModelError(f"model: collision mesh {path} ({where}) is not a valid {kind}: it has no triangles")
        folder.mkdir(parents=True, exist_ok=True)
        partial = target.with_suffix(f".{os.getpid()}.tmp")
        partial.write_text(trimesh.exchange.obj.export_obj(mesh, include_normals=False, include_texture=False))
        partial.replace(target)  # atomic: a concurrent worker never reads half a file
    return target


# -- the model text -------------------------------------------------------------------------

def model_text(path: Path, description: RobotDescription, package_map, collision_geometry: bool = True
               ) -> tuple[str, str, list]:
    """``(text, "urdf" | "sdf", notes)`` of the model file ``path`` with every mesh path absolute and
    collision meshes convex-hull ready, and the mimic tags of welded joints dropped. Common vendor
    defects are mended, each with a note: a link with visual geometry but no collision geometry
    gets its visual shapes as collision shapes (``_collision_from_visual``), a URDF material
    defined again with another colour is renamed (``_rename_redefined_materials``), a reference to
    a material not yet defined is given its later definition or dropped
    (``_drop_undefined_material_references``), a transmission of a joint the file does not have is
    dropped (``_drop_dangling_transmissions``), a mesh URI
    ``package:///NAME/...`` is read as ``package://NAME/...`` (``_mend_empty_package_uris``), and
    a ``<mimic>`` on a fixed URDF joint is dropped.
    ``collision_geometry=False`` drops the links' ``<collision>`` elements (``without_collision_geometry``)."""
    try:
        root = ET.fromstring(path.read_text())
    except (OSError, ET.ParseError) as e:
        raise ModelError(f"model: {path} is not a readable URDF/SDF file: {e}") from None
    kind = "sdf" if path.suffix.lower() == ".sdf" else "urdf"
    notes = check_inertias(root, kind)
    check_tree(root, kind)
    directory = path.parent
    welded = set(description.weld_joints)
    if not collision_geometry:
        _drop_collision_elements(root)
    else:
        _collision_from_visual(root, kind, notes)
    if kind == "urdf":
        _rename_redefined_materials(root, notes)
        _drop_undefined_material_references(root, notes)
        _drop_dangling_transmissions(root, notes)
    _mend_empty_package_uris(root, kind, notes)
    for link in root.iter("link"):  # a URDF mesh names its file in an attribute, an SDF one in <uri>
        for role in ("collision", "visual"):
            for element in link.findall(role):
                for mesh in element.iter("mesh"):
                    node = mesh if kind == "urdf" else mesh.find("uri")
                    if node is None:
                        continue
                    uri = node.get("filename", "") if kind == "urdf" else (node.text or "").strip()
                    file = resolve_uri(uri, package_map, directory, f"link {link.get('name')!r}")
                    absolute = _file_uri(convex_hull_ready_mesh(file, f"link {link.get('name')!r}")
                                         if role == "collision" else file)
                    if kind == "urdf":
                        node.set("filename", absolute)
                    else:
                        node.text = absolute
    if kind == "urdf":
        fixed_mimics = []
        for joint in root.iter("joint"):
            if joint.get("type") == "floating":  # Drake drops it, leaving a second free body
                if joint.get("name") not in welded:
                    raise ModelError(f"robot.weld_joints: joint {joint.get('name')!r} is a floating joint inside "
                                     "the arm; the observers support one free-floating base and revolute joints: "
                                     "list it under robot.weld_joints to lock it")
                joint.set("type", "fixed")
            mimic = joint.find("mimic")
            if mimic is not None and joint.get("name") in welded:
                joint.remove(mimic)
            elif mimic is not None and joint.get("type") == "fixed":
                joint.remove(mimic)  # Drake refuses a mimic on a joint with no degree of freedom
                fixed_mimics.append(joint.get("name"))
            for tag in ROS_ONLY_JOINT_TAGS:  # Drake would warn once per joint that it ignores them
                for element in joint.findall(tag):
                    joint.remove(element)
        if fixed_mimics:
            notes.append("fixed joints with a <mimic> tag (Drake refuses a mimic on a joint that cannot move): "
                         "the tag dropped on " + ", ".join(repr(n) for n in fixed_mimics))
    else:
        for joint in root.iter("joint"):
            if joint.get("name") in welded:
                for axis in joint.findall("axis"):
                    for mimic in axis.findall("mimic"):
                        axis.remove(mimic)
                for mimic in joint.findall("{drake}mimic") + joint.findall("drake:mimic"):
                    joint.remove(mimic)
    return ET.tostring(root, encoding="unicode"), kind, notes


def _collision_from_visual(root, kind: str, notes: list) -> None:
    """Give a link that has visual geometry but no collision geometry its visual shapes (pose and
    geometry) as collision shapes: without them, contacts on it could not be isolated (its surface
    is unknown) and Drake's contact solver would let objects pass through it. A mesh collides as
    its convex hull in Drake's point contact, and the isolation's surface follows it."""
    mended = []
    for link in root.iter("link"):
        visuals = link.findall("visual")
        if not visuals or link.findall("collision"):
            continue
        for k, visual in enumerate(visuals):
            geometry = visual.find("geometry")
            if geometry is None:
                continue
            collision = ET.SubElement(link, "collision")
            if kind == "sdf":
                collision.set("name", f"{visual.get('name') or 'visual'}_as_collision_{k}")
            pose = visual.find("origin" if kind == "urdf" else "pose")
            if pose is not None:
                collision.append(copy.deepcopy(pose))
            collision.append(copy.deepcopy(geometry))
        mended.append(link.get("name"))
    if mended:
        notes.append("no collision geometry on " + ", ".join(repr(n) for n in mended) + ": their visual shapes "
                     "stand in (meshes as their convex hulls), so contacts there can be isolated and objects "
                     "collide with them")


def _rename_redefined_materials(root, notes: list) -> None:
    """A URDF material defined a second time with another colour or texture (Drake refuses the
    file: "Material ... was previously defined") gets a name of its own, ``NAME__2`` and on; a
    reference by name keeps the first definition. First as Drake reads them: the ``<robot>``'s own
    materials before the links' (talos_full_v2.urdf defines 'DarkGrey' in a link and again, in
    another grey, at its end, and refers to it before both)."""
    first, count = {}, {}
    renamed = []
    for material in _materials_in_drake_order(root):
        name = material.get("name", "")
        color, texture = material.find("color"), material.find("texture")
        if not name or (color is None and texture is None):  # unnamed, or a reference
            continue
        key = (color.get("rgba") if color is not None else None, texture.get("filename") if texture is not None else None)
        if name not in first:
            first[name] = key
        elif key != first[name]:
            count[name] = count.get(name, 1) + 1
            material.set("name", f"{name}__{count[name]}")
            renamed.append(name)
    if renamed:
        notes.append("materials defined again with another colour, renamed: "
                     + ", ".join(f"{n!r} ({renamed.count(n)}x)" for n in dict.fromkeys(renamed)))


def _materials_in_drake_order(root):
    """A URDF's ``<material>`` elements in the order Drake's parser reads them: the ``<robot>``'s own
    first, then those of the links' visuals in document order."""
    top = root.findall("material")
    return top + [m for link in root.iter("link") for visual in link.findall("visual") for m in visual.findall("material")]


def _drop_undefined_material_references(root, notes: list) -> None:
    """A URDF visual's reference to a material not yet defined with a colour or texture where Drake
    reads it (Drake refuses the file: "Material ... not previously defined, but has no color or
    texture information"): defined later in a link, the reference gets that definition's colour;
    defined nowhere (talos_reduced_corrected.urdf's 'FlatBlack'), it is dropped and the visual gets
    Drake's default colour. Visual only; no dynamics change."""
    materials = _materials_in_drake_order(root)

    def defines(m):
        return m.get("name") and (m.find("color") is not None or m.find("texture") is not None)

    definition = {}
    for material in materials:
        if defines(material):
            definition.setdefault(material.get("name"), material)
    seen, copied, dropped = set(), [], []
    for material in materials:
        name = material.get("name", "")
        if defines(material):
            seen.add(name)
        elif name and name not in seen:
            if name in definition:
                for child in definition[name]:
                    material.append(copy.deepcopy(child))
                seen.add(name)
                copied.append(name)
            else:
                dropped.append(name)
    for link in root.iter("link"):
        for visual in link.findall("visual"):
            for material in visual.findall("material"):
                if material.get("name", "") in dropped and not defines(material):
                    visual.remove(material)
    if copied:
        notes.append("materials referred to before their definition, given its colour: "
                     + ", ".join(f"{n!r} ({copied.count(n)}x)" for n in dict.fromkeys(copied)))
    if dropped:
        notes.append("materials referred to but never defined with a colour, dropped (Drake's default colour): "
                     + ", ".join(f"{n!r} ({dropped.count(n)}x)" for n in dict.fromkeys(dropped)))


def _drop_dangling_transmissions(root, notes: list) -> None:
    """A URDF ``<transmission>`` naming a joint that the file does not have (talos_left_arm.urdf keeps
    the transmission of the torso-side joint it cut off) is dropped: Drake refuses the file
    ("Transmission specifies joint ... which does not exist")."""
    joints = {j.get("name") for j in root.findall("joint")}
    dropped = []
    for transmission in root.findall("transmission"):
        named = [j.get("name") for j in transmission.findall("joint")]
        if named and any(n not in joints for n in named):
            root.remove(transmission)
            dropped.append(f"{transmission.get('name', '?')} (joint {', '.join(n for n in named if n not in joints)})")
    if dropped:
        notes.append("transmissions of joints the file does not have, dropped: " + ", ".join(dropped))


def _mend_empty_package_uris(root, kind: str, notes: list) -> None:
    """A mesh URI ``package:///NAME/rest`` (three slashes: an empty package name, then the package
    as the first folder) is read as ``package://NAME/rest``, what it evidently means; it then
    resolves (and is checked) like any package URI."""
    mended = []
    for link in root.iter("link"):
        for mesh in link.iter("mesh"):
            node = mesh if kind == "urdf" else mesh.find("uri")
            if node is None:
                continue
            uri = node.get("filename", "") if kind == "urdf" else (node.text or "").strip()
            if uri.startswith("package:///") and len(uri) > len("package:///"):
                fixed = "package://" + uri[len("package:///"):]
                if kind == "urdf":
                    node.set("filename", fixed)
                else:
                    node.text = fixed
                mended.append(uri)
    if mended:
        packages = sorted({u[len("package:///"):].partition("/")[0] for u in mended})
        notes.append(f"{len(mended)} mesh URIs with an empty package name (package:///{packages[0]}/...) read as "
                     + ", ".join(f"package://{p}/..." for p in packages))


def _number(text, what: str, link: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        raise ModelError(f"model: link {link!r} has {what} {text!r}, which is not a number") from None


MEND_INERTIA_RELATIVE = 0.1  # of the largest principal moment: a mend that moves no moment more is the file's rounding
MEND_INERTIA_ABSOLUTE = 1e-5  # kg m^2: or less than this, negligible on any link


def check_inertias(root, kind: str) -> list:
    """Refuse a link whose ``<inertial>`` no rigid body can have: a negative or non-finite mass,
    or a rotational inertia that is not positive semi-definite or breaks the triangle inequality
    of principal moments by more than vendor files' rounding. Drake's parser only warns about them
    and goes on with other values (a negative mass became 1 kg), so the run would not be the model
    the file states. A small violation (each principal moment moved by at most
    ``MEND_INERTIA_RELATIVE`` of the largest, or ``MEND_INERTIA_ABSOLUTE``: zeros printed as
    -2e-22, a moment 0.2 % over the sum of the others) is mended to the nearest valid moments, in
    the file's own axes, with a note; the notes are returned."""
    notes = []
    for link in root.iter("link"):
        name = link.get("name", "?")
        inertial = link.find("inertial")
        if inertial is None:
            continue
        mass_node = inertial.find("mass")
        if mass_node is not None:
            mass = _number(mass_node.get("value") if kind == "urdf" else mass_node.text, "mass", name)
            if not (math.isfinite(mass) and mass >= 0):
                raise ModelError(f"model: link {name!r} has mass {mass:g} kg; a mass must be a finite "
                                 f"number >= 0 (kg)")
        node = inertial.find("inertia")
        if node is None:
            continue
        keys = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
        raw = {k: node.get(k, "0") if kind == "urdf" else node.findtext(k, "0") for k in keys}
        ixx, iyy, izz, ixy, ixz, iyz = (_number(raw[k], f"inertia {k}", name) for k in keys)
        I = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        if not np.all(np.isfinite(I)):
            raise ModelError(f"model: link {name!r} has an inertia that is not finite: {raw}")
        moments, axes = np.linalg.eigh(I)
        tol = 1e-9 * max(1.0, float(np.abs(moments).max()))  # rounding in the file's digits
        a, b, c = moments
        if a >= -tol and a + b >= c - tol:
            continue
        valid = _nearest_valid_moments(moments)
        change = float(np.max(np.abs(valid - moments)))
        if change > max(MEND_INERTIA_RELATIVE * abs(c), MEND_INERTIA_ABSOLUTE):
            raise ModelError(f"model: link {name!r} has an inertia no rigid body can have: principal moments "
                             f"{a:g}, {b:g}, {c:g} kg m^2 must be >= 0 and each at most the sum of the other two "
                             f"(the nearest valid, {valid[0]:g}, {valid[1]:g}, {valid[2]:g}, is too far to be rounding)")
        J = axes @ np.diag(valid) @ axes.T
        for key, value in zip(keys, (J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2])):
            if kind == "urdf":
                node.set(key, f"{value:.17g}")
            else:
                element = node.find(key) if node.find(key) is not None else ET.SubElement(node, key)
                element.text = f"{value:.17g}"
        notes.append(f"link {name!r}: inertia mended to the nearest a rigid body can have (principal moments "
                     f"{a:.3g}, {b:.3g}, {c:.3g} -> {valid[0]:.3g}, {valid[1]:.3g}, {valid[2]:.3g} kg m^2)")
    return notes


def _nearest_valid_moments(moments: np.ndarray) -> np.ndarray:
    """Sorted principal moments made >= 0, then, where the largest exceeds the sum of the other two
    by ``d``, the two raised and the largest lowered by ``d / 3`` each: the closest set (in the
    largest change) with each at most the sum of the others."""
    m = np.maximum(np.sort(moments), 0.0)
    deficit = m[2] - m[0] - m[1]
    if deficit > 0:
        m += np.array([1.0, 1.0, -1.0]) * deficit / 3
    return m


def check_tree(root, kind: str) -> None:
    """Refuse joints that close a kinematic loop: a link that is the child of two joints, or a
    chain of parents that comes back to itself. Drake's plant fails on them when it is
    finalized, with a message that names neither the joint nor the file."""
    links = {link.get("name") for link in root.iter("link")}
    parent_joint, parent_link = {}, {}
    for joint in root.iter("joint"):
        if kind == "urdf":
            parent = (joint.find("parent").get("link") if joint.find("parent") is not None else None)
            child = (joint.find("child").get("link") if joint.find("child") is not None else None)
        else:
            parent, child = joint.findtext("parent", "").strip(), joint.findtext("child", "").strip()
        if child not in links:  # a frame, or a mistake Drake's parser names itself
            continue
        name = joint.get("name", "?")
        if child in parent_joint:
            raise ModelError(f"model: joint {name!r} closes a kinematic loop: link {child!r} is already the child "
                             f"of joint {parent_joint[child]!r}; the observers and Drake's plant need a tree of "
                             f"joints (remove one of the two joints from the file)")
        parent_joint[child], parent_link[child] = name, parent
    for start in parent_link:
        seen, link = [start], parent_link[start]
        while link in parent_link:
            if link in seen:
                raise ModelError(f"model: joints {', '.join(repr(parent_joint[l]) for l in seen)} close a kinematic "
                                 f"loop (each link is the parent of the next); the observers and Drake's plant need "
                                 f"a tree of joints")
            seen.append(link)
            link = parent_link[link]


def without_collision_geometry(text: str) -> str:
    """A URDF or SDF model ``text`` without its links' ``<collision>`` elements.

    Its ``<visual>`` elements stay: the robot is drawn as before, but a plant
    parsed from it has no collision geometry, so the continuous plant makes no
    contact query at its integrator stages (``MultibodyPlant`` skips the query
    when it has no collision geometry at all). For a diagram with nothing for
    Drake's contact solver to touch (``diagrams.systems.robot.add_orbital_plant``).
    """
    root = ET.fromstring(text)
    _drop_collision_elements(root)
    return ET.tostring(root, encoding="unicode")


def _drop_collision_elements(root) -> None:
    for link in root.iter("link"):  # the same element in URDF and SDF
        for element in link.findall("collision"):
            link.remove(element)


def _file_uri(path: Path) -> str:
    return "file://" + str(path)  # Drake takes only URIs in a model parsed from a string


def effort_limits_in_text(text: str, kind: str) -> dict:
    """``{joint: effort limit}`` (N m) that the model file states (URDF ``<limit effort>``, SDF
    ``<axis><limit><effort>``); Drake applies them only to joints with a transmission."""
    out = {}
    for joint in ET.fromstring(text).iter("joint"):
        limit = joint.find("limit") if kind == "urdf" else joint.find("axis/limit")
        value = None if limit is None else (limit.get("effort") if kind == "urdf" else limit.findtext("effort"))
        try:
            effort = float(value)
        except (TypeError, ValueError):
            continue
        if effort > 0:  # URDF's 0 and SDF's -1 mean no limit
            out[joint.get("name")] = effort
    return out


def mimic_joints(text: str) -> dict:
    """``{joint: the joint it mimics}`` of a model text."""
    root = ET.fromstring(text)
    out = {}
    for joint in root.iter("joint"):
        for mimic in list(joint.iter("mimic")) + list(joint.iter("{drake}mimic")):
            out[joint.get("name")] = mimic.get("joint") or mimic.findtext("joint", "") or "?"
    return out


# -- the plant ------------------------------------------------------------------------------

def add_robot_from_file(plant, description: RobotDescription, collision_geometry: bool = True):
    """Parse ``description`` (a model file) into ``plant`` (not finalized) and make it a
    free-floating revolute tree; returns ``(instance, base body, joints, ee frame, notes)``.
    ``collision_geometry=False``: without the links' collision elements (``without_collision_geometry``)."""
    from pydrake.multibody.parsing import Parser

    parser = Parser(plant)
    path = populate_package_map(parser.package_map(), description)
    from models.directives import directives_text, is_directives

    if is_directives(path):
        text, kind, loader_notes = directives_text(
            path, description.weld_joints,
            lambda file, welds: model_text(file, RobotDescription(model=str(file), weld_joints=welds),
                                           parser.package_map(), collision_geometry),
            lambda uri, where: resolve_uri(uri, parser.package_map(), path.parent, where, key="model"))
    else:
        text, kind, loader_notes = model_text(path, description, parser.package_map(), collision_geometry)
    try:
        instances = parser.AddModelsFromString(text, kind)
    except Exception as e:  # Drake's parser raises RuntimeError with its own message
        raise ModelError(f"model: Drake cannot parse {description.model}: {e}") from None
    if len(instances) != 1:
        raise ModelError(f"model: {description.model} holds {len(instances)} models; give a file with one")
    (instance,) = instances
    notes = list(loader_notes)
    _remove_world_welds(plant, instance, notes)
    for name in description.weld_joints:
        if not plant.HasJointNamed(name, instance):
            raise ModelError(f"robot.weld_joints: no joint {name!r} in {description.label}; joints: "
                             + ", ".join(plant.get_joint(j).name() for j in plant.GetJointIndices(instance)))
    if plant.num_constraints():  # before welding: Drake removes no joint from a plant with constraints
        mimics = mimic_joints(text)
        named = ", ".join(f"{j} mimics {m}" for j, m in mimics.items()) or "a constraint of the model"
        raise ModelError(f"robot.weld_joints: {named}; a coupler constraint closes a kinematic loop, which the "
                         "observers do not support: list those joints under robot.weld_joints")
    _weld_joints(plant, instance, description, notes)
    base = _base_body(plant, instance, description, notes)
    joints = _revolute_joints(plant, instance, base)
    _remove_damping(joints, notes)
    _actuate_in_order(plant, instance, joints, effort_limits_in_text(text, kind), notes)
    ee = _end_effector_frame(plant, instance, description, joints, notes)
    limits = [f"{j.name()} {a:g}" for j, a in zip(joints, _effort_limits(plant, joints)) if math.isfinite(a)]
    if limits:
        notes.append("effort limits (N m): " + ", ".join(limits) + "; the torque sensors measure the "
                     "torque the plant applies, and a run reports when a limit clamps it")
    return instance, base, tuple(joints), ee, tuple(notes)


def _remove_world_welds(plant, instance, notes) -> None:
    world = plant.world_body()
    for index in list(plant.GetJointIndices(instance)):
        joint = plant.get_joint(index)
        if joint.parent_body().index() == world.index() and joint.type_name() == "weld":
            name, child = joint.name(), joint.child_body().name()
            plant.RemoveJoint(joint)  # `joint` is gone: do not touch it again
            notes.append(f"removed joint {name!r}, which welded {child!r} to the world: a free-floating "
                         "robot has no world to hold on to")


def _locked_pose(joint):
    """``X_FM`` of a revolute or prismatic joint at its default position (welds are skipped)."""
    from pydrake.common.eigen_geometry import AngleAxis
    from pydrake.math import RigidTransform, RotationMatrix

    (q,) = joint.default_positions()
    if joint.type_name() == "revolute":
        return RigidTransform(RotationMatrix(AngleAxis(q, joint.revolute_axis())), np.zeros(3))
    if joint.type_name() == "prismatic":
        return RigidTransform(np.asarray(joint.translation_axis()) * q)
    raise ModelError(f"robot.weld_joints: joint {joint.name()!r} is a {joint.type_name()} joint; only "
                     "revolute, prismatic and (already) fixed joints can be welded")


def _weld_joints(plant, instance, description, notes) -> None:
    for name in description.weld_joints:
        joint = plant.GetJointByName(name, instance)
        if joint.type_name() == "weld":
            continue
        X_FM, kind = _locked_pose(joint), joint.type_name()
        parent, child = joint.frame_on_parent(), joint.frame_on_child()
        for actuator in _actuators(plant, instance):
            if actuator.joint().index() == joint.index():
                plant.RemoveJointActuator(actuator)
        plant.RemoveJoint(joint)  # `joint` is gone: do not touch it again
        plant.WeldFrames(parent, child, X_FM)
        notes.append(f"welded joint {name!r} ({kind}) at its default position")


def _base_body(plant, instance, description, notes):
    """The free base: the bus of ``mount``, ``base_body``, or the model's one root body."""
    bodies = [plant.get_body(b) for b in plant.GetBodyIndices(instance)]
    has_parent = {plant.get_joint(j).child_body().index() for j in plant.GetJointIndices(instance)}
    roots = [b for b in bodies if b.index() not in has_parent]
    names = ", ".join(b.name() for b in bodies)
    mount = description.mount
    if mount is not None and not mount.arm_root:
        from models.directives import ROOT_LINK, is_directives

        if is_directives(description.model):  # the composed robot's root
            mount = dataclasses.replace(mount, arm_root=ROOT_LINK)
    if mount is not None:
        if description.base_body:
            raise ModelError("robot.base_body: give either mount (the arm goes on a bus) or base_body "
                             "(the model's own base), not both")
        if not plant.HasBodyNamed(mount.arm_root, instance):
            raise ModelError(f"robot.mount.arm_root: no body {mount.arm_root!r} in {description.label}; bodies: {names}")
        root = plant.GetBodyByName(mount.arm_root, instance)
        if root.index() not in {b.index() for b in roots}:
            raise ModelError(f"robot.mount.arm_root: {mount.arm_root!r} has a parent joint; the arm's root is "
                             f"one of: {', '.join(b.name() for b in roots)}")
        if plant.HasBodyNamed("bus", instance):
            raise ModelError(f"robot.mount: {description.label} already has a body named 'bus'; use base_body")
        return _add_bus(plant, instance, root, mount, notes)
    if description.base_body:
        if not plant.HasBodyNamed(description.base_body, instance):
            raise ModelError(f"robot.base_body: no body {description.base_body!r} in {description.label}; "
                             f"bodies: {names}")
        base = plant.GetBodyByName(description.base_body, instance)
        if base.index() not in {b.index() for b in roots}:
            raise ModelError(f"robot.base_body: {base.name()!r} has a parent joint, so it cannot float; "
                             f"bodies without a parent: {', '.join(b.name() for b in roots)}")
        others = [b.name() for b in roots if b.index() != base.index()]
        if others:
            raise ModelError(f"robot.base_body: the model has other free bodies ({', '.join(others)}); "
                             "one free-floating tree is supported")
        return base
    if len(roots) != 1:
        raise ModelError(f"robot.base_body: {description.label} has {len(roots)} bodies without a parent "
                         f"({', '.join(b.name() for b in roots)}); name the free base as robot.base_body, "
                         "or put the arm on a bus with robot.mount")
    notes.append(f"free-floating base: {roots[0].name()!r} (the model's root body)")
    return roots[0]


def _add_bus(plant, instance, root, mount: Mount, notes):
    from pydrake.geometry import Box
    from pydrake.math import RigidTransform, RollPitchYaw
    from pydrake.multibody.plant import CoulombFriction
    from pydrake.multibody.tree import RotationalInertia, SpatialInertia

    where = "robot.mount"
    if not (mount.mass > 0 and math.isfinite(mount.mass)):
        raise ModelError(f"{where}.mass: must be a positive number (kg), got {mount.mass!r}")
    for key in ("inertia_diagonal", "size", "xyz", "rpy_deg"):
        value = getattr(mount, key)
        if len(value) != 3 or not all(math.isfinite(v) for v in value):
            raise ModelError(f"{where}.{key}: expected 3 finite numbers, got {list(value)!r}")
    Ixx, Iyy, Izz = mount.inertia_diagonal
    if not (min(Ixx, Iyy, Izz) > 0 and Ixx + Iyy >= Izz and Iyy + Izz >= Ixx and Izz + Ixx >= Iyy):
        raise ModelError(f"{where}.inertia_diagonal: must be positive and satisfy the triangle inequality "
                         f"(a rigid body's principal moments), got {list(mount.inertia_diagonal)!r}")
    if min(mount.size) <= 0:
        raise ModelError(f"{where}.size: must be positive (m), got {list(mount.size)!r}")
    M = SpatialInertia.MakeFromCentralInertia(mount.mass, np.zeros(3), RotationalInertia(Ixx, Iyy, Izz))
    bus = plant.AddRigidBody("bus", instance, M)
    if plant.geometry_source_is_registered():
        box = Box(*mount.size)
        plant.RegisterCollisionGeometry(bus, RigidTransform(), box, "bus_collision", CoulombFriction(0.5, 0.5))
        plant.RegisterVisualGeometry(bus, RigidTransform(), box, "bus_visual", [0.8, 0.8, 0.85, 1.0])
    X_BusRoot = RigidTransform(RollPitchYaw(np.radians(mount.rpy_deg)), np.asarray(mount.xyz, float))
    plant.WeldFrames(bus.body_frame(), root.body_frame(), X_BusRoot)
    notes.append(f"mounted {root.name()!r} on a {mount.mass:g} kg bus (the free-floating base) at "
                 f"xyz {list(mount.xyz)} m, rpy {list(mount.rpy_deg)} deg")
    return bus


def _revolute_joints(plant, instance, base):
    """The revolute joints in declaration order (the observers' order); anything else
    that moves is refused."""
    from pydrake.multibody.tree import RevoluteJoint

    joints = []
    for index in plant.GetJointIndices(instance):
        joint = plant.get_joint(index)
        if isinstance(joint, RevoluteJoint):
            joints.append(joint)
        elif joint.num_velocities() > 0:
            kind = "a floating joint inside the arm" if "floating" in joint.type_name() else \
                f"a {joint.type_name()} joint"
            raise ModelError(f"robot.weld_joints: joint {joint.name()!r} is {kind}; the observers support "
                             "free-floating trees of revolute joints only: list it under robot.weld_joints "
                             "to lock it")
    if not joints:
        raise ModelError(f"model: {plant.GetModelInstanceName(instance)!r} has no revolute joints")
    return joints


def _remove_damping(joints, notes) -> None:
    damped = [f"{j.name()} {j.default_damping():g}" for j in joints if j.default_damping() != 0.0]
    for joint in joints:
        joint.set_default_damping(0.0)
    if damped:
        notes.append("removed viscous joint damping (N m s/rad): " + ", ".join(damped)
                     + "; the observers' model has no joint friction")


def _actuators(plant, instance):
    """The actuators of the instance's joints (``GetJointActuatorIndices(instance)`` lists none
    before ``Finalize``)."""
    actuators = (plant.get_joint_actuator(a) for a in plant.GetJointActuatorIndices())
    return [a for a in actuators if a.joint().model_instance() == instance]


def _effort_limits(plant, joints):
    limits = {plant.get_joint_actuator(a).joint().index(): plant.get_joint_actuator(a).effort_limit()
              for a in plant.GetJointActuatorIndices()}
    return [limits.get(j.index(), math.inf) for j in joints]


def _actuate_in_order(plant, instance, joints, stated_limits: dict, notes) -> None:
    """One actuator per joint, in joint order (the actuation input port's order), with the
    model's effort limits (the file's ``stated_limits`` where Drake made no actuator)."""
    limits = [limit if math.isfinite(limit) else stated_limits.get(j.name(), math.inf)
              for j, limit in zip(joints, _effort_limits(plant, joints))]
    actuators = _actuators(plant, instance)
    if [a.joint().index() for a in actuators] == [j.index() for j in joints]:
        return
    had = {a.joint().index() for a in actuators}
    for actuator in actuators:
        plant.RemoveJointActuator(actuator)
    for joint, limit in zip(joints, limits):
        plant.AddJointActuator(f"{joint.name()}_actuator", joint, limit)
    missing = [j.name() for j in joints if j.index() not in had]
    if missing:
        notes.append("added actuators for " + ", ".join(missing))


def _end_effector_frame(plant, instance, description, joints, notes):
    name = description.end_effector_frame
    if name:
        if not plant.HasFrameNamed(name, instance):
            frames = sorted({plant.get_frame(f).name() for f in plant.GetFrameIndices(instance)})
            raise ModelError(f"robot.end_effector_frame: no frame or body {name!r} in {description.label}; "
                             f"frames: {', '.join(frames)}")
        return plant.GetFrameByName(name, instance)
    if plant.HasFrameNamed("ee", instance):
        return plant.GetFrameByName("ee", instance)
    frame = joints[-1].child_body().body_frame()
    notes.append(f"end_effector_frame not given: using {frame.name()!r}, the last link's body frame")
    return frame
