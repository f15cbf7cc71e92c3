# Paper Sect. 6.3, Figs. 3 and 4: the observer comparison with realistic
# sensors. Force [-10, 5, 8] N at the end-effector from 2.5 s to 3.5 s, all
# gains 30 1/s. Sensors of Table 2, base linear velocity from the Kalman
# filter (IMU + 3 Hz camera), attitude from the MEKF (gyro + 3 Hz star
# tracker). Joints 1 and 4 follow trapezoidal velocity profiles (our
# numbers: the paper gives none) and move through the contact window; the
# others hold q0.
# The filters have converged before the run starts (their steady-state
# covariance, an estimate error drawn from it): the paper compares the
# observers "after the filter has converged". The velocity filter is the
# paper's own (eqs. 37-38, no accelerometer-bias state, its process noise
# sized to the 3 mm/s^2 bias it does not model); it jumps by a few mm/s at
# the camera updates, as the paper reports. `model: bias_estimating` is the
# better filter (sub-mm/s jumps); campaigns/filter_quality.yaml compares
# the observers across the jump size.
duration: 6.0
random_seed: 0
sample_rate: 200.0
sensors: paper
base_velocity: kalman
attitude: mekf
kalman_filter: {model: paper, initialization: converged}
attitude_filter: {initialization: converged}
initial_joint_positions_deg: [-3, 30, 0, 130, 0, -60, 0]
joint_motions:
  - {joint: 1, start: 1.0, displacement_deg: 30, max_velocity_deg: 12, acceleration_deg: 24}
  - {joint: 4, start: 1.5, displacement_deg: -20, max_velocity_deg: 10, acceleration_deg: 20}
contacts:
  - {body: link7, point: [0, 0, 0], force: [-10, 5, 8], torque: [0, 0, 0], start: 2.5, end: 3.5}
observers:
  - {name: base_joints, kind: base_joints, gains: {force: 30, moment: 30, joints: 30}}
  - {name: centroid_joints, kind: centroid_joints, gains: {force: 30, moment: 30, joints: 30}}
estimates:
  - {name: bj_all, observer: base_joints, residuals: all, body: link7, point: [0, 0, 0]}
  - {name: cj_all, observer: centroid_joints, residuals: all, body: link7, point: [0, 0, 0]}
  - {name: bj_decoupled, observer: base_joints, residuals: decoupled, body: link7, point: [0, 0, 0]}
  - {name: cj_decoupled, observer: centroid_joints, residuals: decoupled, body: link7, point: [0, 0, 0]}
