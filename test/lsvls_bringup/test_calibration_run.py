"""``lsvls --calibrate``'s lap without ROS (``lsvls_bringup.calibration_run``): the calibrated
rig file it writes, read back, against the true rig."""

import numpy as np
import pytest

from lsvls_bringup.calibration_run import calibrate_from_winder
from lsvls_core.paths import default_rig_file
from lsvls_core.rig import load_site
from rig_calibration.report import plane_error_mm
from rig_calibration.simulate import perturb_site, RigPerturbation


@pytest.mark.slow
def test_the_calibration_lap_writes_a_rig_that_sees_the_true_one(tmp_path):
    site = load_site(default_rig_file())
    truth = perturb_site(site, np.random.default_rng(5), RigPerturbation(
        position_sigma_m=0.01, axis_sigma_deg=0.4, focal_sigma=0.0,
        principal_point_sigma_px=0.0, k1_max=0.0))
    out = tmp_path / 'calibration' / 'rig.yaml'
    result = calibrate_from_winder(site, out, truth_site=truth)
    before, after = result.plane_error_mm
    assert before > 20.0 and after < 3.0, result.plane_error_mm
    written = load_site(out)                            # every key explicit, reads back
    assert written.camera_ids == site.camera_ids
    assert plane_error_mm(written.cameras, truth) == pytest.approx(after, abs=0.05)
    assert 'Calibrated from the winder' in out.read_text().splitlines()[0]
    assert result.solution.anchor_epochs > 50
    # a second run overwrites (the main job's OUT/calibration/rig.yaml)
    assert calibrate_from_winder(site, out).plane_error_mm is None
