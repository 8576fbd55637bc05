"""Parameter tables of the winder_controller and winder_sim nodes (ROS-free).

The nodes declare these rows (``lsvls_ros.params``); the closed-loop simulation resolves
the same params files against them (``lsvls_core.params``). Units in each row.
"""

from __future__ import annotations

from lsvls_core.params import ParamSpec, RIG_FILE
from winder_controller.command_mux import TwistBounds
from winder_controller.control_law import CommandLimits, ControlGains
from winder_controller.pacing import PacingConfig

_G, _L = ControlGains(), CommandLimits()   # the defaults live in the core's dataclasses

CONTROLLER_SPECS = (
    RIG_FILE,
    ParamSpec('route_radius_m', 0.0, "route radius override (0 = the rig file's)", 'm', 0.0,
              1000.0, read_only=True, aliases=('route_radius',)),
    ParamSpec('lap_period_s', 0.0, "lap period override (0 = the rig file's, 17.94 s by "
              'default)', 's', 0.0, 100000.0, read_only=True, aliases=('lap_period',)),
    ParamSpec('control_rate_hz', 50.0, 'cmd_vel and control_signals rate', 'Hz', 50.0, 100.0,
              read_only=True, aliases=('control_rate',)),
    ParamSpec('field_gain', _G.field_gain, 'k: desired approach angle atan(k e / R)', '-',
              0.01, 100.0, read_only=True),
    ParamSpec('heading_gain', _G.heading_gain, 'k_theta: heading-error feedback', '1/s', 0.01,
              100.0, read_only=True),
    ParamSpec('max_speed_mps', _L.max_speed, 'speed limit of the command', 'm/s', 0.01, 20.0,
              read_only=True, aliases=('max_speed',)),
    ParamSpec('approach_speed_mps', 0.0, 'speed while driving onto the route (0 = route speed)',
              'm/s', 0.0, 20.0, read_only=True, aliases=('approach_speed',)),
    # max_acceleration_mps2 0.25 and max_yaw_acceleration_rad_s2 0.5: gentle enough for the
    # EKF's constant-jerk model to follow the start and the steering corrections
    # (docs/winder_controller.md).
    ParamSpec('max_acceleration_mps2', _L.max_acceleration, 'acceleration limit of the command',
              'm/s^2', 0.01, 100.0, read_only=True, aliases=('max_acceleration',)),
    ParamSpec('max_yaw_rate_rad_s', _L.max_yaw_rate, 'yaw-rate limit of the command', 'rad/s',
              0.01,
              20.0, read_only=True, aliases=('max_yaw_rate',)),
    ParamSpec('max_yaw_acceleration_rad_s2', _L.max_yaw_acceleration, 'yaw-acceleration limit '
              'of the '
              'command', 'rad/s^2', 0.01, 1000.0, read_only=True,
              aliases=('max_yaw_acceleration',)),
    ParamSpec('wheelbase_m', _L.wheelbase, 'bicycle-model wheelbase for the steering angle', 'm',
              0.01, 20.0, read_only=True, aliases=('wheelbase',)),
    ParamSpec('max_steering_angle_rad', _L.max_steering_angle, 'steering-angle limit (|w| <= |v| '
              'tan(d)/L)', 'rad', 0.01, 1.5, read_only=True, aliases=('max_steering_angle',)),
    ParamSpec('follow_tolerance_m', 0.02, 'cross-track error below which the mode is FOLLOW',
              'm', 0.0001, 10.0, read_only=True, aliases=('follow_tolerance',)),
    ParamSpec('odom_timeout_s', 0.2, 'odometry older than this stops the winder', 's', 0.005,
              10.0, read_only=True, aliases=('odom_timeout',)),
    ParamSpec('max_position_variance_m2', 0.01, 'odometry with a larger max(cov_xx, cov_yy) '
              'stops the winder', 'm^2', 1e-9, 1e6, read_only=True,
              aliases=('max_position_variance',)),
    ParamSpec('odom_future_tolerance_s', 0.25, 'odometry stamped further ahead of the clock '
              'stops the winder (a clock mismatch; on /clock each process sees the simulated '
              'time a little late, by more when the CPU is short)', 's', 0.001, 10.0,
              read_only=True),
    ParamSpec('predict_latency', True, 'predict the odometry pose forward to the control time',
              read_only=True),
    ParamSpec('autostart', True, 'start winding at once (else wait for enable_winding)',
              read_only=True),
)

_BOUNDS = TwistBounds()

_PACING = PacingConfig()

