"""The winder estimate the scheduler works from, and its short-term prediction.

Motion model: constant speed and constant yaw rate (CTRV). The world-frame
velocity vector rotates with the yaw rate ``w``, so over ``tau`` seconds::

    v(tau)   = Rz(w tau) v0
    p(tau)   = p0 + A(tau) v0
    A(tau)   = [[sin(w tau), cos(w tau) - 1], [1 - cos(w tau), sin(w tau)]] / w
    yaw(tau) = yaw0 + w tau

(``A -> tau I`` as ``w -> 0``). On the circular route this is exact. The
covariance over (x, y, yaw) grows as::

    S(tau) = S0 + tau^2 Sv + diag(q_a, q_a, q_alpha) tau^4 / 4

with ``S0`` the pose covariance of the odometry, ``Sv`` the covariance of
(vx, vy, w) (world frame), ``q_a`` the variance of an unmodelled linear
acceleration (m^2/s^4) and ``q_alpha`` of an angular one (rad^2/s^4).
Units: metres, radians, seconds; world frame ``map``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np


@dataclass(frozen=True)
class WinderEstimate:
    """One estimate of the winder state at time ``t`` (s).

    Attributes
    ----------
    t : float, s
    x, y, z : float, m, position of P in ``map``
    yaw : float, rad
    vx, vy : float, m/s, world-frame velocity
    yaw_rate : float, rad/s
    covariance : (3, 3) float64 over (x, y, yaw), m^2 / rad^2
    velocity_covariance : (3, 3) float64 over (vx, vy, yaw_rate), world frame
    """

    t: float
    x: float
    y: float
    z: float
    yaw: float
    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0
    covariance: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    velocity_covariance: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))

    def is_finite(self) -> bool:
        """True when every number of the estimate is finite."""
        scalars = (self.t, self.x, self.y, self.z, self.yaw, self.vx, self.vy, self.yaw_rate)
        return (all(math.isfinite(v) for v in scalars)
                and bool(np.all(np.isfinite(self.covariance)))
                and bool(np.all(np.isfinite(self.velocity_covariance))))

    @property
    def position_sigma(self) -> float:
        """Largest standard deviation of the xy position (m)."""
        eig = np.linalg.eigvalsh(0.5 * (self.covariance[:2, :2] + self.covariance[:2, :2].T))
        return float(math.sqrt(max(float(eig[-1]), 0.0)))


def predict_trajectory(est: WinderEstimate, taus: np.ndarray, *, accel_sigma_mps2: float = 0.2,
                       yaw_accel_sigma_rad_s2: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """Predict the pose ``taus`` seconds after ``est.t`` (negative taus predict backwards).

    Returns
    -------
    poses : (S, 4) float64, rows (x, y, z, yaw), m / rad, world frame
    covariances : (S, 3, 3) float64 over (x, y, yaw)
    """
    taus = np.atleast_1d(np.asarray(taus, dtype=float))
    w = est.yaw_rate
    wt = w * taus
    if abs(w) > 1e-9:
        a11 = np.sin(wt) / w
        a12 = (np.cos(wt) - 1.0) / w
    else:
        a11 = taus.copy()
        a12 = np.zeros_like(taus)
    # A = [[a11, a12], [-a12, a11]]
    x = est.x + a11 * est.vx + a12 * est.vy
    y = est.y - a12 * est.vx + a11 * est.vy
    poses = np.column_stack([x, y, np.full_like(taus, est.z), est.yaw + wt])
    t2 = taus ** 2
    covs = (est.covariance[None, :, :] + t2[:, None, None] * est.velocity_covariance[None])
    q = np.array([accel_sigma_mps2 ** 2, accel_sigma_mps2 ** 2, yaw_accel_sigma_rad_s2 ** 2])
    covs = covs + (0.25 * t2 ** 2)[:, None, None] * np.diag(q)[None]
    return poses, covs


def predict(est: WinderEstimate, t: float, **kwargs: float) -> WinderEstimate:
    """The estimate carried to time ``t`` (s) with ``predict_trajectory``."""
    tau = t - est.t
    poses, covs = predict_trajectory(est, np.array([tau]), **kwargs)
    c, s = math.cos(est.yaw_rate * tau), math.sin(est.yaw_rate * tau)
    return WinderEstimate(t=t, x=float(poses[0, 0]), y=float(poses[0, 1]), z=est.z,
                          yaw=float(poses[0, 3]), vx=c * est.vx - s * est.vy,
                          vy=s * est.vx + c * est.vy, yaw_rate=est.yaw_rate,
                          covariance=covs[0], velocity_covariance=est.velocity_covariance)
