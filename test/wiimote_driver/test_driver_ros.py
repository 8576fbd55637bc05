"""wiimote_driver nodes as separate processes over real DDS (loopback only)."""

import math
import os
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PolygonStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from ros_helpers import node_process, private_node, ros_args, spin_until
from sensor_msgs.msg import CameraInfo
from std_msgs.msg import Bool

from lsvls_ros.conversions import odometry_from_state, stamp_to_seconds
from lsvls_ros.qos import LATCHED_QOS, RELIABLE_QOS, SENSOR_QOS

pytestmark = pytest.mark.ros
MODULE = 'wiimote_driver.driver_node'


def driver(camera_id, **params):
    """A driver process with the realism sources off, as params/wiimote_driver.yaml ships."""
    return node_process(MODULE, {'camera_id': camera_id, **params},
                        remaps={'__ns': f'/camera_{camera_id:02d}'})


class Probe:
    """Subscribes the blobs, camera_info and diagnostics of some cameras."""

    def __init__(self, node, camera_ids):
        self.rx = {c: [] for c in camera_ids}     # (receipt time s, stamp s, n points, frame)
        self.info = {}
        self.diag = {}
        for c in camera_ids:
            node.create_subscription(PolygonStamped, f'/camera_{c:02d}/blobs',
                                     lambda m, c=c: self._blobs(c, m), SENSOR_QOS)
            node.create_subscription(CameraInfo, f'/camera_{c:02d}/camera_info',
                                     lambda m, c=c: self.info.__setitem__(c, m), LATCHED_QOS)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._diag, 10)

    def _blobs(self, c, msg):
        self.rx[c].append((time.time(), stamp_to_seconds(msg.header.stamp), msg))

    def _diag(self, msg):
        for status in msg.status:
            self.diag[status.hardware_id] = {kv.key: kv.value for kv in status.values}

    def after(self, c, t):
        return [r for r in self.rx[c] if r[0] > t]


def spin_for(executor, seconds):
    spin_until(executor, lambda: False, seconds)


def stamp_rate(rows):
    stamps = np.array([r[1] for r in rows])
    return (len(stamps) - 1) / (stamps[-1] - stamps[0]), float(np.median(np.diff(stamps)))


def test_two_drivers_100hz_and_sleep_silences_one(capsys, site):
    with private_node('test_driver_probe') as (node, executor):
        probe = Probe(node, (1, 3))
        enable_pub = node.create_publisher(Bool, '/camera_01/enable', LATCHED_QOS)
        with driver(1) as p1, driver(3) as p3:
            assert spin_until(executor, lambda: all(len(v) >= 100 for v in probe.rx.values()),
                              60.0), f'no frames: {[len(v) for v in probe.rx.values()]}'
            assert spin_until(executor, lambda: len(probe.info) == 2, 10.0)
            # steady state: measure over 3 s of receipt time
            t_start = time.time()
            spin_for(executor, 3.0)
            t_end = time.time()
            rates = {}
            for c in (1, 3):
                rows = [r for r in probe.rx[c] if t_start < r[0] <= t_end]
                rate, period = stamp_rate(rows)
                rates[c] = (rate, period, len(rows) / (t_end - t_start))
                assert 90.0 < rate < 105.0, (c, rate)          # 1 % frames dropped by default
                assert period == pytest.approx(0.01, abs=0.0005)
                assert 50.0 < len(rows) / (t_end - t_start) < 150.0
                assert all(r[2].header.frame_id == f'camera_{c:02d}_optical' for r in rows)
                assert all(len(r[2].polygon.points) <= 4 for r in rows)
            # camera_info: P maps world points to the camera's pixels
            P = np.array(probe.info[1].p).reshape(3, 4)
            np.testing.assert_allclose(P, site.camera(1).projection_matrix, rtol=1e-9)

            # sleep camera 1
            assert spin_until(executor, lambda: enable_pub.get_subscription_count() > 0, 20.0)
            t_cmd = time.time()
            enable_pub.publish(Bool(data=False))
            spin_for(executor, 1.5)
            last = probe.rx[1][-1]
            silence_by_stamp = last[1] - t_cmd
            silence_by_receipt = last[0] - t_cmd
            assert silence_by_stamp < 0.05, silence_by_stamp
            assert silence_by_receipt < 1.0, silence_by_receipt     # loaded machine: generous
            assert probe.after(1, t_cmd + 0.5) == []
            others = probe.after(3, t_cmd + 0.3)
            assert len(others) >= 50, 'camera 3 stopped as well'
            # wake camera 1 again
            t_wake = time.time()
            enable_pub.publish(Bool(data=True))
            assert spin_until(executor, lambda: probe.after(1, t_wake), 10.0)
            wake_by_receipt = probe.after(1, t_wake)[0][0] - t_wake
            assert spin_until(executor, lambda: 'camera_03' in probe.diag and probe.diag.get(
                'camera_01', {}).get('connection') == 'streaming'
                and 'wake_up_time_s' in probe.diag['camera_01'], 20.0), probe.diag
            d1, d3 = probe.diag['camera_01'], probe.diag['camera_03']
            assert float(d3['frame_rate_hz']) > 50.0
            assert d1['connection'] == 'streaming'
            wake_reported = float(d1['wake_up_time_s'])
            assert 0.08 <= wake_reported < 2.0
        assert p1.returncode == 0 and p3.returncode == 0
    with capsys.disabled():
        print(f'\n[wiimote_driver] rates (stamp rate Hz, median period s, receipt rate Hz): '
              f'{rates}; sleep: last frame stamp {1e3 * silence_by_stamp:.1f} ms, receipt '
              f'{1e3 * silence_by_receipt:.1f} ms after the command; wake: first frame '
              f'{1e3 * wake_by_receipt:.1f} ms after the command (driver reports '
              f'{1e3 * wake_reported:.1f} ms)')


