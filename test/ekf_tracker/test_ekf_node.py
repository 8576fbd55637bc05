"""The ekf_tracker node: in-process (private context) and as a separate process over DDS."""

from contextlib import contextmanager
import math
from pathlib import Path
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_helpers import node_process, spin_until
from sensor_msgs.msg import PointCloud2

from ekf_tracker import synthetic as syn
from ekf_tracker.conversions import cloud_from_markers
from ekf_tracker.ekf_node import EkfNode
from ekf_tracker.params import EKF_SPECS as SPECS
from ekf_tracker.params import preset_values
from lsvls_core.route import CircularRoute
from lsvls_ros.conversions import seconds_to_stamp, state_from_odometry, yaw_to_quaternion
from lsvls_ros.params import ParameterError
from lsvls_ros.qos import RELIABLE_QOS

ROOT = Path(__file__).resolve().parents[2]
PARAMS = ROOT / 'params'
#: the tests that feed /winder/markers run the node in markers mode (the default is pixels)
MARKERS = [Parameter('measurement_mode', value='markers')]


# ------------------------------------------------------------------ parameter files
@contextmanager
def ekf_in_context(args=(), overrides=()):
    context = Context()
    rclpy.init(context=context, args=['ekf_test', '--ros-args', *args])
    executor = SingleThreadedExecutor(context=context)
    nodes = []
    try:
        node = EkfNode(context=context, parameter_overrides=list(overrides))
        probe = Node('ekf_probe', context=context)
        nodes = [node, probe]
        for n in nodes:
            executor.add_node(n)
        yield node, probe, executor
    finally:
        executor.shutdown()
        for n in nodes:
            n.destroy_node()
        rclpy.shutdown(context=context)


@pytest.mark.parametrize('name,preset', [('ekf_tracker', 'tuned'), ('ekf_tuned', 'tuned'),
                                         ('ekf_paper', 'paper')])
def test_parameter_files_load_into_the_node(name, preset):
    with ekf_in_context(['--params-file', str(PARAMS / f'{name}.yaml')]) as (node, _, _):
        expected = preset_values(preset)
        for spec in SPECS:
            value = node.get_parameter(spec.name).value
            want = expected[spec.name]
            if isinstance(want, list):
                assert value == want, spec.name
            elif isinstance(want, (str, bool)):
                assert value == want, spec.name
            else:
                assert value == want, spec.name   # exact: the file holds the double
        cfg = node.ekf.config
        assert cfg.process_model == ('per_step' if preset == 'paper' else 'white_snap')
        assert cfg.use_measurement_covariance == (preset == 'tuned')


def test_bad_parameter_is_refused():
    with pytest.raises(ParameterError):
        with ekf_in_context(overrides=[Parameter('snap_density', value=[1.0, 2.0])]):
            pass
    with pytest.raises(ParameterError):
        with ekf_in_context(overrides=[Parameter('prediction_rate_hz', value=0.0)]):
            pass


# ------------------------------------------------------------------ in-process node
class Feeder:
    """Publishes synthetic /winder/markers stamped with the node clock."""

    def __init__(self, probe, route=None):
        self.pub = probe.create_publisher(PointCloud2, '/winder/markers', RELIABLE_QOS)
        self.pose_pub = probe.create_publisher(PoseWithCovarianceStamped,
                                               '/winder/pose_measured', RELIABLE_QOS)
        self.odom = []
        self.diag = []
        probe.create_subscription(Odometry, '/winder/odom', self.odom.append, RELIABLE_QOS)
        probe.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, 10)
        self.cfg = syn.SyntheticConfig(route=route or CircularRoute())
        self.rng = np.random.default_rng(0)
        self.clock = probe.get_clock()
        self.t0 = self.clock.now().nanoseconds * 1e-9

    def now(self):
        return self.clock.now().nanoseconds * 1e-9

    def sample(self, t=None):
        t = self.now() if t is None else t
        return t, syn.make_sample(self.cfg, t - self.t0, self.rng)

    def send(self, t=None, shift=(0.0, 0.0, 0.0), **breakage):
        t, s = self.sample(t)
        markers, covs = s.markers + np.asarray(shift), s.covs
        if 'nan' in breakage:
            markers = markers.copy()
            markers[0, 0] = math.nan
        if 'not_pd' in breakage:
            covs = covs.copy()
            covs[1] = -covs[1]
        msg = cloud_from_markers(t, markers, covs, frame_id=breakage.get('frame', 'map'))
        if 'malformed' in breakage:
            msg.width = 2
        self.pub.publish(msg)
        return s

    def send_pose(self, t=None):
        t, s = self.sample(t)
        msg = PoseWithCovarianceStamped()
        msg.header.stamp = seconds_to_stamp(t)
        msg.header.frame_id = 'map'
        msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = s.pose[:3]
        msg.pose.pose.orientation = yaw_to_quaternion(s.pose[3])
        cov = np.eye(6) * 1e6
        idx = np.array([0, 1, 2, 5])
        cov[np.ix_(idx, idx)] = s.pose_cov
        msg.pose.covariance = [float(v) for v in cov.ravel()]
        self.pose_pub.publish(msg)
        return s


