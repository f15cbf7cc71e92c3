"""The scenario's motion against its robot, before the run.

- ``check_joint_limits`` (at load: ``ScenarioError``): the initial angles, the set-points and
  every joint move's reach stay inside the model's joint limits, each refusal naming the key
  and the joint.
- ``motion_warnings`` (said before a run): what the robot will do that makes its estimates
  hard to read, each line with its number:

  - a prescribed contact that bends a joint by more than ``DEFLECTION_WARNING_DEG`` against the
    joint controller, or past the joint's limit: the static deflection ``Kp^-1 tau`` with the
    controller's ``Kp = (2 pi f)^2 M*(q0)`` and the contact's joint torques in the
    centroid-joints rows of eq. 22 (the free base takes up the rest);
  - a contact whose holding torque exceeds a joint's effort limit (the actuator clamps);
  - a joint move that turns the base faster than ``BASE_RATE_WARNING`` rad/s or by more than
    ``BASE_TURN_WARNING_DEG``: at zero angular momentum the base turns at ``-J_w qdot`` (eq. 12's
    ``Gamma``), so a light base under a moving arm tumbles.

The joint controller's gains already scale with the arm (a bandwidth ``joint_control.frequency_hz``
on ``M*(q0)``, as a well-tuned joint PD), so the deflection depends on the force against the
arm's inertia, not on the arm's size.
"""

from __future__ import annotations

import numpy as np

from diagrams.config.scenario import Scenario, ScenarioError

DEFLECTION_WARNING_DEG = 10.0
BASE_RATE_WARNING = 0.2  # rad/s
BASE_TURN_WARNING_DEG = 10.0
LIMIT_TOLERANCE = 1e-9  # rad: an angle given at its limit, up to round-off of the degree conversion


def _robot(s: Scenario, model=None):
    """The shared plant of ``s``'s robot (``model``: its ``RobotDescription``, if resolved)."""
    from diagrams.systems.robot import robot_description, shared_orbital_plant

    plant, _, robot = shared_orbital_plant(robot_description(s.model, s.robot) if model is None else model)
    return plant, robot


def joint_limits(plant, robot) -> tuple[np.ndarray, np.ndarray]:
    """Per joint in the observers' order, its lower and upper position limits (rad; +-inf for none)."""
    lower = np.array([j.position_lower_limits()[0] for j in robot.joints])
    upper = np.array([j.position_upper_limits()[0] for j in robot.joints])
    return lower, upper


def check_joint_limits(s: Scenario, model=None) -> None:
    """Refuse angles outside the joints' limits: ``initial_joint_positions_deg``,
    ``joint_targets_deg`` and the reach of each of ``joint_motions`` (its start angle plus its
    displacement, both ways when it repeats). ``model``: the robot's ``RobotDescription``."""
    plant, robot = _robot(s, model)
    lower, upper = joint_limits(plant, robot)
    q0 = np.radians(s.initial_joint_positions_deg)

    def check(values, key):
        for k, value in enumerate(values):
            if not lower[k] - LIMIT_TOLERANCE <= value <= upper[k] + LIMIT_TOLERANCE:
                raise ScenarioError(
                    f"{key}[{k}]: joint {robot.joints[k].name()!r} at {np.degrees(value):.4g} deg is outside its "
                    f"limits [{np.degrees(lower[k]):.4g}, {np.degrees(upper[k]):.4g}] deg")

    check(q0, "initial_joint_positions_deg")
    targets = np.radians(s.joint_targets_deg) if s.joint_targets_deg else q0
    check(targets, "joint_targets_deg")
    for i, m in enumerate(s.joint_motions):
        k = m.joint - 1
        reach = targets[k] + np.radians(m.displacement_deg)
        if not lower[k] - LIMIT_TOLERANCE <= reach <= upper[k] + LIMIT_TOLERANCE:
            raise ScenarioError(
                f"joint_motions[{i}].displacement_deg: joint {robot.joints[k].name()!r} would reach "
                f"{np.degrees(reach):.4g} deg, outside its limits [{np.degrees(lower[k]):.4g}, "
                f"{np.degrees(upper[k]):.4g}] deg")


