"""The camera_scheduler node in its own process, fed over real DDS by fake odometry and
fake camera drivers (the camera model with a wake-up delay) from the test process."""

import math
from pathlib import Path
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PolygonStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from ros_helpers import node_process, private_node, spin_until
from std_msgs.msg import Bool
import yaml

from camera_scheduler.conversions import parse_active_message
from camera_scheduler.visibility import FootprintModel
from lsvls_core.paths import default_rig_file
from lsvls_core.rig import load_site
from lsvls_ros.conversions import blobs_to_polygon, odometry_from_state
from lsvls_ros.qos import LATCHED_QOS, RELIABLE_QOS, SENSOR_QOS

pytestmark = [pytest.mark.ros, pytest.mark.slow]

LAP_S = 120.0         # slow lap so that the test tolerates a loaded machine
START_DEG = 10.0      # cameras 1, 2 alone; 3 and 4 join at 30-31 deg
LOOKAHEAD_S = 3.0     # release_lookahead_s: 1, 2 are released 9 deg before they lose it
KILL_DEG = 42.0       # camera 3 stops delivering here (1, 2 still see until 47-49 deg)
FAKE_WAKE_S = 0.1     # fake driver: enable -> first frame


@pytest.fixture(scope='module')
def slow_rig(tmp_path_factory):
    data = yaml.safe_load(Path(default_rig_file()).read_text())
    data['lsvls_rig']['route']['lap_period'] = LAP_S
    path = tmp_path_factory.mktemp('rig') / 'rig_slow.yaml'
    path.write_text(yaml.safe_dump(data))
    return str(path)


class FakeRig:
    """Odometry publisher and 16 fake drivers following their enable commands."""

    def __init__(self, node, site, kill=None):
        self.node = node
        self.site = site
        self.model = FootprintModel(site)
        self.kill = kill or {}
        self.t0 = None          # the winder waits at START_DEG until the node commands all

        self.odom_pub = node.create_publisher(Odometry, '/winder/odom', RELIABLE_QOS)
        self.blob_pubs = {c.camera_id: node.create_publisher(
            PolygonStamped, f'/{c.name}/blobs', SENSOR_QOS) for c in site.cameras}
        self.enable = {}
        self.enabled_at = {}
        self.history = []
        self.active = []
        for cam in site.cameras:
            node.create_subscription(Bool, f'/{cam.name}/enable',
                                     lambda m, cid=cam.camera_id: self.on_enable(cid, m),
                                     LATCHED_QOS)
        node.create_subscription(DiagnosticArray, '/camera_scheduler/active',
                                 lambda m: self.active.append(parse_active_message(m)),
                                 LATCHED_QOS)
        self.diag = {}
        node.create_subscription(DiagnosticArray, '/diagnostics', self.on_diagnostics, 10)
        self.diag_pub = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
        node.create_timer(0.01, self.tick)

    def now(self):
        return self.node.get_clock().now().nanoseconds * 1e-9

    def azimuth_deg(self, t=None):
        if self.t0 is None:
            return START_DEG
        t = self.now() if t is None else t
        return START_DEG + 360.0 * (t - self.t0) / LAP_S

    def on_enable(self, cid, msg):
        if self.enable.get(cid) != msg.data:
            self.enabled_at[cid] = self.now()
            self.history.append((self.azimuth_deg(), cid, msg.data))
        self.enable[cid] = msg.data
        if self.t0 is None and len(self.enable) == len(self.site.cameras):
            self.t0 = self.now()

    def tick(self):
        t = self.now()
        route = self.site.route
        tau = math.radians(self.azimuth_deg(t)) / route.angular_rate
        x, y, z, yaw, vx, vy, w = route.state_at(tau)
        cov = np.diag([1e-5, 1e-5, 1e-5, 1e6, 1e6, 1e-5])
        self.odom_pub.publish(odometry_from_state(
            t, 'map', 'winder_base', x=x, y=y, z=z, yaw=yaw, vx=vx, vy=vy, vz=0.0, yaw_rate=w,
            pose_covariance=cov, twist_covariance=np.diag([1e-4] * 6)))
        pose = np.array([x, y, z, yaw])
        for cid, on in self.enable.items():
            if not on or t - self.enabled_at[cid] < FAKE_WAKE_S:
                continue
            if cid in self.kill and self.azimuth_deg(t) >= self.kill[cid]:
                continue
            vis = self.model.visible_markers(pose, cid)
            blobs = np.column_stack([vis, np.full(len(vis), 3.0)])
            self.blob_pubs[cid].publish(blobs_to_polygon(t, f'camera_{cid:02d}_optical', blobs))

    def on_diagnostics(self, msg):
        for status in msg.status:
            if status.name == 'camera_scheduler: scheduler':
                self.diag = {kv.key: kv.value for kv in status.values}

    def report_wake_up(self, cid, seconds):
        """What a driver reports: status hardware_id camera_NN, key wake_up_time_s."""
        self.diag_pub.publish(DiagnosticArray(status=[DiagnosticStatus(
            name='camera_scheduler_test: camera', hardware_id=f'camera_{cid:02d}',
            values=[KeyValue(key='wake_up_time_s', value=f'{seconds}')])]))

    def awake(self):
        return sorted(c for c, on in self.enable.items() if on)