def run_for(executor, seconds, feeder=None, every=0.01, **send_kw):
    end = time.monotonic() + seconds
    next_send = time.monotonic()
    while time.monotonic() < end:
        if feeder is not None and time.monotonic() >= next_send:
            feeder.send(**send_kw)
            next_send += every
        executor.spin_once(timeout_sec=0.002)


def assert_clean(odoms):
    for m in odoms:
        values = [m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z,
                  m.pose.pose.orientation.z, m.pose.pose.orientation.w,
                  m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.angular.z,
                  *m.pose.covariance, *m.twist.covariance]
        assert all(math.isfinite(v) for v in values)


@pytest.mark.ros
def test_node_tracks_and_survives_bad_input():
    with ekf_in_context(overrides=MARKERS) as (node, probe, executor):
        feeder = Feeder(probe)
        run_for(executor, 2.5, feeder)
        assert len(feeder.odom) > 50
        s = feeder.sample()[1]
        last = state_from_odometry(feeder.odom[-1])
        assert math.hypot(last['x'] - s.truth[0], last['y'] - s.truth[1]) < 0.05
        counts = node.ekf.counters
        for kw in ({'nan': True}, {'not_pd': True}):
            before = counts['invalid']
            feeder.send(**kw)
            run_for(executor, 0.05)
            assert counts['invalid'] == before + 1
        feeder.send(malformed=True)
        feeder.send(frame='odom')
        run_for(executor, 0.2, feeder)
        assert node.diag.counters['malformed'] == 1
        assert node.diag.counters['wrong_frame'] == 1
        # a jump of metres: gated, then re-initialised at the new place
        run_for(executor, 1.0, feeder, shift=(2.0, 1.0, 0.0))
        assert counts['reset_jump'] >= 1
        last = state_from_odometry(feeder.odom[-1])
        s = feeder.sample()[1]
        assert math.hypot(last['x'] - s.truth[0] - 2.0, last['y'] - s.truth[1] - 1.0) < 0.05
        # a gap of seconds: odometry stops (stale), then re-initialises
        run_for(executor, 1.6)
        n_before = len(feeder.odom)
        run_for(executor, 0.5)
        assert len(feeder.odom) == n_before
        assert node.diag.counters['odom_stale_ticks'] > 0
        run_for(executor, 0.5, feeder)
        assert counts['reset_gap'] == 1
        assert len(feeder.odom) > n_before
        # time going backwards (stamps 10 s in the past, e.g. a restarted bag)
        t_back = feeder.now() - 10.0
        for k in range(5):
            feeder.send(t=t_back + 0.01 * k)
        run_for(executor, 0.3)
        assert counts['reset_time_backwards'] == 1
        run_for(executor, 1.5, feeder)
        assert_clean(feeder.odom)
        stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in feeder.odom]
        assert len(stamps) > 200
        node._on_diagnostics()
        run_for(executor, 0.1)
        keys = {kv.key for a in feeder.diag for st in a.status for kv in st.values}
        assert {'update_rate_hz', 'odom_rate_hz', 'nis_mean_window', 'gated', 'invalid',
                'resets_total'} <= keys
        # the refused markers are counted on their topic, whose publishers are named
        values = {kv.key: kv.value for a in feeder.diag for st in a.status for kv in st.values}
        assert values['markers_dropped'] == '2'
        assert values['markers_publishers']     # the feeder's node


