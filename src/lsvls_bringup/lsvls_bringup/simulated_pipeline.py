"""The estimator on the simulated system, without ROS: simulated cameras -> sync -> triangulation
-> EKF, in one process and as fast as the CPU allows.

* Truth: the winder on the rig's route (``wiimote_driver.sim_backend.ScriptedTruth``).
* Cameras: ``wiimote_driver.sim_backend.SimulatedWiimote``, the model behind the driver's
  ``sim`` backend (free-running clocks with phase, drift and a constant stamp offset,
  transport latency and its jitter, frame drops, pixel noise and rounding), switched on
  and off as the scheduler's offline simulation (``camera_scheduler.simulation``) decides.
* Estimator: the cores the nodes wrap -- ``FrameSynchroniser`` fed at each frame's arrival
  time, ``Triangulator``, ``WinderEkf`` -- with an EKF configuration from the preset files
  in params/ (``lsvls_bringup.core_configs.ekf_config``): the shipped parameters.

What it leaves out of the full graph: DDS, the latency of the nodes, and the route
controller's steering (the truth is the scripted circle). It is the consistency check of
the shipped filter on the simulated measurements (test/lsvls_bringup/test_pipeline_consistency.py)
and ``python -m lsvls_bringup.simulated_pipeline [--runs 8] [--duration 25]`` prints it.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import math
import sys

import numpy as np

from ekf_tracker.filter import EkfConfig, WinderEkf
from ekf_tracker.model import OMEGA, THETA, VEL
from lsvls_bringup.evaluation import chi2_interval, nees
from lsvls_bringup.offline import estimate_frame, pipeline_counters
from lsvls_core.markers import wrap_angle
from lsvls_core.rig import Site

#: Host-time step of the event loop, s (frames are pushed in arrival order within a step).
STEP_S = 0.002
#: Indices of x, y and theta in the EKF state.
XY_THETA = [0, 1, THETA]


@dataclass
class PipelineRun:
    """EKF posteriors at the frame-set epochs after the burn-in, with the truth.

    t : (N,) s, set epochs
    truth : (N, 7) x, y, z (m), theta (rad, continuous), vx, vy (m/s), w (rad/s)
    state : (N, dim) EKF state after the update at t
    covariance_xyt : (N, 3, 3) EKF covariance over x, y, theta
    nis : (M,) NIS of the applied marker updates (9 dof)
    counters : sync_*, tri_* and ekf_* counters of the run
    """

    t: np.ndarray
    truth: np.ndarray
    state: np.ndarray
    covariance_xyt: np.ndarray
    nis: np.ndarray
    counters: dict

    def errors_xyt(self) -> np.ndarray:
        """(N, 3) estimate - truth of x, y (m) and theta (rad, wrapped)."""
        return np.column_stack([self.state[:, 0] - self.truth[:, 0],
                                self.state[:, 1] - self.truth[:, 1],
                                wrap_angle(self.state[:, THETA] - self.truth[:, 3])])

    def nees_xyt(self) -> np.ndarray:
        """(N,) NEES over x, y, theta of the filter's own covariance (3 dof)."""
        return nees(self.errors_xyt(), self.covariance_xyt)


def run_simulated_pipeline(site: Site, config: EkfConfig, *, duration_s: float, seed: int,
                           burn_in_s: float = 5.0, sim_params=None) -> PipelineRun:
    """One run of ``duration_s`` s with noise seed ``seed`` (see the module doc)."""
    from camera_scheduler.simulation import simulate
    from lsvls_bringup import core_configs
    from triangulation.sync import FrameSynchroniser
    from triangulation.triangulate import Triangulator
    from wiimote_driver.sim_backend import ScriptedTruth, SimulatedWiimote

    # default: the camera model as params/wiimote_driver.yaml ships it
    params = sim_params or core_configs.sim_params(site)
    route = site.route
    schedule = simulate(site, laps=duration_s / route.lap_period,
                        wake_delay_s=params.wake_delay_s, seed=seed)
    truth = ScriptedTruth(route, site.markers)
    cameras = {c.camera_id: SimulatedWiimote(c, truth, params, seed=seed) for c in site.cameras}
    sync = FrameSynchroniser(site.camera_ids, core_configs.sync_config())
    tri = Triangulator(site, core_configs.triangulator_config())
    ekf = WinderEkf(config)
    awake = {cid: True for cid in cameras}
    rows, nis = [], []
    tick = 0
    for step in range(1, int(round(duration_s / STEP_S)) + 1):
        now = step * STEP_S
        while tick < schedule.times.size and schedule.times[tick] <= now:
            for c, cid in enumerate(schedule.camera_ids):
                on = bool(schedule.enabled[tick, c])
                if on != awake[cid]:
                    awake[cid] = on
                    cameras[cid].set_enabled(on, float(schedule.times[tick]))
                    sync.set_camera_awake(cid, on)
            tick += 1
        frames = [f for cam in cameras.values() for f in cam.frames_until(now)]
        frames.sort(key=lambda f: f.arrival_time)
        for frame in frames:
            for result, outcome in estimate_frame(sync, tri, ekf, frame.camera_id, frame.stamp,
                                                  frame.blobs, frame.arrival_time):
                if result is None or not ekf.initialised or result.stamp < burn_in_s:
                    continue
                if outcome == 'applied':
                    nis.append(ekf.last_nis)
                if outcome in ('applied', 'replayed'):
                    rows.append((result.stamp, route.state_at(result.stamp), ekf.state,
                                 ekf.covariance[np.ix_(XY_THETA, XY_THETA)]))
    counters = pipeline_counters(sync, tri, ekf)
    if not rows:
        raise RuntimeError(f'simulated pipeline: no estimate after {burn_in_s} s ({counters})')
    return PipelineRun(t=np.array([r[0] for r in rows]), truth=np.array([r[1] for r in rows]),
                       state=np.array([r[2] for r in rows]),
                       covariance_xyt=np.array([r[3] for r in rows]), nis=np.array(nis),
                       counters=counters)


