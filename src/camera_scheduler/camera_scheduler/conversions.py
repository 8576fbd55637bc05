"""Message <-> core conversions of the camera scheduler.

``nav_msgs/Odometry`` -> ``WinderEstimate``: the pose covariance rows/columns
(x, y, yaw) = indices (0, 1, 5) of the 6x6; the twist is in the child frame
(``winder_base``), so its velocity and covariance are rotated into ``map``.
The awake set -> ``diagnostic_msgs/DiagnosticArray`` in the format of
docs/topics.md (``/camera_scheduler/active``).
"""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
import numpy as np

from camera_scheduler.core import CameraState
from camera_scheduler.prediction import WinderEstimate
from lsvls_ros.conversions import (
    pose_covariance_6x6,
    seconds_to_stamp,
    state_from_odometry,
)

_IDX = [0, 1, 5]


def estimate_from_odometry(msg: Odometry) -> WinderEstimate:
    """Odometry -> WinderEstimate (time = header stamp, s). May hold NaN: check is_finite."""
    s = state_from_odometry(msg)
    pose_cov = pose_covariance_6x6(msg)[np.ix_(_IDX, _IDX)]
    twist_cov = np.array(msg.twist.covariance, dtype=float).reshape(6, 6)[np.ix_(_IDX, _IDX)]
    c, sn = math.cos(s['yaw']), math.sin(s['yaw'])
    rot = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
    vel_cov = rot @ twist_cov @ rot.T
    return WinderEstimate(t=s['t'], x=s['x'], y=s['y'], z=s['z'], yaw=s['yaw'], vx=s['vx'],
                          vy=s['vy'], yaw_rate=s['yaw_rate'],
                          covariance=0.5 * (pose_cov + pose_cov.T),
                          velocity_covariance=0.5 * (vel_cov + vel_cov.T))


def active_message(stamp_s: float, states: dict[int, CameraState], reason: str,
                   name: str = 'camera_scheduler: active') -> DiagnosticArray:
    """The awake set: one status, message = ``reason``, values ``awake`` and ``camera_NN``.

    ``camera_NN`` is ``awake`` (enabled: waking or delivering), ``asleep`` or ``failed``.
    """
    msg = DiagnosticArray()
    msg.header.stamp = seconds_to_stamp(stamp_s)
    awake = [cid for cid, st in sorted(states.items())
             if st in (CameraState.WAKING, CameraState.AWAKE)]
    values = [KeyValue(key='awake', value=','.join(str(c) for c in awake))]
    for cid, st in sorted(states.items()):
        text = {CameraState.WAKING: 'awake', CameraState.AWAKE: 'awake',
                CameraState.ASLEEP: 'asleep', CameraState.FAILED: 'failed'}[st]
        values.append(KeyValue(key=f'camera_{cid:02d}', value=text))
    msg.status = [DiagnosticStatus(level=DiagnosticStatus.OK, name=name, message=reason,
                                   hardware_id='camera_scheduler', values=values)]
    return msg


def parse_active_message(msg: DiagnosticArray) -> tuple[str, list[int], dict[str, str]]:
    """Inverse of ``active_message``: (reason, awake ids, {camera_NN: state})."""
    status = msg.status[0]
    values = {kv.key: kv.value for kv in status.values}
    awake_text = values.pop('awake', '')
    awake = [int(v) for v in awake_text.split(',') if v]
    return status.message, awake, values
