"""The base actuation: Drake's ``Propeller`` route applies the commanded base wrench as
body-fixed thrusters, the same generalized force as rotating the command by ``R_WB`` into the
floating joint's ``[torque; force]`` in W (the actuator's former Python formula)."""

import dataclasses

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.multibody.tree import MultibodyForces
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, ConstantVectorSource

from diagrams.systems.controllers import BaseActuator, connect_spatial_forces
from diagrams.systems.robot import add_orbital_plant


def _random_state(plant, context, robot, rng):
    """A random base pose (attitude far from the identity), joint angles and velocities."""
    quat = rng.normal(size=4)
    X_WB = RigidTransform(RotationMatrix(Quaternion(quat / np.linalg.norm(quat))), rng.normal(size=3))
    plant.SetFreeBodyPose(context, robot.base, X_WB)
    for joint in robot.joints:
        joint.set_angle(context, rng.uniform(-1.5, 1.5))
    plant.SetVelocities(context, rng.normal(scale=0.3, size=plant.num_velocities()))
    return X_WB.rotation().matrix()


def _rotated_command(plant, robot, R, force, moment):
    """The floating joint's generalized force of a body-fixed wrench: ``[R m; R f]`` at the
    base's velocities (Drake's order: angular first, in W), zero on the joints."""
    tau = np.zeros(plant.num_velocities())
    vs = robot.base.floating_velocities_start_in_v()
    tau[vs:vs + 3], tau[vs + 3:vs + 6] = R @ moment, R @ force
    return tau


def _actuated(force, moment, extra=None):
    """A diagram: plant, ``BaseActuator`` on fixed commands (and optionally one more list of
    spatial forces), both into the plant through ``connect_spatial_forces``."""
    builder = DiagramBuilder()
    plant, _, robot = add_orbital_plant(builder, "paper_robot")
    actuator = builder.AddSystem(BaseActuator(plant, robot))
    builder.Connect(builder.AddSystem(ConstantVectorSource(force)).get_output_port(), actuator.base_force_port)
    builder.Connect(builder.AddSystem(ConstantVectorSource(moment)).get_output_port(), actuator.base_moment_port)
    builder.Connect(plant.get_body_poses_output_port(), actuator.body_poses_port)
    ports = [actuator.spatial_forces_port]
    if extra is not None:
        ports.append(builder.AddSystem(ConstantValueSource(AbstractValue.Make(extra))).get_output_port())
    connect_spatial_forces(builder, plant, ports)
    diagram = builder.Build()
    return diagram, plant, robot, actuator


def test_base_actuator_applies_the_command_rotated_by_the_true_attitude():
    rng = np.random.default_rng(3)
    force, moment = rng.normal(size=3) * 20, rng.normal(size=3) * 5
    diagram, plant, robot, actuator = _actuated(force, moment)
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    R = _random_state(plant, plant_context, robot, rng)
    assert np.linalg.norm(R - np.eye(3)) > 1.0  # a general attitude: axis mix-ups would show

    forces = MultibodyForces(plant)
    for f in actuator.spatial_forces_port.Eval(actuator.GetMyContextFromRoot(context)):
        body = plant.get_body(f.body_index)
        assert body.index() == robot.base.index()
        R_WB = plant.EvalBodyPoseInWorld(plant_context, body).rotation()
        body.AddInForce(plant_context, R_WB.multiply(f.p_BoBq_B), f.F_Bq_W, plant.world_frame(), forces)
    expected = _rotated_command(plant, robot, R, force, moment)
    np.testing.assert_allclose(plant.CalcGeneralizedForces(plant_context, forces), expected,
                               rtol=0, atol=1e-13 * np.abs(expected).max())

    # What the plant integrates: the accelerations of that generalized force applied directly.
    builder = DiagramBuilder()
    ref_plant, _, ref_robot = add_orbital_plant(builder, "paper_robot")
    ref_diagram = builder.Build()
    ref_context = ref_diagram.CreateDefaultContext()
    ref_plant_context = ref_plant.GetMyMutableContextFromRoot(ref_context)
    ref_plant.SetPositionsAndVelocities(ref_plant_context, plant.GetPositionsAndVelocities(plant_context))
    ref_plant.get_applied_generalized_force_input_port().FixValue(ref_plant_context, expected)
    ref_plant.get_actuation_input_port(ref_robot.instance).FixValue(ref_plant_context, np.zeros(len(ref_robot.joints)))
    plant.get_actuation_input_port(robot.instance).FixValue(plant_context, np.zeros(len(robot.joints)))
    xdot = plant.EvalTimeDerivatives(plant_context).CopyToVector()
    xdot_ref = ref_plant.EvalTimeDerivatives(ref_plant_context).CopyToVector()
    np.testing.assert_allclose(xdot, xdot_ref, rtol=0, atol=1e-12 * np.abs(xdot_ref).max())
    assert np.abs(xdot_ref[plant.num_positions():]).max() > 1.0  # the command does accelerate the robot


