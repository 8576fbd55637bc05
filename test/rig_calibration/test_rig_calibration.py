"""rig_calibration: camera model, simulator, wand labelling, round trips, bad input, CLI."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from site_helpers import default_site
import yaml

from lsvls_core.camera import PinholeCamera, rotation_look_at
from lsvls_core.distortion import distort_normalized, undistort_normalized
from lsvls_core.rig import load_site
from rig_calibration.calibrate import main
from rig_calibration.calibration import calibrate_rig, CalibrationConfig, CalibrationInputError
from rig_calibration.report import compare_rigs
from rig_calibration.rig_io import write_rig
from rig_calibration.simulate import (
    ImagingConfig,
    perturb_site,
    render,
    RigPerturbation,
    simulate_session,
    Wand,
    WaveConfig,
)
from rig_calibration.wand import label_wand
from rig_calibration.world_frame import apply_transform, world_frame_from_winder

ROOT = Path(__file__).resolve().parents[2]
SITE = default_site()
# four cameras round the winder's start pose, and a wave through their views
SMALL = replace(SITE, cameras=tuple(SITE.camera(i) for i in (15, 16, 1, 2)))
SMALL_WAVE = WaveConfig(duration_s=30.0, rate_hz=50.0, laps=0.25, azimuth_start_deg=-45.0,
                        height_max_m=0.9, radial_amplitude_m=0.3)


@pytest.fixture(scope='module')
def small_run():
    session = simulate_session(SMALL, 3, wave=SMALL_WAVE)
    result = calibrate_rig(SMALL, session.wave, session.wand, winder_lap=session.winder_lap,
                           winder_rest=session.winder_rest)
    return session, result


def _camera(distortion=(0.0,) * 5) -> PinholeCamera:
    pos = np.array([1.0, 0.5, 3.5])
    return PinholeCamera(1, pos, rotation_look_at(pos, [1.8, 0.7, 0.3], [0, 1, 0]), 1300.0,
                         1400.0, 500.0, 390.0, distortion=distortion)


def test_zero_distortion_is_the_plain_pinhole():
    cam = _camera()
    pts = np.random.default_rng(0).uniform([1.0, 0.0, 0.3], [2.5, 1.4, 1.5], (50, 3))
    optical = cam.to_optical(pts)
    expected = np.column_stack([1300.0 * optical[:, 0] / optical[:, 2] + 500.0,
                                1400.0 * optical[:, 1] / optical[:, 2] + 390.0])
    assert np.array_equal(cam.project(pts), expected)
    assert not cam.has_distortion


def test_distortion_round_trips_and_back_projects():
    coeffs = (0.05, -0.02, 0.001, -0.002, 0.003)
    xy = np.random.default_rng(1).uniform(-0.45, 0.45, (100, 2))
    assert np.allclose(undistort_normalized(distort_normalized(xy, coeffs), coeffs), xy,
                       atol=1e-10)
    cam = _camera(coeffs)
    pts = np.random.default_rng(2).uniform([1.0, 0.0, 0.3], [2.5, 1.4, 1.5], (50, 3))
    pix = cam.project(pts)
    assert np.max(np.abs(pix - _camera().project(pts))) > 1.0  # distortion does something
    origin, dirs = cam.back_project(pix)
    rays = pts - origin
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    assert np.max(np.linalg.norm(rays - dirs, axis=1)) < 1e-9
    with pytest.raises(ValueError, match='distortion'):
        _camera((0.1, 0.2))


def test_calibrated_rig_file_round_trips(tmp_path):
    truth = perturb_site(SITE, np.random.default_rng(4))
    path = write_rig(truth, tmp_path / 'rig.yaml')
    cams = yaml.safe_load(path.read_text())['lsvls_rig']['cameras']
    assert all(set(c) == {'id', 'position', 'orientation_xyzw', 'fx', 'fy', 'cx', 'cy',
                          'distortion', 'width', 'height'} for c in cams)
    back = load_site(path)
    errors = compare_rigs(back, truth)
    assert errors.position_rms_m < 1e-6 and errors.axis_rms_deg < 1e-6
    assert all(np.allclose(a.distortion, b.distortion, atol=1e-8)
               for a, b in zip(back.cameras, truth.cameras))
    with pytest.raises(FileExistsError, match='--force'):
        write_rig(truth, path)


def test_perturbation_and_rendering_follow_their_settings():
    rng = np.random.default_rng(5)
    truth = perturb_site(SITE, rng, RigPerturbation())
    moves = np.array([c.position - s.position for c, s in zip(truth.cameras, SITE.cameras)])
    assert 0.015 < np.std(moves) < 0.05
    assert all(abs(c.distortion[0]) <= 0.05 for c in truth.cameras)
    pts = np.random.default_rng(6).uniform([-3, -3, 0.3], [3, 3, 1.8], (2000, 3, 3))
    frames = render(truth.cameras, pts, ImagingConfig(ghost_probability=0.0), rng)
    for frame in frames:
        for cid, blobs in frame.items():
            cam = truth.camera(cid)
            assert len(blobs) <= 4
            assert np.all((blobs[:, 0] > -5) & (blobs[:, 0] < cam.width + 5))
            assert np.all((blobs[:, 1] > -5) & (blobs[:, 1] < cam.height + 5))
    ghosts = render(truth.cameras, np.full((4000, 1, 3), [0.0, 0.0, 10.0]),
                    ImagingConfig(ghost_probability=0.05), rng)
    count = sum(len(f) for f in ghosts) / (4000 * len(truth.cameras))
    assert 0.04 < count < 0.06


def test_wand_is_labelled_in_order_among_ghosts():
    wand = Wand()
    a, b = np.array([100.0, 200.0]), np.array([400.0, 600.0])
    ends = np.array([a, a + 0.3 * (b - a), b])
    blobs = np.vstack([ends[[2, 0, 1]], [[900.0, 50.0]]])
    assert np.allclose(label_wand(blobs, wand), ends)
    assert np.allclose(label_wand(blobs[[0, 2, 1]], wand), ends)
    assert label_wand(np.array([[0.0, 0.0], [500.0, 0.0], [250.0, 0.0]]), wand) is None
    assert label_wand(np.array([[0.0, 0.0], [500.0, 0.0]]), wand) is None


def test_world_frame_recovers_a_rigid_offset():
    session = simulate_session(SITE, 7, wave=replace(SMALL_WAVE, duration_s=1.0))
    rot = Rotation.from_euler('zx', [0.03, 0.02]).as_matrix()
    shift = np.array([0.05, -0.03, 0.02])
    moved = {c.camera_id: apply_transform(c, rot, shift) for c in session.truth.cameras}
    wf = world_frame_from_winder(SITE, moved, session.winder_lap, session.winder_rest)
    back = replace(session.truth, cameras=tuple(
        apply_transform(c, wf.rotation, wf.translation) for c in moved.values()))
    errors = compare_rigs(back, session.truth)
    assert errors.position_rms_m < 0.002
    assert errors.axis_rms_deg < 0.02


def test_round_trip_small_rig(small_run):
    session, result = small_run
    start = compare_rigs(SMALL, session.truth)
    after = compare_rigs(result.site, session.truth)
    report = result.report
    # measured (seed 3): 30.2 -> 16.8 mm, 4.11 -> 0.34 deg, 5.2 -> 0.57 %; RMS 0.78 px
    assert after.position_rms_m < 0.7 * start.position_rms_m
    assert after.axis_rms_deg < 0.2 * start.axis_rms_deg
    assert after.focal_rms_percent < 1.0
    assert report.reprojection_rms_px <= 1.1 * ImagingConfig().pixel_noise_px
    assert [c.camera_id for c in report.cameras] == [15, 16, 1, 2]
    assert all(c.samples > 300 for c in report.cameras)
    assert report.world_frame
    assert 'camera 1 poorly constrained' in report.format()


def test_missing_camera_is_named_and_can_be_dropped():
    session = simulate_session(SMALL, 3, wave=SMALL_WAVE, hidden_cameras=(2,))
    with pytest.raises(CalibrationInputError, match='camera 2 reported no blob'):
        calibrate_rig(SMALL, session.wave, session.wand)
    result = calibrate_rig(SMALL, session.wave, session.wand,
                           config=CalibrationConfig(drop_unusable=True))
    rep = {c.camera_id: c for c in result.report.cameras}
    assert not rep[2].calibrated and 'left at its site values' in rep[2].problems[0]
    assert np.array_equal(result.site.camera(2).position, SMALL.camera(2).position)
    assert rep[1].calibrated


def test_camera_that_sees_too_little_is_named():
    wave = replace(SMALL_WAVE, duration_s=12.0, laps=0.12)
    session = simulate_session(SMALL, 3, wave=wave)
    with pytest.raises(CalibrationInputError, match=r'camera (1|2) saw the wand together .* '
                                                    r'only \d+ frames'):
        calibrate_rig(SMALL, session.wave, session.wand)


def test_planar_wave_is_refused():
    session = simulate_session(SMALL, 3, wave=replace(SMALL_WAVE, planar=True,
                                                      height_min_m=0.4))
    with pytest.raises(CalibrationInputError, match='planar motion'):
        calibrate_rig(SMALL, session.wave, session.wand)


def test_cli_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / 'calibrated.yaml'
    out.write_text('keep me')
    assert main(['--simulate', '--out', str(out), '--site',
                 str(ROOT / 'params' / 'rig.yaml')]) == 3
    assert out.read_text() == 'keep me'
    assert '--force' in capsys.readouterr().err
