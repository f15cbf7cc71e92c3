"""The channels a scenario's observer stack reads from a log, and a log as read from a file.

A channel is one sampled signal (``Channel``): its name, components, unit and nominal period
(the scenario's sample period, or the star tracker's and camera's own rate). Which channels a
scenario needs follows from its measurement chain (``expected_channels``):

========================  =====================  ==========  =========================================
channel                   components             unit        when
========================  =====================  ==========  =========================================
``joint_positions``       the robot's joints     rad         always (joint encoders)
``joint_velocities``      the robot's joints     rad/s       always (joint rate sensors)
``joint_torques``         the robot's joints     N m         always (joint torque sensors)
``gyro``                  x y z (B)              rad/s       always
``base_force``            x y z (B)              N           always (the base controller's command)
``base_moment``           x y z (B)              N m         always (the base controller's command)
``accelerometer``         x y z (B)              m/s^2       ``base_velocity: kalman``
``camera``                x y z (B)              m           ``base_velocity: kalman`` (its own rate)
``star_tracker``          w x y z                1           ``attitude: mekf`` (its own rate)
``base_attitude``         w x y z                1           ``attitude: truth`` (R_WB)
``base_linear_velocity``  x y z (B)              m/s         ``base_velocity: truth | white_noise``
``base_position``         x y z (W)              m           with an ``isolator`` (world points)
========================  =====================  ==========  =========================================
"""

from __future__ import annotations

import dataclasses

import numpy as np

from diagrams.config.resolve import sample_period, sensor_parameters
from diagrams.config.scenario import ScenarioError

XYZ = ("x", "y", "z")
WXYZ = ("w", "x", "y", "z")
STAMPED = ("star_tracker", "camera")  # channels whose sample time the filters read


class LogError(ScenarioError):
    """A log that cannot be estimated from: one line naming the channel and the time."""


@dataclasses.dataclass(frozen=True)
class Channel:
    name: str
    components: tuple
    unit: str
    period: float  # s, nominal

    @property
    def size(self) -> int:
        return len(self.components)


@dataclasses.dataclass
class ChannelSamples:
    """One channel as a file holds it: ``stamps`` (m, s) and ``values`` (m, size), in file order."""

    stamps: np.ndarray
    values: np.ndarray


@dataclasses.dataclass
class MeasurementLog:
    """A log read from ``path``: ``channels`` by name, ``metadata`` (name -> list of numbers;
    a recorded run's ``attitude_filter_random_start`` and ``velocity_filter_random_start``) and
    ``initial`` (channel -> the value its sensor held before its first update at t = 0: the
    sensors take a sample at initialization and another at t = 0; a recorded run has them,
    a test bed's log need not: its first sample is held from the start)."""

    path: str
    channels: dict
    metadata: dict = dataclasses.field(default_factory=dict)
    initial: dict = dataclasses.field(default_factory=dict)


def expected_channels(scenario, robot) -> list[Channel]:
    """The channels ``scenario``'s observer stack and filters read (module table)."""
    s = scenario
    h = sample_period(s)
    if h <= 0:
        raise ScenarioError("sample_rate: estimating from a log needs a sampled scenario (sample_rate > 0); "
                            "a log's samples are held between their stamps")
    joints = tuple(j.name() for j in robot.joints)
    sensors = sensor_parameters(s)
    out = [Channel("joint_positions", joints, "rad", h), Channel("joint_velocities", joints, "rad/s", h),
           Channel("joint_torques", joints, "N m", h), Channel("gyro", XYZ, "rad/s", h),
           Channel("base_force", XYZ, "N", h), Channel("base_moment", XYZ, "N m", h)]
    if s.base_velocity == "kalman":
        out += [Channel("accelerometer", XYZ, "m/s^2", h), Channel("camera", XYZ, "m", 1.0 / sensors.camera.rate)]
    else:
        out.append(Channel("base_linear_velocity", XYZ, "m/s", h))
    if s.attitude == "mekf":
        out.append(Channel("star_tracker", WXYZ, "1", 1.0 / sensors.star_tracker.rate))
    else:
        out.append(Channel("base_attitude", WXYZ, "1", h))
    if s.isolator is not None:
        out.append(Channel("base_position", XYZ, "m", h))
    return out


def check_components(channel: Channel, found: list, units: list | None, where: str) -> None:
    """``found`` component names (and their ``units``, None: not stated) against ``channel``'s.
    Refused (``LogError``): a count, an order or a unit that does not match, each named."""
    found = list(found)
    if len(found) != channel.size:
        missing = [c for c in channel.components if c not in found]
        extra = [c for c in found if c not in channel.components]
        raise LogError(f"{channel.name}: {where} has {len(found)} components, the robot's has {channel.size} "
                       f"({', '.join(channel.components)})" + (f"; missing {', '.join(missing)}" if missing else "")
                       + (f"; not the robot's: {', '.join(extra)}" if extra else ""))
    if found != list(channel.components):
        k = next(i for i, (a, b) in enumerate(zip(found, channel.components)) if a != b)
        if sorted(found) == sorted(channel.components):
            raise LogError(f"{channel.name}: {where} is in another order than the robot's: its component {k + 1} "
                           f"is {found[k]!r}, the robot's is {channel.components[k]!r} (robot order: "
                           f"{', '.join(channel.components)})")
        raise LogError(f"{channel.name}: {where} component {k + 1} is {found[k]!r}, the robot's is "
                       f"{channel.components[k]!r} (robot order: {', '.join(channel.components)})")
    if units is not None:
        for component, unit in zip(found, units):
            if unit != channel.unit:
                raise LogError(f"{channel.name}.{component}: {where} gives the unit [{unit}], the channel's is "
                               f"[{channel.unit}]")


def check_joint_limits(channel: Channel, samples: ChannelSamples, lower: np.ndarray, upper: np.ndarray) -> None:
    """Joint angles beyond a joint's limits by more than 10 % of its range: a log in other units
    (degrees) or of another robot, refused naming the joint and the time."""
    span = np.where(np.isfinite(upper - lower), upper - lower, np.inf)
    outside = (samples.values < lower - 0.1 * span) | (samples.values > upper + 0.1 * span)
    if outside.any():
        i, j = np.argwhere(outside)[0]
        raise LogError(f"joint_positions.{channel.components[j]}: reads {samples.values[i, j]:g} rad at "
                       f"t = {samples.stamps[i]:.6g} s, outside its limits [{lower[j]:g}, {upper[j]:g}] rad "
                       f"(a log in degrees, or of another robot?)")
