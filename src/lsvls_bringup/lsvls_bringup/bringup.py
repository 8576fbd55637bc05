"""Starting and stopping the node graph.

Modes:

* ``processes``: each ``NodeSpec`` runs alone as ``python -m <module> --ros-args ...``;
* ``groups``: one container process (``lsvls_bringup.container``) per ``NodeSpec.group``
  (simulator, cameras, estimator, control), each node on the container's executor;
* ``single``: every node in one container process.

Before starting, each node's parameters (its params files' applicable sections,
the user's overrides, then the graph's own values) are merged into one file
``<log_dir>/params/<node>.yaml`` keyed by the node's full name, so that renamed and
namespaced nodes get their settings in every mode. Output goes to
``<log_dir>/<process>.log``. ``stop`` sends SIGINT (the nodes' clean Ctrl-C
path), waits, then escalates to SIGTERM and SIGKILL.

Supervision (``start(supervise=True)``): a thread checks the processes every
``SUPERVISION_PERIOD_S`` and restarts each one that died with the same command line
(its log is appended to), when ``lsvls_bringup.supervisor.RestartPolicy`` says so.
Not restarted: a process holding a node whose ``NodeSpec.respawn`` is false (the
simulated winder), and a process that exited with ``CONFIG_ERROR_CODE`` (a bad parameter
or file fails the same way again). Such a process, or one past the policy's limit, is put
in ``fatal`` and the caller ends the run. Every death is kept in ``restarts``
(``RestartEvent``) and queued for ``take_events``. While supervising, one warm spare
process (``lsvls_bringup.standby``) has the graph's modules imported and becomes the next
restarted process; it is started with the graph (or, with ``defer_spare``, at
``release_spare``: the main job releases it once odometry flows) and ``SPARE_DELAY_S``
after each use (its imports take about 0.9 s of CPU: not while a restarted process sets
up its nodes).
``<log_dir>/pids.json`` maps each process name to its current PID.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
import json
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time

from lsvls_bringup.graph import NodeSpec
from lsvls_bringup.supervisor import RestartPolicy, Supervisor

MODES = ('processes', 'groups', 'single')

#: How often the supervision thread looks for dead processes, s.
SUPERVISION_PERIOD_S = 0.05

#: Seconds after a restart before a new spare starts.
SPARE_DELAY_S = 1.0

#: Exit code of a node or container that cannot start with its parameters or files.
CONFIG_ERROR_CODE = 2


@dataclass
class RunningNode:
    """A started process: one node (``name`` = its full name), or a container of several.

    ``command`` starts it again; ``restartable`` is false when one of its nodes must not be
    respawned; ``restarts`` counts the restarts so far.
    """

    name: str
    specs: list[NodeSpec]
    process: subprocess.Popen
    log_path: Path
    command: list[str] = field(default_factory=list)
    restartable: bool = True
    restarts: int = 0
    started_at_s: float = 0.0


@dataclass
class RestartEvent:
    """One death of a supervised process (times in s since the graph started).

    ``restarted_at_s`` is None while the restart is pending or when there is none
    (``gave_up``: the run ends; ``reason`` says why).
    """

    process: str
    exit_code: int
    died_at_s: float
    ran_s: float
    delay_s: float
    restarted_at_s: float | None
    gave_up: bool
    reason: str

    def as_dict(self) -> dict:
        """JSON-friendly dict."""
        return asdict(self)

    def line(self) -> str:
        """One human-readable line."""
        what = (f'not restarted: {self.reason}' if self.gave_up
                else f'restarted at {self.restarted_at_s:.1f} s ({self.reason})'
                if self.restarted_at_s is not None
                else f'restart pending ({self.reason})')
        return (f'process {self.process} exited with code {self.exit_code} at '
                f'{self.died_at_s:.1f} s after running {self.ran_s:.1f} s; {what}')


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


def process_cpu_seconds(pid: int) -> float | None:
    """User + system CPU seconds of process ``pid`` (Linux /proc), None if unreadable."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rpartition(')')[2].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    except (OSError, ValueError, IndexError):
        return None


