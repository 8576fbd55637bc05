r"""Command line: calibrate the rig from a simulated wand wave and winder lap.

    python -m rig_calibration.calibrate --simulate --seed 1 --site params/rig.yaml \\
        --out /tmp/calibrated.yaml [--force]

``--simulate`` perturbs the rig file into a true rig (issue 14's start error),
renders a wand wave and a winder lap through it, calibrates from the rig file,
writes the calibrated rig (every key explicit) and prints the report and the
errors against the truth. Exit status 0 on success, 2 on bad input (the message
names the camera and what is missing), 3 when ``--out`` exists without ``--force``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

from lsvls_core.config import ConfigError
from lsvls_core.rig import load_site
from rig_calibration.calibration import calibrate_rig, CalibrationConfig, CalibrationInputError
from rig_calibration.report import compare_rigs
from rig_calibration.rig_io import write_rig
from rig_calibration.simulate import simulate_session, WaveConfig
from rig_calibration.world_frame import WorldFrameError


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (see the module doc)."""
    p = argparse.ArgumentParser(prog='python -m rig_calibration.calibrate',
                                description=__doc__.split('\n')[0])
    p.add_argument('--simulate', action='store_true', required=True,
                   help='calibrate from a simulated wave (recorded bags are not read yet)')
    p.add_argument('--seed', type=int, default=1, help='seed of the simulated true rig')
    p.add_argument('--site', default='params/rig.yaml', help='rig file to start from')
    p.add_argument('--out', required=True, help='calibrated rig file to write')
    p.add_argument('--force', action='store_true', help='overwrite --out')
    p.add_argument('--duration', type=float, default=WaveConfig.duration_s,
                   help='simulated wave length, s')
    p.add_argument('--rate', type=float, default=WaveConfig.rate_hz,
                   help='simulated wave frames kept per second, Hz')
    p.add_argument('--max-frames', type=int, default=CalibrationConfig.max_frames,
                   help='wand frames used at most')
    p.add_argument('--hide', type=int, nargs='*', default=[],
                   help='camera ids that report nothing (to see the error)')
    p.add_argument('--drop-unusable', action='store_true',
                   help='keep cameras without usable data at their site values')
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args = build_parser().parse_args(argv)
    out = Path(args.out)
    if out.exists() and not args.force:
        print(f'error: {out} exists; pass --force to overwrite it', file=sys.stderr)
        return 3
    try:
        site = load_site(args.site)
    except (ConfigError, OSError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    session = simulate_session(site, args.seed, hidden_cameras=tuple(args.hide),
                               wave=WaveConfig(duration_s=args.duration, rate_hz=args.rate))
    config = CalibrationConfig(max_frames=args.max_frames, drop_unusable=args.drop_unusable)
    try:
        result = calibrate_rig(site, session.wave, session.wand,
                               winder_lap=session.winder_lap, winder_rest=session.winder_rest,
                               config=config)
    except (CalibrationInputError, WorldFrameError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    print(result.report.format())
    print(compare_rigs(result.site, session.truth).format())
    print('start error ' + compare_rigs(site, session.truth).format())
    write_rig(result.site, out, force=args.force,
              header=f'Calibrated by rig_calibration from {args.site} (simulated wave, seed '
                     f'{args.seed}).\norientation_xyzw: rotation optical frame -> world.')
    print(f'wrote {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
