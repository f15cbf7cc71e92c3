# Paper Sect. 7.2 (Figs. 9 and 10), simulated: the end-effector of the
# lwr_satellite arm is hit several times along different end-effector axes:
# short impacts (30-50 ms half sines, as a stick's) and long pushes (2 s), some
# 0.5 s apart. Magnitudes and times are ours (the paper gives none). Force and
# moment residual gains 30 1/s, joint residual gains 100 1/s (the paper's).
# The detector watches every residual channel of the centroid-joints observer
# (thresholds 10 times their RMS over a contact-free second) and reports each
# contact's start, end and fired channels (metrics.json: detection).
# Facility timing and sensors as paper_sect7_known_force.yaml, exact model.
model: lwr_satellite
duration: 10.0
random_seed: 0
sample_rate: 1000.0
dynamics_period: 0.005
log_period: 0.002
sensors: paper
initial_joint_positions_deg: [0, 40, 0, 60, 0, 110, 90]
cartesian_impedance: {frequency_hz: 2.0, damping_ratio: 1.0}
base_control: {mode: attitude_pd, frequency_hz: 0.5, damping_ratio: 1.0, cm_frequency_hz: 0.2}
contacts:
  - {body: ee, point: [0, 0, 0], force: [0, 0, 15], frame: end_effector, profile: half_sine, start: 1.5, end: 1.53}
  - {body: ee, point: [0, 0, 0], force: [0, 0, 15], frame: end_effector, profile: half_sine, start: 2.0, end: 2.03}
  - {body: ee, point: [0, 0, 0], force: [0, 0, 8], frame: end_effector, start: 2.8, end: 4.8}
  - {body: ee, point: [0, 0, 0], force: [0, 15, 0], frame: end_effector, profile: half_sine, start: 5.6, end: 5.63}
  - {body: ee, point: [0, 0, 0], force: [0, -15, 0], frame: end_effector, profile: half_sine, start: 6.1, end: 6.15}
  - {body: ee, point: [0, 0, 0], force: [0, 8, 0], frame: end_effector, start: 7.0, end: 9.0}
observers:
  - {name: centroid_joints, kind: centroid_joints, gains: {force: 30, moment: 30, joints: 100}}
estimates:
  - {name: cj_all, observer: centroid_joints, residuals: all, body: ee, frame: end_effector}
  - {name: cj_decoupled, observer: centroid_joints, residuals: decoupled, body: ee, frame: end_effector}
detector: {observer: centroid_joints, channels: all, threshold_multiple: 10,
           calibration_start: 0.3, calibration_end: 1.3, min_duration: 0.005, release_fraction: 0.5}