def test_spatial_forces_of_several_sources_all_reach_the_plant():
    """``connect_spatial_forces``: the base thrusters and another source (a force on link 7)
    act together, as the sum of their generalized forces."""
    rng = np.random.default_rng(4)
    force, moment = rng.normal(size=3) * 20, rng.normal(size=3) * 5
    diagram, plant, robot, _ = _actuated(force, moment)
    contact = ExternallyAppliedSpatialForce()
    contact.body_index = plant.GetBodyByName("link7", robot.instance).index()
    contact.p_BoBq_B = np.array([0.01, -0.02, 0.05])
    contact.F_Bq_W = SpatialForce(tau=rng.normal(size=3), f=rng.normal(size=3) * 10)
    both, both_plant, both_robot, _ = _actuated(force, moment, [contact])

    derivatives = []
    for d, p, r in ((diagram, plant, robot), (both, both_plant, both_robot)):
        context = d.CreateDefaultContext()
        plant_context = p.GetMyMutableContextFromRoot(context)
        _random_state(p, plant_context, r, np.random.default_rng(5))
        p.get_actuation_input_port(r.instance).FixValue(plant_context, np.zeros(len(r.joints)))
        derivatives.append((p, plant_context, p.EvalTimeDerivatives(plant_context).CopyToVector()))
    (p, ctx, alone), (_, _, together) = derivatives
    # The contact's own effect, from the plant alone: M^-1 J^T F.
    forces = MultibodyForces(p)
    body = p.get_body(contact.body_index)
    R_WB = p.EvalBodyPoseInWorld(ctx, body).rotation()
    body.AddInForce(ctx, R_WB.multiply(contact.p_BoBq_B), contact.F_Bq_W, p.world_frame(), forces)
    vdot_contact = np.linalg.solve(p.CalcMassMatrix(ctx), p.CalcGeneralizedForces(ctx, forces))
    nq = p.num_positions()
    np.testing.assert_allclose(together[nq:] - alone[nq:], vdot_contact, rtol=0,
                               atol=1e-10 * np.abs(vdot_contact).max())
    assert np.abs(vdot_contact).max() > 1e-2


def test_switched_contact_forces_follow_their_windows():
    """``ContactForceSource``: the forces the plant feels switch by events at the windows' edges
    (state: after ``AdvanceTo(t)``, the windows that acted just before ``t``, so an edge switches
    as the step after it starts), world-fixed steps (state output ports) as the general path
    (a ``half_sine`` contact of zero length elsewhere in time switches it on); each with its
    force, torque, body and point. The truth outputs follow ``start <= t < end`` at any time."""
    from pydrake.systems.analysis import Simulator

    from diagrams.systems.contact_forces import Contact, ContactForceSource

    builder = DiagramBuilder()
    plant, _, robot = add_orbital_plant(builder, "paper_robot")
    link7, link3 = (plant.GetBodyByName(name, robot.instance) for name in ("link7", "link3"))
    contacts = [Contact(body=link7, point=np.array([0.1, 0.0, 0.02]), force=np.array([-10.0, 5.0, 8.0]),
                        torque=np.array([0.0, 1.0, 0.0]), start=2.5, end=3.5),
                Contact(body=link3, point=np.zeros(3), force=np.array([1.0, 2.0, 3.0]), torque=np.zeros(3),
                        start=3.0, end=4.0)]
    general = contacts + [Contact(body=link3, point=np.zeros(3), force=np.ones(3), torque=np.zeros(3), start=9.0,
                                  end=9.5, profile="half_sine")]
    fixed, reference = ContactForceSource(contacts), ContactForceSource(general)
    assert fixed._fixed and not reference._fixed

    def applied(system, context):
        return [(int(f.body_index), tuple(f.p_BoBq_B), tuple(f.F_Bq_W.get_coeffs()))
                for f in system.spatial_forces_port.Eval(context)]

    def expected(acting):
        return [(int(c.body.index()), tuple(c.point), tuple(np.concatenate([c.torque, c.force])))
                for c in contacts if acting(c)]

    simulators = [Simulator(fixed), Simulator(reference)]
    for simulator in simulators:
        simulator.Initialize()
    for t in (0.0, 1.0, 2.5 - 1e-9, 2.5, 2.5 + 1e-9, 2.7, 3.0, 3.2, 3.5, 3.5 + 1e-9, 3.9, 4.0, 4.0 + 1e-9, 5.0):
        for system, simulator in zip((fixed, reference), simulators):
            simulator.AdvanceTo(t)
            assert applied(system, simulator.get_context()) == expected(lambda c: c.start < t <= c.end), (t, system)

    contexts = [fixed.CreateDefaultContext(), reference.CreateDefaultContext()]
    for t in (0.0, 2.5 - 1e-15, 2.5, 2.7, 3.0, 3.5 - 1e-15, 3.5, 3.9, 4.0, 5.0, 2.6, 3.2):
        true_wrench = sum((np.concatenate([c.force, c.torque]) for c in contacts if c.start <= t < c.end), np.zeros(6))
        each = np.concatenate([np.concatenate([c.force, c.torque]) * (c.start <= t < c.end) for c in contacts])
        for system, context in zip((fixed, reference), contexts):
            context.SetTime(t)
            np.testing.assert_array_equal(system.true_wrench_port.Eval(context), true_wrench)
            np.testing.assert_array_equal(system.contact_wrenches_port.Eval(context)[:12], each)
        assert not reference.contact_wrenches_port.Eval(contexts[1])[12:].any()
    # A fresh context starts with the windows of t = 0: a contact from the start acts at once.
    from_start = ContactForceSource([dataclasses.replace(contacts[0], start=0.0)])
    assert applied(from_start, from_start.CreateDefaultContext()) == expected(lambda c: c is contacts[0])


