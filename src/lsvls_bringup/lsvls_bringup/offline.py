"""Offline mode: the core pipeline over a recorded bag, without DDS, as fast as the CPU allows.

Two sources:

* ``markers`` -- the triangulated markers recorded on /winder/markers go through the EKF
  core (``ekf_tracker.filter.WinderEkf``) with a chosen noise preset: the paper's and
  the tuned filter compared on exactly the same measurements.
* ``blobs`` -- the recorded camera frames (/camera_NN/blobs, with the awake set from
  /camera_NN/enable) go through the synchroniser, the triangulator and the EKF cores
  (``triangulation.sync``, ``triangulation.triangulate``, ``ekf_tracker.filter``): the
  whole estimator re-run on recorded pixels.

Estimates are the filtered states at the measurement epochs; the truth is the bag's
/winder/ground_truth. ``python -m lsvls_bringup.offline BAG --source blobs --preset tuned``
prints the metrics and the time per frame set.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import math
from pathlib import Path
import sys
import time

import numpy as np

from lsvls_bringup.bag import BagContents, open_bag
from lsvls_bringup.core_configs import (
    ekf_config,
    ekf_parameters,
    sync_config,
    triangulator_config,
)
from lsvls_bringup.evaluation import Series, SETTLE_S
from lsvls_bringup.run_evaluation import evaluate_series
from lsvls_core.camera import camera_id_from_frame
from lsvls_core.markers import wrap_angle
from lsvls_core.rig import Site


@dataclass
class OfflineResult:
    """Filtered estimates at the measurement epochs and what it cost."""

    estimate: Series
    covariances: np.ndarray        # (N, 3, 3) over x, y, theta
    measurements: int
    frame_sets: int
    cpu_s: float
    counters: dict


def _series(rows: list[tuple]) -> tuple[Series, np.ndarray]:
    if not rows:
        empty = np.zeros(0)
        return Series(empty, empty, empty, empty, empty, empty, empty), np.zeros((0, 3, 3))
    t = np.array([r[0] for r in rows])
    s = np.array([r[1] for r in rows])
    p = np.array([r[2] for r in rows])
    est = Series(t=t, x=s[:, 0], y=s[:, 1], theta=wrap_angle(s[:, 3]), v_x=s[:, 4],
                 v_y=s[:, 5], w=s[:, 7])
    return est, p[:, [0, 1, 3]][:, :, [0, 1, 3]]


def recorded_markers(contents: BagContents) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(stamp s, markers (3, 3), covariances (3, 3, 3)) of every /winder/markers message.

    Decoded once per bag (both EKF presets of the report run on the same list).
    """
    from ekf_tracker.conversions import markers_from_cloud

    def decode() -> list[tuple[float, np.ndarray, np.ndarray]]:
        out = [markers_from_cloud(msg.decode()) for msg in contents.by_topic('/winder/markers')]
        out.sort(key=lambda m: m[0])
        return out
    return contents.derived('markers', decode)


def run_ekf_on_markers(contents: BagContents, site: Site, preset: str,
                       params_dir: Path, extra: dict | None = None) -> OfflineResult:
    """The EKF core over the recorded markers; ``extra``: {node name: (params file, ...)}
    read after the shipped ones (the main job's ``--params-file NODE=FILE``).
    """
    extra = extra or {}
    from ekf_tracker.filter import WinderEkf

    ekf = WinderEkf(ekf_config(site, preset, params_dir, mode='markers',
                               extra_params_files=extra.get('ekf_tracker', ())))
    rows = []
    measurements = recorded_markers(contents)
    start = time.process_time()
    for stamp, markers, covs in measurements:
        outcome = ekf.update_markers(stamp, markers, covs)
        if ekf.initialised and outcome in ('applied', 'initialised', 'replayed'):
            rows.append((stamp, ekf.state, ekf.covariance))
    cpu = time.process_time() - start
    est, covs = _series(rows)
    return OfflineResult(est, covs, len(measurements), 0, cpu, dict(ekf.counters))


