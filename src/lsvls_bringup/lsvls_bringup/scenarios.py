"""The scenario suite (issue 13): named sets of simulator imperfections, each run through the
closed loop without ROS (``lsvls_bringup.closed_loop``) and scored against the goals.

A scenario is a set of ``SimParams`` overrides on top of the camera model that
params/wiimote_driver.yaml ships (``SimParams()``), optionally a route speed, a camera that
dies while it is one of only two awake, cameras mounted off the rig file, and a calibration
run from the winder's markers first. Every run is scored on the published odometry after
the first ``SETTLE_S`` s (a calibrated one ``CALIBRATED_SETTLE_S`` after its calibration
run; ``score_run``):

* the constant time shift ``shift_s`` that best aligns estimate and truth (least squares over
  x, y: the estimate stamped t is compared with the truth at t - shift; positive = the
  estimate lags). Every error below is taken after removing it;
* position error |(x, y) - truth|: RMSE, p99, max, fraction > 10 mm; theta RMSE; the w error
  mean |w - w_true| / mean |w_true|;
* the longest gap between odometry published at an accepted measurement, the window's
  start and end included (the node fills gaps shorter than ``publish_timeout_s`` with the
  prediction; ``pub_gap_s`` is the longest gap of all published odometry);
* NEES over (x, y, theta) of the published covariance: the fraction of samples inside the
  two-sided 95 % band of chi2(3) (0.216..9.35).

``python -m lsvls_bringup.scenarios [--short] [--md docs/scenarios.md] [--json FILE]`` runs a
suite (``make scenarios``: the full one) and writes the table.
"""

from __future__ import annotations

import argparse
from dataclasses import asdict, dataclass, field
import json
import math
import multiprocessing
import os
from pathlib import Path
import sys
import time
from typing import Any

import numpy as np
from scipy import optimize, stats

from lsvls_bringup.evaluation import SETTLE_S
from lsvls_core.markers import wrap_angle
from lsvls_core.route import CircularRoute

#: Largest |time shift| searched, s.
MAX_SHIFT_S = 0.2
#: Two-sided 95 % band of one NEES sample over (x, y, theta), 3 dof.
NEES_BAND = (float(stats.chi2.ppf(0.025, 3)), float(stats.chi2.ppf(0.975, 3)))
#: Run lengths, s: full suite and ``--short``.
FULL_DURATION_S = 36.0
SHORT_DURATION_S = 14.0
#: Noise seed of every run.
SEED = 1
#: Markers of the generated part of docs/scenarios.md.
BEGIN_MARK = '<!-- scenarios: generated table, begin -->'
END_MARK = '<!-- scenarios: generated table, end -->'


@dataclass(frozen=True)
class Goal:
    """One goal of issue 13 point 4 on one metric: ``metric`` <= (or <, >=) ``limit``."""

    metric: str
    label: str
    limit: float
    relation: str    # '<=', '<' or '>='

    def met(self, value: float) -> bool:
        """True when ``value`` meets the goal (NaN never does)."""
        if not math.isfinite(value):
            return False
        if self.relation == '<=':
            return value <= self.limit
        if self.relation == '<':
            return value < self.limit
        return value >= self.limit


GOALS = (
    Goal('rmse_mm', 'position RMSE <= 2 mm', 2.0, '<='),
    Goal('max_mm', 'no error > 20 mm', 20.0, '<='),
    Goal('theta_rmse_deg', 'theta RMSE <= 0.1 deg', 0.1, '<='),
    Goal('gap_ms', 'no odometry gap > 100 ms', 100.0, '<='),
    Goal('w_error_pct', 'w error < 3 %', 3.0, '<'),
    Goal('nees_in_band_pct', 'NEES in band >= 90 %', 90.0, '>='),
    Goal('abs_shift_ms', '|time shift| <= 5 ms', 5.0, '<='),
)


