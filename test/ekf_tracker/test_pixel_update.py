"""The pixel measurement model (ekf_tracker.pixel_update) and WinderEkf.update_pixels."""

import copy
import dataclasses
from functools import lru_cache
import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from site_helpers import default_site

from ekf_tracker import model
from ekf_tracker import pixel_update as pu
from ekf_tracker.filter import EkfConfig, WinderEkf
from lsvls_core.distortion import distort_normalized

DISTORTION = (-0.08, 0.02, 0.001, -0.002, 0.003)
#: s: on the default route cameras 5 and 6 see all three markers in this window
T_SEEN = (3.6, 5.8)
SIGMA_PX = pu.DEFAULT_PIXEL_SIGMA_PX


#: the default rig; called from helpers and parametrisations, hence not the fixture
site = default_site


def body():
    return site().markers.body_points


def pixel_config():
    return pu.PixelConfig(plane_height_m=site().route.height)


def true_state(t):
    return model.circle_state(site().route, t)


def true_pixels(camera, t):
    return camera.project(pu.marker_world_points(true_state(t)[:4], body()))


def frames(t_start, t_end, seed=0, cameras=(5, 6), noise=SIGMA_PX):
    """Noisy (t, camera, blobs) of ``cameras`` at 100 Hz, camera phases 3 ms apart."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(int(round((t_end - t_start) / 0.01))):
        for i, cid in enumerate(cameras):
            t = t_start + 0.01 * k + 0.003 * i
            cam = site().camera(cid)
            uv = true_pixels(cam, t) + rng.normal(0.0, noise, (3, 2))
            out.append((t, cam, uv))
    return out


@lru_cache(maxsize=1)
def _converged():
    ekf = WinderEkf(EkfConfig.white_snap(), pixel=pixel_config())
    for f in frames(T_SEEN[0], T_SEEN[0] + 1.0, seed=11):
        ekf.update_pixels(*f)
    assert ekf.initialised and ekf.counters['applied'] > 150
    return ekf


def converged():
    """A filter that has tracked cameras 5 and 6 for 1 s (a copy: tests may change it)."""
    return copy.deepcopy(_converged())


# ------------------------------------------------------------------ projection Jacobian
@pytest.mark.parametrize('distortion', [None, DISTORTION], ids=['pinhole', 'plumb_bob'])
@pytest.mark.parametrize('t', [3.7, 4.6, 5.5])
@pytest.mark.parametrize('cid', [5, 6])
def test_jacobian_matches_central_differences_of_project(distortion, t, cid):
    cam = site().camera(cid)
    if distortion is not None:
        cam = dataclasses.replace(cam, distortion=distortion)
    pose = true_state(t)[:4] + np.array([0.01, -0.02, 0.005, 0.03])

    def project(p):
        return cam.project(pu.marker_world_points(p, body()))
    uv, jac = pu.marker_pixels_and_jacobian(cam, pose, body())
    assert np.array_equal(uv, project(pose))
    numeric = np.empty_like(jac)
    for j in range(4):
        step = np.zeros(4)
        step[j] = 1e-6
        numeric[:, :, j] = (project(pose + step) - project(pose - step)) / 2e-6
    # |J| is ~400 px/m; central differences are good to ~1e-6 of it here
    assert np.abs(jac - numeric).max() < 1e-4 * np.abs(jac).max()
    if distortion is not None:   # the distortion matters at this size
        plain = pu.marker_pixels_and_jacobian(site().camera(cid), pose, body())[1]
        assert np.abs(jac - plain).max() > 1e-3 * np.abs(jac).max()


def test_distortion_jacobian_matches_central_differences():
    xy = np.array([[0.3, -0.2], [-0.41, 0.05], [0.0, 0.0], [0.12, 0.33]])
    jac = pu.distortion_jacobian(xy, DISTORTION)
    for j in range(2):
        step = np.zeros(2)
        step[j] = 1e-7
        numeric = (distort_normalized(xy + step, DISTORTION)
                   - distort_normalized(xy - step, DISTORTION)) / 2e-7
        assert np.allclose(jac[:, :, j], numeric, atol=1e-7)


# ------------------------------------------------------------------ correspondence, gating
def _prediction():
    ekf = converged()
    t = ekf.time + 0.01
    x, p = ekf.predict_at(t)
    return t, x, p


def test_correspondence_with_a_ghost_and_a_missing_blob():
    t, x, p = _prediction()
    cam = site().camera(5)
    truth = true_pixels(cam, t)
    ghost = truth[1] + np.array([60.0, -40.0])
    blobs = np.array([ghost, truth[2], truth[0]])          # marker 1 not seen
    upd = pu.prepare_update(cam, x[:4], x[4:8], p[:4, :4], blobs, body(), pixel_config())
    pairs = sorted(zip(upd.markers.tolist(), upd.blobs.tolist()))
    assert pairs == [(0, 2), (2, 1)]
    assert upd.candidates == 3 and upd.unassigned_blobs == 1 and upd.accepted == 2
    assert upd.h4.shape == (4, 4) and upd.y.shape == (4,) and upd.r.shape == (4, 4)
    assert np.all(upd.d2 <= pixel_config().blob_gate)


def test_a_ghost_nearer_than_the_true_blob_does_not_steal_the_marker():
    """Two blobs compete for marker 0; the Hungarian assignment gives each marker its own."""
    t, x, p = _prediction()
    cam = site().camera(6)
    truth = true_pixels(cam, t)
    # the three true blobs, then a ghost halfway between markers 0 and 1
    blobs = np.vstack([truth, 0.5 * (truth[0] + truth[1])])
    upd = pu.prepare_update(cam, x[:4], x[4:8], p[:4, :4], blobs, body(), pixel_config())
    assert sorted(zip(upd.markers.tolist(), upd.blobs.tolist())) == [(0, 0), (1, 1), (2, 2)]


def test_per_blob_gate():
    t, x, p = _prediction()
    cam = site().camera(5)
    truth = true_pixels(cam, t)
    cfg = pixel_config()
    uv, jac = pu.marker_pixels_and_jacobian(cam, x[:4], body())
    s0 = jac[0] @ p[:4, :4] @ jac[0].T + np.eye(2) * SIGMA_PX ** 2
    # displace marker 0's blob along u to d^2 just inside / outside the gate
    for factor, accepted in ((0.9, 3), (1.1, 2)):
        du = math.sqrt(factor * cfg.blob_gate / np.linalg.inv(s0)[0, 0])
        blobs = uv.copy()
        blobs[0, 0] += du
        blobs[1:] = truth[1:]
        upd = pu.prepare_update(cam, x[:4], x[4:8], p[:4, :4], blobs, body(), cfg)
        assert upd.accepted == accepted
        assert (0 in upd.markers.tolist()) == (factor < 1.0)


def test_frames_that_say_nothing_are_empty_and_change_nothing():
    ekf = converged()
    before = (ekf.state, ekf.covariance, ekf.time)
    assert ekf.update_pixels(ekf.time + 0.01, site().camera(5), np.zeros((0, 3))) == 'empty'
    # camera 13 looks at the other side of the route
    far = ekf.update_pixels(ekf.time + 0.01, site().camera(13), np.array([[500.0, 300.0]]))
    assert far == 'empty'
    assert np.array_equal(ekf.state, before[0]) and ekf.time == before[2]
    assert np.array_equal(ekf.covariance, before[1])
    assert ekf.update_pixels(math.nan, site().camera(5), np.ones((3, 2))) == 'invalid'
    assert ekf.update_pixels(ekf.time, site().camera(5), np.full((3, 2), np.inf)) == 'invalid'


def test_blobs_far_from_the_prediction_are_gated_and_restart_the_filter():
    ekf = converged()
    ekf.config = ekf.config.with_(max_consecutive_gated=8)
    cam = site().camera(5)
    t0 = ekf.time
    outcomes = []
    for k in range(1, 9):
        t = t0 + 0.01 * k
        outcomes.append(ekf.update_pixels(t, cam, true_pixels(cam, t) + [80.0, 0.0]))
    n = ekf.config.max_consecutive_gated
    assert outcomes[:n - 1] == ['gated'] * (n - 1)
    # the gated frames are one-camera fixes: the filter restarts from their fit at once
    assert outcomes[n - 1] == 'reset_jump' and ekf.initialised


# ------------------------------------------------------------------ the update itself
def test_noise_free_pixels_of_the_prediction_leave_the_mean_and_shrink_p():
    ekf = converged()
    t = ekf.time + 0.01
    x, p = ekf.predict_at(t)
    cam = site().camera(6)
    uv = cam.project(pu.marker_world_points(x[:4], body()))
    assert ekf.update_pixels(t, cam, uv) == 'applied'
    assert np.allclose(ekf.state, x, rtol=0, atol=1e-12)
    assert np.trace(ekf.covariance[:4, :4]) < np.trace(p[:4, :4])
    assert ekf.last_nis == pytest.approx(0.0, abs=1e-18)


@settings(max_examples=25, deadline=None)
@given(dt=st.floats(0.002, 0.03), cid=st.sampled_from([5, 6]),
       order=st.permutations([0, 1, 2]), with_ghost=st.booleans())
def test_property_true_pixels_barely_move_a_converged_filter_and_order_does_not_matter(
        dt, cid, order, with_ghost):
    base = converged()
    t = base.time + dt
    cam = site().camera(cid)
    truth = true_pixels(cam, t)
    blobs = truth if not with_ghost else np.vstack([truth, [[40.0, 700.0]]])
    prior, _ = base.predict_at(t)
    a, b = copy.deepcopy(base), copy.deepcopy(base)
    assert a.update_pixels(t, cam, blobs) == 'applied'
    perm = list(order) + ([3] if with_ghost else [])
    assert b.update_pixels(t, cam, blobs[perm[::-1] if with_ghost else perm]) == 'applied'
    # the same blobs in another slot order: the same update
    assert np.allclose(a.state, b.state, rtol=0, atol=1e-12)
    assert np.allclose(a.covariance, b.covariance, rtol=1e-12, atol=1e-18)
    # exact pixels of the truth move the estimate towards the truth, never far
    step = a.state[:4] - prior[:4]
    err_before = prior[:4] - true_state(t)[:4]
    assert np.linalg.norm(step[:2]) < 1e-3                       # < 1 mm
    assert abs(step[3]) < 1e-3                                   # < 1 mrad
    assert np.linalg.norm(a.state[:2] - true_state(t)[:2]) <= \
        np.linalg.norm(err_before[:2]) + 2e-4


def test_engines_agree_on_pixel_updates():
    data = frames(T_SEEN[0], T_SEEN[0] + 0.5, seed=3)
    fast = WinderEkf(EkfConfig.white_snap(), pixel=pixel_config())
    ref = WinderEkf(EkfConfig.white_snap(), engine='filterpy', pixel=pixel_config())
    assert [fast.update_pixels(*f) for f in data] == [ref.update_pixels(*f) for f in data]
    assert np.allclose(fast.state, ref.state, rtol=1e-9, atol=1e-12)
    assert np.allclose(fast.covariance, ref.covariance, rtol=1e-7, atol=1e-15)


def test_late_frames_are_replayed_to_the_in_order_result():
    data = frames(T_SEEN[0], T_SEEN[0] + 1.2, seed=5)
    in_order = WinderEkf(EkfConfig.white_snap(), pixel=pixel_config())
    for f in data:
        in_order.update_pixels(*f)
    # every fifth frame arrives 25 ms late (after the frames of the next 2.5 periods)
    arrival = [f[0] + (0.025 if i % 5 == 0 else 0.0) for i, f in enumerate(data)]
    late = WinderEkf(EkfConfig.white_snap(), pixel=pixel_config())
    outcomes = [late.update_pixels(*data[i]) for i in np.argsort(arrival, kind='stable')]
    assert outcomes.count('replayed') > 20
    assert late.time == in_order.time
    assert np.allclose(late.state, in_order.state, rtol=0, atol=1e-9)
    assert np.allclose(late.covariance, in_order.covariance, rtol=1e-7, atol=1e-15)


def test_frames_older_than_the_history_are_late():
    ekf = converged()
    cam = site().camera(5)
    t = ekf.time - ekf.config.history_s - 0.05
    assert ekf.update_pixels(t, cam, true_pixels(cam, t)) == 'late'


def test_timing_sigma_inflates_the_pixel_noise_along_the_motion():
    t, x, p = _prediction()
    cam = site().camera(5)
    blobs = true_pixels(cam, t)
    sharp = pu.prepare_update(cam, x[:4], x[4:8], p[:4, :4], blobs, body(), pixel_config())
    blurred = pu.prepare_update(cam, x[:4], x[4:8], p[:4, :4], blobs, body(), pixel_config(),
                                timing_sigma_s=0.002)
    vel = sharp.pixel_velocity[0]
    assert np.linalg.norm(vel) > 50.0                            # px/s: the winder moves
    extra = blurred.r[:2, :2] - sharp.r[:2, :2]
    assert np.allclose(extra, 0.002 ** 2 * np.outer(vel, vel))


# ------------------------------------------------------------------ one-camera first fix
@pytest.mark.parametrize('t', [3.7, 4.4, 5.6])
@pytest.mark.parametrize('cid', [5, 6])
def test_planar_pose_from_one_camera_against_the_truth(t, cid):
    cam = site().camera(cid)
    truth = true_state(t)[:4]
    pose, cov, chi2 = pu.planar_pose(cam, true_pixels(cam, t), body(), pixel_config())
    assert np.allclose(pose[:3], truth[:3], atol=1e-6)
    assert model.wrap_pi(pose[3] - truth[3]) == pytest.approx(0.0, abs=1e-6)
    assert chi2 < 1e-6
    # noisy blobs, a ghost, shuffled: within 4 sigma of the claimed covariance
    rng = np.random.default_rng(int(100 * t) + cid)
    blobs = np.vstack([true_pixels(cam, t) + rng.normal(0, SIGMA_PX, (3, 2)), [[900, 50]]])
    blobs = blobs[rng.permutation(4)]
    pose, cov, _ = pu.planar_pose(cam, blobs, body(), pixel_config())
    err = pose - truth
    err[3] = model.wrap_pi(err[3])
    assert np.all(np.abs(err) < 4.0 * np.sqrt(np.diag(cov)))
    assert math.sqrt(cov[0, 0]) < 0.005 and math.sqrt(cov[3, 3]) < 0.01


def test_planar_pose_needs_three_blobs_of_the_layout():
    cam = site().camera(5)
    uv = true_pixels(cam, 4.0)
    assert pu.planar_pose(cam, uv[:2], body(), pixel_config()) is None
    squeezed = uv.copy()
    squeezed[2] = 0.5 * (uv[0] + uv[2])        # not the layout's triangle
    assert pu.planar_pose(cam, squeezed, body(), pixel_config()) is None


def test_pixel_frames_alone_initialise_the_filter():
    ekf = WinderEkf(EkfConfig.white_snap(), pixel=pixel_config())
    outcomes = [ekf.update_pixels(*f) for f in frames(T_SEEN[0], T_SEEN[0] + 0.3, seed=8,
                                                      cameras=(6,))]
    assert 'initialised' in outcomes and outcomes[0] == 'init_pending'
    truth = true_state(ekf.time)
    assert np.linalg.norm(ekf.state[:2] - truth[:2]) < 0.003
    assert np.linalg.norm(ekf.state[4:6] - truth[4:6]) < 0.1
    # a frame without three blobs is no fix: it waits
    fresh = WinderEkf(EkfConfig.white_snap(), pixel=pixel_config())
    cam = site().camera(6)
    assert fresh.update_pixels(4.0, cam, true_pixels(cam, 4.0)[:2]) == 'init_pending'
    assert fresh.counters['init_pending'] == 1 and not fresh.initialised


def test_markers_initialise_and_pixels_continue():
    route = site().route
    ekf = WinderEkf(EkfConfig.white_snap(init_fixes=5), pixel=pixel_config())
    cov = np.broadcast_to(np.eye(3) * 0.002 ** 2, (3, 3, 3))
    for k in range(5):
        t = 3.6 + 0.01 * k
        x = true_state(t)
        ekf.update_markers(t, site().markers.world_points(*x[:4]), cov)
    assert ekf.initialised
    outcomes = [ekf.update_pixels(*f) for f in frames(3.65, 4.0, seed=2)]
    assert outcomes.count('applied') == len(outcomes)
    assert np.linalg.norm(ekf.state[:2] - true_state(ekf.time)[:2]) < 0.002
    assert route.height == pytest.approx(pixel_config().plane_height_m)


def test_pixel_config_validation():
    with pytest.raises(ValueError):
        pu.PixelConfig(pixel_sigma_px=0.0)
    with pytest.raises(ValueError):
        pu.PixelConfig(blob_gate_probability=1.0)
    assert pu.PixelConfig(blob_gate_probability=0.999).blob_gate == pytest.approx(13.8155, 1e-4)