@pytest.mark.parametrize('policy', ['footprint', 'sector'])
def test_scheduler_node_wakes_hands_over_and_replaces_a_dead_camera(slow_rig, policy):
    site = load_site(slow_rig)
    # search_dwell_s 5 s: on a loaded machine the fake rig's first frames can take longer
    # than the default 1 s, and this test is about handover and replacement, not the sweep
    params = {'rig_file': slow_rig, 'wake_up_time_s': 0.2, 'decision_rate_hz': 50.0,
              'release_lookahead_s': LOOKAHEAD_S, 'fail_frames': 40, 'policy': policy,
              'plan_coverage': False,
              'search_dwell_s': 5.0}
    with node_process('camera_scheduler.scheduler_node', params) as proc, \
            private_node('scheduler_test') as (node, executor):
        rig = FakeRig(node, site, kill={3: KILL_DEG})
        # every camera gets a command; after the first fix only cameras 1 and 2 stay awake
        assert spin_until(executor, lambda: len(rig.enable) == 16 and rig.awake() == [1, 2],
                          30.0), (proc.poll(), rig.enable)
        assert rig.azimuth_deg() < 30.0, 'machine too slow for this test'
        # handover: 3 and 4 are woken before they see, then 1 and 2 are released
        assert spin_until(executor, lambda: rig.awake() == [3, 4], 20.0), rig.history
        woken = {cid: az for az, cid, on in rig.history if on and cid in (3, 4)}
        assert woken[4] < 30.5 and woken[3] < 31.5, woken
        def reasons():
            return ' '.join(r for r, _, _ in rig.active)
        spin_until(executor, lambda: 'camera_02 deactivate' in reasons(), 5.0)
        assert 'camera_01 deactivate: handover to' in reasons()
        assert 'camera_02 deactivate: handover to camera_03, camera_04' in reasons()
        # camera 3 dies at 38 deg: it is marked failed and camera 1 or 2 replaces it
        assert spin_until(executor, lambda: rig.azimuth_deg() > KILL_DEG, 30.0)
        assert spin_until(executor, lambda: rig.enable.get(3) is False
                          and (rig.enable.get(1) or rig.enable.get(2)), 10.0), rig.history
        spin_until(executor, lambda: any(s.get('camera_03') == 'failed'
                                         for _, _, s in rig.active), 5.0)
        last_reason, awake, states = rig.active[-1]
        assert states['camera_03'] == 'failed', rig.active[-3:]
        assert 4 in awake and (1 in awake or 2 in awake)
        texts = ' '.join(r for r, _, _ in rig.active)
        assert 'camera_03 failed' in texts and 'replacement' in texts
        # diagnostics: the failed camera and the driver-reported wake-up time
        rig.report_wake_up(5, 0.75)
        assert spin_until(executor, lambda: rig.diag.get('failed_cameras') == '3'
                          and rig.diag.get('wake_up_time_max_s') == '0.75', 10.0), rig.diag
        assert int(rig.diag['failures']) >= 1 and int(rig.diag['replacements']) >= 1
        assert proc.poll() is None


def test_bad_parameter_exits_with_code_2():
    cmd = [sys.executable, '-m', 'camera_scheduler.scheduler_node', '--ros-args', '-p',
           'policy:=bogus']
    t0 = time.monotonic()
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    assert 'policy' in result.stderr
    assert time.monotonic() - t0 < 60


def test_help_lists_the_parameters():
    result = subprocess.run([sys.executable, '-m', 'camera_scheduler.scheduler_node', '--help'],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0
    for name in ('policy', 'wake_up_time_s', 'fail_frames', 'early_release'):
        assert name in result.stdout


def test_parameters_change_at_run_time_and_are_validated():
    import rclpy
    from rclpy.parameter import Parameter

    from camera_scheduler.scheduler_node import CameraSchedulerNode
    rclpy.init()
    try:
        node = CameraSchedulerNode()
        try:
            ok = node.set_parameters([Parameter('min_on_s', value=1.5)])[0]
            assert ok.successful and node.core.config.min_on_s == 1.5
            bad = node.set_parameters([Parameter('sleep_margin_px', value=50.0)])[0]
            assert not bad.successful and 'hysteresis' in bad.reason
            assert node.core.config.sleep_margin_px == 0.0
            assert not node.set_parameters([Parameter('policy', value='sector')])[0].successful
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown()