@dataclass(frozen=True)
class Scenario:
    """A named condition: ``sim`` overrides of ``SimParams`` (on the shipped model,
    ``SimParams()``, or with ``realistic_base`` on it with the ``REALISTIC`` values), the
    route speed ``speed_mps`` (m/s; None = the rig's), ``kill_after_s`` (s) with
    ``kill_awake`` (see ``closed_loop``), ``mount``: the cameras as really mounted, off
    the rig file the estimator is given (``rig_calibration.simulate.RigPerturbation``
    fields: position_sigma_m, axis_sigma_deg, focal_sigma, ...; drawn with the run's seed),
    ``start_rest_s``: the winder waits at home this long before it starts, and
    ``calibrate_s``: a calibration run from the winder's markers first (every camera awake
    until then, ``rig_calibration.continuous``; see ``closed_loop``), scored after it.
    """

    name: str
    summary: str
    sim: dict[str, Any] = field(default_factory=dict)
    speed_mps: float | None = None
    kill_after_s: float | None = None
    kill_awake: int = 2
    realistic_base: bool = False
    mount: dict[str, float] | None = None
    start_rest_s: float = 0.0
    calibrate_s: float = 0.0

    @property
    def settle_s(self) -> float:
        """Scored from here on, s: ``SETTLE_S``, or ``CALIBRATED_SETTLE_S`` after a
        calibration run (``calibrate_s``).
        """
        return max(SETTLE_S, self.calibrate_s + CALIBRATED_SETTLE_S if self.calibrate_s else 0.0)

    def truth_site(self, site, seed: int):
        """The rig the simulated cameras are (``site`` with the ``mount`` errors drawn from
        ``seed``), or None when the scenario mounts them as drawn.
        """
        if not self.mount:
            return None
        from rig_calibration.simulate import perturb_site, RigPerturbation

        none = dict(position_sigma_m=0.0, axis_sigma_deg=0.0, focal_sigma=0.0,
                    principal_point_sigma_px=0.0, k1_max=0.0)
        return perturb_site(site, np.random.default_rng([MOUNT_SEED, seed]),
                            RigPerturbation(**{**none, **self.mount}))

    def sim_params(self, base=None):
        """The ``SimParams`` of this scenario: its overrides on ``base`` (the driver's camera
        model from params/wiimote_driver.yaml, ``core_configs.sim_params``; None = the
        ``SimParams`` defaults, which that file holds).
        """
        from dataclasses import replace

        from wiimote_driver.sim_backend import REALISTIC, SimParams

        realism = dict(REALISTIC) if self.realistic_base else {}
        return replace(base or SimParams(), **{**realism, **self.sim})


#: A calibrated scenario is scored from this long after its calibration run ends, s.
CALIBRATED_SETTLE_S = 3.0
#: The calibration run of the ``_calibrated`` scenarios: every camera awake while the winder
#: waits 1 s at home, speeds up over 1 s and drives one lap (16.0 s at 0.5 m/s), s.
CALIBRATION_RUN_S = 18.0
#: Mixed with the run's seed to draw a scenario's mounting errors (not the cameras' noise).
MOUNT_SEED = 14


def _die(camera_id: int) -> tuple:
    from wiimote_driver.sim_faults import CameraEvent

    return (CameraEvent(camera_id, 'die', 0.0),)


#: The realistic scenario's overrides on top of ``sim_backend.REALISTIC`` (its
#: ``realistic_base``): flashing ghosts and misses at 1 %.
REALISTIC_EXTRA = {'ghost_prob': 0.01, 'blob_miss_prob': 0.01}
#: The upper ends of the documented realistic ranges: latency 14 ms against the 10 ms the
#: host subtracts, jitter 2.8 ms, stamp offsets 12.5 ms, drift 50 ppm.
REALISTIC_UPPER = {**REALISTIC_EXTRA, 'latency_mean_s': 0.014, 'nominal_latency_s': 0.010,
                   'latency_jitter_s': 0.0028, 'clock_offset_sigma_s': 0.0125,
                   'drift_sigma_ppm': 50.0}


#: Mounting errors of the mount scenarios (issue 14's examples of a surveyed rig).
MOUNT_1CM = {'position_sigma_m': 0.01, 'axis_sigma_deg': 0.4}
MOUNT_3CM = {'position_sigma_m': 0.03, 'axis_sigma_deg': 1.0, 'focal_sigma': 0.02}


