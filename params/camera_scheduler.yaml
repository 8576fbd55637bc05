# camera_scheduler: sleep/wake of the IR cameras from the EKF prediction.
# Node camera_scheduler (python -m camera_scheduler.scheduler_node --ros-args
#   --params-file params/camera_scheduler.yaml). docs/camera_scheduler.md explains every
# rule; the comment above each key gives its unit, range and meaning.
# Rendered from the parameter table by `python -m lsvls_bringup.params_files --write`.

camera_scheduler:
  ros__parameters:
    # rig file (params/rig.yaml format: cameras, route, marker layout); '' = the default
    # params/rig.yaml [-] (read-only)
    rig_file: ''
    # visibility oracle [-] one of: footprint, sector (read-only)
    policy: 'footprint'
    # rate of the decision timer [Hz], range [1.0, 1000.0] (read-only)
    decision_rate_hz: 50.0
    # winder estimate (nav_msgs/Odometry) [-] (read-only)
    odom_topic: '/winder/odom'
    # take each camera's wake-up time from its driver's /diagnostics [-]
    use_driver_wake_up_time: true
    # key of the wake-up time in the drivers' diagnostics [-] (read-only)
    wake_up_diagnostic_key: 'wake_up_time_s'
    # search about initial_pose until the first fix (false: the route's start pose) [-] (read-
    # only)
    use_initial_pose: false
    # x, y, yaw of the winder at start [m, m, rad] (read-only)
    initial_pose: [0.0, 0.0, 0.0]
    # enable command -> first frame, used until measured [s], range [0.0, 10.0]
    wake_up_time_s: 0.3
    # added to the wake-up time [s], range [0.0, 10.0]
    horizon_margin_s: 0.1
    # sampling of the look-ahead [s], range [0.005, 1.0]
    horizon_step_s: 0.05
    # marker inflation in standard deviations [-], range [0.0, 10.0]
    k_sigma: 3.0
    # a camera is woken when the markers may be this far inside its image (within k_sigma sigma)
    # within its horizon [px], range [-500.0, 500.0]
    wake_margin_px: 10.0
    # an awake camera stays while the markers may be this far inside its image [px], range
    # [-500.0, 500.0]
    sleep_margin_px: 0.0
    # an awake camera is blamed for missing frames only while the markers are surely this far
    # inside its image [px], range [0.0, 500.0]
    fail_margin_px: 60.0
    # minimum on-time of a woken camera [s], range [0.0, 60.0]
    min_on_s: 0.5
    # a camera switched off is not woken again for the footprint/sector before [s], range [0.0,
    # 60.0]
    min_off_s: 1.0
    # cameras that must see all three markers [-], range [1, 16]
    min_cameras: 2
    # sleep outgoing cameras once the incoming ones deliver [-]
    early_release: true
    # a camera is outgoing if the markers leave it within this time [s], range [0.0, 10.0]
    release_lookahead_s: 1.0
    # incoming cameras must deliver this long before a release [s], range [0.0, 10.0]
    handover_hold_s: 0.1
    # camera frame rate [Hz], range [1.0, 1000.0]
    frame_rate_hz: 100.0
    # frames without a good one that mark an expected camera failed [-], range [1, 10000]
    fail_frames: 25
    # frame periods without a good one after which an expected camera is suspect: a replacement
    # is woken at once [-], range [1, 10000]
    suspect_frames: 5
    # a woken camera without a frame by its wake-up time plus this is suspect [s], range [0.0,
    # 60.0]
    wake_grace_s: 0.1
    # a silence every other delivering camera shares (a starved host) is not held against a
    # camera, up to this long [s], range [0.0, 10.0]
    stall_grace_s: 0.25
    # a failed camera stays on while fewer than min_cameras others surely see the markers, and
    # is woken again as last resort [-]
    hold_failed: true
    # a failed camera may be woken again after [s], range [0.0, 3600.0]
    retry_after_s: 5.0
    # a woken camera without any frame this long is failed [s], range [0.0, 60.0]
    wake_timeout_s: 1.0
    # a camera delivers while its last good frame is younger [s], range [0.001, 10.0]
    good_frame_timeout_s: 0.1
    # blob-to-predicted-marker gate (plus k_sigma sigma) [px], range [0.0, 1024.0]
    blob_gate_px: 30.0
    # older estimates mean lost: search [s], range [0.01, 60.0]
    odom_timeout_s: 0.5
    # position sigma above which the track is lost [m], range [0.001, 100.0]
    lost_sigma_m: 0.5
    # unmodelled linear acceleration (1 sigma) [m/s^2], range [0.0, 100.0]
    accel_sigma_mps2: 0.2
    # unmodelled angular acceleration [rad/s^2], range [0.0, 100.0]
    yaw_accel_sigma_rad_s2: 0.2
    # image border for deriving the theta-sector table [px], range [0.0, 300.0] (read-only)
    sector_margin_px: 10.0
    # sector policy: a working camera stays this far past its sector [deg], range [0.0, 45.0]
    sector_hysteresis_deg: 1.0
    # cameras awake at most while searching (no fix yet or lost), at least min_cameras; the
    # number of cameras or more wakes all [-], range [1, 16]
    max_search_cameras: 4
    # a searching camera without three blobs this long (at least its horizon) makes way for the
    # next [s], range [0.01, 60.0]
    search_dwell_s: 1.0
    # speed bound of the winder: the search region grows at it [m/s], range [0.0, 20.0]
    search_speed_m_s: 1.0
    # footprint policy: wake only the cameras the coverage plan needs, just in time, and sleep
    # those the cover does not need (false: wake every camera the markers enter) [-]
    plan_coverage: false
    # look-ahead of the coverage plan (at least the longest horizon + handover_hold_s and
    # release_lookahead_s) [s], range [0.05, 10.0]
    plan_lookahead_s: 1.2
    # coverage plan: a view whose markers are surely less than this inside the image is weak (a
    # second camera is woken beside it) [px], range [0.0, 500.0]
    weak_margin_px: 40.0
    # coverage plan: a view further than this from the camera's vertical is weak [deg], range
    # [0.0, 90.0]
    weak_view_angle_deg: 60.0
    # coverage plan: a camera whose good frames lately lie further than this (RMS) from the
    # predicted markers has a weak view [px], range [0.0, 1000.0]
    weak_residual_px: 5.0
