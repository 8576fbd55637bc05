# wiimote_driver: one Nintendo Wiimote IR camera (see docs/wiimote_driver.md).
# Run one node per camera in namespace camera_NN with -p camera_id:=NN;
# camera_id is deliberately not set here. Defaults of the sim model: paper
# (100 Hz, 1024x768, 4 blobs) or stated assumptions (docs/wiimote_driver.md).
# The realism sources shipped off (0) name their realistic value
# (wiimote_driver.sim_backend.REALISTIC) in their comment.
# Rendered from the parameter table by `python -m lsvls_bringup.params_files --write`.

/**/wiimote_driver:
  ros__parameters:
    # rig file (params/rig.yaml format: cameras, route, marker layout); '' = the default
    # params/rig.yaml [-] (read-only)
    rig_file: ''
    # sim: rig file whose camera model renders the blobs (the true rig); '' = rig_file.
    # camera_info and everything else use rig_file [-] (read-only)
    truth_rig_file: ''
    # frame source [-] one of: sim, hid (read-only)
    backend: 'sim'
    # start awake (false: wait for enable=true) [-] (read-only)
    start_enabled: true
    # rate of the timer that collects due frames [Hz], range [10.0, 2000.0] (read-only)
    poll_rate_hz: 250.0
    # period of /diagnostics and of the rate window [s], range [0.1, 60.0] (read-only)
    diagnostics_period_s: 1.0
    # nominal camera frame rate (paper: 100 Hz) [Hz], range [1.0, 1000.0] (read-only)
    rate_hz: 100.0
    # latency subtracted from the receipt time to estimate the capture time [s], range [0.0,
    # 1.0] (read-only)
    nominal_latency_s: 0.01
    # sim: scripted = circular motion along the rig route; topic = /winder/ground_truth [-] one
    # of: scripted, topic (read-only)
    truth_source: 'scripted'
    # sim scripted: time at which the winder is at the route start azimuth [s] (read-only)
    scripted_epoch_s: 0.0
    # sim topic: longest extrapolation past the newest ground-truth sample [s], range [0.0, 5.0]
    # (read-only)
    truth_max_extrapolation_s: 0.1
    # sim: base random seed (streams are seeded with seed and camera id) [-], range [0,
    # 2147483647] (read-only)
    seed: 0
    # sim: std of the pixel noise of a blob of size pixel_noise_ref_size [px], range [0.0,
    # 100.0] (read-only)
    pixel_noise_px: 0.5
    # sim: log-std of the per-camera noise factor exp(N(0, spread)); 0 = off (off: 0; realistic:
    # 0.2) [-], range [0.0, 5.0] (read-only)
    pixel_noise_camera_spread: 0.0
    # sim: noise ~ (ref_size / blob size) ** exponent; 0 = off (off: 0; realistic: 1.0) [-],
    # range [0.0, 5.0] (read-only)
    pixel_noise_size_exponent: 0.0
    # sim: blob size at which the noise is pixel_noise_px [-], range [0.5, 15.0] (read-only)
    pixel_noise_ref_size: 2.5
    # sim: round to integer pixels like the Wiimote [-] (read-only)
    quantize: true
    # sim: blob size at 1 m depth (size = this / depth, 1..15) [-], range [0.0, 1000.0] (read-
    # only)
    blob_size_at_1m: 8.0
    # sim: std of the blob size noise before rounding; 0 = off (off: 0; realistic: 0.5) [-],
    # range [0.0, 15.0] (read-only)
    blob_size_noise: 0.0
    # sim: probability a visible marker is missed in a frame [-], range [0.0, 1.0] (read-only)
    blob_miss_prob: 0.0
    # sim: probability of a flashing ghost blob per frame [-], range [0.0, 1.0] (read-only)
    ghost_prob: 0.0
    # sim: mean (Poisson) number of static reflections per camera; 0 = off (off: 0; realistic:
    # 0.3) [-], range [0.0, 20.0] (read-only)
    static_ghosts_mean: 0.0
    # sim: probability a static reflection shows in a frame [-], range [0.0, 1.0] (read-only)
    static_ghost_visible_prob: 0.9
    # sim: fixed IR sources in the world, 'x y z; x y z' (m); '' = none [m] (read-only)
    world_ghosts_m: ''
    # sim: radius of the mandrel cylinder about the route centre that hides markers behind it; 0
    # = off (off: 0; realistic: 1.5) [m], range [0.0, 100.0] (read-only)
    mandrel_radius_m: 0.0
    # sim: world z of the mandrel bottom [m], range [-100.0, 100.0] (read-only)
    mandrel_bottom_m: 0.0
    # sim: world z of the mandrel top [m], range [-100.0, 100.0] (read-only)
    mandrel_top_m: 1.0
    # sim: probability a frame is lost [-], range [0.0, 1.0] (read-only)
    dropout_prob: 0.01
    # sim: long-run fraction of frames lost in bursts (Gilbert-Elliott); 0 = off (off: 0;
    # realistic: 0.01) [-], range [0.0, 1.0] (read-only)
    burst_loss_fraction: 0.0
    # sim: mean length of a loss burst [s], range [0.001, 1000.0] (read-only)
    burst_loss_mean_s: 0.5
    # sim: rate of link stalls whose frames arrive together, late; 0 = off (off: 0; realistic:
    # 0.05) [Hz], range [0.0, 100.0] (read-only)
    late_burst_rate_hz: 0.0
    # sim: mean stall length (exponential, at most 2 s) [s], range [0.0, 10.0] (read-only)
    late_burst_mean_s: 0.1
    # sim: mean transport latency [s], range [0.0, 1.0] (read-only)
    latency_mean_s: 0.01
    # sim: std of the latency [s], range [0.0, 1.0] (read-only)
    latency_jitter_s: 0.002
    # sim: enable command -> earliest capture [s], range [0.0, 10.0] (read-only)
    wake_delay_s: 0.08
    # sim: random slot order per frame [-] (read-only)
    shuffle_blobs: true
    # sim: draw phase, drift and offset from the seed (false: use clock_phase_s,
    # clock_drift_ppm, clock_offset_s) [-] (read-only)
    clock_random: true
    # sim: capture time of frame 0 after node start [s], range [0.0, 1.0] (read-only)
    clock_phase_s: 0.0
    # sim: camera clock rate error [ppm], range [-1000.0, 1000.0] (read-only)
    clock_drift_ppm: 0.0
    # sim: constant error of the stamps [s], range [-1.0, 1.0] (read-only)
    clock_offset_s: 0.0
    # sim: spread of the seeded drift [ppm], range [0.0, 1000.0] (read-only)
    clock_drift_sigma_ppm: 20.0
    # sim: spread of the seeded stamp offset [s], range [0.0, 1.0] (read-only)
    clock_offset_sigma_s: 0.002
    # sim: scheduled failures 'ID KIND START_S [DURATION_S]; ...', KIND
    # die|freeze|stall|disconnect, times after driver start; '' = none [-] (read-only)
    camera_events: ''
    # hid: '/dev/hidrawN', '' = first Wiimote found, 'fake' = emulated Wiimote fed by the sim
    # model [-] (read-only)
    hid_device: ''
    # hid: IR sensitivity level (1-5 Wii levels, 6 = max) [-], range [1, 6] (read-only)
    hid_sensitivity: 3
    # hid: wait for each acknowledgement [s], range [0.005, 5.0] (read-only)
    hid_ack_timeout_s: 0.1
    # hid: re-sends of an unacknowledged step [-], range [0, 100] (read-only)
    hid_max_retries: 3
    # hid: between attempts to reopen the device [s], range [0.01, 60.0] (read-only)
    hid_reconnect_interval_s: 1.0
