# Base of the isolation campaign (campaigns/isolation_accuracy.yaml), the
# set-up of the isolation study (diagrams/campaigns/isolation_study.py): paper
# sensors, Kalman velocity, MEKF attitude, no joint motion, the
# centroid-joints observer at 20 1/s, the default detector calibrated on
# 0.5 to 1.8 s (the isolator measures the residual noise there too) and the
# default isolator (surface_fit). One contact from 2.0 to 2.8 s, which the
# campaign replaces by a random one on a body's exposed surface.
duration: 3.0
random_seed: 0
sample_rate: 200.0
sensors: paper
base_velocity: kalman
attitude: mekf
initial_joint_positions_deg: [0, 40, 0, 110, 0, 45, 0]
contacts:
  - {body: link4, point: [-0.0409, -0.0439, 0.65], force: [-10, 5, 8], torque: [0, 0, 0], start: 2.0, end: 2.8}
observers:
  - {name: centroid_joints, kind: centroid_joints, gains: {force: 20, moment: 20, joints: 20}}
detector: {observer: centroid_joints, calibration_start: 0.5, calibration_end: 1.8}
isolator: {}