def full_suite(camera_ids: tuple[int, ...] = tuple(range(1, 17))) -> list[Scenario]:
    """Every named scenario (``make scenarios``)."""
    out = [Scenario('nominal', 'the shipped camera model: noise 0.5 px, jitter 2 ms, offsets '
                    'σ 2 ms, drift σ 20 ppm, 1 % loss')]
    out += [Scenario(f'noise_{v:.1f}px', f'pixel noise {v:.1f} px', {'pixel_noise_px': v})
            for v in (1.0, 1.5, 2.0)]
    out += [Scenario(f'jitter_{v}ms', f'latency jitter σ {v} ms',
                     {'latency_jitter_s': v * 1e-3}) for v in (5, 10, 15)]
    out += [Scenario(f'offsets_{v}ms', f'per-camera stamp offsets σ {v} ms',
                     {'clock_offset_sigma_s': v * 1e-3}) for v in (5, 10, 15)]
    out += [Scenario(f'drift_{v}ppm', f'clock drift σ {v} ppm', {'drift_sigma_ppm': float(v)})
            for v in (50, 200)]
    out += [Scenario('ghosts_5pct', 'a flashing ghost blob in 5 % of frames',
                     {'ghost_prob': 0.05}),
            Scenario('ghosts_10pct', 'a flashing ghost blob in 10 % of frames',
                     {'ghost_prob': 0.10}),
            Scenario('misses_5pct', '5 % of the markers missed', {'blob_miss_prob': 0.05}),
            Scenario('misses_10pct', '10 % of the markers missed', {'blob_miss_prob': 0.10}),
            Scenario('ghosts_misses_10pct', 'ghosts 10 % and misses 10 %',
                     {'ghost_prob': 0.10, 'blob_miss_prob': 0.10}),
            Scenario('reflections', 'static reflections, Poisson mean 1 per camera, shown 90 %',
                     {'static_ghosts_mean': 1.0}),
            Scenario('loss_20pct', '20 % independent frame loss', {'dropout_prob': 0.20}),
            Scenario('burst_loss_20pct', '20 % frame loss in bursts of 0.5 s',
                     {'burst_loss_fraction': 0.20, 'burst_loss_mean_s': 0.5}),
            Scenario('late_bursts', 'link stalls 0.2 Hz, 0.1 s mean, frames delivered late',
                     {'late_burst_rate_hz': 0.2, 'late_burst_mean_s': 0.1})]
    out += [Scenario(f'dead_{cid:02d}', f'camera {cid} dead for the whole run',
                     {'camera_events': _die(cid)}) for cid in camera_ids]
    out += [Scenario('dies_in_pair', 'after 8 s, the camera woken last dies while it is one '
                     'of only two awake', kill_after_s=8.0),
            Scenario('dies_alone', 'after 8 s, a camera dies while it is the only one awake',
                     kill_after_s=8.0, kill_awake=1)]
    out += [Scenario(f'speed_{v:.2f}', f'lap speed {v:.2f} m/s', speed_mps=v)
            for v in (0.35, 0.5, 1.0)]
    out += [Scenario('realistic', 'every realistic value of docs/wiimote_driver.md (noise '
                     'spread and size dependence, size noise, reflections, mandrel, bursts, '
                     'late bursts) + ghosts 1 %, misses 1 %', REALISTIC_EXTRA,
                     realistic_base=True),
            Scenario('realistic_upper', 'realistic + the upper ends: latency 14 ms (host '
                     'assumes 10), jitter 2.8 ms, offsets σ 12.5 ms, drift σ 50 ppm',
                     REALISTIC_UPPER, realistic_base=True)]
    out += [Scenario('mount_1cm', 'cameras mounted off the rig file: positions σ 1 cm per '
                     'axis, axes σ 0.4°; the winder starts after 1 s at home', mount=MOUNT_1CM,
                     start_rest_s=1.0),
            Scenario('mount_1cm_calibrated', 'mount_1cm, after a calibration lap from the '
                     "winder's markers", mount=MOUNT_1CM, start_rest_s=1.0,
                     calibrate_s=CALIBRATION_RUN_S),
            Scenario('mount_3cm', 'cameras mounted off the rig file: positions σ 3 cm, axes '
                     'σ 1°, focal lengths σ 2 %; the winder starts after 1 s at home',
                     mount=MOUNT_3CM, start_rest_s=1.0),
            Scenario('mount_3cm_calibrated', 'mount_3cm, after a calibration lap from the '
                     "winder's markers (intrinsics held)", mount=MOUNT_3CM, start_rest_s=1.0,
                     calibrate_s=CALIBRATION_RUN_S)]
    return out


