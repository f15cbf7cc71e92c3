# The Sect. 6.3 comparison (paper_fig3_fig4.yaml) as a function of the
# velocity filter's jumps. The paper: once converged, the velocity estimate
# "may vary suddenly of few mm/s" at the 3 Hz camera updates, and those
# jumps degrade every residual that reads the base linear velocity (all of
# eq. 5's, and the centroid-joints force residual), not the centroid-joints
# angular and joint residuals of the decoupled estimate (eq. 25).
#
# Both velocity filters, converged at the start: `paper` (eqs. 37-38, no
# bias state) and `bias_estimating`, each with its velocity process noise
# scaled from 0.03 to 10 times its rule (the paper model's covers the
# 3 mm/s^2 accelerometer bias it does not model), which moves the jumps
# from a tenth of a mm/s to beyond 10 mm/s; and a camera outage over the
# whole contact (2.0 to 3.6 s), the paper's "occlusions of the camera".
# 10 seeds per grid point, the same 10 everywhere (paired comparisons).
name: filter_quality
scenario: ../scenarios/paper_fig3_fig4.yaml
seed: 14
samples: 10
parameters:
  - name: model
    path: kalman_filter.model
    values: [paper, bias_estimating]
  - name: process_noise_scale
    path: kalman_filter.process_noise_scale
    values: [0.03, 0.3, 1.0, 3.0, 10.0]
  - name: camera_outage
    path: faults
    values: [[], [{kind: camera_outage, start: 2.0, end: 3.6}]]
metrics:
  - filters.kalman_filter.jump_median_m_s
  - filters.kalman_filter.jump_p95_m_s
  - filters.kalman_filter.jump_max_m_s
  - filters.kalman_filter.velocity_error_rms_m_s
  - filters.kalman_filter.velocity_sigma_m_s
  - filters.kalman_filter.nees_mean
  - estimates.bj_all.force_rms_norm
  - estimates.cj_all.force_rms_norm
  - estimates.bj_decoupled.force_rms_norm
  - estimates.cj_decoupled.force_rms_norm
  - estimates.bj_all.peak_force_outside_contact
  - estimates.cj_all.peak_force_outside_contact
  - estimates.bj_decoupled.peak_force_outside_contact
  - estimates.cj_decoupled.peak_force_outside_contact
  - comparison.decoupled.force_rms_ratio
  - comparison.all.force_rms_ratio
plots:
  - kind: scatter
    name: error_vs_jump
    x: filters.kalman_filter.jump_p95_m_s
    y: [estimates.bj_all.force_rms_norm, estimates.cj_all.force_rms_norm,
        estimates.bj_decoupled.force_rms_norm, estimates.cj_decoupled.force_rms_norm]
    group: camera_outage
    log_x: true
    log_y: true
    x_span: [0.002, 0.005]
    x_span_label: "the paper's \"few mm/s\""
    title: "Force error RMS during contact [N] against the velocity filter's 95th-percentile jump [m/s]"
  - kind: versus
    name: ratio_vs_scale
    x: process_noise_scale
    group: model
    log_x: true
    y: [comparison.decoupled.force_rms_ratio]
    title: "Decoupled force error RMS, base-joints / centroid-joints"
