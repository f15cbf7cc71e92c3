# Paper Sect. 7.1 (Figs. 7 and 8), simulated: the OOS-Sim satellite (150 kg) with a
# KUKA LWR 4+ class arm (model lwr_satellite). A mass of 0.8535 kg is laid in the
# container on the gripper at 1 s and lifted out at 6 s: a step force of
# [0, 0, -8.373] N (the paper's) in the inertial frame at the end-effector, with a
# short impact along the end-effector z axis (40 ms half sine, 4 N: our numbers)
# each time the mass hits the container wall. At q0 the end-effector y axis points
# down, along -z of the inertial frame (the paper's footnote 3).
# Facility timing (Sect. 7): controller and sensors at 1 kHz, dynamics matrices
# every 5 ms; the joint sensors have Table 2's noise; the satellite's states come
# from the simulator (true base velocity and attitude). All observer gains 30 1/s.
# The facility's imperfect gravity compensation of the test arm is model_error:
# 1% of the arm's gravity torques in 1 g along -z of the base frame act on the
# joints unmodelled (our size: the paper gives none).
model: lwr_satellite
duration: 8.0
random_seed: 0
sample_rate: 1000.0
dynamics_period: 0.005
log_period: 0.005
sensors: paper
initial_joint_positions_deg: [0, 40, 0, 60, 0, 110, 90]
cartesian_impedance: {frequency_hz: 2.0, damping_ratio: 1.0}
base_control: {mode: attitude_pd, frequency_hz: 0.5, damping_ratio: 1.0, cm_frequency_hz: 0.2}
model_error:
  joint_torque_error: {gravity_fraction: 0.01, gravity: [0, 0, -9.81]}
contacts:
  - {body: ee, point: [0, 0, 0], force: [0, 0, -8.373], start: 1.0, end: 6.0}
  - {body: ee, point: [0, 0, 0], force: [0, 0, 4.0], frame: end_effector, profile: half_sine, start: 1.0, end: 1.04}
  - {body: ee, point: [0, 0, 0], force: [0, 0, -4.0], frame: end_effector, profile: half_sine, start: 6.0, end: 6.04}
observers:
  - {name: base_joints, kind: base_joints, gains: {force: 30, moment: 30, joints: 30}}
  - {name: centroid_joints, kind: centroid_joints, gains: {force: 30, moment: 30, joints: 30}}
estimates:
  - {name: bj_all, observer: base_joints, residuals: all, body: ee, frame: end_effector}
  - {name: bj_decoupled, observer: base_joints, residuals: decoupled, body: ee, frame: end_effector}
  - {name: cj_all, observer: centroid_joints, residuals: all, body: ee, frame: end_effector}
  - {name: cj_decoupled, observer: centroid_joints, residuals: decoupled, body: ee, frame: end_effector}
