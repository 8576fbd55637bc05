"""The report's recovery numbers: the fix after a marker blackout, the largest odometry gap."""

import math

import numpy as np

from lsvls_bringup.evaluation import Series
from lsvls_bringup.run_evaluation import fix_back_after, FIX_HOLD_S


def _series(t, x):
    zero = np.zeros_like(t)
    return Series(t, x, zero, zero, zero, zero, zero)


def test_the_fix_is_back_when_the_error_stays_small_for_the_hold_time():
    t = np.arange(0.0, 10.0, 0.01)
    truth = _series(t, 0.5 * t)
    err = np.where((t > 4.0) & (t < 5.3), 0.05, 0.001)      # lost from 4 s to 5.3 s
    err[(t > 5.5) & (t < 5.52)] = 0.02                       # one more bad moment
    est = _series(t, 0.5 * t + err)
    assert math.isclose(fix_back_after(truth, est, 5.0), 0.52, abs_tol=0.011)
    assert fix_back_after(truth, est, 1.0) == 0.0


def test_no_fix_while_the_odometry_has_gaps_or_ends():
    t = np.arange(0.0, 10.0, 0.01)
    truth = _series(t, 0.5 * t)
    keep = (t < 5.0) | (t > 6.0) & ((t < 6.2) | (t > 7.0))  # odometry stops 6.2 s - 7 s
    est = _series(t[keep], 0.5 * t[keep])
    assert math.isclose(fix_back_after(truth, est, 5.0), 2.0, abs_tol=0.011)
    assert fix_back_after(truth, est, 10.0 - FIX_HOLD_S / 2) == math.inf
    assert fix_back_after(truth, _series(t, 0.5 * t + 1.0), 2.0) == math.inf
