"""Pixel mode's front end: one camera frame at a time into ``WinderEkf.update_pixels`` (ROS-free).

The chain the ekf_tracker node runs with ``measurement_mode: pixels`` and the offline and
closed-loop pipelines run in pixel mode (one code path):

1. checks of the frame: a camera of the rig, a finite stamp neither more than
   ``max_future_s`` after nor more than ``max_age_s`` before its receive time (when one is
   given); refusals are counted per reason in ``counters``;
2. its capture time from the camera's clock model (``StampCorrector``: the
   synchroniser's per-camera fit of offset and drift against the frame index, which
   averages the delivery jitter away), and minus the camera's estimated constant stamp
   offset (``PixelOffsetTracker``), with the sigma of both;
3. ``WinderEkf.update_pixels`` with the rig's camera model and the camera's estimated
   pixel-noise variance factor g_c (``PixelNoiseTracker``);
4. an applied frame teaches the offset tracker (once the filter has run
   ``offsets_settle_s`` since it last started) and the noise tracker;
5. the covariance it publishes holds the uncertainty of the common time base
   (``published_covariance``): the images tell the cameras' offsets apart, never their
   common delay, so the filter's state is the pose at a time known only to
   ``time_base_sigma_s``, which moves it by the velocity times that sigma.

Times in seconds; pixels in the camera's raw (distorted) image.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
import math

import numpy as np

from lsvls_core.config import require_positive
from lsvls_core.rig import Site

#: EKF outcomes after which the filter runs from a new start
RESTARTS = ('initialised', 'reset_gap', 'reset_jump', 'reset_time_backwards')
#: EKF outcomes of an accepted frame
ACCEPTED = ('applied', 'replayed', 'initialised')
#: Reasons a frame is refused before the filter (``PixelFront.counters``)
REFUSALS = ('unknown_camera', 'bad_stamp', 'future_stamp', 'stale_stamp', 'stamp_order')


class StampCorrector:
    """Per-camera capture-time correction of single frames (no waiting for partners).

    One ``triangulation.sync.CameraClock`` per camera with the synchroniser's defaults
    (``FrameSynchroniser``: 200-frame window, 1 ms jitter guess, 200 ppm drift prior):
    the corrected stamp a + b n of the frame index n averages the delivery jitter away and
    follows the drift; the frames are numbered by ``CameraClock.observe`` (in-order link:
    late frames, lost ones and queues told apart), and the sigma returned holds the spread
    of the numberings still open. A camera silent for ``reset_gap_s`` restarts its fit; a
    stamp before the camera's last one is refused (an equal one came queued behind it).
    """

    def __init__(self, camera_ids, *, period_s: float = 0.01, clock_window: float = 200.0,
                 jitter_guess_s: float = 1e-3, drift_prior_ppm: float = 200.0,
                 reset_gap_s: float = 0.5) -> None:
        from triangulation.sync import CameraClock

        sigma_b = period_s * drift_prior_ppm * 1e-6
        self._clocks = {int(c): CameraClock(period_s, forgetting=1.0 - 1.0 / clock_window,
                                            prior_weight=(jitter_guess_s / sigma_b) ** 2,
                                            jitter_guess=jitter_guess_s)
                        for c in camera_ids}
        self._last = {int(c): -math.inf for c in camera_ids}
        self.reset_gap_s = reset_gap_s
        self.refused = 0

    def correct(self, camera_id: int, stamp: float) -> tuple[float, float] | None:
        """(corrected capture time s, its sigma s) of a frame stamped ``stamp`` s, or None."""
        clock = self._clocks[camera_id]
        if stamp < self._last[camera_id]:
            self.refused += 1
            return None
        if stamp - self._last[camera_id] > self.reset_gap_s:
            clock.reset()
        self._last[camera_id] = stamp
        _, corrected, _ = clock.observe(stamp)
        return corrected, math.hypot(clock.timing_sigma(), clock.index_sigma)


class PixelOffsetTracker:
    """Per-camera constant stamp offsets from the pixel innovations (``TimeOffsetEstimator``).

    A camera whose stamps are late by e sees each marker where it was e earlier: its
    innovation is about -u_dot e (u_dot the predicted pixel velocity). Only differences of
    offsets are observable, so the estimator is updated with pairs: a camera's applied
    frame is paired with the latest applied frame of another camera at most
    ``pair_window_s`` older, and each frame is used once. The estimator's gauge keeps
    the mean step zero, but the level of the offsets (a delay common to the cameras) is
    then handed on from camera to camera at every hand-over, and random-walks; each
    paired update also moves the pair's mean offset ``level_pull`` of the way to zero
    (the prior's mean), which leaves their difference unchanged.
    """

    def __init__(self, site: Site, pixel_sigma_px: float, *, pair_window_s: float = 0.02,
                 prior_sigma_s: float | None = None, level_pull: float = 0.02) -> None:
        from triangulation.time_offsets import DEFAULT_PRIOR_SIGMA_S, TimeOffsetEstimator

        self._index = {cid: k for k, cid in enumerate(site.camera_ids)}
        self.estimator = TimeOffsetEstimator(
            len(site.camera_ids), pixel_sigma=pixel_sigma_px,
            prior_sigma_s=DEFAULT_PRIOR_SIGMA_S if prior_sigma_s is None else prior_sigma_s)
        self.pair_window_s = pair_window_s
        self.level_pull = level_pull
        self._pending: dict[int, tuple[float, np.ndarray, np.ndarray, np.ndarray]] = {}

    def offset(self, camera_id: int) -> tuple[float, float]:
        """(estimated offset s, its sigma s) of a camera."""
        k = self._index[camera_id]
        return float(self.estimator.offsets[k]), math.sqrt(self.estimator.variances[k])

    def add(self, camera_id: int, t: float, update) -> None:
        """The ``PixelUpdate`` of an applied frame of ``camera_id`` captured at ``t`` s."""
        res, vel, w = np.zeros((3, 2)), np.zeros((3, 2)), np.zeros(3)
        res[update.markers] = update.y.reshape(-1, 2)
        vel[update.markers] = update.pixel_velocity
        w[update.markers] = 1.0
        partner = None
        for cid, entry in self._pending.items():
            if cid != camera_id and abs(t - entry[0]) <= self.pair_window_s and (
                    partner is None or entry[0] > self._pending[partner][0]):
                partner = cid
        if partner is None:
            self._pending[camera_id] = (t, res, vel, w)
            return
        _, res_b, vel_b, w_b = self._pending.pop(partner)
        self._pending.pop(camera_id, None)
        cams = np.array([self._index[camera_id], self._index[partner]])
        est = self.estimator
        est.update(cams, np.stack([vel, vel_b], axis=1), np.stack([res, res_b], axis=1),
                   np.stack([w, w_b], axis=1))
        # the common offset is not observable: pull the pair's mean towards the prior's 0
        est.offsets[cams] -= self.level_pull * est.offsets[cams].mean()


class PixelNoiseTracker:
    """Per-camera factor g_c on the pixel noise variance, from the filter's innovations.

    The innovation of an applied frame with k blobs has NIS ~ chi2(2k) when the filter's
    R and P are right. What R leaves out (the blob noise of a camera above the assumed
    one, timing errors beyond the clock model's sigma, a camera mounted off its
    calibration, the motion between the model's snap and the real one) shows as a larger
    NIS: camera c's log g_c takes a step ``rate`` * sign(NIS / median(chi2(2k)) - 1) per
    frame, a quantile tracker (as ``triangulation.pixel_noise`` does on the triangulation
    residuals) that settles where the median NIS is that of chi2(2k). A frame gated whole
    (every blob outside the gate) counts as a large NIS. The NIS mixes R with P (covariance
    matching): an overconfident state inflates every camera's g alike, which is what keeps
    the published covariance consistent. g_c is clipped to [``floor``, ``ceiling``].
    """

    def __init__(self, camera_ids, *, rate: float, floor: float, ceiling: float) -> None:
        from scipy.special import chdtri

        self.rate = rate
        self.floor = floor
        self.ceiling = ceiling
        self._log_g = {int(c): 0.0 for c in camera_ids}
        self._median = [math.nan] + [float(chdtri(d, 0.5)) for d in range(1, 65)]

    def scale(self, camera_id: int) -> float:
        """g_c of a camera (1 = the assumed pixel noise)."""
        return math.exp(self._log_g[camera_id])

    def add(self, camera_id: int, nis: float, dof: int) -> None:
        """One applied frame's NIS over ``dof`` (2k) values, or a gated frame (``nis`` inf)."""
        if self.rate <= 0.0 or dof < 1 or math.isnan(nis):
            return
        expected = self._median[min(dof, len(self._median) - 1)]
        step = self.rate if nis > expected else -self.rate
        self._log_g[camera_id] = min(max(self._log_g[camera_id] + step,
                                         math.log(self.floor)), math.log(self.ceiling))


@dataclass(frozen=True)
class PixelFrontConfig:
    """Settings of the front end (module doc). Units: s, ppm, frames.

    period_s, clock_window, jitter_guess_s, drift_prior_ppm, reset_gap_s : the per-camera
        clock model (``StampCorrector``; the synchroniser's ``period``, ``clock_window``,
        ``jitter_guess``, ``drift_prior_ppm``, ``reset_gap``).
    estimate_offsets : learn each camera's constant stamp offset (``PixelOffsetTracker``).
    offsets_settle_s : the offsets learn only from frames this long after the filter
        (re)started: the innovations of a filter still converging are not timing errors.
    pair_window_s, level_pull : of ``PixelOffsetTracker``.
    max_future_s, max_age_s : with a receive time, frames stamped further ahead of it or
        longer before it are refused (``future_stamp``, ``stale_stamp``).
    noise_rate : step of a camera's log pixel-noise factor per frame (``PixelNoiseTracker``;
        0 = the assumed noise only).
    noise_floor, noise_ceiling : bounds of that factor on the variance.
    offset_prior_sigma_s : prior sigma of a camera's constant stamp offset (the offset
        tracker's start; ``triangulation.time_offsets.DEFAULT_PRIOR_SIGMA_S``).
    time_base_sigma_s : sigma of the awake cameras' common delay, the part of the offsets
        no image shows; None = ``offset_prior_sigma_s`` / sqrt(2) (the mean offset of the
        two cameras usually awake).
    """

    period_s: float = 0.01
    clock_window: float = 200.0
    jitter_guess_s: float = 1e-3
    drift_prior_ppm: float = 200.0
    reset_gap_s: float = 0.5
    estimate_offsets: bool = True
    offsets_settle_s: float = 1.0
    pair_window_s: float = 0.02
    level_pull: float = 0.02
    max_future_s: float = 0.5
    max_age_s: float = 2.0
    noise_rate: float = 0.01
    noise_floor: float = 0.25
    noise_ceiling: float = 400.0
    offset_prior_sigma_s: float = 0.003
    time_base_sigma_s: float | None = None

    @property
    def common_delay_sigma_s(self) -> float:
        """``time_base_sigma_s`` with its default filled in (s)."""
        if self.time_base_sigma_s is not None:
            return self.time_base_sigma_s
        return self.offset_prior_sigma_s / math.sqrt(2.0)

    def __post_init__(self) -> None:
        for name in ('period_s', 'clock_window', 'jitter_guess_s', 'reset_gap_s',
                     'pair_window_s'):
            require_positive('pixel front', name, getattr(self, name))
        for name in ('drift_prior_ppm', 'offsets_settle_s', 'level_pull', 'max_future_s',
                     'max_age_s'):
            require_positive('pixel front', name, getattr(self, name), allow_zero=True)
        if self.level_pull >= 1.0:
            raise ValueError('pixel front: level_pull must be < 1')
        require_positive('pixel front', 'noise_rate', self.noise_rate, allow_zero=True)
        require_positive('pixel front', 'noise_floor', self.noise_floor)
        require_positive('pixel front', 'offset_prior_sigma_s', self.offset_prior_sigma_s)
        if self.time_base_sigma_s is not None:
            require_positive('pixel front', 'time_base_sigma_s', self.time_base_sigma_s,
                             allow_zero=True)
        if not self.noise_floor <= 1.0 <= self.noise_ceiling:
            raise ValueError('pixel front: need noise_floor <= 1 <= noise_ceiling')


class PixelFront:
    """Feeds single camera frames to a ``WinderEkf`` made with a ``PixelConfig`` (module doc).

    counters : refusals before the filter (``REFUSALS``) and ``frames``, ``updates``.
    """

    def __init__(self, site: Site, ekf, config: PixelFrontConfig | None = None) -> None:
        cfg = config or PixelFrontConfig()
        self.config = cfg
        self.ekf = ekf
        self._cameras = {c.camera_id: c for c in site.cameras}
        self.corrector = StampCorrector(site.camera_ids, period_s=cfg.period_s,
                                        clock_window=cfg.clock_window,
                                        jitter_guess_s=cfg.jitter_guess_s,
                                        drift_prior_ppm=cfg.drift_prior_ppm,
                                        reset_gap_s=cfg.reset_gap_s)
        self._last_frame: dict[int, tuple[float, np.ndarray]] = {}
        self._site = site
        self.reset_offsets()
        #: capture time of the last frame from its clock model alone (before the estimated
        #: stamp offset), s
        self.last_clock_time_s = math.nan
        self.noise = PixelNoiseTracker(site.camera_ids, rate=cfg.noise_rate,
                                       floor=cfg.noise_floor, ceiling=cfg.noise_ceiling)
        self.counters: Counter = Counter({k: 0 for k in (*REFUSALS, 'frames', 'updates')})
        self._started = math.inf

    def reset_offsets(self) -> None:
        """Forget the estimated stamp offsets (they were learnt against cameras that have
        since changed).
        """
        cfg = self.config
        self.offsets = (PixelOffsetTracker(self._site, self.ekf.pixel.pixel_sigma_px,
                                           pair_window_s=cfg.pair_window_s,
                                           prior_sigma_s=cfg.offset_prior_sigma_s,
                                           level_pull=cfg.level_pull)
                        if cfg.estimate_offsets else None)

    def set_cameras(self, cameras) -> None:
        """Use ``cameras`` (PinholeCamera, the rig's ids) from the next frame on: a
        continuous calibration's new poses.
        """
        new = {c.camera_id: c for c in cameras}
        if set(new) != set(self._cameras):
            raise ValueError("pixel front: new cameras must have the rig's camera ids")
        self._cameras = new

    def push(self, camera_id: int, stamp: float, blobs: np.ndarray,
             receive_time: float | None = None) -> tuple[float, str]:
        """One frame of ``camera_id`` stamped ``stamp`` s with (K, 2+) blobs (px).

        Returns (capture time used s, EKF outcome); the outcome is '' when the frame was
        refused before the filter (counted in ``counters``).
        """
        c = self.counters
        c['frames'] += 1
        camera = self._cameras.get(camera_id)
        if camera is None:
            c['unknown_camera'] += 1
            return math.nan, ''
        stamp = float(stamp)
        if not math.isfinite(stamp):
            c['bad_stamp'] += 1
            return math.nan, ''
        if receive_time is not None and math.isfinite(receive_time):
            if stamp > receive_time + self.config.max_future_s:
                c['future_stamp'] += 1
                return math.nan, ''
            if stamp < receive_time - self.config.max_age_s:
                c['stale_stamp'] += 1
                return math.nan, ''
        blobs = np.asarray(blobs, dtype=float)
        last = self._last_frame.get(camera_id)
        if last is not None and last[0] == stamp and np.array_equal(last[1], blobs):
            c['stamp_order'] += 1           # the same frame again
            return math.nan, ''
        fixed = self.corrector.correct(camera_id, stamp)
        if fixed is None:
            c['stamp_order'] += 1
            return math.nan, ''
        self._last_frame[camera_id] = (stamp, blobs)
        t, sigma = fixed
        self.last_clock_time_s = t
        if self.offsets is not None:
            e, e_sigma = self.offsets.offset(camera_id)
            t, sigma = t - e, math.hypot(sigma, e_sigma)
        outcome = self.ekf.update_pixels(t, camera, blobs, sigma, self.noise.scale(camera_id))
        c['updates'] += 1
        if outcome in RESTARTS:
            self._started = t
        elif outcome in ('applied', 'replayed'):
            self.noise.add(camera_id, self.ekf.last_nis, 2 * self.ekf.last_pixel_update.accepted)
        elif outcome == 'gated':
            self.noise.add(camera_id, math.inf, 2)
        if (outcome in ('applied', 'replayed') and self.offsets is not None
                and t - self._started >= self.config.offsets_settle_s):
            self.offsets.add(camera_id, t, self.ekf.last_pixel_update)
        return t, outcome

    def published_covariance(self, mean: np.ndarray, cov: np.ndarray) -> np.ndarray:
        """``cov`` (state covariance at ``mean``) plus the common time base's share on the
        pose rows: J J^T sigma^2 with J = (vx, vy, vz, w), the pose's rate (module doc).
        """
        from ekf_tracker import model

        sigma = self.config.common_delay_sigma_s
        if sigma <= 0.0:
            return cov
        rate = np.asarray(mean)[model.VEL]
        out = np.array(cov, dtype=float, copy=True)
        out[model.POS, model.POS] += sigma ** 2 * np.outer(rate, rate)
        return out
