"""Measurement logs as MCAP files of ROS 2 messages, what test beds record.

Read and written with the ``mcap`` and ``mcap-ros2-support`` packages (no ROS installation;
``pip install 'orbital-contact-observers[logs]'``). Topics are the scenario's
``recorded_log.topics`` (``diagrams.logs.config``); the stamp of a sample is its message's
``header.stamp`` (s and ns), and SI units throughout (REP 103):

====================  ===========================  =============================================
topic                 message                      channels
====================  ===========================  =============================================
``joint_states``      sensor_msgs/JointState       ``name`` must be the robot's joints in its
                                                   order; ``position`` -> joint_positions,
                                                   ``velocity`` -> joint_velocities, ``effort`` ->
                                                   joint_torques (an empty array: not sampled)
``imu``               sensor_msgs/Imu              ``angular_velocity`` -> gyro,
                                                   ``linear_acceleration`` -> accelerometer (B)
``star_tracker``      geometry_msgs/PoseStamped    ``pose.orientation`` -> star_tracker (R_WB)
``camera``            geometry_msgs/PoseStamped    ``pose.position`` -> camera (p_bt, in B)
``base_command``      geometry_msgs/WrenchStamped  ``force`` -> base_force, ``torque`` ->
                                                   base_moment (B)
``base_pose``         geometry_msgs/PoseStamped    ``position`` -> base_position (W),
                                                   ``orientation`` -> base_attitude (truth sources)
``base_twist``        geometry_msgs/TwistStamped   ``linear`` -> base_linear_velocity (B)
====================  ===========================  =============================================

A recorded run's filter start draws and initial samples (``diagrams.logs.csv_format``) are
the MCAP metadata record ``orbital_contact``. A
truncated or corrupt file is refused naming the last time read.
"""

from __future__ import annotations

import math

import numpy as np

from diagrams.logs.channels import ChannelSamples, LogError, MeasurementLog
from diagrams.logs.files import atomic_write

EXTRA = "logs"  # pip install 'orbital-contact-observers[logs]'

_HEADER = """
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec"""
_VECTOR3 = """
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z"""
_QUATERNION = """
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1"""
_POINT = """
================================================================================
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z"""
SCHEMAS = {
    "sensor_msgs/msg/JointState": "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
                                  "float64[] effort" + _HEADER,
    "sensor_msgs/msg/Imu": "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\n"
                           "float64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\n"
                           "float64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\n"
                           "float64[9] linear_acceleration_covariance" + _HEADER + _QUATERNION + _VECTOR3,
    "geometry_msgs/msg/PoseStamped": "std_msgs/Header header\ngeometry_msgs/Pose pose" + _HEADER + """
================================================================================
MSG: geometry_msgs/Pose
geometry_msgs/Point position
geometry_msgs/Quaternion orientation""" + _POINT + _QUATERNION,
    "geometry_msgs/msg/WrenchStamped": "std_msgs/Header header\ngeometry_msgs/Wrench wrench" + _HEADER + """
================================================================================
MSG: geometry_msgs/Wrench
geometry_msgs/Vector3 force
geometry_msgs/Vector3 torque""" + _VECTOR3,
    "geometry_msgs/msg/TwistStamped": "std_msgs/Header header\ngeometry_msgs/Twist twist" + _HEADER + """
================================================================================
MSG: geometry_msgs/Twist
geometry_msgs/Vector3 linear
geometry_msgs/Vector3 angular""" + _VECTOR3,
}


def _require():
    try:
        import mcap  # noqa: F401
        import mcap_ros2  # noqa: F401
    except ImportError:
        raise LogError("MCAP logs need the packages mcap and mcap-ros2-support: "
                       f"pip install 'orbital-contact-observers[{EXTRA}]' (CSV logs need nothing more)") from None


def _stamp(t: float) -> dict:
    ns = int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _xyz(v) -> dict:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def _quaternion(wxyz) -> dict:
    return {"w": float(wxyz[0]), "x": float(wxyz[1]), "y": float(wxyz[2]), "z": float(wxyz[3])}


