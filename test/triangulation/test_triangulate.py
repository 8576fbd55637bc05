import math

import numpy as np
from pipeline import rmse, run
import pytest
from synth import observe, ring_site, truth_markers, truth_pose

from lsvls_core.markers import MarkerLayout
from lsvls_core.rig import Site
from triangulation.sync import CameraObservation, FrameSet
from triangulation.triangulate import Triangulator, TriangulatorConfig

CHI2_3_9973 = 14.156  # chi-square, 3 dof, P = 0.9973 (the 3-sigma probability)


def frame_set(stamp, blobs_by_cam):
    return FrameSet(stamp, tuple(CameraObservation(cid, np.asarray(b, dtype=float), stamp, stamp,
                                                   False, 0.0)
                                 for cid, b in blobs_by_cam.items()))


def observe_all(site, ids, markers, rng, sigma=0.5, quantise=True):
    return {cid: observe(site, cid, markers, rng, sigma, quantise) for cid in ids}


def test_labels_and_pose_exact_on_noise_free_data_all_round_the_route(site):
    tri = Triangulator(site)
    rng = np.random.default_rng(0)
    solved = 0
    for t in np.linspace(0.0, site.route.lap_period, 60, endpoint=False):
        markers = truth_markers(site, t)
        ids = [c.camera_id for c in site.cameras if c.sees(markers, 5.0).all()]
        assert len(ids) >= 2
        res = tri.solve(frame_set(t, observe_all(site, ids, markers, rng, 0.0, False)))
        assert res is not None, tri.last_reason
        assert np.allclose(res.markers, markers, atol=1e-6)  # p1, p2, p3 in order
        pose = truth_pose(site, t)
        assert np.allclose(res.pose[:3], pose[:3], atol=1e-6)
        assert math.cos(res.pose[3] - pose[3]) == pytest.approx(1.0)
        assert (res.camera_counts == len(ids)).all()
        solved += 1
    assert solved == 60


@pytest.mark.parametrize('count', [2, 3, 4, 8])
def test_any_number_of_cameras(count):
    ring = ring_site(8)
    site = Site(ring.cameras[:count] if count < 8 else ring.cameras, ring.markers, ring.route)
    tri = Triangulator(site)
    rng = np.random.default_rng(count)
    d2 = []
    for k in range(100):
        markers = site.markers.world_points(2.0 + rng.uniform(-0.1, 0.1),
                                            rng.uniform(-0.1, 0.1), 0.3, rng.uniform(-3, 3))
        res = tri.solve(frame_set(0.01 * k, observe_all(site, site.camera_ids, markers, rng)))
        assert res is not None, tri.last_reason
        assert (res.camera_counts == count).all()
        err = res.markers - markers
        d2 += [err[m] @ np.linalg.solve(res.marker_covariances[m], err[m]) for m in range(3)]
    assert np.mean(d2) == pytest.approx(3.0, rel=0.25)


def test_marker_seen_by_one_camera_only_gives_no_pose(site):
    tri = Triangulator(site)
    markers = truth_markers(site, 1.0)
    rng = np.random.default_rng(1)
    obs = observe_all(site, [1, 2], markers, rng, 0.0, False)
    p3_in_2 = site.camera(2).project(markers[2:3])[0]
    keep = np.hypot(*(obs[2][:, :2] - p3_in_2).T) > 1.0
    obs[2] = obs[2][keep]
    assert tri.solve(frame_set(1.0, obs)) is None
    assert tri.last_reason == 'fewer_than_3_markers'
    assert tri.counters['rejected_fewer_than_3_markers'] == 1
    assert tri.solve(frame_set(1.01, observe_all(site, [1, 2], markers, rng))) is not None


def test_random_ghosts_do_not_corrupt_the_markers(site):
    tri = Triangulator(site)
    rng = np.random.default_rng(2)
    good = 0
    for k in range(200):
        t = 1.7 + 0.003 * k
        markers = truth_markers(site, t)
        ids = [c.camera_id for c in site.cameras if c.sees(markers).all()]
        obs = observe_all(site, ids, markers, rng)
        for cid in ids:  # one reflection per camera
            obs[cid] = np.vstack([obs[cid], [rng.uniform(0, 1023), rng.uniform(0, 767), 2.0]])
        res = tri.solve(frame_set(t, obs))
        if res is not None and np.abs(res.markers - markers).max() < 0.02:
            good += 1
    assert good >= 196


