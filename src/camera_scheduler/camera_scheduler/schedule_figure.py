"""Metrics of both policies on the offline simulator, and the Figure 6b time schedule.

Usage::

    python -m camera_scheduler.schedule_figure [--out out/camera_scheduler] [--laps 3]
        [--wake-delay 0.3] [--rig params/rig.yaml]

Prints a Markdown table of the metrics (coverage, mean awake cameras, switches per
lap, chatter, pair on-time, overlap, period, failure recovery) for the footprint and
sector policies, with and without early release, and writes
``<out>/schedule.png``: which cameras are enabled over the first lap and a bit,
one row per camera as in the paper's Figure 6b.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
import sys

import numpy as np

from camera_scheduler.core import SchedulerConfig
from camera_scheduler.simulation import compute_metrics, recovery_time, SimResult, simulate
from lsvls_core.rig import load_site, Site

FAILURES = {'handover (camera 3 at 1.9 s)': (3, 1.9), 'mid-pair (camera 4 at 3.0 s)': (4, 3.0)}


def run_all(site: Site, laps: float, wake_delay_s: float
            ) -> tuple[list[dict[str, object]], dict[str, SimResult]]:
    """Simulate every variant; returns the table rows and the runs by variant name."""
    rows = []
    runs = {}
    for policy in ('footprint', 'sector'):
        for early in (True, False):
            name = f'{policy}{"" if early else " (no early release)"}'
            cfg = SchedulerConfig(policy=policy, early_release=early)
            result = simulate(site, cfg, laps=laps, wake_delay_s=wake_delay_s)
            runs[name] = result
            m = compute_metrics(result, skip_s=0.5)
            row: dict[str, object] = {'variant': name, **m.as_dict()}
            for label, (cid, t_fail) in FAILURES.items():
                failed = simulate(site, replace(cfg), laps=0.4, wake_delay_s=wake_delay_s,
                                  failures={cid: t_fail})
                row[f'recovery {label}'] = recovery_time(failed, t_fail)
            rows.append(row)
    return rows, runs


def markdown(rows: list[dict[str, object]]) -> str:
    """The rows as a Markdown table."""
    keys = ['variant', 'coverage', 'min_covering', 'mean_awake', 'max_awake',
            'switches_per_lap', 'chatter', 'pair_on_time_s', 'overlap_s', 'period_s'] + \
        [k for k in rows[0] if k.startswith('recovery')]
    out = ['| ' + ' | '.join(keys) + ' |', '|' + '---|' * len(keys)]
    for row in rows:
        cells = []
        for k in keys:
            v = row[k]
            if k == 'coverage':
                cells.append(f'{100.0 * float(v):.2f} %')
            elif isinstance(v, float):
                cells.append(f'{v:.2f}')
            else:
                cells.append(str(v))
        out.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(out)


def plot(runs: dict[str, SimResult], path: Path, t_max: float = 20.0) -> None:
    """Figure 6b: enabled cameras (bars) and delivering ones (dark) against time."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    names = [n for n in runs if 'no early' not in n]
    fig, axes = plt.subplots(len(names), 1, figsize=(10, 3.2 * len(names)), sharex=True)
    axes = np.atleast_1d(axes)
    for ax, name in zip(axes, names):
        res = runs[name]
        keep = res.times <= t_max
        dt = res.times[1] - res.times[0]
        for c, cid in enumerate(res.camera_ids):
            for flags, colour, height in ((res.enabled, '#9ecae1', 0.8),
                                          (res.delivering, '#08519c', 0.4)):
                col = flags[keep, c]
                padded = np.concatenate([[False], col, [False]]).astype(int)
                edges = np.flatnonzero(np.diff(padded))
                spans = [(res.times[a], (b - a) * dt) for a, b in zip(edges[::2], edges[1::2])]
                ax.broken_barh(spans, (cid - height / 2, height), facecolors=colour)
        awake = res.enabled[keep].sum(axis=1)
        ax.set_yticks(list(res.camera_ids))
        ax.set_ylim(0.3, max(res.camera_ids) + 0.7)
        ax.set_ylabel('camera')
        ax.set_title(f'{name} policy: enabled (light), delivering frames (dark); '
                     f'mean awake {awake.mean():.2f}')
        ax.grid(axis='x', alpha=0.3)
    axes[-1].set_xlabel('time (s)')
    axes[-1].set_xlim(0.0, t_max)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point (see module doc)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--out', default='out/camera_scheduler', help='output directory')
    parser.add_argument('--laps', type=float, default=3.0, help='laps per run')
    parser.add_argument('--wake-delay', type=float, default=0.3,
                        help='simulated wake-up delay, s')
    parser.add_argument('--rig', default='', help="rig file ('' = params/rig.yaml)")
    args = parser.parse_args(argv)
    if args.rig:
        site = load_site(args.rig)
    else:
        from lsvls_core.paths import default_rig_file
        site = load_site(default_rig_file())
    rows, runs = run_all(site, args.laps, args.wake_delay)
    print(markdown(rows))
    path = Path(args.out) / 'schedule.png'
    plot(runs, path)
    print(f'\nfigure: {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
