"""Parameter tables of the frame_sync and triangulator nodes, and their core configurations.

ROS-free: the nodes declare these rows (``lsvls_ros.params``), the offline replay and the
simulations resolve the same params files against them (``lsvls_core.params``), and
``SyncConfig`` / ``TriangulatorConfig`` take their defaults from them, so each setting
has one default, here. Times in s, pixels in px, lengths in m.
"""

from __future__ import annotations

import math

from lsvls_core.params import ParamSpec, RIG_FILE
from triangulation.pixel_noise import PixelNoiseConfig, QUANTISATION_SIGMA_PX
from triangulation.time_offsets import DEFAULT_PRIOR_SIGMA_S

#: One-sigma noise of a blob centre in one raw Wiimote frame: 0.5 px Gaussian plus
#: integer rounding (1/sqrt(12) px), px.
DEFAULT_PIXEL_SIGMA_PX = math.sqrt(0.5 ** 2 + 1.0 / 12.0)


FRAME_SYNC_SPECS = (
    RIG_FILE,
    ParamSpec('period_s', 0.01, 'nominal camera frame period', 's', 1e-4, 1.0, read_only=True,
              aliases=('period',)),
    ParamSpec('slop_s', 0.0075, 'a camera joins a set when it has a frame this close to the '
              'epoch', 's', 1e-4, 0.1, aliases=('slop',)),
    ParamSpec('max_wait_s', 0.05, 'longest stream time a set waits for a late awake camera',
              's', 0.0, 1.0, aliases=('max_wait',)),
    ParamSpec('max_interp_gap_s', 0.035, 'longest gap between two frames that are '
              'interpolated', 's', 0.0, 1.0, aliases=('max_interp_gap',)),
    ParamSpec('compensate', True, 'correct stamps with the clock model and interpolate each '
              'camera to the set epoch (false = nearest frame, raw stamps)'),
    ParamSpec('min_cameras_per_set', 2, 'sets with fewer cameras that have blobs are not '
              'published', '-', 1, 64, aliases=('min_cameras',)),
    ParamSpec('track_gate_px', 25.0, 'largest blob motion between consecutive frames', 'px',
              0.0, 1000.0),
    ParamSpec('reset_gap_s', 0.5, 'a camera silent this long restarts its clock model', 's',
              0.01, 100.0, aliases=('reset_gap',)),
    ParamSpec('max_future_s', 0.5, 'frames stamped further ahead of the node clock are '
              'dropped', 's', 0.0, 100.0, aliases=('max_future',)),
    ParamSpec('max_age_s', 2.0, 'frames stamped longer ago than this are dropped', 's', 0.0,
              1e6, aliases=('max_age',)),
    ParamSpec('clock_window_frames', 200.0, 'effective number of frames in the clock fit',
              'frames', 2.0, 1e6, aliases=('clock_window',)),
    ParamSpec('jitter_guess_s', 0.001, 'initial stamp jitter (outlier gate until learnt)', 's',
              1e-6, 0.1, aliases=('jitter_guess',)),
    ParamSpec('drift_prior_ppm', 200.0, 'one-sigma prior on a camera clock drift', 'ppm', 0.0,
              1e5),
    ParamSpec('outlier_sigma', 4.0, 'stamps further from the clock line than this many jitter '
              'sigmas stay out of the fit', '-', 1.0, 100.0),
    ParamSpec('max_uncompensated_skew_s', 0.002, 'a frame that can be neither interpolated '
              'nor extrapolated (first frame after waking) joins a set only this close to its '
              'epoch', 's', 0.0, 0.1, aliases=('max_uncompensated_skew',)),
    ParamSpec('max_blobs', 4, 'frames with more blobs are dropped', '-', 1, 64),
    ParamSpec('max_sets_per_wakeup', 2, 'a wake-up that completes more sets (a backlog) '
              'publishes only the newest this many; the others are counted as sets_shed', '-',
              1, 1000),
    ParamSpec('frame_id', 'map', 'frame_id of /ir_frames'),
    ParamSpec('warn_throttle_s', 5.0, 'least interval between two warnings about dropped '
              'input', 's', 0.0, 3600.0, aliases=('warn_throttle',)),
)

TRIANGULATOR_SPECS = (
    RIG_FILE,
    ParamSpec('pixel_sigma_px', DEFAULT_PIXEL_SIGMA_PX, 'one-sigma noise of a blob centre in '
              'one raw frame (0.5 px Gaussian + integer rounding)', 'px', 1e-3, 100.0,
              aliases=('pixel_sigma',)),
    ParamSpec('epipolar_gate_px', 4.0, 'largest symmetric epipolar distance of a candidate '
              'blob pair', 'px', 0.01, 1000.0),
    ParamSpec('reprojection_gate_px', 4.0, 'largest reprojection error of a view of a marker',
              'px', 0.01, 1000.0),
    ParamSpec('geometry_tolerance_m', 0.03, 'largest mismatch of a marker distance to the '
              'layout', 'm', 1e-4, 1.0),
    ParamSpec('z_min_m', -1.0, 'lowest world z of a marker', 'm', aliases=('z_min',)),
    ParamSpec('z_max_m', 3.0, 'highest world z of a marker', 'm', aliases=('z_max',)),
    ParamSpec('max_blobs', 4, 'a camera with more blobs in a set is ignored for that set', '-',
              1, 64),
    ParamSpec('refine_iterations', 1, 'Gauss-Newton iterations after the DLT', '-', 0, 50),
    ParamSpec('track_gate_px', 8.0, 'take correspondences from the previous set when every '
              'blob is this close to its predicted marker (0 = always search)', 'px', 0.0,
              100.0),
    ParamSpec('track_max_gap_s', 0.05, 'longest time between two sets for tracking', 's', 0.0,
              10.0, aliases=('track_max_gap',)),
    ParamSpec('time_offset_prior_s', DEFAULT_PRIOR_SIGMA_S, 'prior sigma of the online '
              "estimate of each camera's constant stamp offset (triangulation.time_offsets); "
              '0 = off', 's', 0.0, 1.0, read_only=True),
    ParamSpec('noise_adaptation_rate', PixelNoiseConfig.rate, "step of each camera's log "
              'pixel-noise variance per marker sample of the online estimate from the '
              'reprojection residuals (triangulation.pixel_noise); 0 = pixel_sigma_px for '
              'every camera', '-', 0.0, 1.0, read_only=True),
    ParamSpec('noise_floor_px', QUANTISATION_SIGMA_PX, 'smallest estimated pixel noise '
              '(default: integer rounding, 1/sqrt(12))', 'px', 1e-3, 100.0, read_only=True),
    ParamSpec('noise_ceiling_px', PixelNoiseConfig.ceiling_px, 'largest estimated pixel noise',
              'px', 1e-3, 100.0, read_only=True),
    ParamSpec('roll_pitch_variance_rad2', 1e6, 'variance written for the unobserved roll and '
              'pitch',
              'rad^2', 0.0, 1e12, aliases=('roll_pitch_variance',)),
    ParamSpec('max_future_s', 0.5, 'sets stamped further ahead of the node clock are dropped',
              's', 0.0, 100.0, aliases=('max_future',)),
    ParamSpec('max_age_s', 2.0, 'sets stamped longer ago than this are dropped', 's', 0.0,
              1e6, aliases=('max_age',)),
    ParamSpec('frame_id', 'map', 'world frame of the outputs'),
    ParamSpec('warn_throttle_s', 5.0, 'least interval between two warnings about rejected '
              'sets', 's', 0.0, 3600.0, aliases=('warn_throttle',)),
)
