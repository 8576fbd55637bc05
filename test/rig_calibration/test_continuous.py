"""Continuous calibration from the winder's markers (``rig_calibration.continuous``): round
trips on synthetic frames (a true rig off the rig file, the winder at home and then a lap),
the gauge, bad input, bounded memory.
"""

from dataclasses import replace
import math

import numpy as np
import pytest

from lsvls_core.paths import default_rig_file
from lsvls_core.rig import load_site
from rig_calibration.continuous import (
    ContinuousCalibrationConfig,
    ContinuousCalibrator,
)
from rig_calibration.report import plane_error_mm
from rig_calibration.simulate import perturb_site, RigPerturbation
from wiimote_driver.sim_backend import ScriptedTruth

SITE = load_site(default_rig_file())
#: The mount scenario's errors: positions sigma 1 cm per axis, axes sigma 0.4 deg.
MOUNT_1CM = RigPerturbation(position_sigma_m=0.01, axis_sigma_deg=0.4, focal_sigma=0.0,
                            principal_point_sigma_px=0.0, k1_max=0.0)
REST_S, RAMP_S = 1.0, 1.0


def frames_of(truth_site, *, seed: int, duration_s: float, noise_px: float = 0.5,
              ghost_prob: float = 0.03, rest_s: float = REST_S):
    """(camera id, capture time s, blobs (K, 2) px) of every camera at 100 Hz (random phase)
    that sees all three markers: the winder rests ``rest_s`` at home, speeds up over 1 s and
    drives the route; Gaussian pixel noise, shuffled blobs, sometimes a ghost.
    """
    rng = np.random.default_rng(seed)
    truth = ScriptedTruth(SITE.route, SITE.markers, epoch_s=rest_s, hold_start=True,
                          ramp_s=RAMP_S)
    phase = {c.camera_id: rng.uniform(0.0, 0.01) for c in truth_site.cameras}
    out = []
    for step in range(int(duration_s * 100)):
        for cam in truth_site.cameras:
            t = step * 0.01 + phase[cam.camera_id]
            pts = truth(t)
            if not cam.sees(pts, 5.0).all():
                continue
            blobs = cam.project(pts) + rng.normal(0.0, noise_px, (3, 2))
            if rng.random() < ghost_prob:
                blobs = np.vstack([blobs, rng.uniform([0, 0], [cam.width, cam.height])])
            out.append((cam.camera_id, t, blobs[rng.permutation(len(blobs))]))
    out.sort(key=lambda f: f[1])
    return out


def calibrate(frames, config=None) -> ContinuousCalibrator:
    cal = ContinuousCalibrator(SITE, config)
    for cid, t, blobs in frames:
        cal.add(cid, t, blobs)
    return cal


@pytest.fixture(scope='module')
def mounted():
    truth_site = perturb_site(SITE, np.random.default_rng(7), MOUNT_1CM)
    cal = calibrate(frames_of(truth_site, seed=1, duration_s=REST_S + RAMP_S + 16.5))
    return truth_site, cal, cal.solve()


def test_a_lap_from_home_corrects_cameras_mounted_a_centimetre_off(mounted):
    truth_site, cal, solution = mounted
    before = plane_error_mm(SITE.cameras, truth_site)
    after = plane_error_mm(solution.cameras, truth_site)
    assert before > 20.0                                 # the mount errors matter
    assert after < 2.0, (before, after)                 # issue 14: tracking <= 2 mm
    assert solution.anchor_epochs > 50 and solution.pair_epochs > 500
    assert np.nanmax(solution.rms_px) < 0.7             # noise 0.5 px: the model fits
    assert cal.counters['solves'] == 1 and cal.counters['unlabelled'] < 0.05 * len(
        solution.frames)
    # intrinsics are held; only poses change
    for new, old in zip(solution.cameras, SITE.cameras):
        assert (new.fx, new.fy, new.cx, new.cy, new.distortion) == (
            old.fx, old.fy, old.cx, old.cy, old.distortion)


