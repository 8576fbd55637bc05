"""Parameter table of the ekf_tracker node, its core configurations and its preset files.

ROS-free: the node declares these rows (``lsvls_ros.params``); the offline replay, the
simulated pipelines and the scenario suite resolve the same params files against them
(``lsvls_core.params``) and build ``EkfConfig``, ``PixelConfig`` and ``PixelFrontConfig``
with ``config_from_params`` / ``pixel_configs``, as the node does. The defaults are the
``tuned`` preset (``ekf_tracker.presets``); params/ekf_tracker.yaml, ekf_tuned.yaml and
ekf_paper.yaml are rendered here (``render``) and a test checks the shipped files.
"""

from __future__ import annotations

from typing import Any

from ekf_tracker.filter import EkfConfig, PAPER_Q_STEP, PAPER_R_POSE, tuned_snap_density
from ekf_tracker.pixel_front import PixelFrontConfig
from ekf_tracker.pixel_update import DEFAULT_PIXEL_SIGMA_PX, PixelConfig
from ekf_tracker.presets import CONFIG_SCALARS, CONFIG_TUPLES, preset_config, PRESET_MODES
from lsvls_core.params import ParamSpec, render_yaml, RIG_FILE
from lsvls_core.route import CircularRoute

_TUNED = preset_config('tuned')  # the node's defaults are the tuned preset

