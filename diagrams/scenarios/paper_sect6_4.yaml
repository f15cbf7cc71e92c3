# Paper Sect. 6.4 (Fig. 5): force [-10, 5, 8] N on the surface of link 4 at
# mid-length (0.65 m along the link, on its 0.06 m radius where the force
# pushes into the surface at q0) from 2.5 s to 3.5 s,
# robot holding q0 = [0, 40, 0, 110, 0, 45, 0] deg and its attitude, gains
# 20 1/s. Here the contact point is given to the estimators; isolating it
# from the residuals is Sect. 5 (contact isolation).
duration: 6.0
random_seed: 0
sample_rate: 200.0
initial_joint_positions_deg: [0, 40, 0, 110, 0, 45, 0]
contacts:
  - {body: link4, point: [-0.0409, -0.0439, 0.65], force: [-10, 5, 8], torque: [0, 0, 0], start: 2.5, end: 3.5}
observers:
  - {name: base_joints, kind: base_joints, gains: {force: 20, moment: 20, joints: 20}}
  - {name: centroid_joints, kind: centroid_joints, gains: {force: 20, moment: 20, joints: 20}}
estimates:
  - {name: bj_all, observer: base_joints, residuals: all, body: link4, point: [-0.0409, -0.0439, 0.65]}
  - {name: cj_decoupled, observer: centroid_joints, residuals: decoupled, body: link4, point: [-0.0409, -0.0439, 0.65]}
