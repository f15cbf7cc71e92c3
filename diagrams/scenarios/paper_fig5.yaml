# Paper Sect. 6.4, Fig. 5: an unexpected contact on link 4, detected,
# isolated and estimated from the centroid-joints observer's decoupled
# residuals (gyro, encoders and torque sensors only). Force [-10, 5, 8] N
# from 2.5 s to 3.5 s on the surface of link 4 at mid-length (where the
# force pushes into the surface at q0), the robot holding
# q0 = [0, 40, 0, 110, 0, 45, 0] deg and its attitude, gains 20 1/s, paper
# noise, Kalman-filter velocity, MEKF attitude. The estimates at the true
# point are for reference; the isolator does not know it. Filters as in
# paper_fig3_fig4.yaml (converged, the paper's velocity filter); the
# decoupled residuals do not read the base linear velocity.
duration: 4.5
random_seed: 0
sample_rate: 200.0
sensors: paper
base_velocity: kalman
attitude: mekf
kalman_filter: {model: paper, initialization: converged}
attitude_filter: {initialization: converged}
initial_joint_positions_deg: [0, 40, 0, 110, 0, 45, 0]
contacts:
  - {body: link4, point: [-0.0409, -0.0439, 0.65], force: [-10, 5, 8], torque: [0, 0, 0], start: 2.5, end: 3.5}
observers:
  - {name: centroid_joints, kind: centroid_joints, gains: {force: 20, moment: 20, joints: 20}}
estimates:
  - {name: cj_decoupled_true_point, observer: centroid_joints, residuals: decoupled, force_only: true,
     body: link4, point: [-0.0409, -0.0439, 0.65]}
detector: {observer: centroid_joints, channels: decoupled, calibration_start: 0.5, calibration_end: 2.0}
isolator: {}