def contact_joint_torques(s: Scenario, dynamics, q0: np.ndarray) -> list[np.ndarray]:
    """Per prescribed contact, its joint torques at ``q0`` in the centroid-joints rows (N m):
    the torques the joint controller must hold against it while the free base gives way."""
    from observers.dynamics import contact_map

    out = []
    plant = dynamics.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, dynamics.robot.instance, np.r_[1.0, 0.0, 0.0, 0.0, np.zeros(3), q0])
    for c in s.contacts:
        body = plant.GetBodyByName(c.body, dynamics.robot.instance)
        wrench = np.r_[c.force, c.torque].astype(float)
        if c.frame == "end_effector":
            R = dynamics.robot.ee_frame.CalcPoseInWorld(context).rotation().matrix()
            wrench = np.r_[R @ wrench[:3], R @ wrench[3:]]
        out.append(contact_map(dynamics, q0, body, np.asarray(c.point, float), "centroid_joints")[6:] @ wrench)
    return out


def motion_warnings(s: Scenario) -> list[str]:
    """The lines of the module doc's warnings for ``s`` (empty when there is nothing to say)."""
    from diagrams.systems.controllers import joint_pd_gains
    from observers import FreeFloatingDynamics
    from observers.dynamics import centroidal_terms

    plant, robot = _robot(s)
    dynamics = FreeFloatingDynamics(plant, robot)
    q0 = np.radians(s.initial_joint_positions_deg)
    lower, upper = joint_limits(plant, robot)
    names = [j.name() for j in robot.joints]
    torques = contact_joint_torques(s, dynamics, q0)
    out = []
    if s.cartesian_impedance is None:  # the joint PD holds the arm (an impedance holds the end effector)
        kp, _ = joint_pd_gains(dynamics, q0, s.joint_control.frequency_hz, s.joint_control.damping_ratio)
        for i, tau in enumerate(torques):
            bend = np.linalg.solve(kp, tau)
            k = int(np.argmax(np.abs(bend)))
            past = [j for j in range(len(q0)) if not lower[j] <= q0[j] + bend[j] <= upper[j]]
            if abs(bend[k]) > np.radians(DEFLECTION_WARNING_DEG) or past:
                j = past[0] if past else k
                limit = (f", past its limit ({np.degrees(lower[j]):.3g}, {np.degrees(upper[j]):.3g}) deg" if past
                         else "")
                out.append(f"contacts[{i}]: its force bends joint {names[j]!r} by about {np.degrees(bend[j]):.3g} deg "
                           f"against the joint controller ({s.joint_control.frequency_hz:g} Hz){limit}; the arm "
                           f"moves under the contact: raise joint_control.frequency_hz or lower the force")
    limits = np.array([plant.get_joint_actuator(a).effort_limit() for a in plant.GetJointActuatorIndices(robot.instance)])
    if len(limits) == len(q0):
        for i, tau in enumerate(torques):
            over = [k for k in range(len(q0)) if abs(tau[k]) > limits[k]]
            if over:
                k = over[0]
                out.append(f"contacts[{i}]: holding it takes {abs(tau[k]):.3g} N m at joint {names[k]!r}, above its "
                           f"effort limit {limits[k]:.3g} N m: the actuator clamps and the joint gives way")
    if s.joint_motions:
        J_w = centroidal_terms(dynamics.mass_matrix(q0)).J_w
        for i, m in enumerate(s.joint_motions):
            k = m.joint - 1
            axis = np.linalg.norm(J_w[:, k])
            rate, turn = axis * np.radians(m.max_velocity_deg), np.degrees(axis * abs(np.radians(m.displacement_deg)))
            if rate > BASE_RATE_WARNING or turn > BASE_TURN_WARNING_DEG:
                out.append(f"joint_motions[{i}]: moving joint {names[k]!r} turns the base at up to {rate:.3g} rad/s "
                           f"and by {turn:.3g} deg (its angular momentum stays zero: the base is light against the "
                           f"arm); base_control {s.base_control.mode} must take that up")
    return out
