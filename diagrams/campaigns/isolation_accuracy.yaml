# The isolation study (orbital-contact isolation-study) as a campaign:
# random contacts on the base and on links 1 to 7 (a point drawn uniformly on
# the body's exposed collision surface at the case's joint angles, 5 to 20 N
# within 60 degrees of the inward normal), a configuration within
# N(0, 5 deg) of q0 per joint, paper sensors, centroid-joints observer at
# 20 1/s, the default isolator (random_contact_isolation.yaml). Each case is
# labelled identifiable or ambiguous by geometry by its noiseless margin.
name: isolation_accuracy
scenario: scenarios/random_contact_isolation.yaml
seed: 5
samples: 200
parameters:
  - name: joint_angles
    path: initial_joint_positions_deg
    distribution: {kind: normal, mean: [0, 40, 0, 110, 0, 45, 0], std: 5.0}
  - name: contact   # after the joint angles: the point and force are drawn at them
    path: contacts[0]
    distribution: {kind: surface_contact, links: [base, link1, link2, link3, link4, link5, link6, link7],
                   force_low: 5.0, force_high: 20.0, max_tilt_deg: 60}
metrics:
  - isolation.contacts[0].true_body
  - isolation.contacts[0].body
  - isolation.contacts[0].status
  - isolation.contacts[0].candidates
  - isolation.contacts[0].margin
  - isolation.contacts[0].noiseless_margin
  - isolation.contacts[0].identifiable
  - isolation.contacts[0].correct_body
  - isolation.contacts[0].point_error_m
  - isolation.contacts[0].point_sigma_m
  - isolation.contacts[0].noiseless_point_sigma_m
  - isolation.contacts[0].point_within_probability
  - isolation.contacts[0].force_error_N
  - isolation.contacts[0].force_error_relative
  - isolation.contacts[0].own_force_error_relative
  - isolation.contacts[0].stability
  - detection.contacts[0].delay_s
  - isolation.count_reported
  - isolation.extra_isolated
plots:
  - kind: isolation
    name: isolation