#: The scenarios of ``--short`` (the test in ``make test``).
SHORT_NAMES = ('nominal', 'noise_1.0px', 'jitter_10ms', 'offsets_10ms', 'ghosts_misses_10pct',
               'dies_in_pair', 'realistic')


def short_suite() -> list[Scenario]:
    """A few scenarios for ``make test``."""
    by_name = {s.name: s for s in full_suite()}
    return [by_name[n] for n in SHORT_NAMES]


# ------------------------------------------------------------------ scoring
def truth_at(route: CircularRoute, t: np.ndarray) -> np.ndarray:
    """(N, 4) x, y (m), theta (rad, continuous), w (rad/s) of the route at times t (s)."""
    phi = route.start_azimuth + route.angular_rate * np.asarray(t, dtype=float)
    return np.column_stack([route.centre_x + route.radius * np.cos(phi),
                            route.centre_y + route.radius * np.sin(phi), phi + 0.5 * math.pi,
                            np.full(phi.shape, route.angular_rate)])


def best_shift(route: CircularRoute, t: np.ndarray, xy: np.ndarray,
               max_shift_s: float = MAX_SHIFT_S) -> float:
    """The shift s (|s| <= ``max_shift_s``) minimising the mean squared distance of ``xy``
    (N, 2) m at ``t`` from the truth at ``t - s``: a grid of 1 ms, then Brent around the best.
    """
    def cost(shift: float) -> float:
        d = xy - truth_at(route, t - shift)[:, :2]
        return float(np.mean(np.sum(d * d, axis=1)))
    grid = np.arange(-max_shift_s, max_shift_s + 5e-4, 1e-3)
    k = int(np.argmin([cost(s) for s in grid]))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    res = optimize.minimize_scalar(cost, bounds=(lo, hi), method='bounded',
                                   options={'xatol': 1e-6})
    return float(res.x)


def longest_gap(t: np.ndarray, start: float, end: float) -> float:
    """Longest interval (s) between consecutive times of ``t`` in [start, end], the bounds
    included.
    """
    inside = t[(t >= start) & (t <= end)]
    return float(np.max(np.diff(np.concatenate([[start], np.sort(inside), [end]]))))


def gaps_over(t: np.ndarray, start: float, end: float, limit_s: float) -> list[list[float]]:
    """[start s, length s] of every interval longer than ``limit_s`` between consecutive times
    of ``t`` in [start, end], the bounds included.
    """
    edges = np.concatenate([[start], np.sort(t[(t >= start) & (t <= end)]), [end]])
    lengths = np.diff(edges)
    return [[float(a), float(d)] for a, d in zip(edges[:-1], lengths) if d > limit_s + 1e-9]


def score_run(run, route: CircularRoute, settle_s: float = SETTLE_S) -> dict[str, float]:
    """The metrics of one ``ClosedLoopRun`` after ``settle_s`` (see the module doc)."""
    from ekf_tracker.model import OMEGA, THETA
    from lsvls_bringup.evaluation import nees

    end = run.duration_s
    keep = run.t >= settle_s
    t, state, cov = run.t[keep], run.state[keep], run.covariance_xyt[keep]
    measured = run.from_measurement[keep]
    # gaps in whole microseconds: the loop's 2 ms steps must not make 100 ms read as 100.0000001
    out = {'samples': int(t.size),
           'gap_ms': round(1e3 * longest_gap(t[measured], settle_s, end), 3),
           'pub_gap_ms': round(1e3 * longest_gap(t, settle_s, end), 3)}
    if t.size < 2:
        nan = math.nan
        out.update(shift_ms=nan, abs_shift_ms=nan, rmse_mm=nan, rmse_unshifted_mm=nan,
                   p99_mm=nan, max_mm=nan, over_10mm_pct=nan, theta_rmse_deg=nan,
                   w_error_pct=nan, nees_in_band_pct=nan, nees_mean=nan)
        return out
    # the route's clock: the truth at t is the route's at t - route_offset_s (after a rest at
    # the start pose and a ramp, which end before settle_s)
    t = t - getattr(run, 'route_offset_s', 0.0)
    raw = state[:, :2] - truth_at(route, t)[:, :2]
    shift = best_shift(route, t, state[:, :2])
    truth = truth_at(route, t - shift)
    e_xy = state[:, :2] - truth[:, :2]
    e_th = wrap_angle(state[:, THETA] - truth[:, 2])
    pos = np.hypot(e_xy[:, 0], e_xy[:, 1])
    values = nees(np.column_stack([e_xy, e_th]), cov)
    in_band = (values >= NEES_BAND[0]) & (values <= NEES_BAND[1])
    out.update(
        shift_ms=1e3 * shift, abs_shift_ms=1e3 * abs(shift),
        rmse_mm=1e3 * float(np.sqrt(np.mean(pos ** 2))),
        rmse_unshifted_mm=1e3 * float(np.sqrt(np.mean(np.sum(raw ** 2, axis=1)))),
        p99_mm=1e3 * float(np.percentile(pos, 99)), max_mm=1e3 * float(pos.max()),
        over_10mm_pct=100.0 * float(np.mean(pos > 0.010)),
        theta_rmse_deg=math.degrees(float(np.sqrt(np.mean(e_th ** 2)))),
        w_error_pct=100.0 * float(np.mean(np.abs(state[:, OMEGA] - truth[:, 3]))
                                  / np.mean(np.abs(truth[:, 3]))),
        nees_in_band_pct=100.0 * float(np.mean(in_band)),
        nees_mean=float(np.nanmean(values)))
    return out