def test_the_home_pose_sets_the_world_frame(mounted):
    """Without the winder at home only the cameras' relative poses are in the images; the
    rig's placement is then the priors' (the rig file's mean), centimetres off here."""
    truth_site, _, with_home = mounted
    no_home = calibrate(frames_of(truth_site, seed=1, duration_s=RAMP_S + 16.5, rest_s=0.0))
    solution = no_home.solve()
    assert solution.anchor_epochs == 0
    assert plane_error_mm(solution.cameras, truth_site) > 2.0 * plane_error_mm(
        with_home.cameras, truth_site)


def test_a_right_rig_stays_right():
    cal = calibrate(frames_of(SITE, seed=2, duration_s=REST_S + RAMP_S + 16.5))
    solution = cal.solve()
    assert plane_error_mm(solution.cameras, SITE) < 0.8
    moved = max(float(np.linalg.norm(a.position - b.position))
                for a, b in zip(solution.cameras, SITE.cameras))
    assert moved < 0.02


def test_bad_input_is_counted_not_raised():
    cal = ContinuousCalibrator(SITE)
    assert cal.solve() is None                          # nothing stored
    assert not cal.add(99, 0.0, np.zeros((3, 2)))
    assert not cal.add(1, math.nan, np.zeros((3, 2)))
    assert not cal.add(1, 0.0, np.zeros((3,)))
    assert not cal.add(1, 0.0, np.full((3, 2), np.nan))
    assert not cal.add(1, 0.0, np.zeros((2, 2)))
    assert not cal.add(1, 0.0, np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]))  # a line
    assert not cal.add(1, 0.0, np.zeros((3, 2)), state=np.full(6, np.inf))
    c = cal.counters
    assert (c['unknown_camera'], c['bad_input'], c['no_winder'], c['unlabelled']) == (1, 3, 2, 1)
    assert c['frames'] == 7 and cal.solve() is None


def test_memory_is_bounded():
    config = ContinuousCalibrationConfig(max_pair_epochs=20, max_single_epochs=10,
                                         max_anchor_epochs=5)
    cal = calibrate(frames_of(SITE, seed=3, duration_s=REST_S + RAMP_S + 6.0), config)
    epochs, anchors = cal._epochs()
    pairs = sum(len(e) == 2 for e in epochs)
    assert anchors <= 5 * len(SITE.cameras) and pairs <= 20 * len(cal._pairs)
    assert len(epochs) - pairs - anchors <= 10 * len(SITE.cameras)
    assert cal.counters['pair_epochs'] > pairs          # older ones were dropped


def test_a_moving_winder_near_home_is_no_anchor():
    """The home pose anchors only frames in which the winder stands still."""
    cal = calibrate(frames_of(SITE, seed=4, duration_s=2.0, rest_s=0.0))
    assert cal.counters['anchor_epochs'] == 0


def test_config_is_checked():
    with pytest.raises(ValueError, match='gate_px'):
        ContinuousCalibrationConfig(gate_px=0.0)
    with pytest.raises(ValueError, match='max_pair_epochs'):
        ContinuousCalibrationConfig(max_pair_epochs=0)


def test_cores_take_new_cameras():
    from camera_scheduler.core import CameraScheduler
    from ekf_tracker.filter import WinderEkf
    from ekf_tracker.params import config_from_params, pixel_configs
    from ekf_tracker.pixel_front import PixelFront
    from lsvls_bringup.core_configs import ekf_parameters, scheduler_config
    from lsvls_core.paths import params_dir
    from triangulation.triangulate import Triangulator

    moved = tuple(replace(c, position=c.position + [0.01, 0.0, 0.0]) for c in SITE.cameras)
    tri = Triangulator(SITE)
    tri.set_cameras(moved)
    assert np.allclose(tri._P[0], moved[0].projection_matrix)
    with pytest.raises(ValueError):
        tri.set_cameras(moved[::-1])
    values = ekf_parameters('tuned', params_dir(), ())
    values['measurement_mode'] = 'pixels'
    pix, front_cfg = pixel_configs(values, SITE)
    front = PixelFront(SITE, WinderEkf(config_from_params(values, SITE.markers), pixel=pix),
                       front_cfg)
    front.set_cameras(moved)
    with pytest.raises(ValueError):
        front.set_cameras(moved[:3])
    sched = CameraScheduler(SITE, scheduler_config(params_dir(), ()))
    sched.set_cameras(moved)
    assert sched.site.cameras == moved
