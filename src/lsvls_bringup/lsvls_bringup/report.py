"""Evaluation report from a recorded bag (the paper's section 4) -- ROS-free.

``python -m lsvls_bringup.report BAG --out DIR`` writes DIR/report.md, report.json and
PNG figures: the camera time schedule (Fig. 6b), truth vs estimate of x, y, theta,
v_x, v_y, w (Fig. 7), relative errors over time (Fig. 8), the trajectory from
above with the camera footprints, and a side-by-side table "paper | this run".
A truncated bag is reported as such and its readable part is evaluated. A bag recorded
in splits (a recorder restarted during the run: BAG_1, BAG_2, ... next to BAG) is read as
one run with its splits (``lsvls_bringup.bag.bag_splits``); the processes the main job
restarted are listed in the report (``RunReport.restarts``).

What cannot be computed (an empty or short evaluation window, no ground truth, no
scheduler data, a near-zero amplitude, non-finite samples) is reported as not computed
with its reason (``RunReport.not_computed``, the report's "Not computed" section, None in
report.json), and the goals it decides are "not evaluated". The command exits with 2 and
a message (after writing what there is) when nothing can be evaluated: no odometry, or no
ground truth overlapping it.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
import json
import math
from pathlib import Path
import sys
from typing import NamedTuple

import numpy as np

from lsvls_bringup.bag import bag_splits, BagContents, BagError, open_bag
from lsvls_bringup.evaluation import (
    all_metrics,
    ANOVA_MIN_SAMPLES,
    chi2_interval,
    errors,
    MIN_AMPLITUDE,
    nees,
    not_computed_metrics,
    PAPER_ANOVA_F,
    PAPER_ANOVA_F_CRITICAL,
    PAPER_MEAN_RELATIVE_ERROR_PCT,
    Series,
    SETTLE_S,
    SignalMetrics,
    SIGNALS,
    UNITS,
)
from lsvls_core.rig import load_site, Site
from lsvls_ros.conversions import quaternion_to_yaw, stamp_to_seconds

GROUND_TRUTH = '/winder/ground_truth'
ODOM = '/winder/odom'
ACTIVE = '/camera_scheduler/active'
#: the triangulated markers: their receipt is the end of the capture -> measurement latency
MEASURED = '/winder/markers'
#: A camera counts for the coverage until this long after its last recorded frame.
FRAME_TIMEOUT_S = 0.5
MARKERS_HIDDEN = '/winder/markers_hidden'
#: After the markers reappear the fix is back once the position error stays below
#: FIX_ERROR_M for FIX_HOLD_S of odometry.
FIX_ERROR_M = 0.010
FIX_HOLD_S = 0.5

#: How the report names the per-signal quantities of ``SignalMetrics.not_computed``.
QUANTITY_NAMES = {'errors': 'errors (RMSE, mean abs, bias)',
                  'amplitude_relative_pct': 'relative error (amplitude-normalised)',
                  'pointwise_relative_pct': 'relative error (pointwise)',
                  'anova': 'ANOVA'}


def _stamp(msg) -> float:
    return stamp_to_seconds(msg.header.stamp)


def _empty_series() -> Series:
    empty = np.zeros(0)
    return Series(empty, empty, empty, empty, empty, empty, empty)


def odometry_series(contents: BagContents, topic: str) -> tuple[Series, np.ndarray]:
    """Series (world-frame velocities) and (N, 3, 3) pose covariances over x, y, yaw.

    Decoded once per bag and topic (the report, the offline presets and replay reuse it).
    Messages that do not decode as nav_msgs/Odometry are skipped and counted
    (``undecodable(contents, topic)``).
    """
    return contents.derived(('odometry', topic), lambda: _decode_odometry(contents, topic))


def undecodable(contents: BagContents, topic: str) -> int:
    """Messages of ``topic`` that ``odometry_series`` or ``schedule`` could not decode."""
    return contents.derived(('undecodable', topic), lambda: 0)


def _decode_odometry(contents: BagContents, topic: str) -> tuple[Series, np.ndarray]:
    rows, covs = [], []
    bad = 0
    for msg in contents.by_topic(topic):
        try:
            odom = msg.decode()
            yaw = quaternion_to_yaw(odom.pose.pose.orientation)
            c, s = math.cos(yaw), math.sin(yaw)
            bx, by = odom.twist.twist.linear.x, odom.twist.twist.linear.y
            row = (_stamp(odom), odom.pose.pose.position.x, odom.pose.pose.position.y, yaw,
                   c * bx - s * by, s * bx + c * by, odom.twist.twist.angular.z)
            cov = np.asarray(odom.pose.covariance, dtype=float).reshape(6, 6)
        except Exception:  # noqa: BLE001 - a damaged or foreign message is skipped, counted
            bad += 1
            continue
        rows.append(row)
        covs.append(cov[np.ix_([0, 1, 5], [0, 1, 5])])
    contents.derived(('undecodable', topic), lambda: bad)
    if not rows:
        return _empty_series(), np.zeros((0, 3, 3))
    data = np.array(rows, dtype=float)
    order = np.argsort(data[:, 0], kind='stable')
    data = data[order]
    _, unique = np.unique(data[:, 0], return_index=True)
    data = data[unique]
    covs = np.array(covs)[order][unique]
    return Series(*data.T), covs


def _scheduler_messages(contents: BagContents) -> list[tuple[float, dict[str, str]]]:
    """(receive time s, key -> value) of every /camera_scheduler/active status."""
    def decode() -> list[tuple[float, dict[str, str]]]:
        out, bad = [], 0
        for msg in contents.by_topic(ACTIVE):
            try:
                statuses = [{kv.key: kv.value for kv in status.values}
                            for status in msg.decode().status]
            except Exception:  # noqa: BLE001 - a damaged message is skipped, counted
                bad += 1
                continue
            out += [(msg.t_ns * 1e-9, values) for values in statuses]
        contents.derived(('undecodable', ACTIVE), lambda: bad)
        return out
    return contents.derived('scheduler', decode)


def _ids(text: str) -> frozenset[int]:
    out = set()
    for value in text.split(','):
        try:
            out.add(int(value))
        except ValueError:
            continue
    return frozenset(out)


def schedule(contents: BagContents) -> list[tuple[float, frozenset[int]]]:
    """(receive time s, awake camera ids) from /camera_scheduler/active."""
    return [(t, _ids(values.get('awake', ''))) for t, values in _scheduler_messages(contents)]


def scheduler_failures(contents: BagContents) -> dict[int, float]:
    """Camera id -> receive time (s) of the first status in which the scheduler marked it
    failed.
    """
    out: dict[int, float] = {}
    for t, values in _scheduler_messages(contents):
        for key, value in values.items():
            if key.startswith('camera_') and value == 'failed':
                try:
                    out.setdefault(int(key[len('camera_'):]), t)
                except ValueError:
                    continue
    return out


def camera_last_frames(contents: BagContents) -> dict[int, float]:
    """Camera id -> receive time (s) of its last /camera_NN/blobs message (cameras with
    frames only).
    """
    out = {}
    for topic in contents.topics:
        parts = topic.strip('/').split('/')
        if len(parts) != 2 or parts[1] != 'blobs' or not parts[0].startswith('camera_'):
            continue
        try:
            cid = int(parts[0][len('camera_'):])
        except ValueError:
            continue
        frames = contents.by_topic(topic)
        if frames:
            out[cid] = frames[-1].t_ns * 1e-9
    return out


def awake_at(sched: list[tuple[float, frozenset[int]]], t: np.ndarray,
             all_ids: tuple[int, ...]) -> list[frozenset[int]]:
    """The awake set in force at each time (all cameras before the first message)."""
    times = np.array([s[0] for s in sched]) if sched else np.zeros(0)
    out = []
    for ti in t:
        k = int(np.searchsorted(times, ti, side='right')) - 1
        out.append(sched[k][1] if k >= 0 else frozenset(all_ids))
    return out


def _finite(value) -> bool:
    return isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value)


def _num(value, spec: str = '.3g', suffix: str = '') -> str:
    """``value`` formatted, or 'n/a' when it is None or not finite."""
    return f'{value:{spec}}{suffix}' if _finite(value) else 'n/a'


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


def latencies(contents: BagContents) -> dict[str, float]:
    """Latencies (ms) of the recorded run: capture -> /winder/markers receipt, capture
    -> the newest set an arriving /winder/odom can hold, odom stamp -> receipt. They depend
    on the bag only (``evaluate_series`` caches them per bag). Undecodable messages and
    non-finite stamps are left out.
    """
    def stamps(msgs) -> tuple[np.ndarray, np.ndarray]:
        rx, st = [], []
        for m in msgs:
            try:
                st.append(_stamp(m.decode()))
            except Exception:  # noqa: BLE001 - a damaged message is skipped
                continue
            rx.append(m.t_ns * 1e-9)
        rx, st = np.array(rx, dtype=float), np.array(st, dtype=float)
        ok = np.isfinite(st)
        return rx[ok], st[ok]

    latency = {}
    pose_rx, pose_stamp = stamps(contents.by_topic(MEASURED))
    odoms = contents.by_topic(ODOM)
    if pose_rx.size:
        lat = pose_rx - pose_stamp
        latency['capture_to_markers_mean'] = float(lat.mean() * 1e3)
        latency['capture_to_markers_p95'] = float(np.percentile(lat, 95) * 1e3)
        if odoms:
            # age of the newest capture an odometry message can contain when it arrives:
            # its receipt minus the newest set epoch whose pose had arrived before it
            order = np.argsort(pose_rx, kind='stable')
            newest = np.maximum.accumulate(pose_stamp[order])
            odom_rx = np.array([m.t_ns * 1e-9 for m in odoms])
            k = np.searchsorted(pose_rx[order], odom_rx, side='right') - 1
            age = odom_rx[k >= 0] - newest[k[k >= 0]]
            if age.size:
                latency['capture_to_odom_mean'] = float(age.mean() * 1e3)
                latency['capture_to_odom_p95'] = float(np.percentile(age, 95) * 1e3)
    odom_rx, odom_stamp = stamps(odoms[::10])
    if odom_rx.size:
        latency['odom_stamp_to_receipt_mean'] = float((odom_rx - odom_stamp).mean() * 1e3)
    return latency


def marker_blackouts(contents: BagContents) -> list[tuple[float, float]]:
    """(hidden from, shown again at) receive times (s) of the simulator's marker blackouts
    (/winder/markers_hidden); a blackout still on at the end of the bag ends at inf.
    """
    out: list[tuple[float, float]] = []
    since = None
    for m in contents.by_topic(MARKERS_HIDDEN):
        try:
            hidden = bool(m.decode().data)
        except Exception:  # noqa: BLE001 - a damaged message is skipped
            continue
        t = m.t_ns * 1e-9
        if hidden and since is None:
            since = t
        elif not hidden and since is not None:
            out.append((since, t))
            since = None
    if since is not None:
        out.append((since, math.inf))
    return out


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


# ------------------------------------------------------------------ figures
def _save(fig, out: Path, name: str) -> str:
    """Write ``fig`` as out/name (PNG, 110 dpi), close it, return ``name``."""
    import matplotlib.pyplot as plt
    fig.tight_layout()
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    return name


def _fig7(plt, site: Site, truth: Series, est: Series, sched: list):
    if not est.t.size:
        return 'no samples in the evaluation window'
    t = est.t - est.t[0]
    fig, axes = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    for ax, name in zip(axes.T.ravel(), SIGNALS):
        ax.plot(t, truth.signal(name), 'k-', lw=1.2, label='truth')
        ax.plot(t, est.signal(name), '--', color='purple', lw=1.0, label='estimate')
        ax.set_ylabel(f'{name} [{UNITS[name]}]')
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc='upper right')
    for ax in axes[-1]:
        ax.set_xlabel('time [s]')
    no_truth = '' if np.isfinite(truth.x).any() else ' -- no ground truth'
    fig.suptitle(f'Truth vs estimate (paper Fig. 7){no_truth}')
    return fig


def _fig8(plt, site: Site, truth: Series, est: Series, sched: list):
    if not est.t.size:
        return 'no samples in the evaluation window'
    if not np.isfinite(truth.x).any():
        return 'no ground truth in the evaluation window'
    t = est.t - est.t[0]
    fig, axes = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    for ax, name in zip(axes.T.ravel(), SIGNALS):
        true = truth.signal(name)
        finite = np.isfinite(true)
        peak = float(np.max(np.abs(true[finite]))) if finite.any() else math.nan
        floor = MIN_AMPLITUDE[name]
        if _finite(peak) and peak >= floor and peak > 0.0:
            ax.plot(t, 100.0 * np.abs(errors(truth, est, name)) / peak, lw=0.8)
        else:
            ax.text(0.5, 0.5, f'n/a: amplitude {_num(peak)} {UNITS[name]} below the '
                    f'{floor:g} {UNITS[name]} floor', transform=ax.transAxes, ha='center',
                    va='center')
        ax.set_ylabel(f'|e| / peak |{name}| [%]')
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel('time [s]')
    fig.suptitle('Relative errors over time (paper Fig. 8, amplitude-normalised)')
    return fig


def _fig6b(plt, site: Site, truth: Series, est: Series, sched: list):
    if not sched:
        return f'no {ACTIVE} messages in the bag'
    fig, ax = plt.subplots(figsize=(11, 5))
    t_ref = est.t[0] if est.t.size else sched[0][0]
    ends = [s[0] for s in sched[1:]] + [max(est.t[-1] if est.t.size else sched[-1][0],
                                            sched[-1][0])]
    for (start, ids), end in zip(sched, ends):
        for cam in ids:
            ax.barh(cam, end - start, left=start - t_ref, height=0.7, color='tab:blue')
    ax.set_yticks(list(site.camera_ids))
    ax.set_xlabel('time [s]')
    ax.set_ylabel('camera')
    ax.set_title('Awake cameras over time (paper Fig. 6b)')
    ax.grid(alpha=0.3, axis='x')
    return fig


def _top_view(plt, site: Site, truth: Series, est: Series, sched: list):
    fig, ax = plt.subplots(figsize=(7.5, 7.5))
    for cam in site.cameras:
        fp = cam.footprint(site.route.height)
        ring = np.vstack([fp, fp[:1]])
        ax.plot(ring[:, 0], ring[:, 1], '-', lw=0.6,
                color='tab:orange' if cam.camera_id % 2 else 'tab:green')
        ax.text(cam.position[0], cam.position[1], str(cam.camera_id), fontsize=7)
    ax.plot(truth.x, truth.y, 'k-', lw=1.2, label='truth')
    ax.plot(est.x, est.y, '--', color='purple', lw=1.0, label='estimate')
    ax.set_aspect('equal')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.legend()
    ax.set_title('Trajectory from above; camera footprints on the marker plane')
    return fig


FIGURES = (('fig7_truth_vs_estimate.png', _fig7), ('fig8_relative_errors.png', _fig8),
           ('fig6b_camera_schedule.png', _fig6b), ('top_view.png', _top_view))


def _figures(out: Path, site: Site, truth: Series, est: Series, sched: list
             ) -> tuple[list[str], dict[str, str]]:
    """Write the figures that can be drawn: (names written, name -> why not)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    names, skipped = [], {}
    for name, draw in FIGURES:
        try:
            fig = draw(plt, site, truth, est, sched)
            if isinstance(fig, str):
                skipped[name] = fig
            else:
                names.append(_save(fig, out, name))
        except Exception as exc:  # noqa: BLE001 - a figure must not stop the report
            plt.close('all')
            skipped[name] = f'drawing it failed ({type(exc).__name__}: {exc})'
    return names, skipped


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
        if _finite(value):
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
    if _finite(value):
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
    elif _finite(value):
        rows.append(GoalResult(goal, value, bound, bool(value <= bound)))
    else:
        rows.append(GoalResult(goal, math.nan, bound, None, report.not_computed.get(
            'largest odometry gap', 'fewer than two odometry samples outside blackouts')))
    return rows


