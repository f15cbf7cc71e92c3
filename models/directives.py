"""Several models on one bus from Drake model directives (a ``.dmd.yaml`` file), as one robot.

The observers, estimators and isolator see one free-floating tree (one model instance): the
directives' models are composed into one URDF, each model's links and joints renamed
``NAME/original`` (``add_model``'s ``name``), each ``add_weld`` a fixed joint with its ``X_PC``,
and every weld to ``world`` a fixed joint from a massless root link ``directives_root``, which
``robot.mount`` puts on the bus. The composition is the loader's, so every model file gets what
a single model file gets (absolute mesh paths, mended vendor defects, each with a note).

Supported: ``add_model`` (a URDF file; ``default_joint_positions`` are the scenario's
``initial_joint_positions_deg`` instead) and ``add_weld``. Any other directive, an SDF model, a
model welded to nothing or twice is refused, naming it.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from models.errors import ModelError

ROOT_LINK = "directives_root"  # the composed tree's root: the bus welds here
SEPARATOR = "/"  # NAME/link: Drake's scoped names use "::", which its lookups would read as a model instance


def is_directives(path) -> bool:
    return str(path).lower().endswith(".dmd.yaml")


def _rename(root, prefix: str) -> None:
    """Every link, joint, material and transmission name of a URDF ``root`` (and their references)
    prefixed with ``prefix``."""
    for link in root.findall("link"):
        link.set("name", prefix + link.get("name"))
    for joint in root.iter("joint"):  # joints, and a transmission's <joint> references
        if joint.get("name"):
            joint.set("name", prefix + joint.get("name"))
        for tag in ("parent", "child"):
            element = joint.find(tag)
            if element is not None and element.get("link"):
                element.set("link", prefix + element.get("link"))
        mimic = joint.find("mimic")
        if mimic is not None and mimic.get("joint"):
            mimic.set("joint", prefix + mimic.get("joint"))
    for material in root.iter("material"):
        if material.get("name"):
            material.set("name", prefix + material.get("name"))
    for element in list(root.findall("transmission")) + list(root.iter("actuator")):
        if element.get("name"):
            element.set("name", prefix + element.get("name"))


def _drop_world_link(root, notes: list, name: str) -> None:
    """A URDF's own ``world`` link and the fixed joint to it (a weld to its world, which the
    directives' ``add_weld`` replaces)."""
    links = [link for link in root.findall("link") if link.get("name") == "world"]
    if not links:
        return
    for link in links:
        root.remove(link)
    for joint in root.findall("joint"):
        if joint.find("parent") is not None and joint.find("parent").get("link") == "world":
            root.remove(joint)
    notes.append(f"model {name!r}: its own 'world' link and weld dropped (the directives' add_weld places it)")


def _origin(X) -> ET.Element:
    from pydrake.math import RollPitchYaw

    origin = ET.Element("origin")
    origin.set("xyz", " ".join(f"{v:.17g}" for v in X.translation()))
    origin.set("rpy", " ".join(f"{v:.17g}" for v in RollPitchYaw(X.rotation()).vector()))
    return origin


