"""``python -m rig_calibration.perturb``: a true rig file for the simulator."""

import numpy as np

from lsvls_core.paths import default_rig_file
from lsvls_core.rig import load_site
from rig_calibration.perturb import main


def test_writes_a_rig_mounted_off_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / 'true.yaml'
    args = ['--site', str(default_rig_file()), '--out', str(out), '--seed', '4']
    assert main(args) == 0
    site, truth = load_site(default_rig_file()), load_site(out)
    moved = [float(np.linalg.norm(a.position - b.position))
             for a, b in zip(site.cameras, truth.cameras)]
    assert truth.camera_ids == site.camera_ids
    assert 0.003 < float(np.sqrt(np.mean(np.square(moved)))) < 0.04     # sigma 1 cm per axis
    assert np.allclose([c.fx for c in truth.cameras], [c.fx for c in site.cameras], atol=1e-3)
    assert main(args) == 3 and 'exists' in capsys.readouterr().err
    assert main(args + ['--force', '--axis-sigma-deg', '0']) == 0
    assert main(['--site', '/nonexistent.yaml', '--out', str(out), '--force']) == 2
