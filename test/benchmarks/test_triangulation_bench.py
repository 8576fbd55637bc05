"""Cost of sync + correspondence + labelling + triangulation per frame set (pytest-benchmark).

Run with ``make bench`` or ``python -m pytest test/benchmarks/test_triangulation_bench.py
--benchmark-enable`` (add ``--benchmark-timer=time.process_time`` on a shared machine). Each
benchmark round feeds a whole synthetic stream (free-running 100 Hz clocks, 0.5 px noise +
rounding, winder at 0.70 m/s) through a fresh FrameSynchroniser and Triangulator;
``extra_info`` holds the number of sets, so the time per set is the round time / ``sets``.

The target is a ratio to a reference timed in the same process (test/benchmarks/conftest.py):
``plain_dlt``, the linear multi-view DLT (one batched ``np.linalg.svd``) of the three markers
of every set of the same stream from all the set's cameras, in plain numpy, the
correspondences given (the true markers' projections at the set's epoch). The pipeline adds
the synchronisation (clock models, interpolation to the epoch), the correspondence search and
labelling (or the tracking), a Gauss-Newton step, the covariances and the pose.

Measured by ``make bench`` on this 2-core VM, four runs at load average 1.5-2.6 (lowest -
highest ratio), and the targets, about 1.5 x the highest (docs/performance.md, "make bench"):

============================  ===============  ======
pipeline / plain numpy DLT    measured         target
============================  ===============  ======
2 cameras (default rig 1, 2)  12.17 - 12.60    19
4 cameras (default rig 1-4)   11.85 - 12.17    18
4 cameras, no tracking        19.33 - 20.19    30
8 cameras (a ring)            13.61 - 14.15    21
============================  ===============  ======
"""

from pathlib import Path
import sys

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'triangulation'))
from synth import ring_site, simulate, truth_markers  # noqa: E402

from triangulation.sync import FrameSynchroniser  # noqa: E402
from triangulation.triangulate import Triangulator, TriangulatorConfig  # noqa: E402

CASES = {
    # name: (site, camera ids, start s, stop s, triangulator kwargs, target of the ratio)
    '2_cameras_rig': ('rig', [1, 2], 0.3, 1.3, {}, 19.0),
    '4_cameras_rig': ('rig', [1, 2, 3, 4], 1.75, 2.25, {}, 18.0),
    '4_cameras_rig_no_tracking': ('rig', [1, 2, 3, 4], 1.75, 2.25, {'track_gate_px': 0.0},
                                  30.0),
    '8_cameras_ring': ('ring8', list(range(1, 9)), -0.25, 0.25, {}, 21.0),
}


def plain_dlt(site, stream):
    """The plain numpy DLT of every set of ``stream`` (module doc)."""
    sync = FrameSynchroniser(site.camera_ids)
    sets, epochs = [], []
    for cid, stamp, blobs in stream:
        for fs in sync.push(cid, stamp, blobs):
            cams = [site.camera(o.camera_id) for o in fs.observations]
            world = truth_markers(site, fs.epoch)
            uv = np.stack([c.project(world) for c in cams], axis=1)          # (3, k, 2)
            sets.append((np.stack([c.projection_matrix for c in cams]), uv))  # (k, 3, 4)
            epochs.append(fs.epoch)

    def solve_all():
        out = []
        for p, uv in sets:
            a = np.concatenate([uv[:, :, 0:1] * p[None, :, 2] - p[None, :, 0],
                                uv[:, :, 1:2] * p[None, :, 2] - p[None, :, 1]], axis=1)
            vt = np.linalg.svd(a)[2][:, -1]                                    # (3, 4)
            out.append(vt[:, :3] / vt[:, 3:])
        return out
    return solve_all, epochs


@pytest.mark.parametrize('case', list(CASES))
def test_sync_and_triangulation_per_set(benchmark, ratio, site, case):
    which, ids, start, stop, kwargs, target = CASES[case]
    site = site if which == 'rig' else ring_site(8)
    frames = simulate(site, start, stop, ids, np.random.default_rng(0))
    tri = Triangulator(site, TriangulatorConfig(**kwargs))
    stream = [(f.camera_id, f.stamp, f.blobs) for f in frames]

    def process():
        sync = FrameSynchroniser(site.camera_ids)
        tri.reset_track()
        solved = sets = 0
        for cid, stamp, blobs in stream:
            for fs in sync.push(cid, stamp, blobs):
                sets += 1
                solved += tri.solve(fs) is not None
        return sets, solved

    # 30 short rounds: on a shared machine the minimum needs many draws to be stable
    sets, solved = benchmark.pedantic(process, rounds=30, iterations=1, warmup_rounds=2)
    benchmark.extra_info['sets'] = sets
    benchmark.extra_info['cameras'] = len(ids)
    assert solved >= 0.95 * sets
    if benchmark.stats is not None:
        benchmark.extra_info['us_per_set_min'] = benchmark.stats.stats.min / sets * 1e6
        benchmark.extra_info['us_per_set_mean'] = benchmark.stats.stats.mean / sets * 1e6
    reference, epochs = plain_dlt(site, stream)
    assert len(epochs) == sets
    markers = reference()
    assert np.allclose(markers[-1], truth_markers(site, epochs[-1]), atol=1e-6)
    ratio(process, reference, target, label='pipeline / plain numpy DLT', rounds=20)