class CpuWindow:
    """CPU use of the graph's processes between ``start()`` and ``report()``."""

    def __init__(self, graph: ProcessGraph) -> None:
        self.graph = graph
        self.start()

    def start(self) -> None:
        """Begin a window now."""
        self._t0 = time.monotonic()
        self._cpu0 = self.graph.cpu_seconds()

    def percent(self) -> tuple[float, dict[str, float]]:
        """(window s, {process: % of one core since start()}), highest first."""
        span = max(time.monotonic() - self._t0, 1e-6)
        now = self.graph.cpu_seconds()
        use = {name: 100.0 * (cpu - self._cpu0.get(name, 0.0)) / span
               for name, cpu in now.items()}
        return span, dict(sorted(use.items(), key=lambda kv: -kv[1]))

    def report(self) -> str:
        """One line: total and per-process CPU of the window, the load average."""
        span, use = self.percent()
        load = os.getloadavg()[0] if hasattr(os, 'getloadavg') else math.nan
        parts = ', '.join(f'{name.removeprefix("container_")} {pct:.0f} %'
                          for name, pct in use.items())
        return (f'CPU over {span:.0f} s: {sum(use.values()):.0f} % of one core in all '
                f'({os.cpu_count()} cores, load average {load:.2f}): {parts}')


