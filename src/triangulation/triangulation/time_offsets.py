"""Online estimation of each camera's constant stamp offset from the triangulation (ROS-free).

Why. ``triangulation.sync`` fits each camera's clock (offset and drift against the
host's receive times) and so removes jitter and drift, but a camera's *constant*
delay between capture and stamp (its Bluetooth latency minus the driver's
``nominal_latency_s``) cannot be seen in its own stamps. Two cameras whose delays
differ by d report a moving marker at two different instants: with the winder at
0.7 m/s, d = 2.8 ms (two Wiimotes with 2 ms sigma each) puts the views 2 mm apart,
the triangulated marker about 1 mm off along the track, and the error changes at
every camera hand-over -- a bias the per-set covariance does not contain.

How. The offsets are observable in the reprojection residuals of a moving marker.
A camera whose stamps are late by e sees the marker where it was e earlier, so
its observation is off by -u_dot * e (u_dot: the marker's pixel velocity in that
camera, px/s). The triangulator shifts each view by u_dot * e_hat (first order,
exact to far below a pixel for offsets of milliseconds) and then updates e_hat from
the residuals r of the refined markers with a scalar Kalman filter per camera::

    z_c = -sum_m w u_dot . r / D_c,   D_c = sum_m w |u_dot|^2,   var(z_c) = sigma_px^2 / D_c
    K = P_c / (P_c + var(z_c)),   e_hat_c += K z_c,   P_c = (1 - K) P_c + q

(w: the views' weights; P_c starts at ``prior_sigma_s``^2; q lets a slow change
through). A still marker (D_c small) tells nothing and moves nothing. Only
differences of offsets are observable (a delay common to all cameras shifts the
epoch and the marker along its track by v times the delay): the information-weighted
mean (weights 1 / P_c) of each set's steps is removed, so the estimates keep the
prior's zero mean and a newly woken camera moves towards the known ones rather than
the other way round. The residual holds only part
of a camera's error (the rest moved the marker), so e_hat approaches it over
several sets, like a Gauss-Seidel iteration. Estimates are clipped to
+-``max_offset_s``.
"""

from __future__ import annotations

import numpy as np

from lsvls_core.config import require_positive

#: s: default prior sigma of a camera's stamp offset (the simulated cameras' spread is 2 ms)
DEFAULT_PRIOR_SIGMA_S = 0.003


class TimeOffsetEstimator:
    """Per-camera constant stamp offsets (s) of the cameras at indices 0 .. n-1.

    Parameters
    ----------
    n_cameras : number of cameras (indices as in the rig's camera order)
    pixel_sigma : px, one-sigma noise of a view of weight 1
    prior_sigma_s : s, prior sigma of an offset (> 0)
    drift_sigma_s : s, random walk of an offset per update
    max_offset_s : s, estimates are clipped to this magnitude
    """

    def __init__(self, n_cameras: int, *, pixel_sigma: float,
                 prior_sigma_s: float = DEFAULT_PRIOR_SIGMA_S,
                 drift_sigma_s: float = 1e-5, max_offset_s: float = 0.02) -> None:
        for name, value in (('pixel_sigma', pixel_sigma), ('prior_sigma_s', prior_sigma_s),
                            ('max_offset_s', max_offset_s)):
            require_positive('time offsets', name, value)
        require_positive('time offsets', 'drift_sigma_s', drift_sigma_s, allow_zero=True)
        self.pixel_var = float(pixel_sigma) ** 2
        self.drift_var = float(drift_sigma_s) ** 2
        self.max_offset_s = float(max_offset_s)
        self.offsets = np.zeros(n_cameras)
        self.variances = np.full(n_cameras, float(prior_sigma_s) ** 2)
        self.updates = np.zeros(n_cameras, dtype=int)

    def corrections(self, cameras: np.ndarray, pixel_velocity: np.ndarray) -> np.ndarray:
        """(3, V, 2) px to add to the views of ``cameras`` (V,) indices, for the markers'
        pixel velocities (3, V, 2) px/s: the shift to the set's epoch.
        """
        return pixel_velocity * self.offsets[cameras][None, :, None]

    def update(self, cameras: np.ndarray, pixel_velocity: np.ndarray, residuals: np.ndarray,
               weights: np.ndarray) -> None:
        """One set: (V,) camera indices, (3, V, 2) pixel velocities px/s, (3, V, 2)
        residuals px (observation - projection, zero for unused views) and (3, V)
        weights (0 for unused views).
        """
        wv = pixel_velocity * weights[..., None]
        num = -(wv * residuals).sum(axis=(0, 2))
        den = (wv * pixel_velocity).sum(axis=(0, 2))
        if not den.all():
            keep = den > 0.0
            if not keep.any():
                return
            cameras, num, den = cameras[keep], num[keep], den[keep]
        p = self.variances[cameras]
        gain = p / (p + self.pixel_var / den)
        step = gain * (num / den)
        # gauge: the information-weighted mean step is removed, so the common offset
        # (unobservable) stays where the prior put it and a known camera hardly moves
        info = 1.0 / p
        step -= (info @ step) / info.sum()
        limit = self.max_offset_s  # np.clip costs more than the two ufuncs on a few values
        self.offsets[cameras] = np.minimum(np.maximum(self.offsets[cameras] + step, -limit),
                                           limit)
        self.variances[cameras] = (1.0 - gain) * p + self.drift_var
        self.updates[cameras] += 1