def directives_text(path: Path, weld_joints, load_model, resolve) -> tuple[str, str, list]:
    """``(urdf text, "urdf", notes)``: the directives file ``path`` composed into one robot (module
    doc). ``weld_joints``: the scenario's, by their composed names; ``load_model(file, welds)``:
    the loader's ``(text, kind, notes)`` of one model file with its own joints ``welds`` welded;
    ``resolve(uri, where)``: the file a model URI names."""
    from pydrake.multibody.parsing import LoadModelDirectives

    try:
        directives = LoadModelDirectives(str(path)).directives
    except Exception as e:  # Drake's YAML reader raises RuntimeError naming the field
        raise ModelError(f"model: {path.name} is not a readable model directives file: {e}") from None
    composed = ET.Element("robot", name=path.name[: -len(".dmd.yaml")])
    ET.SubElement(composed, "link", name=ROOT_LINK)
    notes, models, roots, welded = [], {}, {}, {}
    for k, d in enumerate(directives):
        where = f"model: {path.name}, directive {k + 1}"
        if d.add_model is not None:
            name, uri = d.add_model.name, d.add_model.file
            if not name or SEPARATOR in name or name in models:
                raise ModelError(f"{where}: add_model needs a name of its own without '{SEPARATOR}', got {name!r}")
            file = resolve(uri, f"add_model {name!r}")
            if file.suffix.lower() != ".urdf":
                raise ModelError(f"{where}: add_model {name!r}: {file.name} is not a URDF file (the models of a "
                                 "directives file are composed as URDF)")
            # The scenario's weld_joints of this model, by their names in its file (its mimic tags go)
            welds = tuple(j[len(name) + 1:] for j in weld_joints if j.startswith(name + SEPARATOR))
            text, _, model_notes = load_model(file, welds)
            notes += [f"model {name!r}: {n}" for n in model_notes]
            root = ET.fromstring(text)
            _drop_world_link(root, notes, name)
            children = {j.find("child").get("link") for j in root.findall("joint") if j.find("child") is not None}
            tree_roots = [link.get("name") for link in root.findall("link") if link.get("name") not in children]
            _rename(root, name + SEPARATOR)
            models[name] = root
            roots[name] = [name + SEPARATOR + r for r in tree_roots]
            for element in root:
                if element.tag in ("link", "joint", "material", "transmission"):
                    composed.append(element)
        elif d.add_weld is not None:
            parent, child = d.add_weld.parent, d.add_weld.child
            X = d.add_weld.X_PC.GetDeterministicValue() if d.add_weld.X_PC is not None else None

            def link(scoped, role):
                if scoped == "world":
                    return ROOT_LINK
                model, _, body = scoped.partition("::")
                if model not in models or not body:
                    raise ModelError(f"{where}: add_weld {role} {scoped!r}: give 'world' or MODEL::LINK of a model "
                                     f"added before; models: {', '.join(models) or '(none)'}")
                name = model + SEPARATOR + body
                if name not in {e.get("name") for e in models[model].findall("link")}:
                    raise ModelError(f"{where}: add_weld {role} {scoped!r}: model {model!r} has no link {body!r}")
                return name

            parent_link, child_link = link(parent, "parent"), link(child, "child")
            if child_link == ROOT_LINK or child_link in welded:
                raise ModelError(f"{where}: add_weld child {child!r} is welded twice (or is the world)")
            model = child.partition("::")[0]
            if child_link not in roots[model]:  # a link with a parent joint: the weld would close a loop
                raise ModelError(f"{where}: add_weld child {child!r} has a parent joint in model {model!r}; weld "
                                 f"its root: {', '.join(r.replace(SEPARATOR, '::', 1) for r in roots[model])}")
            welded[child_link] = parent_link
            joint = ET.SubElement(composed, "joint", name=f"weld_{k + 1}", type="fixed")
            if X is not None:
                joint.append(_origin(X))
            ET.SubElement(joint, "parent", link=parent_link)
            ET.SubElement(joint, "child", link=child_link)
        else:
            kind = next((a for a in ("add_model_instance", "add_frame", "add_collision_filter_group", "add_directives")
                         if getattr(d, a, None) is not None), "an empty directive")
            raise ModelError(f"{where}: {kind} is not supported; a directives file of this toolkit has add_model "
                             "and add_weld only")
    if not models:
        raise ModelError(f"model: {path.name} adds no model (add_model)")
    for name, tree_roots in roots.items():
        loose = [r for r in tree_roots if r not in welded]
        if loose:
            raise ModelError(f"model: {path.name}: model {name!r} is welded to nothing: add an add_weld with child "
                             f"{loose[0].replace(SEPARATOR, '::', 1)}")
    notes.append(f"{len(models)} models composed into one robot ({', '.join(models)}): their links and joints are "
                 f"named MODEL{SEPARATOR}NAME, welds to world hang from '{ROOT_LINK}'")
    return ET.tostring(composed, encoding="unicode"), "urdf", notes
