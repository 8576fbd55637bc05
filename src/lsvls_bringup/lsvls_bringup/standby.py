"""A warm spare process: imports the graph's modules ahead, then becomes a restarted process.

``python -m lsvls_bringup.standby MODULE ...`` imports rclpy and each MODULE (the node
modules and container of the graph: 0.9 s of CPU on this machine, most of what a restarted
process needs before its nodes exist; each step is followed by a pause as long as its CPU
time, so that the spare never takes more than half a core from the graph: 1.7 s of wall
time), then waits for one JSON line on stdin:
``{"argv": ["-m", "pkg.module", ...], "log": "/path/to/process.log"}``. It then sends its
output to the log (appended), and runs the module as ``python -m`` would, with that
``argv``. ``lsvls_bringup.bringup`` keeps one spare while it supervises and hands it the
command line of the next process to restart, so that the outage of a restarted process is
its node set-up, not the interpreter's imports. End of input without a line: exit 0.

The spare also joins the graph while it waits (``join_graph``): rclpy is initialised and a
hidden node that is never spun makes the process's DDS participant, which the graph's
participants discover meanwhile. A container (``lsvls_bringup.container``) run by the spare
creates its nodes in that context, so its subscriptions match the running publishers in
milliseconds instead of after the participant discovery of a new process: 1.3-1.9 s from
the nodes' creation to the first camera frame on this 2-core machine (docs/results.md, issue
16). Any other module gets a process without an rclpy context, as ``python -m`` would.
"""

from __future__ import annotations

import importlib
import inspect
import json
import os
import runpy
import sys
import time
import warnings


def paced(step, *args):
    """``step(*args)``, then a sleep as long as the CPU time it took; its result."""
    cpu = time.process_time()
    out = step(*args)
    time.sleep(min(time.process_time() - cpu, 1.0))
    return out


def warm_type_support() -> None:
    """Load the type support of every imported message and service type (rclpy loads it on
    the first publisher, subscription or client of a type: 0.2 s for the estimator's).
    """
    for name, module in list(sys.modules.items()):
        if '.msg._' not in name and '.srv._' not in name:
            continue
        for attr, value in list(vars(module).items()):
            if attr.startswith('Metaclass_') and hasattr(value, '__import_type_support__'):
                try:
                    value.__import_type_support__()
                except Exception:  # noqa: BLE001 - then rclpy loads it when needed
                    pass


#: Modules that use the spare's rclpy context (they call rclpy.init() only when not ok()).
SHARES_CONTEXT = ('lsvls_bringup.container',)


def join_graph():
    """Initialise rclpy and create a hidden node (no parameter services, no /rosout) that is
    never spun: the DDS participant of this process, discovered while the spare waits.
    Returns the node (kept alive until the process exits: the participant lives as long as
    a node of the context does).
    """
    import rclpy

    rclpy.init(args=[])
    return rclpy.create_node(f'_lsvls_standby_{os.getpid()}', start_parameter_services=False,
                             enable_rosout=False)


def leave_graph(node) -> None:
    """Destroy ``node`` and shut the default context down (for a module that initialises
    rclpy itself, with its own arguments).
    """
    import rclpy

    node.destroy_node()
    rclpy.try_shutdown()


def main(argv: list[str] | None = None) -> int:
    """Entry point (see the module doc)."""
    modules = sys.argv[1:] if argv is None else argv
    import rclpy  # noqa: F401 - the point is to have it imported

    # each step is followed by a pause as long as its CPU time: the spare takes at most half
    # of a core, so that on a machine with little CPU the running graph keeps the rest
    for module in modules:
        paced(importlib.import_module, module)
    # rclpy's logger finds its caller's module (inspect.getmodule) on every call; the first
    # call maps every loaded module's file, 0.3 s with the graph's modules: done here
    paced(inspect.getframeinfo, inspect.currentframe())
    paced(warm_type_support)
    placeholder = paced(join_graph)
    line = sys.stdin.readline()
    if not line.strip():
        leave_graph(placeholder)
        return 0
    order = json.loads(line)
    command = list(order['argv'])
    if command[:1] != ['-m'] or len(command) < 2:
        print(f'standby: can only run "-m module ..." command lines, got {command}',
              file=sys.stderr)
        leave_graph(placeholder)
        return 2
    sys.stdout.flush()
    sys.stderr.flush()
    log = os.open(order['log'], os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    os.dup2(log, 1)
    os.dup2(log, 2)
    os.close(log)
    module = command[1]
    if module not in SHARES_CONTEXT:
        leave_graph(placeholder)
    # (runpy warns when the module was imported already: it was, on purpose)
    warnings.filterwarnings('ignore', category=RuntimeWarning, module='runpy')
    sys.argv = [module, *command[2:]]
    try:
        runpy.run_module(module, run_name='__main__', alter_sys=True)
    except SystemExit as exc:
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
