"""A 'true rig' file for the simulator: the rig file's cameras mounted off at random.

``python -m rig_calibration.perturb --site params/rig.yaml --out TRUE.yaml
[--position-sigma-m 0.01] [--axis-sigma-deg 0.4] [--focal-sigma 0] [--seed N] [--force]``
writes the perturbed rig (every key explicit) for ``lsvls --truth-rig TRUE.yaml`` or a
driver's ``truth_rig_file``. Exit 2 on bad arguments, 3 when ``--out`` exists without
``--force``.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from lsvls_core.config import ConfigError
from lsvls_core.rig import load_site
from rig_calibration.rig_io import write_rig
from rig_calibration.simulate import perturb_site, RigPerturbation


def main(argv: list[str] | None = None) -> int:
    """Command line (module doc)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--site', required=True, help='the rig file to perturb')
    parser.add_argument('--out', required=True, help='the true rig file to write')
    parser.add_argument('--position-sigma-m', type=float, default=0.01)
    parser.add_argument('--axis-sigma-deg', type=float, default=0.4)
    parser.add_argument('--focal-sigma', type=float, default=0.0,
                        help='relative sigma of fx and fy (scaled together)')
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--force', action='store_true')
    args = parser.parse_args(argv)
    for name in ('position_sigma_m', 'axis_sigma_deg', 'focal_sigma'):
        value = getattr(args, name)
        if not (np.isfinite(value) and value >= 0.0):
            parser.error(f'--{name.replace("_", "-")} must be >= 0, got {value}')
    try:
        site = load_site(args.site)
    except (ConfigError, ValueError, OSError) as exc:
        print(f'perturb: error: {exc}', file=sys.stderr)
        return 2
    truth = perturb_site(site, np.random.default_rng(args.seed), RigPerturbation(
        position_sigma_m=args.position_sigma_m, axis_sigma_deg=args.axis_sigma_deg,
        focal_sigma=args.focal_sigma, principal_point_sigma_px=0.0, k1_max=0.0))
    header = (f'True rig: {args.site} with positions sigma {args.position_sigma_m} m per '
              f'axis, axes sigma {args.axis_sigma_deg} deg, focal sigma {args.focal_sigma} '
              f'(seed {args.seed}); python -m rig_calibration.perturb')
    try:
        path = write_rig(truth, args.out, force=args.force, header=header)
    except FileExistsError as exc:
        print(f'perturb: {exc}', file=sys.stderr)
        return 3
    print(f'perturb: wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
