"""The Jazzy ``main()`` idiom for every LSVLS node, with --help and clean failures."""

from __future__ import annotations

import os
import signal
import sys
from typing import Callable, Sequence

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future

from lsvls_core.config import ConfigError
from lsvls_core.params import describe_parameters, ParameterError, ParamSpec


def wants_help(argv: Sequence[str]) -> bool:
    """True when the user asked for --help before any --ros-args."""
    head = list(argv[1:])
    if '--ros-args' in head:
        head = head[:head.index('--ros-args')]
    return '-h' in head or '--help' in head


def drop_default_event_handlers() -> None:
    """Create publishers and subscriptions without rclpy's default QoS event handlers.

    By default every publisher and subscription gets two event handlers (incompatible
    QoS, incompatible type) that only log warnings; each is an entity the executor
    walks at every wait. With dozens of publishers and subscriptions in one process on
    a 2-core machine that walk was most of the CPU time (measured with py-spy), so the
    graph's containers and the recorder turn the defaults off (a QoS mismatch then
    shows as a missing connection, not a log line).
    """
    from rclpy import event_handler
    for cls in (event_handler.PublisherEventCallbacks, event_handler.SubscriptionEventCallbacks):
        defaults = cls.__init__.__kwdefaults__
        if defaults and 'use_default_callbacks' in defaults:
            defaults['use_default_callbacks'] = False


#: Executor kinds for ``make_executor``.
EXECUTORS = ('events', 'single')

#: Environment variable that chooses the executor of the containers and single-node
#: processes when no ``--executor`` is given.
EXECUTOR_ENV = 'LSVLS_EXECUTOR'

#: The default executor kind (see ``make_executor``; measured in docs/performance.md).
DEFAULT_EXECUTOR = 'events'

#: Longest one call into the EventsExecutor waits (``spin``): any finite value works.
EVENTS_SPIN_SLICE_S = 1.0


def executor_kind(argv: Sequence[str] = ()) -> str:
    """The executor kind: ``--executor KIND`` (or ``--executor=KIND``) before any
    ``--ros-args`` in ``argv``, else ``$LSVLS_EXECUTOR``, else ``DEFAULT_EXECUTOR``.

    Raises ValueError for an unknown kind.
    """
    head = list(argv)
    if '--ros-args' in head:
        head = head[:head.index('--ros-args')]
    kind = os.environ.get(EXECUTOR_ENV) or DEFAULT_EXECUTOR
    for i, arg in enumerate(head):
        if arg == '--executor' and i + 1 < len(head):
            kind = head[i + 1]
        elif arg.startswith('--executor='):
            kind = arg.partition('=')[2]
    if kind not in EXECUTORS:
        raise ValueError(f'executor must be one of {", ".join(EXECUTORS)}, got {kind!r}')
    return kind


def make_executor(kind: str = DEFAULT_EXECUTOR) -> Executor:
    """A new executor of the default context: ``events`` or ``single``.

    ``events`` is ``rclpy.experimental.EventsExecutor`` (C++): it waits on rmw listener
    callbacks and dispatches from one queue instead of rebuilding a Python wait set
    before every callback, which on this graph's 100 Hz topics and timers costs a
    fraction of the SingleThreadedExecutor's CPU per message (docs/performance.md).
    Spin it only with ``spin`` below, never with its own ``spin()``. ``single`` is
    ``rclpy.executors.SingleThreadedExecutor``.
    """
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    if kind == 'single':
        return SingleThreadedExecutor()
    raise ValueError(f'executor must be one of {", ".join(EXECUTORS)}, got {kind!r}')


