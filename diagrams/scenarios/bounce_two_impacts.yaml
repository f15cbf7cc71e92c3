# A bounce by hand: a 40 ms half-sine impact (30 N peak) on link 4 at 2.5 s, then one on the
# wrist (link 7) 0.1 s after the first ends, while the residuals of the first still decay (a
# 20/s observer settles in 0.15 s). The isolator follows the running impulse (the exact
# integral of the external generalized force, observers.contacts.impulse): each impact is a
# burst of its own, isolated on its own impulse, and listed as its own contact. Paper noise,
# Kalman-filter velocity, MEKF attitude, centroid-joints observer at 20 1/s. The points and
# directions are those of two_sustained_contacts.yaml.
duration: 3.4
random_seed: 0
sample_rate: 200.0
sensors: paper
base_velocity: kalman
attitude: mekf
kalman_filter: {model: paper, initialization: converged}
attitude_filter: {initialization: converged}
initial_joint_positions_deg: [0, 40, 0, 110, 0, 45, 0]
contacts:
  - {body: link4, point: [-0.0409, -0.0439, 0.65], force: [-30, 15, 24], torque: [0, 0, 0], profile: half_sine,
     start: 2.5, end: 2.54}
  - {body: link7, point: [0.0455, 0.0144, 0.0148], force: [33.81, 3.87, -11.76], torque: [0, 0, 0],
     profile: half_sine, start: 2.64, end: 2.68}
observers:
  - {name: centroid_joints, kind: centroid_joints, gains: {force: 20, moment: 20, joints: 20}}
detector: {observer: centroid_joints, channels: decoupled, calibration_start: 0.5, calibration_end: 2.0}
isolator: {}
