"""Cost of one scheduler decision and of one frame check (pytest-benchmark)."""

import numpy as np
import pytest

from camera_scheduler.core import CameraScheduler, SchedulerConfig
from camera_scheduler.prediction import WinderEstimate


def _scheduler(site, policy):
    sched = CameraScheduler(site, SchedulerConfig(policy=policy))
    x, y, z, yaw, vx, vy, w = site.route.state_at(1.9)
    sched.update_estimate(WinderEstimate(t=1.9, x=x, y=y, z=z, yaw=yaw, vx=vx, vy=vy,
                                         yaw_rate=w, covariance=np.diag([2.5e-5] * 3)))
    return sched


@pytest.mark.parametrize('policy', ['footprint', 'sector'])
def test_benchmark_step(benchmark, site, policy):
    sched = _scheduler(site, policy)
    decisions = benchmark(sched.step, 1.9)
    assert len(decisions) == 16


def test_benchmark_frame_check(benchmark, site):
    sched = _scheduler(site, 'footprint')
    pts = site.markers.world_points(*site.route.state_at(1.9)[:4])
    blobs = np.column_stack([site.camera(3).project(pts), np.full(3, 3.0)])
    assert benchmark(sched.on_frame, 3, 1.9, blobs)