def spin(executor: Executor) -> None:
    """Run ``executor``'s callbacks until Ctrl-C (SIGINT) or the context shuts down.

    Ctrl-C makes it return (normally) once the running callback has finished: it
    replaces rclpy's SIGINT handler, which shuts the context down at once, so that
    callbacks never publish into a shut-down context (the EventsExecutor logs that race
    as FATAL 'Exception in ... callback'); a second Ctrl-C raises KeyboardInterrupt.
    Raises ExternalShutdownException when the context is shut down by other means (the
    EventsExecutor; the Python executors return) and a callback's exception.

    The EventsExecutor of the PyPI wheels (rclpy 7.1.6, manylinux_2_28) must never spin
    without a timeout: its queue then waits with ``condition_variable::wait_until(
    steady_clock::time_point::max())``, which does not block in this build (libstdc++
    without ``pthread_cond_clockwait``, glibc < 2.30, converts the deadline to the system
    clock); the spinning thread loops holding the queue's mutex, and the timer and DDS
    listener threads never get it to enqueue their events: no timer fires, no message
    is delivered, Ctrl-C does not stop it, one core is busy. ``spin()``, ``spin_once()``
    and ``spin_until_future_complete(f)`` without a timeout all do that; with a finite
    timeout it works, so it is spun in slices of ``EVENTS_SPIN_SLICE_S``
    (docs/performance.md, scripts/executor_repro.py).
    """
    stop = Future()

    def on_sigint(_signum, _frame) -> None:
        if stop.done():
            raise KeyboardInterrupt
        stop.set_result(None)   # ends the EventsExecutor's spin_until_future_complete
        executor.wake()         # ends a Python executor's wait

    try:
        previous = signal.signal(signal.SIGINT, on_sigint)
    except ValueError:  # not the main thread: rclpy's handler stays
        previous = None
    try:
        if isinstance(executor, Executor):  # rclpy's Python executors
            while executor.context.ok() and not stop.done():
                executor.spin_once()
        else:
            while not stop.done():
                executor.spin_until_future_complete(stop, timeout_sec=EVENTS_SPIN_SLICE_S)
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


def run_node(factory: Callable[[], Node], *, executable: str, summary: str,
             specs: Sequence[ParamSpec] = (), argv: Sequence[str] | None = None,
             lean: bool = False) -> int:
    """Create the node with ``factory`` and spin it until Ctrl-C or external shutdown.

    Returns the process exit code: 0 on a clean stop, 2 when a parameter or a
    parameter/calibration file is bad or ``--executor`` unknown (the reason is printed
    to stderr). ``lean`` drops rclpy's default QoS event handlers (see
    ``drop_default_event_handlers``). A node with a ``child_nodes`` attribute (nodes it
    created and owns) gets those spun on the same executor. The executor is
    ``--executor events|single`` before any ``--ros-args``, else ``$LSVLS_EXECUTOR``, else
    ``DEFAULT_EXECUTOR``.
    """
    argv = list(sys.argv if argv is None else argv)
    if wants_help(argv):
        print(f'usage: ros2 run <package> {executable} [--executor events|single] '
              f'[--ros-args -p name:=value --params-file FILE]\n\n{summary}\n\n'
              f'--executor: {", ".join(EXECUTORS)} (default: ${EXECUTOR_ENV}, else '
              f'{DEFAULT_EXECUTOR})\n\nparameters:\n{describe_parameters(specs)}')
        return 0
    try:
        kind = executor_kind(argv[1:])
    except ValueError as exc:
        print(f'{executable}: error: {exc}', file=sys.stderr)
        return 2
    if lean:
        drop_default_event_handlers()
    rclpy.init(args=argv)
    node = None
    executor = None
    code = 0
    try:
        node = factory()
        executor = make_executor(kind)
        executor.add_node(node)
        for child in getattr(node, 'child_nodes', ()):   # a host of several nodes
            executor.add_node(child)
        spin(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ConfigError, ParameterError) as exc:
        print(f'{executable}: error: {exc}', file=sys.stderr)
        code = 2
    except Exception:  # noqa: BLE001 - see below
        # Ctrl-C shuts the context down while a callback may be taking a message or
        # publishing; rclpy then raises (RCLError, RuntimeError) from inside spin. That
        # is the clean-stop path, not a failure; anything else is re-raised.
        if rclpy.ok():
            raise
    finally:
        if executor is not None:  # first: it lets go of the node's entities
            try:
                executor.shutdown(timeout_sec=5.0)
            except Exception:  # noqa: BLE001 - nothing left to stop
                pass
        if node is not None:
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001 - a context already shut down by Ctrl-C
                if rclpy.ok():
                    raise
        rclpy.try_shutdown()
    return code
