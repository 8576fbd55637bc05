#!/usr/bin/env python3
r"""Accuracy and speed of LSVLS triangulation against cv2.triangulatePoints and aniposelib.

Runs in a SEPARATE venv (aniposelib pulls opencv-contrib-python and jax, which must not
enter the runtime venv)::

    python3 -m venv /tmp/peer_venv
    /tmp/peer_venv/bin/pip install aniposelib numpy pyyaml
    PYTHONPATH=$(ls -d src/* | tr '\\n' ':')test/triangulation \\
        /tmp/peer_venv/bin/python scripts/bench_triangulation_peers.py

It needs no rclpy. The observations are the synthetic ones of the tests
(test/triangulation/synth.py): the default rig, winder at 0.70 m/s, 0.5 px
Gaussian noise + integer rounding, free-running 100 Hz clocks with phase,
drift and 1 ms stamp jitter. FrameSynchroniser makes the sets; every method
then triangulates the same epoch-aligned pixels with the same correspondences
(the ones LSVLS found; the peers have no correspondence or labelling step).
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np
from synth import simulate, truth_markers

from lsvls_core.rig import load_site
from triangulation.geometry import dlt_basis, dlt_from_basis, refine_points
from triangulation.sync import FrameSynchroniser
from triangulation.triangulate import Triangulator


def best_of(fn, repeat: int) -> float:
    """Fastest of ``repeat`` runs of fn(), seconds."""
    best = float('inf')
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def interleaved_best_of(fns, repeat: int) -> list[float]:
    """Fastest of ``repeat`` rounds of each of ``fns``, the rounds taken in turn, seconds."""
    best = [float('inf')] * len(fns)
    for _ in range(repeat):
        for k, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - t0)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--rig', default='params/rig.yaml')
    parser.add_argument('--start', type=float, default=0.5)
    parser.add_argument('--stop', type=float, default=3.0)
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--repeat', type=int, default=5)
    args = parser.parse_args()

    site = load_site(args.rig)
    ids = [1, 2, 3, 4]
    frames = simulate(site, args.start, args.stop, ids, np.random.default_rng(args.seed))
    sync = FrameSynchroniser(site.camera_ids)
    sets = []
    for f in frames:
        sets += sync.push(f.camera_id, f.stamp, f.blobs)
    sets = [s for s in sets if s.epoch > args.start + 0.3]
    tri = Triangulator(site)
    results = [tri.solve(s) for s in sets]
    keep = [(s, r) for s, r in zip(sets, results) if r is not None]
    n_sets = len(keep)
    truth = np.array([truth_markers(site, s.epoch) for s, _ in keep]).reshape(-1, 3)
    ours = np.array([r.markers for _, r in keep]).reshape(-1, 3)

    # the same pixels, per point: (n_points, 4 cameras, 2), NaN where not used
    col = {cid: k for k, cid in enumerate(ids)}
    uv = np.full((n_sets * 3, len(ids), 2), np.nan)
    wts = np.zeros((n_sets * 3, len(ids)))
    for s_idx, (fs, r) in enumerate(keep):
        obs = {o.camera_id: o for o in fs.observations}
        for m in range(3):
            for cid, blob in r.views[m].items():
                o = obs[cid]
                uv[3 * s_idx + m, col[cid]] = o.blobs[blob, :2]
                wts[3 * s_idx + m, col[cid]] = 1.0 / o.scales()[blob] ** 2
    mask = np.isfinite(uv[..., 0])
    n_pts = uv.shape[0]
    P = np.array([site.camera(c).projection_matrix for c in ids])
    uv0 = np.where(mask[..., None], uv, 0.0)

    basis = dlt_basis(P)  # per rig, once (as the Triangulator holds it)

    def ours_batch():
        X0 = dlt_from_basis(basis, uv0, mask)
        return refine_points(P, uv0, mask, X0, iterations=1, weights=wts)[0]

    ours_b = ours_batch()

    # two-view subset: points that cameras 1 and 2 both see
    two = mask[:, 0] & mask[:, 1]
    uv2 = uv[two][:, :2]
    m2 = np.ones((uv2.shape[0], 2), dtype=bool)

    def cv2_batch():
        h = cv2.triangulatePoints(P[0], P[1], uv2[:, 0].T.copy(), uv2[:, 1].T.copy())
        return (h[:3] / h[3]).T

    def ours_two():
        X0 = dlt_from_basis(basis[:2], uv2, m2)
        return refine_points(P[:2], uv2, m2, X0, iterations=1, weights=wts[two][:, :2])[0]

    def ours_two_linear():
        return dlt_from_basis(basis[:2], uv2, m2)

    cv2_x, ours2_x, ours2_lin = cv2_batch(), ours_two(), ours_two_linear()

    def cv2_per_set():
        for k in range(0, uv2.shape[0], 3):
            cv2.triangulatePoints(P[0], P[1], uv2[k:k + 3, 0].T.copy(),
                                  uv2[k:k + 3, 1].T.copy())

    def rms(x, t):
        return float(np.sqrt(np.mean(np.sum((x - t) ** 2, axis=1))))

    rows = []
    t_full = best_of(lambda: [tri.solve(s) for s, _ in keep], args.repeat)
    # the batched methods round-robin, so that a burst of load on this shared machine
    # hits them alike; each keeps its fastest round
    t_ours_b, t_ours2, t_ours2_lin, t_cv2, t_cv2_set = interleaved_best_of(
        [ours_batch, ours_two, ours_two_linear, cv2_batch, cv2_per_set], args.repeat)
    rows.append(('LSVLS Triangulator.solve (corr.+label+DLT+GN), per set call', rms(ours, truth),
                 t_full / (3 * n_sets)))
    rows.append(('LSVLS DLT+GN, N views, batched', rms(ours_b, truth), t_ours_b / n_pts))
    rows.append(('LSVLS DLT+GN, cameras 1+2, batched', rms(ours2_x, truth[two]),
                 t_ours2 / uv2.shape[0]))
    rows.append(('LSVLS DLT only (linear), cameras 1+2, batched', rms(ours2_lin, truth[two]),
                 t_ours2_lin / uv2.shape[0]))
    rows.append(('cv2.triangulatePoints, cameras 1+2, batched', rms(cv2_x, truth[two]),
                 t_cv2 / uv2.shape[0]))
    rows.append(('cv2.triangulatePoints, cameras 1+2, per set call', rms(cv2_x, truth[two]),
                 t_cv2_set / uv2.shape[0]))
    try:
        from aniposelib.cameras import Camera, CameraGroup
    except ImportError:  # pragma: no cover - peer venv only
        CameraGroup = None
    if CameraGroup is not None:
        cams = []
        for c in ids:
            cam = site.camera(c)
            rvec, _ = cv2.Rodrigues(cam.rotation_cam_world)
            cams.append(Camera(matrix=cam.intrinsic_matrix, dist=np.zeros(5),
                               size=(cam.width, cam.height), rvec=rvec.ravel(),
                               tvec=cam.translation_cam_world, name=cam.name))
        group = CameraGroup(cams)
        pts = np.transpose(uv, (1, 0, 2)).copy()  # (C, N, 2) NaN = unseen
        ani = group.triangulate(pts, undistort=True)
        t_ani = best_of(lambda: group.triangulate(pts, undistort=True), args.repeat)
        t_ani_set = best_of(lambda: [group.triangulate(pts[:, k:k + 3], undistort=True)
                                     for k in range(0, min(n_pts, 150), 3)], 1)
        rows.append(('aniposelib CameraGroup.triangulate, N views, batched', rms(ani, truth),
                     t_ani / n_pts))
        rows.append(('aniposelib CameraGroup.triangulate, per set call', rms(ani, truth),
                     t_ani_set / min(n_pts, 150)))
    ref_err, ref_t = rows[1][1], rows[1][2]
    ref2_err, ref2_t = rows[2][1], rows[2][2]
    print(f'{n_sets} sets, {n_pts} marker points ({two.sum()} seen by cameras 1+2), '
          f'{uv.shape[1]} cameras; errors against ground truth')
    print(f'{"method":64s} {"RMSE mm":>8s} {"us/point":>9s} {"err/ours":>8s} '
          f'{"time/ours":>9s}')
    for name, err, t in rows:
        ref_e, ref_tt = (ref2_err, ref2_t) if 'cameras 1+2' in name else (ref_err, ref_t)
        print(f'{name:64s} {err * 1e3:8.3f} {t * 1e6:9.2f} {err / ref_e:8.3f} '
              f'{t / ref_tt:9.2f}')


if __name__ == '__main__':
    main()