def causes(counters: dict[str, int]) -> dict[str, float]:
    """Counters that show which stage lost what (for the diagnosis columns)."""
    applied = counters.get('ekf_applied', 0) + counters.get('ekf_replayed', 0)
    gated = counters.get('ekf_gated', 0)
    sets = max(counters.get('sync_sets', 0), 1)
    tri_rejected = sum(v for k, v in counters.items() if k.startswith('tri_rejected'))
    return {'ekf_resets': sum(v for k, v in counters.items() if k.startswith('ekf_reset')),
            'ekf_gated_pct': 100.0 * gated / max(applied + gated, 1),
            'tri_rejected_pct': 100.0 * tri_rejected / sets,
            'sync_too_few_pct': 100.0 * counters.get('sync_sets_too_few_cameras', 0) / sets,
            'sched_failures': counters.get('sched_failures', 0),
            'sched_searches': counters.get('sched_searches', 0)}


# ------------------------------------------------------------------ running
_WORKER: dict[str, Any] = {}


def _setup(mode: str | None = None, extra: dict[str, tuple[str, ...]] | None = None) -> None:
    """The worker's site and configurations from the params files; ``mode``: the EKF's
    ``measurement_mode`` instead of the files' one (``markers`` runs the triangulated
    chain, ``pixels`` the pixel front end); ``extra``: {node name: (params file, ...)} read
    after the shipped ones, as the main job's ``--params-file NODE=FILE``.
    """
    from ekf_tracker.params import config_from_params, pixel_configs
    from lsvls_bringup.closed_loop import node_rates
    from lsvls_bringup.core_configs import (
        ekf_parameters,
        scheduler_config,
        sync_config,
        triangulator_config,
    )
    from lsvls_bringup.core_configs import sim_params as core_configs_sim_params
    from lsvls_core.paths import default_rig_file, params_dir
    from lsvls_core.rig import load_site

    extra = dict(extra or {})
    site = load_site(default_rig_file())
    values = ekf_parameters('tuned', params_dir(), extra.get('ekf_tracker', ()))
    values['measurement_mode'] = mode = mode or values['measurement_mode']
    if mode not in ('markers', 'pixels'):
        raise ValueError(f'scenarios: measurement mode must be markers or pixels, got {mode!r}')
    _WORKER.clear()
    _WORKER.update(site=site, mode=mode, extra=extra,
                   ekf=config_from_params(values, site.markers),
                   pixels=pixel_configs(values, site) if mode == 'pixels' else None,
                   sched=scheduler_config(params_dir(), extra.get('camera_scheduler', ())),
                   rates=node_rates(params_dir(), extra),
                   sync=sync_config(params_dir(), extra.get('frame_sync', ())),
                   tri=triangulator_config(params_dir(), extra.get('triangulator', ())),
                   sim=core_configs_sim_params(site, params_dir(),
                                               extra.get('wiimote_driver', ())))


def core_setup(mode: str | None = None, extra: dict[str, tuple[str, ...]] | None = None
               ) -> dict[str, Any]:
    """The site and every core's configuration from the params files (as ``_setup``): keys
    site, mode, extra, ekf, pixels, sched, rates, sync, tri, sim.
    """
    _setup(mode, extra)
    return dict(_WORKER)


