"""The `paper` and `tuned` EKF presets: their constants and their ``EkfConfig``.

``ekf_tracker.params`` turns them into node parameter values and the files
params/ekf_tracker.yaml (= tuned), params/ekf_tuned.yaml and params/ekf_paper.yaml.
"""

from __future__ import annotations

from ekf_tracker.filter import EkfConfig
from lsvls_core.route import CircularRoute

PRESETS = ('paper', 'tuned')

#: The shipped tuned preset models the two parts of the triangulation error that the
#: white-noise ``EkfConfig.white_snap()`` does not (docs/ekf_tracker.md, "The measurement bias"):
#:
#: * R factor: consecutive frame sets share frames -- each blob is interpolated between
#:   two frames, and every frame serves two epochs -- so the fast part of their errors
#:   correlates from one set to the next (lag-1 correlation 0.3-0.5 beyond the slow part).
#: * bias states: a slowly varying error (the residual stamp offsets of the cameras in
#:   view, times the winder's velocity, changing with the camera set), measured on the
#:   simulated pipeline as the standard deviation of 1 s averages of the pose error:
#:   x, y 0.2-0.86 mm, z 0.43-0.49 mm, theta 0.23-0.50 mrad (3 runs of 20 s; the 1 s
#:   average of the white part alone would be 0.1-0.2), autocorrelation 0.1-0.2 still
#:   at 1-2 s on recorded live runs.
#:
#: With these the time-averaged NEES (x, y, theta) of the filter on the simulated pipeline
#: (``lsvls_bringup.simulated_pipeline``, seeds 5-8) is 3.04 and the NIS 7.98 (9 dof);
#: without the bias states the NEES was 21.3. ``EkfConfig.white_snap()`` keeps R x 1 and no
#: bias: its synthetic stream has white errors.
TUNED_COV_SCALE = 1.25
#: Gated fixes in a row before the filter restarts from their fit. A manoeuvre outside the
#: process model (the winder accelerating again after a watchdog stop) is gated, and the
#: restart's fit of the gated fixes is good at once: 8 (80 ms) instead of 25 brought the fix
#: back 0.20-0.22 s instead of 1.17-1.19 s after a 1 s marker blackout (position error
#: < 10 mm for 0.5 s; two recorded runs re-filtered offline, same RMSE and v, w errors; no
#: change on a nominal run). docs/ekf_tracker.md, "Restarts".
TUNED_MAX_CONSECUTIVE_GATED = 8
TUNED_BIAS_SIGMA = (6e-4, 6e-4, 4e-4, 3e-4)   # m, m, m, rad
TUNED_BIAS_TIME_S = 1.5
CONFIG_SCALARS = ('process_model', 'use_measurement_covariance', 'r_marker', 'gate_probability',
                  'max_consecutive_gated', 'max_gap_s', 'history_s', 'backwards_reset_s',
                  'init_max_interval_s', 'measurement_cov_scale', 'init_fixes',
                  'init_span_s', 'bias_time_constant_s')
CONFIG_TUPLES = ('q_per_step', 'snap_density', 'r_pose', 'init_sigma_acc', 'init_sigma_jerk',
                 'bias_sigma')

def preset_config(name: str, route: CircularRoute | None = None) -> EkfConfig:
    """EkfConfig of preset ``name`` ('paper' or 'tuned') for ``route``."""
    if name == 'paper':
        return EkfConfig.paper()
    if name == 'tuned':
        return EkfConfig.white_snap(route, measurement_cov_scale=TUNED_COV_SCALE,
                               bias_sigma=TUNED_BIAS_SIGMA,
                               bias_time_constant_s=TUNED_BIAS_TIME_S,
                               max_consecutive_gated=TUNED_MAX_CONSECUTIVE_GATED)
    raise ValueError(f'unknown preset {name!r} (one of {", ".join(PRESETS)})')


#: measurement_mode of each preset's file. Pixels mode meets every goal in 33 of the 43
#: scenarios against 12 in markers mode (docs/scenarios.md), but with the whole graph on one
#: core it started after 17 s and tracked to 9.6 mm (docs/results.md), so the shipped mode
#: stays markers until that is understood; the paper's preset is the paper's measurement.
PRESET_MODES = {'tuned': 'markers', 'paper': 'markers'}