def goals_table(report: RunReport) -> str:
    """Markdown table of the goals: measured, bound, met, missed by how much, or not
    evaluated (and why).
    """
    lines = ['| goal | measured | bound | verdict |', '|---|---|---|---|']
    for g in goal_results(report):
        if g.met is None:
            verdict = f'not evaluated ({g.reason})'
        else:
            verdict = 'met' if g.met else f'MISSED by {g.measured - g.bound:.3g}'
        lines.append(f'| {g.goal} | {_num(g.measured, ".4g")} | {_num(g.bound, ".4g")} | '
                     f'{verdict} |')
    return '\n'.join(lines)


def _anova_verdict(m: SignalMetrics) -> str:
    passes = m.anova_passes
    return 'not computed' if passes is None else 'pass' if passes else 'FAIL'


def comparison_table(report: RunReport, label: str = 'this run') -> str:
    """Markdown table 'paper | this run' for every number the paper gives ('n/a' where not
    computed).
    """
    lines = [f'| quantity | paper | {label} |', '|---|---|---|']
    for name in SIGNALS:
        m = report.metrics[name]
        lines.append(f'| mean relative error {name} (amplitude-normalised) | '
                     f'{PAPER_MEAN_RELATIVE_ERROR_PCT[name]:.2f} % | '
                     f'{_num(m.amplitude_relative_pct, ".3f", " %")} |')
    for name in SIGNALS:
        m = report.metrics[name]
        lines.append(f'| mean relative error {name} (pointwise, paper form) | '
                     f'{PAPER_MEAN_RELATIVE_ERROR_PCT[name]:.2f} % | '
                     f'{_num(m.pointwise_relative_pct, ".3f", " %")} |')
    for name in SIGNALS:
        m = report.metrics[name]
        paper_verdict = 'pass' if PAPER_ANOVA_F[name] < PAPER_ANOVA_F_CRITICAL else 'FAIL'
        if m.anova_passes is None:
            ours = 'n/a (not computed)'
        else:
            ours = (f'{m.anova_f:.3g} ({m.anova_f_critical:.2f}) {_anova_verdict(m)}; all '
                    f'{report.samples} samples: {_num(m.anova_f_all_samples)} '
                    f'({_num(m.anova_f_critical_all_samples, ".2f")})')
        lines.append(f'| ANOVA F {name} (critical) | {PAPER_ANOVA_F[name]:.3g} '
                     f'({PAPER_ANOVA_F_CRITICAL}) {paper_verdict} | {ours} |')
    lines.append('| lap period | 17.94 s | route parameter |')
    lines.append(f'| mean awake cameras | ≈2.7 of 16 (Fig. 6b) | '
                 f'{_num(report.mean_awake, ".2f")} |')
    return '\n'.join(lines)


