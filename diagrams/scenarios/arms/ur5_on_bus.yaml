# A Universal Robots UR5 (example-robot-data's URDF: STL collision meshes, welded to a `world`
# link, which the loader removes) on a 200 kg bus, noiseless and continuous: a constant force
# on the forearm, then one at the wrist. The UR5's wrist is kinematically special (joint 1's
# axis through the base, joints 2-4 parallel): `orbital-contact inspect` shows which estimates
# are rank-deficient before the run.
# Needs the example-robot-data package (pip install example-robot-data, or the [test] extra).
model: package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf
robot:
  mount: {arm_root: base_link, mass: 200.0, inertia_diagonal: [30.0, 30.0, 30.0], size: [1.0, 1.0, 1.0],
          xyz: [0.0, 0.0, 0.5], rpy_deg: [0.0, 0.0, 0.0]}
  end_effector_frame: tool0
initial_joint_positions_deg: [10.0, -60.0, 90.0, -100.0, -80.0, 20.0]
duration: 1.6
sample_rate: 0.0
observers:
  - {name: bj, kind: base_joints, gains: {force: 30.0, moment: 30.0, joints: 30.0}}
  - {name: cj, kind: centroid_joints, gains: {force: 30.0, moment: 30.0, joints: 30.0}}
contacts:
  - {body: forearm_link, point: [0.05, 0.0, 0.2], force: [2.0, -1.5, 3.0], start: 0.2, end: 0.8}
  - {body: wrist_3_link, point: [0.0, 0.05, 0.0], force: [-1.0, 2.0, -1.5], start: 1.0, end: 1.6}
estimates:
  - {name: cj_forearm_all, observer: cj, residuals: all, body: forearm_link, point: [0.05, 0.0, 0.2]}
  - {name: cj_forearm_decoupled, observer: cj, residuals: decoupled, body: forearm_link, point: [0.05, 0.0, 0.2]}
  - {name: bj_forearm_all, observer: bj, residuals: all, body: forearm_link, point: [0.05, 0.0, 0.2]}
  - {name: cj_wrist_all, observer: cj, residuals: all, body: wrist_3_link, point: [0.0, 0.05, 0.0]}
  - {name: cj_wrist_decoupled, observer: cj, residuals: decoupled, body: wrist_3_link, point: [0.0, 0.05, 0.0]}
  - {name: bj_wrist_all, observer: bj, residuals: all, body: wrist_3_link, point: [0.0, 0.05, 0.0]}
