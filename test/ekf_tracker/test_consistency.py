"""NEES / NIS consistency and accuracy on synthetic triangulator output.

Monte Carlo: M independent runs (own noise seed and start azimuth), each run's
NEES and NIS averaged over time after a burn-in, then over the runs. The 95 %
bounds are those of chi2(n M) / M: exact for one time sample per run and
conservative for a time average (averaging correlated samples never increases
the variance), whatever the correlation in time.
"""

import math

import numpy as np
import pytest
from scipy.stats import chi2

from ekf_tracker import synthetic as syn
from ekf_tracker.filter import EkfConfig, WinderEkf
from lsvls_core.route import CircularRoute

RUNS = 16
DURATION_S = 22.0
BURN_IN_S = 10.0


def monte_carlo(config, mode, runs=RUNS):
    nees, nis, errs = [], [], []
    for m in range(runs):
        rng = np.random.default_rng(1000 + m)
        route = CircularRoute(start_azimuth=float(rng.uniform(-math.pi, math.pi)))
        data = list(syn.stream(syn.SyntheticConfig(duration_s=DURATION_S, seed=m,
                                                   route=route)))
        result = syn.run(WinderEkf(config), data, mode, burn_in_s=BURN_IN_S)
        nees.append(syn.nees(result).mean())
        nis.append(result.nis.mean())
        errs.append(syn.errors(result))
    return np.array(nees), np.array(nis), errs


def bounds(dof, runs=RUNS):
    lo, hi = chi2.ppf([0.025, 0.975], dof * runs) / runs
    return lo, hi


@pytest.mark.slow
@pytest.mark.parametrize('mode', ['markers', 'pose'])
def test_tuned_nees_and_nis_inside_chi2_bounds(mode):
    nees, nis, errs = monte_carlo(EkfConfig.white_snap(), mode)
    lo, hi = bounds(16)
    assert lo < nees.mean() < hi, (nees.mean(), lo, hi)
    dof = 9 if mode == 'markers' else 4
    lo, hi = bounds(dof)
    assert lo < nis.mean() < hi, (nis.mean(), lo, hi)
    # accuracy against the truth (position mm, velocity cm/s level)
    rms = {k: np.mean([e[k] for e in errs]) for k in errs[0]}
    assert rms['rms_pos_xy_m'] < 0.002
    assert rms['rms_theta_rad'] < 0.003
    assert rms['rms_vel_xy_mps'] < 0.01
    assert rms['rms_omega_radps'] < 0.005


@pytest.mark.slow
def test_paper_preset_is_overconfident_in_theta_and_less_accurate():
    # R_theta = 0.0005^2 rad^2 claims 0.5 mrad; triangulated markers 0.5 m apart give
    # several mrad: the paper preset's NEES is far above its bound.
    nees_p, _, errs_p = monte_carlo(EkfConfig.paper(), 'pose', runs=4)
    _, _, errs_t = monte_carlo(EkfConfig.white_snap(), 'pose', runs=4)
    assert nees_p.mean() > bounds(16, 4)[1]
    for key in ('rms_pos_xy_m', 'rms_theta_rad', 'rms_vel_xy_mps', 'rms_omega_radps'):
        assert np.mean([e[key] for e in errs_p]) > np.mean([e[key] for e in errs_t])


def test_a_mistuned_filter_fails_the_nees_bounds():
    # the test can fail: 100x too little process noise makes the filter overconfident
    tuned = EkfConfig.white_snap()
    low_q = tuned.with_(snap_density=tuple(q / 100 for q in tuned.snap_density))
    nees, _, _ = monte_carlo(low_q, 'markers', runs=3)
    assert nees.mean() > bounds(16, 3)[1]
