"""The bounded search and the start-up coverage on the offline simulator.

Usage::

    python -m camera_scheduler.search_metrics [--rig params/rig.yaml] [--lengths 1,3]
        [--gap-step 0.5]
    python -m camera_scheduler.search_metrics --sweep [--start-step 1] [--laps 0.3]
        [--wakes 0.05,0.1,...] [--policies footprint,sector]

The first form prints Markdown tables of the search (``simulation.simulate`` with the
pipeline's fix: an estimate only once two delivering cameras have seen the markers for
0.2 s; 0.3 s wake-up):

* start: drivers awake or asleep at t = 0, start azimuths every 15 deg: time until two
  delivering cameras see the markers, time of the first estimate, most cameras awake
  before it, lowest coverage after it;
* loss: the estimate stopped (the winder moving on) or every blob hidden, for each
  length, starting every ``--gap-step`` s over one lap: lowest coverage during an
  estimate gap, the time from the blobs' return until two delivering cameras see them
  (mean, max), most cameras awake while searching;
* a winder standing still at an azimuth the search does not start at: time to find it.

``--sweep`` runs the start-up sweep of the property tests: every start azimuth
(``--start-step`` deg) x wake-up delay x policy x early release, the first ``--laps``
laps with the drivers awake and the first estimate at t = 0 (``simulate``'s default),
and prints every run in which fewer than two delivering cameras saw the markers.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import math
import sys
import time

import numpy as np

from camera_scheduler.core import CameraScheduler, SchedulerConfig
from camera_scheduler.simulation import recovery_time, simulate
from lsvls_core.rig import load_site, Site

FIX = {'fix_cameras': 2, 'fix_delay_s': 0.2}
WAKE_S = 0.3


def _at(site: Site, azimuth_deg: float, **route_changes: float) -> Site:
    route = replace(site.route, start_azimuth=math.radians(azimuth_deg), **route_changes)
    return replace(site, route=route)


def start_rows(site: Site, step_deg: float = 15.0) -> list[dict[str, object]]:
    """The search at start, drivers awake or asleep, over the start azimuths."""
    rows = []
    for awake in (True, False):
        first_cover, first_fix, max_awake, min_after = [], [], [], []
        for az in np.arange(0.0, 360.0, step_deg):
            moved = _at(site, float(az))
            res = simulate(moved, laps=4.0 / moved.route.lap_period, start_awake=awake,
                           wake_delay_s=WAKE_S, **FIX)
            covered = res.covered >= 2
            first_cover.append(float(res.times[np.argmax(covered)]))
            first_fix.append(float(res.times[np.argmax(res.estimated)]))
            max_awake.append(int(res.enabled[res.times < first_fix[-1]].sum(axis=1).max()))
            min_after.append(int(res.covered[res.times >= first_cover[-1]].min()))
        rows.append({'drivers at start': 'awake' if awake else 'asleep',
                     'starts': len(first_cover),
                     'coverage from (s, max)': max(first_cover),
                     'first estimate (s, max)': max(first_fix),
                     'max awake before it': max(max_awake),
                     'min coverage after': min(min_after)})
    return rows


def loss_rows(site: Site, lengths: list[float], step_s: float = 0.5
              ) -> list[dict[str, object]]:
    """Estimate gaps and hidden blobs of each length, over one lap."""
    rows = []
    starts = np.arange(1.0, site.route.lap_period, step_s)
    for kind in ('estimate stopped', 'blobs hidden'):
        for length in lengths:
            recoveries, min_during, max_awake = [], [], []
            for gap in starts:
                end = float(gap + length)
                key = 'estimate_gaps' if kind == 'estimate stopped' else 'blob_gaps'
                res = simulate(site, laps=(end + 6.0) / site.route.lap_period,
                               wake_delay_s=WAKE_S, **FIX, **{key: [(float(gap), end)]})
                rec = recovery_time(res, end)
                recoveries.append(rec)
                during = (res.times >= gap) & (res.times < end)
                min_during.append(int(res.covered[during].min()))
                search = (res.times >= gap + 0.5) & (res.times < end + rec)
                if search.any():
                    max_awake.append(int(res.enabled[search].sum(axis=1).max()))
            rows.append({'loss': kind, 'length (s)': length, 'runs': len(starts),
                         'min coverage during': min(min_during),
                         'recovery after (s, mean)': float(np.mean(recoveries)),
                         'recovery after (s, max)': float(np.max(recoveries)),
                         'max awake searching': max(max_awake) if max_awake else 0})
    return rows


def standing_rows(site: Site, azimuths: tuple[float, ...] = (67.5, 112.5, 157.5, 202.5)
                  ) -> list[dict[str, object]]:
    """A winder standing at ``azimuths`` (deg), the search starting at the route start."""
    rows = []
    start = site.route.state_at(0.0)
    for az in azimuths:
        standing = _at(site, az, lap_period=1e6)
        sched = CameraScheduler(standing, initial_pose=(start[0], start[1], start[3]))
        res = simulate(standing, laps=12.0 / 1e6, start_awake=False, wake_delay_s=WAKE_S,
                       scheduler=sched, **FIX)
        covered = res.covered >= 2
        rows.append({'winder at (deg)': az,
                     'found (s)': float(res.times[np.argmax(covered)]) if covered.any()
                     else math.inf,
                     'max awake': int(res.enabled.sum(axis=1).max()),
                     'awake at the end': ','.join(str(c) for c in sorted(sched.awake()))})
    return rows


def coverage_sweep(site: Site, starts_deg: np.ndarray, wakes: list[float],
                   policies: list[str], laps: float) -> tuple[int, list[str]]:
    """(runs, failures): runs with fewer than two covering cameras at some tick."""
    failures = []
    runs = 0
    for policy in policies:
        for early in (True, False):
            for wake in wakes:
                for az in starts_deg:
                    moved = _at(site, float(az))
                    cfg = SchedulerConfig(policy=policy, early_release=early,
                                          wake_up_time_s=wake)
                    res = simulate(moved, cfg, laps=laps, wake_delay_s=wake, seed=int(az))
                    runs += 1
                    bad = np.flatnonzero(res.covered < 2)
                    if bad.size:
                        failures.append(f'{policy} early={early} wake={wake:.2f} '
                                        f'start={az:.1f} deg: {res.covered.min()} camera(s) '
                                        f'at {res.times[bad[0]]:.2f} s ({bad.size} ticks)')
    return runs, failures


def markdown(rows: list[dict[str, object]]) -> str:
    """The rows as a Markdown table."""
    keys = list(rows[0])
    out = ['| ' + ' | '.join(keys) + ' |', '|' + '---|' * len(keys)]
    for row in rows:
        out.append('| ' + ' | '.join(f'{v:.2f}' if isinstance(v, float) else str(v)
                                     for v in row.values()) + ' |')
    return '\n'.join(out)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point (see module doc)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rig', default='', help="rig file ('' = params/rig.yaml)")
    parser.add_argument('--lengths', default='1,3', help='loss lengths, s (comma-separated)')
    parser.add_argument('--gap-step', type=float, default=0.5, help='loss start step, s')
    parser.add_argument('--sweep', action='store_true', help='the start-up coverage sweep')
    parser.add_argument('--start-step', type=float, default=1.0, help='sweep: deg')
    parser.add_argument('--laps', type=float, default=0.3, help='sweep: laps per run')
    parser.add_argument('--wakes', default=','.join(f'{w:.2f}' for w in
                                                    np.arange(0.05, 0.501, 0.05)),
                        help='sweep: wake-up delays, s (comma-separated)')
    parser.add_argument('--policies', default='footprint,sector', help='sweep: policies')
    args = parser.parse_args(argv)
    if args.rig:
        site = load_site(args.rig)
    else:
        from lsvls_core.paths import default_rig_file
        site = load_site(default_rig_file())
    t0 = time.monotonic()
    if args.sweep:
        runs, failures = coverage_sweep(
            site, np.arange(0.0, 360.0, args.start_step),
            [float(w) for w in args.wakes.split(',')], args.policies.split(','), args.laps)
        for line in failures:
            print(line)
        print(f'{len(failures)} of {runs} runs with fewer than 2 covering cameras '
              f'({time.monotonic() - t0:.0f} s)')
        return 0
    print(markdown(start_rows(site)))
    print()
    print(markdown(loss_rows(site, [float(v) for v in args.lengths.split(',')],
                             args.gap_step)))
    print()
    print(markdown(standing_rows(site)))
    print(f'\n({time.monotonic() - t0:.0f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