def write_mcap_log(path, log: MeasurementLog, channels: list, topics, joint_names) -> None:
    """Write ``log`` as ROS 2 messages on ``topics`` (module doc), in stamp order."""
    _require()
    from mcap_ros2.writer import Writer

    by = log.channels
    messages = []  # (ns, topic, type, message)
    header = lambda t: {"stamp": _stamp(t), "frame_id": "base"}  # noqa: E731

    def samples(name):
        return {float(t): v for t, v in zip(by[name].stamps, by[name].values)} if name in by else {}

    q, qd, tau = samples("joint_positions"), samples("joint_velocities"), samples("joint_torques")
    for t in sorted(set(q) | set(qd) | set(tau)):
        messages.append((t, topics.joint_states, "sensor_msgs/msg/JointState", {
            "header": header(t), "name": list(joint_names), "position": [float(x) for x in q.get(t, [])],
            "velocity": [float(x) for x in qd.get(t, [])], "effort": [float(x) for x in tau.get(t, [])]}))
    gyro, accel = samples("gyro"), samples("accelerometer")
    nan3 = [math.nan] * 3
    for t in sorted(set(gyro) | set(accel)):
        messages.append((t, topics.imu, "sensor_msgs/msg/Imu", {
            "header": header(t), "orientation": _quaternion([1, 0, 0, 0]),
            "orientation_covariance": [-1.0] + [0.0] * 8,  # REP 145: no orientation
            "angular_velocity": _xyz(gyro.get(t, nan3)), "angular_velocity_covariance": [0.0] * 9,
            "linear_acceleration": _xyz(accel.get(t, nan3)),
            "linear_acceleration_covariance": [-1.0 if t not in accel else 0.0] + [0.0] * 8}))
    for t, v in samples("star_tracker").items():
        messages.append((t, topics.star_tracker, "geometry_msgs/msg/PoseStamped", {
            "header": header(t), "pose": {"position": _xyz([0, 0, 0]), "orientation": _quaternion(v)}}))
    for t, v in samples("camera").items():
        messages.append((t, topics.camera, "geometry_msgs/msg/PoseStamped", {
            "header": header(t), "pose": {"position": _xyz(v), "orientation": _quaternion([1, 0, 0, 0])}}))
    force, moment = samples("base_force"), samples("base_moment")
    for t in sorted(set(force) | set(moment)):
        messages.append((t, topics.base_command, "geometry_msgs/msg/WrenchStamped", {
            "header": header(t), "wrench": {"force": _xyz(force.get(t, nan3)), "torque": _xyz(moment.get(t, nan3))}}))
    position, attitude = samples("base_position"), samples("base_attitude")
    for t in sorted(set(position) | set(attitude)):
        messages.append((t, topics.base_pose, "geometry_msgs/msg/PoseStamped", {
            "header": header(t), "pose": {"position": _xyz(position.get(t, nan3)),
                                          "orientation": _quaternion(attitude.get(t, [math.nan] * 4))}}))
    for t, v in samples("base_linear_velocity").items():
        messages.append((t, topics.base_twist, "geometry_msgs/msg/TwistStamped", {
            "header": header(t), "twist": {"linear": _xyz(v), "angular": _xyz(nan3)}}))
    messages.sort(key=lambda m: m[0])

    def write(f):
        writer = Writer(f)
        schemas = {name: writer.register_msgdef(name, text) for name, text in SCHEMAS.items()}
        for t, topic, kind, message in messages:
            ns = _ns_of(t)
            writer.write_message(topic, schemas[kind], message, log_time=ns, publish_time=ns)
        records = list(log.metadata.items()) + [(f"initial.{k}", v) for k, v in log.initial.items()]
        if records:
            writer.add_metadata("orbital_contact", {k: " ".join(repr(float(x)) for x in v) for k, v in records})
        writer.finish()

    atomic_write(path, write)


def _ns_of(t: float) -> int:
    stamp = _stamp(t)
    return stamp["sec"] * 1_000_000_000 + stamp["nanosec"]


