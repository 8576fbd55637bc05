"""Triangulating the three winder markers of a frame set into the pose (ROS-free).

``Triangulator(site, config).solve(frame_set)`` runs correspondence,
labelling (``triangulation.correspondence``), N-view refinement with a
reprojection gate, the marker covariances (J^T Sigma_px^-1 J)^-1 and the pose
(x, y, z, theta) of paper eqs. 4-5 with its covariance through
``lsvls_core.markers.pose_covariance``.

Conventions
-----------
* World frame ``map``, metres, radians; pixels of the 1024 x 768 Wiimote image.
* A marker must be seen by at least two cameras. When fewer than three markers
  can be triangulated, or the markers do not match the layout, ``solve``
  returns None, ``last_reason`` says why and ``counters`` counts it: nothing is
  published for that set (the EKF predicts through it).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
import math
from typing import Iterable

import numpy as np

from lsvls_core.markers import pose_covariance, pose_from_markers
from lsvls_core.params import default_of as _d
from lsvls_core.rig import Site
from triangulation.correspondence import camera_slots, find_clusters, label_markers
from triangulation.geometry import (
    dlt_basis,
    dlt_from_basis,
    fundamental_matrix,
    project_batch,
    refine_points,
)
from triangulation.params import TRIANGULATOR_SPECS
from triangulation.pixel_noise import PixelNoiseConfig, PixelNoiseEstimator
from triangulation.sync import FrameSet
from triangulation.time_offsets import TimeOffsetEstimator


@dataclass(frozen=True)
class TriangulationResult:
    """Markers and pose of one frame set.

    Attributes
    ----------
    stamp : float, s, the set epoch
    markers : (3, 3) float64, rows p1, p2, p3, world metres
    marker_covariances : (3, 3, 3) float64, m^2, one 3x3 per marker
    pose : (4,) float64, (x, y, z) of P in metres and yaw theta in rad, (-pi, pi]
    pose_covariance : (4, 4) float64 over (x, y, z, theta)
    camera_counts : (3,) int, cameras used per marker
    residuals : dict camera_id -> RMS reprojection error (px) over its markers
    rejected_views : int, views removed by the reprojection gate
    geometry_error : float, m, largest mismatch of a marker distance to the layout
    signature : (3, V) int, blob index of each marker in each camera used, -1 = not seen
    camera_ids : (V,) ids of the columns of ``signature``
    views : (property) tuple of 3 dicts camera_id -> blob index in that camera's observation
    """

    stamp: float
    markers: np.ndarray
    marker_covariances: np.ndarray
    pose: np.ndarray
    pose_covariance: np.ndarray
    camera_counts: np.ndarray
    residuals: dict[int, float]
    rejected_views: int
    geometry_error: float
    signature: np.ndarray = field(default_factory=lambda: np.zeros((3, 0), dtype=int))
    camera_ids: tuple[int, ...] = ()

    @property
    def views(self) -> tuple[dict[int, int], ...]:
        """For each marker, {camera_id: blob index} of the views used (built on demand)."""
        return tuple({cid: k for cid, k in zip(self.camera_ids, row) if k >= 0}
                     for row in self.signature.tolist())


@dataclass(frozen=True)
class TriangulatorConfig:
    """Settings of ``Triangulator``; the defaults are the triangulator node's
    (``triangulation.params.TRIANGULATOR_SPECS``).

    pixel_sigma_px : one-sigma pixel noise of a blob centre, isotropic
    epipolar_gate_px : largest symmetric epipolar distance of a candidate pair
    reprojection_gate_px : largest reprojection error of a view in a marker
    geometry_tolerance_m : largest mismatch of a marker distance to the layout
    z_min_m, z_max_m : world z range where markers can be
    max_blobs : blobs per camera beyond this make the camera's observation invalid
    refine_iterations : Gauss-Newton iterations
    track_gate_px : correspondences of a set are first taken from the markers of
        the previous set (predicted at constant velocity) when every blob lies
        within this many pixels of its prediction; 0 disables tracking, and the
        full search (``triangulation.correspondence``) is the fallback
    track_max_gap_s : longest time between two sets for tracking
    time_offset_prior_s : prior sigma of the per-camera stamp-offset estimation
        (``triangulation.time_offsets``, tracked sets only); 0 = no estimation and no
        correction (nor with track_gate_px 0)
    noise_adaptation_rate, noise_floor_px, noise_ceiling_px : the online estimate of each
        camera's pixel noise from the residuals (``triangulation.pixel_noise``), which
        weights the views and scales the covariances; the pixel gates above are for
        ``pixel_sigma_px`` and widen by the noisiest camera of a set (estimated / assumed
        sigma, at least 1); rate 0 = ``pixel_sigma_px`` for every camera and fixed gates
    max_future_s, max_age_s : ``check_stamp`` refuses sets stamped more than this far ahead
        of / behind the receiving clock
    """

    pixel_sigma_px: float = _d(TRIANGULATOR_SPECS, 'pixel_sigma_px')
    epipolar_gate_px: float = _d(TRIANGULATOR_SPECS, 'epipolar_gate_px')
    reprojection_gate_px: float = _d(TRIANGULATOR_SPECS, 'reprojection_gate_px')
    geometry_tolerance_m: float = _d(TRIANGULATOR_SPECS, 'geometry_tolerance_m')
    z_min_m: float = _d(TRIANGULATOR_SPECS, 'z_min_m')
    z_max_m: float = _d(TRIANGULATOR_SPECS, 'z_max_m')
    max_blobs: int = _d(TRIANGULATOR_SPECS, 'max_blobs')
    refine_iterations: int = _d(TRIANGULATOR_SPECS, 'refine_iterations')
    track_gate_px: float = _d(TRIANGULATOR_SPECS, 'track_gate_px')
    track_max_gap_s: float = _d(TRIANGULATOR_SPECS, 'track_max_gap_s')
    time_offset_prior_s: float = _d(TRIANGULATOR_SPECS, 'time_offset_prior_s')
    noise_adaptation_rate: float = _d(TRIANGULATOR_SPECS, 'noise_adaptation_rate')
    noise_floor_px: float = _d(TRIANGULATOR_SPECS, 'noise_floor_px')
    noise_ceiling_px: float = _d(TRIANGULATOR_SPECS, 'noise_ceiling_px')
    max_future_s: float = _d(TRIANGULATOR_SPECS, 'max_future_s')
    max_age_s: float = _d(TRIANGULATOR_SPECS, 'max_age_s')

    def __post_init__(self) -> None:
        if not self.pixel_sigma_px > 0:
            raise ValueError('triangulator: pixel_sigma_px must be positive')
        if not self.z_min_m < self.z_max_m:
            raise ValueError('triangulator: z_min_m must be below z_max_m')
        _ = self.pixel_noise   # PixelNoiseConfig checks the pixel noise settings

    @property
    def pixel_noise(self) -> PixelNoiseConfig:
        """The settings of the online pixel noise estimate."""
        return PixelNoiseConfig(rate=self.noise_adaptation_rate, floor_px=self.noise_floor_px,
                                ceiling_px=self.noise_ceiling_px)


class Triangulator:
    """Markers and pose from frame sets of any number of cameras of ``site``.

    site : the rig (cameras' P) and the marker layout
    config : the settings (``TriangulatorConfig``; None = the node's defaults)
    """

    def __init__(self, site: Site, config: TriangulatorConfig | None = None) -> None:
        config = config or TriangulatorConfig()
        self.config = config
        pixel_sigma = config.pixel_sigma_px
        epipolar_gate_px = config.epipolar_gate_px
        reprojection_gate_px = config.reprojection_gate_px
        geometry_tolerance_m = config.geometry_tolerance_m
        z_range = (config.z_min_m, config.z_max_m)
        max_blobs = config.max_blobs
        refine_iterations = config.refine_iterations
        track_gate_px = config.track_gate_px
        track_max_gap = config.track_max_gap_s
        time_offset_prior_s = config.time_offset_prior_s
        pixel_noise = config.pixel_noise
        self.site = site
        self.pixel_sigma = float(pixel_sigma)
        self.epipolar_gate_px = epipolar_gate_px
        self.reprojection_gate_px = reprojection_gate_px
        self.geometry_tolerance_m = geometry_tolerance_m
        self.z_range = (float(z_range[0]), float(z_range[1]))
        self.max_blobs = max_blobs
        self.refine_iterations = refine_iterations
        self.track_gate_px = track_gate_px
        self.track_max_gap = track_max_gap
        self._track: tuple[float, np.ndarray] | None = None
        self._last: tuple[float, np.ndarray] | None = None
        self._previous: tuple[float, np.ndarray] | None = None
        # (cameras, 3, 2) px: the last set's markers projected into each camera (nan = not
        # seen); the pixel velocities of the stamp-offset estimate come from it
        self._last_proj = np.full((len(site.cameras), 3, 2), np.nan)
        self._index = {cid: k for k, cid in enumerate(site.camera_ids)}
        self._camera_rows = np.arange(len(site.cameras))[None, :]  # (1, cameras)
        self._set_geometry(site)
        n = len(site.cameras)
        d = site.markers.pairwise_distances
        self.expected = (d[(0, 1)], d[(0, 2)], d[(1, 2)])
        # the offsets are estimated and applied on tracked sets only (their pixel velocities
        # come from the previous set): no tracking, no estimator
        self.time_offsets = (TimeOffsetEstimator(n, pixel_sigma=self.pixel_sigma,
                                                 prior_sigma_s=time_offset_prior_s)
                             if time_offset_prior_s > 0 and track_gate_px > 0 else None)
        self.pixel_noise = PixelNoiseEstimator(n, self.pixel_sigma, pixel_noise)
        self._adapt = self.pixel_noise.config.rate > 0
        self.counters: Counter[str] = Counter()
        self.last_reason = ''
        self._last_checked_stamp = -math.inf

    def _set_geometry(self, site: Site) -> None:
        """The cameras' projection and fundamental matrices and image sizes from ``site``."""
        self.site = site
        self._P = np.array([c.projection_matrix for c in site.cameras])
        self._dlt_basis = dlt_basis(self._P)
        self._size = np.array([[c.width, c.height] for c in site.cameras], dtype=float)
        self._min_size = self._size.min(axis=0).tolist()  # fast path of the range check
        n = len(site.cameras)
        F = np.zeros((n, n, 3, 3))
        for a in range(n):
            for b in range(n):
                if a != b:
                    F[a, b] = fundamental_matrix(self._P[a], self._P[b])
        self._F = F

    def set_cameras(self, cameras) -> None:
        """Use ``cameras`` (PinholeCamera, the rig's ids in its order) from the next set on:
        a continuous calibration's new poses.
        """
        from dataclasses import replace

        cameras = tuple(cameras)
        if tuple(c.camera_id for c in cameras) != self.site.camera_ids:
            raise ValueError("triangulator: new cameras must have the rig's camera ids, in "
                             'its order')
        self._set_geometry(replace(self.site, cameras=cameras))
        if self.time_offsets is not None:     # learnt against the old cameras
            self.time_offsets = TimeOffsetEstimator(
                len(cameras), pixel_sigma=self.pixel_sigma,
                prior_sigma_s=self.config.time_offset_prior_s)
        self._track = self._last = self._previous = None

    def _reject(self, reason: str) -> None:
        self.last_reason = reason
        self.counters[f'rejected_{reason}'] += 1
        return None

    def check_stamp(self, stamp: float, now: float) -> str:
        """'' when a set stamped ``stamp`` s, received at ``now`` s, may be solved; else the
        reason, counted: ``future_stamp``, ``stale_stamp`` (``max_future_s``, ``max_age_s``)
        or ``non_monotonic_stamp`` (not after the last accepted set).
        """
        if not math.isfinite(stamp):
            reason = 'bad_stamp'
        elif stamp > now + self.config.max_future_s:
            reason = 'future_stamp'
        elif stamp < now - self.config.max_age_s:
            reason = 'stale_stamp'
        elif stamp <= self._last_checked_stamp:
            reason = 'non_monotonic_stamp'
        else:
            self._last_checked_stamp = stamp
            return ''
        self.counters[reason] += 1
        return reason

    def solve(self, frame_set: FrameSet) -> TriangulationResult | None:
        """Triangulate one set; None (and ``last_reason``) when it cannot give a pose."""
        return self.solve_observations(
            frame_set.epoch,
            [(o.camera_id, o.blobs, o.sigma_scale) for o in frame_set.observations])

    def solve_observations(self, stamp: float,
                           observations: Iterable[tuple[int, np.ndarray, np.ndarray | None]]
                           ) -> TriangulationResult | None:
        """Like ``solve``, from (camera_id, (K, >=2) blobs u, v[, size], (K,) sigma_scale
        or None) triples; ``sigma_scale`` multiplies ``pixel_sigma`` per blob.
        """
        counters = self.counters
        counters['sets'] += 1
        ks: list[int] = []
        ids: list[int] = []
        arrs: list[np.ndarray] = []
        scales: list[np.ndarray] = []
        for cid, blobs, scale in observations:
            k = self._index.get(cid)
            if k is None:
                counters['unknown_camera'] += 1
                continue
            if k in ks:
                counters['duplicate_camera'] += 1
                continue
            arr = np.asarray(blobs, dtype=float)
            if arr.size == 0:
                continue
            if arr.ndim != 2 or arr.shape[1] < 2:
                counters['malformed_observations'] += 1
                continue
            if arr.shape[0] > self.max_blobs:
                counters['too_many_blobs'] += 1
                continue
            if scale is None:
                sc = np.ones(arr.shape[0])
            else:
                sc = np.asarray(scale, dtype=float).reshape(-1)
                if sc.shape[0] != arr.shape[0]:
                    counters['malformed_observations'] += 1
                    continue
            ks.append(k)
            ids.append(cid)
            arrs.append(arr[:, :2])
            scales.append(sc)
        if len(ks) < 2:
            return self._reject('fewer_than_2_cameras')
        uv = np.concatenate(arrs)
        sc = np.concatenate(scales)
        counts = [a.shape[0] for a in arrs]
        sel = np.array(ks)
        lo, hi = uv.min(axis=0).tolist(), uv.max(axis=0).tolist()
        slo, shi = float(sc.min()), float(sc.max())
        fine = (lo[0] >= 0.0 and lo[1] >= 0.0
                and hi[0] <= self._min_size[0] and hi[1] <= self._min_size[1]
                and slo > 0.0 and shi < 1e3)  # NaN fails every comparison
        if not fine:
            cam = np.repeat(np.arange(len(ks)), counts)
            size = self._size[sel][cam]
            with np.errstate(invalid='ignore'):
                ok = ((uv >= 0.0) & (uv <= size)).all(axis=1) & (sc > 0.0) & (sc < 1e3)
        if not fine and not ok.all():
            counters['invalid_blobs'] += int(ok.size - np.count_nonzero(ok))
            uv, sc, cam = uv[ok], sc[ok], cam[ok]
            counts = np.bincount(cam, minlength=len(ks)).tolist()
            keep = [c for c in range(len(ks)) if counts[c]]
            if len(keep) < 2:
                return self._reject('fewer_than_2_cameras')
            if len(keep) < len(ks):
                sel = sel[keep]
                ids = [ids[c] for c in keep]
                counts = [counts[c] for c in keep]
        P = self._P[sel]
        gate_scale = 1.0
        if self._adapt:
            # each camera's estimated noise variance over the assumed one; the pixel gates
            # are set for the assumed noise and widen with the noisiest camera of the set
            # (a gate that cuts the noise's tail would bias the estimate low)
            ratio = self.pixel_noise.ratios(sel)
            weights = 1.0 / (sc * sc * np.repeat(ratio, counts))
            gate_scale = math.sqrt(max(1.0, float(ratio.max())))
        else:
            weights = 1.0 / (sc * sc)
        reprojection_gate_px = self.reprojection_gate_px * gate_scale
        X = None
        pixel_velocity = None
        if self.track_gate_px > 0 and self._track is not None:
            tracked = self._from_track(stamp, P, uv, weights, counts, gate_scale)
            if tracked is not None:
                sig, uv_c, wts, proj, dt = tracked
                mask = sig >= 0
                if self.time_offsets is not None:
                    # (projection of the prediction - last projection) / dt; 0 for a
                    # camera that did not see the last set
                    moved = proj - self._last_proj[sel].transpose(1, 0, 2)
                    pixel_velocity = np.where(moved == moved, moved, 0.0) / dt  # nan -> 0
                    uv_c = uv_c + self.time_offsets.corrections(sel, pixel_velocity) * \
                        mask[..., None]
                # the prediction is a few mm off (noisy velocity): start from the DLT of
                # the tracked views instead, which is within a fraction of a millimetre of
                # the minimum, as in the search path
                start = dlt_from_basis(self._dlt_basis[sel], uv_c, mask)
                refined = self._refine(P, uv_c, mask, start, self.refine_iterations, wts)
                if refined is None:
                    return self._reject('degenerate_geometry')
                X, res, jtj_inv = refined
                geometry_error = self._check_layout(X)
                if geometry_error is None:
                    X = None
            counters['tracked' if X is not None else 'track_lost'] += 1
        if X is None:
            counters['searched'] += 1
            clusters = find_clusters(P, self._F[sel][:, sel], uv, tuple(counts),
                                     epipolar_gate_px=self.epipolar_gate_px * gate_scale,
                                     reprojection_gate_px=reprojection_gate_px,
                                     z_range=self.z_range, weights=weights)
            if clusters.points.shape[0] < 3:
                self._track = None
                return self._reject('fewer_than_3_markers')
            labelling = label_markers(clusters, self.expected, self.geometry_tolerance_m)
            if labelling is None:
                self._track = None
                return self._reject('geometry_mismatch')
            order = labelling.clusters
            sig, uv_c, wts = (clusters.signature[order], clusters.uv[order],
                              clusters.weights[order])
            geometry_error = labelling.geometry_error
            mask = sig >= 0
            pixel_velocity = None   # no prediction: the offsets are used when tracking
            refined = self._refine(P, uv_c, mask, clusters.points[order],
                                   self.refine_iterations, wts)
            if refined is None:
                return self._reject('degenerate_geometry')
            X, res, jtj_inv = refined
        rejected = 0
        # reprojection gate: drop the worst view while it is out of the gate
        gate2 = reprojection_gate_px * reprojection_gate_px
        # (u^2 + v^2 <= 2 max(u^2, v^2): the cheap bound decides almost every set)
        worst2 = float((res * res).max())
        if 2.0 * worst2 > gate2:
            worst2 = float((res * res).sum(axis=2).max())
        for _ in range(len(sel) if worst2 > gate2 else 0):
            err = np.where(mask, np.hypot(res[..., 0], res[..., 1]), 0.0)  # (3, N)
            worst = err.argmax(axis=1)
            bad = err[np.arange(3), worst] > reprojection_gate_px
            if not bad.any():
                break
            if (mask.sum(axis=1)[bad] <= 2).any():
                counters['views_rejected'] += rejected
                return self._reject('reprojection_gate')
            mask = mask.copy()
            wts = wts.copy()
            for m in np.nonzero(bad)[0]:
                mask[m, worst[m]] = False
                wts[m, worst[m]] = 0.0
                rejected += 1
            sig = np.where(mask, sig, -1)
            refined = self._refine(P, uv_c, mask, X, self.refine_iterations, wts)
            if refined is None:
                return self._reject('degenerate_geometry')
            X, res, jtj_inv = refined
        counters['views_rejected'] += rejected
        if pixel_velocity is not None and counters['solved'] % 2:
            # every other set: the offsets are constant, and the update costs ~18 us
            self.time_offsets.update(sel, pixel_velocity, res, wts)
        if self._adapt:
            self.pixel_noise.update(sel, res, wts, mask)
        self._track = None
        cov = jtj_inv * (self.pixel_sigma * self.pixel_sigma)
        if not (math.isfinite(float(X.sum())) and math.isfinite(float(cov.sum()))):
            return self._reject('degenerate_geometry')
        pose = pose_from_markers(X)
        pose_cov = pose_covariance(X, cov)  # the markers are independent
        used = mask.sum(axis=0)
        rms = np.sqrt((res * res).sum(axis=(0, 2)) / np.maximum(used, 1)).tolist()
        used_l = used.tolist()
        residuals = {cid: rms[c] for c, cid in enumerate(ids) if used_l[c]}
        counters['solved'] += 1
        self.last_reason = ''
        self._previous = (self._last if self._last is not None else None)
        self._last = (float(stamp), X)
        self._track = self._last
        if self.time_offsets is not None:
            self._last_proj[sel] = np.where(mask[..., None], uv_c - res,
                                            np.nan).transpose(1, 0, 2)
        return TriangulationResult(stamp=float(stamp), markers=X, marker_covariances=cov,
                                   pose=pose, pose_covariance=pose_cov,
                                   camera_counts=mask.sum(axis=1), residuals=residuals,
                                   rejected_views=rejected, geometry_error=geometry_error,
                                   signature=sig, camera_ids=tuple(ids))

    @staticmethod
    def _refine(P: np.ndarray, uv: np.ndarray, mask: np.ndarray, X0: np.ndarray,
                iterations: int, weights: np.ndarray):
        """``refine_points`` -> (X, residuals, (J^T W J)^-1), or None for a singular
        geometry (all views of a marker on one ray).
        """
        try:
            X, _, res, jtj_inv = refine_points(P, uv, mask, X0, iterations=iterations,
                                               weights=weights, with_inverse=True)
        except np.linalg.LinAlgError:
            return None
        return X, res, jtj_inv

    def offset_estimates(self) -> dict[int, float]:
        """Estimated constant stamp offset (s) of every camera that has been estimated."""
        if self.time_offsets is None:
            return {}
        est = self.time_offsets
        return {cid: float(est.offsets[k]) for cid, k in self._index.items()
                if est.updates[k] > 0}

    def noise_estimates(self) -> dict[int, float]:
        """Estimated pixel noise (px) of every camera that has been estimated."""
        est = self.pixel_noise
        sigma = est.sigma_px.tolist()
        return {cid: sigma[k] for cid, k in self._index.items() if est.samples[k] > 0}

    def reset_track(self) -> None:
        """Forget the markers of the previous set (the next set is searched from scratch)."""
        self._track = self._last = self._previous = None
        self._last_proj[:] = np.nan

    def _from_track(self, stamp: float, P: np.ndarray, uv: np.ndarray, weights: np.ndarray,
                    counts: list[int], gate_scale: float = 1.0):
        """Correspondences from the markers of the previous set, or None.

        The previous markers, moved at the velocity of the last two sets, are
        projected into every camera; each takes the nearest blob within
        ``track_gate_px`` times ``gate_scale``. Accepted when no blob is shared and every
        marker has two views; the caller refines them (DLT of the tracked views, then Gauss-Newton)
        and accepts the result when the refined markers match the layout with p1 still
        on the left (else the full search runs). Returns (signature, pixels, weights,
        projections of the prediction, time since the previous set) or None.
        """
        last_t, last_x = self._track
        dt = stamp - last_t
        if not 0.0 < dt <= self.track_max_gap:
            return None
        pred = last_x
        if self._previous is not None:
            prev_t, prev_x = self._previous
            span = last_t - prev_t
            if 0.0 < span <= self.track_max_gap:
                pred = last_x + (last_x - prev_x) * (dt / span)
        n = P.shape[0]
        proj, w = project_batch(P, pred)  # (3, N, 2), (3, N)
        slot, valid = camera_slots(tuple(counts))  # (N, kmax)
        diff = proj[:, :, None, :] - uv[slot][None]  # (3, N, kmax, 2)
        dist2 = np.where(valid, (diff * diff).sum(axis=3), np.inf)
        nearest = dist2.argmin(axis=2)  # (3, N): each marker's nearest blob per camera
        ok = (dist2.min(axis=2) <= (self.track_gate_px * gate_scale) ** 2) & (w > 0)
        if ok.sum(axis=1).min() < 2:
            return None
        flat_a = slot[self._camera_rows[:, :n], nearest]
        taken = flat_a[ok].tolist()
        if len(set(taken)) != len(taken):
            return None   # two markers on one blob
        sig = np.where(ok, nearest, -1)
        uv_c = uv[flat_a] * ok[..., None]
        wts = weights[flat_a] * ok
        return sig, uv_c, wts, proj, dt

    def _check_layout(self, X: np.ndarray) -> float | None:
        """Largest marker-distance mismatch (m) of (3, 3) p1, p2, p3, or None when the
        layout does not match or p1 is not left of the heading.
        """
        p1, p2, p3 = X.tolist()  # three points: plain floats beat numpy's overhead here
        err = max(abs(math.dist(p1, p2) - self.expected[0]),
                  abs(math.dist(p1, p3) - self.expected[1]),
                  abs(math.dist(p2, p3) - self.expected[2]))
        if not err <= self.geometry_tolerance_m:
            return None
        heading = (p3[0] - 0.5 * (p1[0] + p2[0]), p3[1] - 0.5 * (p1[1] + p2[1]))
        left = (0.5 * (p1[0] - p2[0]), 0.5 * (p1[1] - p2[1]))
        if heading[0] * left[1] - heading[1] * left[0] <= 0.0:
            return None
        return err
