"""Cost of one scheduler decision (16 cameras) and of one frame check (pytest-benchmark).

Targets are ratios to a reference timed in the same process (test/benchmarks/conftest.py):

* a decision (``CameraScheduler.step``) against ``plain_footprints``: the nominal markers
  of the decision's prediction horizon (every ``horizon_step_s`` up to the longest horizon,
  plus the release look-ahead) projected into all 16 cameras, and their clearance to the
  image edges, in plain numpy. The decision adds the CTRV prediction with its covariance,
  the covariance-inflated clearances, the policies' rules and the failure checks;
* a frame check (``on_frame``) against ``plain_frame_check``: the markers extrapolated to
  the frame time on the circle, projected into the camera, every blob's distance to every
  marker and the gate, in plain numpy. The check adds the validation of the frame, the
  predicted covariance and the matching with its sigma.

Measured by ``make bench`` on this 2-core VM, four runs at load average 1.5-2.6 (lowest -
highest ratio), and the targets, about 1.5 x the highest (docs/performance.md, "make bench"):

* step / plain numpy footprints: footprint policy 3.28 - 3.44 (target 5), sector policy
  3.36 - 3.69 (target 5.5); the step itself 0.71-0.80 ms, the plain footprints 0.21-0.23 ms;
* on_frame / plain numpy check: 6.46 - 6.67 (target 10); 0.22-0.25 ms against 0.034-0.037 ms.
"""

import math

import numpy as np
import pytest

from camera_scheduler.core import CameraScheduler, SchedulerConfig
from camera_scheduler.prediction import WinderEstimate

T = 1.9
STEP_TARGET = {'footprint': 5.0, 'sector': 5.5}
FRAME_CHECK_TARGET = 10.0


def _scheduler(site, policy):
    sched = CameraScheduler(site, SchedulerConfig(policy=policy))
    x, y, z, yaw, vx, vy, w = site.route.state_at(T)
    sched.update_estimate(WinderEstimate(t=T, x=x, y=y, z=z, yaw=yaw, vx=vx, vy=vy,
                                         yaw_rate=w, covariance=np.diag([2.5e-5] * 3)))
    return sched


def plain_footprints(site, sched):
    """The plain numpy footprint check of one decision of ``sched`` (module doc)."""
    cfg = sched.config
    h_max = max(sched.horizon(cid) for cid in site.camera_ids)
    n = max(int(math.ceil(h_max / cfg.horizon_step_s)), 1)
    taus = np.concatenate([np.linspace(0.0, h_max, n + 1), [cfg.release_lookahead_s]])
    points = np.vstack([site.markers.world_points(*site.route.state_at(T + tau)[:4])
                        for tau in taus])                       # (3 S, 3)
    homogeneous = np.column_stack([points, np.ones(len(points))]).T
    cams = [(c.projection_matrix, c.width, c.height) for c in site.cameras]

    def check():
        clearance = np.empty((len(cams), len(taus)))
        for i, (p, width, height) in enumerate(cams):
            uvw = p @ homogeneous
            u, v = uvw[0] / uvw[2], uvw[1] / uvw[2]
            edge = np.minimum(np.minimum(u, width - u), np.minimum(v, height - v))
            clearance[i] = np.where(uvw[2] > 0, edge, -np.inf).reshape(-1, 3).min(axis=1)
        return clearance
    return check


@pytest.mark.parametrize('policy', ['footprint', 'sector'])
def test_benchmark_step(benchmark, ratio, site, policy):
    sched = _scheduler(site, policy)
    decisions = benchmark(sched.step, T)
    assert len(decisions) == 16
    ratio(lambda: sched.step(T), plain_footprints(site, sched), STEP_TARGET[policy],
          label='step / plain numpy footprints')


def test_benchmark_frame_check(benchmark, ratio, site):
    sched = _scheduler(site, 'footprint')
    pts = site.markers.world_points(*site.route.state_at(T)[:4])
    blobs = np.column_stack([site.camera(3).project(pts), np.full(3, 3.0)])
    assert benchmark(sched.on_frame, 3, T, blobs)
    route, body = site.route, site.markers.body_points
    p3 = site.camera(3).projection_matrix
    gate = sched.config.blob_gate_px

    def plain_frame_check():
        phi = route.start_azimuth + route.angular_rate * T       # on the circle, at the frame
        yaw = phi + 0.5 * math.pi
        c, s = math.cos(yaw), math.sin(yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        centre = np.array([route.centre_x + route.radius * math.cos(phi),
                           route.centre_y + route.radius * math.sin(phi), route.height])
        world = body @ rot.T + centre
        uvw = p3 @ np.column_stack([world, np.ones(3)]).T
        uv = (uvw[:2] / uvw[2]).T
        dist = np.linalg.norm(uv[:, None, :] - blobs[None, :, :2], axis=2)
        return bool(np.all(dist.min(axis=1) <= gate))

    assert plain_frame_check()
    ratio(lambda: sched.on_frame(3, T, blobs), plain_frame_check, FRAME_CHECK_TARGET,
          label='on_frame / plain numpy check')