class ProcessGraph:
    """The graph as one process per node."""

    def __init__(self, nodes: list[NodeSpec], *, params_dir: Path, log_dir: Path,
                 overrides: dict[str, tuple[str, ...]] | None = None,
                 python: str = sys.executable, env: dict[str, str] | None = None,
                 mode: str = 'processes', policy: RestartPolicy | None = None) -> None:
        if mode not in MODES:
            raise ValueError(f'mode must be one of {", ".join(MODES)}, got {mode!r}')
        self.mode = mode
        self.nodes = nodes
        self.params_dir = params_dir
        self.log_dir = log_dir
        self.overrides = overrides or {}
        self.python = python
        self.env = {**os.environ, **(env or {})}
        self.running: list[RunningNode] = []
        self.policy = policy or RestartPolicy()
        self.restarts: list[RestartEvent] = []
        self.fatal: list[tuple[RunningNode, str]] = []
        self._supervisor = Supervisor(self.policy)
        self._events: list[RestartEvent] = []
        self._pending: dict[str, RestartEvent] = {}
        self._lock = threading.Lock()
        self._stop_supervision = threading.Event()
        self._thread: threading.Thread | None = None
        self._t0 = time.monotonic()
        self._spare: subprocess.Popen | None = None
        self._spare_due = math.inf
        unknown = set(self.overrides) - {n.name for n in nodes} - {n.fqn for n in nodes}
        if unknown:
            raise ValueError(f'--params-file names unknown node(s): {", ".join(sorted(unknown))}')

    def params_file(self, spec: NodeSpec) -> Path:
        """Write and return the merged parameters file of one node."""
        extra = self.overrides.get(spec.name, ()) + self.overrides.get(spec.fqn, ())
        return spec.write_params_file(self.params_dir, self.log_dir / 'params', extra)

    def _popen(self, command: list[str], specs: list[NodeSpec], log_path: Path,
               mode: str) -> subprocess.Popen:
        with log_path.open(mode) as log:
            proc = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT,
                                    env=self.env, start_new_session=True)
        nice = min(spec.nice for spec in specs)
        if nice > 0:
            try:
                os.setpriority(os.PRIO_PROCESS, proc.pid, nice)
            except OSError:  # the process already ended: the supervision sees it
                pass
        return proc

    def _launch(self, name: str, specs: list[NodeSpec], command: list[str]) -> None:
        log_path = self.log_dir / f'{name.strip("/").replace("/", "_")}.log'
        proc = self._popen(command, specs, log_path, 'w')
        self.running.append(RunningNode(name, specs, proc, log_path, command,
                                        all(spec.respawn for spec in specs),
                                        started_at_s=self.elapsed()))

    def elapsed(self) -> float:
        """Seconds since the graph was created (the clock of ``RestartEvent``)."""
        return time.monotonic() - self._t0

    def start(self, supervise: bool = False, defer_spare: bool = False) -> None:
        """Write the merged parameter files, then start every process; with ``supervise``
        also the supervision thread (see the module doc). ``defer_spare``: the warm spare
        starts only at :meth:`release_spare` (its imports then do not compete with the
        graph's start-up for the CPU).
        """
        self._start()
        self._write_pids()
        if supervise:
            if defer_spare:
                self._spare_due = math.inf
            else:
                self._spare = self._start_spare()
            self._thread = threading.Thread(target=self._supervise_loop, name='supervision',
                                            daemon=True)
            self._thread.start()

    def _start(self) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        files = {id(spec): self.params_file(spec) for spec in self.nodes}
        if self.mode == 'processes':
            for spec in self.nodes:
                self._launch(spec.fqn, [spec], spec.command(self.python, files[id(spec)]))
            return
        groups: dict[str, list[NodeSpec]] = {}
        for spec in self.nodes:
            group = spec.group if self.mode == 'groups' else 'all'
            groups.setdefault(group if spec.node_class else spec.fqn, []).append(spec)
        for group, specs in groups.items():
            if len(specs) == 1 and not specs[0].node_class:
                spec = specs[0]
                self._launch(spec.fqn, [spec], spec.command(self.python, files[id(spec)]))
                continue
            listing = [{'node_class': s.node_class,
                        'ros_args': s.ros_arguments(files[id(s)]),
                        'shared_poll': s.shared_poll} for s in specs]
            spec_path = self.log_dir / f'container_{group}.json'
            spec_path.write_text(json.dumps(listing, indent=1))
            self._launch(f'container_{group}', specs,
                         [self.python, '-m', 'lsvls_bringup.container', str(spec_path)])

    def failed(self) -> list[RunningNode]:
        """Nodes whose process has exited."""
        return [r for r in self.running if r.process.poll() is not None]

    def _supervise_loop(self) -> None:
        while not self._stop_supervision.wait(SUPERVISION_PERIOD_S):
            self.supervise()

    def supervise(self) -> None:
        """One supervision step: decide about newly dead processes, restart those due."""
        with self._lock:
            if self._stop_supervision.is_set():
                return
            now = self.elapsed()
            for r in self.running:
                code = r.process.poll()
                if code is None or r.name in self._pending or any(f is r for f, _ in self.fatal):
                    continue
                self._on_death(r, code, now)
            for r in self.running:
                event = self._pending.get(r.name)
                if event is not None and now >= event.died_at_s + event.delay_s:
                    self._restart(r, event)
            if self._spare is None and now >= self._spare_due:
                self._spare = self._start_spare()

    def release_spare(self) -> None:
        """Let the supervision thread start a deferred spare now."""
        self._spare_due = min(self._spare_due, self.elapsed())

    def _write_pids(self) -> None:
        pids = {r.name: r.process.pid for r in self.running}
        (self.log_dir / 'pids.json').write_text(json.dumps(pids, indent=1))

    def _start_spare(self) -> subprocess.Popen:
        """A standby process with every node module of the graph imported."""
        modules = sorted({spec.module for spec in self.nodes}
                         | {spec.node_class.partition(':')[0] for spec in self.nodes
                            if spec.node_class}
                         | {'lsvls_ros.runner'})
        with (self.log_dir / 'standby.log').open('a') as log:
            proc = subprocess.Popen([self.python, '-m', 'lsvls_bringup.standby', *modules],
                                    stdin=subprocess.PIPE, stdout=log,
                                    stderr=subprocess.STDOUT, env=self.env,
                                    start_new_session=True, text=True)
        return proc

    def _take_spare(self, r: RunningNode) -> subprocess.Popen | None:
        """The spare, told to run ``r``'s command (None when there is none alive)."""
        spare = self._spare
        if spare is None or r.command[:2] != [self.python, '-m']:
            return None
        self._spare = None
        if spare.poll() is not None:
            return None
        try:
            spare.stdin.write(json.dumps({'argv': r.command[1:],
                                          'log': str(r.log_path)}) + '\n')
            spare.stdin.close()
        except OSError:
            return None
        nice = min(spec.nice for spec in r.specs)
        if nice > 0:
            try:
                os.setpriority(os.PRIO_PROCESS, spare.pid, nice)
            except OSError:
                pass
        return spare

    def _on_death(self, r: RunningNode, code: int, now: float) -> None:
        ran = now - r.started_at_s
        if not r.restartable:
            reason = (f'{r.name} holds ' + ', '.join(s.fqn for s in r.specs if not s.respawn)
                      + ', which is not restarted')
            self._give_up(r, RestartEvent(r.name, code, now, ran, 0.0, None, True, reason))
            return
        if code == CONFIG_ERROR_CODE:
            self._give_up(r, RestartEvent(r.name, code, now, ran, 0.0, None, True,
                                          f'{r.name} cannot start with its parameters or '
                                          'files (exit code 2); see its log'))
            return
        decision = self._supervisor.on_death(r.name, now)
        event = RestartEvent(r.name, code, now, ran, decision.delay_s, None,
                             not decision.restart, decision.reason)
        if not decision.restart:
            self._give_up(r, event)
            return
        self._pending[r.name] = event
        self.restarts.append(event)

    def _give_up(self, r: RunningNode, event: RestartEvent) -> None:
        self.fatal.append((r, event.reason))
        self.restarts.append(event)
        self._events.append(event)

    def _restart(self, r: RunningNode, event: RestartEvent) -> None:
        del self._pending[r.name]
        with r.log_path.open('a') as log:
            log.write(f'\n--- {event.line()}\n')
        r.process = self._take_spare(r) or self._popen(r.command, r.specs, r.log_path, 'a')
        self._spare_due = self.elapsed() + SPARE_DELAY_S
        self._write_pids()
        r.restarts += 1
        r.started_at_s = self.elapsed()
        event.restarted_at_s = r.started_at_s
        self._events.append(event)

    def take_events(self) -> list[RestartEvent]:
        """Deaths decided since the last call: restarted ones and the ones given up on."""
        with self._lock:
            events, self._events = self._events, []
        return events

    def stop(self, timeout_s: float = 10.0) -> dict[str, int]:
        """Stop the supervision, Ctrl-C every node, then escalate; returns {fqn: exit code}."""
        with self._lock:
            self._stop_supervision.set()
        if self._thread is not None:
            self._thread.join(5.0)
        if self._spare is not None:
            try:
                self._spare.stdin.close()   # end of input: the spare exits 0
                self._spare.wait(5.0)
            except (OSError, subprocess.TimeoutExpired):
                self._spare.kill()
                self._spare.wait()
            self._spare = None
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
        return {r.name: r.process.wait() for r in self.running}

    def cpu_seconds(self) -> dict[str, float]:
        """{process name: CPU seconds (user + system) used so far} of the live processes."""
        out = {}
        for r in self.running:
            cpu = process_cpu_seconds(r.process.pid)
            if cpu is not None:
                out[r.name] = cpu
        return out

    def tail(self, node: RunningNode, lines: int = 15) -> str:
        """Last lines of a node's log."""
        try:
            return '\n'.join(node.log_path.read_text(errors='replace').splitlines()[-lines:])
        except OSError:
            return ''
