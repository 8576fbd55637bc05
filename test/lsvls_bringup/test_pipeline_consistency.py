"""NEES / NIS of the shipped tuned EKF on the simulated pipeline (no ROS).

Simulated cameras (the driver's sim backend: free-running clocks with stamp offsets,
latency jitter, drops, pixel noise and rounding, switched by the scheduler's offline
simulation) -> FrameSynchroniser -> Triangulator -> WinderEkf with the configuration read
from params/ekf_tracker.yaml + ekf_tuned.yaml, as the node runs it. Seeds 11-16 were not
used to choose the preset (that was done on seeds 1-8). The 95 % bounds are those of
chi2(dof * runs) / runs: exact for one sample per run, conservative for time averages.
"""

import pytest

from lsvls_bringup.core_configs import ekf_config
from lsvls_bringup.evaluation import chi2_interval
from lsvls_bringup.simulated_pipeline import consistency
from lsvls_core.paths import params_dir

RUNS = 6
DURATION_S = 20.0


@pytest.fixture(scope='module')
def shipped(site):
    return ekf_config(site, 'tuned', params_dir(), mode='markers')


def test_shipped_tuned_preset_is_consistent_on_the_simulated_pipeline(site, shipped):
    assert shipped.has_bias and shipped.measurement_cov_scale == pytest.approx(1.25)
    out = consistency(site, shipped, runs=RUNS, duration_s=DURATION_S, first_seed=11)
    assert out['nees_lo'] < out['nees'] < out['nees_hi'], out
    assert out['nis_lo'] < out['nis'] < out['nis_hi'], out
    assert out['resets'] == 0
    assert out['rms_xy_m'] < 2e-3 and out['rms_theta_rad'] < 2e-3   # and it tracks


def test_without_the_bias_states_the_filter_is_overconfident(site, shipped):
    # the negative control: the same filter without the bias states fails the NEES bound
    runs = 2
    out = consistency(site, shipped.with_(bias_sigma=(0.0, 0.0, 0.0, 0.0)), runs=runs,
                      duration_s=DURATION_S, first_seed=11)
    assert out['nees'] > chi2_interval(3, runs)[1], out
