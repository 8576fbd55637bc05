"""Pixel mode against the triangulated mode on the same simulated frames (short runs).

The margins are a factor of two to three over the values measured on this seed (written
beside them); the table of docs/ekf_tracker.md, "Pixel mode", is the long measurement.
"""

from functools import lru_cache
from pathlib import Path

from site_helpers import default_site

from lsvls_bringup import pixel_pipeline as pp

ROOT = Path(__file__).resolve().parents[2]
DURATION_S = 8.0
BURN_IN_S = 3.0


@lru_cache(maxsize=1)
def setup():
    from lsvls_bringup.core_configs import ekf_config

    site = default_site()
    return site, ekf_config(site, 'tuned', ROOT / 'params', mode='markers')


def run(case, mode, **kw):
    site, config = setup()
    stream = _stream(case)
    if mode == 'pixels':
        config = config.with_(bias_sigma=(0.0, 0.0, 0.0, 0.0))
    return pp.run_mode(stream, mode, config, burn_in_s=BURN_IN_S, **kw).metrics()


@lru_cache(maxsize=2)
def _stream(case):
    site, _ = setup()
    return pp.simulate_frames(site, duration_s=DURATION_S, seed=3,
                              sim_params=pp.scenarios(site)[case])


def test_pixel_mode_nominal_accuracy():
    pix = run('nominal', 'pixels')
    assert pix['rmse_pos_m'] < 0.0015          # measured 0.69 mm
    assert pix['max_pos_m'] < 0.003            # 1.4 mm
    assert pix['w_error_pct'] < 1.0            # 0.45 %
    assert pix['max_gap_s'] < 0.05
    assert pix['resets'] == 0


def test_one_camera_carries_the_filter_when_its_partner_dies():
    """Camera 5 dead: from 3.9 s camera 6 is the only camera seeing the winder."""
    pix = run('camera 5 dead', 'pixels')
    tri = run('camera 5 dead', 'triangulated')
    assert pix['max_gap_s'] < 0.1 and pix['unpublished_s'] == 0.0
    assert pix['rmse_pos_m'] < 0.0015 and pix['w_error_pct'] < 1.5   # 0.50 mm, 0.53 %
    # the triangulated mode has no pair to triangulate until camera 7 wakes
    assert tri['max_gap_s'] > 1.0
