"""Evaluation report from a recorded bag (the paper's section 4) -- ROS-free.

``python -m lsvls_bringup.report BAG --out DIR`` writes DIR/report.md and PNG
figures: the camera time schedule (Fig. 6b), truth vs estimate of x, y, theta,
v_x, v_y, w (Fig. 7), relative errors over time (Fig. 8), the trajectory from
above with the camera footprints, and a side-by-side table "paper | this run".
A truncated bag is reported as such and its readable part is evaluated.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
import json
import math
from pathlib import Path
import sys

import numpy as np

from lsvls_bringup.bag import BagContents, open_bag
from lsvls_bringup.evaluation import (
    all_metrics,
    chi2_interval,
    errors,
    nees,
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
POSE_MEASURED = '/winder/pose_measured'


def _stamp(msg) -> float:
    return stamp_to_seconds(msg.header.stamp)


def odometry_series(contents: BagContents, topic: str) -> tuple[Series, np.ndarray]:
    """Series (world-frame velocities) and (N, 3, 3) pose covariances over x, y, yaw.

    Decoded once per bag and topic (the report, the offline presets and replay reuse it).
    """
    return contents.derived(('odometry', topic), lambda: _decode_odometry(contents, topic))


def _decode_odometry(contents: BagContents, topic: str) -> tuple[Series, np.ndarray]:
    rows, covs = [], []
    for msg in contents.by_topic(topic):
        odom = msg.decode()
        yaw = quaternion_to_yaw(odom.pose.pose.orientation)
        c, s = math.cos(yaw), math.sin(yaw)
        bx, by = odom.twist.twist.linear.x, odom.twist.twist.linear.y
        rows.append((_stamp(odom), odom.pose.pose.position.x, odom.pose.pose.position.y, yaw,
                     c * bx - s * by, s * bx + c * by, odom.twist.twist.angular.z))
        cov = np.asarray(odom.pose.covariance, dtype=float).reshape(6, 6)
        covs.append(cov[np.ix_([0, 1, 5], [0, 1, 5])])
    if not rows:
        empty = np.zeros(0)
        return Series(empty, empty, empty, empty, empty, empty, empty), np.zeros((0, 3, 3))
    data = np.array(rows)
    order = np.argsort(data[:, 0], kind='stable')
    data = data[order]
    _, unique = np.unique(data[:, 0], return_index=True)
    data = data[unique]
    covs = np.array(covs)[order][unique]
    return Series(*data.T), covs


def schedule(contents: BagContents) -> list[tuple[float, frozenset[int]]]:
    """(receive time s, awake camera ids) from /camera_scheduler/active."""
    out = []
    for msg in contents.by_topic(ACTIVE):
        arr = msg.decode()
        for status in arr.status:
            values = {kv.key: kv.value for kv in status.values}
            ids = frozenset(int(v) for v in values.get('awake', '').split(',') if v.strip())
            out.append((msg.t_ns * 1e-9, ids))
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


@dataclass
class RunReport:
    """Everything the report states, for the Markdown and for tests."""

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
    switches: int
    latency_ms: dict[str, float] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict:
        """JSON-friendly dict."""
        out = {k: v for k, v in self.__dict__.items() if k != 'metrics'}
        out['metrics'] = {k: {**m.__dict__, 'anova_passes': m.anova_passes}
                          for k, m in self.metrics.items()}
        return out


def evaluate(contents: BagContents, site: Site, *, settle_s: float = SETTLE_S,
             odom_topic: str = ODOM) -> tuple[RunReport, Series, Series, list]:
    """Compute the report numbers of an odometry topic; skips the first ``settle_s``."""
    est_full, covs = odometry_series(contents, odom_topic)
    return evaluate_series(contents, site, est_full, covs, settle_s=settle_s,
                           label=odom_topic)


def latencies(contents: BagContents) -> dict[str, float]:
    """Latencies (ms) of the recorded run: capture -> /winder/pose_measured receipt, capture
    -> the newest set an arriving /winder/odom can hold, odom stamp -> receipt. They depend
    on the bag only (``evaluate_series`` caches them per bag).
    """
    latency = {}
    poses = contents.by_topic(POSE_MEASURED)
    odoms = contents.by_topic(ODOM)
    if poses:
        pose_rx = np.array([m.t_ns * 1e-9 for m in poses])
        pose_stamp = np.array([_stamp(m.decode()) for m in poses])
        lat = pose_rx - pose_stamp
        latency['capture_to_pose_measured_mean'] = float(lat.mean() * 1e3)
        latency['capture_to_pose_measured_p95'] = float(np.percentile(lat, 95) * 1e3)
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
    if odoms:
        lat = np.array([m.t_ns * 1e-9 - _stamp(m.decode()) for m in odoms[::10]])
        latency['odom_stamp_to_receipt_mean'] = float(lat.mean() * 1e3)
    return latency


def evaluate_series(contents: BagContents, site: Site, est_full: Series, covs: np.ndarray,
                    *, settle_s: float = SETTLE_S, label: str = ''
                    ) -> tuple[RunReport, Series, Series, list]:
    """Report numbers of any estimate series (with (N, 3, 3) x-y-theta covariances)."""
    truth_full, _ = odometry_series(contents, GROUND_TRUTH)
    if truth_full.t.size < 2 or est_full.t.size < 2:
        raise ValueError(f'{contents.path}: needs {GROUND_TRUTH} and {label} data '
                         f'(found {truth_full.t.size} and {est_full.t.size} samples)')
    t0 = max(truth_full.t[0], est_full.t[0]) + settle_s
    t1 = min(truth_full.t[-1], est_full.t[-1])
    keep = (est_full.t >= t0) & (est_full.t <= t1)
    est = est_full.window(t0, t1)
    covs = covs[keep]
    truth = truth_full.interpolate(est.t)
    metrics = all_metrics(truth, est)
    pos_err = np.hypot(errors(truth, est, 'x'), errors(truth, est, 'y'))
    exyt = np.column_stack([errors(truth, est, n) for n in ('x', 'y', 'theta')])
    nees_values = nees(exyt, covs)
    finite = np.isfinite(nees_values)
    sched = schedule(contents)
    awake = awake_at(sched, est.t, site.camera_ids)
    covered = []
    for i, ids in enumerate(awake):
        pts = site.markers.world_points(truth.x[i], truth.y[i], site.route.height,
                                        truth.theta[i])
        seeing = sum(1 for cam in site.cameras if cam.camera_id in ids
                     and cam.sees(pts).all())
        covered.append(seeing >= 2)
    latency = contents.derived('latency', lambda: latencies(contents))
    counts = {topic: len(contents.by_topic(topic)) for topic in sorted(contents.topics)}
    report = RunReport(
        bag=str(contents.path), truncated=contents.truncated, problem=contents.problem,
        duration_s=float(est.t[-1] - est.t[0]) if est.t.size else 0.0, samples=int(est.t.size),
        metrics=metrics, position_rmse_m=float(np.sqrt(np.mean(pos_err ** 2))),
        nees_mean=float(np.nanmean(nees_values)) if finite.any() else math.nan,
        nees_bounds=chi2_interval(3, max(1, int(finite.sum()))),
        coverage_fraction=float(np.mean(covered)) if covered else math.nan,
        mean_awake=float(np.mean([len(a) for a in awake])) if awake else math.nan,
        switches=max(0, len(sched) - 1), latency_ms=latency, counts=counts)
    return report, truth, est, sched


# ------------------------------------------------------------------ figures
def _save(fig, out: Path, name: str) -> str:
    """Write ``fig`` as out/name (PNG, 110 dpi), close it, return ``name``."""
    import matplotlib.pyplot as plt
    fig.tight_layout()
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    return name


def _figures(out: Path, site: Site, truth: Series, est: Series, sched: list) -> list[str]:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    names = []
    t = est.t - est.t[0]
    # Figure 7: truth vs estimate.
    fig, axes = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    for ax, name in zip(axes.T.ravel(), SIGNALS):
        ax.plot(t, truth.signal(name), 'k-', lw=1.2, label='truth')
        ax.plot(t, est.signal(name), '--', color='purple', lw=1.0, label='estimate')
        ax.set_ylabel(f'{name} [{UNITS[name]}]')
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc='upper right')
    for ax in axes[-1]:
        ax.set_xlabel('time [s]')
    fig.suptitle('Truth vs estimate (paper Fig. 7)')
    names.append(_save(fig, out, 'fig7_truth_vs_estimate.png'))
    # Figure 8: relative errors over time (amplitude-normalised).
    fig, axes = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    for ax, name in zip(axes.T.ravel(), SIGNALS):
        peak = np.max(np.abs(truth.signal(name)))
        ax.plot(t, 100.0 * np.abs(errors(truth, est, name)) / peak, lw=0.8)
        ax.set_ylabel(f'|e| / peak |{name}| [%]')
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel('time [s]')
    fig.suptitle('Relative errors over time (paper Fig. 8, amplitude-normalised)')
    names.append(_save(fig, out, 'fig8_relative_errors.png'))
    # Figure 6b: camera time schedule.
    fig, ax = plt.subplots(figsize=(11, 5))
    if sched:
        t_ref = est.t[0]
        ends = [s[0] for s in sched[1:]] + [est.t[-1]]
        for (start, ids), end in zip(sched, ends):
            for cam in ids:
                ax.barh(cam, end - start, left=start - t_ref, height=0.7, color='tab:blue')
    ax.set_yticks(list(site.camera_ids))
    ax.set_xlabel('time [s]')
    ax.set_ylabel('camera')
    ax.set_title('Awake cameras over time (paper Fig. 6b)')
    ax.grid(alpha=0.3, axis='x')
    names.append(_save(fig, out, 'fig6b_camera_schedule.png'))
    # Top view with footprints.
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
    names.append(_save(fig, out, 'top_view.png'))
    return names


#: Accuracy goals of the default scenario (amplitude-normalised mean relative errors, %).
GOAL_RELATIVE_ERROR_PCT = {'x': 0.5, 'y': 0.5, 'theta': 0.5, 'v_x': 2.0, 'v_y': 2.0, 'w': 5.0}
GOAL_POSITION_RMSE_M = 0.005


def goal_results(report: RunReport) -> list[tuple[str, float, float, bool]]:
    """(goal, measured, bound, met) for every accuracy goal."""
    rows = []
    for name, bound in GOAL_RELATIVE_ERROR_PCT.items():
        value = report.metrics[name].amplitude_relative_pct
        rows.append((f'mean relative error {name} < {bound} %', value, bound, value < bound))
    for name in SIGNALS:
        m = report.metrics[name]
        rows.append((f'ANOVA {name}: F < F critical', m.anova_f, m.anova_f_critical,
                     m.anova_passes))
    rows.append(('position RMSE <= 5 mm', report.position_rmse_m * 1000.0,
                 GOAL_POSITION_RMSE_M * 1000.0, report.position_rmse_m <= GOAL_POSITION_RMSE_M))
    return rows


def goals_table(report: RunReport) -> str:
    """Markdown table of the goals: measured, bound, met or missed by how much."""
    lines = ['| goal | measured | bound | verdict |', '|---|---|---|---|']
    for goal, value, bound, met in goal_results(report):
        verdict = 'met' if met else f'MISSED by {value - bound:.3g}'
        lines.append(f'| {goal} | {value:.4g} | {bound:.4g} | {verdict} |')
    return '\n'.join(lines)


def comparison_table(report: RunReport, label: str = 'this run') -> str:
    """Markdown table 'paper | this run' for every number the paper gives."""
    lines = [f'| quantity | paper | {label} |', '|---|---|---|']
    for name in SIGNALS:
        m = report.metrics[name]
        lines.append(f'| mean relative error {name} (amplitude-normalised) | '
                     f'{PAPER_MEAN_RELATIVE_ERROR_PCT[name]:.2f} % | '
                     f'{m.amplitude_relative_pct:.3f} % |')
    for name in SIGNALS:
        m = report.metrics[name]
        lines.append(f'| mean relative error {name} (pointwise, paper form) | '
                     f'{PAPER_MEAN_RELATIVE_ERROR_PCT[name]:.2f} % | '
                     f'{m.pointwise_relative_pct:.3f} % |')
    for name in SIGNALS:
        m = report.metrics[name]
        verdict = 'pass' if m.anova_passes else 'FAIL'
        paper_verdict = 'pass' if PAPER_ANOVA_F[name] < PAPER_ANOVA_F_CRITICAL else 'FAIL'
        lines.append(f'| ANOVA F {name} (critical) | {PAPER_ANOVA_F[name]:.3g} '
                     f'({PAPER_ANOVA_F_CRITICAL}) {paper_verdict} | {m.anova_f:.3g} '
                     f'({m.anova_f_critical:.2f}) {verdict}; all {report.samples} samples: '
                     f'{m.anova_f_all_samples:.3g} ({m.anova_f_critical_all_samples:.2f}) |')
    lines.append('| lap period | 17.94 s | route parameter |')
    lines.append(f'| mean awake cameras | ≈2.7 of 16 (Fig. 6b) | {report.mean_awake:.2f} |')
    return '\n'.join(lines)


def offline_presets_section(contents: BagContents, site: Site) -> str:
    """Markdown: the paper and the tuned EKF presets on the recorded /winder/markers.

    Both filters see exactly the measurements the live filter saw (the EKF core run
    offline, ``lsvls_bringup.offline``); estimates are the filtered states at the
    measurement epochs. A live second filter is also possible (graph ``paper_ekf``,
    topic /winder/odom_paper) and is reported when present.
    """
    from lsvls_bringup.offline import run_ekf_on_markers
    from lsvls_ros.site import params_dir

    if not contents.by_topic('/winder/markers'):
        return ''
    lines = ["## The paper's and the tuned EKF presets on the same measurements", '',
             'The EKF core re-run offline over the recorded /winder/markers '
             '(`python -m lsvls_bringup.offline BAG --source markers --preset paper|tuned`); '
             'estimates are the filtered states at the measurement epochs.', '']
    reports = {}
    for preset in ('paper', 'tuned'):
        result = run_ekf_on_markers(contents, site, preset, params_dir())
        try:
            reports[preset], *_ = evaluate_series(contents, site, result.estimate,
                                                  result.covariances, label=preset)
        except ValueError as exc:
            lines.append(f'* {preset}: not evaluated ({exc})')
    if len(reports) == 2:
        paper, tuned = reports['paper'], reports['tuned']
        lines += ['| quantity | paper (publication) | paper preset, this run | '
                  'tuned preset, this run |', '|---|---|---|---|']
        for name in SIGNALS:
            lines.append(f'| mean relative error {name} (amplitude-normalised) | '
                         f'{PAPER_MEAN_RELATIVE_ERROR_PCT[name]:.2f} % | '
                         f'{paper.metrics[name].amplitude_relative_pct:.3f} % | '
                         f'{tuned.metrics[name].amplitude_relative_pct:.3f} % |')
        for name in SIGNALS:
            lines.append(f'| RMSE {name} [{UNITS[name]}] | – | '
                         f'{paper.metrics[name].rmse:.4g} | {tuned.metrics[name].rmse:.4g} |')
        for name in SIGNALS:
            p_m, t_m = paper.metrics[name], tuned.metrics[name]
            lines.append(f'| ANOVA F {name} (critical {t_m.anova_f_critical:.2f}) | '
                         f'{PAPER_ANOVA_F[name]:.3g} | {p_m.anova_f:.3g} | {t_m.anova_f:.3g} |')
        lines.append(f'| position RMSE (xy) | – | {1000 * paper.position_rmse_m:.2f} mm | '
                     f'{1000 * tuned.position_rmse_m:.2f} mm |')
        lines.append(f'| NEES (x, y, θ), mean | – | {paper.nees_mean:.2f} | '
                     f'{tuned.nees_mean:.2f} |')
        lines += ['', 'Goals checked on the paper preset:', '', goals_table(paper)]
    if contents.by_topic('/winder/odom_paper'):
        live, *_ = evaluate(contents, site, odom_topic='/winder/odom_paper')
        lines += ['', '### Live paper-preset filter (/winder/odom_paper)', '',
                  comparison_table(live, 'paper preset, live')]
    return '\n'.join(lines)


def write_report(report: RunReport, truth: Series, est: Series, sched: list, site: Site,
                 out: Path, extra_sections: str = '') -> Path:
    """Write figures, report.md and report.json into ``out``; returns report.md's path."""
    out.mkdir(parents=True, exist_ok=True)
    figures = _figures(out, site, truth, est, sched)
    md = ['# LSVLS evaluation report', '']
    md.append(f'Bag: `{report.bag}`; {report.samples} odometry samples over '
              f'{report.duration_s:.1f} s evaluated.')
    if report.truncated:
        md += ['', f'**Truncated bag**: {report.problem}. The readable part is evaluated.']
    md += ['', '## Paper vs this run', '', comparison_table(report), '',
           '## Accuracy goals', '', goals_table(report), '',
           '## Errors (estimate − truth at the odometry stamps)', '',
           '| signal | RMSE | mean abs | bias | rel. (amplitude) | rel. (pointwise) | '
           'skipped near 0 |', '|---|---|---|---|---|---|---|']
    for name in SIGNALS:
        m = report.metrics[name]
        md.append(f'| {name} | {m.rmse:.4g} {UNITS[name]} | {m.mean_abs_error:.4g} | '
                  f'{m.bias:+.3g} | {m.amplitude_relative_pct:.3f} % | '
                  f'{m.pointwise_relative_pct:.3f} % | '
                  f'{100 * m.pointwise_skipped_fraction:.1f} % |')
    lo, hi = report.nees_bounds
    md += ['', f'* Position RMSE (xy): {1000 * report.position_rmse_m:.2f} mm',
           f'* NEES over (x, y, θ): mean {report.nees_mean:.2f} (3 dof; χ² 95 % band of '
           f'the mean of independent samples [{lo:.2f}, {hi:.2f}] — consecutive 100 Hz '
           f'samples are correlated, so read it as a consistency indicator)',
           f'* Coverage (≥ 2 awake cameras see all three markers): '
           f'{100 * report.coverage_fraction:.2f} % of odometry samples',
           f'* Mean awake cameras: {report.mean_awake:.2f} of 16; schedule changes: '
           f'{report.switches}']
    for key, value in report.latency_ms.items():
        md.append(f'* Latency {key.replace("_", " ")}: {value:.1f} ms')
    md += ['', '## Definitions', '',
           '* amplitude-normalised relative error = mean |e| / max |truth| × 100 %;',
           '* pointwise relative error = mean |e(t)| / |truth(t)| × 100 %, skipping samples with '
           '|truth(t)| < 5 % of max |truth| (zero crossings);',
           '* θ errors wrapped to (−π, π]; velocities in the world frame;',
           '* ANOVA: one-way, groups truth and estimate, α = 0.01, critical F(0.99; 1, 2n − 2); '
           "the verdict uses 250 evenly spaced samples (the paper's critical value 6.69 is "
           'F(0.99; 1, 2n − 2) for n ≈ 250), the F of all samples is listed beside it;',
           '* latency capture → odom: when an odometry message arrives, its receipt time '
           'minus the epoch of the newest frame set whose pose had arrived before it (the '
           'age of the newest camera data it can hold);',
           '* evaluation starts 6 s after the first odometry (the start from rest).',
           '', '## Figures', '']
    md += [f'![{name}]({name})' for name in figures]
    md += ['', '## Messages in the bag', '', '| topic | messages |', '|---|---|']
    md += [f'| `{topic}` | {count} |' for topic, count in report.counts.items()]
    if extra_sections:
        md += ['', extra_sections]
    path = out / 'report.md'
    path.write_text('\n'.join(md) + '\n', encoding='utf-8')
    (out / 'report.json').write_text(json.dumps(report.as_dict(), indent=2, default=str))
    return path


def main(argv: list[str] | None = None) -> int:
    """Command line: evaluate a bag and write the report."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('bag', type=Path, help='rosbag2 directory (MCAP)')
    parser.add_argument('--out', type=Path, default=Path('out/report'), help='output dir')
    parser.add_argument('--rig', default='', help='rig file (default params/rig.yaml)')
    parser.add_argument('--settle', type=float, default=SETTLE_S,
                        help=f'seconds of odometry skipped at the start (default {SETTLE_S})')
    args = parser.parse_args(argv)
    from lsvls_ros.site import default_rig_file
    site = load_site(args.rig or default_rig_file())
    contents = open_bag(args.bag)
    if contents.truncated:
        print(f'warning: truncated bag {args.bag}: {contents.problem}', file=sys.stderr)
    try:
        report, truth, est, sched = evaluate(contents, site, settle_s=args.settle)
    except ValueError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    path = write_report(report, truth, est, sched, site, args.out)
    print(f'report: {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
