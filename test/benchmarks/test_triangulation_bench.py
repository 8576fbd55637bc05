"""Cost of sync + correspondence + labelling + triangulation per frame set (pytest-benchmark).

Run with ``python -m pytest test/benchmarks/test_triangulation_bench.py --benchmark-enable``
(add ``--benchmark-timer=time.process_time`` on a shared machine). Each benchmark round
feeds a whole synthetic stream (free-running 100 Hz clocks, 0.5 px noise + rounding,
winder at 0.70 m/s) through a fresh FrameSynchroniser and Triangulator; ``extra_info``
holds the number of sets, so the time per set is the round time / ``sets``.
"""

from pathlib import Path
import sys

import numpy as np
import pytest

from lsvls_core.rig import load_site

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'triangulation'))
from synth import ring_site, simulate  # noqa: E402

from triangulation.sync import FrameSynchroniser  # noqa: E402
from triangulation.triangulate import Triangulator, TriangulatorConfig  # noqa: E402

CASES = {
    # name: (site, camera ids, start s, stop s, triangulator kwargs)
    '2_cameras_rig': ('rig', [1, 2], 0.3, 1.3, {}),
    '4_cameras_rig': ('rig', [1, 2, 3, 4], 1.75, 2.25, {}),
    '4_cameras_rig_no_tracking': ('rig', [1, 2, 3, 4], 1.75, 2.25, {'track_gate_px': 0.0}),
    '8_cameras_ring': ('ring8', list(range(1, 9)), -0.25, 0.25, {}),
}


@pytest.mark.parametrize('case', list(CASES))
def test_sync_and_triangulation_per_set(benchmark, case):
    which, ids, start, stop, kwargs = CASES[case]
    site = load_site('params/rig.yaml') if which == 'rig' else ring_site(8)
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
