# Detection rate against false alarms as the threshold multiple varies, for
# both observers: contacts of 2 to 20 N at a random point on the surface of
# a random link (2 to 7; force drawn pushing into the surface at the initial
# joint angles), in random_contact_detection.yaml (paper sensors, joint
# motion). Every threshold and observer sees the same 10 contacts and noise
# seeds. A contact is detected if the flag rises during it; a false alarm
# is a rise outside every contact window (see diagrams/views/outputs.py).
name: detection_roc
scenario: scenarios/random_contact_detection.yaml
seed: 7
samples: 10
parameters:
  - name: observer
    path: observers[0].kind
    values: [base_joints, centroid_joints]
  - name: threshold_multiple
    path: detector.threshold_multiple
    values: [2, 3, 4, 5, 6, 8, 10, 15, 20]
  - name: contact
    path: contacts[0]
    distribution: {kind: surface_contact, links: [link2, link3, link4, link5, link6, link7],
                   force_low: 2.0, force_high: 20.0, max_tilt_deg: 60}
metrics:
  - detection.contacts[0].detected_at
  - detection.contacts[0].delay_s
  - detection.false_alarms
plots:
  - kind: roc
    name: detection_roc
    x: threshold_multiple
    group: observer
    detected: detection.contacts[0].detected_at
    false_alarms: detection.false_alarms
    title: "Detection against false alarms (threshold multiple 2 to 20)"