WINDER_SIM_SPECS = (
    RIG_FILE,
    ParamSpec('base_frame', 'winder_base', 'child frame of the ground-truth odometry',
              read_only=True),
    ParamSpec('rate_hz', 200.0, 'integration and ground-truth publishing rate', 'Hz',
              100.0, 2000.0, read_only=True, aliases=('rate',)),
    ParamSpec('publish_clock', False, 'publish /clock and run on simulated time '
              '(fixed steps of 1/rate_hz, paced by time_scale)', read_only=True),
    ParamSpec('time_scale', 1.0, 'real-time factor with publish_clock (2.0 = twice as fast '
              'as the wall clock)', '-', 0.01, 100.0, read_only=True),
    ParamSpec('adaptive_time_scale', False, 'with publish_clock: slow the simulated time '
              'down while a node falls behind it (winder_controller.pacing), up to '
              'time_scale', read_only=True),
    ParamSpec('min_time_scale', _PACING.min_scale, 'adaptive_time_scale: lowest real-time '
              'factor', '-', 0.001, 100.0, read_only=True),
    ParamSpec('lag_high_s', _PACING.lag_high_s, 'adaptive_time_scale: a node this far behind '
              'the simulated time (its clock and input lag on /diagnostics) slows it', 's',
              0.001, 10.0, read_only=True),
    ParamSpec('lag_low_s', _PACING.lag_low_s, 'adaptive_time_scale: every node within this '
              'of the simulated time lets it speed up again', 's', 0.0, 10.0, read_only=True),
    ParamSpec('max_speed_mps', 1.5, 'forward speed limit of the winder', 'm/s', 0.01, 20.0,
              read_only=True, aliases=('max_speed',)),
    ParamSpec('max_reverse_speed_mps', 0.5, 'reverse speed limit (0 = cannot reverse)', 'm/s',
              0.0, 20.0, read_only=True, aliases=('max_reverse_speed',)),
    ParamSpec('max_acceleration_mps2', 1.0, 'acceleration limit |dv/dt|', 'm/s^2', 0.01, 100.0,
              read_only=True, aliases=('max_acceleration',)),
    ParamSpec('max_yaw_rate_rad_s', 1.5, 'yaw-rate limit |w|', 'rad/s', 0.01, 20.0, read_only=True,
              aliases=('max_yaw_rate',)),
    ParamSpec('max_yaw_acceleration_rad_s2', 4.0, 'yaw acceleration limit |dw/dt|', 'rad/s^2',
              0.01, 1000.0, read_only=True, aliases=('max_yaw_acceleration',)),
    ParamSpec('actuator_time_constant_s', 0.05, 'first-order lag of speed and yaw rate '
              '(0 = none)', 's', 0.0, 5.0, read_only=True, aliases=('actuator_time_constant',)),
    ParamSpec('cmd_timeout_s', 0.5, '/winder/cmd_vel input: a command older than this is '
              'replaced by zero', 's', 0.01, 60.0, read_only=True, aliases=('cmd_timeout',)),
    ParamSpec('teleop_input', True, 'subscribe /winder/cmd_vel_teleop, an input above '
              '/winder/cmd_vel in priority (winder_controller.command_mux)', read_only=True),
    ParamSpec('teleop_timeout_s', 0.5, '/winder/cmd_vel_teleop input: after this without a '
              'message the winder goes back to /winder/cmd_vel', 's', 0.01, 60.0,
              read_only=True),
    ParamSpec('publisher_check_period_s', 0.05, 'wall time between two reads of the '
              'publishers on the command topics (also read at once when one matches or '
              'leaves)', 's', 0.005, 1.0, read_only=True),
    ParamSpec('reject_speed_above_m_s', _BOUNDS.max_abs_speed_m_s, 'a command with '
              '|linear.x| above this is rejected as implausible (below it the plant '
              'saturates to max_speed_mps)', 'm/s', 0.01, 1000.0, read_only=True),
    ParamSpec('reject_yaw_rate_above_rad_s', _BOUNDS.max_abs_yaw_rate_rad_s, 'a command '
              'with |angular.z| above this is rejected as implausible', 'rad/s', 0.01, 1000.0,
              read_only=True),
    ParamSpec('start_on_route', True, 'start on the route at initial_azimuth_rad, heading '
              'along it; false = at initial_x_m, initial_y_m, initial_yaw_rad', read_only=True),
    ParamSpec('initial_azimuth_rad', 0.0, 'start azimuth about the route centre', 'rad',
              -10.0, 10.0, read_only=True, aliases=('initial_azimuth',)),
    ParamSpec('initial_x_m', 0.0, 'start x of P (start_on_route false)', 'm', -1000.0, 1000.0,
              read_only=True, aliases=('initial_x',)),
    ParamSpec('initial_y_m', 0.0, 'start y of P (start_on_route false)', 'm', -1000.0, 1000.0,
              read_only=True, aliases=('initial_y',)),
    ParamSpec('initial_yaw_rad', 0.0, 'start heading (start_on_route false)', 'rad', -10.0, 10.0,
              read_only=True, aliases=('initial_yaw',)),
    ParamSpec('initial_speed_mps', 0.0, 'start forward speed', 'm/s', -20.0, 20.0,
              read_only=True, aliases=('initial_speed',)),
    ParamSpec('mandrel_rise_rate_mps', 0.005, 'vertical speed of the rising mandrel (helix pitch '
              '= rate x lap period)', 'm/s', 0.0, 1.0, read_only=True,
              aliases=('mandrel_rise_rate',)),
    ParamSpec('helix_sample_period_s', 0.05, 'time between recorded fibre points', 's',
              0.001, 10.0, read_only=True, aliases=('helix_sample_period',)),
    ParamSpec('helix_max_points', 4000, 'fibre points kept and published', '-', 2, 100000,
              read_only=True),
    ParamSpec('helix_publish_rate_hz', 1.0, 'nav_msgs/Path publishing rate', 'Hz', 0.01, 50.0,
              read_only=True, aliases=('helix_publish_rate',)),
)
