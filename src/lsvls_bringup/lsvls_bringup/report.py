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

The jobs are in their own modules: ``run_data`` reads the run out of the bag,
``run_evaluation`` computes the numbers and the goals, ``figures`` draws the PNGs and
``report_markdown`` writes the text; this module writes the files and is the command line.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys

from lsvls_bringup.bag import bag_splits, BagError, open_bag
from lsvls_bringup.evaluation import Series, SETTLE_S
from lsvls_bringup.figures import draw_figures
from lsvls_bringup.report_markdown import report_text
from lsvls_bringup.run_evaluation import evaluate, RunReport
from lsvls_core.rig import load_site, Site


def write_report(report: RunReport, truth: Series, est: Series, sched: list, site: Site,
                 out: Path, extra_sections: str = '') -> Path:
    """Write figures, report.md and report.json into ``out``; returns report.md's path.

    Figures that cannot be drawn are left out and listed as not computed (``report`` gets
    them in ``figures`` and ``not_computed``).
    """
    out.mkdir(parents=True, exist_ok=True)
    figures, skipped = draw_figures(out, site, truth, est, sched)
    report.figures = figures
    for name, reason in skipped.items():
        report.not_computed[f'figure {name}'] = reason
    path = out / 'report.md'
    path.write_text(report_text(report, site, skipped, extra_sections), encoding='utf-8')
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