def test_ghost_on_the_epipolar_line_is_not_taken(site):
    tri = Triangulator(site)
    markers = truth_markers(site, 1.0)
    rng = np.random.default_rng(3)
    obs = observe_all(site, [1, 2], markers, rng, 0.0, False)
    # a reflection on camera 1's ray through p1, 0.25 m further away: on camera 2's
    # epipolar line of p1, so epipolar matching alone cannot reject it
    c1 = site.camera(1)
    ray = markers[0] - c1.position
    ghost = site.camera(2).project((markers[0] + 0.25 * ray / np.linalg.norm(ray))[None])[0]
    obs[2] = np.vstack([obs[2], [ghost[0], ghost[1], 2.0]])
    res = tri.solve(frame_set(1.0, obs))
    assert res is not None
    assert np.allclose(res.markers, markers, atol=1e-6)
    assert res.views[0][2] != obs[2].shape[0] - 1


def test_geometry_mismatch_is_rejected_and_the_next_good_set_is_used(site):
    tri = Triangulator(site)
    rng = np.random.default_rng(4)
    state = site.route.state_at(1.0)
    wrong = MarkerLayout(rear_separation=0.6, front_offset=0.3).world_points(*state[:4])
    assert tri.solve(frame_set(1.0, observe_all(site, [1, 2], wrong, rng))) is None
    assert tri.last_reason == 'geometry_mismatch'
    res = tri.solve(frame_set(1.01, observe_all(site, [1, 2], truth_markers(site, 1.01), rng)))
    assert res is not None and tri.last_reason == ''
    assert tri.counters['rejected_geometry_mismatch'] == 1 and tri.counters['solved'] == 1


def test_bad_observations_are_dropped_and_counted(site):
    tri = Triangulator(site)
    rng = np.random.default_rng(5)
    markers = truth_markers(site, 1.8)
    obs = observe_all(site, [1, 2, 3, 4], markers, rng)
    obs[1] = np.vstack([obs[1], [np.nan, 5.0, 1.0]])
    obs[2] = np.vstack([obs[2], [2000.0, 5.0, 1.0]])
    obs[3] = np.tile(obs[3][:1], (5, 1))  # more than 4 blobs: camera 3 ignored
    items = [(cid, b, None) for cid, b in obs.items()] + [(42, obs[4], None),
                                                         (4, obs[4], None)]
    res = tri.solve_observations(1.8, items)
    assert res is not None
    assert tri.counters['invalid_blobs'] == 2
    assert tri.counters['too_many_blobs'] == 1
    assert tri.counters['unknown_camera'] == 1
    assert tri.counters['duplicate_camera'] == 1
    assert (res.camera_counts == 3).all()
    assert np.abs(res.markers - markers).max() < 0.02
    assert tri.solve_observations(1.81, [(1, obs[1], None)]) is None
    assert tri.last_reason == 'fewer_than_2_cameras'


def test_an_outlying_view_is_not_used(site):
    tri = Triangulator(site, TriangulatorConfig(reprojection_gate_px=1.0))
    markers = truth_markers(site, 1.8)
    rng = np.random.default_rng(6)
    obs = observe_all(site, [1, 2, 3, 4], markers, rng, 0.0, False)
    p1_in_4 = site.camera(4).project(markers[:1])[0]
    k = int(np.argmin(np.hypot(*(obs[4][:, :2] - p1_in_4).T)))
    obs[4][k, :2] += [3.0, 0.0]
    res = tri.solve(frame_set(1.8, obs))
    assert res is not None
    assert 4 not in res.views[0] and res.camera_counts[0] == 3
    assert np.allclose(res.markers, markers, atol=1e-6)


def test_two_view_outlier_fails_the_reprojection_gate(site):
    tri = Triangulator(site, TriangulatorConfig(reprojection_gate_px=1.0))
    markers = truth_markers(site, 1.0)
    obs = observe_all(site, [1, 2], markers, np.random.default_rng(7), 0.0, False)
    # move p3 in camera 2 off its epipolar line by 3 px: consistent only to 1.5 px
    cam1, cam2 = site.camera(1), site.camera(2)
    F = tri._F[site.camera_ids.index(1), site.camera_ids.index(2)]
    line = F @ np.append(cam1.project(markers[2:3])[0], 1.0)
    normal = line[:2] / np.linalg.norm(line[:2])
    p3_in_2 = cam2.project(markers[2:3])[0]
    k = int(np.argmin(np.hypot(*(obs[2][:, :2] - p3_in_2).T)))
    obs[2][k, :2] += 3.0 * normal
    assert tri.solve(frame_set(1.0, obs)) is None
    assert tri.last_reason == 'reprojection_gate'


#: the uncompensated baseline: nearest frames, and no estimate of the cameras' stamp offsets
NO_OFFSETS = {'time_offset_prior_s': 0.0}


@pytest.fixture(scope='module')
def default_runs(site):
    """Cameras 1-4, 2.5 s round the first camera switch, default noise, free-running clocks."""
    kw = dict(start=0.5, stop=3.0, camera_ids=[1, 2, 3, 4], seed=11)
    return run(site, **kw), run(site, compensate=False, tri_kwargs=NO_OFFSETS, **kw)


