"""The whole graph when things go wrong: one CPU core, and every marker hidden for 1 s.

Each test runs the main job (``--sim-time``: the simulated clock slows down while a node
falls behind, so the outcome does not depend on the machine's speed) and checks what a
stock subscriber of /winder/odom and /winder/ground_truth sees, in its own process.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import subprocess
import sys
import threading
import time

from nav_msgs.msg import Odometry
import numpy as np
import pytest
from ros_helpers import private_node

from lsvls_bringup.run_evaluation import FIX_HOLD_S
from lsvls_ros.qos import RELIABLE_QOS

pytestmark = [pytest.mark.slow, pytest.mark.ros]


class StockSubscriber:
    """/winder/odom and /winder/ground_truth as any other robot would see them."""

    def __init__(self) -> None:
        self.odom: list[tuple[float, float, float]] = []     # stamp s, x m, y m
        self.truth: list[tuple[float, float, float]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._ready = threading.Event()
        self._thread.start()
        assert self._ready.wait(30.0)

    @staticmethod
    def _row(msg: Odometry) -> tuple[float, float, float]:
        s = msg.header.stamp
        p = msg.pose.pose.position
        return s.sec + s.nanosec * 1e-9, p.x, p.y

    def _spin(self) -> None:
        with private_node('stock_subscriber') as (node, executor):
            node.create_subscription(Odometry, '/winder/odom',
                                     lambda m: self.odom.append(self._row(m)), RELIABLE_QOS)
            node.create_subscription(Odometry, '/winder/ground_truth',
                                     lambda m: self.truth.append(self._row(m)), RELIABLE_QOS)
            self._ready.set()
            while not self._stop.is_set():
                executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(30.0)

    def errors_after(self, settle_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(stamps, position errors m) of the odometry after the first ``settle_s``."""
        odom = np.array(sorted(self.odom))
        truth = np.array(sorted(self.truth))
        assert odom.shape[0] > 100 and truth.shape[0] > 100
        keep = (odom[:, 0] >= odom[0, 0] + settle_s) & (odom[:, 0] <= truth[-1, 0])
        t = odom[keep, 0]
        err = np.hypot(odom[keep, 1] - np.interp(t, truth[:, 0], truth[:, 1]),
                       odom[keep, 2] - np.interp(t, truth[:, 0], truth[:, 2]))
        return t, err


def run_main_job(out: Path, laps: float, *extra: str, prefix: tuple[str, ...] = (),
                 timeout_s: float = 600.0) -> tuple[subprocess.CompletedProcess, dict,
                                                    StockSubscriber]:
    """The main job with ``--sim-time`` watched by a stock subscriber; (result, report.json,
    subscriber)."""
    subscriber = StockSubscriber()
    try:
        result = subprocess.run(
            [*prefix, sys.executable, '-m', 'lsvls_bringup.main', '--laps', str(laps),
             '--out', str(out), '--quiet', '--sim-time', *extra],
            capture_output=True, text=True, timeout=timeout_s, env=os.environ)
    finally:
        subscriber.close()
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    report = json.loads((out / 'report' / 'report.json').read_text())
    return result, report, subscriber


def test_graph_pinned_to_one_core_keeps_tracking(tmp_path):
    # the whole graph on core 0: about 70 % of what it needs at real time
    started = time.monotonic()
    result, report, sub = run_main_job(tmp_path, 0.8, prefix=('taskset', '-c', '0'))
    wall = time.monotonic() - started
    # The goal (docs/results.md) is for one core in real time: RMSE <= 2 mm, no gap
    # > 100 ms. Measured on the paced clock: RMSE 0.66-1.09 mm, largest gap 40-100 ms of
    # simulated time (8 runs, others' jobs on the cores); a stall of the estimator process
    # can still leave a longer gap, so this guard allows 300 ms and 3 mm.
    t, err = sub.errors_after(6.0)
    gaps = np.diff(t)
    assert float(np.sqrt(np.mean(err ** 2))) <= 0.003, result.stdout[-2000:]
    assert gaps.max() <= 0.3
    assert report['position_rmse_m'] <= 0.003
    print(f'one core: {wall:.0f} s wall for the run, RMSE '
          f'{1e3 * np.sqrt(np.mean(err ** 2)):.2f} mm, max gap {1e3 * gaps.max():.0f} ms')


def test_fix_is_back_soon_after_every_marker_was_hidden(tmp_path):
    result, report, sub = run_main_job(tmp_path, 0.9, '--blackout', '6:1.0')
    assert len(report['blackouts']) == 1, result.stdout[-2000:]
    blackout = report['blackouts'][0]
    assert 0.95 <= blackout['duration_s'] <= 1.2
    assert blackout['fix_back_after_s'] is not None
    # goal 1.0 s (docs/results.md: 0.23-1.01 s measured); the guard allows 1.5 s
    assert blackout['fix_back_after_s'] <= 1.5, blackout
    # and a stock subscriber sees the odometry right again from then on for the hold time
    # (FIX_HOLD_S: 0.5 s)
    t, err = sub.errors_after(0.0)
    back = blackout['shown_at_s'] + blackout['fix_back_after_s']    # the bag's clock = stamps
    later = (t >= back + 0.05) & (t <= back + FIX_HOLD_S - 0.05)
    # odometry follows the measurements (about 90 Hz with two cameras) and the 50 Hz
    # prediction between them: at least 25 Hz over those 0.4 s
    assert later.sum() >= 10, (later.sum(), t[0], back, t[-1])
    assert err[later].max() < 0.01, (err[later].max(), t[later][err[later].argmax()] - back)


def test_a_flood_of_malformed_camera_messages_changes_nothing(tmp_path):
    """scripts/flood.py beside the run: 2,000 malformed blob messages a second for 10 s on
    the 16 cameras' topics (NaN pixels, an unknown camera, 50 blobs, stamps 100 s ahead,
    pixels off the image). Goal (issue 16): RMSE <= 1.2 x a clean run, no odometry gap >
    100 ms; measured in real time in docs/results.md. Here on the paced clock, guards 2 mm
    and 300 ms (the one-core test's gap guard: a stall of the estimator can still happen).
    """
    flood = {}

    def flood_later() -> None:
        time.sleep(8.0)     # the nodes are up and odometry flows (1.4-2.0 s in real time)
        flood['out'] = subprocess.run(
            [sys.executable, str(Path(__file__).resolve().parents[2] / 'scripts' / 'flood.py'),
             '--rate', '2000', '--seconds', '10'], capture_output=True, text=True,
            timeout=60, env=os.environ).stdout
    thread = threading.Thread(target=flood_later, daemon=True)
    thread.start()
    result, report, sub = run_main_job(tmp_path, 1.0)
    thread.join(60.0)
    sent = int(flood['out'].split()[1])
    assert sent >= 15000, flood
    t, err = sub.errors_after(6.0)
    rmse = float(np.sqrt(np.mean(err ** 2)))
    print(f'flood of {sent} messages: RMSE {1e3 * rmse:.2f} mm, max gap '
          f'{1e3 * np.diff(t).max():.0f} ms')
    assert rmse <= 0.002, result.stdout[-2000:]
    assert np.diff(t).max() <= 0.3
    assert report['position_rmse_m'] <= 0.002