EKF_SPECS = (
    RIG_FILE,
    ParamSpec('measurement_mode', PRESET_MODES['tuned'], 'markers: fuse /winder/markers '
              '(9-vector, nonlinear h); pose: fuse /winder/pose_measured (H = [I4 0]); pixels: '
              "fuse each camera's /camera_NN/blobs on its own (pixel_front; no bias states)",
              choices=('markers', 'pose', 'pixels'), read_only=True),
    ParamSpec('pixel_sigma_px', DEFAULT_PIXEL_SIGMA_PX, 'pixels mode: one-sigma noise of a '
              'blob centre', 'px', 0.01, 100.0, read_only=True),
    ParamSpec('estimate_time_offsets', True, "pixels mode: learn each camera's constant "
              'stamp offset from the pixel innovations', read_only=True),
    ParamSpec('time_base_sigma_s', PixelFrontConfig().common_delay_sigma_s, 'pixels mode: '
              "sigma of the awake cameras' common stamp delay, which no image shows; its "
              'share (velocity x sigma) is added to the published pose covariance', 's', 0.0,
              1.0, read_only=True),
    ParamSpec('prediction_rate_hz', 50.0, 'rate of /winder/odom from the prediction alone '
              'while no measurement comes (each accepted measurement publishes at once)', 'Hz',
              1.0, 1000.0, read_only=True),
    ParamSpec('max_publish_rate_hz', 200.0, 'most /winder/odom messages a second (a '
              'measurement within 1/this of the last message is published 1/this after it)',
              'Hz',
              1.0, 10000.0, read_only=True),
    ParamSpec('record_inputs', True, 'publish the journal of every input and publish on '
              '/ekf_tracker/inputs (ekf_tracker.tracker; the main job records it, and '
              '`python -m lsvls_bringup.journal_replay BAG` reproduces /winder/odom from it)',
              read_only=True),
    ParamSpec('frame_id', 'map', 'world frame of the pose', read_only=True),
    ParamSpec('child_frame_id', 'winder_base', 'frame of the twist', read_only=True),
    ParamSpec('lookahead_s', 0.5, 'look-ahead of /winder/pose_predicted; 0 = not published',
              's', 0.0, 10.0, read_only=True),
    ParamSpec('publish_timeout_s', 1.0, 'stop publishing this long after the last accepted '
              'measurement (odometry would be pure extrapolation)', 's', 0.01, 60.0,
              read_only=True),
    ParamSpec('unobserved_variance', 1e6, 'variance written for roll, pitch, wx, wy (not '
              'estimated: planar winder)', 'rad^2, rad^2/s^2', 0.0, 1e12, read_only=True),
    ParamSpec('pose_variance_floor', [0.0, 0.0, 0.0], 'added to the published x, y and yaw '
              'variances (odom, pose_predicted; not to the filter): an error the filter does '
              'not model; 0 with the bias states of the tuned preset (bias_sigma)',
              'm^2, m^2, rad^2', 0.0, 1.0, read_only=True),
    ParamSpec('process_model', 'white_snap', 'white_snap: Q from continuous white snap with '
              'snap_density; per_step: Q = diag(q_per_step) once per prediction (paper)',
              choices=('white_snap', 'per_step'), read_only=True),
    ParamSpec('q_per_step', list(PAPER_Q_STEP), 'diagonal of the per-step Q, order '
              '[x y z th | vx vy vz w | ax .. | jx ..]', 'squared state units', 0.0, 1e6,
              read_only=True),
    ParamSpec('snap_density', list(tuned_snap_density()), 'white-snap spectral densities of '
              'x, y, z and theta', 'm^2/s^7, rad^2/s^7', 0.0, 1e6, read_only=True),
    ParamSpec('use_measurement_covariance', True, 'R = covariance sent with each measurement '
              '(else the fixed r_pose / r_marker)', read_only=True),
    ParamSpec('r_pose', list(PAPER_R_POSE), 'fixed R diagonal of the pose mode (x y z theta)',
              'm^2, rad^2', 0.0, 1.0, read_only=True),
    ParamSpec('r_marker', 0.005 ** 2, 'fixed variance of each marker coordinate (markers '
              'mode)', 'm^2', 1e-12, 1.0, read_only=True),
    ParamSpec('gate_probability', _TUNED.gate_probability, 'chi-square gate probability; 1.0 '
              '= no gating', '-', 0.5, 1.0, read_only=True),
    ParamSpec('measurement_cov_scale', _TUNED.measurement_cov_scale, 'factor on each '
              "measurement's own covariance (use_measurement_covariance)", '-', 1e-3, 1e3,
              read_only=True),
    ParamSpec('max_consecutive_gated', _TUNED.max_consecutive_gated, 'this many gated '
              'measurements in a row re-initialise the filter (a jump)', '-', 1, 100000,
              read_only=True),
    ParamSpec('max_gap_s', _TUNED.max_gap_s, 'a longer gap since the last accepted '
              'measurement re-initialises the filter', 's', 0.01, 3600.0, read_only=True),
    ParamSpec('history_s', _TUNED.history_s, 'late measurements up to this age are applied '
              'at their stamp (roll back and replay)', 's', 0.001, 10.0, read_only=True),
    ParamSpec('backwards_reset_s', _TUNED.backwards_reset_s, 'a stamp this far before the '
              'filter time restarts the filter (clock reset)', 's', 0.001, 3600.0,
              read_only=True),
    ParamSpec('init_max_interval_s', _TUNED.init_max_interval_s, 'the initialising fixes '
              'must lie within this span', 's', 0.001, 60.0, read_only=True),
    ParamSpec('init_fixes', _TUNED.init_fixes, 'fixes of the least-squares fit that starts '
              '(and after a jump restarts) the filter', '-', 2, 1000, read_only=True),
    ParamSpec('init_span_s', _TUNED.init_span_s, 'or fewer fixes (>= 2) once they span '
              'this long (a slow stream)', 's', 0.001, 60.0, read_only=True),
    ParamSpec('init_sigma_acc', list(_TUNED.init_sigma_acc), 'prior sigma of the '
              'accelerations at initialisation (x y z theta)', 'm/s^2, rad/s^2', 0.0, 1e3,
              read_only=True),
    ParamSpec('init_sigma_jerk', list(_TUNED.init_sigma_jerk), 'prior sigma of the jerks at '
              'initialisation (x y z theta)', 'm/s^3, rad/s^3', 0.0, 1e3, read_only=True),
    ParamSpec('bias_sigma', list(_TUNED.bias_sigma), 'stationary sigma of the slowly varying '
              'error of the triangulated pose (x y z theta), carried as four Gauss-Markov bias '
              'states; all 0 = no bias states', 'm, rad', 0.0, 1.0, read_only=True),
    ParamSpec('bias_time_constant_s', _TUNED.bias_time_constant_s, 'correlation time of the '
              'bias states', 's', 1e-3, 3600.0, read_only=True),
)

