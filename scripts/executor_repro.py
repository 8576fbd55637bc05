"""Does rclpy's EventsExecutor deliver timer-driven messages? A minimal reproduction.

``python scripts/executor_repro.py CASE|all --executor events|single
--spin slices|forever|runner [--seconds 5]``

``--spin slices`` spins with ``spin_once(timeout_sec=0.05)`` in a loop, ``--spin forever``
with ``executor.spin()`` (no timeout), ``--spin runner`` with ``lsvls_ros.runner.spin``
(the workaround: ``spin_until_future_complete`` with a 1 s timeout in a loop); with the
last two a watchdog thread prints the result and ends the process. In the PyPI wheels
(rclpy 7.1.6, manylinux_2_28) every case works with ``slices`` and ``runner`` and fails
with ``events`` + ``forever``: nothing is received, no timer fires, one core is busy
(see ``lsvls_ros.runner.spin`` and docs/performance.md).

Cases (a publisher node publishes ``std_msgs/UInt32`` from a 100 Hz ``create_timer``, a
subscriber node counts what arrives; the line printed is ``CASE EXECUTOR SPIN: published N,
received M``):

* ``procs``: publisher and subscriber in two processes (this script starts the other
  one with ``--role``), each on its own executor of the chosen kind;
* ``inproc``: both nodes in one process, on one executor;
* ``simtime``: like ``inproc`` but both nodes have ``use_sim_time`` and a third process
  publishes ``/clock`` (a wall-clock 1 kHz timer, 1 ms steps);
* ``container``: the pattern of ``lsvls_bringup.container``: several nodes are created
  first, a timer is created on the first of them afterwards (the shared poll timer),
  then every node is added to the executor; the timer's callback publishes;
* ``late``: the timer is created after the node has been added to the executor
  (spinning already).
* ``steady``: a timer on a ``STEADY_TIME`` clock (``create_timer(..., clock=...)``,
  as ``winder_sim`` with ``publish_clock``).
* ``service``: the subscriber node also offers a ``std_srvs/SetBool`` service that a
  client in the same executor calls 10 times (as the controller's enable_winding).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import UInt32
from std_srvs.srv import SetBool

TOPIC = '/repro/data'


def make_executor(kind: str):
    """A fresh executor of the given kind."""
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    return SingleThreadedExecutor()


class Counter:
    """Counts calls; remembers the first and last message's ``data``."""

    def __init__(self) -> None:
        self.n = 0
        self.first = self.last = None

    def __call__(self, msg=None, *_args) -> None:
        self.n += 1
        data = getattr(msg, 'data', None)
        if isinstance(data, int):
            self.first = data if self.first is None else self.first
            self.last = data

    def span(self) -> str:
        """'of K sent' (K = last - first + 1 of one publisher's sequence numbers)."""
        return '' if self.first is None else f' of {self.last - self.first + 1} in its span'


def publisher(node: Node, *, clock: Clock | None = None, create_timer: bool = True):
    """A 100 Hz timer on ``node`` that publishes; returns (publish counter, timer)."""
    pub = node.create_publisher(UInt32, TOPIC, 10)
    sent = Counter()

    def tick() -> None:
        sent.n += 1
        pub.publish(UInt32(data=sent.n))
    timer = node.create_timer(0.01, tick, clock=clock) if create_timer else None
    return sent, timer, tick


def spin_for(executor, seconds: float, style: str, report=None) -> None:
    """Spin for ``seconds`` of wall time; then call ``report`` (if given).

    ``style`` ``slices``: ``spin_once(timeout_sec=0.05)`` in a loop; ``forever``:
    ``executor.spin()`` (no timeout), ``runner``: ``lsvls_ros.runner.spin`` (the
    workaround), both while a watchdog thread calls ``report`` and ends the process with
    ``os._exit(0)`` after ``seconds`` (the broken EventsExecutor does not return, nor
    stop on Ctrl-C).
    """
    if style in ('forever', 'runner'):
        def watchdog() -> None:
            time.sleep(seconds)
            if report is not None:
                report()
            sys.stdout.flush()
            os._exit(0)
        threading.Thread(target=watchdog, daemon=True).start()
        if style == 'runner':
            from lsvls_ros.runner import spin
            spin(executor)
        else:
            executor.spin()
        return
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    if report is not None:
        report()


def role_main(role: str, kind: str, seconds: float, style: str) -> None:
    """The other process of the 'procs' and 'simtime' cases."""
    rclpy.init()
    executor = make_executor(kind)
    node = Node(f'repro_{role}')
    if role == 'pub':
        sent, _, _ = publisher(node)
    else:  # clock: 1 ms steps of simulated time at 1 kHz wall
        pub = node.create_publisher(ClockMsg, '/clock', 10)
        sent = Counter()
        t0 = time.time()

        def tick() -> None:
            sent.n += 1
            ns = int(t0 * 1e9) + sent.n * 1_000_000
            msg = ClockMsg()
            msg.clock.sec, msg.clock.nanosec = divmod(ns, 1_000_000_000)
            pub.publish(msg)
        node.create_timer(0.001, tick)
    executor.add_node(node)
    spin_for(executor, seconds, style,
             lambda: print(f'{role}: {sent.n} ticks', file=sys.stderr, flush=True))
    node.destroy_node()
    rclpy.try_shutdown()


