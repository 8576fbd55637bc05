"""The main job's ``--calibrate``: a calibration lap from the winder's markers, then the
calibrated rig file (ROS-free).

Every camera awake, the winder waiting 1 s at home, then one lap: the simulated world
(the true rig ``truth_site``, the camera model of params/wiimote_driver.yaml) through the
same cores and params files as the graph (``lsvls_bringup.closed_loop`` with a
``rig_calibration.continuous`` calibrator), without ROS, so a machine that cannot afford 16
cameras awake live still runs it. The result is written as a rig file with every key
explicit (``rig_calibration.rig_io``), and the graph then tracks with it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from lsvls_core.rig import Site

#: Seed of the calibration lap's simulated cameras.
CALIBRATION_SEED = 14


@dataclass(frozen=True)
class CalibrationRun:
    """What the calibration lap gave.

    site : the calibrated site; path : the rig file written
    solution : the ``CalibrationSolution``; cpu_s : CPU of the lap and solve, s
    plane_error_mm : (before, after) RMS error on the marker plane against the true rig
        (``rig_calibration.report.plane_error_mm`` of the site's / the calibrated cameras),
        or None when the truth is the site itself
    largest_move_m : the largest change of a camera's position, m
    """

    site: Site
    path: Path
    solution: object
    cpu_s: float
    plane_error_mm: tuple[float, float] | None
    largest_move_m: float


def calibrate_from_winder(site: Site, out_path: Path, *, truth_site: Site | None = None,
                          extra: dict[str, tuple[str, ...]] | None = None,
                          seed: int = CALIBRATION_SEED) -> CalibrationRun:
    """Run the calibration lap (module doc) and write the calibrated rig to ``out_path``
    (overwritten). ``extra``: {node name: (params file, ...)} as ``--params-file``.
    RuntimeError when the solve gave nothing (no frames of the winder).
    """
    from lsvls_bringup.closed_loop import run_closed_loop
    from lsvls_bringup.scenarios import CALIBRATION_RUN_S, core_setup
    from rig_calibration.continuous import ContinuousCalibrationConfig
    from rig_calibration.report import plane_error_mm
    from rig_calibration.rig_io import write_rig

    w = core_setup(None, extra)
    rest_s = 1.0
    run = run_closed_loop(site, w['ekf'], w['sched'], w['sim'], duration_s=CALIBRATION_RUN_S,
                          seed=seed, rates=w['rates'], pixels=w['pixels'], sync_cfg=w['sync'],
                          tri_cfg=w['tri'], truth_site=truth_site, start_rest_s=rest_s,
                          calibration=ContinuousCalibrationConfig(),
                          calibrate_s=CALIBRATION_RUN_S - 1e-6)
    if run.calibration is None:
        raise RuntimeError("calibration lap: no solution (no camera saw the winder's three "
                           'markers)')
    calibrated = replace(site, cameras=tuple(run.cameras),
                         source=f'{out_path} (calibrated from {site.source})')
    sol = run.calibration
    header = (f"Calibrated from the winder's markers (lsvls --calibrate): a {CALIBRATION_RUN_S:g}"
              f' s lap from home, every camera awake; start: {site.source}.\n'
              f'{sol.pair_epochs} pair, {sol.single_epochs} single and {sol.anchor_epochs} '
              f'home epochs; reprojection RMS {np.nanmean(sol.rms_px):.2f} px; intrinsics '
              f'held.')
    path = write_rig(calibrated, out_path, force=True, header=header)
    errors = None
    if truth_site is not None:
        errors = (plane_error_mm(site.cameras, truth_site),
                  plane_error_mm(calibrated.cameras, truth_site))
    moved = max(float(np.linalg.norm(a.position - b.position))
                for a, b in zip(calibrated.cameras, site.cameras))
    return CalibrationRun(site=calibrated, path=path, solution=sol, cpu_s=run.cpu_s,
                          plane_error_mm=errors, largest_move_m=moved)
