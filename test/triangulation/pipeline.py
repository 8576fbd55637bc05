"""Running synthetic frames through FrameSynchroniser and Triangulator.

A test helper module, not a script: imported by test/triangulation/test_triangulate.py and
by scripts/measure_accuracy.py (which puts test/triangulation on sys.path).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from synth import simulate, truth_markers, truth_pose

from triangulation.sync import FrameSynchroniser, SyncConfig
from triangulation.triangulate import Triangulator, TriangulatorConfig


@dataclass
class Run:
    marker_err: np.ndarray      # (S, 3, 3) m
    marker_d2: np.ndarray       # (S, 3) Mahalanobis^2 of each marker error
    pose_err: np.ndarray        # (S, 4) m, m, m, rad
    pose_d2: np.ndarray         # (S,)
    timing_err: np.ndarray      # (O,) s, capture time of each observation minus epoch
    marker_cov_trace: np.ndarray  # (S, 3) m^2
    sets: int
    solved: int
    sync: FrameSynchroniser
    tri: Triangulator
    stamps: np.ndarray | None = None    # (S,) epochs of the solved sets
    cameras_per_set: np.ndarray | None = None  # (S,) cameras used per solved set


def run(site, start, stop, camera_ids, seed, *, compensate=True, speed_scale=1.0,
        pixel_sigma=0.5, quantise=True, warmup=0.5, tri_kwargs=None, collect_stamps=False,
        **sim):
    rng = np.random.default_rng(seed)
    frames = simulate(site, start, stop, camera_ids, rng, pixel_sigma=pixel_sigma,
                      quantise=quantise, speed_scale=speed_scale, **sim)
    sync = FrameSynchroniser(site.camera_ids, SyncConfig(compensate=compensate))
    tri = Triangulator(site, TriangulatorConfig(**(tri_kwargs or {})))
    capture = {(f.camera_id, f.stamp): f.capture for f in frames}
    me, md, pe, pd, te, tr, st, cps = [], [], [], [], [], [], [], []
    sets = 0
    for f in frames:
        for fs in sync.push(f.camera_id, f.stamp, f.blobs):
            if fs.epoch < start + warmup:
                continue
            sets += 1
            for o in fs.observations:
                # an interpolated observation is off by its frame's stamp error; a
                # nearest-frame one by its capture time minus the epoch
                te.append(capture[(o.camera_id, o.raw_stamp)]
                          - (o.corrected_stamp if o.interpolated else fs.epoch))
            r = tri.solve(fs)
            if r is None:
                continue
            e = r.markers - truth_markers(site, fs.epoch, speed_scale)
            me.append(e)
            st.append(fs.epoch)
            cps.append(len(r.residuals))
            tr.append(np.trace(r.marker_covariances, axis1=1, axis2=2))
            md.append([e[m] @ np.linalg.solve(r.marker_covariances[m], e[m]) for m in range(3)])
            p = r.pose - truth_pose(site, fs.epoch, speed_scale)
            p[3] = (p[3] + np.pi) % (2 * np.pi) - np.pi
            pe.append(p)
            pd.append(p @ np.linalg.solve(r.pose_covariance, p))
    return Run(np.array(me), np.array(md), np.array(pe), np.array(pd), np.array(te),
               np.array(tr), sets, len(me), sync, tri,
               np.array(st) if collect_stamps else None,
               np.array(cps, dtype=int) if collect_stamps else None)


def rmse(err: np.ndarray) -> float:
    """RMS of the 3D error norm over the leading axes, metres."""
    return float(np.sqrt(np.mean(np.sum(err ** 2, axis=-1))))
