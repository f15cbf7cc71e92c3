# Contacts that Drake's contact solver makes: a 15 kg box (0.2 m), drifting at
# 0.1 m/s and tumbling slowly, hits link 4 of the paper robot near mid-length at about 2.5 s
# and bounces off (point contact, 1e5 N/m, Hunt-Crossley 2 s/m: a 40-50 ms impact of some
# 80 N). The paper's sensors and filters, the centroid-joints detector as in Fig. 5; the
# metrics compare with the solver's own forces (metrics.json: impacts, detection).
duration: 4.0
random_seed: 0
sample_rate: 200.0
sensors: paper
base_velocity: kalman
attitude: mekf
kalman_filter: {model: paper, initialization: converged}
attitude_filter: {initialization: converged}
initial_joint_positions_deg: [0, 40, 0, 110, 0, 45, 0]
objects:
  # 0.46 m from link 4's axis (0.3 m gap) and closing at 0.1 m/s along the link's normal
  - {name: target, shape: box, size: [0.2, 0.2, 0.2], mass: 15.0, xyz: [1.668, 0.0, 1.56],
     velocity: [0.02, 0.05, 0.1, -0.0866, 0.0, -0.05]}
observers:
  - {name: centroid_joints, kind: centroid_joints, gains: {force: 20, moment: 20, joints: 20}}
  - {name: base_joints, kind: base_joints, gains: {force: 20, moment: 20, joints: 20}}
detector: {observer: centroid_joints, channels: decoupled, calibration_start: 0.5, calibration_end: 2.0}
isolator: {}
