import math

import numpy as np
import pytest
from synth import observe, ring_site

from triangulation.params import DEFAULT_PIXEL_SIGMA_PX as DEFAULT_PIXEL_SIGMA
from triangulation.pixel_noise import PixelNoiseConfig, PixelNoiseEstimator, QUANTISATION_SIGMA_PX
from triangulation.sync import CameraObservation, FrameSet
from triangulation.triangulate import Triangulator, TriangulatorConfig


def residual_set(rng, sigmas, views, outlier_prob=0.0, outlier_px=30.0):
    """Residuals (3, V, 2) of three markers least-squares fitted (3 unknowns each) to the
    views ``views`` (3, V) bool with pixel noise ``sigmas`` (V,) px, equal weights, as
    (I - H) e for a random (2V, 3) Jacobian; with ``outlier_prob`` a view's noise is
    ``outlier_px`` instead.
    """
    n_views = len(sigmas)
    res = np.zeros((3, n_views, 2))
    for m in range(3):
        idx = np.nonzero(views[m])[0]
        J = rng.normal(size=(2 * idx.size, 3))
        s = np.repeat(np.asarray(sigmas, dtype=float)[idx], 2)
        s = np.where(rng.random(s.size) < outlier_prob, outlier_px, s)
        e = rng.normal(size=s.size) * s
        r = e - J @ np.linalg.lstsq(J, e, rcond=None)[0]
        res[m, idx] = r.reshape(-1, 2)
    return res


def run_estimator(sigmas, sets, rng, outlier_prob=0.0, views=None, rate=0.005):
    n = len(sigmas)
    est = PixelNoiseEstimator(n, DEFAULT_PIXEL_SIGMA, PixelNoiseConfig(rate=rate))
    cams = np.arange(n)
    for _ in range(sets):
        mask = np.ones((3, n), dtype=bool) if views is None else views(rng)
        res = residual_set(rng, sigmas, mask, outlier_prob)
        # the weights the triangulator gives: 1 / g_c (sigma_scale 1)
        w = np.where(mask, 1.0 / est.ratio[cams][None, :], 0.0)
        # residuals of a fit with those weights: (I - H_w) e; with per-camera weights the
        # equal-weight residuals differ by the reweighting, which a converged estimate of
        # equal noises does not change
        est.update(cams, res, w, mask)
    return est


@pytest.mark.parametrize('sigma', [0.3, 0.58, 1.0, 1.5, 2.5])
def test_converges_to_the_true_noise_of_a_camera_pair(sigma):
    est = run_estimator([sigma, sigma], 2000, np.random.default_rng(1))
    assert est.sigma_px == pytest.approx([sigma, sigma], rel=0.08)
    assert (est.samples == 6000).all()


def test_converges_with_four_cameras_of_one_noise_and_views_that_come_and_go():
    def views(rng):
        while True:
            mask = rng.random((3, 4)) < 0.7
            if (mask.sum(axis=1) >= 2).all():
                return mask
    est = run_estimator([1.2] * 4, 3000, np.random.default_rng(2), views=views)
    assert est.sigma_px == pytest.approx([1.2] * 4, rel=0.08)


def test_outliers_move_the_median_estimate_little():
    rng = np.random.default_rng(3)
    est = run_estimator([1.0, 1.0, 1.0], 2000, rng, outlier_prob=0.05)
    # a mean of the squared residuals would be ~ 46x too large (5 % of views at 30 px)
    assert est.sigma_px == pytest.approx([1.0] * 3, rel=0.2)


def test_floor_ceiling_and_rate_bound():
    est = PixelNoiseEstimator(2, DEFAULT_PIXEL_SIGMA, PixelNoiseConfig(rate=0.01))
    mask = np.ones((3, 2), dtype=bool)
    for _ in range(1000):
        est.update(np.arange(2), np.zeros((3, 2, 2)), np.ones((3, 2)), mask)
    assert est.sigma_px == pytest.approx([QUANTISATION_SIGMA_PX] * 2)
    before = est.log_ratio.copy()
    est.update(np.arange(2), np.full((3, 2, 2), 1e6), np.ones((3, 2)), mask)
    assert est.log_ratio - before == pytest.approx([0.03, 0.03])  # 3 markers x rate
    for _ in range(2000):
        est.update(np.arange(2), np.full((3, 2, 2), 1e6), np.ones((3, 2)), mask)
    assert est.sigma_px == pytest.approx([8.0, 8.0])


def test_rate_zero_keeps_the_assumed_noise():
    est = run_estimator([2.0, 2.0], 50, np.random.default_rng(4), rate=0.0)
    assert est.sigma_px == pytest.approx([DEFAULT_PIXEL_SIGMA] * 2)
    with pytest.raises(ValueError):
        PixelNoiseConfig(rate=-1.0)
    with pytest.raises(ValueError):
        PixelNoiseConfig(floor_px=2.0, ceiling_px=1.0)


def test_triangulator_covariances_follow_the_observed_noise():
    site = ring_site(4)
    true_sigma = math.hypot(1.5, QUANTISATION_SIGMA_PX)  # 1.5 px Gaussian + rounding
    fixed = Triangulator(site, TriangulatorConfig(noise_adaptation_rate=0.0))
    adapt = Triangulator(site)
    rng = np.random.default_rng(5)
    nees = {'fixed': [], 'adapt': []}
    ratio = []
    for k in range(500):
        markers = site.markers.world_points(2.0 + rng.uniform(-0.1, 0.1),
                                            rng.uniform(-0.1, 0.1), 0.3, rng.uniform(-3, 3))
        obs = tuple(CameraObservation(cid, observe(site, cid, markers, rng, 1.5, True),
                                      0.01 * k, 0.01 * k, False, 0.0)
                    for cid in site.camera_ids)
        results = {}
        for name, tri in (('fixed', fixed), ('adapt', adapt)):
            tri.reset_track()  # independent sets
            res = tri.solve(FrameSet(0.01 * k, obs))
            assert res is not None, tri.last_reason
            results[name] = res
            if k >= 300:
                err = res.markers - markers
                nees[name] += [err[m] @ np.linalg.solve(res.marker_covariances[m], err[m])
                               for m in range(3)]
        if k >= 300:
            ratio.append(np.trace(results['adapt'].marker_covariances[0])
                         / np.trace(results['fixed'].marker_covariances[0]))
    # the fixed 0.577 px covariances are (1.53 / 0.577)^2 = 7x too small; adapted: NEES ~ 3
    assert np.mean(nees['fixed']) > 15.0
    assert np.mean(nees['adapt']) == pytest.approx(3.0, rel=0.2)
    assert np.median(ratio) == pytest.approx((true_sigma / DEFAULT_PIXEL_SIGMA) ** 2, rel=0.15)
    est = adapt.noise_estimates()
    assert sorted(est) == sorted(site.camera_ids)
    assert list(est.values()) == pytest.approx([true_sigma] * 4, rel=0.1)


def test_a_camera_without_samples_starts_from_the_estimated_ones():
    est = run_estimator([2.0, 2.0, 2.0], 1500, np.random.default_rng(6))
    wide = PixelNoiseEstimator(4, DEFAULT_PIXEL_SIGMA)
    wide.update(np.arange(3), np.zeros((3, 3, 2)), np.ones((3, 3)), np.ones((3, 3), bool))
    wide.log_ratio[:3] = est.log_ratio
    wide.ratio[:3] = est.ratio
    assert wide.ratios(np.array([3]))[0] == pytest.approx(np.median(est.ratio))
    assert wide.sigma_px[3] == pytest.approx(2.0, rel=0.08)
