# The UR5 on its 200 kg bus (ur5_on_bus.yaml) with the paper's sensors, velocity Kalman filter and
# attitude MEKF: an unexpected 8 N push on the forearm, detected and isolated on the forearm's own
# STL collision mesh. The base scenario of `orbital-contact isolation-study
# diagrams/scenarios/arms/ur5_on_bus_paper_sensors.yaml`, which draws random contacts on every
# body of this robot with this set-up.
# Needs the example-robot-data package (pip install example-robot-data, or the [test] extra).
model: package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf
robot:
  mount: {arm_root: base_link, mass: 200.0, inertia_diagonal: [30.0, 30.0, 30.0], size: [1.0, 1.0, 1.0],
          xyz: [0.0, 0.0, 0.5], rpy_deg: [0.0, 0.0, 0.0]}
  end_effector_frame: tool0
initial_joint_positions_deg: [10.0, -60.0, 90.0, -100.0, -80.0, 20.0]
duration: 4.5
random_seed: 0
sample_rate: 200.0
sensors: paper
base_velocity: kalman
attitude: mekf
kalman_filter: {model: paper, initialization: converged}
attitude_filter: {initialization: converged}
contacts:
  - {body: forearm_link, point: [0.036, -0.0084, 0.1307], force: [3.502, 2.549, 6.726], start: 2.5, end: 3.5}
observers:
  - {name: centroid_joints, kind: centroid_joints, gains: {force: 20, moment: 20, joints: 20}}
detector: {observer: centroid_joints, channels: decoupled, calibration_start: 0.5, calibration_end: 2.0}
isolator: {}
