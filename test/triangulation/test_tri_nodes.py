"""The frame_sync and triangulator nodes in-process (private context) and as processes."""

import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PolygonStamped, PoseWithCovarianceStamped
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_helpers import spin_until
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Bool
from synth import simulate, truth_pose

from lsvls_ros.conversions import blobs_to_polygon
from lsvls_ros.qos import LATCHED_QOS, RELIABLE_QOS, SENSOR_QOS
from triangulation.conversions import cloud_to_markers, make_cloud, msg_to_pose
from triangulation.frame_sync_node import FrameSyncNode
from triangulation.triangulation_node import TriangulatorNode

pytestmark = pytest.mark.ros


@pytest.fixture
def graph():
    context = Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    overrides = [Parameter('max_age', value=30.0)]
    sync = FrameSyncNode(context=context, parameter_overrides=overrides)
    tri = TriangulatorNode(context=context, parameter_overrides=overrides)
    probe = Node('probe', context=context)
    for n in (sync, tri, probe):
        executor.add_node(n)
    try:
        yield sync, tri, probe, executor
    finally:
        executor.shutdown()
        for n in (sync, tri, probe):
            n.destroy_node()
        rclpy.shutdown(context=context)


def test_frames_in_poses_and_markers_out_and_bad_input_counted(graph, site):
    sync, tri, probe, executor = graph
    poses, markers, diags = [], [], []
    probe.create_subscription(PoseWithCovarianceStamped, '/winder/pose_measured',
                              poses.append, RELIABLE_QOS)
    probe.create_subscription(PointCloud2, '/winder/markers', markers.append, RELIABLE_QOS)
    probe.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
    pubs = {cid: probe.create_publisher(PolygonStamped, f'/camera_{cid:02d}/blobs', SENSOR_QOS)
            for cid in (1, 2, 3)}
    enable3 = probe.create_publisher(Bool, '/camera_03/enable', LATCHED_QOS)
    ir_pub = probe.create_publisher(PointCloud2, '/ir_frames', RELIABLE_QOS)
    enable3.publish(Bool(data=False))
    assert spin_until(executor, lambda: pubs[1].get_subscription_count() == 1
                      and ir_pub.get_subscription_count() == 1, 20.0)
    spin_until(executor, lambda: 3 not in sync.sync.awake, 10.0)
    assert 3 not in sync.sync.awake
    t0 = probe.get_clock().now().nanoseconds * 1e-9 - 5.0
    frames = simulate(site, 0.3, 1.3, [1, 2], np.random.default_rng(0))
    bad = {40: ('camera_05_optical', None), 80: ('camera_77_optical', None),
           120: ('nonsense', None), 160: (None, np.array([[np.nan, 1.0, 1.0]]))}
    for k, f in enumerate(frames):
        frame_id, blobs = bad.get(k, (None, None))
        if frame_id or blobs is not None:
            pubs[f.camera_id].publish(blobs_to_polygon(
                t0 + f.stamp, frame_id or f'camera_{f.camera_id:02d}_optical',
                f.blobs if blobs is None else blobs))
        pubs[f.camera_id].publish(blobs_to_polygon(t0 + f.stamp,
                                                   f'camera_{f.camera_id:02d}_optical',
                                                   f.blobs))
        for _ in range(4):
            executor.spin_once(timeout_sec=0.0)
    ir_pub.publish(make_cloud(t0 + 2.0, 'map', ('u', 'v'), np.zeros((1, 2))))
    assert spin_until(executor, lambda: len(poses) >= 60 and tri.tri.counters['malformed_set'],
                      30.0)
    spin_until(executor, lambda: any('frame_sync' in s.name for d in diags for s in d.status),
               5.0)
    c = sync.sync.counters
    assert c['frame_id_mismatch'] == 1 and c['camera_not_in_rig'] == 1
    assert c['unknown_camera_id'] == 1 and c['invalid_blobs'] == 1
    errs = []
    for msg in poses:
        stamp, pose, cov = msg_to_pose(msg)
        assert np.isfinite(pose).all() and np.isfinite(cov).all()
        truth = truth_pose(site, stamp - t0)
        errs.append(np.abs(pose[:3] - truth[:3]).max())
    assert np.median(errs) < 0.005
    stamp, m, mcov, counts = cloud_to_markers(markers[-1])
    assert m.shape == (3, 3) and (counts == 2).all()
    names = {s.name for d in diags for s in d.status}
    assert 'frame_sync: synchroniser' in names

    def dropped_per_topic() -> dict[str, int]:
        """The newest camera_NN_dropped of each topic (a total since the start)."""
        latest = {}
        for d in diags:
            for st in d.status:
                for kv in st.values:
                    if kv.key.endswith('_dropped'):
                        latest[kv.key] = int(kv.value)
        return latest

    def publishers_named() -> bool:
        return any(kv.key.endswith('_publishers') and '/probe' in kv.value
                   for d in diags for st in d.status for kv in st.values)
    # the drops of each camera topic are counted and its publishers named
    assert spin_until(executor, lambda: publishers_named()
                      and sum(dropped_per_topic().values()) >= 4, 5.0), dropped_per_topic()


