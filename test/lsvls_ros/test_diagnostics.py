"""DiagnosticsReporter: counters, values and the input lag that says a node is behind."""

import math

import pytest
from ros_helpers import private_node

from lsvls_ros.diagnostics import DiagnosticsReporter, OK, WARN


def _values(status):
    return {kv.key: kv.value for kv in status.values}


def test_a_node_whose_inputs_wait_too_long_says_it_is_behind():
    with private_node('diag_probe') as (node, _):
        diag = DiagnosticsReporter(node, 'probe', period_s=3600.0, behind_lag_s=0.1)
        for lag in (0.01, 0.02, 0.03):
            diag.lag(lag)
        diag.publish()
        status = diag.status()
        assert status.level == OK and not diag.behind
        values = _values(status)
        assert math.isclose(float(values['lag_mean_ms']), 20.0)
        assert math.isclose(float(values['lag_max_ms']), 30.0)
        assert values['lagged_inputs'] == '3'
        for lag in (0.2, 0.3, math.nan):   # a non-finite lag is ignored
            diag.lag(lag)
        diag.publish()
        status = diag.status()
        assert status.level == WARN and 'behind by 250 ms' in status.message
        assert _values(status)['lagged_inputs'] == '2'
        diag.publish()  # a period without input: not behind
        assert diag.status().level == OK and not diag.behind


def test_a_worse_status_set_by_the_node_is_kept_when_behind():
    with private_node('diag_probe2') as (node, _):
        diag = DiagnosticsReporter(node, 'probe', period_s=3600.0)
        diag.set_status(WARN, 'waiting for fixes')
        diag.lag(1.0)
        diag.publish()
        assert diag.status().message == 'waiting for fixes'


def test_receipt_clock_scales_the_age_by_the_clock_rate(monkeypatch):
    from lsvls_ros import polled
    wall = [1000.0]
    monkeypatch.setattr(polled.time, 'time', lambda: wall[0])
    clock = polled.ReceiptClock()
    clock.tick(50.0)
    assert clock.receipt(50.0, 0.2) == pytest.approx(49.8)      # system time: rate 1
    wall[0] += 1.0
    clock.tick(50.25)                                           # /clock at a factor 0.25
    assert clock.rate == pytest.approx(0.25)
    assert clock.receipt(50.25, 0.2) == pytest.approx(50.2)
    wall[0] += 1.0
    clock.tick(50.25)                                           # paused clock
    assert clock.receipt(50.25, 0.2) == pytest.approx(50.25)


def test_drops_are_reported_per_topic_with_its_publishers():
    from geometry_msgs.msg import PolygonStamped

    from lsvls_ros.diagnostics import TopicDrops
    from lsvls_ros.qos import SENSOR_QOS

    with private_node('drop_probe') as (node, _):
        node.create_publisher(PolygonStamped, '/camera_05/blobs', SENSOR_QOS)
        diag = DiagnosticsReporter(node, 'probe', period_s=3600.0)
        drops = TopicDrops(node, diag)
        assert drops.report() == []
        drops.add('camera_05', '/camera_05/blobs', 3)
        drops.add('camera_05', '/camera_05/blobs')
        drops.add('camera_07', '/camera_07/blobs', 0)         # nothing dropped: not reported
        lines = drops.report()
        assert lines == ['/camera_05/blobs: 4 (publishers /drop_probe)']
        values = _values(diag.status())
        assert values['camera_05_dropped'] == '4'
        assert values['camera_05_publishers'] == '/drop_probe'
        assert 'camera_07_dropped' not in values
        assert drops.report() == []                            # nothing new
        drops.add('camera_05', '/camera_05/blobs', 2)
        assert drops.report() == ['/camera_05/blobs: 2 (publishers /drop_probe)']
        assert drops.total('camera_05') == 6


def test_the_scheduler_core_counts_refused_frames_per_camera(site):
    import numpy as np

    from camera_scheduler.core import CameraScheduler, SchedulerConfig

    core = CameraScheduler(site, SchedulerConfig(), start_time=0.0)
    good = np.array([[500.0, 400.0, 3.0]])
    core.on_frames([(3, 0.01, good, None), (3, 0.02, np.full((1, 3), np.nan), None),
                    (4, 0.02, np.zeros((50, 3)), None), (4, 0.03, good * [5.0, 1, 1], None)])
    assert core.stats.rejected_frames_by_camera == {3: 1, 4: 2}
    assert core.stats.rejected_inputs == 3
