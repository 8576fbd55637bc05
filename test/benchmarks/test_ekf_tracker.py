"""Cost of one EKF predict + update step (run: pytest test/benchmarks/test_ekf_tracker.py
--benchmark-enable). Target <= 150 us per step in this Python process."""

import numpy as np
import pytest

from ekf_tracker import synthetic as syn
from ekf_tracker.conversions import cloud_from_markers, markers_from_cloud, odometry_from_filter
from ekf_tracker.filter import EkfConfig, WinderEkf
from ekf_tracker.presets import preset_config

#: tuned = EkfConfig.tuned() (16 states); shipped = params/ekf_tuned.yaml's preset with its
#: four bias states (20 states, R x 1.25); paper = the paper's noise
CONFIGS = {'tuned': EkfConfig.tuned, 'shipped': lambda: preset_config('tuned'),
           'paper': EkfConfig.paper}

ROUNDS = 4000
SAMPLES = list(syn.stream(syn.SyntheticConfig(duration_s=60.0, drop_probability=0.0,
                                              burst_rate_hz=0.0)))


def stepper(mode, engine, config):
    ekf = WinderEkf(config, engine=engine)
    for s in SAMPLES[:200]:                      # initialised and converged
        ekf.update_markers(s.t, s.markers, s.covs)
    it = iter(SAMPLES[200:])
    if mode == 'markers':
        def step():
            s = next(it)
            return ekf.update_markers(s.t, s.markers, s.covs)
    else:
        def step():
            s = next(it)
            return ekf.update_pose(s.t, s.pose, s.pose_cov)
    return ekf, step


@pytest.mark.parametrize('engine', ['numpy', 'filterpy'])
@pytest.mark.parametrize('mode', ['markers', 'pose'])
@pytest.mark.parametrize('preset', list(CONFIGS))
def test_predict_update_step(benchmark, mode, engine, preset):
    config = CONFIGS[preset]()
    ekf, step = stepper(mode, engine, config)
    assert benchmark.pedantic(step, rounds=ROUNDS, iterations=1) == 'applied'
    assert ekf.counters['gated'] <= 2


@pytest.mark.parametrize('preset', ['tuned', 'shipped'])
def test_predict_at(benchmark, preset):
    ekf, _ = stepper('markers', 'numpy', CONFIGS[preset]())
    t = ekf.time + 0.005
    mean, _ = benchmark(ekf.predict_at, t)
    assert np.isfinite(mean).all()


def test_odometry_message(benchmark):
    ekf, _ = stepper('markers', 'numpy', EkfConfig.tuned())
    msg = benchmark(odometry_from_filter, ekf.time, 'map', 'winder_base', ekf.state,
                    ekf.covariance)
    assert msg.child_frame_id == 'winder_base'


def test_markers_from_cloud(benchmark):
    s = SAMPLES[0]
    msg = cloud_from_markers(s.t, s.markers, s.covs)
    _, markers, _ = benchmark(markers_from_cloud, msg)
    assert np.array_equal(markers, s.markers)
