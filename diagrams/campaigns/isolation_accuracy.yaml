# The isolation study (orbital-contact isolation-study) as a campaign:
# random contacts on links 2 to 7 (a point on the link's collision surface,
# 5 to 20 N within 60 degrees of the inward normal), a configuration within
# N(0, 5 deg) of q0 per joint, paper sensors, centroid-joints observer at
# 20 1/s, decoupled isolation (random_contact_isolation.yaml).
name: isolation_accuracy
scenario: scenarios/random_contact_isolation.yaml
seed: 5
samples: 200
parameters:
  - name: joint_angles
    path: initial_joint_positions_deg
    distribution: {kind: normal, mean: [0, 40, 0, 110, 0, 45, 0], std: 5.0}
  - name: contact   # after the joint angles: the force is drawn at them
    path: contacts[0]
    distribution: {kind: surface_contact, links: [link2, link3, link4, link5, link6, link7],
                   force_low: 5.0, force_high: 20.0, max_tilt_deg: 60}
metrics:
  - isolation.contacts[0].true_link
  - isolation.contacts[0].link
  - isolation.contacts[0].status
  - isolation.contacts[0].correct_link
  - isolation.contacts[0].point_error_m
  - isolation.contacts[0].force_error_N
  - isolation.contacts[0].force_error_relative
  - detection.contacts[0].delay_s
plots:
  - kind: isolation
    name: isolation
