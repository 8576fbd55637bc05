# winder_sim: the simulated filament winder (winder_controller/winder_sim_node.py).
# Units in brackets; docs/winder_controller.md explains the model.
# Rendered from the parameter table by `python -m lsvls_bringup.params_files --write`.

winder_sim:
  ros__parameters:
    # rig file (params/rig.yaml format: cameras, route, marker layout); '' = the default
    # params/rig.yaml [-] (read-only)
    rig_file: ''
    # child frame of the ground-truth odometry [-] (read-only)
    base_frame: 'winder_base'
    # integration and ground-truth publishing rate [Hz], range [100.0, 2000.0] (read-only)
    rate_hz: 200.0
    # publish /clock and run on simulated time (fixed steps of 1/rate_hz, paced by time_scale)
    # [-] (read-only)
    publish_clock: false
    # real-time factor with publish_clock (2.0 = twice as fast as the wall clock) [-], range
    # [0.01, 100.0] (read-only)
    time_scale: 1.0
    # with publish_clock: slow the simulated time down while a node falls behind it
    # (winder_controller.pacing), up to time_scale [-] (read-only)
    adaptive_time_scale: false
    # adaptive_time_scale: lowest real-time factor [-], range [0.001, 100.0] (read-only)
    min_time_scale: 0.05
    # adaptive_time_scale: a node this far behind the simulated time (its clock and input lag on
    # /diagnostics) slows it [s], range [0.001, 10.0] (read-only)
    lag_high_s: 0.1
    # adaptive_time_scale: every node within this of the simulated time lets it speed up again
    # [s], range [0.0, 10.0] (read-only)
    lag_low_s: 0.05
    # forward speed limit of the winder [m/s], range [0.01, 20.0] (read-only)
    max_speed_mps: 1.5
    # reverse speed limit (0 = cannot reverse) [m/s], range [0.0, 20.0] (read-only)
    max_reverse_speed_mps: 0.5
    # acceleration limit |dv/dt| [m/s^2], range [0.01, 100.0] (read-only)
    max_acceleration_mps2: 1.0
    # yaw-rate limit |w| [rad/s], range [0.01, 20.0] (read-only)
    max_yaw_rate_rad_s: 1.5
    # yaw acceleration limit |dw/dt| [rad/s^2], range [0.01, 1000.0] (read-only)
    max_yaw_acceleration_rad_s2: 4.0
    # first-order lag of speed and yaw rate (0 = none) [s], range [0.0, 5.0] (read-only)
    actuator_time_constant_s: 0.05
    # /winder/cmd_vel input: a command older than this is replaced by zero [s], range [0.01,
    # 60.0] (read-only)
    cmd_timeout_s: 0.5
    # subscribe /winder/cmd_vel_teleop, an input above /winder/cmd_vel in priority
    # (winder_controller.command_mux) [-] (read-only)
    teleop_input: true
    # /winder/cmd_vel_teleop input: after this without a message the winder goes back to
    # /winder/cmd_vel [s], range [0.01, 60.0] (read-only)
    teleop_timeout_s: 0.5
    # wall time between two reads of the publishers on the command topics (also read at once
    # when one matches or leaves) [s], range [0.005, 1.0] (read-only)
    publisher_check_period_s: 0.05
    # a command with |linear.x| above this is rejected as implausible (below it the plant
    # saturates to max_speed_mps) [m/s], range [0.01, 1000.0] (read-only)
    reject_speed_above_m_s: 10.0
    # a command with |angular.z| above this is rejected as implausible [rad/s], range [0.01,
    # 1000.0] (read-only)
    reject_yaw_rate_above_rad_s: 10.0
    # start on the route at initial_azimuth_rad, heading along it; false = at initial_x_m,
    # initial_y_m, initial_yaw_rad [-] (read-only)
    start_on_route: true
    # start azimuth about the route centre [rad], range [-10.0, 10.0] (read-only)
    initial_azimuth_rad: 0.0
    # start x of P (start_on_route false) [m], range [-1000.0, 1000.0] (read-only)
    initial_x_m: 0.0
    # start y of P (start_on_route false) [m], range [-1000.0, 1000.0] (read-only)
    initial_y_m: 0.0
    # start heading (start_on_route false) [rad], range [-10.0, 10.0] (read-only)
    initial_yaw_rad: 0.0
    # start forward speed [m/s], range [-20.0, 20.0] (read-only)
    initial_speed_mps: 0.0
    # vertical speed of the rising mandrel (helix pitch = rate x lap period) [m/s], range [0.0,
    # 1.0] (read-only)
    mandrel_rise_rate_mps: 0.005
    # time between recorded fibre points [s], range [0.001, 10.0] (read-only)
    helix_sample_period_s: 0.05
    # fibre points kept and published [-], range [2, 100000] (read-only)
    helix_max_points: 4000
    # nav_msgs/Path publishing rate [Hz], range [0.01, 50.0] (read-only)
    helix_publish_rate_hz: 1.0