def run_scenario(scenario: Scenario, duration_s: float, seed: int = SEED) -> dict[str, Any]:
    """Run and score one scenario; a JSON-ready dict (metrics, goals, causes, counters)."""
    from dataclasses import replace

    from lsvls_bringup.closed_loop import run_closed_loop

    if not _WORKER:
        _setup()
    site = _WORKER['site']
    if scenario.speed_mps is not None:
        lap = 2.0 * math.pi * site.route.radius / scenario.speed_mps
        site = replace(site, route=replace(site.route, lap_period=lap))
    calibration = None
    if scenario.calibrate_s > 0.0:
        from rig_calibration.continuous import ContinuousCalibrationConfig

        calibration = ContinuousCalibrationConfig()
    run = run_closed_loop(site, _WORKER['ekf'], _WORKER['sched'],
                          scenario.sim_params(_WORKER['sim']),
                          duration_s=duration_s, seed=seed, rates=_WORKER['rates'],
                          kill_after_s=scenario.kill_after_s,
                          kill_awake=scenario.kill_awake,
                          pixels=_WORKER['pixels'], sync_cfg=_WORKER['sync'],
                          tri_cfg=_WORKER['tri'], truth_site=scenario.truth_site(site, seed),
                          start_rest_s=scenario.start_rest_s,
                          calibration=calibration, calibrate_s=scenario.calibrate_s)
    settle = scenario.settle_s
    metrics = score_run(run, site.route, settle_s=settle)
    window = run.awake_s[run.awake_s[:, 0] >= settle]
    t_meas = run.t[run.from_measurement]
    gaps = []
    for start, length in gaps_over(t_meas, settle, duration_s, 0.1):
        inside = window[(window[:, 0] >= start) & (window[:, 0] <= start + length)]
        gaps.append({'start_s': start, 'length_s': length,
                     'min_delivering': int(inside[:, 2].min()) if inside.size else None})
    return {'name': scenario.name, 'summary': scenario.summary, 'mode': _WORKER['mode'],
            'sim_overrides': {k: _plain(v) for k, v in scenario.sim.items()},
            'mount': scenario.mount, 'calibrate_s': scenario.calibrate_s,
            'settle_s': settle,
            'realistic_base': scenario.realistic_base,
            'speed_mps': site.route.speed, 'duration_s': duration_s, 'seed': seed,
            'metrics': metrics,
            'goals': {g.metric: g.met(metrics[g.metric]) for g in GOALS},
            'causes': causes(run.counters), 'counters': run.counters,
            'mean_awake': float(window[:, 1].mean()) if window.size else math.nan,
            'measurement_gaps': gaps,
            'killed': list(run.killed) if run.killed else None, 'cpu_s': run.cpu_s}


