"""Accuracy and consistency of both presets on synthetic data: the tables of docs/ekf_tracker.md.

``python -m ekf_tracker.evaluate [--runs 16] [--duration 40] [--burn-in 10]`` prints
markdown tables. Each run has its own noise seed and start azimuth; the stream is
``synthetic.SyntheticConfig`` defaults (100 Hz, 1 ms stamp jitter, 5 % drops,
drop-out bursts 0.05-0.3 s at 0.1 Hz, marker sigmas 2-3 mm horizontal and 6 mm
vertical, x0.8-1.5 per frame, plus the tuned preset's wobble).
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np
from scipy.stats import chi2

from ekf_tracker import synthetic as syn
from ekf_tracker.filter import EkfConfig, WinderEkf
from lsvls_core.route import CircularRoute

PAPER_REL_ERRORS = {'rel_x_pct': 3.65, 'rel_y_pct': 2.65, 'rel_theta_pct': 1.31,
                    'rel_vx_pct': 18.96, 'rel_vy_pct': 13.27, 'rel_w_pct': 29.13}


def evaluate(preset: str, mode: str, runs: int, duration_s: float, burn_in_s: float,
             wobble: bool = True) -> dict[str, float]:
    """Mean over ``runs`` of the error metrics, plus NEES / NIS and their 95 % bounds."""
    rows, nees, nis, counters = [], [], [], {}
    for m in range(runs):
        rng = np.random.default_rng(1000 + m)
        route = CircularRoute(start_azimuth=float(rng.uniform(-math.pi, math.pi)))
        cfg = syn.SyntheticConfig(duration_s=duration_s, seed=m, route=route,
                                  wobble_density=None if wobble else (0.0, 0.0, 0.0, 0.0))
        config = EkfConfig.white_snap() if preset == 'tuned' else EkfConfig.paper()
        result = syn.run(WinderEkf(config), list(syn.stream(cfg)), mode, burn_in_s=burn_in_s)
        rows.append(syn.errors(result))
        nees.append(syn.nees(result).mean())
        nis.append(result.nis.mean())
        for k, v in result.counters.items():
            counters[k] = counters.get(k, 0) + v
    out = {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}
    dof = 9 if mode == 'markers' else 4
    out['nees'] = float(np.mean(nees))
    out['nees_lo'], out['nees_hi'] = (float(v) for v in chi2.ppf([0.025, 0.975], 16 * runs)
                                      / runs)
    out['nis'] = float(np.mean(nis))
    out['nis_dof'] = dof
    out['nis_lo'], out['nis_hi'] = (float(v) for v in chi2.ppf([0.025, 0.975], dof * runs)
                                    / runs)
    out['gated'] = counters.get('gated', 0)
    out['applied'] = counters.get('applied', 0)
    return out


def main(argv: list[str] | None = None) -> int:
    """Print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=16)
    parser.add_argument('--duration', type=float, default=40.0)
    parser.add_argument('--burn-in', type=float, default=10.0)
    parser.add_argument('--no-wobble', action='store_true', help='truth = the pure circle')
    args = parser.parse_args(argv)
    results = {(p, m): evaluate(p, m, args.runs, args.duration, args.burn_in,
                                not args.no_wobble)
               for p in ('paper', 'tuned') for m in ('markers', 'pose')}
    keys = list(PAPER_REL_ERRORS)
    print('| | ' + ' | '.join(k.replace('rel_', '').replace('_pct', '') for k in keys) + ' |')
    print('|---' * (len(keys) + 1) + '|')
    print('| paper (their Fig. 8) | ' + ' | '.join(f'{PAPER_REL_ERRORS[k]:.2f} %'
                                                  for k in keys) + ' |')
    for (p, m), r in results.items():
        print(f'| {p}, {m} | ' + ' | '.join(f'{r[k]:.3f} %' for k in keys) + ' |')
    print()
    print('| | pos xy RMS mm | z RMS mm | theta RMS mrad | v xy RMS mm/s | w RMS mrad/s | '
          'NEES (16) [95 % bounds] | NIS [95 % bounds] | gated / applied |')
    print('|---' * 9 + '|')
    for (p, m), r in results.items():
        print(f'| {p}, {m} | {1e3 * r["rms_pos_xy_m"]:.2f} | {1e3 * r["rms_z_m"]:.2f} | '
              f'{1e3 * r["rms_theta_rad"]:.2f} | {1e3 * r["rms_vel_xy_mps"]:.1f} | '
              f'{1e3 * r["rms_omega_radps"]:.2f} | {r["nees"]:.2f} [{r["nees_lo"]:.2f}, '
              f'{r["nees_hi"]:.2f}] | {r["nis"]:.2f} ({r["nis_dof"]}) [{r["nis_lo"]:.2f}, '
              f'{r["nis_hi"]:.2f}] | {r["gated"]} / {r["applied"]} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
