"""Where the shipped parameter files are: params/ (ROS-free)."""

from __future__ import annotations

import os
from pathlib import Path


def params_dir() -> Path:
    """The directory of the shipped parameter files.

    Order: $LSVLS_PARAMS_DIR; the installed share/lsvls_bringup/params of a
    colcon install (found through ament_index_python when it is installed); the source
    tree's top-level params/.
    """
    env = os.environ.get('LSVLS_PARAMS_DIR')
    if env:
        return Path(env)
    try:
        from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
        try:
            share = Path(get_package_share_directory('lsvls_bringup')) / 'params'
            if share.is_dir():
                return share
        except (PackageNotFoundError, OSError):  # not installed, or no AMENT_PREFIX_PATH
            pass
    except ImportError:  # pragma: no cover - ament_index ships with rclpy
        pass
    return Path(__file__).resolve().parents[3] / 'params'


def default_rig_file() -> str:
    """Path of the default rig (params/rig.yaml)."""
    return str(params_dir() / 'rig.yaml')