@pytest.mark.parametrize('drain, max_sets', [(True, 1000), (False, 1000), (True, 2)])
def test_a_backlog_of_frames_is_synchronised_in_stamp_order(drain, max_sets, site):
    """A starved process finds each camera's queue full, and the EventsExecutor hands over
    one subscription's queue at a time: the sets still get both cameras (with ``drain``
    off, as before, one camera's stream runs ahead and the sets close without the other),
    and only the newest ``max_sets_per_wakeup`` of them are published.
    """
    from rclpy.experimental import EventsExecutor

    context = Context()
    rclpy.init(context=context)
    executor = EventsExecutor(context=context)
    sync = FrameSyncNode(context=context, parameter_overrides=[
        Parameter('max_age', value=30.0), Parameter('max_sets_per_wakeup', value=max_sets)])
    probe = Node('probe', context=context)
    sets = []
    probe.create_subscription(PointCloud2, '/ir_frames', sets.append, RELIABLE_QOS)
    pubs = {cid: probe.create_publisher(PolygonStamped, f'/camera_{cid:02d}/blobs', SENSOR_QOS)
            for cid in (1, 2)}
    if not drain:
        sync._blob_subs = {}
    try:
        for n in (sync, probe):
            executor.add_node(n)
        assert spin_until(executor, lambda: all(p.get_subscription_count() for p in
                                                pubs.values()), 20.0)
        t0 = probe.get_clock().now().nanoseconds * 1e-9 - 5.0
        frames = simulate(site, 0.3, 0.4, [1, 2], np.random.default_rng(1))
        assert len(frames) == 20
        for f in frames:     # ten frames of each camera wait in the queues (their depth)
            pubs[f.camera_id].publish(blobs_to_polygon(
                t0 + f.stamp, f'camera_{f.camera_id:02d}_optical', f.blobs))
        spin_until(executor, lambda: False, 2.0)     # everything delivered
        with_both = [m for m in sets if m.width >= 6]   # six blobs: both cameras
        counters = sync.sync.counters
        if not drain:
            assert len(with_both) <= 2
        elif max_sets == 1000:
            assert len(with_both) >= 8 and counters['backlog_frames'] >= 10
        else:
            assert len(with_both) == len(sets) == 2 and counters['sets_shed'] >= 6
            stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in sets]
            assert stamps[-1] > t0 + 0.38          # the newest sets were kept
    finally:
        executor.shutdown()
        for n in (sync, probe):
            n.destroy_node()
        rclpy.shutdown(context=context)


def run_module(module, *args):
    return subprocess.run([sys.executable, '-m', module, *args], capture_output=True, text=True,
                          timeout=60)


def test_bad_parameters_exit_2_and_help_exits_0():
    bad = run_module('triangulation.frame_sync_node', '--ros-args', '-p', 'slop_s:=-1.0')
    assert bad.returncode == 2 and 'slop' in bad.stderr
    bad = run_module('triangulation.triangulation_node', '--ros-args', '-p', 'z_min:=5.0')
    assert bad.returncode == 2 and 'z_min' in bad.stderr
    bad = run_module('triangulation.triangulation_node', '--ros-args', '-p',
                     'rig_file:=/nonexistent.yaml')
    assert bad.returncode == 2 and 'nonexistent' in bad.stderr
    ok = run_module('triangulation.frame_sync_node', '--help')
    assert ok.returncode == 0 and 'max_interp_gap' in ok.stdout
