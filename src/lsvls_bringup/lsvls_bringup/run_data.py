"""The recorded run read out of a bag: odometry, the camera schedule, camera frames,
latencies and marker blackouts -- ROS-free (messages decoded by ``lsvls_bringup.bag``).

Times are seconds: "receive time" is the recorder's receipt (the bag's clock), "stamp"
the message header's stamp. Odometry series hold the pose in the world frame ``map``
(x, y in m, yaw in rad) and world-frame velocities (v_x, v_y in m/s, w in rad/s):
nav_msgs/Odometry's twist is in the child frame ``winder_base`` and is rotated here.
Decoded quantities are cached per bag (``BagContents.derived``); messages that do not
decode are skipped and, for odometry and the schedule, counted (``undecodable``).
"""

from __future__ import annotations

import math

import numpy as np

from lsvls_bringup.bag import BagContents
from lsvls_bringup.evaluation import Series
from lsvls_core.markers import quaternion_to_yaw
from lsvls_core.stamps import stamp_to_seconds

#: the simulator's true pose and twist (nav_msgs/Odometry)
GROUND_TRUTH = '/winder/ground_truth'
#: the live EKF's estimate (nav_msgs/Odometry)
ODOM = '/winder/odom'
#: the scheduler's status (diagnostic_msgs/DiagnosticArray: awake ids, failed cameras)
ACTIVE = '/camera_scheduler/active'
#: the triangulated markers: their receipt is the end of the capture -> measurement latency
MEASURED = '/winder/markers'
#: the simulator's marker blackouts (std_msgs/Bool, true while every marker is hidden)
MARKERS_HIDDEN = '/winder/markers_hidden'


def _stamp(msg) -> float:
    return stamp_to_seconds(msg.header.stamp)


def _empty_series() -> Series:
    empty = np.zeros(0)
    return Series(empty, empty, empty, empty, empty, empty, empty)


def odometry_series(contents: BagContents, topic: str) -> tuple[Series, np.ndarray]:
    """Series (world-frame velocities) and (N, 3, 3) pose covariances over x, y, yaw.

    Decoded once per bag and topic (the report, the offline presets and replay reuse it).
    Messages that do not decode as nav_msgs/Odometry are skipped and counted
    (``undecodable(contents, topic)``).
    """
    return contents.derived(('odometry', topic), lambda: _decode_odometry(contents, topic))


def undecodable(contents: BagContents, topic: str) -> int:
    """Messages of ``topic`` that ``odometry_series`` or ``schedule`` could not decode."""
    return contents.derived(('undecodable', topic), lambda: 0)


def _decode_odometry(contents: BagContents, topic: str) -> tuple[Series, np.ndarray]:
    rows, covs = [], []
    bad = 0
    for msg in contents.by_topic(topic):
        try:
            odom = msg.decode()
            yaw = quaternion_to_yaw(odom.pose.pose.orientation)
            c, s = math.cos(yaw), math.sin(yaw)
            bx, by = odom.twist.twist.linear.x, odom.twist.twist.linear.y
            row = (_stamp(odom), odom.pose.pose.position.x, odom.pose.pose.position.y, yaw,
                   c * bx - s * by, s * bx + c * by, odom.twist.twist.angular.z)
            cov = np.asarray(odom.pose.covariance, dtype=float).reshape(6, 6)
        except Exception:  # noqa: BLE001 - a damaged or foreign message is skipped, counted
            bad += 1
            continue
        rows.append(row)
        covs.append(cov[np.ix_([0, 1, 5], [0, 1, 5])])
    contents.derived(('undecodable', topic), lambda: bad)
    if not rows:
        return _empty_series(), np.zeros((0, 3, 3))
    data = np.array(rows, dtype=float)
    order = np.argsort(data[:, 0], kind='stable')
    data = data[order]
    _, unique = np.unique(data[:, 0], return_index=True)
    data = data[unique]
    covs = np.array(covs)[order][unique]
    return Series(*data.T), covs


def _scheduler_messages(contents: BagContents) -> list[tuple[float, dict[str, str]]]:
    """(receive time s, key -> value) of every /camera_scheduler/active status."""
    def decode() -> list[tuple[float, dict[str, str]]]:
        out, bad = [], 0
        for msg in contents.by_topic(ACTIVE):
            try:
                statuses = [{kv.key: kv.value for kv in status.values}
                            for status in msg.decode().status]
            except Exception:  # noqa: BLE001 - a damaged message is skipped, counted
                bad += 1
                continue
            out += [(msg.t_ns * 1e-9, values) for values in statuses]
        contents.derived(('undecodable', ACTIVE), lambda: bad)
        return out
    return contents.derived('scheduler', decode)