def config_from_params(values: dict, markers) -> EkfConfig:
    """EkfConfig from the node's parameter values (raises ValueError on a bad combination).
    In pixels mode without the bias states (the pixels see the pose, not pose + bias).
    """
    kwargs = {k: values[k] for k in CONFIG_SCALARS}
    kwargs.update({k: tuple(float(v) for v in values[k]) for k in CONFIG_TUPLES})
    if values.get('measurement_mode') == 'pixels':
        kwargs['bias_sigma'] = (0.0, 0.0, 0.0, 0.0)
    return EkfConfig(markers=markers, **kwargs)


def pixel_configs(values: dict, site) -> tuple[PixelConfig, PixelFrontConfig]:
    """The pixel model and front-end settings of pixels mode from the parameter values."""
    return (PixelConfig(pixel_sigma_px=values['pixel_sigma_px'],
                        plane_height_m=site.route.height),
            PixelFrontConfig(estimate_offsets=values['estimate_time_offsets'],
                             time_base_sigma_s=values['time_base_sigma_s']))


#: Header comment of each preset file.
PRESET_HEADERS = {
    'ekf_tracker': """\
# ekf_tracker node parameters: the default, i.e. the `tuned` preset in markers mode
# (same values as params/ekf_tuned.yaml; params/ekf_paper.yaml holds the paper's noise).
# Written by `python -m lsvls_bringup.params_files --write`; docs/ekf_tracker.md
# explains every choice.
# Run: python -m ekf_tracker.ekf_node --ros-args --params-file params/ekf_tracker.yaml""",
    'ekf_tuned': """\
# ekf_tracker preset `tuned`: Q from continuous white snap whose spectral density comes
# from the winder's dynamics on the route of the rig (default r = 2 m, lap 17.94 s,
# 0.70 m/s: snap amplitude r w^4 = 0.0301 m/s^4; see filter.tuned_snap_density);
# R = the triangulation covariance sent with each measurement (x 1.25), plus four bias
# states for its slowly varying part (see presets.TUNED_COV_SCALE); with -p
# measurement_mode:=pixels each camera frame on its own (pixel_front), R from the pixel
# noise the front end estimates per camera, no bias states.
# Written by `python -m lsvls_bringup.params_files --write`.
# Run: python -m ekf_tracker.ekf_node --ros-args --params-file params/ekf_tuned.yaml""",
    'ekf_paper': """\
# ekf_tracker preset `paper`: R and Q exactly as the paper's section 3.2:
# R = diag(0.005^2, 0.005^2, 0.005^2, 0.0005^2) in pose mode (markers mode: 0.005^2 per
# marker coordinate); Q = diag(0.01, 0.01, 0.01, 0.001) for every derivative order,
# added once per prediction step; the measurement covariance is not used.
# (snap_density is unused with process_model per_step.)
# Written by `python -m lsvls_bringup.params_files --write`.
# Run: python -m ekf_tracker.ekf_node --ros-args --params-file params/ekf_paper.yaml""",
}



def preset_values(name: str, route: CircularRoute | None = None,
                  mode: str | None = None) -> dict[str, Any]:
    """All node parameters {name: value} of a preset (node defaults for the rest);
    ``mode``: its measurement_mode instead of ``PRESET_MODES[name]``.
    """
    cfg = preset_config(name, route)
    values = {spec.name: spec.default for spec in EKF_SPECS}
    values.update({k: getattr(cfg, k) for k in CONFIG_SCALARS})
    values.update({k: [float(v) for v in getattr(cfg, k)] for k in CONFIG_TUPLES})
    values['measurement_mode'] = mode or PRESET_MODES[name]
    return values


def render(file_name: str, route: CircularRoute | None = None) -> str:
    """Text of params/<file_name>.yaml ('ekf_tracker', 'ekf_tuned' or 'ekf_paper')."""
    values = preset_values('paper' if file_name == 'ekf_paper' else 'tuned', route)
    return render_yaml('ekf_tracker', PRESET_HEADERS[file_name], EKF_SPECS, values)
