import math

import numpy as np
import pytest

from ekf_tracker import model
from ekf_tracker import synthetic as syn
from ekf_tracker.filter import EkfConfig, WinderEkf
from lsvls_core.markers import MarkerLayout


def samples(duration=5.0, seed=0, **kw):
    kw.setdefault('drop_probability', 0.0)
    kw.setdefault('burst_rate_hz', 0.0)
    return list(syn.stream(syn.SyntheticConfig(duration_s=duration, seed=seed, **kw)))


def feed(ekf, data, mode='markers'):
    out = []
    for s in data:
        if mode == 'markers':
            out.append(ekf.update_markers(s.t, s.markers, s.covs))
        else:
            out.append(ekf.update_pose(s.t, s.pose, s.pose_cov))
    return out


def assert_finite(ekf):
    assert np.isfinite(ekf.state).all() and np.isfinite(ekf.covariance).all()
    assert np.allclose(ekf.covariance, ekf.covariance.T)
    assert np.linalg.eigvalsh(ekf.covariance).min() > 0


@pytest.mark.parametrize('mode', ['markers', 'pose'])
@pytest.mark.parametrize('config', [EkfConfig.white_snap(), EkfConfig.paper()],
                         ids=['white_snap', 'paper'])
def test_numpy_engine_equals_filterpy_reference(mode, config):
    data = samples(3.0, seed=4, drop_probability=0.1)
    fast, ref = WinderEkf(config), WinderEkf(config, engine='filterpy')
    assert feed(fast, data, mode) == feed(ref, data, mode)
    assert np.allclose(fast.state, ref.state, rtol=1e-9, atol=1e-12)
    assert np.allclose(fast.covariance, ref.covariance, rtol=1e-7, atol=1e-15)


def test_initialisation_from_two_fixes_is_their_difference():
    ekf = WinderEkf(EkfConfig.white_snap(init_fixes=2))
    data = samples(1.0)
    assert ekf.update_markers(data[0].t, data[0].markers, data[0].covs) == 'init_pending'
    assert not ekf.initialised
    with pytest.raises(RuntimeError):
        ekf.predict_at(1.0)
    assert ekf.update_markers(data[1].t, data[1].markers, data[1].covs) == 'initialised'
    dt = data[1].t - data[0].t
    assert ekf.time == data[1].t
    assert np.allclose(ekf.state[:4], data[1].pose)
    d = data[1].pose - data[0].pose
    assert np.allclose(ekf.state[4:8], d / dt)
    # the claimed velocity variance covers the two-point difference and the acceleration
    sigma_acc = EkfConfig.white_snap().init_sigma_acc[0]
    assert ekf.covariance[4, 4] == pytest.approx(
        (data[0].pose_cov[0, 0] + data[1].pose_cov[0, 0]) / dt ** 2
        + sigma_acc ** 2 * dt ** 2 / 4.0, rel=0.01)
    assert_finite(ekf)


def test_initialisation_from_a_fit_of_the_first_fixes():
    n = EkfConfig.white_snap().init_fixes
    errors, sigmas, two_fix = [], [], []
    for seed in range(30):
        data = samples(0.5, seed=seed)
        ekf = WinderEkf(EkfConfig.white_snap())
        out = feed(ekf, data[:n])
        assert out == ['init_pending'] * (n - 1) + ['initialised']
        assert ekf.time == data[n - 1].t
        errors.append(ekf.state[4:8] - data[n - 1].truth[4:8])
        sigmas.append(np.sqrt(np.diag(ekf.covariance)[4:8]))
        pair = WinderEkf(EkfConfig.white_snap(init_fixes=2))
        feed(pair, data[n - 2:n])
        two_fix.append(pair.state[4:8] - data[n - 1].truth[4:8])
        assert_finite(ekf)
    errors, sigmas, two_fix = map(np.array, (errors, sigmas, two_fix))
    # the claimed sigmas cover the velocity errors (x, y, theta rate) ...
    z = errors / sigmas
    assert np.sqrt(np.mean(z[:, [0, 1, 3]] ** 2)) < 1.5
    # ... and the fit is several times better than the difference of two fixes
    rms = np.sqrt(np.mean(errors ** 2, axis=0))
    rms_two = np.sqrt(np.mean(two_fix ** 2, axis=0))
    assert (rms[[0, 1, 3]] * 4 < rms_two[[0, 1, 3]]).all()


