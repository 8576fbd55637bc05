"""CPU cost per message of rclpy's SingleThreadedExecutor and EventsExecutor.

``python scripts/executor_bench.py sub|timer|idle --executor events|single [--count N]
[--seconds 20] [--rate 100]``

* ``sub``: this process has one node with ``N`` subscriptions (``std_msgs/UInt32``, one
  topic each); a child process publishes on all ``N`` topics at ``rate`` Hz (one timer,
  EventsExecutor);
* ``timer``: one node with ``N`` timers at ``rate`` Hz (empty callbacks);
* ``idle``: one node, nothing else (the executor's and DDS threads' own cost).

After every topic has delivered and a 2 s warm-up, the CPU time of this process (all
threads: ``time.process_time``) is measured over ``seconds`` of wall time, with the node
spun by ``lsvls_ros.runner.spin`` (``executor.spin()`` for the SingleThreadedExecutor).
One line: ``MODE EXECUTOR N: CPU c s in s s (p % of one core), k callbacks (r/s),
u us per callback``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time

import rclpy
from rclpy.node import Node
from std_msgs.msg import UInt32

from lsvls_ros.runner import make_executor, spin


def topic(i: int) -> str:
    """Topic of subscription ``i``."""
    return f'/bench/t{i:02d}'


def publisher_main(count: int, rate: float) -> None:
    """The child process of ``sub``: publishes on ``count`` topics at ``rate`` Hz."""
    rclpy.init()
    node = Node('bench_pub')
    pubs = [node.create_publisher(UInt32, topic(i), 10) for i in range(count)]
    seq = [0]

    def tick() -> None:
        seq[0] += 1
        msg = UInt32(data=seq[0])
        for pub in pubs:
            pub.publish(msg)
    node.create_timer(1.0 / rate, tick)
    parent = os.getppid()

    def orphaned() -> None:  # the measuring process is gone (killed): end too
        if os.getppid() != parent:
            os._exit(0)
    node.create_timer(1.0, orphaned)
    executor = make_executor('events')
    executor.add_node(node)
    try:
        spin(executor)
    except BaseException:  # noqa: BLE001 - SIGTERM/SIGINT from the parent
        pass
    finally:
        os._exit(0)


def main() -> int:
    """Entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('mode', choices=('sub', 'timer', 'idle', 'pub'))
    parser.add_argument('--executor', choices=('events', 'single'), default='events')
    parser.add_argument('--count', type=int, default=1)
    parser.add_argument('--seconds', type=float, default=20.0)
    parser.add_argument('--rate', type=float, default=100.0)
    args = parser.parse_args()
    if args.mode == 'pub':
        publisher_main(args.count, args.rate)
        return 0
    rclpy.init()
    node = Node('bench')
    calls = [0] * max(args.count, 1)
    seen = set()
    child = None

    def counter(i: int):
        def cb(*_msg) -> None:
            calls[i] += 1
            seen.add(i)
        return cb
    if args.mode == 'sub':
        for i in range(args.count):
            node.create_subscription(UInt32, topic(i), counter(i), 10)
        child = subprocess.Popen([sys.executable, __file__, 'pub', '--count', str(args.count),
                                  '--rate', str(args.rate)], stderr=subprocess.DEVNULL)
    elif args.mode == 'timer':
        for i in range(args.count):
            node.create_timer(1.0 / args.rate, counter(i))
    executor = make_executor(args.executor)
    executor.add_node(node)
    n = args.count if args.mode != 'idle' else 0

    def measure() -> None:
        deadline = time.monotonic() + 60.0
        while len(seen) < n and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(2.0)
        c0, k0, t0 = time.process_time(), sum(calls), time.monotonic()
        time.sleep(args.seconds)
        c1, k1, t1 = time.process_time(), sum(calls), time.monotonic()
        span, cpu, k = t1 - t0, c1 - c0, k1 - k0
        per = f'{1e6 * cpu / k:.0f} us per callback' if k else 'no callbacks'
        print(f'{args.mode} {args.executor} {n}: CPU {cpu:.2f} s in {span:.1f} s '
              f'({100 * cpu / span:.1f} % of one core), {k} callbacks ({k / span:.0f}/s), '
              f'{per}', flush=True)
        if child is not None:
            child.terminate()
            child.wait(timeout=10)
        os._exit(0)
    threading.Thread(target=measure, daemon=True).start()
    spin(executor)
    return 0


if __name__ == '__main__':
    sys.exit(main())
