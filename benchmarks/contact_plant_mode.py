"""Which plant mode for Drake's contact solver: continuous (error-controlled RK3) or discrete (SAP).

    python benchmarks/contact_plant_mode.py

The impact of ``impact_tumbling_target.yaml`` (the 15 kg box hits link 4) on the plant alone:
the robot and the box, no actuation at all (joints free, base free), so the total momentum
must stay constant. For each mode: CPU time of 3 s
(around the impact), the impulse on the robot, the peak force, and the drift of the total
linear and angular momentum. The toolkit's diagrams are continuous (the observers integrate
continuous states; their stages read the plant's state); the numbers say what a discrete
plant would change.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def run(time_step: float, approximation: str = "sap"):
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from diagrams.config.loading import load_scenario
    from diagrams.config.resolve import robot_description
    from diagrams.systems.objects import add_objects, set_object_states, set_robot_contact_material
    from models import add_robot
    from pydrake.geometry import CollisionFilterDeclaration

    s = load_scenario(ROOT / "diagrams" / "scenarios" / "impact_tumbling_target.yaml")
    s = dataclasses.replace(s, objects=[dataclasses.replace(s.objects[0], xyz=[1.495, 0.0, 1.46])])
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=time_step)
    robot = add_robot(plant, robot_description(s))
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    add_objects(plant, s.objects, s.contact_solver)
    set_robot_contact_material(plant, scene_graph, robot, s.contact_solver)
    if time_step > 0:
        plant.set_discrete_contact_approximation(
            {"sap": plant.get_discrete_contact_approximation().__class__.kSap}[approximation])
    plant.Finalize()
    bodies = [plant.get_body(b) for b in plant.GetBodyIndices(robot.instance)]
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(plant.CollectRegisteredGeometries(bodies)))
    builder.Connect(builder.AddSystem(ConstantVectorSource(np.zeros(plant.num_actuated_dofs()))).get_output_port(),
                    plant.get_actuation_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    if time_step == 0:
        ApplySimulatorConfig(s.simulator, simulator)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    q = np.radians(s.initial_joint_positions_deg)
    for joint, angle in zip(robot.joints, q):
        joint.set_angle(context, angle)
    set_object_states(plant, context, s.objects)
    instances = [robot.instance, plant.GetModelInstanceByName("target")]

    def momentum():
        c = plant.GetMyContextFromRoot(simulator.get_context())
        h = plant.CalcSpatialMomentumInWorldAboutPoint(c, instances, np.zeros(3))
        return np.r_[h.translational(), h.rotational()]

    simulator.Initialize()
    before = momentum()
    impulse, peak, dt = np.zeros(3), 0.0, 0.001
    start = time.process_time()
    t = 0.0
    while t < 3.0 - 1e-12:
        t += dt
        simulator.AdvanceTo(t)
        c = plant.GetMyContextFromRoot(simulator.get_context())
        results = plant.get_contact_results_output_port().Eval(c)
        f = np.zeros(3)
        for k in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(k)
            sign = 1.0 if plant.get_body(info.bodyB_index()).model_instance() == robot.instance else -1.0
            f += sign * np.asarray(info.contact_force())
        for k in range(results.num_hydroelastic_contacts()):
            f += np.asarray(results.hydroelastic_contact_info(k).F_Ac_W().translational())
        impulse += f * dt
        peak = max(peak, float(np.linalg.norm(f)))
    cpu = time.process_time() - start
    drift = momentum() - before
    return {"cpu_s": cpu, "impulse_ns": float(np.linalg.norm(impulse)), "peak_n": peak,
            "linear_drift_ns": float(np.linalg.norm(drift[:3])), "angular_drift_nms": float(np.linalg.norm(drift[3:]))}


def main() -> None:
    print(f"{'mode':<40} {'CPU s (3 s)':>11} {'impulse N s':>12} {'peak N':>8} {'dP N s':>9} {'dL N m s':>9}")
    for name, step in (("continuous, RK3 error control 1e-6", 0.0), ("discrete SAP, 1 ms", 1e-3),
                       ("discrete SAP, 5 ms", 5e-3)):
        r = run(step)
        print(f"{name:<40} {r['cpu_s']:11.2f} {r['impulse_ns']:12.4f} {r['peak_n']:8.1f} "
              f"{r['linear_drift_ns']:9.2e} {r['angular_drift_nms']:9.2e}")


if __name__ == "__main__":
    main()
