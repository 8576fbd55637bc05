"""The cores' configurations from the params files, as the live graph's nodes build them.

ROS-free. The offline replay (``lsvls_bringup.offline``), the simulated pipelines
(``simulated_pipeline``, ``pixel_pipeline``, ``closed_loop``) and the scenario suite read
params/*.yaml through ``lsvls_bringup.graph.node_parameters`` (the node's params files,
then a user's extra files, checked against the node's table) and build each core's
configuration with the same function the node uses. So an edit of a params file changes
the live graph and every offline result alike.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lsvls_bringup.graph import node_parameters
from lsvls_core.params import config_from_values
from lsvls_core.paths import params_dir as default_params_dir
from lsvls_core.rig import Site

#: The EKF presets and their files: ekf_tracker.yaml, then ekf_<preset>.yaml.
EKF_PRESETS = ('tuned', 'paper')


def _dir(params_dir: Path | None) -> Path:
    return Path(params_dir) if params_dir is not None else default_params_dir()


def sync_config(params_dir: Path | None = None, extra_params_files: tuple = ()):
    """The frame_sync node's ``SyncConfig``."""
    from triangulation.sync import SyncConfig

    values = node_parameters('frame_sync', _dir(params_dir),
                             extra_params_files=extra_params_files)
    return config_from_values(SyncConfig, values)


def triangulator_config(params_dir: Path | None = None, extra_params_files: tuple = ()):
    """The triangulator node's ``TriangulatorConfig``."""
    from triangulation.triangulate import TriangulatorConfig

    values = node_parameters('triangulator', _dir(params_dir),
                             extra_params_files=extra_params_files)
    return config_from_values(TriangulatorConfig, values)


def ekf_parameters(preset: str = 'tuned', params_dir: Path | None = None,
                   extra_params_files: tuple = ()) -> dict[str, Any]:
    """Every ekf_tracker parameter with this preset's files (defaults filled)."""
    if preset not in EKF_PRESETS:
        raise ValueError(f'unknown EKF preset {preset!r} (one of {", ".join(EKF_PRESETS)})')
    return node_parameters('ekf_tracker', _dir(params_dir), ekf_preset=preset,
                           extra_params_files=extra_params_files)


def ekf_config(site: Site, preset: str = 'tuned', params_dir: Path | None = None, *,
               mode: str | None = None, extra_params_files: tuple = ()):
    """The ``EkfConfig`` the ekf_tracker node runs with this preset's files (and
    ``measurement_mode`` ``mode`` instead of the files' one, when given).
    """
    from ekf_tracker.params import config_from_params

    values = ekf_parameters(preset, params_dir, extra_params_files)
    if mode is not None:
        values['measurement_mode'] = mode
    return config_from_params(values, site.markers)


def pixel_configs(site: Site, preset: str = 'tuned', params_dir: Path | None = None,
                  extra_params_files: tuple = ()):
    """(``PixelConfig``, ``PixelFrontConfig``) of the ekf_tracker node in pixels mode."""
    from ekf_tracker.params import pixel_configs as from_values

    return from_values(ekf_parameters(preset, params_dir, extra_params_files), site)


def scheduler_config(params_dir: Path | None = None, extra_params_files: tuple = ()):
    """The camera_scheduler node's ``SchedulerConfig``."""
    from camera_scheduler.core import SchedulerConfig

    values = node_parameters('camera_scheduler', _dir(params_dir),
                             extra_params_files=extra_params_files)
    return config_from_values(SchedulerConfig, values)


def sim_params(site: Site, params_dir: Path | None = None, extra_params_files: tuple = ()):
    """The simulated camera model (``SimParams``) of the wiimote_driver node."""
    from wiimote_driver.params import sim_params as from_values

    values = node_parameters('wiimote_driver', _dir(params_dir),
                             extra_params_files=extra_params_files,
                             overrides={'camera_id': site.camera_ids[0]})
    return from_values(values, (site.route.centre_x, site.route.centre_y))