def test_controller_laws_are_their_array_formulas_and_hold_on_bad_measurements():
    """``JointPdController`` (one stacked error, checked once) and ``BaseAttitudeController``
    (its law on Python floats) against their former array formulations, kept here as the oracle:
    ``Kp (q_ref - q) + Kd (qdot_ref - qdot)`` and ``-kp theta - kd w`` with ``theta`` from Drake's
    ``AngleAxis`` of ``R_target^T R_WB``; the same numbers to round-off. A non-finite measurement
    (or a zero quaternion) gives no fresh command: the last good one is held, ``valid`` 0."""
    from pydrake.common.eigen_geometry import AngleAxis, Quaternion

    from diagrams.systems.controllers import BaseAttitudeController, JointPdController

    rng = np.random.default_rng(5)
    n, h = 7, 0.005
    A, B = rng.normal(size=(2, n, n))
    kp, kd = A @ A.T + n * np.eye(n), B @ B.T
    pd = JointPdController(kp, kd, period=h)
    pd_context = pd.CreateDefaultContext()
    target = rng.normal(size=4)
    gains = rng.uniform(1.0, 50.0, size=(2, 3))
    attitude = BaseAttitudeController(target, *gains, period=h)
    attitude_context = attitude.CreateDefaultContext()
    R_target = RotationMatrix(Quaternion(target / np.linalg.norm(target)))
    for trial in range(50):
        reference, q, qd = rng.normal(size=2 * n), rng.normal(size=n), rng.normal(size=n)
        pd.joint_reference_port.FixValue(pd_context, reference)
        pd.joint_positions_port.FixValue(pd_context, q)
        pd.joint_velocities_port.FixValue(pd_context, qd)
        expected = kp @ (reference[:n] - q) + kd @ (reference[n:] - qd)
        # The compiled law sums the products in its own order (BLAS in another): round-off of
        # 2n terms, far below 1e-14 of the largest torque.
        np.testing.assert_allclose(pd.joint_torques_port.Eval(pd_context), expected,
                                   rtol=0, atol=1e-14 * np.abs(expected).max())

        quat, w = rng.normal(size=4), rng.normal(size=3) * 0.1
        attitude.base_attitude_port.FixValue(attitude_context, quat)
        attitude.base_angular_velocity_port.FixValue(attitude_context, w)
        error = AngleAxis((R_target.inverse() @ RotationMatrix(Quaternion(quat / np.linalg.norm(quat)))).matrix())
        theta = error.angle() * error.axis()
        np.testing.assert_allclose(attitude.GetOutputPort("base_moment").Eval(attitude_context),
                                   -gains[0] * theta - gains[1] * w, rtol=0, atol=1e-12 * gains.max())
        np.testing.assert_array_equal(attitude.GetOutputPort("base_force").Eval(attitude_context), np.zeros(3))

    # Hold: the stored last good command (``latch``, as the periodic update stores it) comes back
    # while an input is bad.
    for system, context, port, bad in (
            (pd, pd_context, pd.joint_torques_port, [(pd.joint_velocities_port, np.full(n, np.inf)),
                                                     (pd.joint_positions_port, np.full(n, np.nan)),
                                                     (pd.joint_reference_port, np.full(2 * n, -np.inf))]),
            (attitude, attitude_context, attitude.GetOutputPort("base_moment"),
             [(attitude.base_attitude_port, np.zeros(4)), (attitude.base_attitude_port, np.full(4, np.nan)),
              (attitude.base_angular_velocity_port, np.array([0.0, np.inf, 0.0]))])):
        good = port.Eval(context).copy()
        system.latch(context)
        for input_port, value in bad:
            before = input_port.Eval(context).copy()
            input_port.FixValue(context, value)
            np.testing.assert_array_equal(port.Eval(context), good)
            if system is pd:
                assert system.GetOutputPort("valid").Eval(context)[0] == 0.0
            input_port.FixValue(context, before)
        np.testing.assert_array_equal(port.Eval(context), good)
