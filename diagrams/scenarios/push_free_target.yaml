# Contacts that Drake's contact solver makes: the Sect. 7 end-effector impedance
# pushes a free-floating 100 kg target (a 0.4 m box, 0.5 mm in front of the end-effector's
# 0.05 m sphere) with its set-point 0.1 m inside it: a sustained contact with friction for
# about a second while the target is pushed away (and the bus's CM control keeps the robot
# from recoiling). A weak posture PD lets the end effector follow. Ideal sensors, true
# velocity and attitude: the estimates at the point of the sphere that touches (link 7
# frame) against the solver's own force. Observer gains 100/s: the force decays over the
# push, and a first-order observer lags it by tau dF/dt (6 % RMS at 50/s, 3.3 % at 100/s).
duration: 3.0
sample_rate: 200.0
initial_joint_positions_deg: [-3, 30, 0, 130, 0, -60, 0]
cartesian_impedance: {frequency_hz: 0.5, damping_ratio: 0.7, target_offset: [0.1, 0.0, 0.0]}
base_control: {mode: attitude_pd, frequency_hz: 0.5, damping_ratio: 1.0, cm_frequency_hz: 0.2}
joint_control: {frequency_hz: 0.05, damping_ratio: 1.0}
objects:
  - {name: target, shape: box, size: [0.4, 0.4, 0.4], mass: 100.0, xyz: [1.5849, -0.0699, 0.6443]}
observers:
  - {name: centroid_joints, kind: centroid_joints, gains: {force: 100, moment: 100, joints: 100}}
estimates:
  - {name: cj_decoupled, observer: centroid_joints, residuals: decoupled, force_only: true,
     body: link7, point: [-0.00867, 0.00262, 0.04917]}
  - {name: cj_all, observer: centroid_joints, residuals: all, force_only: true,
     body: link7, point: [-0.00867, 0.00262, 0.04917]}
# A soft, well-damped contact (a padded end-effector): the push does not bounce
contact_solver:
  robot: {stiffness: 2.0e4, dissipation: 30.0, friction: 0.5}
  objects: {stiffness: 2.0e4, dissipation: 30.0, friction: 0.5}
