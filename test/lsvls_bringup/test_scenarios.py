"""The scenario suite: its scoring on synthetic runs, and the short suite (``--short``) on the
closed loop without ROS, asserted against the goals of issue 13 where they hold today and
against the measured level (with a margin) where they do not.
"""

import math

import numpy as np
import pytest

from lsvls_bringup.closed_loop import ClosedLoopRun
from lsvls_bringup.scenarios import (
    BEGIN_MARK,
    best_shift,
    END_MARK,
    full_suite,
    gaps_over,
    Goal,
    GOALS,
    longest_gap,
    markdown_table,
    NEES_BAND,
    run_suite,
    score_run,
    SHORT_DURATION_S,
    short_suite,
    truth_at,
    write_markdown,
)
from lsvls_core.route import CircularRoute

ROUTE = CircularRoute()


def synthetic_run(shift_s: float, sigma_m: float, seed: int = 3, dt: float = 0.01,
                  duration_s: float = 20.0) -> ClosedLoopRun:
    """Odometry that lags the truth by ``shift_s`` with Gaussian errors of ``sigma_m`` (x, y)
    and 1 mrad (theta), and the matching covariance.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(dt, duration_s, dt)
    truth = truth_at(ROUTE, t - shift_s)
    state = np.zeros((t.size, 16))
    state[:, 0] = truth[:, 0] + rng.normal(0.0, sigma_m, t.size)
    state[:, 1] = truth[:, 1] + rng.normal(0.0, sigma_m, t.size)
    state[:, 3] = truth[:, 2] + rng.normal(0.0, 1e-3, t.size)
    state[:, 7] = truth[:, 3] * 1.01
    cov = np.tile(np.diag([sigma_m ** 2, sigma_m ** 2, 1e-6]), (t.size, 1, 1))
    return ClosedLoopRun(t=t, state=state, covariance_xyt=cov,
                         from_measurement=np.ones(t.size, dtype=bool), counters={},
                         awake_s=np.zeros((0, 2)), duration_s=duration_s)


@pytest.mark.parametrize('shift_s', [0.004, -0.007, 0.0])
def test_best_shift_recovers_a_known_lag(shift_s):
    run = synthetic_run(shift_s, 1e-3)
    assert best_shift(ROUTE, run.t, run.state[:, :2]) == pytest.approx(shift_s, abs=2e-4)


def test_score_removes_the_shift_and_measures_a_consistent_filter():
    run = synthetic_run(0.004, 1e-3)
    m = score_run(run, ROUTE, settle_s=6.0)
    assert m['shift_ms'] == pytest.approx(4.0, abs=0.2)
    assert m['rmse_mm'] == pytest.approx(math.sqrt(2.0), rel=0.1)   # 1 mm per axis
    assert m['rmse_unshifted_mm'] > 2.0                # 4 ms at 0.7 m/s is 2.8 mm
    assert m['w_error_pct'] == pytest.approx(1.0, rel=1e-6)
    assert m['theta_rmse_deg'] == pytest.approx(math.degrees(1e-3), rel=0.1)
    assert 92.0 < m['nees_in_band_pct'] < 98.0         # 95 % for a consistent filter
    assert m['gap_ms'] == pytest.approx(10.0, abs=0.1)
    assert m['samples'] == int(np.sum(run.t >= 6.0))


def test_nees_band_is_two_sided():
    # an overcautious filter (covariance 100x too large) is outside the band too
    run = synthetic_run(0.0, 1e-3)
    run.covariance_xyt *= 100.0
    assert score_run(run, ROUTE)['nees_in_band_pct'] < 5.0
    assert NEES_BAND[0] == pytest.approx(0.2158, abs=1e-3)
    assert NEES_BAND[1] == pytest.approx(9.348, abs=1e-3)


def test_gap_includes_the_window_bounds_and_the_lost_end():
    assert longest_gap(np.array([1.0, 1.05, 1.1]), 1.0, 3.0) == pytest.approx(1.9)
    assert longest_gap(np.array([]), 6.0, 14.0) == pytest.approx(8.0)
    gaps = gaps_over(np.array([6.0, 6.1, 6.3]), 6.0, 6.4, 0.1)
    assert len(gaps) == 1 and gaps[0] == pytest.approx([6.1, 0.2])   # 0.1 s is not over 0.1
    run = synthetic_run(0.0, 1e-3)
    run.from_measurement[(run.t > 10.0) & (run.t < 10.5)] = False
    m = score_run(run, ROUTE)
    assert m['gap_ms'] == pytest.approx(505.0, abs=6.0)     # 10.00 (or 10.01) .. 10.50
    assert m['pub_gap_ms'] == pytest.approx(10.0, abs=0.1)


def test_goals_and_nan():
    g = Goal('x', 'x <= 1', 1.0, '<=')
    assert g.met(1.0) and not g.met(1.01) and not g.met(math.nan)
    assert not Goal('x', 'x < 1', 1.0, '<').met(1.0)
    assert Goal('x', 'x >= 1', 1.0, '>=').met(1.0)


def test_suite_names_are_unique_and_cover_the_issue():
    names = [s.name for s in full_suite()]
    assert len(names) == len(set(names))
    for required in ('nominal', 'noise_1.0px', 'noise_1.5px', 'noise_2.0px', 'jitter_15ms',
                     'offsets_15ms', 'drift_200ppm', 'ghosts_10pct', 'misses_10pct',
                     'burst_loss_20pct', 'dies_in_pair', 'speed_0.35', 'speed_1.00',
                     'realistic'):
        assert required in names
    assert sum(n.startswith('dead_') for n in names) == 16
    for s in full_suite():
        s.sim_params()                                 # every override is a valid SimParams


def test_write_markdown_replaces_only_the_generated_section(tmp_path):
    path = tmp_path / 'scenarios.md'
    path.write_text(f'# title\n\ntext before\n\n{BEGIN_MARK}\nold\n{END_MARK}\n\nafter\n')
    write_markdown(path, f'{BEGIN_MARK}\nnew\n{END_MARK}')
    text = path.read_text()
    assert 'old' not in text and 'new' in text
    assert text.startswith('# title\n\ntext before') and text.endswith('after\n')


# ------------------------------------------------------------------ the short suite
#: Goals the short suite does not meet today: the bound asserted instead (measured level with
#: a margin; a lower bound for the NEES fraction). Every other goal is asserted as met.
MISSED_TODAY = {
    'jitter_10ms': {'rmse_mm': 15.0, 'max_mm': 65.0, 'theta_rmse_deg': 0.4, 'gap_ms': 500.0,
                    'w_error_pct': 16.0, 'nees_in_band_pct': 25.0},
    'offsets_10ms': {'rmse_mm': 3.5, 'max_mm': 32.0, 'theta_rmse_deg': 0.18, 'gap_ms': 1200.0,
                     'nees_in_band_pct': 75.0, 'abs_shift_ms': 8.0},
    'dies_in_pair': {'gap_ms': 2000.0},
    'realistic': {'rmse_mm': 3.2, 'gap_ms': 2000.0},
}


@pytest.fixture(scope='module')
def short_results():
    return {r['name']: r for r in run_suite(short_suite(), SHORT_DURATION_S)}


@pytest.mark.slow
@pytest.mark.parametrize('name', [s.name for s in short_suite()])
def test_short_suite(short_results, name):
    """Each scenario of ``--short`` (14 s runs, scored after 6 s) meets every goal except the
    ones in ``MISSED_TODAY``, which are held at their measured level with a margin:

    * jitter_10ms (latency jitter 10 ms): misses every goal but the shift -- about 60 % of
      the marker sets are gated by the EKF and it restarts often (RMSE 9.4 mm, max 42 mm);
    * offsets_10ms (stamp offsets 10 ms): RMSE 2.1 mm, max 21 mm, a restart (gap 0.8 s),
      NEES in band 85 %, shift -5.2 ms;
    * dies_in_pair: the killed camera is replaced, but the filter restarts (gap 1.4 s);
    * realistic: RMSE 2.1 mm and a restart (gap 1.4 s).

    noise_1.0px meets the NEES goal narrowly (90.1 % in band).
    """
    r = short_results[name]
    m = r['metrics']
    missed = MISSED_TODAY.get(name, {})
    for goal in GOALS:
        value = m[goal.metric]
        if goal.metric in missed:
            bound = missed[goal.metric]
            ok = value >= bound if goal.relation == '>=' else value <= bound
            assert ok, f'{name}: {goal.metric} = {value:.3f}, worse than the level {bound}'
        else:
            assert goal.met(value), f'{name}: {goal.label} missed ({value:.3f})'
    table = markdown_table([r])
    assert table.count('✗') == sum(not v for v in r['goals'].values())
    if name == 'dies_in_pair':
        cid, t_kill = r['killed']
        assert t_kill >= 8.0 and r['causes']['sched_failures'] >= 1   # noticed and replaced


@pytest.mark.slow
def test_a_calibration_lap_repairs_cameras_mounted_a_centimetre_off():
    """mount_1cm (positions sigma 1 cm, axes 0.4 deg off the rig file): trusted as drawn the
    track is lost; after an 18 s calibration lap from the winder's markers (every camera
    awake) the shipped chain meets the accuracy goals on the next 9 s."""
    by_name = {s.name: s for s in full_suite()}
    raw, calibrated = run_suite([by_name['mount_1cm'], by_name['mount_1cm_calibrated']], 30.0)
    assert raw['metrics']['rmse_mm'] > 10.0
    m = calibrated['metrics']
    assert calibrated['settle_s'] == 21.0
    assert m['rmse_mm'] <= 2.0 and m['max_mm'] <= 20.0 and m['gap_ms'] <= 100.0, m
    assert m['abs_shift_ms'] <= 5.0 and m['theta_rmse_deg'] <= 0.1, m
    assert calibrated['counters']['cal_solves'] == 1
    assert calibrated['counters']['cal_anchor_epochs'] > 50
