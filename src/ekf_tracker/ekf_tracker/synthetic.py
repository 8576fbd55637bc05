"""Synthetic triangulator output and accuracy/consistency metrics for the EKF (ROS-free).

Truth: ``CircularRoute`` (all 16 states, ``model.circle_state``) plus a small
"wobble": a white-snap random process (density ``wobble_density`` per axis,
sampled exactly at the stamps) standing for the real winder's speed
irregularity and mandrel lift; ``wobble_density=(0, 0, 0, 0)`` gives the pure
circle. Measurements:
``MarkerLayout.world_points`` of the true pose plus Gaussian noise drawn with
exactly the covariance that is sent with them, at ``rate_hz`` with stamp jitter,
random drops and drop-out bursts (a camera hand-over that goes wrong).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Iterator

import numpy as np

from ekf_tracker import model
from ekf_tracker.filter import WinderEkf, wobble_snap_densities
from lsvls_core.markers import MarkerLayout, pose_covariance, pose_from_markers, rotation_z
from lsvls_core.route import CircularRoute


@dataclass(frozen=True)
class SyntheticConfig:
    """Measurement stream settings (s, Hz, m).

    sigma_along / sigma_across : horizontal marker sigmas along and across the
        baseline direction of the observing pair (m); the ellipse turns with the
        route azimuth and its size varies by ``sigma_scale_range`` per frame.
    sigma_z : vertical marker sigma (depth of the pair), m.
    drop_probability : independent loss of one measurement.
    wobble_density : (4,) snap densities of the truth's random part (m^2/s^7,
        rad^2/s^7); None = the assumptions of the tuned preset
        (``filter.wobble_snap_densities``).
    burst_rate_hz / burst_length_s : Poisson drop-out bursts and their length range.
    """

    duration_s: float = 30.0
    rate_hz: float = 100.0
    stamp_jitter_s: float = 0.001
    drop_probability: float = 0.05
    burst_rate_hz: float = 0.1
    burst_length_s: tuple[float, float] = (0.05, 0.3)
    sigma_along: float = 0.002
    sigma_across: float = 0.003
    sigma_z: float = 0.006
    sigma_scale_range: tuple[float, float] = (0.8, 1.5)
    start_time_s: float = 0.0
    wobble_density: tuple[float, float, float, float] | None = None
    seed: int = 0
    route: CircularRoute = field(default_factory=CircularRoute)
    layout: MarkerLayout = field(default_factory=MarkerLayout)


@dataclass
class Sample:
    """One synthetic measurement: stamp t (s), true state (16,), markers (3, 3) and covs
    (3, 3, 3), and the derived pose (4,) with its covariance (4, 4).
    """

    t: float
    truth: np.ndarray
    markers: np.ndarray
    covs: np.ndarray
    pose: np.ndarray
    pose_cov: np.ndarray


def stream(cfg: SyntheticConfig) -> Iterator[Sample]:
    """Yield the measurements of ``cfg`` in stamp order."""
    rng = np.random.default_rng(cfg.seed)
    period = 1.0 / cfg.rate_hz
    n = int(round(cfg.duration_s * cfg.rate_hz))
    bursts = []
    t = cfg.start_time_s
    end = cfg.start_time_s + cfg.duration_s
    while cfg.burst_rate_hz > 0:
        t += rng.exponential(1.0 / cfg.burst_rate_hz)
        if t >= end:
            break
        bursts.append((t, t + rng.uniform(*cfg.burst_length_s)))
    stamps = np.sort(cfg.start_time_s + np.arange(n) * period
                     + rng.normal(0.0, cfg.stamp_jitter_s, n))
    density = (wobble_snap_densities(cfg.route) if cfg.wobble_density is None
               else cfg.wobble_density)
    wobble = np.zeros(model.DIM_X)
    fast = model.FastModel()
    previous = cfg.start_time_s
    for t in stamps:
        dt = t - previous
        previous = t
        if dt > 0:
            wobble = fast.transition(dt) @ wobble + _white_snap_noise(dt, density, rng)
        lost = rng.random() < cfg.drop_probability
        if lost or any(a <= t < b for a, b in bursts):
            continue
        yield make_sample(cfg, float(t), rng, wobble)


_UNIT_Q_CHOL = np.linalg.cholesky(model.axis_white_snap_q(1.0))


def _white_snap_noise(dt: float, density, rng: np.random.Generator) -> np.ndarray:
    """(16,) draw of the white-snap process noise over ``dt`` s (exact, well conditioned).

    Q_axis(dt) = D Q_axis(1) D with D = diag(dt^3.5, dt^2.5, dt^1.5, dt^0.5).
    """
    scale = dt ** np.array([3.5, 2.5, 1.5, 0.5])
    draws = (scale[:, None] * (_UNIT_Q_CHOL @ rng.standard_normal((4, 4))))
    return (draws * np.sqrt(np.asarray(density, dtype=float))[None, :]).reshape(-1)


def make_sample(cfg: SyntheticConfig, t: float, rng: np.random.Generator,
                wobble: np.ndarray | None = None) -> Sample:
    """One noisy measurement at stamp ``t`` s of the truth (circle + ``wobble`` (16,))."""
    truth = model.circle_state(cfg.route, t)
    if wobble is not None:
        truth = truth + wobble
    true_markers = cfg.layout.world_points(*truth[:4])
    azimuth = cfg.route.azimuth_of(truth[0], truth[1])
    rot = rotation_z(azimuth)
    covs = np.empty((3, 3, 3))
    markers = np.empty((3, 3))
    for i in range(3):
        scale = rng.uniform(*cfg.sigma_scale_range)
        sig = scale * np.array([cfg.sigma_across, cfg.sigma_along, cfg.sigma_z])
        covs[i] = rot @ np.diag(sig ** 2) @ rot.T
        markers[i] = true_markers[i] + rot @ (sig * rng.standard_normal(3))
    return Sample(t, truth, markers, covs, pose_from_markers(markers),
                  pose_covariance(markers, covs))


@dataclass
class RunResult:
    """Filter output at each measurement stamp after ``burn_in_s``.

    t (N,), truth (N, 16), estimate (N, 16), covariance (N, 16, 16), nis (M,) and
    nis_dof of the applied updates (M <= N), counters of the filter.
    """

    t: np.ndarray
    truth: np.ndarray
    estimate: np.ndarray
    covariance: np.ndarray
    nis: np.ndarray
    nis_dof: int
    counters: dict


def run(ekf: WinderEkf, samples: list[Sample], mode: str, burn_in_s: float = 3.0
        ) -> RunResult:
    """Feed ``samples`` to ``ekf`` in ``mode`` ('markers' or 'pose'), collect posteriors."""
    ts, truths, ests, covs, nis = [], [], [], [], []
    t0 = samples[0].t
    for smp in samples:
        if mode == 'markers':
            outcome = ekf.update_markers(smp.t, smp.markers, smp.covs)
        else:
            outcome = ekf.update_pose(smp.t, smp.pose, smp.pose_cov)
        if not ekf.initialised or smp.t - t0 < burn_in_s:
            continue
        if outcome == 'applied':
            nis.append(ekf.last_nis)
        ts.append(smp.t)
        truths.append(smp.truth)
        ests.append(ekf.state[:model.DIM_X])  # the motion states (without any bias states)
        covs.append(ekf.covariance[:model.DIM_X, :model.DIM_X])
    return RunResult(np.array(ts), np.array(truths), np.array(ests), np.array(covs),
                     np.array(nis), 9 if mode == 'markers' else 4, dict(ekf.counters))


def nees(result: RunResult) -> np.ndarray:
    """(N,) normalised estimation error squared of the full 16-state (theta error wrapped)."""
    err = result.estimate - result.truth
    err[:, 3] = np.mod(err[:, 3] + math.pi, 2.0 * math.pi) - math.pi
    return np.einsum('ni,ni->n', err, np.linalg.solve(result.covariance, err[..., None])[..., 0])


def errors(result: RunResult) -> dict[str, float]:
    """Accuracy against the truth.

    RMS errors (m, rad, m/s, rad/s) of position (horizontal), z, theta, velocity
    (horizontal vector) and yaw rate; and mean relative errors in % in the
    paper's style: |error| divided by the signal's scale: x and y by the route
    radius (their amplitude), vx and vy by the speed (their amplitude), theta by
    pi (half its range), w by the route rate (its value).
    """
    e = result.estimate - result.truth
    route_r = np.max(np.hypot(result.truth[:, 0], result.truth[:, 1]))
    speed = np.max(np.hypot(result.truth[:, 4], result.truth[:, 5]))
    rate = np.max(np.abs(result.truth[:, 7]))
    dth = np.array([model.wrap_pi(v) for v in e[:, 3]])
    return {
        'rms_pos_xy_m': float(np.sqrt(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2))),
        'rms_z_m': float(np.sqrt(np.mean(e[:, 2] ** 2))),
        'rms_theta_rad': float(np.sqrt(np.mean(dth ** 2))),
        'rms_vel_xy_mps': float(np.sqrt(np.mean(e[:, 4] ** 2 + e[:, 5] ** 2))),
        'rms_omega_radps': float(np.sqrt(np.mean(e[:, 7] ** 2))),
        'rel_x_pct': float(100 * np.mean(np.abs(e[:, 0])) / route_r),
        'rel_y_pct': float(100 * np.mean(np.abs(e[:, 1])) / route_r),
        'rel_theta_pct': float(100 * np.mean(np.abs(dth)) / math.pi),
        'rel_vx_pct': float(100 * np.mean(np.abs(e[:, 4])) / speed),
        'rel_vy_pct': float(100 * np.mean(np.abs(e[:, 5])) / speed),
        'rel_w_pct': float(100 * np.mean(np.abs(e[:, 7])) / rate),
    }
