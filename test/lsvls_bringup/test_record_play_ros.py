"""Recorder and player over real DDS (separate processes), read back with rosbags and mcap."""

import time

from geometry_msgs.msg import Point32, PolygonStamped
from mcap.reader import make_reader
from nav_msgs.msg import Odometry
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_helpers import node_process, private_node, spin_until
from rosbags.rosbag2 import Reader

from lsvls_bringup.bag import open_bag
from lsvls_ros.qos import SENSOR_QOS

# Deep enough that a reader on a loaded machine never drops a sample of the burst
# (keep-last 10 loses samples the application has not taken yet, even when reliable).
DEEP_RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)

pytestmark = pytest.mark.ros


def wait_for_subscribers(node, executor, pubs, timeout_s=20.0):
    return spin_until(executor, lambda: all(p.get_subscription_count() > 0 for p in pubs),
                      timeout_s)


def test_record_then_play(tmp_path):
    bag = tmp_path / 'bag'
    with private_node('test_publisher') as (node, executor):
        odom_pub = node.create_publisher(Odometry, '/winder/odom', DEEP_RELIABLE)
        blob_pub = node.create_publisher(PolygonStamped, '/camera_07/blobs', SENSOR_QOS)
        with node_process('lsvls_bringup.recorder_node',
                          {'bag_path': str(bag), 'topics': ['/winder/odom', '/camera_07/blobs'],
                           'discovery_period_s': 0.05}) as rec:
            assert wait_for_subscribers(node, executor, [odom_pub, blob_pub]), \
                'recorder never subscribed'
            time.sleep(0.5)
            for i in range(100):
                msg = Odometry()
                msg.header.frame_id = 'map'
                msg.pose.pose.position.x = float(i)
                odom_pub.publish(msg)
                blobs = PolygonStamped()
                blobs.header.frame_id = 'camera_07_optical'
                blobs.polygon.points = [Point32(x=float(i), y=2.0, z=3.0)]
                blob_pub.publish(blobs)
                executor.spin_once(timeout_sec=0.01)
            time.sleep(1.0)
        assert rec.returncode == 0, rec.stdout.read()
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts['/winder/odom'] == 100
    assert counts['/camera_07/blobs'] >= 95  # best effort on loopback
    with open(next(bag.glob('*.mcap')), 'rb') as f:
        assert sum(1 for _ in make_reader(f).iter_messages()) == sum(counts.values())
    contents = open_bag(bag)
    xs = [m.decode().pose.pose.position.x for m in contents.by_topic('/winder/odom')]
    assert xs == [float(i) for i in range(100)]

    received = []
    with private_node('test_listener') as (node, executor):
        node.create_subscription(Odometry, '/replay/winder/odom',
                                 lambda m: received.append((time.monotonic(),
                                                            m.pose.pose.position.x)),
                                 DEEP_RELIABLE)
        with node_process('lsvls_bringup.player_node',
                          {'bag_path': str(bag), 'remap_prefix': '/replay',
                           'topics': ['/winder/odom'], 'start_offset_s': 0.0,
                           'time_scale': 1.0, 'wait_for_subscribers': 1}) as player:
            spin_until(executor, lambda: len(received) >= 100, 30.0)
            player.wait(timeout=30)
    assert [x for _, x in received] == xs
    # Original timing: the recording took >= 1 s (100 x 10 ms); so does the replay.
    span = received[-1][0] - received[0][0]
    recorded = (contents.by_topic('/winder/odom')[-1].t_ns
                - contents.by_topic('/winder/odom')[0].t_ns) * 1e-9
    assert span == pytest.approx(recorded, abs=0.5)
