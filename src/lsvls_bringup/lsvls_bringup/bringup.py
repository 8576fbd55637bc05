"""Starting and stopping the node graph as separate processes.

Each ``NodeSpec`` runs as ``python -m <module> --ros-args ...`` with its output
in ``<log_dir>/<namespace>_<name>.log``. ``stop`` sends SIGINT to every node
(the nodes' clean Ctrl-C path), waits, then escalates to SIGTERM and SIGKILL.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from lsvls_bringup.graph import NodeSpec


@dataclass
class RunningNode:
    """A started node process."""

    spec: NodeSpec
    process: subprocess.Popen
    log_path: Path


def parse_params_overrides(items: list[str]) -> dict[str, tuple[str, ...]]:
    """``['ekf_tracker=my.yaml', ...]`` -> {node name or fqn: (paths, ...)}.

    Raises ValueError for an item without '=' or a file that does not exist.
    """
    out: dict[str, tuple[str, ...]] = {}
    for item in items:
        node, sep, path = item.partition('=')
        if not sep or not node or not path:
            raise ValueError(f'--params-file takes NODE=FILE, got {item!r}')
        if not Path(path).is_file():
            raise ValueError(f'--params-file {item!r}: no such file {path!r}')
        out[node] = out.get(node, ()) + (str(Path(path).resolve()),)
    return out


class ProcessGraph:
    """The graph as one process per node."""

    def __init__(self, nodes: list[NodeSpec], *, params_dir: Path, log_dir: Path,
                 overrides: dict[str, tuple[str, ...]] | None = None,
                 python: str = sys.executable, env: dict[str, str] | None = None) -> None:
        self.nodes = nodes
        self.params_dir = params_dir
        self.log_dir = log_dir
        self.overrides = overrides or {}
        self.python = python
        self.env = {**os.environ, **(env or {})}
        self.running: list[RunningNode] = []
        unknown = set(self.overrides) - {n.name for n in nodes} - {n.fqn for n in nodes}
        if unknown:
            raise ValueError(f'--params-file names unknown node(s): {", ".join(sorted(unknown))}')

    def start(self) -> None:
        """Start every node."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        for spec in self.nodes:
            extra = self.overrides.get(spec.name, ()) + self.overrides.get(spec.fqn, ())
            log_path = self.log_dir / (spec.fqn.strip('/').replace('/', '_') + '.log')
            log = log_path.open('w')
            proc = subprocess.Popen(spec.command(self.python, self.params_dir, extra),
                                    stdout=log, stderr=subprocess.STDOUT, env=self.env,
                                    start_new_session=True)
            log.close()
            self.running.append(RunningNode(spec, proc, log_path))

    def failed(self) -> list[RunningNode]:
        """Nodes whose process has exited."""
        return [r for r in self.running if r.process.poll() is not None]

    def stop(self, timeout_s: float = 10.0) -> dict[str, int]:
        """Ctrl-C every node, then escalate; returns {fqn: exit code}."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = [r for r in self.running if r.process.poll() is None]
            if not alive:
                break
            for r in alive:
                try:
                    r.process.send_signal(sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline and any(r.process.poll() is None for r in alive):
                time.sleep(0.05)
        return {r.spec.fqn: r.process.wait() for r in self.running}

    def tail(self, node: RunningNode, lines: int = 15) -> str:
        """Last lines of a node's log."""
        try:
            return '\n'.join(node.log_path.read_text(errors='replace').splitlines()[-lines:])
        except OSError:
            return ''