def test_converges_and_tracks_the_circle():
    ekf = WinderEkf(EkfConfig.white_snap())
    data = samples(10.0)
    feed(ekf, data)
    err = ekf.state - data[-1].truth
    assert np.hypot(err[0], err[1]) < 0.003
    assert abs(err[3]) < 0.005
    assert np.hypot(err[4], err[5]) < 0.02
    assert abs(err[7]) < 0.01
    assert ekf.counters['applied'] == len(data) - ekf.config.init_fixes


def test_theta_stays_continuous_over_laps_with_wrapped_measurements():
    # 2.2 laps; pose mode measurements carry theta wrapped to (-pi, pi]
    data = samples(40.0, burst_rate_hz=0.0)
    ekf = WinderEkf(EkfConfig.white_snap())
    thetas = []
    for s in data:
        assert -math.pi < s.pose[3] <= math.pi
        ekf.update_pose(s.t, s.pose, s.pose_cov)
        if ekf.initialised:
            thetas.append(ekf.state[3])
    assert np.max(np.abs(np.diff(thetas))) < 0.05           # never jumps by 2 pi
    assert thetas[-1] - thetas[0] > 4 * math.pi
    assert abs(model.wrap_pi(ekf.state[3] - data[-1].truth[3])) < 0.01
    assert ekf.counters['gated'] <= 0.002 * len(data)        # gate at p = 0.9999


def test_predict_at_does_not_mutate_and_matches_the_model():
    ekf = WinderEkf(EkfConfig.white_snap())
    feed(ekf, samples(3.0))
    x0, p0, t0 = ekf.state, ekf.covariance, ekf.time
    mean, cov = ekf.predict_at(t0 + 0.5)
    assert np.array_equal(ekf.state, x0) and np.array_equal(ekf.covariance, p0)
    f = model.transition_matrix(0.5)
    assert np.allclose(mean, f @ x0)
    assert np.allclose(cov, f @ p0 @ f.T + model.white_snap_q(0.5, ekf.config.snap_density))
    assert np.trace(cov) > np.trace(p0)
    back_mean, back_cov = ekf.predict_at(t0 - 0.1)
    assert np.allclose(back_mean, model.transition_matrix(-0.1) @ x0)
    assert np.all(np.linalg.eigvalsh(back_cov) > 0)


def test_paper_q_is_added_once_per_step():
    ekf = WinderEkf(EkfConfig.paper())
    feed(ekf, samples(1.0))
    _, cov = ekf.predict_at(ekf.time + 0.01)
    f = model.transition_matrix(0.01)
    q = np.diag([0.01, 0.01, 0.01, 0.001] * 4)
    assert np.allclose(cov, f @ ekf.covariance @ f.T + q)
    assert np.allclose(ekf.predict_at(ekf.time)[1], ekf.covariance)


def test_outlier_is_gated_and_counted():
    ekf = WinderEkf(EkfConfig.white_snap())
    data = samples(4.0)
    feed(ekf, data[:300])
    bad = data[300]
    x_before = ekf.state
    assert ekf.update_markers(bad.t, bad.markers + [0.05, 0.0, 0.0], bad.covs) == 'gated'
    assert ekf.counters['gated'] == 1
    assert ekf.last_accept_time == data[299].t
    feed(ekf, data[301:])
    assert np.hypot(*(ekf.state[:2] - data[-1].truth[:2])) < 0.003
    assert not np.array_equal(x_before, ekf.state)


def test_late_measurement_is_applied_at_its_stamp():
    data = samples(3.0, seed=2)
    in_order = WinderEkf(EkfConfig.white_snap())
    feed(in_order, data)
    swapped = list(data)
    k = 200
    swapped.insert(k + 3, swapped.pop(k))        # one measurement arrives 30 ms late
    ekf = WinderEkf(EkfConfig.white_snap())
    outcomes = feed(ekf, swapped)
    assert outcomes.count('replayed') == 1
    assert ekf.counters['replayed'] == 1
    assert np.allclose(ekf.state, in_order.state, rtol=1e-9, atol=1e-12)
    assert np.allclose(ekf.covariance, in_order.covariance, rtol=1e-9, atol=1e-15)


def test_too_late_measurement_is_rejected():
    data = samples(3.0)
    ekf = WinderEkf(EkfConfig.white_snap())
    feed(ekf, data[:250])
    x = ekf.state
    old = data[200]                               # 0.5 s late: beyond history_s 0.3 s
    assert ekf.update_markers(old.t, old.markers, old.covs) == 'late'
    assert ekf.counters['late'] == 1
    assert np.array_equal(ekf.state, x)


