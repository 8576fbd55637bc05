import math

import numpy as np
import pytest
from sensor_msgs.msg import PointCloud2

from triangulation.conversions import (
    cloud_to_markers,
    cloud_to_observations,
    frame_set_to_cloud,
    make_cloud,
    MARKER_FIELDS,
    markers_to_cloud,
    msg_to_pose,
    pose_to_msg,
)
from triangulation.sync import CameraObservation, FrameSet


def test_ir_frames_round_trip():
    obs = (CameraObservation(3, np.array([[1.5, 2.25, 3.0], [1000.0, 700.5, 15.0]]), 1.0, 1.0,
                             True, 1e-4, np.array([0.8, 0.75])),
           CameraObservation(7, np.zeros((0, 3)), 1.0, 1.0, False, 1e-4),
           CameraObservation(4, np.array([[10.0, 20.0, 1.0]]), 1.0, 1.0, False, 1e-4))
    msg = frame_set_to_cloud(FrameSet(1234.5678912, obs))
    assert [f.name for f in msg.fields][:4] == ['camera_id', 'u', 'v', 'size']
    assert msg.header.frame_id == 'map' and msg.width == 3
    stamp, out = cloud_to_observations(msg)
    assert stamp == pytest.approx(1234.5678912, abs=1e-9)
    assert [c for c, _, _ in out] == [3, 4]
    assert np.array_equal(out[0][1], obs[0].blobs) and np.allclose(out[0][2], [0.8, 0.75])
    assert np.array_equal(out[1][1], obs[2].blobs) and np.allclose(out[1][2], [1.0])


def test_ir_frames_without_sigma_scale_and_empty():
    values = np.array([[1.0, 10.0, 20.0, 2.0], [2.0, 30.0, 40.0, 3.0]])
    msg = make_cloud(5.0, 'map', ('camera_id', 'u', 'v', 'size'), values)
    _, out = cloud_to_observations(msg)
    assert [c for c, _, _ in out] == [1, 2] and np.allclose(out[1][2], 1.0)
    _, none = cloud_to_observations(frame_set_to_cloud(FrameSet(1.0, ())))
    assert none == []


@pytest.mark.parametrize('mutate', ['missing_field', 'short_data', 'fractional_id',
                                    'wrong_type'])
def test_malformed_ir_frames_raise(mutate):
    values = np.array([[1.0, 10.0, 20.0, 2.0]])
    msg = make_cloud(5.0, 'map', ('camera_id', 'u', 'v', 'size'), values)
    if mutate == 'missing_field':
        msg.fields = msg.fields[:3]
    elif mutate == 'short_data':
        msg.data = bytes(msg.data)[:10]
    elif mutate == 'fractional_id':
        msg = make_cloud(5.0, 'map', ('camera_id', 'u', 'v', 'size'), values + [0.5, 0, 0, 0])
    else:
        msg.fields[1].datatype = 7  # FLOAT32
    with pytest.raises(ValueError):
        cloud_to_observations(msg)


def test_markers_round_trip_with_the_contract_fields():
    rng = np.random.default_rng(0)
    markers = rng.normal(size=(3, 3))
    a = rng.normal(size=(3, 3, 3))
    cov = a @ a.transpose(0, 2, 1)
    msg = markers_to_cloud(7.25, markers, cov, np.array([2, 3, 4]))
    assert isinstance(msg, PointCloud2)
    assert tuple(f.name for f in msg.fields) == MARKER_FIELDS
    assert all(f.datatype == 8 for f in msg.fields) and msg.width == 3
    stamp, m2, c2, n2 = cloud_to_markers(msg)
    assert stamp == 7.25 and np.array_equal(m2, markers) and np.allclose(c2, cov)
    assert n2.tolist() == [2, 3, 4]
    msg.width = 2
    msg.row_step = 2 * msg.point_step
    with pytest.raises(ValueError):
        cloud_to_markers(msg)


def test_pose_round_trip():
    pose = np.array([1.0, -2.0, 0.3, 2.5])
    a = np.random.default_rng(1).normal(size=(4, 4))
    cov = a @ a.T
    msg = pose_to_msg(3.5, pose, cov, roll_pitch_variance=1e6)
    cov6 = np.array(msg.pose.covariance).reshape(6, 6)
    assert cov6[3, 3] == cov6[4, 4] == 1e6 and cov6[5, 5] == cov[3, 3]
    assert np.allclose(cov6, cov6.T)
    stamp, p2, c2 = msg_to_pose(msg)
    assert stamp == 3.5 and np.allclose(p2, pose) and np.allclose(c2, cov)
    assert math.isclose(msg.pose.pose.orientation.z, math.sin(1.25))
