# The smoke run (1 s, a contact on the end-effector from 0.3 to 0.7 s, both
# observers) with the paper's sensor noise, so the seed matters: the base of
# the campaign tests and the throughput benchmark.
duration: 1.0
random_seed: 0
sample_rate: 200.0
sensors: paper
initial_joint_positions_deg: [-3, 30, 0, 130, 0, -60, 0]
contacts:
  - {body: link7, point: [0, 0, 0], force: [-10, 5, 8], torque: [0, 0, 0], start: 0.3, end: 0.7}
observers:
  - {name: base_joints, kind: base_joints, gains: {force: 30, moment: 30, joints: 30}}
  - {name: centroid_joints, kind: centroid_joints, gains: {force: 30, moment: 30, joints: 30}}
estimates:
  - {name: bj_all, observer: base_joints, residuals: all, body: link7, point: [0, 0, 0]}
  - {name: cj_decoupled, observer: centroid_joints, residuals: decoupled, body: link7, point: [0, 0, 0]}
