"""Accuracy metrics of an estimate against ground truth (paper section 4.2) -- ROS-free.

Signals are the paper's six: x, y, theta (world frame position and heading),
v_x, v_y (world frame velocity) and w (yaw rate). All errors are estimate minus
truth at the estimate's time stamps (truth interpolated linearly); theta errors
are wrapped to (-pi, pi].

Relative-error definitions (both reported):

* ``amplitude``: mean |error| divided by the peak |truth| over the run, in %.
  This is well defined for every signal, including w, which is nearly constant.
* ``pointwise`` (the paper's Figure 8 form): mean over time of |error(t)| / |truth(t)|
  in %, skipping samples where |truth(t)| < ``zero_rule`` x peak |truth| (near zero
  crossings the ratio is meaningless); the skipped fraction is reported.

ANOVA: one-way, two groups (truth, estimate), as in the paper's Table 1:
F from ``scipy.stats.f_oneway`` and the critical value F(1 - alpha; 1, 2n - 2). F grows
with the number of samples n for the same bias, so the verdict depends on n. The paper's
critical value 6.69 is F(0.99; 1, 2n - 2) for n of about 250 per group; to make the test
comparable, the verdict uses ``ANOVA_SAMPLES`` = 250 evenly spaced samples of the
evaluated window, and the F over all samples (100 Hz) is reported beside it.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from scipy import stats

from lsvls_core.markers import wrap_angle

SIGNALS = ('x', 'y', 'theta', 'v_x', 'v_y', 'w')

#: Samples per group of the ANOVA verdict (the paper's critical value 6.69 <-> n ~ 250).
ANOVA_SAMPLES = 250
UNITS = {'x': 'm', 'y': 'm', 'theta': 'rad', 'v_x': 'm/s', 'v_y': 'm/s', 'w': 'rad/s'}

#: Seconds of odometry skipped before evaluating: the winder starts at rest and the
#: controller drives it onto the route and up to speed; in the measured runs the yaw
#: rate settles within about 6 s (docs in the README, "Evaluation"). The paper evaluates
#: the winding itself, the constant-speed circling.
SETTLE_S = 6.0

#: The paper's numbers (section 4.2 and Table 1).
PAPER_MEAN_RELATIVE_ERROR_PCT = {'x': 3.65, 'y': 2.65, 'theta': 1.31, 'v_x': 18.96,
                                 'v_y': 13.27, 'w': 29.13}
PAPER_ANOVA_F = {'x': 2.31e-6, 'y': 1.69e-6, 'theta': 2.16e-4, 'v_x': 5.23e-6,
                 'v_y': 4.14e-4, 'w': 9.72}
PAPER_ANOVA_F_CRITICAL = 6.69


@dataclass(frozen=True)
class Series:
    """Time series of the six signals: ``t`` (N,) s and (N,) arrays per signal."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    v_x: np.ndarray
    v_y: np.ndarray
    w: np.ndarray

    def signal(self, name: str) -> np.ndarray:
        """One of SIGNALS."""
        return getattr(self, name)

    def interpolate(self, t: np.ndarray) -> Series:
        """This series at times ``t`` (linear; theta through its unwrapped form)."""
        theta = np.interp(t, self.t, np.unwrap(self.theta))
        return Series(t=t, x=np.interp(t, self.t, self.x), y=np.interp(t, self.t, self.y),
                      theta=wrap_angle(theta), v_x=np.interp(t, self.t, self.v_x),
                      v_y=np.interp(t, self.t, self.v_y), w=np.interp(t, self.t, self.w))

    def window(self, t_start: float, t_end: float) -> Series:
        """Samples with t_start <= t <= t_end."""
        keep = (self.t >= t_start) & (self.t <= t_end)
        return Series(*(getattr(self, f)[keep] for f in ('t',) + SIGNALS))


@dataclass(frozen=True)
class SignalMetrics:
    """Error statistics of one signal."""

    name: str
    rmse: float
    mean_abs_error: float
    bias: float
    amplitude_relative_pct: float
    pointwise_relative_pct: float
    pointwise_skipped_fraction: float
    anova_f: float
    anova_f_critical: float
    anova_p: float
    anova_f_all_samples: float = math.nan
    anova_f_critical_all_samples: float = math.nan

    @property
    def anova_passes(self) -> bool:
        """True when F < F critical (truth and estimate statistically equal)."""
        return self.anova_f < self.anova_f_critical


def errors(truth: Series, estimate: Series, name: str) -> np.ndarray:
    """Estimate minus truth for one signal (theta wrapped)."""
    err = estimate.signal(name) - truth.signal(name)
    return wrap_angle(err) if name == 'theta' else err


def signal_metrics(truth: Series, estimate: Series, name: str, *, alpha: float = 0.01,
                   zero_rule: float = 0.05, anova_samples: int = ANOVA_SAMPLES
                   ) -> SignalMetrics:
    """Metrics for one signal; truth and estimate sampled at the same times."""
    err = errors(truth, estimate, name)
    true = truth.signal(name)
    peak = float(np.max(np.abs(true))) if true.size else math.nan
    abs_err = np.abs(err)
    keep = np.abs(true) >= zero_rule * peak
    pointwise = float(np.mean(abs_err[keep] / np.abs(true[keep])) * 100.0) if keep.any() \
        else math.nan
    # ANOVA on the pair (truth, estimate); theta compared on a common unwrapped branch.
    est = true + err
    f_all, _ = stats.f_oneway(true, est)
    n_all = true.size
    f_crit_all = float(stats.f.ppf(1.0 - alpha, 1, 2 * n_all - 2)) if n_all > 1 else math.nan
    pick = np.unique(np.linspace(0, n_all - 1, min(n_all, anova_samples)).round().astype(int))
    f_value, p_value = stats.f_oneway(true[pick], est[pick])
    n = pick.size
    f_crit = float(stats.f.ppf(1.0 - alpha, 1, 2 * n - 2)) if n > 1 else math.nan
    return SignalMetrics(
        name=name, rmse=float(np.sqrt(np.mean(err ** 2))), mean_abs_error=float(abs_err.mean()),
        bias=float(err.mean()), amplitude_relative_pct=float(abs_err.mean() / peak * 100.0),
        pointwise_relative_pct=pointwise, pointwise_skipped_fraction=float(1.0 - keep.mean()),
        anova_f=float(f_value), anova_f_critical=f_crit, anova_p=float(p_value),
        anova_f_all_samples=float(f_all), anova_f_critical_all_samples=f_crit_all)


def all_metrics(truth: Series, estimate: Series, **kwargs) -> dict[str, SignalMetrics]:
    """Metrics of the six signals."""
    return {name: signal_metrics(truth, estimate, name, **kwargs) for name in SIGNALS}


def nees(errors_xyt: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """Normalised estimation error squared per sample.

    errors_xyt (N, k) and covariances (N, k, k); samples with a singular
    covariance give NaN.
    """
    out = np.full(errors_xyt.shape[0], np.nan)
    for i, (e, p) in enumerate(zip(errors_xyt, covariances)):
        try:
            out[i] = float(e @ np.linalg.solve(p, e))
        except np.linalg.LinAlgError:
            continue
    return out


def chi2_interval(dof: int, samples: int, confidence: float = 0.95) -> tuple[float, float]:
    """Two-sided bounds of the time-averaged NEES of ``samples`` independent samples."""
    lo = stats.chi2.ppf(0.5 * (1 - confidence), dof * samples) / samples
    hi = stats.chi2.ppf(0.5 * (1 + confidence), dof * samples) / samples
    return float(lo), float(hi)
