"""The live EKF's journal in a bag reproduces every /winder/odom offline (real DDS)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_helpers import node_process, private_node, spin_until
from sensor_msgs.msg import PointCloud2
import yaml

from ekf_tracker import synthetic as syn
from ekf_tracker.conversions import cloud_from_markers
from lsvls_bringup import journal_replay
from lsvls_bringup.bag import open_bag
from lsvls_bringup.graph import node_parameters
from lsvls_core.paths import params_dir

pytestmark = pytest.mark.ros

#: A non-default configuration, given to the live node and to the replay as one file.
CHANGED = {'gate_probability': 0.999, 'measurement_cov_scale': 1.7,
           'prediction_rate_hz': 40.0, 'pose_variance_floor': [1e-6, 1e-6, 1e-7]}


def test_the_recorded_journal_reproduces_every_odometry_message(tmp_path):
    extra = tmp_path / 'ekf_changed.yaml'
    extra.write_text(yaml.safe_dump({'ekf_tracker': {'ros__parameters': CHANGED}}))
    merged = tmp_path / 'ekf_tracker.yaml'     # what the main job hands the node
    values = node_parameters('ekf_tracker', params_dir(), extra_params_files=(extra,))
    merged.write_text(yaml.safe_dump({'ekf_tracker': {'ros__parameters': values}}))
    bag = tmp_path / 'bag'
    samples = list(syn.stream(syn.SyntheticConfig(duration_s=4.0, seed=7)))
    with private_node('journal_test') as (node, executor):
        pub = node.create_publisher(PointCloud2, '/winder/markers',
                                    QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        with node_process('lsvls_bringup.recorder_node',
                          {'bag_path': str(bag), 'discovery_period_s': 0.05,
                           'topics': ['/winder/odom', '/ekf_tracker/inputs']}) as rec:
            ekf = subprocess.Popen(
                [sys.executable, '-m', 'ekf_tracker.ekf_node', '--ros-args', '--params-file',
                 str(merged)], env=os.environ.copy(), stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT, text=True)
            try:
                assert spin_until(executor, lambda: pub.get_subscription_count() > 0, 30.0)
                time.sleep(1.0)    # the recorder discovers the EKF's topics
                t0 = time.time()
                for s in samples:
                    delay = t0 + s.t - time.time()
                    if delay > 0:
                        executor.spin_once(timeout_sec=delay)
                    pub.publish(cloud_from_markers(t0 + s.t, s.markers, s.covs))
                executor.spin_once(timeout_sec=1.0)
            finally:
                ekf.send_signal(signal.SIGINT)
                out = ekf.communicate(timeout=20)[0]
            assert ekf.returncode == 0, out
            time.sleep(0.5)
        assert rec.returncode == 0, rec.stdout.read()
    contents = open_bag(bag)
    assert len(contents.by_topic('/ekf_tracker/inputs')) > 10
    from lsvls_core.paths import default_rig_file
    from lsvls_core.rig import load_site

    site = load_site(default_rig_file())
    check = journal_replay.check_journal(contents, site, values)
    assert check.replayed > 200 and check.unmatched == 0, check
    assert check.max_difference <= 1e-9, check
    assert check.passes(1e-9), check
    # the command line, with the same file: reproduced; without it: not
    assert journal_replay.main([str(bag), '--params-file', str(extra)]) == 0
    assert journal_replay.main([str(bag)]) == 1
