# frame_sync (triangulation.frame_sync_node): groups the blobs of all rig cameras into
# synchronised frame sets on /ir_frames. Times in seconds of the host (or /clock) time.
# Rendered from the parameter table by `python -m lsvls_bringup.params_files --write`.

frame_sync:
  ros__parameters:
    # rig file (params/rig.yaml format: cameras, route, marker layout); '' = the default
    # params/rig.yaml [-] (read-only)
    rig_file: ''
    # nominal camera frame period [s], range [0.0001, 1.0] (read-only)
    period_s: 0.01
    # a camera joins a set when it has a frame this close to the epoch [s], range [0.0001, 0.1]
    slop_s: 0.0075
    # longest stream time a set waits for a late awake camera [s], range [0.0, 1.0]
    max_wait_s: 0.05
    # longest gap between two frames that are interpolated [s], range [0.0, 1.0]
    max_interp_gap_s: 0.035
    # correct stamps with the clock model and interpolate each camera to the set epoch (false =
    # nearest frame, raw stamps) [-]
    compensate: true
    # sets with fewer cameras that have blobs are not published [-], range [1, 64]
    min_cameras_per_set: 2
    # largest blob motion between consecutive frames [px], range [0.0, 1000.0]
    track_gate_px: 25.0
    # a camera silent this long restarts its clock model [s], range [0.01, 100.0]
    reset_gap_s: 0.5
    # frames stamped further ahead of the node clock are dropped [s], range [0.0, 100.0]
    max_future_s: 0.5
    # frames stamped longer ago than this are dropped [s], range [0.0, 1000000.0]
    max_age_s: 2.0
    # effective number of frames in the clock fit [frames], range [2.0, 1000000.0]
    clock_window_frames: 200.0
    # initial stamp jitter (outlier gate until learnt) [s], range [1.0e-06, 0.1]
    jitter_guess_s: 0.001
    # one-sigma prior on a camera clock drift [ppm], range [0.0, 100000.0]
    drift_prior_ppm: 200.0
    # stamps further from the clock line than this many jitter sigmas stay out of the fit [-],
    # range [1.0, 100.0]
    outlier_sigma: 4.0
    # a frame that can be neither interpolated nor extrapolated (first frame after waking) joins
    # a set only this close to its epoch [s], range [0.0, 0.1]
    max_uncompensated_skew_s: 0.002
    # frames with more blobs are dropped [-], range [1, 64]
    max_blobs: 4
    # a wake-up that completes more sets (a backlog) publishes only the newest this many; the
    # others are counted as sets_shed [-], range [1, 1000]
    max_sets_per_wakeup: 2
    # frame_id of /ir_frames [-]
    frame_id: 'map'
    # least interval between two warnings about dropped input [s], range [0.0, 3600.0]
    warn_throttle_s: 5.0