def _not_computed_lines(not_computed: dict[str, str]) -> list[str]:
    """'* quantities — not computed: reason', one line per distinct reason; the per-signal
    quantities shortened when a reason holds for all of a signal's or of every signal.
    """
    by_reason: dict[str, list[str]] = {}
    for quantity, reason in not_computed.items():
        by_reason.setdefault(reason, []).append(quantity)
    lines = []
    kinds = tuple(QUANTITY_NAMES.values())
    for reason, quantities in by_reason.items():
        have = set(quantities)
        full = {f'{s} {k}' for s in SIGNALS for k in kinds}
        if full <= have:
            short = ['every error statistic, relative error and ANOVA of '
                     + ', '.join(SIGNALS)]
            have -= full
        else:
            short = []
            for s_name in SIGNALS:
                mine = {f'{s_name} {k}' for k in kinds}
                if mine <= have:
                    short.append(f'every statistic of {s_name}')
                    have -= mine
            for k in kinds:
                every = {f'{s_name} {k}' for s_name in SIGNALS}
                if every <= have:
                    short.append(f'{k} of every signal')
                    have -= every
        short += [q for q in quantities if q in have]
        lines.append(f'* {", ".join(short)} — not computed: {reason}')
    return lines


def offline_presets_section(contents: BagContents, site: Site) -> str:
    """Markdown: the paper and the tuned EKF presets on the recorded /winder/markers.

    Both filters see exactly the measurements the live filter saw (the EKF core run
    offline, ``lsvls_bringup.offline``); estimates are the filtered states at the
    measurement epochs. A live second filter is also possible (graph ``paper_ekf``,
    topic /winder/odom_paper) and is reported when present. What cannot be evaluated is
    said so; this never raises for the bag's contents.
    """
    from lsvls_bringup.offline import run_ekf_on_markers
    from lsvls_core.paths import params_dir

    lines = []
    if contents.by_topic('/winder/markers'):
        lines += ["## The paper's and the tuned EKF presets on the same measurements", '',
                  'The EKF core re-run offline over the recorded /winder/markers '
                  '(`python -m lsvls_bringup.offline BAG --source markers --preset '
                  'paper|tuned`); estimates are the filtered states at the measurement '
                  'epochs.', '']
        reports = {}
        for preset in ('paper', 'tuned'):
            try:
                result = run_ekf_on_markers(contents, site, preset, params_dir())
                reports[preset], *_ = evaluate_series(contents, site, result.estimate,
                                                      result.covariances, label=preset)
            except Exception as exc:  # noqa: BLE001 - one preset must not stop the report
                lines.append(f'* {preset}: not evaluated ({exc})')
        if len(reports) == 2:
            paper, tuned = reports['paper'], reports['tuned']
            lines += ['| quantity | paper (publication) | paper preset, this run | '
                      'tuned preset, this run |', '|---|---|---|---|']
            for name in SIGNALS:
                lines.append(f'| mean relative error {name} (amplitude-normalised) | '
                             f'{PAPER_MEAN_RELATIVE_ERROR_PCT[name]:.2f} % | '
                             f'{_num(paper.metrics[name].amplitude_relative_pct, ".3f", " %")}'
                             f' | {_num(tuned.metrics[name].amplitude_relative_pct, ".3f", " %")}'
                             ' |')
            for name in SIGNALS:
                lines.append(f'| RMSE {name} [{UNITS[name]}] | – | '
                             f'{_num(paper.metrics[name].rmse, ".4g")} | '
                             f'{_num(tuned.metrics[name].rmse, ".4g")} |')
            for name in SIGNALS:
                p_m, t_m = paper.metrics[name], tuned.metrics[name]
                lines.append(f'| ANOVA F {name} (critical {_num(t_m.anova_f_critical, ".2f")})'
                             f' | {PAPER_ANOVA_F[name]:.3g} | {_num(p_m.anova_f)} | '
                             f'{_num(t_m.anova_f)} |')
            lines.append(f'| position RMSE (xy) | – | '
                         f'{_num(1000 * paper.position_rmse_m, ".2f", " mm")} | '
                         f'{_num(1000 * tuned.position_rmse_m, ".2f", " mm")} |')
            lines.append(f'| NEES (x, y, θ), mean | – | {_num(paper.nees_mean, ".2f")} | '
                         f'{_num(tuned.nees_mean, ".2f")} |')
            lines += ['', 'Goals checked on the paper preset:', '', goals_table(paper)]
            for preset, rep in reports.items():
                if rep.not_computed:
                    lines += ['', f'Not computed for the {preset} preset:', '']
                    lines += _not_computed_lines(rep.not_computed)
    if contents.by_topic('/winder/odom_paper'):
        lines += ['', '### Live paper-preset filter (/winder/odom_paper)', '']
        try:
            live, *_ = evaluate(contents, site, odom_topic='/winder/odom_paper')
            lines.append(comparison_table(live, 'paper preset, live'))
        except Exception as exc:  # noqa: BLE001 - the live filter must not stop the report
            lines.append(f'Not evaluated ({exc}).')
    return '\n'.join(lines)