def camera_frames(contents: BagContents) -> list[tuple[int, str, int, object]]:
    """(receive ns, kind 'blobs'/'enable', camera id, decoded message) in receive order."""
    out = []
    for msg in contents.messages:
        parts = msg.topic.strip('/').split('/')
        if len(parts) != 2 or not parts[0].startswith('camera_') or parts[1] not in (
                'blobs', 'enable'):
            continue
        try:
            cid = int(parts[0][len('camera_'):])
        except ValueError:
            continue
        out.append((msg.t_ns, parts[1], cid, msg))
    return out


def estimate_frame(sync, tri, ekf, camera_id: int, stamp: float, blobs: np.ndarray,
                   receive_time: float | None = None):
    """Push one camera frame through the synchroniser, the triangulator and the EKF cores.

    Yields (TriangulationResult or None, EKF outcome or '') for every frame set it completes
    (None / '' when the set gave no pose).
    """
    for frame_set in sync.push(camera_id, stamp, blobs, receive_time=receive_time):
        result = tri.solve(frame_set)
        if result is None:
            yield None, ''
            continue
        yield result, ekf.update_markers(result.stamp, result.markers,
                                         result.marker_covariances)


def pipeline_counters(sync, tri, ekf) -> dict:
    """The counters of the three cores, prefixed sync_, tri_ and ekf_."""
    return {**{f'sync_{k}': v for k, v in sync.counters.items()},
            **{f'tri_{k}': v for k, v in tri.counters.items()},
            **{f'ekf_{k}': v for k, v in ekf.counters.items()}}


def run_pipeline_on_blobs(contents: BagContents, site: Site, preset: str,
                          params_dir: Path, extra: dict | None = None) -> OfflineResult:
    """The preset's chain over the recorded camera frames, as the node runs it: in markers
    mode synchroniser + triangulator + EKF cores, in pixels mode the pixel front end
    (``ekf_tracker.pixel_front``) and the EKF.
    """
    from ekf_tracker.filter import WinderEkf
    from triangulation.sync import FrameSynchroniser
    from triangulation.triangulate import Triangulator

    extra = extra or {}
    values = ekf_parameters(preset, params_dir, extra.get('ekf_tracker', ()))
    if values['measurement_mode'] == 'pixels':
        return _pixels_on_blobs(contents, site, values)
    sync = FrameSynchroniser(site.camera_ids,
                             sync_config(params_dir, extra.get('frame_sync', ())))
    tri = Triangulator(site, triangulator_config(params_dir, extra.get('triangulator', ())))
    ekf = WinderEkf(ekf_config(site, preset, params_dir, mode='markers',
                               extra_params_files=extra.get('ekf_tracker', ())))
    rows = []
    sets = measurements = 0
    start = time.process_time()
    for t_ns, kind, cid, msg in camera_frames(contents):
        if kind == 'enable':
            sync.set_camera_awake(cid, bool(msg.decode().data))
            continue
        stamp, frame_id, blobs = _frame(msg)
        if not sync.accepts_frame_id(cid, frame_id):    # as frame_sync checks it
            continue
        for result, outcome in estimate_frame(sync, tri, ekf, cid, stamp, blobs,
                                              receive_time=t_ns * 1e-9):
            sets += 1
            if result is None:
                continue
            measurements += 1
            if ekf.initialised and outcome in ('applied', 'initialised', 'replayed'):
                rows.append((result.stamp, ekf.state, ekf.covariance))
    cpu = time.process_time() - start
    est, covs = _series(rows)
    return OfflineResult(est, covs, measurements, sets, cpu, pipeline_counters(sync, tri, ekf))


def _frame(msg) -> tuple[float, str | None, np.ndarray]:
    """A recorded /camera_NN/blobs message decoded as the live nodes decode it
    (``lsvls_ros.cdr``): (stamp s, frame_id or None when malformed, (K, 3) rows u, v px, size).
    """
    from lsvls_ros.cdr import CdrError, decode_polygon_stamped, MAX_FRAME_POINTS

    try:
        return decode_polygon_stamped(msg.data, MAX_FRAME_POINTS)
    except CdrError:
        return math.nan, None, np.zeros((0, 3))


