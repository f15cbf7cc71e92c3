# Impacts that Drake's contact solver makes: a box (0.2 m, as in impact_tumbling_target.yaml)
# of 10-20 kg, at 0.05-0.15 m/s, tumbling slowly, aimed at a random exposed point of links 2-7
# within 45 degrees of its inward normal, reaching it at about 2.5 s (after the detector's
# calibration). Paper sensors, Kalman velocity, MEKF attitude, the Fig. 5 detector and the
# isolator (which isolates an impact from its integrated residuals). Per case: the solver's
# event (peak force, duration, hit body), the observers' impulse ratios (their integrated
# force and moment rows over the true impulse and angular impulse), detection delay, and the
# isolated body and its point error.
name: impacts
scenario: ../scenarios/impact_tumbling_target.yaml
seed: 18
samples: 60
parameters:
  - name: target
    path: objects[0]
    distribution: {kind: object_impact, links: [link2, link3, link4, link5, link6, link7],
                   mass_low: 10.0, mass_high: 20.0, speed_low: 0.05, speed_high: 0.15, arrival_s: 2.5,
                   max_tilt_deg: 45}
metrics:
  - impacts[0].start
  - impacts[0].peak_force_n
  - impacts[0].duration_s
  - impacts[0].body
  - impacts[0].impulse_ns
  - impacts[0].observers.centroid_joints.impulse_ratio
  - impacts[0].observers.base_joints.impulse_ratio
  - impacts[0].observers.centroid_joints.angular_impulse_ratio
  - impacts[0].observers.base_joints.angular_impulse_ratio
  - impacts[0].isolation.status
  - impacts[0].isolation.true_body
  - impacts[0].isolation.body
  - impacts[0].isolation.point_error_m
  - detection.contacts[0].delay_s
  - detection.false_alarms
plots:
  - kind: cases
    name: impulse_ratio
    x: impacts[0].peak_force_n
    y: ["impacts[0].observers.centroid_joints.angular_impulse_ratio",
        "impacts[0].observers.base_joints.angular_impulse_ratio", "impacts[0].observers.centroid_joints.impulse_ratio"]