def start_role(role: str, kind: str, seconds: float, style: str) -> subprocess.Popen:
    """Start this script as the other process."""
    return subprocess.Popen([sys.executable, __file__, 'procs', '--role', role,
                             '--executor', kind, '--seconds', str(seconds), '--spin', style])


def run_case(case: str, kind: str, seconds: float, style: str) -> None:
    """Run one case in this process; prints the result line."""
    rclpy.init()
    executor = make_executor(kind)
    sim = [Parameter('use_sim_time', value=True)] if case == 'simtime' else []
    sub_node = Node('repro_sub', parameter_overrides=sim)
    got = Counter()
    sub_node.create_subscription(UInt32, TOPIC, got, 10)
    others = []
    sent = Counter()
    extra = ''
    if case == 'procs':
        others.append(start_role('pub', kind, seconds, style))
    elif case == 'simtime':
        others.append(start_role('clock', kind, seconds + 2.0, style))
    if case in ('inproc', 'simtime', 'service'):
        pub_node = Node('repro_pub', parameter_overrides=sim)
        sent, _, _ = publisher(pub_node)
        nodes = [sub_node, pub_node]
    elif case == 'steady':
        pub_node = Node('repro_pub')
        sent, _, _ = publisher(pub_node, clock=Clock(clock_type=ClockType.STEADY_TIME))
        nodes = [sub_node, pub_node]
    elif case == 'container':
        polled = [Node(f'repro_polled_{i}') for i in range(4)]
        pubs = [publisher(n, create_timer=False) for n in polled]
        sent = pubs[0][0]

        def poll_all() -> None:
            for _, _, tick in pubs:
                tick()
        polled[0].create_timer(0.01, poll_all)
        nodes = [sub_node, *polled]
    elif case == 'late':
        pub_node = Node('repro_pub')
        nodes = [sub_node, pub_node]
    else:
        nodes = [sub_node]
    for node in nodes:
        executor.add_node(node)
    if case == 'late':
        spin_for(executor, 0.2, 'slices')
        sent, _, _ = publisher(pub_node)
    if case == 'service':
        calls = Counter()
        sub_node.create_service(SetBool, '/repro/enable',
                                lambda req, resp: (calls(), resp)[1])
        client = pub_node.create_client(SetBool, '/repro/enable')
        answered = 0
        for _ in range(10):
            future = client.call_async(SetBool.Request(data=True))
            executor.spin_until_future_complete(future, timeout_sec=2.0)
            answered += bool(future.done() and future.result() is not None)
        extra = f', service calls {calls.n}, answered {answered}'
    def report() -> None:
        for proc in others:
            proc.wait(timeout=30)
        print(f'{case} {kind} {style}: published '
              f'{"(other process)" if case == "procs" else sent.n}, received {got.n}'
              f'{got.span() if case == "procs" else ""} in {seconds:.0f} s{extra}', flush=True)
    # 'procs': spin until the publisher process has run its ``seconds`` (its start-up
    # takes a while), counting what arrives in its span of sequence numbers.
    spin_for(executor, seconds + (4.0 if case == 'procs' else 0.0), style, report)
    for node in nodes:
        node.destroy_node()
    executor.shutdown()
    rclpy.try_shutdown()


def main() -> int:
    """Entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('case', choices=('procs', 'inproc', 'simtime', 'container', 'late',
                                         'steady', 'service', 'all'))
    parser.add_argument('--executor', choices=('events', 'single'), default='events')
    parser.add_argument('--seconds', type=float, default=5.0)
    parser.add_argument('--spin', choices=('slices', 'forever', 'runner'), default='slices',
                        help='slices: spin_once(timeout_sec=0.05) in a loop; forever: '
                             'executor.spin() without a timeout; runner: '
                             'lsvls_ros.runner.spin (the workaround)')
    parser.add_argument('--role', choices=('pub', 'clock'), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.role:
        role_main(args.role, args.executor, args.seconds, args.spin)
        return 0
    if args.case == 'all':
        for case in ('procs', 'inproc', 'simtime', 'container', 'late', 'steady', 'service'):
            subprocess.run([sys.executable, __file__, case, '--executor', args.executor,
                            '--seconds', str(args.seconds), '--spin', args.spin],
                           check=False, timeout=120)
        return 0
    run_case(args.case, args.executor, args.seconds, args.spin)
    return 0


if __name__ == '__main__':
    sys.exit(main())
