"""Prediction, footprint projection and the derived theta-sector table."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from camera_scheduler.prediction import predict, predict_trajectory, WinderEstimate
from camera_scheduler.sector import derive_sector_table
from camera_scheduler.visibility import blobs_match, FootprintModel
from lsvls_core.rig_design import design_ring_rig


@pytest.fixture(scope='module')
def table(site):
    return derive_sector_table(site)


def estimate_at(route, t, cov=None):
    x, y, z, yaw, vx, vy, w = route.state_at(t)
    return WinderEstimate(t=t, x=x, y=y, z=z, yaw=yaw, vx=vx, vy=vy, yaw_rate=w,
                          covariance=np.zeros((3, 3)) if cov is None else cov)


@settings(max_examples=50, deadline=None)
@given(st.floats(0.0, 18.0), st.floats(-2.0, 3.0))
def test_constant_turn_prediction_is_exact_on_the_route(site, t, tau):
    route = site.route
    poses, _ = predict_trajectory(estimate_at(route, t), np.array([tau]))
    truth = route.state_at(t + tau)
    assert np.allclose(poses[0], truth[:4], atol=1e-9)
    carried = predict(estimate_at(route, t), t + tau)
    assert carried.vx == pytest.approx(truth[4], abs=1e-9)
    assert carried.vy == pytest.approx(truth[5], abs=1e-9)


def test_zero_yaw_rate_is_a_straight_line_and_covariance_grows():
    est = WinderEstimate(t=0.0, x=1.0, y=2.0, z=0.3, yaw=0.5, vx=0.3, vy=-0.4,
                         covariance=np.diag([1e-4, 1e-4, 1e-4]),
                         velocity_covariance=np.diag([1e-3, 1e-3, 1e-3]))
    poses, covs = predict_trajectory(est, np.array([0.0, 1.0, 2.0]))
    assert np.allclose(poses[:, :2], [[1.0, 2.0], [1.3, 1.6], [1.6, 1.2]])
    variances = covs[:, 0, 0]
    assert variances[0] == pytest.approx(1e-4)
    assert variances[0] < variances[1] < variances[2]


def test_clearance_matches_the_camera_model(site):
    model = FootprintModel(site)
    for t in np.linspace(0.0, site.route.lap_period, 37):
        pose = site.route.state_at(t)[:4]
        clear = model.clearance(pose[None])[0]
        points = site.markers.world_points(*pose)
        for c, cam in enumerate(site.cameras):
            ref = cam.distance_to_image_edge(points).min()
            if math.isfinite(ref):
                assert clear[c] == pytest.approx(ref, abs=1e-6)
            else:
                assert clear[c] == -math.inf
            assert (clear[c] >= 10.0) == bool(cam.sees(points, 10.0).all())


def test_projection_sigma_matches_monte_carlo(site):
    model = FootprintModel(site)
    pose = site.route.state_at(1.0)[:4]
    cov = np.array([[2e-4, 5e-5, 0.0], [5e-5, 1e-4, 1e-5], [0.0, 1e-5, 4e-4]])
    _, sigma, _ = model.project(pose[None], cov[None])
    rng = np.random.default_rng(3)
    d = rng.multivariate_normal(np.zeros(3), cov, size=40000)
    samples = np.column_stack([pose[0] + d[:, 0], pose[1] + d[:, 1],
                               np.full(len(d), pose[2]), pose[3] + d[:, 2]])
    pixels, _, _ = model.project(samples)
    i = model.index(1)
    assert np.allclose(sigma[0, i], pixels[:, i].std(axis=0), rtol=0.03)
    # inflation lowers the clearance by k sigma along the limiting axis
    raw = model.clearance(pose[None])[0, i]
    inflated = model.clearance(pose[None], cov[None], k_sigma=3.0)[0, i]
    assert raw - 3.0 * sigma[0, i].max() - 1e-9 <= inflated < raw


def test_blob_matching():
    predicted = np.array([[100.0, 100.0], [200.0, 100.0], [150.0, 200.0]])
    sigma = np.ones((3, 2))
    blobs = np.array([[150.0, 205.0, 3], [99.0, 101.0, 3], [500.0, 500.0, 2],
                      [203.0, 98.0, 3]])
    assert blobs_match(predicted, sigma, blobs, gate_px=10.0)
    assert not blobs_match(predicted, sigma, blobs[:2], gate_px=10.0)
    assert not blobs_match(predicted, sigma, blobs + [60.0, 0.0, 0.0], gate_px=10.0)
    # one blob may not serve two markers
    same = np.array([[100.0, 100.0, 3], [100.0, 100.0, 3], [500.0, 500.0, 3]])
    assert not blobs_match(predicted, sigma, same, gate_px=10.0)


def test_sector_table_is_contiguous_and_every_sector_has_two_cameras(table):
    assert table.sectors[0].start == 0.0
    assert table.sectors[-1].end == pytest.approx(2 * math.pi)
    for a, b in zip(table.sectors[:-1], table.sectors[1:]):
        assert a.end == pytest.approx(b.start)
        assert a.cameras != b.cameras
    assert min(len(s.cameras) for s in table.sectors) >= 2
    text = table.format()
    assert 'theta0 ' in text and 'c1,c2' in text


def test_sector_table_matches_the_footprint_geometry(site, table):
    """At route azimuths away from the thresholds the table lists exactly the cameras
    whose image holds all three markers >= margin px inside."""
    model = FootprintModel(site)
    route = site.route
    edges = np.array([s.start for s in table.sectors] + [2 * math.pi])
    resolution = 2 * math.pi / 3588
    checked = 0
    for theta in np.linspace(0.0, 2 * math.pi, 721, endpoint=False):
        if np.min(np.abs(edges - theta)) < 2 * resolution:
            continue
        t = (theta - route.start_azimuth) / route.angular_rate
        pose = route.state_at(t)[:4]
        clear = model.clearance(pose[None])[0]
        seeing = {cid for cid, c in zip(model.camera_ids, clear) if c >= table.margin_px}
        assert set(table.cameras_at(theta)) == seeing, math.degrees(theta)
        checked += 1
    assert checked > 650


def test_sector_table_follows_the_rig(site, table):
    """No threshold is typed in: a lower rig gives a narrower footprint and other thresholds."""
    low = design_ring_rig(site.route, site.markers, camera_height=2.6, radial_offset=0.6)
    other = derive_sector_table(low)
    assert [s.start for s in other.sectors] != [s.start for s in table.sectors]
    width = {cid: sum((b - a) % (2 * math.pi) for a, b in iv)
             for cid, iv in table.intervals.items()}
    width_low = {cid: sum((b - a) % (2 * math.pi) for a, b in iv)
                 for cid, iv in other.intervals.items()}
    assert all(width_low[c] < width[c] for c in width)


def test_fast_route_coverage_equals_the_shared_one(site):
    from camera_scheduler.sector import fast_route_coverage
    from lsvls_core.rig_design import route_coverage
    ref = route_coverage(site, samples=900)
    fast = fast_route_coverage(site, samples=900)
    assert np.array_equal(ref.seeing, fast.seeing)
    assert ref.camera_ids == fast.camera_ids
