"""Re-run the live estimator on a recorded run's camera frames, and compare the odometry.

``python -m lsvls_bringup.replay BAG --out DIR`` starts frame_sync, the triangulator
and the EKF (the graph's ``estimator`` group, on simulated time), a recorder of
/winder/odom, and the bag player publishing the recorded /camera_NN/blobs,
/camera_NN/enable and /camera_NN/camera_info with their original timing and /clock
from the bag time. It then compares the new /winder/odom with the recorded one at
common stamps and prints the position and heading differences.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, replace
import math
import os
from pathlib import Path
import random
import sys
import time

import numpy as np

from lsvls_bringup.bag import BagContents, open_bag
from lsvls_bringup.bringup import ProcessGraph
from lsvls_bringup.graph import build_graph, NodeSpec
from lsvls_bringup.run_data import odometry_series
from lsvls_core.markers import wrap_angle
from lsvls_core.rig import load_site


@dataclass
class OdomComparison:
    """Replayed minus recorded odometry at the recorded stamps both cover."""

    samples: int
    position_rms_m: float
    position_max_m: float
    yaw_rms_rad: float
    position_median_m: float = math.nan


def compare_odometry(recorded: BagContents, replayed: BagContents, *,
                     settle_s: float = 2.0) -> OdomComparison:
    """Differences of /winder/odom between two bags (after ``settle_s``)."""
    a, _ = odometry_series(recorded, '/winder/odom')
    b, _ = odometry_series(replayed, '/winder/odom')
    if a.t.size < 2 or b.t.size < 2:
        return OdomComparison(0, math.nan, math.nan, math.nan)
    t0 = max(a.t[0], b.t[0]) + settle_s
    t1 = min(a.t[-1], b.t[-1])
    a = a.window(t0, t1)
    if a.t.size == 0:
        return OdomComparison(0, math.nan, math.nan, math.nan)
    bi = b.interpolate(a.t)
    d = np.hypot(bi.x - a.x, bi.y - a.y)
    dyaw = wrap_angle(bi.theta - a.theta)
    return OdomComparison(int(a.t.size), float(np.sqrt(np.mean(d ** 2))), float(d.max()),
                          float(np.sqrt(np.mean(dyaw ** 2))), float(np.median(d)))


def replay(bag: Path, out: Path, *, rig: str = '', rate: float = 1.0,
           timeout_s: float = 600.0) -> tuple[Path, int]:
    """Run the estimator on the bag's camera topics; returns (new bag, exit code)."""
    from lsvls_core.paths import default_rig_file, params_dir

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 100)))
    site = load_site(rig or default_rig_file())
    contents = open_bag(bag)
    camera_topics = sorted(t for t in contents.topics if t.startswith('/camera_')
                           and t.rsplit('/', 1)[-1] in ('blobs', 'enable', 'camera_info'))
    sim_time = {'use_sim_time': True}
    nodes = [replace(s, parameters={**s.parameters, **sim_time})
             for s in build_graph(site, rig_file=rig) if s.group == 'estimator']
    new_bag = out / 'replayed_bag'
    nodes.append(NodeSpec('bag_recorder', 'lsvls_bringup', 'recorder',
                          'lsvls_bringup.recorder_node',
                          parameters={'bag_path': str(new_bag), 'topics': ['/winder/odom'],
                                      **sim_time}))
    graph = ProcessGraph(nodes, params_dir=params_dir(), log_dir=out / 'replay_logs',
                         mode='groups')
    graph.start()
    player = ProcessGraph([NodeSpec('bag_player', 'lsvls_bringup', 'player',
                                    'lsvls_bringup.player_node',
                                    parameters={'bag_path': str(bag), 'topics': camera_topics,
                                                'publish_clock': True, 'time_scale': rate,
                                                'wait_for_subscribers': 1,
                                                'wait_timeout_s': 30.0})],
                          params_dir=params_dir(), log_dir=out / 'replay_logs')
    code = 0
    try:
        time.sleep(3.0)  # let the estimator subscribe before the first frame
        player.start()
        deadline = time.monotonic() + timeout_s
        proc = player.running[0].process
        while proc.poll() is None and time.monotonic() < deadline:
            dead = graph.failed()
            if dead:
                code = 1
                break
            time.sleep(0.2)
        if proc.poll() is None:
            code = 1
        elif proc.returncode != 0:
            code = proc.returncode
        time.sleep(1.0)
    finally:
        player.stop()
        graph.stop()
    return new_bag, code


def main(argv: list[str] | None = None) -> int:
    """Command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('bag', type=Path, help='recorded bag (from `make run`)')
    parser.add_argument('--out', type=Path, default=Path('out/replay'))
    parser.add_argument('--rig', default='')
    parser.add_argument('--rate', type=float, default=1.0, help='playback time factor')
    args = parser.parse_args(argv)
    if (args.out / 'replayed_bag').exists():
        print(f'error: {args.out / "replayed_bag"} exists', file=sys.stderr)
        return 2
    new_bag, code = replay(args.bag, args.out.resolve(), rig=args.rig, rate=args.rate)
    if code:
        print(f'replay: failed (code {code}); logs in {args.out / "replay_logs"}',
              file=sys.stderr)
        return code
    cmp = compare_odometry(open_bag(args.bag), open_bag(new_bag))
    print(f'replay: {cmp.samples} odometry samples compared; position difference RMS '
          f'{1000 * cmp.position_rms_m:.2f} mm (median {1000 * cmp.position_median_m:.2f} mm, '
          f'max {1000 * cmp.position_max_m:.2f} mm), '
          f'yaw RMS {1000 * cmp.yaw_rms_rad:.2f} mrad; new bag {new_bag}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
