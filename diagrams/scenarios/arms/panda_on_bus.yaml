# A Franka Emika Panda (example-robot-data's URDF: STL collision meshes, no transmissions,
# prismatic mimic fingers) on a 200 kg bus, noiseless and continuous: a constant force on
# a middle link (link 4), then one at the hand. `orbital-contact inspect` this file first.
# Needs the example-robot-data package (pip install example-robot-data, or the [test] extra).
model: package://example-robot-data/robots/panda_description/urdf/panda.urdf
robot:
  mount: {arm_root: panda_link0, mass: 200.0, inertia_diagonal: [30.0, 30.0, 30.0], size: [1.0, 1.0, 1.0],
          xyz: [0.0, 0.0, 0.5], rpy_deg: [0.0, 0.0, 0.0]}
  end_effector_frame: panda_hand_tcp
  weld_joints: [panda_finger_joint1, panda_finger_joint2]
initial_joint_positions_deg: [0.0, -30.0, 0.0, -120.0, 0.0, 100.0, 45.0]
duration: 1.6
sample_rate: 0.0
observers:
  - {name: bj, kind: base_joints, gains: {force: 30.0, moment: 30.0, joints: 30.0}}
  - {name: cj, kind: centroid_joints, gains: {force: 30.0, moment: 30.0, joints: 30.0}}
contacts:
  - {body: panda_link4, point: [-0.05, 0.03, 0.0], force: [2.0, -1.5, 3.0], start: 0.2, end: 0.8}
  - {body: panda_hand, point: [0.0, 0.0, 0.05], force: [-1.0, 2.0, -1.5], start: 1.0, end: 1.6}
estimates:
  - {name: cj_link4_all, observer: cj, residuals: all, body: panda_link4, point: [-0.05, 0.03, 0.0]}
  - {name: cj_link4_decoupled, observer: cj, residuals: decoupled, body: panda_link4, point: [-0.05, 0.03, 0.0]}
  - {name: bj_link4_all, observer: bj, residuals: all, body: panda_link4, point: [-0.05, 0.03, 0.0]}
  - {name: cj_hand_all, observer: cj, residuals: all, body: panda_hand, point: [0.0, 0.0, 0.05]}
  - {name: cj_hand_decoupled, observer: cj, residuals: decoupled, body: panda_hand, point: [0.0, 0.0, 0.05]}
  - {name: bj_hand_all, observer: bj, residuals: all, body: panda_hand, point: [0.0, 0.0, 0.05]}
