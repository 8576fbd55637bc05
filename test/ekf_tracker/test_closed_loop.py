"""The EKF in the loop with winder_controller's plant and controller (offline, no ROS).

Truth = the plant (unicycle with actuator lag, steered by the controller), markers =
its true pose + the synthetic triangulation noise, every 10 ms; the controller reads
the EKF's prediction to the current time. Run as a script to print the numbers quoted
in docs/ekf_tracker.md: python test/ekf_tracker/test_closed_loop.py
"""

from collections import Counter
import math

import numpy as np
import pytest

from ekf_tracker import model
from ekf_tracker.filter import EkfConfig, WinderEkf
from ekf_tracker.odometry import twist_and_covariance
from lsvls_core.markers import MarkerLayout, rotation_z
from lsvls_core.route import CircularRoute
from winder_controller import controller_core as core_mod
from winder_controller import offline
from winder_controller import plant as plant_mod

ROUTE = CircularRoute()


def closed_loop(config, start='route', duration=40.0, seed=0):
    ekf = WinderEkf(config)
    layout = MarkerLayout()
    rng = np.random.default_rng(seed)
    log, outcomes = [], Counter()

    def measure(s):
        true_markers = layout.world_points(s.x, s.y, s.z, s.yaw)
        rot = rotation_z(math.atan2(s.y, s.x))
        covs, markers = np.empty((3, 3, 3)), np.empty((3, 3))
        for i in range(3):
            sig = rng.uniform(0.8, 1.5) * np.array([0.003, 0.002, 0.006])
            covs[i] = rot @ np.diag(sig ** 2) @ rot.T
            markers[i] = true_markers[i] + rot @ (sig * rng.standard_normal(3))
        outcome = ekf.update_markers(s.t, markers, covs)
        outcomes[outcome] += 1
        if not ekf.initialised:
            return None
        mean, cov = ekf.predict_at(s.t)
        assert np.isfinite(mean).all() and np.isfinite(cov).all()
        twist, _ = twist_and_covariance(mean, cov, 1e6)
        log.append((s.t, s.x, s.y, s.yaw, s.v, s.w, mean[0], mean[1], mean[3], twist[0],
                    twist[5]))
        return s.t, mean[0], mean[1], mean[3], twist[0], twist[5], max(cov[0, 0], cov[1, 1])

    if start == 'route':
        plant = plant_mod.WinderPlant.on_route(ROUTE, speed=ROUTE.speed)
    else:   # at rest, 0.5 m outside the route, heading along it
        plant = plant_mod.WinderPlant(initial=plant_mod.WinderState(0.0, 2.5, 0.0, 0.3,
                                                                    0.5 * math.pi, 0.0, 0.0))
    res = offline.run_closed_loop(plant, core_mod.WinderControllerCore(ROUTE), duration,
                                  control_period=0.01, measure=measure)
    return np.array(log), outcomes, res


def errors(log, lo, hi):
    e = log[(log[:, 0] >= lo) & (log[:, 0] < hi)]
    dth = np.array([model.wrap_pi(v) for v in e[:, 8] - e[:, 3]])
    return {'pos_mm': 1e3 * np.sqrt(np.mean((e[:, 6] - e[:, 1]) ** 2 + (e[:, 7] - e[:, 2]) ** 2)),
            'theta_mrad': 1e3 * np.sqrt(np.mean(dth ** 2)),
            'v_mmps': 1e3 * np.sqrt(np.mean((e[:, 9] - e[:, 4]) ** 2)),
            'w_mradps': 1e3 * np.sqrt(np.mean((e[:, 10] - e[:, 5]) ** 2))}


@pytest.mark.slow
@pytest.mark.parametrize('start', ['route', 'outside'])
def test_tuned_ekf_in_the_loop_tracks_and_steers(start):
    log, outcomes, res = closed_loop(EkfConfig.white_snap(), start, duration=60.0)
    steady = errors(log, 15.0, 60.0)
    assert steady['pos_mm'] < 2.0 and steady['theta_mrad'] < 5.0
    assert steady['v_mmps'] < 5.0 and steady['w_mradps'] < 20.0
    assert outcomes['reset_jump'] <= 5 and outcomes['invalid'] == 0
    # the controller's gentle gains settle the cross-track error with R / (k v) = 4.1 s
    cross = np.hypot(res.x, res.y) - ROUTE.radius
    assert np.sqrt(np.mean(cross[res.t > 40.0] ** 2)) < 0.005


if __name__ == '__main__':
    base = EkfConfig.white_snap()
    configs = {'tuned': base, 'tuned, theta density 1.3e-10 (bare circle)': base.with_(
        snap_density=base.snap_density[:3] + (1.32e-10,)), 'paper': EkfConfig.paper()}
    for start in ('route', 'outside'):
        for name, cfg in configs.items():
            log, outcomes, res = closed_loop(cfg, start, duration=60.0)
            cross = np.hypot(res.x, res.y) - ROUTE.radius
            ct = 1e3 * np.sqrt(np.mean(cross[res.t > 40.0] ** 2))
            for lo, hi in ((0.0, 5.0), (15.0, 60.0)):
                e = errors(log, lo, hi)
                print(f'| {start} | {name} | {lo:.0f}-{hi:.0f} s | {e["pos_mm"]:.2f} | '
                      f'{e["theta_mrad"]:.2f} | {e["v_mmps"]:.1f} | {e["w_mradps"]:.1f} | '
                      f'{outcomes["gated"]} / {outcomes["reset_jump"]} | {ct:.2f} |')
