# A short chain: example-robot-data's Borinot, a 2.6 kg flying base carrying a 2-joint arm, free
# floating, noiseless. Its 3 + 2 decoupled residual rows are as many as one contact's 5 unknowns
# (force and surface point), so the isolator fits all 8 rows, and a 6-unknown estimate needs all
# rows (or force_only on the decoupled ones): `orbital-contact inspect` says so before the run.
# A push on the second link; the isolator does not know it.
# Needs the example-robot-data package (pip install example-robot-data, or the [test] extra).
model: package://example-robot-data/robots/borinot_description/urdf/borinot_flying_arm_2.urdf
robot:
  base_body: borinot__base_link
initial_joint_positions_deg: [20.0, 30.0]
duration: 3.0
sample_rate: 500.0
observers:
  - {name: cj, kind: centroid_joints, gains: {force: 30.0, moment: 30.0, joints: 30.0}}
contacts:
  - {body: flying_arm_2__link2, point: [-0.0051, -0.0647, -0.013], force: [0.0, 0.5, 0.0], start: 2.2, end: 2.9}
estimates:
  - {name: cj_all, observer: cj, residuals: all, body: flying_arm_2__link2, point: [-0.0051, -0.0647, -0.013]}
  - {name: cj_decoupled_force, observer: cj, residuals: decoupled, force_only: true, body: flying_arm_2__link2,
     point: [-0.0051, -0.0647, -0.013]}
detector: {observer: cj, channels: decoupled}
isolator: {}
