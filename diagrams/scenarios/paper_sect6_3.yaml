# Paper Sect. 6.3 set-up, noiseless: force [-10, 5, 8] N at the end-effector
# from 2.5 s to 3.5 s, all gains 30 1/s, both observers, all and decoupled
# residuals, ideal measurements and the true base velocity: every estimate
# is then exact once settled. paper_fig3_fig4.yaml is the same contact
# with the paper's sensors, filters and joint motion.
duration: 6.0
random_seed: 0
sample_rate: 200.0
initial_joint_positions_deg: [-3, 30, 0, 130, 0, -60, 0]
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