def write_report(report: RunReport, truth: Series, est: Series, sched: list, site: Site,
                 out: Path, extra_sections: str = '') -> Path:
    """Write figures, report.md and report.json into ``out``; returns report.md's path.

    Figures that cannot be drawn are left out and listed as not computed (``report`` gets
    them in ``figures`` and ``not_computed``).
    """
    out.mkdir(parents=True, exist_ok=True)
    figures, skipped = _figures(out, site, truth, est, sched)
    report.figures = figures
    for name, reason in skipped.items():
        report.not_computed[f'figure {name}'] = reason
    md = ['# LSVLS evaluation report', '']
    md.append(f'Bag: `{report.bag}`'
              + (f' and {len(report.splits) - 1} split(s) '
                 + ', '.join(f'`{Path(p).name}`' for p in report.splits[1:])
                 + ' (a restarted recorder), read as one run' if len(report.splits) > 1
                 else '')
              + f'; {report.samples} samples of {report.label} over '
              f'{report.duration_s:.1f} s in the evaluation window'
              + (' (nothing evaluated).' if report.fatal else '.'))
    if report.fatal:
        md += ['', f'**Nothing could be evaluated**: {report.fatal}. The report states what '
               'the bag holds.']
    if report.truncated:
        md += ['', f'**Truncated bag**: {report.problem}. The readable part is evaluated.']
    not_evaluated = report.goals_not_evaluated
    if not_evaluated:
        md += ['', f'**Goals not evaluated**: {len(not_evaluated)} of {len(report.goals)} '
               '(see the goals table and "Not computed").']
    if report.restarts:
        md += ['', '## Process restarts', '',
               '| process | exit code | died at (s) | ran (s) | restarted at (s) | outcome |',
               '|---|---|---|---|---|---|']
        for r in report.restarts:
            back = r.get('restarted_at_s')
            md.append(f'| {r["process"]} | {r["exit_code"]} | {r["died_at_s"]:.1f} | '
                      f'{r["ran_s"]:.1f} | {"-" if back is None else f"{back:.1f}"} | '
                      f'{r["reason"]} |')
        md += ['', 'Times are wall-clock seconds since the main job started the graph.']
    if report.notes:
        md += ['', '## Notes', ''] + [f'* {note}' for note in report.notes]
    if report.not_computed:
        md += ['', '## Not computed', ''] + _not_computed_lines(report.not_computed)
    md += ['', '## Paper vs this run', '', comparison_table(report), '',
           '## Accuracy goals', '', goals_table(report), '',
           '## Errors (estimate − truth at the odometry stamps)', '',
           '| signal | RMSE | mean abs | bias | rel. (amplitude) | rel. (pointwise) | '
           'skipped near 0 |', '|---|---|---|---|---|---|---|']
    for name in SIGNALS:
        m = report.metrics[name]
        md.append(f'| {name} | {_num(m.rmse, ".4g", " " + UNITS[name])} | '
                  f'{_num(m.mean_abs_error, ".4g")} | {_num(m.bias, "+.3g")} | '
                  f'{_num(m.amplitude_relative_pct, ".3f", " %")} | '
                  f'{_num(m.pointwise_relative_pct, ".3f", " %")} | '
                  f'{_num(100 * m.pointwise_skipped_fraction, ".1f", " %")} |')
    lo, hi = report.nees_bounds
    switches = report.switches if report.switches is not None else 'n/a'
    md += ['', f'* Position RMSE (xy): {_num(1000 * report.position_rmse_m, ".2f", " mm")}',
           f'* NEES over (x, y, θ): mean {_num(report.nees_mean, ".2f")} (3 dof; χ² 95 % band '
           f'of the mean of independent samples [{_num(lo, ".2f")}, {_num(hi, ".2f")}] — '
           'consecutive 100 Hz samples are correlated, so read it as a consistency indicator)',
           f'* Coverage (≥ 2 awake cameras see all three markers): '
           f'{_num(100 * report.coverage_fraction, ".2f", " %")} of odometry samples',
           f'* Mean awake cameras: {_num(report.mean_awake, ".2f")} of {len(site.cameras)}; '
           f'schedule changes: {switches}']
    for key, value in report.latency_ms.items():
        md.append(f'* Latency {key.replace("_", " ")}: {value:.1f} ms')
    md.append(f'* Largest gap between odometry samples in the window: '
              f'{_num(1000 * report.max_odom_gap_s, ".0f", " ms")}')
    for b in report.blackouts:
        back = b['fix_back_after_s']
        md.append(f'* Markers hidden {b["hidden_s"]:.1f} s after the start for '
                  f'{b["duration_s"]:.2f} s: fix back (position error < '
                  f'{1000 * FIX_ERROR_M:.0f} mm for {FIX_HOLD_S:g} s) '
                  + (f'{back:.2f} s after they reappeared' if math.isfinite(back)
                     else 'never (or not measurable)'))
    floors = ', '.join(f'{name} {value:g} {UNITS[name]}' for name, value in MIN_AMPLITUDE.items())
    md += ['', '## Definitions', '',
           '* amplitude-normalised relative error = mean |e| / max |truth| × 100 %;',
           '* pointwise relative error = mean |e(t)| / |truth(t)| × 100 %, skipping samples with '
           '|truth(t)| < 5 % of max |truth| (zero crossings);',
           f'* both relative errors are not computed when max |truth| is below the floor '
           f'({floors});',
           '* θ errors wrapped to (−π, π]; velocities in the world frame; samples with a '
           'non-finite value are left out;',
           '* ANOVA: one-way, groups truth and estimate, α = 0.01, critical F(0.99; 1, 2n − 2); '
           "the verdict uses 250 evenly spaced samples (the paper's critical value 6.69 is "
           'F(0.99; 1, 2n − 2) for n ≈ 250), the F of all samples is listed beside it; not '
           f'computed with fewer than {ANOVA_MIN_SAMPLES} samples;',
           '* latency capture → odom: when an odometry message arrives, its receipt time '
           'minus the epoch of the newest frame set whose pose had arrived before it (the '
           'age of the newest camera data it can hold);',
           f'* evaluation starts {SETTLE_S:g} s after the first odometry (the start from rest);',
           '* a goal whose quantity could not be computed, or of a window with fewer than '
           f'{GOAL_MIN_SAMPLES} samples, is "not evaluated", never met.',
           '', '## Figures', '']
    md += [f'![{name}]({name})' for name in figures]
    md += [f'* {name}: not drawn — {reason}' for name, reason in skipped.items()]
    md += ['', '## Messages in the bag', '', '| topic | messages |', '|---|---|']
    md += [f'| `{topic}` | {count} |' for topic, count in report.counts.items()]
    if extra_sections:
        md += ['', extra_sections]
    path = out / 'report.md'
    path.write_text('\n'.join(md) + '\n', encoding='utf-8')
    (out / 'report.json').write_text(json.dumps(report.as_dict(), indent=2, default=str))
    return path


