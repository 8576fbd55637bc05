"""The pacer of the simulated time (ROS-free)."""

import math

import pytest

from winder_controller.pacing import Pacer, PacingConfig


def test_the_simulated_time_slows_while_a_node_is_behind_and_recovers():
    cfg = PacingConfig(max_scale=1.0, min_scale=0.1, lag_high_s=0.1, lag_low_s=0.05,
                       decrease=0.5, increase=2.0, period_s=1.0)
    pacer = Pacer(cfg, start_wall_s=0.0)
    pacer.observe(0.02)
    pacer.observe(0.3)                       # the worst lag of the period counts
    assert pacer.update(0.5) == 1.0          # not a period yet
    assert pacer.update(1.0) == 0.5 and pacer.last_worst_s == 0.3
    pacer.observe(0.2)
    assert pacer.update(2.0) == 0.25
    for k in range(3, 10):
        pacer.observe(1.0)
        pacer.update(float(k))
    assert pacer.scale == 0.1                # floor
    pacer.observe(0.07)                      # between the thresholds: kept
    assert pacer.update(10.0) == 0.1
    pacer.observe(math.nan)                  # ignored: no lag reported speeds up
    assert pacer.update(11.0) == pytest.approx(0.2)
    for k in range(12, 20):
        pacer.observe(0.01)
        pacer.update(float(k))
    assert pacer.scale == 1.0                # ceiling
    assert pacer.changes >= 5


@pytest.mark.parametrize('kwargs', [dict(min_scale=2.0), dict(lag_low_s=0.5),
                                    dict(decrease=1.0), dict(increase=0.9),
                                    dict(period_s=0.0), dict(max_scale=math.nan)])
def test_bad_pacing_config_is_refused(kwargs):
    with pytest.raises(ValueError):
        PacingConfig(**kwargs)
