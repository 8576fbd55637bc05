"""Pixel mode against the triangulated mode on the same simulated frames, without ROS.

The frames: the simulated cameras of ``lsvls_bringup.simulated_pipeline`` (the model behind
the driver's ``sim`` backend, ``wiimote_driver.sim_backend``), switched on and off by the
scheduler's offline simulation, generated once per seed (``simulate_frames``) and fed to
both modes in their arrival order:

* ``triangulated`` -- ``FrameSynchroniser`` -> ``Triangulator`` -> ``WinderEkf.update_markers``
  (``lsvls_bringup.offline.estimate_frame``, the chain of the nodes today).
* ``pixels`` -- each frame on its own, the moment it arrives: its stamp corrected by the
  camera's clock model (``StampCorrector``: ``triangulation.sync.CameraClock``, the
  synchroniser's per-camera fit of offset and drift against the frame index, which removes
  the delivery jitter) and by the camera's estimated constant stamp offset
  (``triangulation.time_offsets.TimeOffsetEstimator``, fed with the pixel innovations of
  pairs of cameras, ``PixelOffsetTracker``), then ``WinderEkf.update_pixels``; late frames
  are replayed by the filter. First fix: the one-camera planar pose.

Both are scored on the odometry a consumer would get: every 10 ms of host time the filter's
prediction to that time (``WinderEkf.predict_at``), while the last accepted measurement is
at most ``publish_timeout_s`` (1 s) old, against the scripted truth.
``python -m lsvls_bringup.pixel_pipeline [--runs 4] [--duration 25]`` prints the table of
docs/ekf_tracker.md ("Pixel mode").
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field, replace
import math
import sys
import time

import numpy as np

from ekf_tracker.filter import EkfConfig, WinderEkf
from ekf_tracker.model import OMEGA, THETA
from ekf_tracker.pixel_front import ACCEPTED, PixelFront, PixelFrontConfig
from ekf_tracker.pixel_update import PixelConfig
from lsvls_core.rig import Site

#: s, host-time step of the event loop (as ``simulated_pipeline.STEP_S``)
STEP_S = 0.002
#: s, period of the scored odometry samples
SAMPLE_PERIOD_S = 0.01
#: s, no odometry is scored this long after the last accepted measurement (the node's
#: ``publish_timeout_s``)
PUBLISH_TIMEOUT_S = 1.0
MODES = ('triangulated', 'pixels')


@dataclass
class SimulatedStream:
    """Frames of one seeded run, in host-time steps.

    steps : list of (host time s, [(camera id, awake) changes], [Frame, ...] in arrival order)
    """

    site: Site
    duration_s: float
    steps: list = field(default_factory=list)


def simulate_frames(site: Site, *, duration_s: float, seed: int, sim_params=None
                    ) -> SimulatedStream:
    """The frames ``run_simulated_pipeline`` would see for ``seed`` and ``sim_params``
    (default: the camera model as params/wiimote_driver.yaml ships it).
    """
    from camera_scheduler.simulation import simulate
    from lsvls_bringup import core_configs
    from wiimote_driver.sim_backend import ScriptedTruth, SimulatedWiimote

    params = sim_params or core_configs.sim_params(site)
    route = site.route
    schedule = simulate(site, laps=duration_s / route.lap_period,
                        wake_delay_s=params.wake_delay_s, seed=seed)
    truth = ScriptedTruth(route, site.markers)
    cameras = {c.camera_id: SimulatedWiimote(c, truth, params, seed=seed) for c in site.cameras}
    awake = {cid: True for cid in cameras}
    stream = SimulatedStream(site, duration_s)
    tick = 0
    for step in range(1, int(round(duration_s / STEP_S)) + 1):
        now = step * STEP_S
        changes = []
        while tick < schedule.times.size and schedule.times[tick] <= now:
            for c, cid in enumerate(schedule.camera_ids):
                on = bool(schedule.enabled[tick, c])
                if on != awake[cid]:
                    awake[cid] = on
                    cameras[cid].set_enabled(on, float(schedule.times[tick]))
                    changes.append((cid, on))
            tick += 1
        frames = [f for cam in cameras.values() for f in cam.frames_until(now)]
        frames.sort(key=lambda f: f.arrival_time)
        stream.steps.append((now, changes, frames))
    return stream


@dataclass
class ModeRun:
    """Scored odometry of one mode on one stream (after the burn-in).

    t : (N,) s, sample times (host clock); truth : (N, 7) as ``CircularRoute.state_at``;
    estimate : (N, 4) predicted x, y (m), theta (rad), w (rad/s);
    accepted_t : stamps (s) of the accepted measurements; unpublished_s : total time (s)
    without odometry (last accepted measurement older than 1 s, or before initialisation);
    cpu_per_update_s : process time (s) of the whole mode (stamp correction or synchroniser,
    triangulator, offsets, EKF) per EKF update call; counters : of the cores.
    """

    mode: str
    t: np.ndarray
    truth: np.ndarray
    estimate: np.ndarray
    accepted_t: np.ndarray
    unpublished_s: float
    cpu_per_update_s: float
    counters: dict

    def metrics(self) -> dict[str, float]:
        """Position RMSE and max (m), theta RMSE (rad), w mean |error| / |truth| (%),
        longest interval between accepted measurements (s), time without odometry (s),
        cost per update (s), filter restarts.
        """
        pos = np.hypot(self.estimate[:, 0] - self.truth[:, 0],
                       self.estimate[:, 1] - self.truth[:, 1])
        dth = np.remainder(self.estimate[:, 2] - self.truth[:, 3] + math.pi,
                           2.0 * math.pi) - math.pi
        w_err = np.abs(self.estimate[:, 3] - self.truth[:, 6])
        gaps = np.diff(np.sort(self.accepted_t)) if self.accepted_t.size > 1 else np.zeros(1)
        return {'rmse_pos_m': float(np.sqrt(np.mean(pos ** 2))), 'max_pos_m': float(pos.max()),
                'rmse_theta_rad': float(np.sqrt(np.mean(dth ** 2))),
                'w_error_pct': float(w_err.mean() / np.abs(self.truth[:, 6]).mean() * 100.0),
                'max_gap_s': float(gaps.max()), 'unpublished_s': self.unpublished_s,
                'cpu_per_update_s': self.cpu_per_update_s,
                'resets': float(sum(v for k, v in self.counters.items()
                                    if k.startswith('ekf_reset')))}


def run_mode(stream: SimulatedStream, mode: str, config: EkfConfig, *,
             pixel: PixelConfig | None = None, burn_in_s: float = 5.0,
             estimate_offsets: bool = True, offsets_settle_s: float = 1.0) -> ModeRun:
    """One mode (``MODES``) over ``stream``; ``pixel`` and ``estimate_offsets`` for 'pixels'
    (default ``PixelConfig`` with the route's plane height). The offsets learn only from
    frames ``offsets_settle_s`` s after the filter (re)started: the innovations of a filter
    still converging are not timing errors, and what they teach the first cameras would
    be handed on to the next ones at every hand-over.
    """
    from lsvls_bringup.core_configs import sync_config, triangulator_config
    from lsvls_bringup.offline import estimate_frame, pipeline_counters
    from triangulation.sync import FrameSynchroniser
    from triangulation.triangulate import Triangulator

    if mode not in MODES:
        raise ValueError(f'pixel pipeline: mode must be one of {MODES}, got {mode!r}')
    site = stream.site
    route = site.route
    pixel = pixel or PixelConfig(plane_height_m=route.height)
    ekf = WinderEkf(config, pixel=pixel)
    tri_mode = mode == 'triangulated'
    sync = FrameSynchroniser(site.camera_ids, sync_config()) if tri_mode else None
    tri = Triangulator(site, triangulator_config()) if tri_mode else None
    front = (PixelFront(site, ekf, PixelFrontConfig(estimate_offsets=estimate_offsets,
                                                    offsets_settle_s=offsets_settle_s))
             if mode == 'pixels' else None)
    samples, accepted = [], []
    unpublished = cpu_s = 0.0
    ekf_calls = 0
    next_sample = burn_in_s
    for now, changes, frames in stream.steps:
        if sync is not None:
            for cid, on in changes:
                sync.set_camera_awake(cid, on)
        for frame in frames:
            start = time.process_time()
            if sync is not None:
                for result, outcome in estimate_frame(sync, tri, ekf, frame.camera_id,
                                                      frame.stamp, frame.blobs,
                                                      frame.arrival_time):
                    ekf_calls += bool(outcome)
                    if outcome in ACCEPTED:
                        accepted.append(result.stamp)
                cpu_s += time.process_time() - start
                continue
            t, outcome = front.push(frame.camera_id, frame.stamp, frame.blobs)
            ekf_calls += bool(outcome)
            if outcome in ACCEPTED:
                accepted.append(t)
            cpu_s += time.process_time() - start
        if now + 1e-9 < next_sample:
            continue
        next_sample += SAMPLE_PERIOD_S
        if not ekf.initialised or now - ekf.last_accept_time > PUBLISH_TIMEOUT_S:
            unpublished += SAMPLE_PERIOD_S
            continue
        mean, _ = ekf.predict_at(now)
        samples.append((now, route.state_at(now), (mean[0], mean[1], mean[THETA], mean[OMEGA])))
    counters = ({'pix_refused': front.corrector.refused,
                 **{f'ekf_{k}': v for k, v in ekf.counters.items()}}
                if sync is None else pipeline_counters(sync, tri, ekf))
    if not samples:
        raise RuntimeError(f'pixel pipeline: no odometry after {burn_in_s} s ({counters})')
    acc = np.array(accepted)
    return ModeRun(mode, np.array([s[0] for s in samples]), np.array([s[1] for s in samples]),
                   np.array([s[2] for s in samples]), acc[acc >= burn_in_s], unpublished,
                   cpu_s / max(ekf_calls, 1), counters)


def scenarios(site: Site) -> dict[str, object]:
    """The SimParams of the compared cases (the shipped camera model otherwise):
    nominal; delivery jitter 8 ms; per-camera stamp offsets sigma 10 ms; the camera that
    is awake with one partner only in the second half of the default run's first stretch
    (camera 5) dead from 1 s on.
    """
    from lsvls_bringup.core_configs import sim_params
    from wiimote_driver.sim_faults import CameraEvent

    base = sim_params(site)
    return {'nominal': base,
            'jitter 8 ms': replace(base, latency_jitter_s=0.008),
            'offsets 10 ms': replace(base, clock_offset_sigma_s=0.010),
            'camera 5 dead': replace(base, camera_events=(CameraEvent(5, 'die', 1.0),))}


def compare(site: Site, config: EkfConfig, *, runs: int, duration_s: float,
            burn_in_s: float = 5.0, first_seed: int = 1) -> dict[str, dict[str, dict]]:
    """Metrics per scenario and mode, averaged over ``runs`` seeds (max values: the max)."""
    pixel_config = config.with_(bias_sigma=(0.0, 0.0, 0.0, 0.0))
    out: dict[str, dict[str, dict]] = {}
    for name, params in scenarios(site).items():
        per_mode: dict[str, list[dict]] = {m: [] for m in MODES}
        for seed in range(first_seed, first_seed + runs):
            stream = simulate_frames(site, duration_s=duration_s, seed=seed, sim_params=params)
            for mode in MODES:
                cfg = config if mode == 'triangulated' else pixel_config
                per_mode[mode].append(run_mode(stream, mode, cfg, burn_in_s=burn_in_s)
                                      .metrics())
        out[name] = {m: _combine(rows) for m, rows in per_mode.items()}
    return out


def _combine(rows: list[dict]) -> dict:
    out = {}
    for key in rows[0]:
        values = np.array([r[key] for r in rows])
        if key.startswith('rmse'):
            out[key] = float(np.sqrt(np.mean(values ** 2)))
        elif key.startswith('max') or key == 'unpublished_s':
            out[key] = float(values.max())
        else:
            out[key] = float(values.mean())
    return out


def format_table(results: dict[str, dict[str, dict]]) -> str:
    """The markdown table of ``compare``."""
    lines = ['| case | mode | position RMSE mm | max mm | theta RMSE mrad | w error % '
             '| longest gap ms | no odometry s | restarts | us per update |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for name, modes in results.items():
        for mode, m in modes.items():
            lines.append(f'| {name} | {mode} | {1e3 * m["rmse_pos_m"]:.2f} | '
                         f'{1e3 * m["max_pos_m"]:.1f} | {1e3 * m["rmse_theta_rad"]:.2f} | '
                         f'{m["w_error_pct"]:.2f} | {1e3 * m["max_gap_s"]:.0f} | '
                         f'{m["unpublished_s"]:.2f} | {m["resets"]:.1f} | '
                         f'{1e6 * m["cpu_per_update_s"]:.0f} |')
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    """Command line: the comparison table on the default rig with the shipped tuned preset."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=4)
    parser.add_argument('--duration', type=float, default=25.0)
    parser.add_argument('--burn-in', type=float, default=5.0)
    parser.add_argument('--rig', default='', help='rig file (default params/rig.yaml)')
    args = parser.parse_args(argv)
    from lsvls_bringup.core_configs import ekf_config
    from lsvls_core.paths import default_rig_file, params_dir
    from lsvls_core.rig import load_site

    site = load_site(args.rig or default_rig_file())
    config = ekf_config(site, 'tuned', params_dir(), mode='markers')
    results = compare(site, config, runs=args.runs, duration_s=args.duration,
                      burn_in_s=args.burn_in)
    print(f'{args.runs} runs x {args.duration:.0f} s (burn-in {args.burn_in:.0f} s), '
          f'tuned preset (pixel mode without the bias states):')
    print(format_table(results))
    return 0


if __name__ == '__main__':
    sys.exit(main())
