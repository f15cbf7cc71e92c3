"""Loading a scenario: YAML text or a file, checked field by field (``diagrams.config.data``),
built by Drake's public ``yaml_load_typed`` (strict: no key without a schema field) over the
sensor preset's defaults, then checked and resolved once (``diagrams.config.resolve``)."""

from __future__ import annotations

from pathlib import Path

from pydrake.common.yaml import yaml_load_data

from diagrams.config.data import check_data
from diagrams.config.scenario import Scenario, ScenarioError
from diagrams.systems.sensors import SENSOR_PRESETS
from diagrams.config.resolve import resolve_scenario


def read_yaml(filename, data, what: str = "scenario", error=ScenarioError):
    """``(text, parsed data)`` of a YAML file or string; ``error`` if unreadable or not YAML."""
    if (filename is None) == (data is None):
        raise TypeError("give exactly one of filename or data")
    where = str(filename) if filename is not None else "<string>"
    if filename is not None:
        try:
            data = Path(filename).read_text()
        except OSError as e:
            raise error(f"{where}: cannot read the {what} file: {e.strerror}") from None
    try:
        return data, yaml_load_data(data)
    except Exception as e:  # a YAML syntax error
        raise error(f"{where}: not valid YAML: {e}") from None


def load_scenario(filename: str | Path | None = None, *, data: str | None = None) -> Scenario:
    """Load and validate a scenario from a YAML file (or a YAML string)."""
    return scenario_from_data(read_scenario_data(filename, data))


def read_scenario_data(filename: str | Path | None = None, data: str | None = None):
    """The parsed YAML of a scenario file (or string), with the file paths in it (a ``model``
    file, ``robot.package_paths``) made absolute from the file's folder, so the scenario
    means the same from any working directory and on any worker."""
    raw = read_yaml(filename, data)[1]
    if filename is not None:
        anchor_paths(raw, Path(filename).resolve().parent)
    return raw


def anchor_paths(raw, folder: Path) -> None:
    """Make the relative file paths of raw scenario data absolute from ``folder`` (in place)."""
    from models.description import MODEL_FILE_SUFFIXES

    if not isinstance(raw, dict):
        return
    model = raw.get("model")
    if isinstance(model, str) and model.lower().endswith(MODEL_FILE_SUFFIXES) and not model.startswith("package://"):
        raw["model"] = str((folder / model).resolve())
    robot = raw.get("robot")
    if isinstance(robot, dict) and isinstance(robot.get("package_paths"), dict):
        robot["package_paths"] = {k: str((folder / v).resolve()) if isinstance(v, str) else v
                                  for k, v in robot["package_paths"].items()}


def scenario_from_data(raw) -> Scenario:
    """Check and load a scenario from parsed YAML data (what ``load_scenario`` parses).

    ``check_data`` first, for messages that name the field; then Drake's public
    ``yaml_load_typed`` (strict: no YAML key without a schema field) on the
    data written back as text, over defaults that hold the sensor preset.
    The text is JSON (a subset of YAML, and written 10 times faster than
    YAML; YAML when a value is not finite): 4.6 ms per scenario, where
    Drake's private merge of parsed data took 0.5 ms.
    """
    import json

    from pydrake.common.yaml import yaml_dump, yaml_load_typed

    if raw is None:  # an empty document: every field at its default
        raw = {}
    if isinstance(raw, dict) and "integrator" in raw:  # the schema before Drake's SimulatorConfig
        raise ScenarioError(
            "integrator: replaced by simulator, Drake's SimulatorConfig (integration_scheme, max_step_size, "
            "accuracy, use_error_control); e.g. simulator: {integration_scheme: runge_kutta3, "
            "max_step_size: 0.01, accuracy: 1.0e-6}")
    check_data(raw, Scenario, "", ScenarioError)
    preset = raw.get("sensors", "ideal")
    if preset not in SENSOR_PRESETS:
        raise ScenarioError(f"sensors: must be one of {', '.join(SENSOR_PRESETS)}; got {preset!r}")
    # The file's sensor_parameters override the preset field by field.
    defaults = Scenario(sensors=preset, sensor_parameters=SENSOR_PRESETS[preset]())
    try:
        text = json.dumps(raw, allow_nan=False)
    except ValueError:  # inf or nan, which JSON cannot spell
        text = yaml_dump(raw)
    scenario = yaml_load_typed(schema=Scenario, data=text, defaults=defaults,
                               allow_yaml_with_no_schema=False, allow_schema_with_no_yaml=True,
                               retain_map_defaults=True)
    resolve_scenario(scenario)  # checked once; build_diagram reuses the result
    return scenario
