"""Parameter table of the camera_scheduler node (ROS-free).

The node declares these rows (``lsvls_ros.params``); the offline replay and the
simulations resolve the same params files against them (``lsvls_core.params``). Units in each row.
"""

from __future__ import annotations

from camera_scheduler.core import POLICIES, SchedulerConfig
from lsvls_core.params import ParamSpec, RIG_FILE

_C = SchedulerConfig()

SCHEDULER_SPECS = (
    RIG_FILE,
    ParamSpec('policy', _C.policy, 'visibility oracle', choices=POLICIES, read_only=True),
    ParamSpec('decision_rate_hz', 50.0, 'rate of the decision timer', 'Hz', 1.0, 1000.0,
              read_only=True),
    ParamSpec('odom_topic', '/winder/odom', 'winder estimate (nav_msgs/Odometry)',
              read_only=True),
    ParamSpec('use_driver_wake_up_time', True,
              "take each camera's wake-up time from its driver's /diagnostics"),
    ParamSpec('wake_up_diagnostic_key', 'wake_up_time_s',
              "key of the wake-up time in the drivers' diagnostics", read_only=True),
    ParamSpec('use_initial_pose', False,
              "search about initial_pose until the first fix (false: the route's start pose)",
              read_only=True),
    ParamSpec('initial_pose', [0.0, 0.0, 0.0], 'x, y, yaw of the winder at start',
              'm, m, rad', read_only=True),
    ParamSpec('wake_up_time_s', _C.wake_up_time_s,
              'enable command -> first frame, used until measured', 's', 0.0, 10.0),
    ParamSpec('horizon_margin_s', _C.horizon_margin_s, 'added to the wake-up time', 's',
              0.0, 10.0),
    ParamSpec('horizon_step_s', _C.horizon_step_s, 'sampling of the look-ahead', 's',
              0.005, 1.0),
    ParamSpec('k_sigma', _C.k_sigma, 'marker inflation in standard deviations', '-', 0.0,
              10.0),
    ParamSpec('wake_margin_px', _C.wake_margin_px,
              'a camera is woken when the markers may be this far inside its image '
              '(within k_sigma sigma) within its horizon', 'px', -500.0, 500.0),
    ParamSpec('sleep_margin_px', _C.sleep_margin_px,
              'an awake camera stays while the markers may be this far inside its image',
              'px', -500.0, 500.0),
    ParamSpec('fail_margin_px', _C.fail_margin_px,
              'an awake camera is blamed for missing frames only while the markers are '
              'surely this far inside its image', 'px', 0.0, 500.0),
    ParamSpec('min_on_s', _C.min_on_s, 'minimum on-time of a woken camera', 's', 0.0, 60.0),
    ParamSpec('min_off_s', _C.min_off_s,
              'a camera switched off is not woken again for the footprint/sector before',
              's', 0.0, 60.0),
    ParamSpec('min_cameras', _C.min_cameras, 'cameras that must see all three markers', '-',
              1, 16),
    ParamSpec('early_release', _C.early_release,
              'sleep outgoing cameras once the incoming ones deliver'),
    ParamSpec('release_lookahead_s', _C.release_lookahead_s,
              'a camera is outgoing if the markers leave it within this time', 's', 0.0, 10.0),
    ParamSpec('handover_hold_s', _C.handover_hold_s,
              'incoming cameras must deliver this long before a release', 's', 0.0, 10.0),
    ParamSpec('frame_rate_hz', _C.frame_rate_hz, 'camera frame rate', 'Hz', 1.0, 1000.0),
    ParamSpec('fail_frames', _C.fail_frames,
              'frames without a good one that mark an expected camera failed', '-', 1, 10000),
    ParamSpec('suspect_frames', _C.suspect_frames,
              'frame periods without a good one after which an expected camera is suspect: '
              'a replacement is woken at once', '-', 1, 10000),
    ParamSpec('wake_grace_s', _C.wake_grace_s,
              'a woken camera without a frame by its wake-up time plus this is suspect', 's',
              0.0, 60.0),
    ParamSpec('stall_grace_s', _C.stall_grace_s,
              'a silence every other delivering camera shares (a starved host) is not held '
              'against a camera, up to this long', 's', 0.0, 10.0),
    ParamSpec('hold_failed', _C.hold_failed,
              'a failed camera stays on while fewer than min_cameras others surely see the '
              'markers, and is woken again as last resort'),
    ParamSpec('retry_after_s', _C.retry_after_s, 'a failed camera may be woken again after',
              's', 0.0, 3600.0),
    ParamSpec('wake_timeout_s', _C.wake_timeout_s,
              'a woken camera without any frame this long is failed', 's', 0.0, 60.0),
    ParamSpec('good_frame_timeout_s', _C.good_frame_timeout_s,
              'a camera delivers while its last good frame is younger', 's', 0.001, 10.0),
    ParamSpec('blob_gate_px', _C.blob_gate_px,
              'blob-to-predicted-marker gate (plus k_sigma sigma)', 'px', 0.0, 1024.0),
    ParamSpec('odom_timeout_s', _C.odom_timeout_s,
              'older estimates mean lost: search', 's', 0.01, 60.0),
    ParamSpec('lost_sigma_m', _C.lost_sigma_m, 'position sigma above which the track is lost',
              'm', 0.001, 100.0),
    ParamSpec('accel_sigma_mps2', _C.accel_sigma_mps2, 'unmodelled linear acceleration '
              '(1 sigma)', 'm/s^2', 0.0, 100.0, aliases=('accel_sigma',)),
    ParamSpec('yaw_accel_sigma_rad_s2', _C.yaw_accel_sigma_rad_s2, 'unmodelled angular '
              'acceleration', 'rad/s^2', 0.0, 100.0, aliases=('yaw_accel_sigma',)),
    ParamSpec('sector_margin_px', _C.sector_margin_px,
              'image border for deriving the theta-sector table', 'px', 0.0, 300.0,
              read_only=True),
    ParamSpec('sector_hysteresis_deg', _C.sector_hysteresis_deg,
              'sector policy: a working camera stays this far past its sector', 'deg', 0.0,
              45.0),
    ParamSpec('max_search_cameras', _C.max_search_cameras,
              'cameras awake at most while searching (no fix yet or lost), at least '
              'min_cameras; the number of cameras or more wakes all', '-', 1, 16),
    ParamSpec('search_dwell_s', _C.search_dwell_s,
              'a searching camera without three blobs this long (at least its horizon) '
              'makes way for the next', 's', 0.01, 60.0),
    ParamSpec('search_speed_m_s', _C.search_speed_m_s,
              'speed bound of the winder: the search region grows at it', 'm/s', 0.0, 20.0),
    ParamSpec('plan_coverage', _C.plan_coverage,
              'footprint policy: wake only the cameras the coverage plan needs, just in time, '
              'and sleep those the cover does not need (false: wake every camera the markers '
              'enter)'),
    ParamSpec('plan_lookahead_s', _C.plan_lookahead_s,
              'look-ahead of the coverage plan (at least the longest horizon + '
              'handover_hold_s and release_lookahead_s)', 's', 0.05, 10.0),
    ParamSpec('weak_margin_px', _C.weak_margin_px,
              'coverage plan: a view whose markers are surely less than this inside the image '
              'is weak (a second camera is woken beside it)', 'px', 0.0, 500.0),
    ParamSpec('weak_view_angle_deg', _C.weak_view_angle_deg,
              "coverage plan: a view further than this from the camera's vertical is weak",
              'deg', 0.0, 90.0),
    ParamSpec('weak_residual_px', _C.weak_residual_px,
              'coverage plan: a camera whose good frames lately lie further than this (RMS) '
              'from the predicted markers has a weak view', 'px', 0.0, 1000.0),
)
