# The isolation study with 3 contacts, sequential
# (orbital-contact isolation-study --contacts 3 --arrival sequential): as
# isolation_accuracy.yaml (random joint angles, random contacts on the exposed
# surfaces of the base and links 1 to 7, 5 to 20 N within 60 degrees of the
# inward normal) with 3 contacts arriving at 2.0, 2.8, 3.6 s and all ending at
# 4.4 s (scenarios/random_three_contacts_sequential.yaml), each on a body that
# no earlier contact of the case is on. The first two parameters are
# isolation_accuracy.yaml's: with the same seed, contact 0 of case k is that
# study's contact of case k.
name: isolation_three_contacts_sequential
scenario: scenarios/random_three_contacts_sequential.yaml
seed: 5
samples: 200
parameters:
  - name: joint_angles
    path: initial_joint_positions_deg
    distribution: {kind: normal, mean: [0, 40, 0, 110, 0, 45, 0], std: 5.0}
  - name: contact0   # after the joint angles: the point and force are drawn at them
    path: contacts[0]
    distribution: {kind: surface_contact, links: [base, link1, link2, link3, link4, link5, link6, link7],
                   force_low: 5.0, force_high: 20.0, max_tilt_deg: 60}
  - name: contact1   # after contact0: a body it is not on
    path: contacts[1]
    distribution: {kind: surface_contact, links: [base, link1, link2, link3, link4, link5, link6, link7],
                   force_low: 5.0, force_high: 20.0, max_tilt_deg: 60,
                   distinct_from: ['contacts[0]']}
  - name: contact2   # after contact0 and contact1: a body neither is on
    path: contacts[2]
    distribution: {kind: surface_contact, links: [base, link1, link2, link3, link4, link5, link6, link7],
                   force_low: 5.0, force_high: 20.0, max_tilt_deg: 60,
                   distinct_from: ['contacts[0]', 'contacts[1]']}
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
  - isolation.contacts[1].true_body
  - isolation.contacts[1].body
  - isolation.contacts[1].status
  - isolation.contacts[1].candidates
  - isolation.contacts[1].margin
  - isolation.contacts[1].noiseless_margin
  - isolation.contacts[1].identifiable
  - isolation.contacts[1].correct_body
  - isolation.contacts[1].point_error_m
  - isolation.contacts[1].point_sigma_m
  - isolation.contacts[1].noiseless_point_sigma_m
  - isolation.contacts[1].point_within_probability
  - isolation.contacts[1].force_error_N
  - isolation.contacts[1].force_error_relative
  - isolation.contacts[1].own_force_error_relative
  - isolation.contacts[1].stability
  - detection.contacts[1].delay_s
  - isolation.contacts[2].true_body
  - isolation.contacts[2].body
  - isolation.contacts[2].status
  - isolation.contacts[2].candidates
  - isolation.contacts[2].margin
  - isolation.contacts[2].noiseless_margin
  - isolation.contacts[2].identifiable
  - isolation.contacts[2].correct_body
  - isolation.contacts[2].point_error_m
  - isolation.contacts[2].point_sigma_m
  - isolation.contacts[2].noiseless_point_sigma_m
  - isolation.contacts[2].point_within_probability
  - isolation.contacts[2].force_error_N
  - isolation.contacts[2].force_error_relative
  - isolation.contacts[2].own_force_error_relative
  - isolation.contacts[2].stability
  - detection.contacts[2].delay_s
  # the case's: isolated answers that match no true contact, contacts the isolator reported
  - isolation.extra_isolated
  - isolation.count_reported
plots:
  - kind: isolation
    name: isolation