def consistency(site: Site, config: EkfConfig, *, runs: int, duration_s: float,
                burn_in_s: float = 5.0, first_seed: int = 1) -> dict[str, float]:
    """Mean over ``runs`` of the time-averaged NEES (x, y, theta) and NIS (markers), their
    95 % bounds, and the RMS errors over all runs.
    """
    nees_runs, nis, errs, vel, omega, resets = [], [], [], [], [], 0
    for seed in range(first_seed, first_seed + runs):
        run = run_simulated_pipeline(site, config, duration_s=duration_s, seed=seed,
                                     burn_in_s=burn_in_s)
        nees_runs.append(float(run.nees_xyt().mean()))
        nis.append(float(run.nis.mean()))
        errs.append(run.errors_xyt())
        vel.append(run.state[:, VEL][:, :2] - run.truth[:, 4:6])
        omega.append(run.state[:, OMEGA] - run.truth[:, 6])
        resets += sum(v for k, v in run.counters.items() if k.startswith('ekf_reset'))
    e, v, w = np.concatenate(errs), np.concatenate(vel), np.concatenate(omega)
    # 95 % bounds of the mean over runs: exact for one sample per run, conservative (wider
    # than needed) for the time averages
    nees_lo, nees_hi = chi2_interval(3, runs)
    nis_lo, nis_hi = chi2_interval(9, runs)
    return {'nees': float(np.mean(nees_runs)), 'nees_lo': nees_lo, 'nees_hi': nees_hi,
            'nis': float(np.mean(nis)), 'nis_lo': nis_lo, 'nis_hi': nis_hi,
            'rms_xy_m': float(np.sqrt((e[:, :2] ** 2).sum(axis=1).mean())),
            'rms_theta_rad': float(np.sqrt((e[:, 2] ** 2).mean())),
            'rms_v_mps': float(np.sqrt((v ** 2).sum(axis=1).mean())),
            'rms_w_radps': float(np.sqrt((w ** 2).mean())), 'resets': resets,
            'nees_runs_min': float(np.min(nees_runs)),
            'nees_runs_max': float(np.max(nees_runs))}


def main(argv: list[str] | None = None) -> int:
    """Command line: the consistency of a preset on the simulated pipeline."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--preset', choices=('tuned', 'paper'), default='tuned')
    parser.add_argument('--runs', type=int, default=8)
    parser.add_argument('--duration', type=float, default=25.0)
    parser.add_argument('--burn-in', type=float, default=5.0)
    parser.add_argument('--rig', default='', help='rig file (default params/rig.yaml)')
    args = parser.parse_args(argv)
    from lsvls_bringup.core_configs import ekf_config
    from lsvls_core.paths import default_rig_file, params_dir
    from lsvls_core.rig import load_site

    site = load_site(args.rig or default_rig_file())
    config = ekf_config(site, args.preset, params_dir(), mode='markers')
    out = consistency(site, config, runs=args.runs, duration_s=args.duration,
                      burn_in_s=args.burn_in)
    print(f'{args.preset} preset, {args.runs} runs x {args.duration:.0f} s '
          f'(burn-in {args.burn_in:.0f} s), EKF states {config.state_dim}:')
    print(f'  NEES (x, y, theta) {out["nees"]:.2f} [95 % {out["nees_lo"]:.2f}, '
          f'{out["nees_hi"]:.2f}], runs {out["nees_runs_min"]:.2f}-{out["nees_runs_max"]:.2f}')
    print(f'  NIS (markers, 9) {out["nis"]:.2f} [95 % {out["nis_lo"]:.2f}, {out["nis_hi"]:.2f}]')
    print(f'  RMS: xy {1e3 * out["rms_xy_m"]:.2f} mm, theta {1e3 * out["rms_theta_rad"]:.2f} '
          f'mrad, v {1e3 * out["rms_v_mps"]:.1f} mm/s, w {1e3 * out["rms_w_radps"]:.2f} mrad/s;'
          f' filter restarts {out["resets"]}')
    return 0 if math.isfinite(out['nees']) else 1


if __name__ == '__main__':
    sys.exit(main())
