"""Online estimation of each camera's pixel noise from the reprojection residuals (ROS-free).

Why. The marker covariances are (J^T W J)^-1 sigma_px^2 with an assumed pixel noise
sigma_px. When the real blob noise is larger (a noisier camera, smaller or dimmer
blobs), the covariances are too small, the EKF's NIS grows with (real / assumed)^2 and
its chi-square gate rejects the fixes: at 1.5 px against the assumed 0.58 px it gated
three quarters of them. The residuals of the refined markers show the real noise
directly, per camera, at every set, without a model of the motion; so the noise is
estimated here, in the triangulator, and the EKF keeps taking the covariances it is
sent (covariance matching on the EKF's NIS would mix the pixel noise with the process
noise and the motion model, and adapt one R for all cameras).

How. Camera c's views are weighted w = 1 / (s^2 g_c) (s: the blob's ``sigma_scale``;
g_c: its estimated noise variance over the assumed one), so the covariance is
(J^T W J)^-1 sigma_px^2 with the per-camera noise in it. For each refined marker
seen by n views, the weighted residual sum SSR = sum w |r|^2 over its 2n
measurements and 3 unknowns is sigma_px^2 chi2(2n - 3) when the weights are right,
so::

    x = SSR / (sigma_px^2 median(chi2(2n - 3)))

has median 1. Every camera of the marker takes one step of its log variance ratio,
``log g_c += rate * sign(x - 1)``: a stochastic approximation of the median (a
quantile tracker), which settles where the median of x is 1, i.e. at the real noise.
Its influence is bounded (an outlier moves it by ``rate``, as any other sample), the
tail cut by the reprojection gate does not bias it as long as less than half the
samples are cut, and ``rate`` bounds how fast it can follow (e^rate per sample on the
variance). g_c is clipped to [floor_px, ceiling_px]^2 / sigma_px^2; the floor is the
quantisation noise of integer blob centres, 1/sqrt(12) px.

Limits. The marker's residual is shared by its views: with two cameras (one dof per
marker) both take the same steps and converge to the mean of their variances; cameras
are told apart as they appear in different pairs over time. An estimate that is too
low shows as x > 1 on every pair the camera joins, so it is corrected there. A camera's
first set starts from the median of the cameras already estimated.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from scipy.special import chdtri  # scipy.stats would add 0.2 s to every estimator start

from lsvls_core.config import require_positive

#: px: noise of a blob centre rounded to an integer pixel, 1/sqrt(12).
QUANTISATION_SIGMA_PX = 1.0 / math.sqrt(12.0)
#: median(chi2(d)) for d = 0 .. 125 (index d; d = 0 unused; 64 views of a marker).
_CHI2_MEDIAN_LIST = [math.nan] + [float(chdtri(d, 0.5)) for d in range(1, 126)]


@dataclass(frozen=True)
class PixelNoiseConfig:
    """Settings of the per-camera pixel noise estimate.

    rate : step of a camera's log variance per marker sample (dimensionless, >= 0;
        0 = no estimation, the assumed noise is used); the variance moves by at
        most a factor e^rate per sample
    floor_px : px, smallest estimated noise (default: the quantisation noise)
    ceiling_px : px, largest estimated noise
    """

    rate: float = 0.02
    floor_px: float = QUANTISATION_SIGMA_PX
    ceiling_px: float = 8.0

    def __post_init__(self) -> None:
        require_positive('pixel noise', 'rate', self.rate, allow_zero=True)
        require_positive('pixel noise', 'floor_px', self.floor_px)
        require_positive('pixel noise', 'ceiling_px', self.ceiling_px)
        if not self.rate <= 1.0:
            raise ValueError('pixel noise: rate must be at most 1')
        if not self.floor_px < self.ceiling_px:
            raise ValueError('pixel noise: floor_px must be below ceiling_px')


class PixelNoiseEstimator:
    """Per-camera pixel noise (px) of the cameras at indices 0 .. n-1 (see the module doc).

    Parameters
    ----------
    n_cameras : number of cameras (indices as in the rig's camera order)
    pixel_sigma : px, the assumed noise of a view of weight 1 (the start of every camera)
    config : the rate and the bounds
    """

    def __init__(self, n_cameras: int, pixel_sigma: float,
                 config: PixelNoiseConfig | None = None) -> None:
        require_positive('pixel noise', 'pixel_sigma', pixel_sigma)
        self.config = config or PixelNoiseConfig()
        self.pixel_sigma = float(pixel_sigma)
        s2 = self.pixel_sigma ** 2
        self._log_lo = math.log(self.config.floor_px ** 2 / s2)
        self._log_hi = math.log(self.config.ceiling_px ** 2 / s2)
        start = min(max(0.0, self._log_lo), self._log_hi)
        #: (n,) log of each camera's variance ratio g_c
        self.log_ratio = np.full(n_cameras, start)
        #: (n,) variance ratio g_c = estimated / assumed variance
        self.ratio = np.exp(self.log_ratio)
        #: (n,) marker samples taken per camera
        self.samples = np.zeros(n_cameras, dtype=int)
        self._unseen = True  # some camera has no samples yet

    def ratios(self, cameras: np.ndarray) -> np.ndarray:
        """(V,) variance ratios g_c of ``cameras`` (indices) for weighting a set. A camera
        without samples yet starts from the median of the estimated cameras (one rig's
        cameras are alike), not from the assumed noise.
        """
        if self._unseen and (self.samples[cameras] == 0).any():
            seen = self.samples > 0
            if seen.any():
                fresh = cameras[self.samples[cameras] == 0]
                self.log_ratio[fresh] = float(np.median(self.log_ratio[seen]))
                self.ratio[fresh] = np.exp(self.log_ratio[fresh])
        return self.ratio[cameras]

    @property
    def sigma_px(self) -> np.ndarray:
        """(n,) px, the estimated noise of each camera."""
        return self.pixel_sigma * np.sqrt(self.ratio)

    def update(self, cameras: np.ndarray, residuals: np.ndarray, weights: np.ndarray,
               mask: np.ndarray) -> None:
        """One set: ``cameras`` (V,) indices, ``residuals`` (3, V, 2) px of the refined
        markers, ``weights`` (3, V) the views' weights (1 / (s^2 g_c)), ``mask`` (3, V) the
        views used.
        """
        rate = self.config.rate
        if rate <= 0.0:
            return
        # (a few views: plain Python beats numpy's overhead here, ~10 us a set)
        scale = 1.0 / (self.pixel_sigma * self.pixel_sigma)
        last = len(_CHI2_MEDIAN_LIST) - 1
        ml = mask.tolist()
        wl = weights.tolist()
        r2 = (residuals * residuals).sum(axis=2).tolist()
        delta = [0.0] * len(ml[0])
        taken = [0] * len(ml[0])
        for m_row, w_row, r_row in zip(ml, wl, r2):
            views = [v for v, used in enumerate(m_row) if used]
            if len(views) < 2:
                continue
            x = scale * sum(w_row[v] * r_row[v] for v in views)
            step = rate if x > _CHI2_MEDIAN_LIST[min(2 * len(views) - 3, last)] else -rate
            for v in views:
                delta[v] += step
                taken[v] += 1
        lo, hi = self._log_lo, self._log_hi
        log_ratio, ratio, samples = self.log_ratio, self.ratio, self.samples
        for v, k in enumerate(cameras.tolist()):
            if taken[v]:
                lr = min(max(float(log_ratio[k]) + delta[v], lo), hi)
                log_ratio[k] = lr
                ratio[k] = math.exp(lr)
                samples[k] += taken[v]
        if self._unseen:
            self._unseen = bool((samples == 0).any())
