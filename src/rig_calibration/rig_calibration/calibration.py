"""Wand-wave calibration of the rig: from blob frames to a calibrated Site and a report.

Steps: recognise the wand in each camera's blobs (``rig_calibration.wand``);
check every camera has enough, well spread, non-planar samples (else
CalibrationInputError naming the camera); triangulate the wand frames with the
rig file's cameras; bundle-adjust poses, intrinsics, distortion and wand
frames (``rig_calibration.bundle``) with the reference camera's pose held;
re-associate all blobs to the adjusted wand by reprojection (recovering
partly visible wands, dropping ghosts and outliers) and adjust again; then
move the rig into the site's world frame from the winder's markers
(``rig_calibration.world_frame``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
import time

import numpy as np

from lsvls_core.camera import PinholeCamera
from lsvls_core.distortion import PLUMB_BOB_NAMES
from lsvls_core.rig import Site
from rig_calibration.bundle import adjust, BundleResult, WandObservations
from rig_calibration.model import (
    CAMERA_PARAM_NAMES,
    camera_to_params,
    params_to_camera,
    triangulate,
)
from rig_calibration.report import (
    CalibrationReport,
    CameraReport,
    rotation_angle_deg,
)
from rig_calibration.simulate import BlobFrame, Wand
from rig_calibration.wand import label_wand, WandDetection
from rig_calibration.world_frame import apply_transform, world_frame_from_winder

DEFAULT_WAND = Wand()


class CalibrationInputError(ValueError):
    """The recorded data cannot calibrate the rig; the message names cameras and causes."""


@dataclass(frozen=True)
class CalibrationConfig:
    """Settings of ``calibrate_rig``.

    free_distortion : plumb_bob terms adjusted (the others keep their site values)
    min_samples : fewest wand frames a camera must share with another camera
    min_out_of_plane_m : least spread of a camera's wand points off their best plane, m
        (below it focal length and distance are inseparable: planar motion)
    min_coverage : least fraction of 8 x 6 image cells a camera's samples must touch
        (below it the camera is reported poorly constrained, not refused)
    drop_unusable : keep cameras that fail the checks at their site values (and say
        so in the report) instead of raising CalibrationInputError
    max_frames : wand frames used at most (evenly thinned), bounds the CPU time
    first_loss_scale_px, final_loss_scale_px : soft_l1 scales of the two adjustments, px
    gate_px : re-association gate, and the final outlier threshold is
        ``max(gate_px, outlier_sigmas * sigma)``, px
    poor_position_sigma_m, poor_axis_sigma_deg, poor_focal_sigma_percent : a calibrated
        camera whose 1-sigma exceeds one of these is reported poorly constrained
    """

    free_distortion: tuple[str, ...] = ('k1', 'k2')
    min_samples: int = 40
    min_out_of_plane_m: float = 0.1
    min_coverage: float = 0.25
    drop_unusable: bool = False
    max_frames: int = 1500
    first_loss_scale_px: float = 5.0
    final_loss_scale_px: float = 2.0
    gate_px: float = 4.0
    outlier_sigmas: float = 4.0
    poor_position_sigma_m: float = 0.001
    poor_axis_sigma_deg: float = 0.02
    poor_focal_sigma_percent: float = 0.1
    detection: WandDetection = WandDetection()


@dataclass
class CalibrationResult:
    """The calibrated site (world frame set when winder data was given) and its report."""

    site: Site
    report: CalibrationReport
    bundle: BundleResult


def _labelled_wand(wave: list[BlobFrame], wand: Wand, detection: WandDetection
                   ) -> list[dict[int, np.ndarray]]:
    out = []
    for frame in wave:
        found = {}
        for cid, blobs in frame.items():
            tri = label_wand(np.asarray(blobs, dtype=float).reshape(-1, 2), wand, detection)
            if tri is not None:
                found[cid] = tri
        out.append(found)
    return out


def _coverage(cam: PinholeCamera, pixels: np.ndarray) -> float:
    if not len(pixels):
        return 0.0
    i = np.clip((pixels[:, 0] / cam.width * 8).astype(int), 0, 7)
    j = np.clip((pixels[:, 1] / cam.height * 6).astype(int), 0, 5)
    return len(set(zip(i.tolist(), j.tolist()))) / 48.0


def _out_of_plane(points: np.ndarray) -> float:
    if len(points) < 4:
        return 0.0
    sv = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
    return float(sv[-1] / math.sqrt(len(points)))


def _init_frames(site_cams: dict[int, PinholeCamera], labelled: list[dict[int, np.ndarray]],
                 wand: Wand) -> tuple[list[int], np.ndarray, np.ndarray]:
    """Triangulate the frames seen by >= 2 cameras: (frame ids, centres, directions)."""
    ids, centres, dirs = [], [], []
    for f, found in enumerate(labelled):
        cids = [c for c in found if c in site_cams]
        if len(cids) < 2:
            continue
        cams = [site_cams[c] for c in cids]
        pts = np.array([triangulate(cams, np.stack([found[c][k] for c in cids]))
                        for k in range(3)])
        axis = pts[-1] - pts[0]
        length = np.linalg.norm(axis)
        if not (abs(length - wand.length_m) < 0.25 * wand.length_m):
            continue
        ids.append(f)
        centres.append(pts.mean(axis=0))
        dirs.append(axis / length)
    return ids, np.asarray(centres).reshape(-1, 3), np.asarray(dirs).reshape(-1, 3)


def _check_cameras(site: Site, wave: list[BlobFrame], labelled: list[dict[int, np.ndarray]],
                   frame_ids: list[int], centres: np.ndarray, directions: np.ndarray,
                   wand: Wand, config: CalibrationConfig) -> dict[int, CameraReport]:
    reports = {cid: CameraReport(camera_id=cid) for cid in site.camera_ids}
    offsets = wand.centred_offsets_m
    any_blob = {cid: False for cid in site.camera_ids}
    any_wand = {cid: False for cid in site.camera_ids}
    for frame, found in zip(wave, labelled):
        for cid in frame:
            any_blob[cid] = True
        for cid in found:
            any_wand[cid] = True
    points: dict[int, list[np.ndarray]] = {cid: [] for cid in site.camera_ids}
    pixels: dict[int, list[np.ndarray]] = {cid: [] for cid in site.camera_ids}
    for i, f in enumerate(frame_ids):
        pts = centres[i] + offsets[:, None] * directions[i]
        for cid, tri in labelled[f].items():
            if cid in points:
                points[cid].append(pts)
                pixels[cid].append(tri)
                reports[cid].frames += 1
    for cid, rep in reports.items():
        cam = site.camera(cid)
        pts = np.concatenate(points[cid]) if points[cid] else np.zeros((0, 3))
        rep.image_coverage = _coverage(cam, np.concatenate(pixels[cid]) if pixels[cid]
                                       else np.zeros((0, 2)))
        rep.out_of_plane_m = _out_of_plane(pts)
        if not any_blob[cid]:
            rep.problems.append('reported no blob at all (switched off, not recorded, or '
                                'nothing in its view)')
        elif not any_wand[cid]:
            rep.problems.append('never saw the whole wand (no three blobs on a line at the '
                                "wand's spacing)")
        elif rep.frames < config.min_samples:
            rep.problems.append(f'saw the wand together with another camera in only '
                                f'{rep.frames} frames (need {config.min_samples}); wave '
                                f'longer in its view')
        elif rep.out_of_plane_m < config.min_out_of_plane_m:
            rep.problems.append(
                f'its wand points lie within {1e3 * rep.out_of_plane_m:.0f} mm (1 sigma) of a '
                f'plane (need {1e3 * config.min_out_of_plane_m:.0f} mm): planar motion leaves '
                f'its focal length and distance inseparable; wave up and down too')
        if rep.problems:
            rep.calibrated = False
    return reports


def _observations(labelled: list[dict[int, np.ndarray]], frame_ids: list[int],
                  cam_index: dict[int, int]) -> WandObservations:
    cam, frm, mk, pix = [], [], [], []
    for i, f in enumerate(frame_ids):
        for cid, tri in labelled[f].items():
            if cid in cam_index:
                for k in range(len(tri)):
                    cam.append(cam_index[cid])
                    frm.append(i)
                    mk.append(k)
                    pix.append(tri[k])
    return WandObservations(np.asarray(cam, dtype=int), np.asarray(frm, dtype=int),
                            np.asarray(mk, dtype=int), np.asarray(pix, dtype=float).reshape(-1, 2))


def _reassociate(wave: list[BlobFrame], frame_ids: list[int], bundle: BundleResult,
                 cameras: list[PinholeCamera], cam_index: dict[int, int], wand: Wand,
                 gate_px: float) -> WandObservations:
    """Every blob within ``gate_px`` of exactly one predicted wand marker (nearest wins)."""
    offsets = wand.centred_offsets_m
    cam, frm, mk, pix = [], [], [], []
    for i, f in enumerate(frame_ids):
        pts = bundle.centres[i] + offsets[:, None] * bundle.directions[i]
        for cid, blobs in wave[f].items():
            c = cam_index.get(cid)
            if c is None:
                continue
            pred = cameras[c].project(pts)
            blobs = np.asarray(blobs, dtype=float).reshape(-1, 2)
            dist = np.linalg.norm(pred[:, None, :] - blobs[None, :, :], axis=2)
            for k in range(len(pts)):
                j = int(np.argmin(dist[k]))
                if dist[k, j] <= gate_px and int(np.argmin(dist[:, j])) == k:
                    cam.append(c)
                    frm.append(i)
                    mk.append(k)
                    pix.append(blobs[j])
    return WandObservations(np.asarray(cam, dtype=int), np.asarray(frm, dtype=int),
                            np.asarray(mk, dtype=int), np.asarray(pix, dtype=float).reshape(-1, 2))


def _free_mask(n: int, reference: int, config: CalibrationConfig) -> np.ndarray:
    unknown = set(config.free_distortion) - set(PLUMB_BOB_NAMES)
    if unknown:
        raise ValueError(f'free_distortion: unknown terms {sorted(unknown)}')
    names = CAMERA_PARAM_NAMES
    free = np.zeros((n, len(names)), dtype=bool)
    for j, name in enumerate(names):
        free[:, j] = name in ('rx', 'ry', 'rz', 'tx', 'ty', 'tz', 'fx', 'fy', 'cx', 'cy') or \
            name in config.free_distortion
    free[reference, :6] = False
    return free


def _camera_sigmas(params: np.ndarray, cov: np.ndarray, template: PinholeCamera
                   ) -> tuple[float, float, float]:
    """1-sigma of the position (m), optical axis (deg) and fx (percent)."""
    base = params_to_camera(params, template)
    jac = np.zeros((6, 6))
    for j in range(6):
        step = np.zeros_like(params)
        step[j] = 1e-6
        moved = params_to_camera(params + step, template)
        jac[:3, j] = (moved.position - base.position) / 1e-6
        jac[3:, j] = (moved.rotation[:, 2] - base.rotation[:, 2]) / 1e-6
    pose_cov = jac @ cov[:6, :6] @ jac.T
    pos_sigma = math.sqrt(max(np.trace(pose_cov[:3, :3]), 0.0))
    axis_sigma = math.degrees(math.sqrt(max(np.trace(pose_cov[3:, 3:]), 0.0)))
    focal_sigma = 100.0 * math.sqrt(max(cov[6, 6], 0.0)) / params[6]
    return pos_sigma, axis_sigma, focal_sigma


def calibrate_rig(site: Site, wave: list[BlobFrame], wand: Wand = DEFAULT_WAND, *,
                  winder_lap: list[BlobFrame] | None = None,
                  winder_rest: list[BlobFrame] | None = None,
                  config: CalibrationConfig = CalibrationConfig()) -> CalibrationResult:
    """Calibrate ``site``'s cameras from a wand wave, then set the world frame.

    ``wave``: blob frames (``camera_id -> (K, 2)`` px) of the wand wave; ``winder_lap``
    and ``winder_rest``: blob frames of the winder driving a lap and at rest at its
    start pose (both or neither; without them the rig stays in the frame of the
    reference camera's site pose). Raises CalibrationInputError naming the cameras
    whose data cannot calibrate them (unless ``config.drop_unusable``).
    """
    cpu0 = time.process_time()
    if not any(wave):
        raise CalibrationInputError('the wand wave has no blobs from any camera')
    if len(wave) > config.max_frames * 3:
        keep = np.linspace(0, len(wave) - 1, config.max_frames * 3).astype(int)
        wave = [wave[i] for i in keep]
    labelled = _labelled_wand(wave, wand, config.detection)
    site_cams = {c.camera_id: c for c in site.cameras}
    frame_ids, centres, dirs = _init_frames(site_cams, labelled, wand)
    reports = _check_cameras(site, wave, labelled, frame_ids, centres, dirs, wand, config)
    bad = [r for r in reports.values() if not r.calibrated]
    usable = [cid for cid in site.camera_ids if reports[cid].calibrated]
    if bad and not config.drop_unusable:
        raise CalibrationInputError('cannot calibrate: ' + '; '.join(
            f'camera {r.camera_id} {r.problems[0]}' for r in bad))
    if len(usable) < 2:
        raise CalibrationInputError(f'only {len(usable)} camera(s) have usable wand data; '
                                    f'need at least 2')
    if len(frame_ids) > config.max_frames:
        keep = np.linspace(0, len(frame_ids) - 1, config.max_frames).astype(int)
        frame_ids = [frame_ids[i] for i in keep]
        centres, dirs = centres[keep], dirs[keep]
    cam_index = {cid: i for i, cid in enumerate(usable)}
    templates = [site_cams[cid] for cid in usable]
    params0 = np.array([camera_to_params(c) for c in templates])
    free = _free_mask(len(usable), 0, config)
    offsets = wand.centred_offsets_m
    obs = _observations(labelled, frame_ids, cam_index)
    first = adjust(params0, free, centres, dirs, obs, offsets,
                   loss_scale_px=config.first_loss_scale_px)
    cams1 = [params_to_camera(p, t) for p, t in zip(first.cameras, templates)]
    obs2 = _reassociate(wave, frame_ids, first, cams1, cam_index, wand, config.gate_px)
    second = adjust(first.cameras, free, first.centres, first.directions, obs2, offsets,
                    loss_scale_px=config.final_loss_scale_px)
    norm = np.linalg.norm(second.residuals, axis=1)
    inlier = norm <= max(config.gate_px, config.outlier_sigmas * second.sigma_px)
    obs3 = obs2.subset(inlier)
    final = adjust(second.cameras, free, second.centres, second.directions, obs3, offsets,
                   loss_scale_px=config.final_loss_scale_px, covariance=True)
    calibrated = {cid: params_to_camera(p, t)
                  for cid, p, t in zip(usable, final.cameras, templates)}
    world_line = ''
    if (winder_lap is None) != (winder_rest is None):
        raise CalibrationInputError('give both the winder lap and the winder at rest, or '
                                    'neither')
    if winder_lap is not None:
        wf = world_frame_from_winder(site, calibrated, winder_lap, winder_rest)
        calibrated = {cid: apply_transform(c, wf.rotation, wf.translation)
                      for cid, c in calibrated.items()}
        world_line = (f'plane from {wf.plane_points} marker points (RMS '
                      f'{1e3 * wf.plane_rms_m:.2f} mm off it), tilt {wf.tilt_deg:.3f} deg; '
                      f'rest pose from {wf.rest_frames} frames (fit RMS '
                      f'{1e3 * wf.rest_fit_rms_m:.2f} mm), yaw {wf.yaw_deg:.3f} deg, shift '
                      f'{1e3 * np.linalg.norm(wf.translation):.1f} mm')
    n_all = len(obs2)
    for cid in usable:
        c = cam_index[cid]
        rep, cam, old = reports[cid], calibrated[cid], site_cams[cid]
        mine = obs3.camera == c
        res = final.residuals[mine]
        rep.samples = int(mine.sum())
        rep.rejected = int(np.sum((obs2.camera == c) & ~inlier))
        rep.reprojection_rms_px = float(np.sqrt(np.mean(res ** 2))) if len(res) else math.nan
        rep.position_change_m = float(np.linalg.norm(cam.position - old.position))
        rep.rotation_change_deg = rotation_angle_deg(cam.rotation, old.rotation)
        rep.focal_change_percent = 100.0 * (cam.fx / old.fx - 1.0)
        rep.principal_point_change_px = float(np.hypot(cam.cx - old.cx, cam.cy - old.cy))
        rep.distortion = cam.distortion
        rep.position_sigma_m, rep.axis_sigma_deg, rep.focal_sigma_percent = _camera_sigmas(
            final.cameras[c], final.camera_covariance[c], templates[c])
        if rep.image_coverage < config.min_coverage:
            rep.problems.append(f'its samples cover only {100 * rep.image_coverage:.0f} % of '
                                f'the image (distortion and principal point weakly set)')
        if rep.position_sigma_m > config.poor_position_sigma_m:
            rep.problems.append(f'position 1-sigma {1e3 * rep.position_sigma_m:.2f} mm')
        if rep.axis_sigma_deg > config.poor_axis_sigma_deg:
            rep.problems.append(f'optical-axis 1-sigma {rep.axis_sigma_deg:.3f} deg')
        if rep.focal_sigma_percent > config.poor_focal_sigma_percent:
            rep.problems.append(f'focal 1-sigma {rep.focal_sigma_percent:.3f} %')
    out_cams = tuple(calibrated.get(c.camera_id, c) for c in site.cameras)
    for r in bad:
        r.problems.insert(0, 'left at its site values')
    report = CalibrationReport(
        cameras=[reports[cid] for cid in site.camera_ids], reference_camera=usable[0],
        reprojection_rms_px=float(np.sqrt(np.mean(final.residuals ** 2))),
        wand_frames=len(frame_ids), observations=len(obs3), rejected=int(n_all - len(obs3)),
        world_frame=world_line, cpu_time_s=time.process_time() - cpu0)
    return CalibrationResult(site=replace(site, cameras=out_cams,
                                          source=f'{site.source} (calibrated)'),
                             report=report, bundle=final)