def main(argv: list[str] | None = None) -> int:
    """Command line: evaluate a bag and write the report; 2 when nothing can be evaluated."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('bag', type=Path, nargs='+',
                        help='rosbag2 directory (MCAP); one bag is read with its splits '
                             'BAG_1, BAG_2, ...; several are read as one run')
    parser.add_argument('--out', type=Path, default=Path('out/report'), help='output dir')
    parser.add_argument('--rig', default='', help='rig file (default params/rig.yaml)')
    parser.add_argument('--settle', type=float, default=SETTLE_S,
                        help=f'seconds of odometry skipped at the start (default {SETTLE_S})')
    args = parser.parse_args(argv)
    from lsvls_core.paths import default_rig_file
    try:
        site = load_site(args.rig or default_rig_file())
        bags = bag_splits(args.bag[0]) if len(args.bag) == 1 else args.bag
        contents = open_bag(bags)
    except (BagError, ValueError, OSError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    if contents.truncated:
        print(f'warning: truncated bag {contents.path}: {contents.problem}', file=sys.stderr)
    report, truth, est, sched = evaluate(contents, site, settle_s=args.settle, strict=False)
    path = write_report(report, truth, est, sched, site, args.out)
    print(f'report: {path}')
    if report.fatal:
        print(f'error: cannot evaluate {contents.path}: {report.fatal} (what the bag holds is in '
              f'{path})', file=sys.stderr)
        return 2
    if report.goals_not_evaluated:
        print(f'warning: {len(report.goals_not_evaluated)} goals not evaluated (see "Not '
              f'computed" in {path})', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
