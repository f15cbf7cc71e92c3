# Two contacts that Drake's contact solver makes, on two links, in sequence: a capture in which
# a drifting target presses onto the end effector (link 7) and then onto the forearm (link 4)
# while the first contact holds. The target is a 500 kg body of which only a 0.9 m boom can
# touch the arm (a capsule of radius 2.5 cm; the body's mass and inertia about the boom's
# centre). The boom lies along the forearm on the inner side, 3.3 degrees off parallel, so the
# wrist's sphere, 6 cm proud of the forearm, meets it first and the boom's far end is 1.3 cm
# off link 4, 0.6 m from its distal end; drifting at 3 cm/s along the forearm's in-plane
# normal, it touches link 7 at about 2.58 s (after the detector's calibration) and, as it
# pushes the arm's joint PD back, link 4 about 0.4 s later. The bus holds the system CM (0.2 Hz)
# so the arm takes the push: both contacts grow to 9-10 N, and end at about 4.8-4.9 s when
# the target has been stopped and turned back. Padded, frictionless surfaces (2e3 N/m,
# Hunt-Crossley 20 s/m): the contacts do not bounce, the forces are normal (pushing, as the
# isolator assumes) and the integrator does not stall on stiction. Paper sensors and filters,
# the Fig. 5 detector and the isolator; the metrics compare with the solver's forces.
duration: 5.5
random_seed: 0
sample_rate: 200.0
sensors: paper
base_velocity: kalman
attitude: mekf
kalman_filter: {model: paper, initialization: converged}
attitude_filter: {initialization: converged}
initial_joint_positions_deg: [0, 40, 0, 110, 0, 45, 0]
base_control: {mode: attitude_pd, frequency_hz: 0.5, damping_ratio: 1.0, cm_frequency_hz: 0.2}
objects:
  - {name: target, shape: capsule, size: [0.025, 0.9], mass: 500.0, inertia_diagonal: [120, 120, 60],
     xyz: [1.3403, 0.0, 0.7962], rpy_deg: [0, 153.3, 0], velocity: [0, 0, 0, 0.02598, 0, 0.015]}
contact_solver:
  robot: {stiffness: 2.0e3, dissipation: 20.0, friction: 0.0}
  objects: {stiffness: 2.0e3, dissipation: 20.0, friction: 0.0}
observers:
  - {name: centroid_joints, kind: centroid_joints, gains: {force: 20, moment: 20, joints: 20}}
detector: {observer: centroid_joints, channels: decoupled, calibration_start: 0.5, calibration_end: 2.0}
isolator: {}