def _ids(text: str) -> frozenset[int]:
    out = set()
    for value in text.split(','):
        try:
            out.add(int(value))
        except ValueError:
            continue
    return frozenset(out)


def schedule(contents: BagContents) -> list[tuple[float, frozenset[int]]]:
    """(receive time s, awake camera ids) from /camera_scheduler/active."""
    return [(t, _ids(values.get('awake', ''))) for t, values in _scheduler_messages(contents)]


def scheduler_failures(contents: BagContents) -> dict[int, float]:
    """Camera id -> receive time (s) of the first status in which the scheduler marked it
    failed.
    """
    out: dict[int, float] = {}
    for t, values in _scheduler_messages(contents):
        for key, value in values.items():
            if key.startswith('camera_') and value == 'failed':
                try:
                    out.setdefault(int(key[len('camera_'):]), t)
                except ValueError:
                    continue
    return out


def camera_last_frames(contents: BagContents) -> dict[int, float]:
    """Camera id -> receive time (s) of its last /camera_NN/blobs message (cameras with
    frames only).
    """
    out = {}
    for topic in contents.topics:
        parts = topic.strip('/').split('/')
        if len(parts) != 2 or parts[1] != 'blobs' or not parts[0].startswith('camera_'):
            continue
        try:
            cid = int(parts[0][len('camera_'):])
        except ValueError:
            continue
        frames = contents.by_topic(topic)
        if frames:
            out[cid] = frames[-1].t_ns * 1e-9
    return out


def awake_at(sched: list[tuple[float, frozenset[int]]], t: np.ndarray,
             all_ids: tuple[int, ...]) -> list[frozenset[int]]:
    """The awake set in force at each time (all cameras before the first message)."""
    times = np.array([s[0] for s in sched]) if sched else np.zeros(0)
    out = []
    for ti in t:
        k = int(np.searchsorted(times, ti, side='right')) - 1
        out.append(sched[k][1] if k >= 0 else frozenset(all_ids))
    return out


def latencies(contents: BagContents) -> dict[str, float]:
    """Latencies (ms) of the recorded run: capture -> /winder/markers receipt, capture
    -> the newest set an arriving /winder/odom can hold, odom stamp -> receipt. They depend
    on the bag only (``evaluate_series`` caches them per bag). Undecodable messages and
    non-finite stamps are left out.
    """
    def stamps(msgs) -> tuple[np.ndarray, np.ndarray]:
        rx, st = [], []
        for m in msgs:
            try:
                st.append(_stamp(m.decode()))
            except Exception:  # noqa: BLE001 - a damaged message is skipped
                continue
            rx.append(m.t_ns * 1e-9)
        rx, st = np.array(rx, dtype=float), np.array(st, dtype=float)
        ok = np.isfinite(st)
        return rx[ok], st[ok]

    latency = {}
    pose_rx, pose_stamp = stamps(contents.by_topic(MEASURED))
    odoms = contents.by_topic(ODOM)
    if pose_rx.size:
        lat = pose_rx - pose_stamp
        latency['capture_to_markers_mean'] = float(lat.mean() * 1e3)
        latency['capture_to_markers_p95'] = float(np.percentile(lat, 95) * 1e3)
        if odoms:
            # age of the newest capture an odometry message can contain when it arrives:
            # its receipt minus the newest set epoch whose pose had arrived before it
            order = np.argsort(pose_rx, kind='stable')
            newest = np.maximum.accumulate(pose_stamp[order])
            odom_rx = np.array([m.t_ns * 1e-9 for m in odoms])
            k = np.searchsorted(pose_rx[order], odom_rx, side='right') - 1
            age = odom_rx[k >= 0] - newest[k[k >= 0]]
            if age.size:
                latency['capture_to_odom_mean'] = float(age.mean() * 1e3)
                latency['capture_to_odom_p95'] = float(np.percentile(age, 95) * 1e3)
    odom_rx, odom_stamp = stamps(odoms[::10])
    if odom_rx.size:
        latency['odom_stamp_to_receipt_mean'] = float((odom_rx - odom_stamp).mean() * 1e3)
    return latency


def marker_blackouts(contents: BagContents) -> list[tuple[float, float]]:
    """(hidden from, shown again at) receive times (s) of the simulator's marker blackouts
    (/winder/markers_hidden); a blackout still on at the end of the bag ends at inf.
    """
    out: list[tuple[float, float]] = []
    since = None
    for m in contents.by_topic(MARKERS_HIDDEN):
        try:
            hidden = bool(m.decode().data)
        except Exception:  # noqa: BLE001 - a damaged message is skipped
            continue
        t = m.t_ns * 1e-9
        if hidden and since is None:
            since = t
        elif not hidden and since is not None:
            out.append((since, t))
            since = None
    if since is not None:
        out.append((since, math.inf))
    return out
