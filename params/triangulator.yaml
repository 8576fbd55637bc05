# triangulator (triangulation.triangulation_node): markers p1, p2, p3 and the winder pose
# from /ir_frames; publishes /winder/pose_measured and /winder/markers.
# Rendered from the parameter table by `python -m lsvls_bringup.params_files --write`.

triangulator:
  ros__parameters:
    # rig file (params/rig.yaml format: cameras, route, marker layout); '' = the default
    # params/rig.yaml [-] (read-only)
    rig_file: ''
    # one-sigma noise of a blob centre in one raw frame (0.5 px Gaussian + integer rounding)
    # [px], range [0.001, 100.0]
    pixel_sigma_px: 0.5773502691896257
    # largest symmetric epipolar distance of a candidate blob pair [px], range [0.01, 1000.0]
    epipolar_gate_px: 4.0
    # largest reprojection error of a view of a marker [px], range [0.01, 1000.0]
    reprojection_gate_px: 4.0
    # largest mismatch of a marker distance to the layout [m], range [0.0001, 1.0]
    geometry_tolerance_m: 0.03
    # lowest world z of a marker [m]
    z_min_m: -1.0
    # highest world z of a marker [m]
    z_max_m: 3.0
    # a camera with more blobs in a set is ignored for that set [-], range [1, 64]
    max_blobs: 4
    # Gauss-Newton iterations after the DLT [-], range [0, 50]
    refine_iterations: 1
    # take correspondences from the previous set when every blob is this close to its predicted
    # marker (0 = always search) [px], range [0.0, 100.0]
    track_gate_px: 8.0
    # longest time between two sets for tracking [s], range [0.0, 10.0]
    track_max_gap_s: 0.05
    # prior sigma of the online estimate of each camera's constant stamp offset
    # (triangulation.time_offsets); 0 = off [s], range [0.0, 1.0] (read-only)
    time_offset_prior_s: 0.003
    # step of each camera's log pixel-noise variance per marker sample of the online estimate
    # from the reprojection residuals (triangulation.pixel_noise); 0 = pixel_sigma_px for every
    # camera [-], range [0.0, 1.0] (read-only)
    noise_adaptation_rate: 0.02
    # smallest estimated pixel noise (default: integer rounding, 1/sqrt(12)) [px], range [0.001,
    # 100.0] (read-only)
    noise_floor_px: 0.2886751345948129
    # largest estimated pixel noise [px], range [0.001, 100.0] (read-only)
    noise_ceiling_px: 8.0
    # variance written for the unobserved roll and pitch [rad^2], range [0.0, 1000000000000.0]
    roll_pitch_variance_rad2: 1000000.0
    # sets stamped further ahead of the node clock are dropped [s], range [0.0, 100.0]
    max_future_s: 0.5
    # sets stamped longer ago than this are dropped [s], range [0.0, 1000000.0]
    max_age_s: 2.0
    # world frame of the outputs [-]
    frame_id: 'map'
    # least interval between two warnings about rejected sets [s], range [0.0, 3600.0]
    warn_throttle_s: 5.0
