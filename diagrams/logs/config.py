"""The scenario's optional ``recorded_log`` node: MCAP topic names and the messy-log limits.

::

    recorded_log:
      topics: {joint_states: /joint_states, imu: /imu, star_tracker: /star_tracker/pose,
               camera: /camera/target_pose, base_command: /base/wrench_command,
               base_pose: /base/pose, base_twist: /base/twist}
      max_held_samples: 10        # consecutive missing samples of a channel held before refusing
      max_jitter_fraction: 0.25   # stamp jitter RMS, as a fraction of the period, before refusing

Embedded in ``Scenario`` as ``recorded_log`` (None: these defaults). The policies are in
``diagrams.logs.policies``.
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass
class LogTopicsConfig:
    """ROS 2 topic of each message a recorded MCAP log holds (``diagrams.logs.mcap_format``)."""

    joint_states: str = "/joint_states"  # sensor_msgs/JointState: position, velocity, effort
    imu: str = "/imu"  # sensor_msgs/Imu: angular_velocity (gyro), linear_acceleration
    star_tracker: str = "/star_tracker/pose"  # geometry_msgs/PoseStamped: orientation R_WB
    camera: str = "/camera/target_pose"  # geometry_msgs/PoseStamped: position p_bt in B
    base_command: str = "/base/wrench_command"  # geometry_msgs/WrenchStamped: base force, moment in B
    base_pose: str = "/base/pose"  # geometry_msgs/PoseStamped: base position in W, attitude (truth sources)
    base_twist: str = "/base/twist"  # geometry_msgs/TwistStamped: base linear velocity in B (truth source)


@dataclasses.dataclass
class RecordedLogConfig:
    topics: LogTopicsConfig = dataclasses.field(default_factory=LogTopicsConfig)
    max_held_samples: int = 10
    max_jitter_fraction: float = 0.25
