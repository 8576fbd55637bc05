import math

import numpy as np
import pytest

from lsvls_bringup.evaluation import (
    all_metrics,
    ANOVA_MIN_SAMPLES,
    chi2_interval,
    MIN_AMPLITUDE,
    nees,
    Series,
    signal_metrics,
)


def circle(t, radius=2.0, period=17.94, phase=0.0):
    w = 2 * math.pi / period
    phi = w * t + phase
    return Series(t=t, x=radius * np.cos(phi), y=radius * np.sin(phi),
                  theta=np.mod(phi + math.pi / 2 + math.pi, 2 * math.pi) - math.pi,
                  v_x=-radius * w * np.sin(phi), v_y=radius * w * np.cos(phi),
                  w=np.full_like(t, w))


def test_perfect_estimate_has_zero_error_and_passes_anova():
    t = np.arange(0, 36, 0.01)
    truth = circle(t)
    metrics = all_metrics(truth, circle(t))
    for m in metrics.values():
        assert m.rmse == pytest.approx(0.0, abs=1e-12)
    assert all(m.anova_passes for m in metrics.values() if m.name != 'w')


def test_amplitude_relative_error_of_a_known_offset():
    t = np.arange(0, 36, 0.01)
    truth = circle(t)
    est = circle(t)
    est = Series(t, est.x + 0.02, est.y, est.theta, est.v_x, est.v_y, est.w * 1.1)
    m = signal_metrics(truth, est, 'x')
    assert m.amplitude_relative_pct == pytest.approx(1.0, rel=1e-6)  # 2 cm of 2 m
    assert m.bias == pytest.approx(0.02)
    w = signal_metrics(truth, est, 'w')
    assert w.amplitude_relative_pct == pytest.approx(10.0, rel=1e-6)
    assert w.pointwise_relative_pct == pytest.approx(10.0, rel=1e-6)


def test_theta_error_wraps():
    t = np.arange(0, 10, 0.01)
    truth = circle(t)
    est = Series(t, truth.x, truth.y, truth.theta + 2 * math.pi + 0.01, truth.v_x, truth.v_y,
                 truth.w)
    m = signal_metrics(truth, est, 'theta')
    assert m.rmse == pytest.approx(0.01, rel=1e-6)


def test_pointwise_rule_skips_zero_crossings():
    t = np.arange(0, 17.94, 0.01)
    truth = circle(t)
    m = signal_metrics(truth, truth, 'x')
    assert 0.0 < m.pointwise_skipped_fraction < 0.1


def test_anova_detects_a_biased_constant():
    t = np.arange(0, 36, 0.01)
    truth = circle(t)
    noisy = truth.w + np.random.default_rng(1).normal(0, 0.01, t.size)
    est = Series(t, truth.x, truth.y, truth.theta, truth.v_x, truth.v_y, noisy + 0.02)
    assert not signal_metrics(truth, est, 'w').anova_passes


def test_nees_of_consistent_errors():
    rng = np.random.default_rng(2)
    cov = np.diag([1e-6, 4e-6, 1e-4])
    e = rng.multivariate_normal(np.zeros(3), cov, size=5000)
    values = nees(e, np.repeat(cov[None], 5000, axis=0))
    lo, hi = chi2_interval(3, 5000)
    assert lo < values.mean() < hi


def test_near_zero_amplitude_gives_no_relative_error():
    # the winder at rest: y, v_x, v_y, w are zero, their ratio to the truth is meaningless
    t = np.arange(0, 10, 0.01)
    rest = Series(t, np.full_like(t, 2.0), np.zeros_like(t), np.full_like(t, math.pi / 2),
                  np.zeros_like(t), np.zeros_like(t), np.full_like(t, 1e-3))
    noise = np.random.default_rng(3).normal(0.0, 1e-4, t.size)
    est = Series(t, rest.x + noise, rest.y + noise, rest.theta + noise, rest.v_x + noise,
                 rest.v_y + noise, rest.w + noise)
    metrics = all_metrics(rest, est)
    for name in ('y', 'v_x', 'v_y', 'w'):
        m = metrics[name]
        assert math.isnan(m.amplitude_relative_pct) and math.isnan(m.pointwise_relative_pct)
        assert f'below the {MIN_AMPLITUDE[name]:g}' in m.not_computed['amplitude_relative_pct']
        assert m.rmse == pytest.approx(1e-4, rel=0.1)
        assert m.anova_passes is not None
    assert metrics['x'].amplitude_relative_pct < 0.01 and not metrics['x'].not_computed


def test_anova_not_computed_on_few_samples_or_constant_groups():
    t = np.arange(0, 36, 0.01)
    truth = circle(t)
    short = Series(*(getattr(truth, f)[:ANOVA_MIN_SAMPLES - 1]
                     for f in ('t', 'x', 'y', 'theta', 'v_x', 'v_y', 'w')))
    m = signal_metrics(short, short, 'x')
    assert m.anova_passes is None and math.isnan(m.anova_f)
    assert f'only {ANOVA_MIN_SAMPLES - 1} samples' in m.not_computed['anova']
    assert m.rmse == 0.0 and 'errors' not in m.not_computed
    w = signal_metrics(truth, truth, 'w')  # constant truth, identical estimate
    assert w.anova_passes is None and 'constant' in w.not_computed['anova']


def test_non_finite_samples_are_left_out():
    t = np.arange(0, 36, 0.01)
    truth = circle(t)
    x = truth.x + 0.02
    x[::5] = np.nan
    est = Series(t, x, truth.y, truth.theta, truth.v_x, truth.v_y, truth.w)
    m = signal_metrics(truth, est, 'x')
    assert m.samples == t.size - len(range(0, t.size, 5))
    assert m.amplitude_relative_pct == pytest.approx(1.0, rel=1e-6)
    assert math.isfinite(m.anova_f)
    empty = signal_metrics(truth, Series(t, np.full_like(t, np.nan), truth.y, truth.theta,
                                         truth.v_x, truth.v_y, truth.w), 'x')
    assert math.isnan(empty.rmse) and 'finite' in empty.not_computed['errors']
    none = signal_metrics(truth.window(100, 101), truth.window(100, 101), 'x')
    assert none.not_computed['errors'] == 'no samples in the evaluation window'
