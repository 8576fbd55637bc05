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

What cannot be computed is reported as not computed (NaN in ``SignalMetrics``, None /
'n/a' in the report), each with its reason in ``SignalMetrics.not_computed``:

* every statistic: no sample with a finite truth and estimate (non-finite samples are
  left out of every statistic);
* both relative errors: the truth's amplitude (peak |truth| in the window) is below
  ``MIN_AMPLITUDE`` of the signal -- 5 mm (x, y), 5 mrad (theta), 5 mm/s (v_x, v_y),
  5 mrad/s (w): the ratio to a near-zero amplitude (a winder at rest) is meaningless;
* ANOVA: fewer than ``ANOVA_MIN_SAMPLES`` samples, or no variance within the groups
  (truth and estimate both constant).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import warnings

import numpy as np
from scipy import stats

from lsvls_core.markers import wrap_angle

SIGNALS = ('x', 'y', 'theta', 'v_x', 'v_y', 'w')

#: Samples per group of the ANOVA verdict (the paper's critical value 6.69 <-> n ~ 250).
ANOVA_SAMPLES = 250
#: Fewest samples per group for an ANOVA verdict (F(0.99; 1, 38) = 7.35).
ANOVA_MIN_SAMPLES = 20
#: Smallest peak |truth| (signal units: m, rad, m/s, rad/s) a relative error is divided by;
#: below it both relative errors are not computed (the winder at rest, a zero signal).
MIN_AMPLITUDE = {'x': 5e-3, 'y': 5e-3, 'theta': 5e-3, 'v_x': 5e-3, 'v_y': 5e-3, 'w': 5e-3}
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
    """Error statistics of one signal; NaN where not computed, the reason in ``not_computed``.

    ``not_computed`` keys: 'errors' (rmse, mean_abs_error, bias), 'amplitude_relative_pct',
    'pointwise_relative_pct', 'anova'.
    """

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
    samples: int = 0
    peak_truth: float = math.nan
    not_computed: dict[str, str] = field(default_factory=dict)

    @property
    def anova_passes(self) -> bool | None:
        """True when F < F critical (truth and estimate statistically equal); None when the
        ANOVA was not computed.
        """
        if 'anova' in self.not_computed or not (math.isfinite(self.anova_f)
                                                and math.isfinite(self.anova_f_critical)):
            return None
        return self.anova_f < self.anova_f_critical


def not_computed_metrics(name: str, reason: str, samples: int = 0) -> SignalMetrics:
    """Metrics of a signal of which nothing could be computed, for ``reason``."""
    nan = math.nan
    return SignalMetrics(
        name=name, rmse=nan, mean_abs_error=nan, bias=nan, amplitude_relative_pct=nan,
        pointwise_relative_pct=nan, pointwise_skipped_fraction=nan, anova_f=nan,
        anova_f_critical=nan, anova_p=nan, samples=samples,
        not_computed={key: reason for key in ('errors', 'amplitude_relative_pct',
                                              'pointwise_relative_pct', 'anova')})


def errors(truth: Series, estimate: Series, name: str) -> np.ndarray:
    """Estimate minus truth for one signal (theta wrapped)."""
    err = estimate.signal(name) - truth.signal(name)
    return wrap_angle(err) if name == 'theta' else err


def _anova(true: np.ndarray, est: np.ndarray, alpha: float) -> tuple[float, float, float]:
    """(F, p, F critical) of the one-way ANOVA of two equally long groups."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        f_value, p_value = stats.f_oneway(true, est)
    n = true.size
    return float(f_value), float(p_value), float(stats.f.ppf(1.0 - alpha, 1, 2 * n - 2))


def signal_metrics(truth: Series, estimate: Series, name: str, *, alpha: float = 0.01,
                   zero_rule: float = 0.05, anova_samples: int = ANOVA_SAMPLES,
                   min_amplitude: float | None = None) -> SignalMetrics:
    """Metrics for one signal; truth and estimate sampled at the same times.

    Samples where truth or estimate is not finite are left out; what cannot be computed
    (module docstring) is NaN with its reason in ``not_computed``. ``min_amplitude``
    defaults to ``MIN_AMPLITUDE[name]``.
    """
    err_all = errors(truth, estimate, name)
    true_all = truth.signal(name)
    ok = np.isfinite(err_all) & np.isfinite(true_all)
    err, true = err_all[ok], true_all[ok]
    n_all = int(true.size)
    if n_all == 0:
        reason = ('no samples in the evaluation window' if true_all.size == 0 else
                  f'none of the {true_all.size} samples has a finite truth and estimate')
        return not_computed_metrics(name, reason)
    reasons: dict[str, str] = {}
    floor = MIN_AMPLITUDE.get(name, 0.0) if min_amplitude is None else min_amplitude
    peak = float(np.max(np.abs(true)))
    abs_err = np.abs(err)
    amplitude = pointwise = skipped = math.nan
    if peak < floor or peak == 0.0:
        unit = UNITS.get(name, '')
        reason = (f'amplitude of the truth {peak:.3g} {unit} is below the '
                  f'{floor:g} {unit} floor')
        reasons['amplitude_relative_pct'] = reasons['pointwise_relative_pct'] = reason
    else:
        amplitude = float(abs_err.mean() / peak * 100.0)
        keep = np.abs(true) >= zero_rule * peak
        skipped = float(1.0 - keep.mean())
        if keep.any():
            pointwise = float(np.mean(abs_err[keep] / np.abs(true[keep])) * 100.0)
        else:  # pragma: no cover - the peak sample itself is always kept
            reasons['pointwise_relative_pct'] = 'every sample is near a zero crossing'
    # ANOVA on the pair (truth, estimate); theta compared on a common unwrapped branch.
    est = true + err
    f_all = f_crit_all = f_value = p_value = f_crit = math.nan
    if n_all < ANOVA_MIN_SAMPLES:
        reasons['anova'] = (f'only {n_all} samples in the window (the ANOVA needs '
                            f'{ANOVA_MIN_SAMPLES})')
    elif np.ptp(true) == 0.0 and np.ptp(est) == 0.0:
        reasons['anova'] = 'truth and estimate are both constant (no variance in the groups)'
    else:
        f_all, _, f_crit_all = _anova(true, est, alpha)
        pick = np.unique(np.linspace(0, n_all - 1, min(n_all, anova_samples)).round()
                         .astype(int))
        f_value, p_value, f_crit = _anova(true[pick], est[pick], alpha)
        if not math.isfinite(f_value):
            reasons['anova'] = f'F is {f_value} (degenerate groups)'
    return SignalMetrics(
        name=name, rmse=float(np.sqrt(np.mean(err ** 2))), mean_abs_error=float(abs_err.mean()),
        bias=float(err.mean()), amplitude_relative_pct=amplitude,
        pointwise_relative_pct=pointwise, pointwise_skipped_fraction=skipped,
        anova_f=f_value, anova_f_critical=f_crit, anova_p=p_value,
        anova_f_all_samples=f_all, anova_f_critical_all_samples=f_crit_all, samples=n_all,
        peak_truth=peak, not_computed=reasons)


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