def read_mcap_raw(path, topics) -> tuple[dict, dict]:
    """``({channel: (components, None, ChannelSamples)}, metadata)`` of an MCAP log."""
    _require()
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    rows = {}  # channel -> ([ns], [values], components)
    names = None
    last_ns = None

    def add(channel, ns, values, components):
        entry = rows.setdefault(channel, ([], [], components))
        entry[0].append(ns)
        entry[1].append(values)

    wanted = {topics.joint_states, topics.imu, topics.star_tracker, topics.camera, topics.base_command,
              topics.base_pose, topics.base_twist}
    metadata = {}
    try:
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _, channel, _, m in reader.iter_decoded_messages(topics=list(wanted), log_time_order=False):
                ns = _ns(m.header.stamp)
                last_ns = ns
                topic = channel.topic
                if topic == topics.joint_states:
                    if names is None:
                        names = list(m.name)
                    elif list(m.name) != names:
                        raise LogError(f"joint_positions: the joint names of {topic} change at t = {ns * 1e-9:.9g} s "
                                       f"({', '.join(m.name)} after {', '.join(names)})")
                    for key, channel_name in (("position", "joint_positions"), ("velocity", "joint_velocities"),
                                              ("effort", "joint_torques")):
                        values = list(getattr(m, key))
                        if values:
                            if len(values) != len(names):
                                raise LogError(f"{channel_name}: {topic} at t = {ns * 1e-9:.9g} s has {len(values)} "
                                               f"{key} values for {len(names)} joint names")
                            add(channel_name, ns, values, names)
                elif topic == topics.imu:
                    add("gyro", ns, _v(m.angular_velocity), ["x", "y", "z"])
                    if m.linear_acceleration_covariance[0] != -1.0:
                        add("accelerometer", ns, _v(m.linear_acceleration), ["x", "y", "z"])
                elif topic == topics.star_tracker:
                    o = m.pose.orientation
                    add("star_tracker", ns, [o.w, o.x, o.y, o.z], ["w", "x", "y", "z"])
                elif topic == topics.camera:
                    add("camera", ns, _v(m.pose.position), ["x", "y", "z"])
                elif topic == topics.base_command:
                    add("base_force", ns, _v(m.wrench.force), ["x", "y", "z"])
                    add("base_moment", ns, _v(m.wrench.torque), ["x", "y", "z"])
                elif topic == topics.base_pose:
                    o = m.pose.orientation
                    add("base_position", ns, _v(m.pose.position), ["x", "y", "z"])
                    add("base_attitude", ns, [o.w, o.x, o.y, o.z], ["w", "x", "y", "z"])
                elif topic == topics.base_twist:
                    add("base_linear_velocity", ns, _v(m.twist.linear), ["x", "y", "z"])
            try:
                for record in reader.iter_metadata():
                    if record.name == "orbital_contact":
                        metadata = {k: [float(x) for x in v.split()] for k, v in record.metadata.items()}
            except (McapError, ValueError, EOFError, AssertionError):
                pass  # read above: the summary is what a truncated file lacks
    except LogError:
        raise
    except OSError as e:
        raise LogError(f"--log {path}: cannot be read ({e.strerror})") from None
    except Exception as e:  # the mcap reader's errors on a cut or corrupt file
        at = f"after t = {last_ns * 1e-9:.9g} s" if last_ns is not None else "before its first message"
        raise LogError(f"{path}: a truncated or corrupt MCAP file ({type(e).__name__}: {e}) {at}") from None
    out = {}
    for channel, (ns, values, components) in rows.items():
        out[channel] = (list(components), None,
                        ChannelSamples(np.array(ns, dtype=np.int64) * 1e-9, np.array(values, float)))
    return out, metadata


def _v(v) -> list:
    return [v.x, v.y, v.z]


def read_mcap_log(path, channels: list, topics) -> MeasurementLog:
    from diagrams.logs.reading import select_channels

    raw, metadata = read_mcap_raw(path, topics)
    return select_channels(str(path), raw, metadata, channels)
