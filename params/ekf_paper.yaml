# ekf_tracker preset `paper`: R and Q exactly as the paper's section 3.2:
# R = diag(0.005^2, 0.005^2, 0.005^2, 0.0005^2) in pose mode (markers mode: 0.005^2 per
# marker coordinate); Q = diag(0.01, 0.01, 0.01, 0.001) for every derivative order,
# added once per prediction step; the measurement covariance is not used.
# (snap_density is unused with process_model per_step.)
# Written by `python -m lsvls_bringup.params_files --write`.
# Run: python -m ekf_tracker.ekf_node --ros-args --params-file params/ekf_paper.yaml

ekf_tracker:
  ros__parameters:
    # rig file (params/rig.yaml format: cameras, route, marker layout); '' = the default
    # params/rig.yaml [-] (read-only)
    rig_file: ''
    # markers: fuse /winder/markers (9-vector, nonlinear h); pose: fuse /winder/pose_measured (H
    # = [I4 0]); pixels: fuse each camera's /camera_NN/blobs on its own (pixel_front; no bias
    # states) [-] one of: markers, pose, pixels (read-only)
    measurement_mode: 'markers'
    # pixels mode: one-sigma noise of a blob centre [px], range [0.01, 100.0] (read-only)
    pixel_sigma_px: 0.5773502691896257
    # pixels mode: learn each camera's constant stamp offset from the pixel innovations [-]
    # (read-only)
    estimate_time_offsets: true
    # pixels mode: sigma of the awake cameras' common stamp delay, which no image shows; its
    # share (velocity x sigma) is added to the published pose covariance [s], range [0.0, 1.0]
    # (read-only)
    time_base_sigma_s: 0.0021213203435596424
    # rate of /winder/odom from the prediction alone while no measurement comes (each accepted
    # measurement publishes at once) [Hz], range [1.0, 1000.0] (read-only)
    prediction_rate_hz: 50.0
    # most /winder/odom messages a second (a measurement within 1/this of the last message is
    # published 1/this after it) [Hz], range [1.0, 10000.0] (read-only)
    max_publish_rate_hz: 200.0
    # publish the journal of every input and publish on /ekf_tracker/inputs
    # (ekf_tracker.tracker; the main job records it, and `python -m lsvls_bringup.journal_replay
    # BAG` reproduces /winder/odom from it) [-] (read-only)
    record_inputs: true
    # world frame of the pose [-] (read-only)
    frame_id: 'map'
    # frame of the twist [-] (read-only)
    child_frame_id: 'winder_base'
    # look-ahead of /winder/pose_predicted; 0 = not published [s], range [0.0, 10.0] (read-only)
    lookahead_s: 0.5
    # stop publishing this long after the last accepted measurement (odometry would be pure
    # extrapolation) [s], range [0.01, 60.0] (read-only)
    publish_timeout_s: 1.0
    # variance written for roll, pitch, wx, wy (not estimated: planar winder) [rad^2,
    # rad^2/s^2], range [0.0, 1000000000000.0] (read-only)
    unobserved_variance: 1000000.0
    # added to the published x, y and yaw variances (odom, pose_predicted; not to the filter):
    # an error the filter does not model; 0 with the bias states of the tuned preset
    # (bias_sigma) [m^2, m^2, rad^2], range [0.0, 1.0] (read-only)
    pose_variance_floor: [0.0, 0.0, 0.0]
    # white_snap: Q from continuous white snap with snap_density; per_step: Q = diag(q_per_step)
    # once per prediction (paper) [-] one of: white_snap, per_step (read-only)
    process_model: 'per_step'
    # diagonal of the per-step Q, order [x y z th | vx vy vz w | ax .. | jx ..] [squared state
    # units], range [0.0, 1000000.0] (read-only)
    q_per_step: [0.01, 0.01, 0.01, 0.001, 0.01, 0.01, 0.01, 0.001, 0.01, 0.01, 0.01, 0.001, 0.01, 0.01, 0.01, 0.001]
    # white-snap spectral densities of x, y, z and theta [m^2/s^7, rad^2/s^7], range [0.0,
    # 1000000.0] (read-only)
    snap_density: [0.00017562916480688985, 0.00017562916480688985, 1.0762614929166307e-11, 8.000013201785174e-05]
    # R = covariance sent with each measurement (else the fixed r_pose / r_marker) [-] (read-
    # only)
    use_measurement_covariance: false
    # fixed R diagonal of the pose mode (x y z theta) [m^2, rad^2], range [0.0, 1.0] (read-only)
    r_pose: [2.5e-05, 2.5e-05, 2.5e-05, 2.5e-07]
    # fixed variance of each marker coordinate (markers mode) [m^2], range [1.0e-12, 1.0] (read-
    # only)
    r_marker: 2.5e-05
    # chi-square gate probability; 1.0 = no gating [-], range [0.5, 1.0] (read-only)
    gate_probability: 0.9999
    # factor on each measurement's own covariance (use_measurement_covariance) [-], range
    # [0.001, 1000.0] (read-only)
    measurement_cov_scale: 1.0
    # this many gated measurements in a row re-initialise the filter (a jump) [-], range [1,
    # 100000] (read-only)
    max_consecutive_gated: 25
    # a longer gap since the last accepted measurement re-initialises the filter [s], range
    # [0.01, 3600.0] (read-only)
    max_gap_s: 1.0
    # late measurements up to this age are applied at their stamp (roll back and replay) [s],
    # range [0.001, 10.0] (read-only)
    history_s: 0.3
    # a stamp this far before the filter time restarts the filter (clock reset) [s], range
    # [0.001, 3600.0] (read-only)
    backwards_reset_s: 1.0
    # the initialising fixes must lie within this span [s], range [0.001, 60.0] (read-only)
    init_max_interval_s: 0.5
    # fixes of the least-squares fit that starts (and after a jump restarts) the filter [-],
    # range [2, 1000] (read-only)
    init_fixes: 20
    # or fewer fixes (>= 2) once they span this long (a slow stream) [s], range [0.001, 60.0]
    # (read-only)
    init_span_s: 0.19
    # prior sigma of the accelerations at initialisation (x y z theta) [m/s^2, rad/s^2], range
    # [0.0, 1000.0] (read-only)
    init_sigma_acc: [0.5, 0.5, 0.1, 0.5]
    # prior sigma of the jerks at initialisation (x y z theta) [m/s^3, rad/s^3], range [0.0,
    # 1000.0] (read-only)
    init_sigma_jerk: [0.2, 0.2, 0.05, 0.2]
    # stationary sigma of the slowly varying error of the triangulated pose (x y z theta),
    # carried as four Gauss-Markov bias states; all 0 = no bias states [m, rad], range [0.0,
    # 1.0] (read-only)
    bias_sigma: [0.0, 0.0, 0.0, 0.0]
    # correlation time of the bias states [s], range [0.001, 3600.0] (read-only)
    bias_time_constant_s: 1.5
