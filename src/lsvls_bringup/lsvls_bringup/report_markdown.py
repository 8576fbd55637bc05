"""The report's Markdown: the paper-vs-run table, the goals table, the report text and the
offline EKF presets section -- ROS-free.

Numbers are formatted with their units (mm, %, ms, s, the signals' m, rad, m/s, rad/s);
a number that was not computed is written 'n/a' and its reason listed under "Not
computed".
"""

from __future__ import annotations

import math
from pathlib import Path

from lsvls_bringup.bag import BagContents
from lsvls_bringup.evaluation import (
    ANOVA_MIN_SAMPLES,
    MIN_AMPLITUDE,
    PAPER_ANOVA_F,
    PAPER_ANOVA_F_CRITICAL,
    PAPER_MEAN_RELATIVE_ERROR_PCT,
    SETTLE_S,
    SignalMetrics,
    SIGNALS,
    UNITS,
)
from lsvls_bringup.offline import run_ekf_on_markers
from lsvls_bringup.run_evaluation import (
    evaluate,
    evaluate_series,
    finite_number,
    FIX_ERROR_M,
    FIX_HOLD_S,
    GOAL_MIN_SAMPLES,
    goal_results,
    QUANTITY_NAMES,
    RunReport,
)
from lsvls_core.rig import Site


def fmt(value, spec: str = '.3g', suffix: str = '') -> str:
    """``value`` formatted, or 'n/a' when it is None or not finite."""
    return f'{value:{spec}}{suffix}' if finite_number(value) else 'n/a'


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
        lines.append(f'| {g.goal} | {fmt(g.measured, ".4g")} | {fmt(g.bound, ".4g")} | '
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
                     f'{fmt(m.amplitude_relative_pct, ".3f", " %")} |')
    for name in SIGNALS:
        m = report.metrics[name]
        lines.append(f'| mean relative error {name} (pointwise, paper form) | '
                     f'{PAPER_MEAN_RELATIVE_ERROR_PCT[name]:.2f} % | '
                     f'{fmt(m.pointwise_relative_pct, ".3f", " %")} |')
    for name in SIGNALS:
        m = report.metrics[name]
        paper_verdict = 'pass' if PAPER_ANOVA_F[name] < PAPER_ANOVA_F_CRITICAL else 'FAIL'
        if m.anova_passes is None:
            ours = 'n/a (not computed)'
        else:
            ours = (f'{m.anova_f:.3g} ({m.anova_f_critical:.2f}) {_anova_verdict(m)}; all '
                    f'{report.samples} samples: {fmt(m.anova_f_all_samples)} '
                    f'({fmt(m.anova_f_critical_all_samples, ".2f")})')
        lines.append(f'| ANOVA F {name} (critical) | {PAPER_ANOVA_F[name]:.3g} '
                     f'({PAPER_ANOVA_F_CRITICAL}) {paper_verdict} | {ours} |')
    lines.append('| lap period | 17.94 s | route parameter |')
    lines.append(f'| mean awake cameras | ≈2.7 of 16 (Fig. 6b) | '
                 f'{fmt(report.mean_awake, ".2f")} |')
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


def offline_presets_section(contents: BagContents, site: Site, params_dir: Path) -> str:
    """Markdown: the paper and the tuned EKF presets on the recorded /winder/markers.

    Both filters see exactly the measurements the live filter saw (the EKF core run
    offline, ``lsvls_bringup.offline``); estimates are the filtered states at the
    measurement epochs. A live second filter is also possible (graph ``paper_ekf``,
    topic /winder/odom_paper) and is reported when present. What cannot be evaluated is
    said so; this never raises for the bag's contents. ``params_dir`` holds the presets'
    parameter files (``lsvls_core.paths.params_dir()``).
    """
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
                result = run_ekf_on_markers(contents, site, preset, params_dir)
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
                             f'{fmt(paper.metrics[name].amplitude_relative_pct, ".3f", " %")}'
                             f' | {fmt(tuned.metrics[name].amplitude_relative_pct, ".3f", " %")}'
                             ' |')
            for name in SIGNALS:
                lines.append(f'| RMSE {name} [{UNITS[name]}] | – | '
                             f'{fmt(paper.metrics[name].rmse, ".4g")} | '
                             f'{fmt(tuned.metrics[name].rmse, ".4g")} |')
            for name in SIGNALS:
                p_m, t_m = paper.metrics[name], tuned.metrics[name]
                lines.append(f'| ANOVA F {name} (critical {fmt(t_m.anova_f_critical, ".2f")})'
                             f' | {PAPER_ANOVA_F[name]:.3g} | {fmt(p_m.anova_f)} | '
                             f'{fmt(t_m.anova_f)} |')
            lines.append(f'| position RMSE (xy) | – | '
                         f'{fmt(1000 * paper.position_rmse_m, ".2f", " mm")} | '
                         f'{fmt(1000 * tuned.position_rmse_m, ".2f", " mm")} |')
            lines.append(f'| NEES (x, y, θ), mean | – | {fmt(paper.nees_mean, ".2f")} | '
                         f'{fmt(tuned.nees_mean, ".2f")} |')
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


def report_text(report: RunReport, site: Site, skipped_figures: dict[str, str] | None = None,
                extra_sections: str = '') -> str:
    """The text of report.md (ends with a newline): ``report.figures`` are linked, the
    figures that could not be drawn (name -> why) listed, ``extra_sections`` appended.
    """
    figures, skipped = report.figures, skipped_figures or {}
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
        md.append(f'| {name} | {fmt(m.rmse, ".4g", " " + UNITS[name])} | '
                  f'{fmt(m.mean_abs_error, ".4g")} | {fmt(m.bias, "+.3g")} | '
                  f'{fmt(m.amplitude_relative_pct, ".3f", " %")} | '
                  f'{fmt(m.pointwise_relative_pct, ".3f", " %")} | '
                  f'{fmt(100 * m.pointwise_skipped_fraction, ".1f", " %")} |')
    lo, hi = report.nees_bounds
    switches = report.switches if report.switches is not None else 'n/a'
    md += ['', f'* Position RMSE (xy): {fmt(1000 * report.position_rmse_m, ".2f", " mm")}',
           f'* NEES over (x, y, θ): mean {fmt(report.nees_mean, ".2f")} (3 dof; χ² 95 % band '
           f'of the mean of independent samples [{fmt(lo, ".2f")}, {fmt(hi, ".2f")}] — '
           'consecutive 100 Hz samples are correlated, so read it as a consistency indicator)',
           f'* Coverage (≥ 2 awake cameras see all three markers): '
           f'{fmt(100 * report.coverage_fraction, ".2f", " %")} of odometry samples',
           f'* Mean awake cameras: {fmt(report.mean_awake, ".2f")} of {len(site.cameras)}; '
           f'schedule changes: {switches}']
    for key, value in report.latency_ms.items():
        md.append(f'* Latency {key.replace("_", " ")}: {value:.1f} ms')
    md.append(f'* Largest gap between odometry samples in the window: '
              f'{fmt(1000 * report.max_odom_gap_s, ".0f", " ms")}')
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
    return '\n'.join(md) + '\n'
