"""Reproduce a run's /winder/odom from the EKF's journal in its bag (ROS-free).

The live ekf_tracker publishes the journal of everything that reached its core, in order,
on /ekf_tracker/inputs (``ekf_tracker.tracker``); the main job records it. This replays
the journal through a fresh ``TrackerCore`` built from the same params files (the
ekf_tracker's files of ``--preset``, then each ``--params-file``, as the main job's
``--params-file ekf_tracker=FILE``) and compares every replayed odometry with the
recorded /winder/odom message of the same stamp, field by field.

``python -m lsvls_bringup.journal_replay BAG [--preset tuned] [--rig FILE]
[--params-file FILE] [--tolerance 1e-9]`` prints the comparison and exits 0 when every
replayed message matches within the tolerance, 1 when not, 2 on a bag without a journal.
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
import sys
import time

import numpy as np

from lsvls_bringup.bag import BagContents, open_bag
from lsvls_core.rig import Site

ODOM_TOPIC = '/winder/odom'
#: Recorded odometry the journal may lack per EKF process: what it published after its last
#: chunk reached the recorder (``ekf_tracker.tracker.JOURNAL_PERIOD_S``; 100-200 Hz for
#: 0.1 s, with margin).
MAX_UNJOURNALLED = 30


@dataclass
class JournalCheck:
    """How the replayed odometry compares with the recorded one.

    journal_values : floats in the journal; starts : EKF processes in it (start records);
    replayed : odometry the replay published;
    recorded : /winder/odom messages in the bag; matched : replayed ones with a recorded
    message of the same stamp; unmatched : replayed ones without; max_difference : largest
    absolute difference of any field (m, rad, m/s, rad/s, covariance units) over the matched;
    cpu_s : replay CPU time, s.
    """

    journal_values: int
    starts: int
    replayed: int
    recorded: int
    matched: int
    unmatched: int
    max_difference: float
    cpu_s: float

    def passes(self, tolerance: float) -> bool:
        """Every replayed message has its recorded twin within ``tolerance``, and at most
        the last chunk of each EKF process is missing from the replay.
        """
        return (self.replayed > 0 and self.unmatched == 0
                and self.max_difference <= tolerance
                and self.recorded - self.matched <= MAX_UNJOURNALLED * max(self.starts, 1))


def journal_data(contents: BagContents) -> np.ndarray:
    """The journal of the bag: every /ekf_tracker/inputs chunk, in recording order, each
    once (a recorder that joined late or restarted also gets the publisher's history of
    chunks: each chunk's label ``<session>:<seq>`` tells the copies apart).
    """
    from ekf_tracker.tracker import JOURNAL_TOPIC

    seen: set[str] = set()
    chunks = []
    for msg in contents.by_topic(JOURNAL_TOPIC):
        decoded = msg.decode()
        label = decoded.layout.dim[0].label if decoded.layout.dim else ''
        if label and label in seen:
            continue
        seen.add(label)
        chunks.append(np.asarray(decoded.data, dtype=float))
    return np.concatenate(chunks) if chunks else np.zeros(0)


def check_journal(contents: BagContents, site: Site, values: dict) -> JournalCheck:
    """Replay the bag's journal with the ekf_tracker parameter ``values``; compare."""
    from ekf_tracker.odometry import odometry_vector, odometry_vector_from_msg
    from ekf_tracker.tracker import journal_records, KIND_START, replay_journal, TrackerCore

    data = journal_data(contents)
    starts = sum(1 for kind, _, _ in journal_records(data) if kind == KIND_START)
    start = time.process_time()
    replayed = replay_journal(lambda: TrackerCore(values, site), data)
    cpu = time.process_time() - start
    recorded: dict[int, list[np.ndarray]] = defaultdict(list)
    count = 0
    for msg in contents.by_topic(ODOM_TOPIC):
        stamp, vec = odometry_vector_from_msg(msg.decode())
        recorded[stamp].append(vec)
        count += 1
    unobserved = float(values['unobserved_variance'])
    matched = unmatched = 0
    worst = 0.0
    for out in replayed:
        stamp, vec = odometry_vector(out.t_s, out.mean, out.covariance, unobserved)
        twins = recorded.get(stamp)
        if not twins:
            unmatched += 1
            continue
        diff = min(float(np.max(np.abs(vec - twin))) for twin in twins)
        worst = max(worst, diff)
        matched += 1
    return JournalCheck(int(data.size), starts, len(replayed), count, matched, unmatched,
                        worst, cpu)


def main(argv: list[str] | None = None) -> int:
    """Command line (module doc)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('bag', type=Path)
    parser.add_argument('--preset', choices=('tuned', 'paper'), default='tuned')
    parser.add_argument('--rig', default='', help='rig file (default params/rig.yaml)')
    parser.add_argument('--params-file', action='append', default=[], metavar='FILE',
                        help='extra ekf_tracker params file (as the main job got it)')
    parser.add_argument('--tolerance', type=float, default=1e-9)
    args = parser.parse_args(argv)
    from lsvls_bringup.core_configs import ekf_parameters
    from lsvls_core.paths import default_rig_file
    from lsvls_core.rig import load_site

    site = load_site(args.rig or default_rig_file())
    values = ekf_parameters(args.preset, extra_params_files=tuple(args.params_file))
    contents = open_bag(args.bag)
    if contents.truncated:
        print(f'warning: truncated bag: {contents.problem}', file=sys.stderr)
    check = check_journal(contents, site, values)
    if check.journal_values == 0:
        print(f'error: {args.bag}: no EKF journal (/ekf_tracker/inputs) in the bag',
              file=sys.stderr)
        return 2
    print(f'journal: {check.journal_values} values from {check.starts} EKF process(es), '
          f'{check.replayed} odometry replayed '
          f'({check.cpu_s:.2f} s CPU), {check.recorded} recorded, {check.matched} matched, '
          f'{check.unmatched} without a recorded twin; largest difference '
          f'{check.max_difference:.3g} (tolerance {args.tolerance:g})')
    ok = check.passes(args.tolerance)
    print('reproduced' if ok else 'NOT reproduced')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