@pytest.mark.parametrize('breakage', ['nan_marker', 'inf_stamp', 'nan_cov', 'not_pd',
                                      'asymmetric', 'shape', 'missing_cov', 'degenerate'])
def test_bad_marker_input_is_rejected_and_counted(breakage):
    ekf = WinderEkf(EkfConfig.white_snap())
    data = samples(2.0)
    feed(ekf, data[:100])
    s = data[100]
    markers, covs, t = s.markers.copy(), s.covs.copy(), s.t
    if breakage == 'nan_marker':
        markers[1, 2] = np.nan
    elif breakage == 'inf_stamp':
        t = math.inf
    elif breakage == 'nan_cov':
        covs[0, 0, 0] = np.nan
    elif breakage == 'not_pd':
        covs[2] = np.diag([1e-6, -1e-6, 1e-6])
    elif breakage == 'asymmetric':
        covs[1, 0, 1] += 1e-5
    elif breakage == 'shape':
        markers = markers[:2]
    elif breakage == 'missing_cov':
        covs = None
    elif breakage == 'degenerate':
        markers[2] = 0.5 * (markers[0] + markers[1])
    x = ekf.state
    assert ekf.update_markers(t, markers, covs) == 'invalid'
    assert ekf.counters['invalid'] == 1
    assert np.array_equal(ekf.state, x)
    feed(ekf, data[101:])
    assert_finite(ekf)


def test_bad_pose_input_is_rejected_and_counted():
    ekf = WinderEkf(EkfConfig.white_snap())
    data = samples(2.0)
    feed(ekf, data[:100], 'pose')
    s = data[100]
    assert ekf.update_pose(s.t, [np.nan, 0, 0, 0], s.pose_cov) == 'invalid'
    assert ekf.update_pose(s.t, s.pose, -s.pose_cov) == 'invalid'
    assert ekf.update_pose(s.t, s.pose, np.zeros((4, 4))) == 'invalid'
    assert ekf.update_pose(s.t, s.pose[:3], s.pose_cov) == 'invalid'
    assert ekf.counters['invalid'] == 4
    # the paper preset ignores the covariance but still checks a given one
    paper = WinderEkf(EkfConfig.paper())
    assert paper.update_pose(s.t, s.pose) == 'init_pending'
    assert paper.update_pose(s.t + 0.01, s.pose, np.full((4, 4), np.nan)) == 'invalid'


def test_time_going_backwards_restarts_the_filter():
    ekf = WinderEkf(EkfConfig.white_snap())
    data = samples(6.0)
    feed(ekf, data[:500])                              # up to t = 5 s
    # a restarted simulator: stamps from 0 again
    restarted = samples(1.0, seed=9)
    out = feed(ekf, restarted)
    n = ekf.config.init_fixes
    assert out[:n] == ['reset_time_backwards'] + ['init_pending'] * (n - 2) + ['initialised']
    assert ekf.counters['reset_time_backwards'] == 1
    assert ekf.time == restarted[-1].t
    assert np.hypot(*(ekf.state[:2] - restarted[-1].truth[:2])) < 0.005
    assert_finite(ekf)


def test_gap_of_seconds_reinitialises():
    ekf = WinderEkf(EkfConfig.white_snap())
    data = samples(10.0)
    before = [s for s in data if s.t < 3.0]
    after = [s for s in data if s.t > 6.0]
    feed(ekf, before)
    out = feed(ekf, after)
    n = ekf.config.init_fixes
    assert out[:n] == ['reset_gap'] + ['init_pending'] * (n - 2) + ['initialised']
    assert ekf.counters['reset_gap'] == 1
    assert np.hypot(*(ekf.state[:2] - data[-1].truth[:2])) < 0.003
    assert_finite(ekf)


def test_short_gap_is_bridged_without_reset():
    ekf = WinderEkf(EkfConfig.white_snap())
    data = samples(6.0)
    out = feed(ekf, [s for s in data if not 2.0 < s.t < 2.6])
    assert 'reset_gap' not in out and ekf.counters['gated'] == 0


