"""A log file's channels checked against the scenario's (``diagrams.logs.channels``)."""

from __future__ import annotations

from diagrams.logs.channels import LogError, MeasurementLog, check_components


def select_channels(path: str, raw: dict, metadata: dict, channels: list) -> MeasurementLog:
    """The ``channels`` of ``raw`` (``{name: (components, units or None, ChannelSamples)}``):
    each present (else refused, naming it and what reads it), with the robot's components in
    its order and its units (``check_components``)."""
    initial = {key.split(".", 1)[1]: value for key, value in metadata.items() if key.startswith("initial.")}
    metadata = {key: value for key, value in metadata.items() if not key.startswith("initial.")}
    out = {}
    for c in channels:
        if c.name not in raw:
            raise LogError(f"{c.name}: missing from the log {path} at every time (the scenario reads it; "
                           f"components {', '.join(c.components)} [{c.unit}])")
        components, units, samples = raw[c.name]
        check_components(c, components, units if units is not None and any(u is not None for u in units) else None,
                         f"the log {path}")
        out[c.name] = samples
    for name, value in initial.items():
        size = next((c.size for c in channels if c.name == name), None)
        if size is not None and len(value) != size:
            raise LogError(f"{name}: the log's initial sample has {len(value)} values, the channel {size}")
    return MeasurementLog(path, out, metadata, initial)
