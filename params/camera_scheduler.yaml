# camera_scheduler: sleep/wake of the IR cameras from the EKF prediction.
# Node camera_scheduler (python -m camera_scheduler.scheduler_node --ros-args
#   --params-file params/camera_scheduler.yaml). docs/camera_scheduler.md explains every
# rule; the comment above each key gives its unit, range and meaning.
camera_scheduler:
  ros__parameters:
    # [-, read-only] site file ('' = params/rig.yaml)
    rig_file: ''
    # [-, one of footprint|sector, read-only] visibility oracle
    policy: 'footprint'
    # [Hz, range [1.0, 1000.0], read-only] rate of the decision timer
    decision_rate_hz: 50.0
    # [-, read-only] winder estimate (nav_msgs/Odometry)
    odom_topic: '/winder/odom'
    # [-] take each camera's wake-up time from its driver's /diagnostics
    use_driver_wake_up_time: true
    # [-, read-only] key of the wake-up time in the drivers' diagnostics
    wake_up_diagnostic_key: 'wake_up_time_s'
    # [-, read-only] search about initial_pose until the first fix (false: the route's start pose)
    use_initial_pose: false
    # [m, m, rad, read-only] x, y, yaw of the winder at start
    initial_pose: [0.0, 0.0, 0.0]
    # [s, range [0.0, 10.0]] enable command -> first frame, used until measured
    wake_up_time_s: 0.3
    # [s, range [0.0, 10.0]] added to the wake-up time
    horizon_margin_s: 0.1
    # [s, range [0.005, 1.0]] sampling of the look-ahead
    horizon_step_s: 0.05
    # [-, range [0.0, 10.0]] marker inflation in standard deviations
    k_sigma: 3.0
    # [px, range [-500.0, 500.0]] a camera is woken when the markers may be this far inside its image (within k_sigma sigma) within its horizon
    wake_margin_px: 10.0
    # [px, range [-500.0, 500.0]] an awake camera stays while the markers may be this far inside its image
    sleep_margin_px: 0.0
    # [px, range [0.0, 500.0]] an awake camera is blamed for missing frames only while the markers are surely this far inside its image
    fail_margin_px: 60.0
    # [s, range [0.0, 60.0]] minimum on-time of a woken camera
    min_on_s: 0.5
    # [s, range [0.0, 60.0]] a camera switched off is not woken again for the footprint/sector before
    min_off_s: 1.0
    # [-, range [1, 16]] cameras that must see all three markers
    min_cameras: 2
    # [-] sleep outgoing cameras once the incoming ones deliver
    early_release: true
    # [s, range [0.0, 10.0]] a camera is outgoing if the markers leave it within this time
    release_lookahead_s: 1.0
    # [s, range [0.0, 10.0]] incoming cameras must deliver this long before a release
    handover_hold_s: 0.1
    # [Hz, range [1.0, 1000.0]] camera frame rate
    frame_rate_hz: 100.0
    # [-, range [1, 10000]] frames without a good one that mark an expected camera failed
    fail_frames: 25
    # [-, range [1, 10000]] frame periods without a good one after which an expected camera is suspect: a replacement is woken at once
    suspect_frames: 5
    # [s, range [0.0, 60.0]] a woken camera without a frame by its wake-up time plus this is suspect
    wake_grace_s: 0.1
    # [s, range [0.0, 10.0]] a silence every other delivering camera shares (a starved host) is not held against a camera, up to this long
    stall_grace_s: 0.25
    # [-] a failed camera stays on while fewer than min_cameras others surely see the markers, and is woken again as last resort
    hold_failed: true
    # [s, range [0.0, 3600.0]] a failed camera may be woken again after
    retry_after_s: 5.0
    # [s, range [0.0, 60.0]] a woken camera without any frame this long is failed
    wake_timeout_s: 1.0
    # [s, range [0.001, 10.0]] a camera delivers while its last good frame is younger
    good_frame_timeout_s: 0.1
    # [px, range [0.0, 1024.0]] blob-to-predicted-marker gate (plus k_sigma sigma)
    blob_gate_px: 30.0
    # [s, range [0.01, 60.0]] older estimates mean lost: search
    odom_timeout_s: 0.5
    # [m, range [0.001, 100.0]] position sigma above which the track is lost
    lost_sigma_m: 0.5
    # [m/s^2, range [0.0, 100.0]] unmodelled linear acceleration (1 sigma)
    accel_sigma: 0.2
    # [rad/s^2, range [0.0, 100.0]] unmodelled angular acceleration
    yaw_accel_sigma: 0.2
    # [px, range [0.0, 300.0], read-only] image border for deriving the theta-sector table
    sector_margin_px: 10.0
    # [deg, range [0.0, 45.0]] sector policy: a working camera stays this far past its sector
    sector_hysteresis_deg: 1.0
    # [-, range [1, 16]] cameras awake at most while searching (no fix yet or lost), at least min_cameras; the number of cameras or more wakes all
    max_search_cameras: 4
    # [s, range [0.01, 60.0]] a searching camera without three blobs this long (at least its horizon) makes way for the next
    search_dwell_s: 1.0
    # [m/s, range [0.0, 20.0]] speed bound of the winder: the search region grows at it
    search_speed_m_s: 1.0