@pytest.mark.ros
def test_odometry_follows_each_measurement_and_the_prediction_fills_gaps():
    with ekf_in_context(overrides=MARKERS) as (node, probe, executor):
        feeder = Feeder(probe)
        run_for(executor, 1.5, feeder)
        assert node.ekf.initialised
        # every accepted measurement is published at once, long before the 20 ms of the
        # prediction timer: 20 measurements 50 ms apart, each answered within 15 ms
        late = []
        for _ in range(20):
            run_for(executor, 0.05)
            before = len(feeder.odom)
            feeder.send()
            sent = time.monotonic()
            while len(feeder.odom) == before and time.monotonic() < sent + 1.0:
                executor.spin_once(timeout_sec=0.001)
            late.append(time.monotonic() - sent)
        assert np.median(late) < 0.015, late
        # a measurement within the 5 ms after a publish is published when they are over,
        # not with the 20 ms prediction: two measurements 1 ms apart, both out within 15 ms
        late = []
        for _ in range(10):
            run_for(executor, 0.05)
            before = len(feeder.odom)
            feeder.send()
            run_for(executor, 0.001)
            feeder.send()
            sent = time.monotonic()
            while len(feeder.odom) < before + 2 and time.monotonic() < sent + 1.0:
                executor.spin_once(timeout_sec=0.001)
            late.append(time.monotonic() - sent)
        assert np.median(late) < 0.015, late
        # no measurement (after the queue has drained): the prediction is published every
        # 1 / prediction_rate_hz (50 Hz; a loaded machine delays timers, never adds ticks)
        run_for(executor, 0.1)
        applied = node.ekf.counters['applied']
        n0, wall0 = len(feeder.odom), time.monotonic()
        run_for(executor, 0.5)
        rate = (len(feeder.odom) - n0) / (time.monotonic() - wall0)
        assert node.ekf.counters['applied'] == applied
        assert 15.0 < rate < 60.0, rate
        # measurements faster than max_publish_rate_hz (200 Hz): at most 200 messages a second
        # by the node clock (stamps at least 5 ms apart)
        n0 = len(feeder.odom)
        run_for(executor, 0.5, feeder, every=0.001)
        stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
                           for m in feeder.odom[n0:]])
        assert stamps.size > 10 and np.all(np.diff(stamps) > 0.0049)


@pytest.mark.ros
def test_pose_mode_node():
    with ekf_in_context(overrides=[Parameter('measurement_mode', value='pose')]) as (
            node, probe, executor):
        feeder = Feeder(probe)
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            feeder.send_pose()
            run_for(executor, 0.01)
        assert node.ekf.counters['applied'] > 50
        assert len(feeder.odom) > 50
        assert_clean(feeder.odom)


# ------------------------------------------------------------------ separate process
@pytest.mark.ros
@pytest.mark.slow
def test_stock_subscriber_reads_odometry_from_a_separate_process():
    with node_process('ekf_tracker.ekf_node',
                      params={'lookahead_s': 0.5, 'measurement_mode': 'markers'}) as proc:
        context = Context()
        rclpy.init(context=context)
        probe = Node('ekf_interop_probe', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(probe)
        try:
            feeder = Feeder(probe)
            predicted = []
            probe.create_subscription(PoseWithCovarianceStamped, '/winder/pose_predicted',
                                      predicted.append, RELIABLE_QOS)
            assert spin_until(executor, lambda: feeder.pub.get_subscription_count() > 0, 30.0)
            timer = probe.create_timer(0.01, feeder.send)
            assert spin_until(executor, lambda: len(feeder.odom) >= 20, 60.0), proc.poll()
            start = len(feeder.odom)
            wall0 = time.monotonic()
            spin_until(executor, lambda: False, 3.0)
            wall = time.monotonic() - wall0
            probe.destroy_timer(timer)
            msgs = feeder.odom[start:]
        finally:
            executor.shutdown()
            probe.destroy_node()
            rclpy.shutdown(context=context)
    assert proc.returncode == 0
    # one message per measurement (100 Hz) by the stamps; count tolerant of a loaded machine
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in msgs])
    assert np.all(np.diff(stamps) > 0)
    assert len(msgs) / wall > 50.0
    assert np.median(np.diff(stamps)) == pytest.approx(0.01, abs=0.002)
    assert_clean(msgs)
    route = CircularRoute()
    for m in msgs[-50:]:
        assert m.header.frame_id == 'map' and m.child_frame_id == 'winder_base'
        t = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec - feeder.t0
        truth = route.state_at(t)
        assert math.hypot(m.pose.pose.position.x - truth[0],
                          m.pose.pose.position.y - truth[1]) < 0.05
        yaw = math.atan2(2 * m.pose.pose.orientation.w * m.pose.pose.orientation.z,
                         1 - 2 * m.pose.pose.orientation.z ** 2)
        assert abs(math.remainder(yaw - truth[3], 2 * math.pi)) < 0.05
        # twist in the child frame: forward speed, no sideways speed
        assert m.twist.twist.linear.x == pytest.approx(route.speed, abs=0.05)
        assert abs(m.twist.twist.linear.y) < 0.05
        assert m.twist.twist.angular.z == pytest.approx(route.angular_rate, abs=0.05)
        for flat in (m.pose.covariance, m.twist.covariance):
            c = np.array(flat).reshape(6, 6)
            assert np.allclose(c, c.T) and np.linalg.eigvalsh(c).min() > -1e-12
            assert c[0, 0] > 0 and c[5, 5] > 0
        # the published pose variance holds the share of the bias states (0.6 mm, 0.3 mrad
        # sigma) that the fixes cannot remove: the filter's position is never sub-0.3 mm
        pose_cov = np.array(m.pose.covariance).reshape(6, 6)
        assert pose_cov[0, 0] >= 1e-7 and pose_cov[1, 1] >= 1e-7 and pose_cov[5, 5] >= 1e-8
    assert predicted and predicted[-1].header.frame_id == 'map'


