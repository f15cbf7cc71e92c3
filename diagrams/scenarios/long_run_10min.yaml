# Ten minutes without contact: the paper's sensors and filters, joints 1 and 4
# going back and forth on trapezoidal profiles, the contact detector on the
# centroid-joints decoupled residuals. Logged every 50 ms (decimated) so the
# logs stay small: 12,000 samples.
duration: 600.0
random_seed: 0
sample_rate: 200.0
log_period: 0.05
sensors: paper
base_velocity: kalman
attitude: mekf
initial_joint_positions_deg: [-3, 30, 0, 130, 0, -60, 0]
joint_motions:
  - {joint: 1, start: 1.0, displacement_deg: 30, max_velocity_deg: 12, acceleration_deg: 24, repeat_every: 5.0}
  - {joint: 4, start: 1.5, displacement_deg: -20, max_velocity_deg: 10, acceleration_deg: 20, repeat_every: 5.0}
observers:
  - {name: centroid_joints, kind: centroid_joints, gains: {force: 30, moment: 30, joints: 30}}
detector: {observer: centroid_joints, channels: decoupled, calibration_start: 0.5, calibration_end: 6.0}
