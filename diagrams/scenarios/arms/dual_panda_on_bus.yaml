# Two Panda arms on one 300 kg servicing bus, from Drake model directives (dual_panda.dmd.yaml),
# observed as one robot of 14 joints; noiseless and continuous: a constant force on the left
# forearm, then one at the right hand. Both observers and their estimates at each contact point.
# Needs the example-robot-data package (pip install example-robot-data, or the [test] extra).
model: dual_panda.dmd.yaml
robot:
  mount: {mass: 300.0, inertia_diagonal: [45.0, 45.0, 45.0], size: [1.0, 1.2, 1.0], xyz: [0.0, 0.0, 0.5]}
  end_effector_frame: right/panda_hand_tcp
  weld_joints: [left/panda_finger_joint1, left/panda_finger_joint2, right/panda_finger_joint1, right/panda_finger_joint2]
initial_joint_positions_deg: [0.0, -30.0, 0.0, -120.0, 0.0, 100.0, 45.0, 0.0, -30.0, 0.0, -120.0, 0.0, 100.0, 45.0]
duration: 1.6
sample_rate: 0.0
observers:
  - {name: bj, kind: base_joints, gains: {force: 30.0, moment: 30.0, joints: 30.0}}
  - {name: cj, kind: centroid_joints, gains: {force: 30.0, moment: 30.0, joints: 30.0}}
contacts:
  - {body: left/panda_link4, point: [-0.0616, -0.0086, 0.0706], force: [2.0, -1.5, 3.0], start: 0.2, end: 0.8}
  - {body: right/panda_link7, point: [0.0, 0.05, 0.05], force: [-1.0, 2.0, -1.5], start: 1.0, end: 1.6}
estimates:
  - {name: cj_left_all, observer: cj, residuals: all, body: left/panda_link4, point: [-0.0616, -0.0086, 0.0706]}
  - {name: cj_left_decoupled, observer: cj, residuals: decoupled, body: left/panda_link4, point: [-0.0616, -0.0086, 0.0706]}
  - {name: bj_left_all, observer: bj, residuals: all, body: left/panda_link4, point: [-0.0616, -0.0086, 0.0706]}
  - {name: cj_right_all, observer: cj, residuals: all, body: right/panda_link7, point: [0.0, 0.05, 0.05]}
  - {name: cj_right_decoupled, observer: cj, residuals: decoupled, body: right/panda_link7, point: [0.0, 0.05, 0.05]}
  - {name: bj_right_all, observer: bj, residuals: all, body: right/panda_link7, point: [0.0, 0.05, 0.05]}