def test_jump_of_metres_reinitialises_after_consecutive_gates():
    ekf = WinderEkf(EkfConfig.white_snap())
    data = samples(6.0)
    feed(ekf, data[:300])
    shift = np.array([1.5, -2.0, 0.0])
    out = []
    for s in data[300:]:
        out.append(ekf.update_markers(s.t, s.markers + shift, s.covs))
        assert np.isfinite(ekf.state).all()
    n = ekf.config.max_consecutive_gated
    assert out[:n - 1] == ['gated'] * (n - 1)
    assert out[n - 1] == 'reset_jump'
    assert ekf.counters['reset_jump'] == 1
    assert set(out[n:]) == {'applied'}
    assert np.hypot(*(ekf.state[:2] - (data[-1].truth[:2] + shift[:2]))) < 0.003
    assert_finite(ekf)


def test_repeated_stamp_is_applied_without_prediction():
    ekf = WinderEkf(EkfConfig.white_snap())
    data = samples(1.0)
    feed(ekf, data[:50])
    s = data[50]
    assert ekf.update_markers(s.t, s.markers, s.covs) == 'applied'
    p1 = ekf.covariance
    assert ekf.update_markers(s.t, s.markers, s.covs) == 'applied'
    assert np.trace(ekf.covariance) < np.trace(p1)


def test_marker_layout_from_config_is_used():
    layout = MarkerLayout(rear_separation=0.6, front_offset=0.8)
    cfg = syn.SyntheticConfig(duration_s=4.0, layout=layout, drop_probability=0.0,
                              burst_rate_hz=0.0)
    data = list(syn.stream(cfg))
    good = WinderEkf(EkfConfig.white_snap(markers=layout))
    wrong = WinderEkf(EkfConfig.white_snap())
    feed(good, data)
    feed(wrong, data)
    assert good.counters['gated'] == 0
    assert good.nis_mean() < 12
    assert wrong.counters['gated'] > 0.5 * len(data)   # the front offset is 0.3 m off


def test_config_validation():
    with pytest.raises(ValueError):
        EkfConfig(process_model='nope')
    with pytest.raises(ValueError):
        EkfConfig(snap_density=(1.0, 1.0, 1.0))
    with pytest.raises(ValueError):
        EkfConfig(max_gap_s=-1.0)
    with pytest.raises(ValueError):
        EkfConfig(gate_probability=0.0)
    with pytest.raises(ValueError):
        WinderEkf(engine='torch')


BIASED = EkfConfig.white_snap(bias_sigma=(6e-4, 6e-4, 4e-4, 3e-4), bias_time_constant_s=1.5)


@pytest.mark.parametrize('mode', ['markers', 'pose'])
def test_bias_states_numpy_engine_equals_filterpy_reference(mode):
    data = samples(3.0, seed=5, drop_probability=0.1)
    fast, ref = WinderEkf(BIASED), WinderEkf(BIASED, engine='filterpy')
    assert fast.dim == ref.dim == 20 and WinderEkf(EkfConfig.white_snap()).dim == 16
    assert feed(fast, data, mode) == feed(ref, data, mode)
    assert np.allclose(fast.state, ref.state, rtol=1e-9, atol=1e-12)
    assert np.allclose(fast.covariance, ref.covariance, rtol=1e-7, atol=1e-15)
    assert_finite(fast)


def test_bias_states_are_a_stationary_gauss_markov_process():
    ekf = WinderEkf(BIASED)
    sigma = np.array(BIASED.bias_sigma)
    for dt in (0.01, 0.4, 3.0):
        f, q = ekf.transition_and_noise(dt)
        a = math.exp(-dt / 1.5)
        assert np.allclose(np.diag(f)[model.BIAS], a)
        assert np.allclose(f[:16, :16], model.transition_matrix(dt))
        assert not f[model.BIAS, :16].any() and not f[:16, model.BIAS].any()
        # a bias at its stationary variance keeps it
        assert np.allclose(a * a * sigma ** 2 + np.diag(q)[model.BIAS], sigma ** 2)


def test_a_fit_start_splits_pose_and_bias():
    data = samples(1.0, seed=6)
    ekf = WinderEkf(BIASED)
    feed(ekf, data[:BIASED.init_fixes])
    assert ekf.initialised
    p = ekf.covariance
    bias_var = np.array(BIASED.bias_sigma) ** 2
    # the fixes measure pose + bias: pose and bias are anti-correlated by the bias variance
    assert np.allclose(np.diag(p)[model.BIAS], bias_var)
    assert np.allclose(np.diag(p[model.POS, model.BIAS]), -bias_var)
    assert (np.diag(p)[:4] > bias_var).all()
    assert_finite(ekf)
