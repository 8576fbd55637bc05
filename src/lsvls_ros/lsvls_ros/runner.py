"""The Jazzy ``main()`` idiom for every LSVLS node, with --help and clean failures."""

from __future__ import annotations

import sys
from typing import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from lsvls_core.config import ConfigError
from lsvls_ros.params import describe_parameters, ParameterError, ParamSpec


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


def run_node(factory: Callable[[], Node], *, executable: str, summary: str,
             specs: Sequence[ParamSpec] = (), argv: Sequence[str] | None = None,
             lean: bool = False) -> int:
    """Create the node with ``factory`` and spin it until Ctrl-C or external shutdown.

    Returns the process exit code: 0 on a clean stop, 2 when a parameter or a
    parameter/calibration file is bad (the reason is printed to stderr). ``lean``
    drops rclpy's default QoS event handlers (see ``drop_default_event_handlers``).
    """
    argv = list(sys.argv if argv is None else argv)
    if wants_help(argv):
        print(f'usage: ros2 run <package> {executable} [--ros-args -p name:=value '
              f'--params-file FILE]\n\n{summary}\n\nparameters:\n{describe_parameters(specs)}')
        return 0
    if lean:
        drop_default_event_handlers()
    rclpy.init(args=argv)
    node = None
    code = 0
    try:
        node = factory()
        rclpy.spin(node)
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
        if node is not None:
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001 - a context already shut down by Ctrl-C
                if rclpy.ok():
                    raise
        rclpy.try_shutdown()
    return code
