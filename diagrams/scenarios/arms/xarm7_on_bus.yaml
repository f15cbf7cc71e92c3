# A UFactory xArm 7 (example-robot-data's URDF: STL collision meshes, welded to a `world`
# link, which the loader removes) on a 200 kg bus, noiseless and continuous: a constant force
# on link 4 (the elbow), then one at link 7 (the flange). The joint PD at 8 Hz: at the default
# 1.5 Hz the flange push (5 cm off the roll axis of joint 7, whose inertia is small) would spin
# joint 7 by about 240 deg (`orbital-contact run` warns so before the run).
# Needs the example-robot-data package (pip install example-robot-data, or the [test] extra).
model: package://example-robot-data/robots/xarm_description/urdf/xarm7.urdf
robot:
  mount: {arm_root: link_base, mass: 200.0, inertia_diagonal: [30.0, 30.0, 30.0], size: [1.0, 1.0, 1.0],
          xyz: [0.0, 0.0, 0.5], rpy_deg: [0.0, 0.0, 0.0]}
  end_effector_frame: link7
initial_joint_positions_deg: [0.0, -20.0, 0.0, 60.0, 0.0, 80.0, 0.0]
duration: 1.6
joint_control: {frequency_hz: 8.0}
sample_rate: 0.0
observers:
  - {name: bj, kind: base_joints, gains: {force: 30.0, moment: 30.0, joints: 30.0}}
  - {name: cj, kind: centroid_joints, gains: {force: 30.0, moment: 30.0, joints: 30.0}}
contacts:
  - {body: link4, point: [0.05, 0.0, 0.2], force: [2.0, -1.5, 3.0], start: 0.2, end: 0.8}
  - {body: link7, point: [0.0, 0.05, 0.0], force: [-1.0, 2.0, -1.5], start: 1.0, end: 1.6}
estimates:
  - {name: cj_link4_all, observer: cj, residuals: all, body: link4, point: [0.05, 0.0, 0.2]}
  - {name: cj_link4_decoupled, observer: cj, residuals: decoupled, body: link4, point: [0.05, 0.0, 0.2]}
  - {name: bj_link4_all, observer: bj, residuals: all, body: link4, point: [0.05, 0.0, 0.2]}
  - {name: cj_link7_all, observer: cj, residuals: all, body: link7, point: [0.0, 0.05, 0.0]}
  - {name: cj_link7_decoupled, observer: cj, residuals: decoupled, body: link7, point: [0.0, 0.05, 0.0]}
  - {name: bj_link7_all, observer: bj, residuals: all, body: link7, point: [0.0, 0.05, 0.0]}
