"""Helpers for tests that start real nodes: node processes and a private rclpy context."""

from __future__ import annotations

from contextlib import contextmanager
import os
import signal
import subprocess
import sys
import time
from typing import Any, Callable, Iterator, Sequence

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node


def ros_args(params: dict[str, Any] | None = None, remaps: dict[str, str] | None = None,
             params_file: str | None = None) -> list[str]:
    """Command-line ``--ros-args`` for parameters, remappings and a params file."""
    args = ['--ros-args']
    if params_file:
        args += ['--params-file', params_file]
    for key, value in (params or {}).items():
        if isinstance(value, bool):
            text = 'true' if value else 'false'
        elif isinstance(value, (list, tuple)):
            text = '[' + ','.join(str(v) for v in value) + ']'
        else:
            text = str(value)
        args += ['-p', f'{key}:={text}']
    for src, dst in (remaps or {}).items():
        args += ['-r', f'{src}:={dst}']
    return args


@contextmanager
def node_process(module: str, params: dict[str, Any] | None = None,
                 remaps: dict[str, str] | None = None, extra_args: Sequence[str] = (),
                 env: dict[str, str] | None = None) -> Iterator[subprocess.Popen]:
    """Run ``python -m module --ros-args ...`` as a separate process; SIGINT it on exit."""
    cmd = [sys.executable, '-m', module, *extra_args, *ros_args(params, remaps)]
    proc = subprocess.Popen(cmd, env={**os.environ, **(env or {})}, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


@contextmanager
def private_node(name: str = 'test_probe') -> Iterator[tuple[Node, SingleThreadedExecutor]]:
    """A node in its own rclpy Context with a SingleThreadedExecutor."""
    context = Context()
    rclpy.init(context=context)
    node = Node(name, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)


def spin_until(executor: SingleThreadedExecutor, predicate: Callable[[], bool],
               timeout_s: float) -> bool:
    """Spin until ``predicate()`` is true or ``timeout_s`` (wall) elapses."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.02)
    return predicate()