def _plain(value: Any) -> Any:
    """``value`` as JSON: tuples as lists, dataclasses as dicts, NaN and inf as None."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, '__dataclass_fields__'):
        return asdict(value)
    return value


def _floats(value: Any) -> Any:
    """Inverse of ``_plain`` for the metrics: None (a NaN in the JSON) back to NaN."""
    if isinstance(value, dict):
        return {k: (math.nan if v is None and k != 'killed' else _floats(v))
                for k, v in value.items()}
    return value


def _run_one(args: tuple[Scenario, float, int, str | None, dict]) -> dict[str, Any]:
    scenario, duration_s, seed, mode, extra = args
    if (not _WORKER or (mode is not None and _WORKER['mode'] != mode)
            or _WORKER['extra'] != extra):
        _setup(mode, extra)
    return run_scenario(scenario, duration_s, seed)


def run_suite(scenarios: list[Scenario], duration_s: float, *, seed: int = SEED,
              workers: int = 1, progress=None, mode: str | None = None,
              extra: dict[str, tuple[str, ...]] | None = None) -> list[dict[str, Any]]:
    """Every scenario, in order, on ``workers`` processes (at most 2 on this machine);
    ``mode``: the EKF's measurement mode instead of the params files' one; ``extra``:
    {node name: (params file, ...)} read after the shipped ones.
    """
    jobs = [(s, duration_s, seed, mode, dict(extra or {})) for s in scenarios]
    if workers <= 1:
        out = []
        for job in jobs:
            out.append(_run_one(job))
            if progress:
                progress(out[-1])
        return out
    ctx = multiprocessing.get_context('fork' if os.name == 'posix' else 'spawn')
    with ctx.Pool(workers) as pool:
        out = []
        for result in pool.imap(_run_one, jobs):
            out.append(result)
            if progress:
                progress(result)
    return out


# ------------------------------------------------------------------ tables
def _cell(value: float, spec: str, goal: Goal | None = None) -> str:
    text = 'n/a' if not math.isfinite(value) else format(value, spec)
    if goal is None:
        return text
    return f'{text} ✓' if goal.met(value) else f'**{text} ✗**'


def markdown_table(results: list[dict[str, Any]]) -> str:
    """One row per scenario: the metrics, ✓ / **✗** where a goal applies."""
    goal = {g.metric: g for g in GOALS}
    head = ('| scenario | RMSE mm | p99 mm | max mm | > 10 mm % | θ RMSE ° | w err % | '
            'gap ms | NEES in band % | shift ms | goals met |\n'
            '|---|---|---|---|---|---|---|---|---|---|---|')
    rows = [head]
    for r in results:
        m = r['metrics']
        met = sum(r['goals'].values())
        shift = m['shift_ms']
        shift_cell = _cell(m['abs_shift_ms'], '.1f', goal['abs_shift_ms'])
        if math.isfinite(shift):
            shift_cell = shift_cell.replace(format(abs(shift), '.1f'), format(shift, '+.1f'), 1)
        rows.append(' | '.join([
            f'| {r["name"]}', _cell(m['rmse_mm'], '.2f', goal['rmse_mm']),
            _cell(m['p99_mm'], '.1f'), _cell(m['max_mm'], '.1f', goal['max_mm']),
            _cell(m['over_10mm_pct'], '.1f'),
            _cell(m['theta_rmse_deg'], '.3f', goal['theta_rmse_deg']),
            _cell(m['w_error_pct'], '.2f', goal['w_error_pct']),
            _cell(m['gap_ms'], '.0f', goal['gap_ms']),
            _cell(m['nees_in_band_pct'], '.1f', goal['nees_in_band_pct']), shift_cell,
            f'{met}/{len(GOALS)} |']))
    return '\n'.join(rows)


def causes_table(results: list[dict[str, Any]]) -> str:
    """One row per scenario: where the measurements were lost (see ``causes``)."""
    rows = ['| scenario | summary | EKF resets | EKF gated % | tri rejected % | sync sets '
            '< 2 cameras % | scheduler failures | searches | mean awake | published gap ms '
            '| CPU s |', '|---|---|---|---|---|---|---|---|---|---|---|']
    for r in results:
        c = r['causes']
        summary = r['summary'] + (f' (camera {r["killed"][0]} at {r["killed"][1]:.2f} s)'
                                  if r['killed'] else '')
        rows.append(f'| {r["name"]} | {summary} | {c["ekf_resets"]} | '
                    f'{c["ekf_gated_pct"]:.1f} | {c["tri_rejected_pct"]:.1f} | '
                    f'{c["sync_too_few_pct"]:.1f} | {c["sched_failures"]} | '
                    f'{c["sched_searches"]} | {r["mean_awake"]:.2f} | '
                    f'{r["metrics"]["pub_gap_ms"]:.0f} | {r["cpu_s"]:.1f} |')
    return '\n'.join(rows)


def generated_section(results: list[dict[str, Any]], command: str, wall_s: float,
                      workers: int) -> str:
    """The generated part of docs/scenarios.md (between the markers)."""
    cpu = sum(r['cpu_s'] for r in results)
    met = sum(all(r['goals'].values()) for r in results)
    durations = sorted({r['duration_s'] for r in results})
    return '\n'.join([
        BEGIN_MARK, '',
        f'`{command}`: {len(results)} scenarios of {", ".join(f"{d:g}" for d in durations)} s '
        f'(seed {results[0]["seed"]}, scored after {SETTLE_S:g} s, the calibrated ones '
        f'{CALIBRATED_SETTLE_S:g} s after their {CALIBRATION_RUN_S:g} s calibration run); '
        f'{met} of {len(results)} '
        f'meet every goal. Run time {wall_s:.0f} s wall on {workers} worker(s), '
        f'{cpu:.0f} s CPU in the runs.', '',
        '✓ goal met, **✗** goal missed. Goals: ' + '; '.join(g.label for g in GOALS) + '.',
        '', markdown_table(results), '',
        'Where the measurements went (counters of the run):', '', causes_table(results), '',
        END_MARK])


def write_markdown(path: Path, section: str) -> None:
    """Replace the generated section of ``path`` (create the file around it if missing)."""
    text = path.read_text(encoding='utf-8') if path.exists() else ''
    if BEGIN_MARK in text and END_MARK in text:
        head, rest = text.split(BEGIN_MARK, 1)
        tail = rest.split(END_MARK, 1)[1]
        text = head + section + tail
    else:
        text = (text or '# Scenario suite\n\n') + section + '\n'
    path.write_text(text, encoding='utf-8')


def main(argv: list[str] | None = None) -> int:
    """Command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--short', action='store_true', help='the short suite of make test')
    parser.add_argument('--duration', type=float, default=None,
                        help=f's per run (default {FULL_DURATION_S:g}, --short '
                             f'{SHORT_DURATION_S:g})')
    parser.add_argument('--only', default='', help='comma-separated scenario names')
    parser.add_argument('--workers', type=int, default=2, help='processes (at most 2)')
    parser.add_argument('--seed', type=int, default=SEED)
    parser.add_argument('--mode', choices=('markers', 'pixels'), default=None,
                        help="the EKF's measurement_mode (default: params/ekf_tracker.yaml's)")
    parser.add_argument('--params-file', action='append', default=[], metavar='NODE=FILE',
                        help='a params file read after the shipped ones for node NODE (as '
                             "the main job's); repeatable")
    parser.add_argument('--md', type=Path, default=None, help='markdown file to update')
    parser.add_argument('--json', type=Path, default=None, help='JSON file to write')
    parser.add_argument('--from-json', type=Path, default=None,
                        help='rewrite --md from the results of an earlier --json, no runs')
    args = parser.parse_args(argv)
    if args.from_json:
        doc = json.loads(args.from_json.read_text(encoding='utf-8'))
        results = [_floats(r) for r in doc['results']]
        if args.md:
            write_markdown(args.md, generated_section(results, doc['command'], doc['wall_s'],
                                                      doc['workers']))
        return 0
    from lsvls_bringup.bringup import parse_params_overrides

    try:
        extra = parse_params_overrides(args.params_file)
    except ValueError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    scenarios = short_suite() if args.short else full_suite()
    if args.only:
        names = {n.strip() for n in args.only.split(',') if n.strip()}
        unknown = names - {s.name for s in full_suite()}
        if unknown:
            print(f'error: unknown scenarios {sorted(unknown)}', file=sys.stderr)
            return 2
        scenarios = [s for s in full_suite() if s.name in names]
    duration = args.duration or (SHORT_DURATION_S if args.short else FULL_DURATION_S)
    workers = max(1, min(args.workers, 2))
    start = time.monotonic()

    def progress(r: dict[str, Any]) -> None:
        m = r['metrics']
        print(f'{r["name"]:22s} RMSE {m["rmse_mm"]:7.2f} mm  max {m["max_mm"]:7.1f} mm  '
              f'gap {m["gap_ms"]:5.0f} ms  shift {m["shift_ms"]:+6.1f} ms  goals '
              f'{sum(r["goals"].values())}/{len(GOALS)}  ({r["cpu_s"]:.1f} s CPU)', flush=True)
    results = run_suite(scenarios, duration, seed=args.seed, workers=workers,
                        progress=progress, mode=args.mode, extra=extra)
    wall = time.monotonic() - start
    command = 'python -m lsvls_bringup.scenarios ' + ' '.join(argv if argv is not None
                                                               else sys.argv[1:])
    if args.md:
        write_markdown(args.md, generated_section(results, command.strip(), wall, workers))
    if args.json:
        doc = _plain({'command': command.strip(), 'wall_s': wall, 'workers': workers,
                      'results': results})
        args.json.write_text(json.dumps(doc, indent=1, allow_nan=False) + '\n',
                             encoding='utf-8')
    print(f'{len(results)} scenarios, {wall:.0f} s wall, '
          f'{sum(r["cpu_s"] for r in results):.0f} s CPU')
    return 0


if __name__ == '__main__':
    sys.exit(main())
