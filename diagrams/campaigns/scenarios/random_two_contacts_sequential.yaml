# Base of the isolation campaign isolation_two_contacts_sequential.yaml
# (orbital-contact isolation-study --contacts 2 --arrival sequential): the
# set-up of random_contact_isolation.yaml (paper sensors, Kalman velocity, MEKF
# attitude, no joint motion, the centroid-joints observer at 20 1/s, the default
# detector calibrated on 0.5 to 1.8 s and the default isolator) with 2 contacts,
# contact k (from 0) arrives at 2.0 + 0.8 k s while the earlier ones go on, and
# all end at 3.6 s: each new contact has 0.8 s alone with the ones before it.
# The campaign replaces each contact's body, point and force by a random one on
# a body's exposed surface (each on a body of its own); the times stay these.
duration: 3.8
random_seed: 0
sample_rate: 200.0
sensors: paper
base_velocity: kalman
attitude: mekf
initial_joint_positions_deg: [0, 40, 0, 110, 0, 45, 0]
contacts:
  - {body: link4, point: [-0.0409, -0.0439, 0.65], force: [-10, 5, 8], torque: [0, 0, 0], start: 2.0, end: 3.6}
  - {body: link6, point: [0.0235, -0.0442, 0.0409], force: [0.5, 8.5, -5.2], torque: [0, 0, 0], start: 2.8, end: 3.6}
observers:
  - {name: centroid_joints, kind: centroid_joints, gains: {force: 20, moment: 20, joints: 20}}
detector: {observer: centroid_joints, calibration_start: 0.5, calibration_end: 1.8}
isolator: {}
