"""Run the main job several times and summarise what docs/results.md reports.

    python scripts/measure_runs.py --runs 5 [--prefix 'taskset -c 0'] [--cpu-quota 0.5]
                                   [-- MAIN-JOB OPTIONS]

Each run is ``python -m lsvls_bringup.main --quiet --out OUT/run_K ...``; the summary line
of a run gives: exit code, seconds from the start to the first /winder/odom, the accuracy
goals (met / missed / not evaluated), position RMSE, the worst relative errors, the largest
odometry gap in the evaluation window, the fix-back time after each --blackout, and the CPU
line of the main job. A JSON list of the runs goes to OUT/runs.json. ``--flood
2000:2:20`` runs ``scripts/flood.py`` (malformed blob messages) beside each run.

``--cpu-quota F`` stands in for a slower machine: every run's processes share F cores of CPU
time per ``--cpu-period-ms`` (a CFS bandwidth limit of a cgroup made for the purpose; cgroup
v1 ``cpu`` or v2 ``cpu.max``, root only). With ``--prefix 'taskset -c 0' --cpu-quota 0.5``
the graph gets half of one core, as on a machine half as fast (the limit also stalls a
process that used its share until the next period: keep the period short).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
from pathlib import Path
import re
import shlex
import subprocess
import sys
import time

FLOOD = Path(__file__).resolve().parent / 'flood.py'


def one_run(out: Path, prefix: list[str], extra: list[str],
            flood: tuple[float, float, float] | None = None) -> dict:
    """One main-job run into ``out``; its numbers. ``flood`` = (rate /s, start s after the
    first odometry, duration s) of ``scripts/flood.py`` beside the run.
    """
    started = time.monotonic()
    proc = subprocess.Popen([*prefix, sys.executable, '-m', 'lsvls_bringup.main', '--quiet',
                             '--out', str(out), *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=os.environ)
    lines, flooder = [], None
    for line in proc.stdout:
        lines.append(line)
        if flood and flooder is None and 'odometry flowing after' in line:
            rate, after, seconds = flood
            time.sleep(after)
            flooder = subprocess.Popen([sys.executable, str(FLOOD), '--rate', str(rate),
                                        '--seconds', str(seconds)], stdout=subprocess.PIPE,
                                       text=True, env=os.environ)
    stdout, stderr = ''.join(lines), proc.stderr.read()
    proc.wait()
    row: dict = {'code': proc.returncode, 'wall_s': round(time.monotonic() - started, 1)}
    if flooder is not None:
        row['flood'] = flooder.communicate()[0].strip()
    flowing = re.search(r'odometry flowing after ([0-9.]+) s', stdout)
    row['first_odom_s'] = float(flowing.group(1)) if flowing else None
    cpu = re.search(r'lsvls: (CPU over .*)', stdout)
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
        row['stderr'] = stderr[-1500:]
    return row


@contextlib.contextmanager
def cpu_quota(fraction: float, period_ms: float):
    """Run the body with this process (and so its children) in a CPU-limited cgroup."""
    period_us = int(period_ms * 1000)
    quota_us = max(int(fraction * period_us), 1000)
    v2 = Path('/sys/fs/cgroup/cgroup.controllers').is_file()
    root = Path('/sys/fs/cgroup') if v2 else Path('/sys/fs/cgroup/cpu')
    group = root / f'lsvls_quota_{os.getpid()}'
    group.mkdir()
    try:
        if v2:
            (group / 'cpu.max').write_text(f'{quota_us} {period_us}')
        else:
            (group / 'cpu.cfs_period_us').write_text(str(period_us))
            (group / 'cpu.cfs_quota_us').write_text(str(quota_us))
        (group / 'cgroup.procs').write_text(str(os.getpid()))
        yield
    finally:
        (root / 'cgroup.procs').write_text(str(os.getpid()))
        for _ in range(50):
            try:
                group.rmdir()
                break
            except OSError:       # a child still exiting
                time.sleep(0.1)


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=5)
    parser.add_argument('--out', type=Path, default=Path('out/measure'))
    parser.add_argument('--prefix', default='', help="command prefix, e.g. 'taskset -c 0'")
    parser.add_argument('--cpu-quota', type=float, default=None,
                        help='cores of CPU time the runs get in all (a cgroup limit; root)')
    parser.add_argument('--cpu-period-ms', type=float, default=10.0)
    parser.add_argument('--flood', default='', metavar='RATE:AFTER:SECONDS',
                        help='scripts/flood.py at RATE messages/s, AFTER s after the first '
                             'odometry, for SECONDS s')
    parser.add_argument('main_args', nargs='*', help='options of the main job (after --)')
    args = parser.parse_args(argv)
    rows = []
    limit = (cpu_quota(args.cpu_quota, args.cpu_period_ms) if args.cpu_quota
             else contextlib.nullcontext())
    with limit:
        for k in range(args.runs):
            flood = tuple(float(v) for v in args.flood.split(':')) if args.flood else None
            row = one_run(args.out / f'run_{k + 1}', shlex.split(args.prefix), args.main_args,
                          flood)
            rows.append(row)
            print(json.dumps(row), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / 'runs.json').write_text(json.dumps(rows, indent=1))
    met = sum(1 for r in rows if r.get('all_goals_met'))
    print(f'goals met in {met} of {len(rows)} runs')
    return 0


if __name__ == '__main__':
    sys.exit(main())