def test_topic_truth_is_projected_at_capture_times(site):
    cam = site.camera(1)
    # winder standing on the route point camera 1 looks at, heading along the route
    phi = math.radians(22.5)
    x, y, z = site.route.radius * math.cos(phi), site.route.radius * math.sin(phi), \
        site.route.height
    yaw = phi + math.pi / 2
    expected = cam.project(site.markers.world_points(x, y, z, yaw))
    with private_node('test_truth_probe') as (node, executor):
        probe = Probe(node, (1,))
        truth_pub = node.create_publisher(Odometry, '/winder/ground_truth', RELIABLE_QOS)

        def publish_truth():
            t = time.time()
            truth_pub.publish(odometry_from_state(t, 'map', 'winder_base', x=x, y=y, z=z,
                                                  yaw=yaw, vx=0.0, vy=0.0, vz=0.0,
                                                  yaw_rate=0.0))
        with driver(1, truth_source='topic', dropout_prob=0.0) as proc:
            assert spin_until(executor, lambda: len(probe.rx[1]) >= 50, 60.0)
            # no ground truth yet: empty frames
            assert all(len(r[2].polygon.points) == 0 for r in probe.rx[1])
            node.create_timer(0.01, publish_truth)
            t_truth = time.time()
            spin_for(executor, 2.0)
            rows = [r for r in probe.after(1, t_truth + 0.5)]
            assert len(rows) > 50
            for _, _, msg in rows:
                pts = np.array([[p.x, p.y] for p in msg.polygon.points])
                assert len(pts) == 3
                # every expected marker pixel has a blob within 3 px (noise 0.5 px + rounding)
                d = np.linalg.norm(pts[:, None, :] - expected[None, :, :], axis=2)
                assert d.min(axis=0).max() < 3.0
        assert proc.returncode == 0


def test_hid_backend_with_emulated_wiimote():
    with private_node('test_hid_probe') as (node, executor):
        probe = Probe(node, (5,))
        enable_pub = node.create_publisher(Bool, '/camera_05/enable', LATCHED_QOS)
        with driver(5, backend='hid', hid_device='fake') as proc:
            assert spin_until(executor, lambda: len(probe.rx[5]) >= 200, 60.0)
            rate, period = stamp_rate(probe.rx[5][-150:])
            assert rate == pytest.approx(100.0, rel=0.05)
            assert spin_until(executor, lambda: enable_pub.get_subscription_count() > 0, 20.0)
            t_cmd = time.time()
            enable_pub.publish(Bool(data=False))
            spin_for(executor, 1.0)
            assert probe.rx[5][-1][1] - t_cmd < 0.05
            assert probe.after(5, t_cmd + 0.5) == []
            spin_until(executor, lambda: probe.diag.get('camera_05', {}).get('connection')
                       == 'asleep', 5.0)
            assert probe.diag['camera_05']['connection'] == 'asleep'
            t_wake = time.time()
            enable_pub.publish(Bool(data=True))
            assert spin_until(executor, lambda: probe.after(5, t_wake), 10.0)
        assert proc.returncode == 0


@pytest.mark.parametrize('params, message', [
    ({'camera_id': 42}, 'camera 42 is not in the rig'),
    ({'camera_id': 0}, "'camera_id'"),
    ({'camera_id': 1, 'pixel_noise_px': '.nan'}, "'pixel_noise_px'"),
    ({'camera_id': 1, 'dropout_prob': 2.0}, "'dropout_prob'"),
    ({'camera_id': 1, 'backend': 'usb'}, "'backend'"),
    ({'camera_id': 1, 'rig_file': '/nonexistent/rig.yaml'}, '/nonexistent/rig.yaml'),
])
def test_bad_parameters_exit_2(params, message):
    proc = subprocess.run([sys.executable, '-m', MODULE, *ros_args(params)],
                          env=dict(os.environ), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert message in proc.stderr


def test_multi_driver_hosts_several_cameras_in_one_process():
    with private_node('test_multi_probe') as (node, executor):
        probe = Probe(node, (2, 4))
        enable_pub = node.create_publisher(Bool, '/camera_04/enable', LATCHED_QOS)
        with node_process('wiimote_driver.multi_driver',
                          {'camera_ids': [2, 4]}) as proc:
            assert spin_until(executor, lambda: all(len(v) >= 200 for v in probe.rx.values()),
                              60.0), f'no frames: {[len(v) for v in probe.rx.values()]}'
            for c in (2, 4):
                rate, period = stamp_rate(probe.rx[c][-150:])
                assert 85.0 < rate < 105.0, (c, rate)
                assert period == pytest.approx(0.01, abs=0.0005)
            assert spin_until(executor, lambda: enable_pub.get_subscription_count() > 0, 20.0)
            t_cmd = time.time()
            enable_pub.publish(Bool(data=False))
            spin_for(executor, 1.0)
            assert probe.rx[4][-1][1] - t_cmd < 0.05
            assert probe.after(4, t_cmd + 0.5) == []
            assert len(probe.after(2, t_cmd + 0.3)) >= 30
        assert proc.returncode == 0


def test_multi_driver_rejects_unknown_camera():
    proc = subprocess.run([sys.executable, '-m', 'wiimote_driver.multi_driver',
                           *ros_args({'camera_ids': [1, 99]})],
                          env=dict(os.environ), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "'camera_ids'" in proc.stderr
