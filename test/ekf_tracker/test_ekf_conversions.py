import math

import numpy as np
import pytest
from sensor_msgs.msg import PointField

from ekf_tracker import synthetic as syn
from ekf_tracker.conversions import (
    cloud_from_markers,
    markers_from_cloud,
    MessageError,
    odometry_from_filter,
    pose_from_msg,
    pose_msg_from_state,
)
from ekf_tracker.filter import EkfConfig, WinderEkf
from ekf_tracker.odometry import twist_and_covariance
from ekf_tracker.prediction import extrapolate_unicycle
from lsvls_core.route import CircularRoute
from lsvls_ros.conversions import state_from_odometry
from triangulation import conversions as tri


def sample(t=1.23):
    return syn.make_sample(syn.SyntheticConfig(), t, np.random.default_rng(0))


def test_marker_cloud_round_trip():
    s = sample()
    msg = cloud_from_markers(s.t, s.markers, s.covs)
    t, markers, covs = markers_from_cloud(msg)
    assert t == pytest.approx(s.t, abs=1e-9)
    assert np.array_equal(markers, s.markers)
    assert np.allclose(covs, s.covs, rtol=0, atol=1e-18)
    assert msg.header.frame_id == 'map'
    assert [f.name for f in msg.fields][:3] == ['x', 'y', 'z']


def test_marker_cloud_with_shuffled_field_offsets():
    s = sample()
    msg = cloud_from_markers(s.t, s.markers, s.covs)
    rows = np.frombuffer(bytes(msg.data), '<f8').reshape(3, 10)[:, ::-1].copy()
    names = [f.name for f in msg.fields][::-1]
    msg.fields = [PointField(name=n, offset=8 * i, datatype=PointField.FLOAT64, count=1)
                  for i, n in enumerate(names)]
    msg.data = rows.tobytes()
    assert np.array_equal(markers_from_cloud(msg)[1], s.markers)


@pytest.mark.parametrize('breakage', ['points', 'field', 'type', 'short'])
def test_malformed_cloud_raises(breakage):
    s = sample()
    msg = cloud_from_markers(s.t, s.markers, s.covs)
    if breakage == 'points':
        msg.width = 2
    elif breakage == 'field':
        msg.fields = msg.fields[1:]
    elif breakage == 'type':
        msg.fields[0].datatype = PointField.FLOAT32
    elif breakage == 'short':
        msg.data = bytes(msg.data)[:100]
    with pytest.raises(MessageError):
        markers_from_cloud(msg)


def tracked_filter():
    ekf = WinderEkf(EkfConfig.white_snap())
    for s in syn.stream(syn.SyntheticConfig(duration_s=6.0, drop_probability=0.0,
                                            burst_rate_hz=0.0)):
        ekf.update_markers(s.t, s.markers, s.covs)
    return ekf


def test_odometry_twist_in_child_frame_and_covariances():
    ekf = tracked_filter()
    mean, cov = ekf.state, ekf.covariance
    msg = odometry_from_filter(ekf.time, 'map', 'winder_base', mean, cov)
    assert msg.header.frame_id == 'map' and msg.child_frame_id == 'winder_base'
    # on the circle the winder drives forward: body twist ~ (0.70, 0, 0), w ~ 0.35
    assert msg.twist.twist.linear.x == pytest.approx(CircularRoute().speed, abs=0.02)
    assert abs(msg.twist.twist.linear.y) < 0.02
    assert msg.twist.twist.angular.z == pytest.approx(CircularRoute().angular_rate, abs=0.01)
    back = state_from_odometry(msg)
    assert back['vx'] == pytest.approx(mean[4]) and back['vy'] == pytest.approx(mean[5])
    assert back['yaw'] == pytest.approx(math.remainder(mean[3], 2 * math.pi))
    for flat in (msg.pose.covariance, msg.twist.covariance):
        c = np.array(flat).reshape(6, 6)
        assert np.isfinite(c).all() and np.allclose(c, c.T)
        assert np.linalg.eigvalsh(c).min() > -1e-12
    pc = np.array(msg.pose.covariance).reshape(6, 6)
    assert pc[5, 5] == pytest.approx(cov[3, 3]) and pc[0, 5] == pytest.approx(cov[0, 3])


def test_twist_covariance_is_the_rotated_state_covariance():
    # Monte Carlo through the exact nonlinear map (body velocity from theta and world v)
    rng = np.random.default_rng(3)
    mean = np.zeros(16)
    mean[3], mean[4], mean[5], mean[7] = 0.8, -0.3, 0.6, 0.35
    a = rng.normal(size=(16, 16)) * 1e-3
    cov = a @ a.T + np.eye(16) * 1e-6
    _, tcov = twist_and_covariance(mean, cov, 1e6)
    draws = rng.multivariate_normal(mean, cov, 200_000)
    c, s = np.cos(draws[:, 3]), np.sin(draws[:, 3])
    body = np.column_stack([c * draws[:, 4] + s * draws[:, 5],
                            -s * draws[:, 4] + c * draws[:, 5], draws[:, 6], draws[:, 7]])
    emp = np.cov(body.T)
    idx = [0, 1, 2, 5]
    assert np.allclose(tcov[np.ix_(idx, idx)], emp, rtol=0.03, atol=1e-9)
    assert tcov[3, 3] == tcov[4, 4] == 1e6


def test_pose_messages_round_trip():
    ekf = tracked_filter()
    msg = pose_msg_from_state(ekf.time, 'map', ekf.state, ekf.covariance, 1e6)
    t, pose, cov = pose_from_msg(msg)
    assert t == pytest.approx(ekf.time, abs=1e-9)
    assert np.allclose(pose[:3], ekf.state[:3])
    assert pose[3] == pytest.approx(math.remainder(ekf.state[3], 2 * math.pi))
    assert np.allclose(cov, ekf.covariance[:4, :4])


@pytest.mark.parametrize('dt', [0.1, 0.5, 2.0])
def test_unicycle_extrapolation_is_exact_on_the_circle(dt):
    route = CircularRoute(start_azimuth=0.4)
    x, y, _, yaw, _, _, w = route.state_at(1.0)
    nx, ny, nyaw = extrapolate_unicycle(x, y, yaw, route.speed, w, dt)
    truth = route.state_at(1.0 + dt)
    assert (nx, ny, nyaw) == pytest.approx((truth[0], truth[1], truth[3]), abs=1e-9)
    assert extrapolate_unicycle(0.0, 0.0, 0.0, 1.0, 0.0, 2.0) == pytest.approx((2.0, 0.0, 0.0))


def test_contract_with_the_triangulator_messages():
    s = sample()
    t, markers, covs = markers_from_cloud(tri.markers_to_cloud(s.t, s.markers, s.covs,
                                                               np.array([2, 2, 3])))
    assert t == pytest.approx(s.t, abs=1e-9)
    assert np.array_equal(markers, s.markers) and np.allclose(covs, s.covs, atol=1e-18)
    t2, m2, c2, counts = tri.cloud_to_markers(cloud_from_markers(s.t, s.markers, s.covs))
    assert np.array_equal(m2, s.markers) and np.allclose(c2, s.covs, atol=1e-18)
    t3, pose, cov = pose_from_msg(tri.pose_to_msg(s.t, s.pose, s.pose_cov))
    assert np.allclose(pose, s.pose) and np.allclose(cov, s.pose_cov, atol=1e-18)
