# winder_controller: route following from /winder/odom (winder_controller/controller_node.py).
# Units in brackets; docs/winder_controller.md gives the law and its equations.
# Rendered from the parameter table by `python -m lsvls_bringup.params_files --write`.

winder_controller:
  ros__parameters:
    # rig file (params/rig.yaml format: cameras, route, marker layout); '' = the default
    # params/rig.yaml [-] (read-only)
    rig_file: ''
    # route radius override (0 = the rig file's) [m], range [0.0, 1000.0] (read-only)
    route_radius_m: 0.0
    # lap period override (0 = the rig file's, 17.94 s by default) [s], range [0.0, 100000.0]
    # (read-only)
    lap_period_s: 0.0
    # cmd_vel and control_signals rate [Hz], range [50.0, 100.0] (read-only)
    control_rate_hz: 50.0
    # k: desired approach angle atan(k e / R) [-], range [0.01, 100.0] (read-only)
    field_gain: 0.7
    # k_theta: heading-error feedback [1/s], range [0.01, 100.0] (read-only)
    heading_gain: 1.0
    # speed limit of the command [m/s], range [0.01, 20.0] (read-only)
    max_speed_mps: 1.0
    # speed while driving onto the route (0 = route speed) [m/s], range [0.0, 20.0] (read-only)
    approach_speed_mps: 0.0
    # acceleration limit of the command [m/s^2], range [0.01, 100.0] (read-only)
    max_acceleration_mps2: 0.25
    # yaw-rate limit of the command [rad/s], range [0.01, 20.0] (read-only)
    max_yaw_rate_rad_s: 1.0
    # yaw-acceleration limit of the command [rad/s^2], range [0.01, 1000.0] (read-only)
    max_yaw_acceleration_rad_s2: 0.5
    # bicycle-model wheelbase for the steering angle [m], range [0.01, 20.0] (read-only)
    wheelbase_m: 0.5
    # steering-angle limit (|w| <= |v| tan(d)/L) [rad], range [0.01, 1.5] (read-only)
    max_steering_angle_rad: 0.6
    # cross-track error below which the mode is FOLLOW [m], range [0.0001, 10.0] (read-only)
    follow_tolerance_m: 0.02
    # odometry older than this stops the winder [s], range [0.005, 10.0] (read-only)
    odom_timeout_s: 0.2
    # odometry with a larger max(cov_xx, cov_yy) stops the winder [m^2], range [1.0e-09,
    # 1000000.0] (read-only)
    max_position_variance_m2: 0.01
    # odometry stamped further ahead of the clock stops the winder (a clock mismatch; on /clock
    # each process sees the simulated time a little late, by more when the CPU is short) [s],
    # range [0.001, 10.0] (read-only)
    odom_future_tolerance_s: 0.25
    # predict the odometry pose forward to the control time [-] (read-only)
    predict_latency: true
    # start winding at once (else wait for enable_winding) [-] (read-only)
    autostart: true
