"""The estimator with the camera scheduler in the loop, without ROS: simulated cameras -> sync
-> triangulation -> EKF -> odometry -> scheduler -> camera enable, in one process.

What it runs, as the live graph wires it:

* Truth: the winder on the rig's route (``wiimote_driver.sim_backend.ScriptedTruth``).
* Cameras: one ``SimulatedWiimote`` per rig camera with the given ``SimParams``; all start
  awake, as the drivers do (``start_enabled``).
* ``FrameSynchroniser`` fed at each frame's arrival time, ``Triangulator``, ``WinderEkf``
  with the shipped configuration (``lsvls_bringup.core_configs.ekf_config``).
* Odometry as ``ekf_tracker.ekf_node`` publishes it: after every applied (or replayed)
  measurement, at most ``max_publish_rate_hz``, the state predicted to the host time
  ``max(now, filter time)``; from the prediction alone when none was published for
  ``1 / prediction_rate_hz``; nothing ``publish_timeout_s`` after the last accepted
  measurement.
* ``CameraScheduler`` with the configuration of params/camera_scheduler.yaml, stepped at its
  ``decision_rate_hz``: at each step it takes the frames that arrived since the last step
  (with their arrival times) and the newest odometry, and its enable decisions switch the
  simulated cameras and the synchroniser's awake set at once.

What it leaves out of the live graph: DDS and the nodes' own latency and CPU contention (the
odometry reaches the scheduler at the next decision step, the enable command the camera at
once), the route controller's steering (the truth is the scripted circle at constant speed,
from t = 0), the drivers' wake-up time reports (the scheduler measures the wake-up time
itself), and the odometry's velocity covariance is the state's over (vx, vy, w) instead of the
twist covariance rotated back to ``map`` (no theta term).

``kill_after_s``: at the first decision step at or after that time at which exactly
``kill_awake`` cameras (2: "one of a pair", 1: "the only one") are awake and all have
delivered a good frame for at least ``KILL_HOLD_S``, the one of them woken last dies: its
frames that arrive from then on are discarded (as the sim's ``die`` event: no frame, in-flight
ones lost).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import math
from pathlib import Path
import time

import numpy as np

from camera_scheduler.core import CameraScheduler, SchedulerConfig
from camera_scheduler.prediction import WinderEstimate
from ekf_tracker.filter import EkfConfig, WinderEkf
from ekf_tracker.model import OMEGA, THETA
from lsvls_bringup.offline import estimate_frame, pipeline_counters
from lsvls_core.rig import Site

#: Host-time step of the event loop, s (as ``simulated_pipeline.STEP_S``).
STEP_S = 0.002
#: Indices of x, y and theta in the EKF state.
XY_THETA = [0, 1, THETA]
#: x, y, theta, vx, vy, w in the EKF state (the continuous calibration's frame state).
CAL_STATE = [0, 1, THETA, 4, 5, OMEGA]
#: With a start at rest: the winder's speed ramps up linearly over this long, s (0.5 m/s^2
#: at the default 0.5 m/s).
START_RAMP_S = 1.0
#: A camera must have delivered this long before ``kill_after_s`` may kill it, s.
KILL_HOLD_S = 0.3


@dataclass(frozen=True)
class NodeRates:
    """The timing rules of the nodes: the ekf_tracker's odometry publishing and the
    camera_scheduler's decision rate (s and Hz), from their params files (``node_rates``).
    """

    prediction_rate_hz: float
    max_publish_rate_hz: float
    publish_timeout_s: float
    decision_rate_hz: float


def node_rates(params_dir: Path | None = None,
               extra: dict[str, tuple[str, ...]] | None = None) -> NodeRates:
    """The timing rules from params/ekf_tracker.yaml, ekf_tuned.yaml, camera_scheduler.yaml;
    ``extra``: {node name: (params file, ...)} read after them (``--params-file NODE=FILE``).
    """
    from lsvls_bringup.core_configs import ekf_parameters
    from lsvls_bringup.graph import node_parameters
    from lsvls_core.paths import params_dir as default_params_dir

    params_dir = params_dir or default_params_dir()
    extra = extra or {}
    values = ekf_parameters('tuned', params_dir, extra.get('ekf_tracker', ()))
    values['decision_rate_hz'] = node_parameters(
        'camera_scheduler', params_dir,
        extra_params_files=extra.get('camera_scheduler', ()))['decision_rate_hz']
    return NodeRates(**{f.name: float(values[f.name]) for f in fields(NodeRates)})


@dataclass
class ClosedLoopRun:
    """Published odometry of one run with the truth, and what the loop did.

    t : (N,) s, odometry stamps (host time of publishing)
    state : (N, dim) EKF state predicted to t
    covariance_xyt : (N, 3, 3) its covariance over x, y, theta
    from_measurement : (N,) bool, published at an accepted measurement (else prediction only)
    counters : sync_*, tri_*, ekf_* and sched_* counters
    awake_s : (K, 3) decision times (s), awake and delivering camera counts
    killed : (camera id, time s) of the ``kill_after_s`` camera, or None
    cpu_s : process CPU time of the run, s
    duration_s : length of the run, s
    route_offset_s : once the winder has started, the truth at t is the route's at
        t - route_offset_s (a start at rest and its ramp), s
    cameras : the estimator's cameras at the end (a calibration's, when it ran)
    calibration : the calibration's last ``CalibrationSolution``, or None
    """

    t: np.ndarray
    state: np.ndarray
    covariance_xyt: np.ndarray
    from_measurement: np.ndarray
    counters: dict
    awake_s: np.ndarray
    killed: tuple[int, float] | None = None
    cpu_s: float = math.nan
    duration_s: float = math.nan
    route_offset_s: float = 0.0
    cameras: tuple | None = None
    calibration: object = None


def _estimate(t: float, mean: np.ndarray, cov: np.ndarray) -> WinderEstimate:
    vel = [4, 5, OMEGA]
    return WinderEstimate(t=t, x=float(mean[0]), y=float(mean[1]), z=float(mean[2]),
                          yaw=float(mean[THETA]), vx=float(mean[4]), vy=float(mean[5]),
                          yaw_rate=float(mean[OMEGA]),
                          covariance=cov[np.ix_(XY_THETA, XY_THETA)].copy(),
                          velocity_covariance=cov[np.ix_(vel, vel)].copy())


def run_closed_loop(site: Site, ekf_cfg: EkfConfig, sched_cfg: SchedulerConfig, sim_params, *,
                    duration_s: float, seed: int, rates: NodeRates | None = None,
                    kill_after_s: float | None = None, kill_awake: int = 2,
                    pixels: tuple | None = None, sync_cfg=None,
                    tri_cfg=None, truth_site: Site | None = None,
                    calibration=None, start_rest_s: float = 0.0,
                    calibrate_s: float = 0.0) -> ClosedLoopRun:
    """One run of ``duration_s`` s (see the module doc); ``sim_params``: a ``SimParams``.
    ``truth_site``: the rig the simulated cameras really are (mounting and lens errors; the
    same cameras, ids and route as ``site``), while the estimator and the scheduler are given
    ``site``; None = ``site``. ``calibration``: a ``ContinuousCalibrationConfig`` to
    estimate the cameras' poses from the winder's markers (``rig_calibration.continuous``:
    every frame, at its capture time from a clock model of its own, with the filter's state
    there as a fallback; the new cameras go to the pixel front or the triangulator, and the
    scheduler), else None. ``start_rest_s``: the winder rests at the route's start pose this
    long before it drives the route, reaching the route's speed after ``START_RAMP_S`` (the
    truth at t is then the route's at t - ``route_offset_s``).
    ``pixels``: (PixelConfig, PixelFrontConfig) for the EKF's pixels mode (each frame on its
    own through ``ekf_tracker.pixel_front.PixelFront``, as the node in that mode), else the
    triangulated chain.
    """
    from ekf_tracker.pixel_front import PixelFront
    from lsvls_bringup.core_configs import sync_config, triangulator_config
    from triangulation.sync import FrameSynchroniser
    from triangulation.triangulate import Triangulator
    from wiimote_driver.sim_backend import ScriptedTruth, SimulatedWiimote

    cpu0 = time.process_time()

    pub = rates or node_rates()
    truth = ScriptedTruth(site.route, site.markers, epoch_s=start_rest_s,
                          hold_start=start_rest_s > 0.0, ramp_s=START_RAMP_S)
    rendering = truth_site or site
    if rendering.camera_ids != site.camera_ids:
        raise ValueError('closed loop: the true rig must have the camera ids of the site')
    cameras = {c.camera_id: SimulatedWiimote(c, truth, sim_params, seed=seed)
               for c in rendering.cameras}
    sync = FrameSynchroniser(site.camera_ids, sync_cfg or sync_config())
    tri = Triangulator(site, tri_cfg or triangulator_config())
    ekf = WinderEkf(ekf_cfg, pixel=pixels[0] if pixels else None)
    front = PixelFront(site, ekf, pixels[1]) if pixels else None
    sched = CameraScheduler(site, sched_cfg, start_time=0.0)
    calibrator = clock = None
    if calibration is not None:
        from ekf_tracker.pixel_front import StampCorrector
        from rig_calibration.continuous import ContinuousCalibrator

        calibrator = ContinuousCalibrator(site, calibration)
        clock = StampCorrector(site.camera_ids)     # the capture times of its frames
    calibrated = False
    awake = {cid: True for cid in cameras}
    woken_at = {cid: 0.0 for cid in cameras}
    decide_every = max(int(round(1.0 / (pub.decision_rate_hz * STEP_S))), 1)
    rows: list[tuple[float, np.ndarray, np.ndarray, bool]] = []
    awake_log: list[tuple[float, int, int]] = []
    pending: list[tuple[int, float, np.ndarray, float]] = []
    last_pub_t = last_pub_clock = -math.inf
    newest: WinderEstimate | None = None
    killed: tuple[int, float] | None = None

    def publish(now: float, measured: bool) -> None:
        nonlocal last_pub_t, last_pub_clock, newest
        if not ekf.initialised or now - ekf.last_accept_time > pub.publish_timeout_s:
            return
        t_pub = max(now, ekf.time)
        if t_pub <= last_pub_t:
            return
        mean, cov = ekf.predict_at(t_pub)
        if not (np.isfinite(mean).all() and np.isfinite(cov).all()):
            ekf.reset()
            return
        if front is not None:
            cov = front.published_covariance(mean, cov)
        rows.append((t_pub, mean, cov[np.ix_(XY_THETA, XY_THETA)], measured))
        newest = _estimate(t_pub, mean, cov)
        last_pub_t, last_pub_clock = t_pub, now

    def calibrate_frame(frame) -> None:
        fixed = clock.correct(frame.camera_id, frame.stamp)
        if fixed is None:
            return
        t = fixed[0]
        state = ekf.predict_at(t)[0][CAL_STATE] if ekf.initialised else None
        calibrator.add(frame.camera_id, t, frame.blobs, state)
        if calibrate_s <= 0.0 and calibrator.due(t) and calibrator.solve(t) is not None:
            use_cameras(calibrator.cameras())

    def use_cameras(new) -> None:
        if front is not None:
            front.set_cameras(new)
            front.reset_offsets()
        tri.set_cameras(new)
        sched.set_cameras(new)

    for step in range(1, int(round(duration_s / STEP_S)) + 1):
        now = step * STEP_S
        frames = [f for cam in cameras.values() for f in cam.frames_until(now)]
        frames.sort(key=lambda f: f.arrival_time)
        for frame in frames:
            if killed is not None and frame.camera_id == killed[0]:
                continue
            pending.append((frame.camera_id, frame.stamp, frame.blobs, frame.arrival_time))
            if front is not None:
                outcomes = [front.push(frame.camera_id, frame.stamp, frame.blobs,
                                       receive_time=frame.arrival_time)]
            else:
                outcomes = estimate_frame(sync, tri, ekf, frame.camera_id, frame.stamp,
                                          frame.blobs, frame.arrival_time)
            if calibrator is not None and (calibrate_s <= 0.0 or now < calibrate_s):
                calibrate_frame(frame)
            for _, outcome in outcomes:
                if outcome in ('applied', 'replayed') and \
                        now - last_pub_clock >= 1.0 / pub.max_publish_rate_hz:
                    publish(now, True)
        if now - last_pub_clock >= 1.0 / pub.prediction_rate_hz - 1e-9:
            publish(now, False)
        if calibrator is not None and calibrate_s > 0.0 and not calibrated \
                and now >= calibrate_s:
            calibrated = True
            if calibrator.solve(now) is not None:
                use_cameras(calibrator.cameras())
            wanted = set(sched.awake())
            for cid in cameras:           # hand the cameras to the scheduler's plan
                if (cid in wanted) != awake[cid]:
                    awake[cid] = cid in wanted
                    cameras[cid].set_enabled(awake[cid], now)
                    sync.set_camera_awake(cid, awake[cid])
        if step % decide_every:
            continue
        sched.on_frames(pending)
        pending = []
        if newest is not None:
            sched.update_estimate(newest)
            newest = None
        for d in sched.step(now):
            if calibrate_s > 0.0 and not calibrated:
                continue                  # the calibration run keeps every camera awake
            if d.enabled != awake[d.camera_id]:
                awake[d.camera_id] = d.enabled
                if d.enabled:
                    woken_at[d.camera_id] = now
                cameras[d.camera_id].set_enabled(d.enabled, now)
                sync.set_camera_awake(d.camera_id, d.enabled)
        on = sched.awake()
        awake_log.append((now, len(on), sum(sched.delivering(c, now) for c in on)))
        if killed is None and kill_after_s is not None and now >= kill_after_s \
                and len(on) == kill_awake and all(sched.delivering(c, now) for c in on) \
                and all(now - woken_at[c] >= KILL_HOLD_S + sched.wake_up_time(c) for c in on):
            killed = (max(on, key=lambda c: woken_at[c]), now)
    counters = pipeline_counters(sync, tri, ekf)
    if front is not None:
        counters.update({f'pix_{k}': v for k, v in front.counters.items()})
    if calibrator is not None:
        counters.update({f'cal_{k}': v for k, v in calibrator.counters.items()})
    st = sched.stats
    counters.update({f'sched_{k}': getattr(st, k) for k in (
        'failures', 'replacements', 'searches', 'search_rounds', 'activations',
        'deactivations')})
    dim = ekf_cfg.state_dim
    return ClosedLoopRun(
        t=np.array([r[0] for r in rows]), state=np.array([r[1] for r in rows]).reshape(-1, dim),
        covariance_xyt=np.array([r[2] for r in rows]).reshape(-1, 3, 3),
        from_measurement=np.array([r[3] for r in rows], dtype=bool), counters=counters,
        awake_s=np.array(awake_log).reshape(-1, 3), killed=killed,
        cpu_s=time.process_time() - cpu0, duration_s=duration_s,
        route_offset_s=start_rest_s + 0.5 * START_RAMP_S if start_rest_s > 0.0 else 0.0,
        cameras=calibrator.cameras() if calibrator is not None else site.cameras,
        calibration=calibrator.last_solution if calibrator is not None else None)
