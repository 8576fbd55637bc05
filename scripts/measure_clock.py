#!/usr/bin/env python3
"""Capture-time error of the per-camera clock model (triangulation.sync.CameraClock) on
simulated cameras: the frames numbered by ``observe`` against the index rounded from the
line (``index_of`` + ``update``, a frame whose index was used already refused).

    python scripts/measure_clock.py            # 4 cameras x 30 s per jitter, seed 1

Prints, per condition, the standard deviation of (corrected time - true capture time) after
5 s (the median removed: the common delay is not the clock model's), its p99, the share of
frames more than 5 ms off, and the frames refused. Used in docs/triangulation.md.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from lsvls_bringup.scenarios import REALISTIC_UPPER
from lsvls_core.paths import default_rig_file
from lsvls_core.rig import load_site
from triangulation.sync import CameraClock
from wiimote_driver.sim_backend import REALISTIC, ScriptedTruth, SimParams, SimulatedWiimote

DURATION_S = 30.0
SETTLE_FRAMES = 500


def _clock() -> CameraClock:
    # the synchroniser's and the pixel front's defaults: 200-frame window, 1 ms jitter guess,
    # 200 ppm drift prior
    return CameraClock(0.01, forgetting=1.0 - 1.0 / 200.0,
                       prior_weight=(1e-3 / (0.01 * 200e-6)) ** 2, jitter_guess=1e-3)


def errors(params: SimParams, cameras, truth, rounded: bool) -> tuple[np.ndarray, int, int]:
    """(errors s, frames refused, frames) over ``cameras``."""
    out, refused, total = [], 0, 0
    for cam in cameras:
        clock = _clock()
        last = -np.inf
        errs = []
        for frame in SimulatedWiimote(cam, truth, params, seed=1).frames_until(DURATION_S):
            total += 1
            if rounded:
                index = clock.index_of(frame.stamp)
                if frame.stamp <= last or (clock.count and index <= clock.index):
                    refused += 1
                    continue
                corrected, _ = clock.update(index, frame.stamp)
            else:
                if frame.stamp < last:
                    refused += 1
                    continue
                _, corrected, _ = clock.observe(frame.stamp)
            last = frame.stamp
            errs.append(corrected - frame.capture_time)
        e = np.array(errs[SETTLE_FRAMES:])
        out.append(e - np.median(e))
    return np.concatenate(out), refused, total


def main() -> None:
    site = load_site(default_rig_file())
    truth = ScriptedTruth(site.route, site.markers)
    base = replace(SimParams(), clock_offset_sigma_s=0.0, drift_sigma_ppm=20.0)
    conditions = [(f'jitter {j * 1e3:.0f} ms', replace(base, latency_jitter_s=j))
                  for j in (0.002, 0.005, 0.010, 0.015)]
    conditions.append(('realistic upper', replace(SimParams(),
                                                  **{**REALISTIC, **REALISTIC_UPPER})))
    print('| condition | numbering | std ms | p99 ms | > 5 ms % | refused % |')
    print('|---|---|---|---|---|---|')
    for name, params in conditions:
        for rounded in (False, True):
            e, refused, total = errors(params, site.cameras[:4], truth, rounded)
            print(f'| {name} | {"rounded" if rounded else "observe"} | {e.std() * 1e3:.2f} | '
                  f'{np.percentile(np.abs(e), 99) * 1e3:.1f} | '
                  f'{100 * np.mean(np.abs(e) > 0.005):.2f} | {100 * refused / total:.1f} |')


if __name__ == '__main__':
    main()
