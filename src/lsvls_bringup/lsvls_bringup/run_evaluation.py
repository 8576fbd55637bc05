"""The report's numbers of a run and its accuracy goals -- ROS-free.

``evaluate`` / ``evaluate_series`` compare an estimate (a ``Series``: world frame ``map``,
x, y in m, theta in rad, world-frame v_x, v_y in m/s, w in rad/s, with (N, 3, 3)
covariances over x, y, theta) with the bag's ground truth over the evaluation window (the
overlap of both without its first ``SETTLE_S`` s) and return a ``RunReport``: the metrics of
``lsvls_bringup.evaluation``, position RMSE, NEES, camera coverage from the schedule, the
latencies, the largest odometry gap and the fix recovery after each marker blackout. What
cannot be computed is NaN with its reason in ``RunReport.not_computed``. ``goal_results``
checks the accuracy goals (``GOAL_*``); a goal whose quantity was not computed is "not
evaluated", never met.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import NamedTuple

import numpy as np

from lsvls_bringup.bag import BagContents
from lsvls_bringup.evaluation import (
    all_metrics,
    ANOVA_MIN_SAMPLES,
    chi2_interval,
    errors,
    nees,
    not_computed_metrics,
    Series,
    SETTLE_S,
    SignalMetrics,
    SIGNALS,
)
from lsvls_bringup.run_data import (
    ACTIVE,
    awake_at,
    camera_last_frames,
    GROUND_TRUTH,
    latencies,
    marker_blackouts,
    MEASURED,
    ODOM,
    odometry_series,
    schedule,
    scheduler_failures,
    undecodable,
)
from lsvls_core.rig import Site

#: A camera counts for the coverage until this long after its last recorded frame.
FRAME_TIMEOUT_S = 0.5
#: After the markers reappear the fix is back once the position error stays below
#: FIX_ERROR_M for FIX_HOLD_S of odometry.
FIX_ERROR_M = 0.010
FIX_HOLD_S = 0.5

#: How the report names the per-signal quantities of ``SignalMetrics.not_computed``.
QUANTITY_NAMES = {'errors': 'errors (RMSE, mean abs, bias)',
                  'amplitude_relative_pct': 'relative error (amplitude-normalised)',
                  'pointwise_relative_pct': 'relative error (pointwise)',
                  'anova': 'ANOVA'}

#: Accuracy goals of the default scenario (amplitude-normalised mean relative errors, %).
GOAL_RELATIVE_ERROR_PCT = {'x': 0.5, 'y': 0.5, 'theta': 0.5, 'v_x': 2.0, 'v_y': 2.0, 'w': 5.0}
GOAL_POSITION_RMSE_M = 0.005
#: s: no gap in /winder/odom longer than this in the evaluation window (outside blackouts)
GOAL_MAX_ODOM_GAP_S = 0.1
#: s after a marker blackout ends within which a gap counts as the blackout's own
BLACKOUT_RECOVERY_S = 1.5
#: Fewest samples in the evaluation window for a goal verdict (as for an ANOVA): the numbers
#: of a shorter window are reported, the goals are "not evaluated".
GOAL_MIN_SAMPLES = ANOVA_MIN_SAMPLES


def finite_number(value) -> bool:
    """True for an int or float (Python or numpy) that is neither NaN nor infinite."""
    return isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value)


def _json_safe(value):
    """NaN and inf -> None, tuples -> lists, numpy scalars -> Python numbers."""
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


class GoalResult(NamedTuple):
    """One accuracy goal: ``met`` is None when its quantity was not computed (``reason``)."""

    goal: str
    measured: float
    bound: float
    met: bool | None
    reason: str = ''

    @property
    def verdict(self) -> str:
        """'met', 'missed' or 'not evaluated'."""
        return 'not evaluated' if self.met is None else 'met' if self.met else 'missed'


@dataclass
class RunReport:
    """Everything the report states, for the Markdown and for tests.

    Numbers that could not be computed are NaN (None in ``as_dict``) with the reason in
    ``not_computed`` (quantity -> reason); ``fatal`` says why nothing could be evaluated
    ('' when something could).
    """

    bag: str
    truncated: bool
    problem: str
    duration_s: float
    samples: int
    metrics: dict[str, SignalMetrics]
    position_rmse_m: float
    nees_mean: float
    nees_bounds: tuple[float, float]
    coverage_fraction: float
    mean_awake: float
    switches: int | None
    latency_ms: dict[str, float] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    not_computed: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    fatal: str = ''
    label: str = ODOM
    cameras_without_frames: list[int] = field(default_factory=list)
    cameras_failed: dict[int, float] = field(default_factory=dict)
    figures: list[str] = field(default_factory=list)
    max_odom_gap_s: float = math.nan
    #: the largest gap that does not overlap a marker blackout or the
    #: ``BLACKOUT_RECOVERY_S`` after it (a blackout's own gap is by design)
    max_odom_gap_outside_blackouts_s: float = math.nan
    blackouts: list[dict] = field(default_factory=list)
    splits: list[str] = field(default_factory=list)
    restarts: list[dict] = field(default_factory=list)

    @property
    def evaluated(self) -> bool:
        """True when at least one error statistic of the estimate could be computed."""
        return not self.fatal and any('errors' not in m.not_computed
                                      for m in self.metrics.values())

    @property
    def goals(self) -> list[GoalResult]:
        """The accuracy goals (``goal_results``)."""
        return goal_results(self)

    @property
    def goals_not_evaluated(self) -> list[str]:
        """Goals whose quantity could not be computed."""
        return [g.goal for g in self.goals if g.met is None]

    @property
    def all_goals_met(self) -> bool:
        """True only when every goal was evaluated and met."""
        return all(g.met is True for g in self.goals)

    def as_dict(self) -> dict:
        """JSON-friendly dict (not computed numbers are None, with ``not_computed``)."""
        out = {k: v for k, v in self.__dict__.items() if k != 'metrics'}
        out['metrics'] = {k: {**m.__dict__, 'anova_passes': m.anova_passes}
                          for k, m in self.metrics.items()}
        out['evaluated'] = self.evaluated
        out['goals'] = [{**g._asdict(), 'verdict': g.verdict} for g in self.goals]
        out['goals_not_evaluated'] = self.goals_not_evaluated
        out['all_goals_met'] = self.all_goals_met
        return _json_safe(out)


def evaluate(contents: BagContents, site: Site, *, settle_s: float = SETTLE_S,
             odom_topic: str = ODOM, strict: bool = True
             ) -> tuple[RunReport, Series, Series, list]:
    """Compute the report numbers of an odometry topic; skips the first ``settle_s``.

    ``strict``: raise ValueError when nothing can be evaluated (no odometry, or no ground
    truth overlapping it); otherwise that report is returned with ``fatal`` set.
    """
    est_full, covs = odometry_series(contents, odom_topic)
    return evaluate_series(contents, site, est_full, covs, settle_s=settle_s,
                           label=odom_topic, strict=strict)


def fix_back_after(truth: Series, est: Series, shown_t: float) -> float:
    """Seconds from ``shown_t`` to the first estimate sample from which the position error
    stays below FIX_ERROR_M for FIX_HOLD_S (with odometry throughout); inf if never.
    """
    sel = est.t >= shown_t
    t = est.t[sel]
    if not t.size or truth.t.size < 2:
        return math.inf
    inside = (t >= truth.t[0]) & (t <= truth.t[-1])
    tr = truth.interpolate(t)
    err = np.hypot(est.x[sel] - tr.x, est.y[sel] - tr.y)
    bad = ~(inside & (err < FIX_ERROR_M))
    gaps = np.diff(t, append=np.inf) > 0.1          # odometry stops after this sample
    for i in range(t.size):
        if bad[i]:
            continue
        j = np.searchsorted(t, t[i] + FIX_HOLD_S, side='right')
        if j >= t.size:
            return math.inf   # not enough odometry left to tell
        if not bad[i:j].any() and not gaps[i:j].any():
            return float(t[i] - shown_t)
    return math.inf


def _finite_rows(series: Series, covs: np.ndarray | None
                 ) -> tuple[Series, np.ndarray | None, int]:
    """The samples whose time and six signals are all finite, and how many were dropped."""
    ok = np.isfinite(series.t)
    for name in SIGNALS:
        ok &= np.isfinite(series.signal(name))
    dropped = int(ok.size - ok.sum())
    if not dropped:
        return series, covs, 0
    kept = Series(*(getattr(series, f)[ok] for f in ('t',) + SIGNALS))
    return kept, (covs[ok] if covs is not None and len(covs) == ok.size else covs), dropped


def _nan_series(t: np.ndarray) -> Series:
    nan = np.full(t.size, np.nan)
    return Series(t, nan, nan, nan, nan, nan, nan)


def _span(series: Series) -> str:
    return f'{series.t[0]:.2f}–{series.t[-1]:.2f} s' if series.t.size else 'none'


def evaluate_series(contents: BagContents, site: Site, est_full: Series, covs: np.ndarray,
                    *, settle_s: float = SETTLE_S, label: str = '', strict: bool = True
                    ) -> tuple[RunReport, Series, Series, list]:
    """Report numbers of any estimate series (with (N, 3, 3) x-y-theta covariances).

    Computes whatever it can and states what it could not (``RunReport.not_computed``).
    ``strict``: raise ValueError when nothing can be evaluated -- no finite estimate, or no
    ground truth overlapping it; otherwise the report is returned with ``fatal`` set.
    """
    label = label or 'estimate'
    notes: list[str] = []
    nc: dict[str, str] = {}
    covs = np.asarray(covs, dtype=float)
    if covs.shape != (est_full.t.size, 3, 3):
        notes.append(f'covariances of shape {covs.shape} do not match the {est_full.t.size} '
                     f'{label} samples; NEES not computed')
        covs = np.full((est_full.t.size, 3, 3), np.nan)
    est_all, covs, dropped = _finite_rows(est_full, covs)
    if dropped:
        notes.append(f'{dropped} of {est_full.t.size} {label} samples have a non-finite time '
                     'or value and are left out')
    truth_full, _ = odometry_series(contents, GROUND_TRUTH)
    truth_all, _, truth_dropped = _finite_rows(truth_full, None)
    if truth_dropped:
        notes.append(f'{truth_dropped} of {truth_full.t.size} {GROUND_TRUTH} samples have a '
                     'non-finite time or value and are left out')
    for topic in (label, GROUND_TRUTH, ACTIVE):
        if topic.startswith('/') and undecodable(contents, topic):
            notes.append(f'{undecodable(contents, topic)} {topic} messages could not be '
                         'decoded and are left out')
    fatal = ''
    if est_all.t.size == 0:
        fatal = f'no {label} samples' + (f' with finite values ({dropped} non-finite)'
                                         if dropped else ' in the bag')
    elif truth_all.t.size < 2:
        fatal = (f'no {GROUND_TRUTH} to compare the {label} with ({truth_all.t.size} '
                 'usable samples in the bag)')
    elif truth_all.t[-1] < est_all.t[0] or truth_all.t[0] > est_all.t[-1]:
        fatal = (f'{GROUND_TRUTH} ({_span(truth_all)}) does not overlap the {label} '
                 f'({_span(est_all)})')
    if fatal and strict:
        raise ValueError(f'{contents.path}: nothing to evaluate: {fatal}')
    has_truth = not fatal
    # The evaluation window: the overlap of truth and estimate without its first settle_s.
    if has_truth:
        start = max(truth_all.t[0], est_all.t[0])
        t0, t1 = start + settle_s, min(truth_all.t[-1], est_all.t[-1])
    elif est_all.t.size:
        start = est_all.t[0]
        t0, t1 = start + settle_s, est_all.t[-1]
    else:
        start = t0 = t1 = math.nan
    keep = (est_all.t >= t0) & (est_all.t <= t1)
    est = est_all.window(t0, t1)
    covs = covs[keep]
    truth = truth_all.interpolate(est.t) if has_truth else _nan_series(est.t)
    n = int(est.t.size)
    window = ''
    if est_all.t.size and n < ANOVA_MIN_SAMPLES:
        window = (f'only {n} {label} samples in the evaluation window ('
                  + (f'{t0 - start:.2f}–{t1 - start:.2f} s after the start, the first '
                     f'{settle_s:g} s skipped' if t1 >= t0 else
                     f'the {"overlap with the truth" if has_truth else "data"} ends '
                     f'{t1 - start:.2f} s after the start, within the {settle_s:g} s skipped')
                  + ')')
        if n == 0:
            nc['evaluation window'] = window
        else:
            notes.append(f'short evaluation window: {window}; the numbers are not '
                         'representative')
    if fatal:
        metrics = {name: not_computed_metrics(name, fatal) for name in SIGNALS}
    elif n == 0:
        metrics = {name: not_computed_metrics(name, window) for name in SIGNALS}
    else:
        metrics = all_metrics(truth, est)
    for name, m in metrics.items():
        for key, reason in m.not_computed.items():
            nc[f'{name} {QUANTITY_NAMES.get(key, key)}'] = reason
    reason_no_errors = fatal or window or 'no sample with a finite truth and estimate'
    # Position RMSE and NEES.
    pos_err = np.hypot(errors(truth, est, 'x'), errors(truth, est, 'y'))
    pos_err = pos_err[np.isfinite(pos_err)]
    position_rmse = float(np.sqrt(np.mean(pos_err ** 2))) if pos_err.size else math.nan
    if not pos_err.size:
        nc['position RMSE'] = reason_no_errors
    exyt = np.column_stack([errors(truth, est, name) for name in ('x', 'y', 'theta')])
    with np.errstate(all='ignore'):
        nees_values = nees(exyt, covs)
    finite = np.isfinite(nees_values)
    if finite.any():
        nees_mean = float(np.mean(nees_values[finite]))
        nees_bounds = chi2_interval(3, int(finite.sum()))
    else:
        nees_mean, nees_bounds = math.nan, (math.nan, math.nan)
        nc['NEES'] = (reason_no_errors if not pos_err.size else
                      f'no {label} sample has an invertible, finite (x, y, θ) covariance')
    # Scheduler and cameras.
    sched = schedule(contents)
    last_frame = camera_last_frames(contents)
    failed = scheduler_failures(contents)
    without_frames = [cid for cid in site.camera_ids if last_frame and cid not in last_frame]
    if not sched:
        no_sched = f'no {ACTIVE} messages in the bag'
        nc['coverage'] = nc['mean awake cameras'] = nc['schedule changes'] = no_sched
    if not last_frame:
        notes.append('no camera frames (/camera_NN/blobs) in the bag: every awake camera '
                     'counts for the coverage, dead cameras cannot be told')
    else:
        ever_awake = frozenset().union(*(ids for _, ids in sched)) if sched else frozenset()
        dead = [cid for cid in without_frames if cid in ever_awake]
        if dead:
            notes.append('cameras awake in the schedule but without a single frame in the '
                         f'bag (dead?): {", ".join(map(str, dead))}; not counted for the '
                         'coverage')
    if failed:
        bag_start = contents.messages[0].t_ns * 1e-9 if contents.messages else 0.0
        notes.append('cameras the scheduler marked failed: ' + ', '.join(
            f'{cid} (first {t - bag_start:.1f} s into the bag)'
            for cid, t in sorted(failed.items())))
    coverage = mean_awake = math.nan
    if sched and n:
        awake = awake_at(sched, est.t, site.camera_ids)
        mean_awake = float(np.mean([len(a) for a in awake]))
        if has_truth:
            covered = []
            for i, ids in enumerate(awake):
                if not (math.isfinite(truth.x[i]) and math.isfinite(truth.theta[i])):
                    continue
                pts = site.markers.world_points(truth.x[i], truth.y[i], site.route.height,
                                                truth.theta[i])
                seeing = sum(1 for cam in site.cameras if cam.camera_id in ids
                             and (not last_frame or est.t[i] <= last_frame.get(
                                 cam.camera_id, -math.inf) + FRAME_TIMEOUT_S)
                             and cam.sees(pts).all())
                covered.append(seeing >= 2)
            if covered:
                coverage = float(np.mean(covered))
            else:
                nc['coverage'] = 'no finite ground truth in the window'
        else:
            nc['coverage'] = f'needs the ground truth; {fatal}'
    elif sched:
        nc['coverage'] = nc['mean awake cameras'] = fatal or window
    latency = contents.derived('latency', lambda: latencies(contents))
    if 'capture_to_markers_mean' not in latency:
        nc['latency capture → markers'] = f'no {MEASURED} messages in the bag'
    if 'capture_to_odom_mean' not in latency:
        nc['latency capture → odom'] = (f'no {MEASURED} messages in the bag'
                                        if 'capture_to_markers_mean' not in latency
                                        else f'no {ODOM} message after a {MEASURED}')
    if 'odom_stamp_to_receipt_mean' not in latency:
        nc['latency odom stamp → receipt'] = f'no {ODOM} messages in the bag'
    counts = {topic: len(contents.by_topic(topic)) for topic in sorted(contents.topics)}
    max_gap = float(np.max(np.diff(est.t))) if n >= 2 else math.nan
    if n < 2:
        nc['largest odometry gap'] = reason_no_errors
    hidden_intervals = marker_blackouts(contents)
    gap_outside = math.nan
    if n >= 2:
        starts, ends = est.t[:-1], est.t[1:]
        keep = np.ones(n - 1, dtype=bool)
        for hidden_t, shown_t in hidden_intervals:
            keep &= ~((ends >= hidden_t) & (starts <= shown_t + BLACKOUT_RECOVERY_S))
        gap_outside = float(np.max(ends[keep] - starts[keep])) if keep.any() else math.nan
    blackouts = []
    for hidden_t, shown_t in hidden_intervals:
        after = fix_back_after(truth_all, est_all, shown_t) if has_truth else math.nan
        blackouts.append({'hidden_s': hidden_t - start if math.isfinite(start) else math.nan,
                          'duration_s': shown_t - hidden_t, 'fix_back_after_s': after,
                          'shown_at_s': shown_t})
    report = RunReport(
        bag=str(contents.path), truncated=contents.truncated, problem=contents.problem,
        duration_s=float(est.t[-1] - est.t[0]) if n else 0.0, samples=n,
        metrics=metrics, position_rmse_m=position_rmse, nees_mean=nees_mean,
        nees_bounds=nees_bounds, coverage_fraction=coverage, mean_awake=mean_awake,
        switches=max(0, len(sched) - 1) if sched else None, latency_ms=latency,
        counts=counts, not_computed=nc, notes=notes, fatal=fatal, label=label,
        cameras_without_frames=without_frames, cameras_failed=failed,
        max_odom_gap_s=max_gap, max_odom_gap_outside_blackouts_s=gap_outside,
        blackouts=blackouts,
        splits=[str(path) for path in contents.splits])
    return report, truth, est, sched


def goal_results(report: RunReport) -> list[GoalResult]:
    """(goal, measured, bound, met, reason) for every accuracy goal; ``met`` is None (not
    evaluated) when its quantity could not be computed or the window holds fewer than
    ``GOAL_MIN_SAMPLES`` samples.
    """
    rows = _goal_rows(report)
    if 0 < report.samples < GOAL_MIN_SAMPLES:
        reason = (f'only {report.samples} samples in the evaluation window (a verdict '
                  f'needs {GOAL_MIN_SAMPLES})')
        rows = [g if g.met is None else g._replace(met=None, reason=reason) for g in rows]
    return rows


def _goal_rows(report: RunReport) -> list[GoalResult]:
    rows = []
    for name, bound in GOAL_RELATIVE_ERROR_PCT.items():
        m = report.metrics[name]
        value = m.amplitude_relative_pct
        goal = f'mean relative error {name} < {bound} %'
        if finite_number(value):
            rows.append(GoalResult(goal, value, bound, bool(value < bound)))
        else:
            rows.append(GoalResult(goal, math.nan, bound, None, m.not_computed.get(
                'amplitude_relative_pct', 'not computed')))
    for name in SIGNALS:
        m = report.metrics[name]
        goal = f'ANOVA {name}: F < F critical'
        passes = m.anova_passes
        rows.append(GoalResult(goal, m.anova_f, m.anova_f_critical, passes,
                               m.not_computed.get('anova', 'not computed')
                               if passes is None else ''))
    value = report.position_rmse_m * 1000.0
    bound = GOAL_POSITION_RMSE_M * 1000.0
    if finite_number(value):
        rows.append(GoalResult('position RMSE <= 5 mm', value, bound, bool(value <= bound)))
    else:
        rows.append(GoalResult('position RMSE <= 5 mm', math.nan, bound, None,
                               report.not_computed.get('position RMSE', 'not computed')))
    # a run whose odometry stopped must not pass on the samples that are left
    value = report.max_odom_gap_outside_blackouts_s * 1000.0
    bound = GOAL_MAX_ODOM_GAP_S * 1000.0
    goal = f'largest odometry gap <= {bound:.0f} ms (outside blackouts)'
    if report.fatal:
        rows.append(GoalResult(goal, math.nan, bound, None, report.fatal))
    elif finite_number(value):
        rows.append(GoalResult(goal, value, bound, bool(value <= bound)))
    else:
        rows.append(GoalResult(goal, math.nan, bound, None, report.not_computed.get(
            'largest odometry gap', 'fewer than two odometry samples outside blackouts')))
    return rows
