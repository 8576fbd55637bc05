# frame_sync (triangulation.frame_sync_node): groups the blobs of all rig cameras into
# synchronised frame sets on /ir_frames. Times in seconds of the host (or /clock) time.
frame_sync:
  ros__parameters:
    # site file (params/rig.yaml format); '' = the default rig. Read-only.
    rig_file: ''
    # nominal frame period of a camera, s (Wiimote: 100 Hz). Read-only.
    period: 0.01
    # a camera joins the set of epoch e when it has a frame within this many s of e
    slop: 0.0075
    # longest stream time (s) a set waits for an awake camera whose next frame is late
    max_wait: 0.05
    # longest gap (s) between two consecutive frames that are interpolated to the epoch
    max_interp_gap: 0.035
    # true: correct stamps by the clock model and interpolate blobs to the set epoch;
    # false: nearest frame by raw stamp (the uncompensated baseline)
    compensate: true
    # sets in which fewer cameras have blobs are not published
    min_cameras: 2
    # largest motion of a blob between consecutive frames of one camera, px
    track_gate_px: 25.0
    # a camera silent this long (s) restarts its clock model (it slept or rebooted)
    reset_gap: 0.5
    # frames stamped more than this (s) ahead of the node clock are dropped
    max_future: 0.5
    # frames stamped more than this (s) before the node clock are dropped
    max_age: 2.0
    # effective number of frames in each camera's clock fit (exponential forgetting)
    clock_window: 200.0
    # initial guess of the stamp jitter, s (sets the outlier gate until learnt)
    jitter_guess: 0.001
    # one-sigma prior of a camera clock's drift, ppm
    drift_prior_ppm: 200.0
    # stamps further than this many jitter sigmas from the clock line stay out of the fit
    outlier_sigma: 4.0
    # with compensate, a frame that can be neither interpolated nor extrapolated to the
    # epoch (a camera's first frame after waking) joins the set only within this many s
    max_uncompensated_skew: 0.002
    # frames with more blobs are malformed and dropped (Wiimote: 4)
    max_blobs: 4
    # load shedding: a wake-up that completes more sets (a backlog of a process that fell
    # behind) publishes only the newest this many; the others are counted as sets_shed
    max_sets_per_wakeup: 2
    # frame_id of /ir_frames
    frame_id: map
    # least interval (s) between two warnings about dropped input
    warn_throttle: 5.0