@pytest.mark.ros
@pytest.mark.slow
def test_pixels_mode_tracks_two_simulated_cameras_from_a_separate_process():
    """measurement_mode pixels: the node subscribes each camera's /camera_NN/blobs; two
    simulated cameras (1 and 2, which see the start of the route) publish 3 s of frames
    from this process. A stock subscriber gets odometry within millimetres of the truth;
    a frame with NaN pixels and one in another camera's frame are refused, not fatal."""
    from geometry_msgs.msg import PolygonStamped

    from lsvls_core.rig import load_site
    from lsvls_ros.conversions import blobs_to_polygon
    from lsvls_ros.qos import SENSOR_QOS
    from wiimote_driver.sim_backend import ScriptedTruth, SimParams, SimulatedWiimote

    site = load_site(PARAMS / 'rig.yaml')
    with node_process('ekf_tracker.ekf_node', params={'measurement_mode': 'pixels'}) as proc:
        context = Context()
        rclpy.init(context=context)
        probe = Node('ekf_pixels_probe', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(probe)
        odom = []
        try:
            probe.create_subscription(Odometry, '/winder/odom', odom.append, RELIABLE_QOS)
            pubs = {c: probe.create_publisher(PolygonStamped, f'/camera_{c:02d}/blobs',
                                              SENSOR_QOS) for c in (1, 2)}
            assert spin_until(executor, lambda: all(p.get_subscription_count()
                                                    for p in pubs.values()), 30.0)
            truth = ScriptedTruth(site.route, site.markers)
            cams = [SimulatedWiimote(c, truth, SimParams(), seed=5)
                    for c in site.cameras if c.camera_id in (1, 2)]
            t0 = time.time()
            end = time.monotonic() + 3.0
            while time.monotonic() < end:
                now = time.time() - t0
                for f in sorted((f for cam in cams for f in cam.frames_until(now)),
                                key=lambda f: f.arrival_time):
                    pubs[f.camera_id].publish(blobs_to_polygon(
                        f.stamp + t0, f'camera_{f.camera_id:02d}_optical', f.blobs))
                executor.spin_once(timeout_sec=0.003)
            bad = np.array([[math.nan, 10.0, 2.0]])
            pubs[1].publish(blobs_to_polygon(time.time(), 'camera_01_optical', bad))
            pubs[2].publish(blobs_to_polygon(time.time(), 'camera_01_optical', bad))
            spin_until(executor, lambda: False, 0.5)
        finally:
            executor.shutdown()
            probe.destroy_node()
            rclpy.shutdown(context=context)
        assert proc.poll() is None, 'the node died on the bad frames'
    assert len(odom) > 100
    assert_clean(odom)
    errors = []
    for m in odom[-100:]:
        t = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec - t0
        x, y = site.route.state_at(t)[:2]
        errors.append(math.hypot(m.pose.pose.position.x - x, m.pose.pose.position.y - y))
    assert max(errors) < 0.01, max(errors)
