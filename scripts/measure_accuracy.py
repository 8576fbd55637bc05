"""Accuracy of sync + triangulation on synthetic data (the numbers in docs/triangulation.md).

    python scripts/measure_accuracy.py [--laps 1] [--seed 1] [--scheduled]

Default rig, all 16 cameras free-running (100 Hz, random phase, +-100 ppm drift,
1 ms stamp jitter), winder on the route at 0.70 m/s, 0.5 px Gaussian noise +
integer rounding. Prints marker and pose errors with and without skew compensation,
covariance consistency, residual skew and pose-stream continuity. The synthetic frames
and the run through FrameSynchroniser + Triangulator are the tests' helpers
(test/triangulation/synth.py, pipeline.py). Needs no ROS.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

ROOT = Path(__file__).resolve().parents[1]
for p in sorted((ROOT / 'src').iterdir()):
    sys.path.insert(0, str(p))
sys.path.insert(0, str(ROOT / 'test' / 'triangulation'))

import numpy as np  # noqa: E402
from pipeline import rmse, run  # noqa: E402
from synth import truth_markers  # noqa: E402

from lsvls_core.rig import load_site  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument('--laps', type=float, default=1.0)
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--scheduled', action='store_true',
                        help='a camera streams only while it sees all three markers at least '
                             '--wake-margin px inside its image (emulates the scheduler: 2-4 '
                             'cameras per set, switches every pair)')
    parser.add_argument('--wake-margin', type=float, default=-30.0)
    args = parser.parse_args()
    site = load_site(ROOT / 'params' / 'rig.yaml')
    stop = args.laps * site.route.lap_period
    awake = None
    if args.scheduled:
        def awake(cid, t):
            return bool(site.camera(cid).sees(truth_markers(site, t), args.wake_margin).all())
    for compensate in (True, False):
        r = run(site, 0.0, stop, list(site.camera_ids), args.seed, compensate=compensate,
                collect_stamps=True, awake=awake)
        err_norm = np.linalg.norm(r.marker_err, axis=2)
        pe = r.pose_err
        gaps = np.diff(r.stamps)
        stats = r.sync.skew_stats()
        print(f'compensate={compensate}: {r.sets} sets, {r.solved} solved '
              f'({100 * r.solved / r.sets:.2f} %), reasons '
              f'{ {k: v for k, v in r.tri.counters.items() if k.startswith("rejected")} }')
        print(f'  marker RMSE {rmse(r.marker_err) * 1e3:.3f} mm, 95 % '
              f'{np.percentile(err_norm, 95) * 1e3:.3f} mm, max {err_norm.max() * 1e3:.3f} mm')
        print(f'  pose RMS x {np.sqrt(np.mean(pe[:, 0] ** 2)) * 1e3:.3f} mm, '
              f'y {np.sqrt(np.mean(pe[:, 1] ** 2)) * 1e3:.3f} mm, '
              f'z {np.sqrt(np.mean(pe[:, 2] ** 2)) * 1e3:.3f} mm, '
              f'xy {np.sqrt(np.mean(pe[:, 0] ** 2 + pe[:, 1] ** 2)) * 1e3:.3f} mm, '
              f'yaw {np.sqrt(np.mean(pe[:, 3] ** 2)) * 1e3:.3f} mrad')
        print(f'  marker d2 mean {r.marker_d2.mean():.3f}, within chi2_3(0.9973)=14.16: '
              f'{100 * np.mean(r.marker_d2 <= 14.156):.2f} %, within 9: '
              f'{100 * np.mean(r.marker_d2 <= 9):.2f} %; pose d2 mean {r.pose_d2.mean():.3f}')
        print(f'  true timing error RMS {np.sqrt(np.mean(r.timing_err ** 2)) * 1e3:.3f} ms, '
              f'max {np.abs(r.timing_err).max() * 1e3:.3f} ms; synchroniser estimate: '
              f'before {stats["skew_before_rms"] * 1e3:.3f} ms RMS (max '
              f'{stats["skew_before_max"] * 1e3:.3f}), after {stats["skew_after_rms"] * 1e3:.3f}'
              f' ms RMS')
        print(f'  pose stream: largest gap {gaps.max() * 1e3:.1f} ms, cameras per set '
              f'{np.bincount(r.cameras_per_set).tolist()} (index = cameras)')


if __name__ == '__main__':
    main()
