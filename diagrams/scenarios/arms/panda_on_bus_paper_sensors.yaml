# The Panda of panda_on_bus.yaml with the paper's sensors (Table 2 noise, 200 Hz, Kalman-filter
# base velocity, MEKF attitude), as paper_fig5.yaml on the paper robot: an unexpected contact
# on link 4, detected, isolated on the link's own collision mesh (STL, converted to OBJ) and
# estimated from the centroid-joints observer's decoupled residuals. The point is on the
# mesh, where the force pushes into the surface at q0.
# Needs the example-robot-data package (pip install example-robot-data, or the [test] extra).
model: package://example-robot-data/robots/panda_description/urdf/panda.urdf
robot:
  mount: {arm_root: panda_link0, mass: 200.0, inertia_diagonal: [30.0, 30.0, 30.0], size: [1.0, 1.0, 1.0],
          xyz: [0.0, 0.0, 0.5], rpy_deg: [0.0, 0.0, 0.0]}
  end_effector_frame: panda_hand_tcp
  weld_joints: [panda_finger_joint1, panda_finger_joint2]
initial_joint_positions_deg: [0.0, -30.0, 0.0, -120.0, 0.0, 100.0, 45.0]
duration: 4.5
random_seed: 0
sample_rate: 200.0
sensors: paper
base_velocity: kalman
attitude: mekf
kalman_filter: {model: paper, initialization: converged}
attitude_filter: {initialization: converged}
contacts:
  - {body: panda_link4, point: [-0.0616, -0.0086, 0.0706], force: [2.77, 5.01, -5.94], start: 2.5, end: 3.5}
observers:
  - {name: centroid_joints, kind: centroid_joints, gains: {force: 20, moment: 20, joints: 20}}
estimates:
  - {name: cj_decoupled_true_point, observer: centroid_joints, residuals: decoupled, force_only: true,
     body: panda_link4, point: [-0.0616, -0.0086, 0.0706]}
detector: {observer: centroid_joints, channels: decoupled, calibration_start: 0.5, calibration_end: 2.0}
isolator: {}
