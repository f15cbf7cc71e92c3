# Which observer gain to fly: force error during contact and peak force
# outside contact against the gain, for both observers and both residual
# sets, in the Sect. 6.3 scenario with the paper's sensors
# (paper_fig3_fig4.yaml). One gain for every residual group of both
# observers; both observers run in the same simulation, so they see the
# same sensor noise. 10 samples (scenario seeds) per gain, the same 10 at
# every gain. The contact is lengthened to 2.5 s (2.5 to 5.0 s) so that at
# 5 1/s, whose settling time is 5 time constants = 1 s, the error during
# settled contact is still measured.
name: gain_tradeoff
scenario: ../scenarios/paper_fig3_fig4.yaml
seed: 6
samples: 10
parameters:
  - name: gain
    paths: ["observers[0].gains.force", "observers[0].gains.moment", "observers[0].gains.joints",
            "observers[1].gains.force", "observers[1].gains.moment", "observers[1].gains.joints"]
    values: [5, 10, 20, 30, 50, 100, 200]   # 1/s
  - name: contact_end
    path: contacts[0].end
    values: [5.0]   # s
metrics:
  - estimates.bj_all.force_rms_norm
  - estimates.cj_all.force_rms_norm
  - estimates.bj_decoupled.force_rms_norm
  - estimates.cj_decoupled.force_rms_norm
  - estimates.bj_all.peak_force_outside_contact
  - estimates.cj_all.peak_force_outside_contact
  - estimates.bj_decoupled.peak_force_outside_contact
  - estimates.cj_decoupled.peak_force_outside_contact
plots:
  - kind: versus
    name: gain_force_rms
    x: gain
    log_x: true
    log_y: true
    y: [estimates.bj_all.force_rms_norm, estimates.cj_all.force_rms_norm,
        estimates.bj_decoupled.force_rms_norm, estimates.cj_decoupled.force_rms_norm]
    title: "Force error RMS during contact [N]"
  - kind: versus
    name: gain_peak_outside
    x: gain
    log_x: true
    log_y: true
    y: [estimates.bj_all.peak_force_outside_contact, estimates.cj_all.peak_force_outside_contact,
        estimates.bj_decoupled.peak_force_outside_contact, estimates.cj_decoupled.peak_force_outside_contact]
    title: "Peak force estimate outside contact [N]"
