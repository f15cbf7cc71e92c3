# Base of the detection campaign (campaigns/detection_roc.yaml): the
# Sect. 6.3 set-up (paper sensors, Kalman velocity, MEKF attitude, joints 1
# and 4 moving from 1 s to about 4 s) with one observer and its detector,
# calibrated on 0.5 to 2.0 s. One contact from 4.0 to 4.8 s, which the
# campaign replaces by a random one; the false-alarm window is the rest of
# the run after calibration (2.0 to 4.0 s and from 4.8 s + 5 time constants).
# The filters start converged; the velocity filter is the paper's, as in
# paper_fig3_fig4.yaml (a few mm/s jumps at the camera updates).
duration: 6.0
random_seed: 0
sample_rate: 200.0
sensors: paper
base_velocity: kalman
attitude: mekf
kalman_filter: {model: paper}
initial_joint_positions_deg: [-3, 30, 0, 130, 0, -60, 0]
joint_motions:
  - {joint: 1, start: 1.0, displacement_deg: 30, max_velocity_deg: 12, acceleration_deg: 24}
  - {joint: 4, start: 1.5, displacement_deg: -20, max_velocity_deg: 10, acceleration_deg: 20}
contacts:
  - {body: link4, point: [0, 0, 0.3], force: [-5, 3, 4], torque: [0, 0, 0], start: 4.0, end: 4.8}
observers:
  - {name: observer, kind: centroid_joints, gains: {force: 20, moment: 20, joints: 20}}
detector: {observer: observer, channels: decoupled, threshold_multiple: 10, calibration_start: 0.5, calibration_end: 2.0}
