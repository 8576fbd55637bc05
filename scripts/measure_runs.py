"""Run the main job several times and summarise what docs/results.md reports.

    python scripts/measure_runs.py --runs 5 [--prefix 'taskset -c 0'] [-- MAIN-JOB OPTIONS]

Each run is ``python -m lsvls_bringup.main --quiet --out OUT/run_K ...``; the summary line
of a run gives: exit code, seconds from the start to the first /winder/odom, the accuracy
goals (met / missed / not evaluated), position RMSE, the worst relative errors, the largest
odometry gap in the evaluation window, the fix-back time after each --blackout, and the CPU
line of the main job. A JSON list of the runs goes to OUT/runs.json.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import re
import shlex
import subprocess
import sys
import time


def one_run(out: Path, prefix: list[str], extra: list[str]) -> dict:
    """One main-job run into ``out``; its numbers."""
    started = time.monotonic()
    proc = subprocess.run([*prefix, sys.executable, '-m', 'lsvls_bringup.main', '--quiet',
                           '--out', str(out), *extra], capture_output=True, text=True,
                          env=os.environ)
    row: dict = {'code': proc.returncode, 'wall_s': round(time.monotonic() - started, 1)}
    flowing = re.search(r'odometry flowing after ([0-9.]+) s', proc.stdout)
    row['first_odom_s'] = float(flowing.group(1)) if flowing else None
    cpu = re.search(r'lsvls: (CPU over .*)', proc.stdout)
    row['cpu'] = cpu.group(1) if cpu else None
    report_path = out / 'report' / 'report.json'
    if report_path.is_file():
        report = json.loads(report_path.read_text())
        row['all_goals_met'] = report.get('all_goals_met')
        row['missed'] = [g['goal'] for g in report.get('goals', []) if g['met'] is False]
        row['position_rmse_mm'] = (None if report.get('position_rmse_m') is None
                                   else round(1e3 * report['position_rmse_m'], 2))
        row['relative_pct'] = {name: m.get('amplitude_relative_pct')
                               for name, m in report.get('metrics', {}).items()}
        gap = report.get('max_odom_gap_s')
        row['max_odom_gap_ms'] = None if gap is None else round(1e3 * gap)
        row['fix_back_s'] = [b.get('fix_back_after_s') for b in report.get('blackouts', [])]
        row['mean_awake'] = report.get('mean_awake')
    else:
        row['stderr'] = proc.stderr[-1500:]
    return row


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=5)
    parser.add_argument('--out', type=Path, default=Path('out/measure'))
    parser.add_argument('--prefix', default='', help="command prefix, e.g. 'taskset -c 0'")
    parser.add_argument('main_args', nargs='*', help='options of the main job (after --)')
    args = parser.parse_args(argv)
    rows = []
    for k in range(args.runs):
        row = one_run(args.out / f'run_{k + 1}', shlex.split(args.prefix), args.main_args)
        rows.append(row)
        print(json.dumps(row), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / 'runs.json').write_text(json.dumps(rows, indent=1))
    met = sum(1 for r in rows if r.get('all_goals_met'))
    print(f'goals met in {met} of {len(rows)} runs')
    return 0


if __name__ == '__main__':
    sys.exit(main())