def _pixels_on_blobs(contents: BagContents, site: Site, values: dict) -> OfflineResult:
    """Pixels mode over the recorded frames, with the node's parameter ``values``."""
    from ekf_tracker.filter import WinderEkf
    from ekf_tracker.params import config_from_params, pixel_configs
    from ekf_tracker.pixel_front import PixelFront

    pixel, front_cfg = pixel_configs(values, site)
    ekf = WinderEkf(config_from_params(values, site.markers), pixel=pixel)
    front = PixelFront(site, ekf, front_cfg)
    rows = []
    frames = 0
    start = time.process_time()
    for t_ns, kind, cid, msg in camera_frames(contents):
        if kind != 'blobs':
            continue
        stamp, frame_id, blobs = _frame(msg)
        if frame_id is None or camera_id_from_frame(frame_id) != cid:   # as the EKF checks it
            continue
        t, outcome = front.push(cid, stamp, blobs, receive_time=t_ns * 1e-9)
        frames += 1
        if ekf.initialised and outcome in ('applied', 'initialised', 'replayed'):
            rows.append((t, ekf.state, front.published_covariance(ekf.state, ekf.covariance)))
    cpu = time.process_time() - start
    est, covs = _series(rows)
    counters = {**{f'pix_{k}': v for k, v in front.counters.items()},
                **{f'ekf_{k}': v for k, v in ekf.counters.items()}}
    return OfflineResult(est, covs, frames, 0, cpu, counters)


def main(argv: list[str] | None = None) -> int:
    """Command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('bag', type=Path)
    parser.add_argument('--source', choices=('markers', 'blobs'), default='blobs')
    parser.add_argument('--preset', choices=('tuned', 'paper'), default='tuned')
    parser.add_argument('--rig', default='', help='rig file (default params/rig.yaml)')
    parser.add_argument('--settle', type=float, default=SETTLE_S,
                        help=f'seconds skipped at the start (default {SETTLE_S})')
    parser.add_argument('--params-file', action='append', default=[], metavar='NODE=FILE',
                        help='extra parameters for frame_sync, triangulator or ekf_tracker, '
                             'as given to the main job (repeatable)')
    args = parser.parse_args(argv)
    from lsvls_bringup.bringup import parse_params_overrides

    try:
        extra = parse_params_overrides(args.params_file)
    except ValueError as exc:
        parser.error(str(exc))
    from lsvls_core.paths import default_rig_file, params_dir
    from lsvls_core.rig import load_site

    site = load_site(args.rig or default_rig_file())
    contents = open_bag(args.bag)
    if contents.truncated:
        print(f'warning: truncated bag: {contents.problem}', file=sys.stderr)
    runner = run_pipeline_on_blobs if args.source == 'blobs' else run_ekf_on_markers
    try:
        result = runner(contents, site, args.preset, params_dir(), extra)
    except ValueError as exc:   # ParameterError, ConfigError: a bad params file
        print(f'error: {exc}', file=sys.stderr)
        return 2
    try:
        report, *_ = evaluate_series(contents, site, result.estimate, result.covariances,
                                     settle_s=args.settle, label=f'{args.source} estimates')
    except ValueError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    print(f'{args.source} -> {args.preset} EKF: {result.measurements} measurements, '
          f'{result.frame_sets} frame sets, {result.cpu_s:.2f} s CPU '
          f'({1e6 * result.cpu_s / max(1, result.frame_sets or result.measurements):.0f} '
          f'us per {"set" if result.frame_sets else "measurement"})')
    print(f'position RMSE {1000 * report.position_rmse_m:.2f} mm')
    for name, m in report.metrics.items():
        print(f'  {name:6s} RMSE {m.rmse:.4g}  mean rel. (amplitude) '
              f'{m.amplitude_relative_pct:.3f} %  ANOVA F {m.anova_f:.3g} '
              f'({"n/a" if m.anova_passes is None else "pass" if m.anova_passes else "FAIL"})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