def test_marker_error_lies_in_its_3_sigma_ellipsoid(default_runs):
    on, _ = default_runs
    assert on.solved >= 0.98 * on.sets and on.sets >= 200
    inside = np.mean(on.marker_d2 <= CHI2_3_9973)
    assert inside >= 0.99
    # and the covariance is not inflated: mean Mahalanobis^2 is the dof
    assert on.marker_d2.mean() == pytest.approx(3.0, rel=0.2)
    assert on.pose_d2.mean() == pytest.approx(4.0, rel=0.2)


def test_skew_compensation_reduces_the_moving_marker_error(site):
    # the assumed pixel noise, not the online estimate: the covariances are then the pure
    # pixel-noise floor of each run (the estimate would take the uncompensated skew into
    # the noise)
    kw = dict(start=0.5, stop=3.0, camera_ids=[1, 2, 3, 4], seed=11)
    fixed = {'noise_adaptation_rate': 0.0}
    on = run(site, tri_kwargs=fixed, **kw)
    off = run(site, compensate=False, tri_kwargs={**NO_OFFSETS, **fixed}, **kw)
    v = site.route.speed
    skew_before = np.sqrt(np.mean(off.timing_err ** 2))
    skew_after = np.sqrt(np.mean(on.timing_err ** 2))
    assert skew_before > 2e-3 and skew_after < 0.4e-3
    # noise floors: RMS error predicted by the covariances of each run (the compensated
    # run's is lower: interpolating between two frames averages their pixel noise)
    noise_on = math.sqrt(np.mean(on.marker_cov_trace))
    noise_off = math.sqrt(np.mean(off.marker_cov_trace))
    assert noise_on < noise_off
    # a timing error dt displaces a marker by at least v dt along its track
    expected = math.hypot(noise_off, v * skew_before) / math.hypot(noise_on, v * skew_after)
    factor = rmse(off.marker_err) / rmse(on.marker_err)
    assert factor >= expected > 1.3


def test_skew_compensation_without_pixel_noise(site):
    kw = dict(start=0.5, stop=2.5, camera_ids=[1, 2, 3, 4], seed=12, pixel_sigma=0.0,
              quantise=False)
    on, off = run(site, **kw), run(site, compensate=False, tri_kwargs=NO_OFFSETS, **kw)
    assert rmse(off.marker_err) > 2e-3
    assert rmse(off.marker_err) / rmse(on.marker_err) > 10.0


def test_constant_stamp_offsets_are_estimated_and_compensated(site):
    # each camera's stamps late by its own constant (its latency); only differences count
    offsets = {1: 0.003, 2: -0.002, 3: 0.001, 4: -0.0025}
    kw = dict(start=0.5, stop=3.0, camera_ids=[1, 2, 3, 4], seed=14, stamp_offsets=offsets)
    on, off = run(site, **kw), run(site, tri_kwargs=NO_OFFSETS, **kw)
    est = on.tri.offset_estimates()
    assert sorted(est) == [1, 2, 3, 4] and off.tri.offset_estimates() == {}
    pairs = [(a, b) for a in offsets for b in offsets if a < b]
    true_diff = np.array([offsets[a] - offsets[b] for a, b in pairs])
    est_diff = np.array([est[a] - est[b] for a, b in pairs])
    assert np.sqrt(np.mean((est_diff - true_diff) ** 2)) < 0.25 * np.sqrt(np.mean(true_diff ** 2))
    # without pixel noise the skew is the error: compensating it removes most of the part
    # the offsets add (error 0.19 mm without offsets, 0.58 mm uncompensated, 0.35 mm)
    clean = dict(kw, pixel_sigma=0.0, quantise=False)
    half = on.solved // 2
    on, off = run(site, **clean), run(site, tri_kwargs=NO_OFFSETS, **clean)
    assert rmse(on.marker_err[half:]) < 0.7 * rmse(off.marker_err[half:])


def test_tracked_correspondences_equal_the_full_search(site):
    # (without the stamp-offset estimate, which only the tracked path applies)
    kw = dict(start=0.5, stop=2.5, camera_ids=[1, 2, 3, 4], seed=13)
    tracked = run(site, tri_kwargs=NO_OFFSETS, **kw)
    searched = run(site, tri_kwargs={'track_gate_px': 0.0, **NO_OFFSETS}, **kw)
    assert tracked.tri.counters['tracked'] >= 0.95 * tracked.solved
    assert searched.tri.counters['tracked'] == 0
    assert tracked.solved == searched.solved
    # Gauss-Newton from the prediction or from the DLT: the same minimum to < 5 um
    assert np.allclose(tracked.marker_err, searched.marker_err, atol=5e-6)
