import os
import subprocess
import sys

from mcap.reader import make_reader
from nav_msgs.msg import Odometry
import pytest
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader

from lsvls_bringup.bag import BagError, BagWriter, make_qos, open_bag, recover_bag


def odom_bytes(x: float) -> bytes:
    msg = Odometry()
    msg.header.frame_id = 'map'
    msg.pose.pose.position.x = x
    return serialize_message(msg)


def test_round_trip_rosbags_and_mcap(tmp_path):
    path = tmp_path / 'bag'
    with BagWriter(path) as writer:
        writer.add_topic('/winder/odom', 'nav_msgs/msg/Odometry',
                         make_qos(reliable=True, transient_local=False))
        for i in range(200):
            writer.write('/winder/odom', 'nav_msgs/msg/Odometry', 10**9 + i * 10**7,
                         odom_bytes(float(i)))
    with Reader(path) as reader:
        assert reader.message_count == 200
        assert [c.topic for c in reader.connections] == ['/winder/odom']
    with open(next(path.glob('*.mcap')), 'rb') as f:
        assert sum(1 for _ in make_reader(f).iter_messages()) == 200
    contents = open_bag(path)
    assert not contents.truncated
    assert contents.messages[-1].decode().pose.pose.position.x == 199.0


def test_existing_path_refused(tmp_path):
    (tmp_path / 'bag').mkdir()
    with pytest.raises(BagError, match='exists'):
        BagWriter(tmp_path / 'bag')


def test_unknown_type_refused(tmp_path):
    with BagWriter(tmp_path / 'bag') as writer:
        with pytest.raises(BagError, match='typestore'):
            writer.add_topic('/x', 'nope_msgs/msg/Nope')


def test_killed_writer_leaves_readable_bag(tmp_path):
    path = tmp_path / 'killed'
    raw = odom_bytes(1.5)
    code = (
        'import os\n'
        'from lsvls_bringup.bag import BagWriter\n'
        f'w = BagWriter({str(path)!r}, flush_period_s=0.5)\n'
        'for i in range(1000):\n'
        f'    w.write("/winder/odom", "nav_msgs/msg/Odometry", 10**9 + i * 10**7, {raw!r})\n'
        'os._exit(9)\n')
    subprocess.run([sys.executable, '-c', code], check=False, env=os.environ)
    contents = open_bag(path)
    assert contents.truncated and 'metadata.yaml missing' in contents.problem
    # Everything up to the last flush (<= 0.5 s = 50 messages before the cut) survives.
    assert 950 <= len(contents.messages) < 1000
    recovered = recover_bag(path, tmp_path / 'recovered')
    again = open_bag(tmp_path / 'recovered')
    assert not again.truncated and len(again.messages) == len(recovered.messages)


def test_cut_file_reads_up_to_the_cut(tmp_path):
    path = tmp_path / 'bag'
    with BagWriter(path, flush_period_s=0.1) as writer:
        for i in range(500):
            writer.write('/winder/odom', 'nav_msgs/msg/Odometry', 10**9 + i * 10**7,
                         odom_bytes(float(i)))
    mcap = next(path.glob('*.mcap'))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    (path / 'metadata.yaml').unlink()
    contents = open_bag(path)
    assert contents.truncated
    assert 100 < len(contents.messages) < 500
    xs = [m.decode().pose.pose.position.x for m in contents.messages]
    assert xs == sorted(xs) and xs[0] == 0.0


def test_missing_bag():
    with pytest.raises(BagError, match='no such bag'):
        open_bag('/nonexistent/bag')
