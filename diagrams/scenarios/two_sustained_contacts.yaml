# Two contacts in sequence with prescribed forces: the Fig. 5 push on link 4
# from 2.5 s, then a second push on link 7 (the wrist) from 3.5 s while the
# first one holds, both released at 5.0 s. The isolator answers the first
# contact from its settled data, sees by its change test that the first
# contact no longer explains the residuals once the second begins, and
# isolates the second with the first one's point held on its body (only its
# force is refitted). Paper noise, Kalman-filter velocity, MEKF attitude,
# centroid-joints observer at 20 1/s, decoupled rows. ``known_points`` estimates
# the two forces at their points as if they were known in advance (a grasp's
# fingers), from the same residuals (ContactForcesEstimator).
duration: 5.5
random_seed: 0
sample_rate: 200.0
sensors: paper
base_velocity: kalman
attitude: mekf
kalman_filter: {model: paper, initialization: converged}
attitude_filter: {initialization: converged}
initial_joint_positions_deg: [0, 40, 0, 110, 0, 45, 0]
contacts:
  - {body: link4, point: [-0.0409, -0.0439, 0.65], force: [-10, 5, 8], torque: [0, 0, 0], start: 2.5, end: 5.0}
  - {body: link7, point: [0.0455, 0.0144, 0.0148], force: [11.27, 1.29, -3.92], torque: [0, 0, 0], start: 3.5, end: 5.0}
observers:
  - {name: centroid_joints, kind: centroid_joints, gains: {force: 20, moment: 20, joints: 20}}
contact_forces:
  - name: known_points
    observer: centroid_joints
    contacts: [{body: link4, point: [-0.0409, -0.0439, 0.65]}, {body: link7, point: [0.0455, 0.0144, 0.0148]}]
detector: {observer: centroid_joints, channels: decoupled, calibration_start: 0.5, calibration_end: 2.0}
isolator: {}
