"""The main job: run the whole simulated LSVLS graph, record a bag, write the report.

Starts the simulator, 16 simulated Wiimote drivers, frame_sync, the triangulator,
the EKF, the camera scheduler, the winder controller, the visualisation and a bag recorder;
waits until /winder/odom flows; runs for ``--laps`` laps of the route; stops every node with
Ctrl-C semantics; joins the recorder's splits, if it was restarted; evaluates the bag (the
report also re-runs the EKF with the paper's noise preset offline over the recorded
/winder/markers); prints the report path.

Supervision: a process of the graph that dies is restarted (``lsvls_bringup.supervisor``:
at once, then with back-off; at most ``--max-restarts`` times within a minute), except the
simulated winder, which stands for the physical world. Each restart is printed (``lsvls:
process ... restarted``) and listed in the report; a run that recovered exits 0. A process
that is not restarted, or dies once more than allowed, ends the run (exit 1) with a message
naming it. Every process runs with the Fast DDS profile ``params/fastdds_lease.xml``
(``FASTRTPS_DEFAULT_PROFILES_FILE``, unless already set): a killed process leaves the ROS
graph after its 2.5 s lease instead of 20 s.
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
from pathlib import Path
import random
import sys
import time

from lsvls_bringup.bringup import CpuWindow, parse_params_overrides, ProcessGraph
from lsvls_bringup.graph import (
    BACKGROUND_NICE,
    build_graph,
    FASTDDS_PROFILE,
    NodeSpec,
    NOT_RECORDED,
)
from lsvls_bringup.supervisor import RestartPolicy
from lsvls_core.config import ConfigError
from lsvls_core.params import ParameterError
from lsvls_core.rig import load_site


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """Command line of the main job."""
    parser = argparse.ArgumentParser(
        prog='lsvls', description=__doc__.splitlines()[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument('--laps', type=float, default=2.0, help='laps of the route to run')
    parser.add_argument('--out', type=Path, default=Path('out'),
                        help='output directory (bag, logs, report)')
    parser.add_argument('--rig', default='', help='rig file (default: params/rig.yaml)')
    parser.add_argument('--preset', choices=('tuned', 'paper'), default='tuned',
                        help='EKF noise preset of /winder/odom')
    parser.add_argument('--policy', choices=('footprint', 'sector'), default='footprint',
                        help='camera scheduler policy')
    parser.add_argument('--params-file', action='append', default=[], metavar='NODE=FILE',
                        help='extra ros__parameters file for a node (name or full name); '
                             'repeatable, applied after the defaults')
    parser.add_argument('--mode', choices=('groups', 'single', 'processes'), default='groups',
                        help='groups: one process per group of nodes (simulator, cameras, '
                             'estimator, control); single: one process; processes: one per '
                             'node')
    parser.add_argument('--startup-timeout', type=float, default=90.0,
                        help='seconds to wait for /winder/odom')
    parser.add_argument('--blackout', action='append', default=[], metavar='AT:DURATION',
                        help='hide every IR marker DURATION s long, AT s after the odometry '
                             "starts (the simulator's ~/hide_markers); repeatable")
    parser.add_argument('--sim-time', action='store_true',
                        help="run the graph on the simulator's /clock, slowed down while a "
                             "node falls behind (results independent of the machine's "
                             'speed); laps and --blackout times are then simulated seconds')
    parser.add_argument('--max-restarts', type=int, default=RestartPolicy().max_restarts,
                        help='restarts of one process allowed within '
                             f'{RestartPolicy().window_s:g} s; 0: the first death of any '
                             'process ends the run')
    parser.add_argument('--truth-rig', default='', metavar='FILE',
                        help='the simulated cameras are mounted as in this rig file (the '
                             'true rig) while the estimator is given --rig')
    parser.add_argument('--calibrate', action='store_true',
                        help="first a calibration lap from the winder's markers (every "
                             'camera awake, without ROS): writes OUT/calibration/rig.yaml and '
                             'tracks with it')
    parser.add_argument('--no-report', action='store_true', help='record only')
    parser.add_argument('--quiet', action='store_true', help='no progress display')
    args = parser.parse_args(argv)
    if not (math.isfinite(args.laps) and args.laps > 0):
        parser.error('--laps must be a positive number')
    if args.max_restarts < 0:
        parser.error('--max-restarts must be >= 0')
    args.blackouts = []
    for item in args.blackout:
        try:
            at, duration = (float(v) for v in item.split(':'))
        except ValueError:
            parser.error(f'--blackout takes AT:DURATION in seconds, got {item!r}')
        if not (math.isfinite(at) and math.isfinite(duration) and at >= 0 and duration > 0):
            parser.error(f'--blackout {item!r}: AT >= 0 and DURATION > 0 s')
        args.blackouts.append((at, duration))
    return args


class Progress:
    """Live view of the run: a private rclpy node subscribing odom and the awake set.

    (Not the 100 Hz ground truth: on a 2-core machine every subscriber counts.) With
    ``sim_time`` its clock follows the simulator's /clock (``now()``).
    """

    def __init__(self, sim_time: bool = False) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter

        from lsvls_ros.qos import LATCHED_QOS

        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(
            'lsvls_progress', context=self.context,
            parameter_overrides=[Parameter('use_sim_time', value=sim_time)])
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.odom = None
        self.odom_count = 0
        self.odom_wall = -math.inf
        self.awake = ''
        self.statuses: dict[str, object] = {}   # newest DiagnosticStatus per name
        # odometry and diagnostics are read in batches (lsvls_ros.polled): this process
        # only counts and displays them
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        from lsvls_ros.polled import PolledReader
        self._reader = PolledReader(self.node)
        self._odom = self._reader.subscribe(
            Odometry, '/winder/odom', QoSProfile(depth=500,
                                                 reliability=ReliabilityPolicy.RELIABLE))
        self._diag = self._reader.subscribe(DiagnosticArray, '/diagnostics',
                                            QoSProfile(depth=500))
        self.node.create_subscription(DiagnosticArray, '/camera_scheduler/active',
                                      self._on_active, LATCHED_QOS)
        from std_srvs.srv import SetBool
        self._hide = self.node.create_client(SetBool, '/winder_sim/hide_markers')
        self._hide_request = SetBool.Request

    def hide_markers(self, hidden: bool) -> None:
        """Ask the simulator to hide (or show) every marker; does not wait for the answer."""
        if self._hide.service_is_ready():
            self._hide.call_async(self._hide_request(data=hidden))
        else:
            print(f'lsvls: /winder_sim/hide_markers is not available; markers '
                  f'{"not hidden" if hidden else "not shown"}', file=sys.stderr)

    def _read(self) -> None:
        odom = self._odom.take()
        if odom:
            self.odom = odom[-1].msg
            self.odom_count += len(odom)
            self.odom_wall = time.monotonic() - odom[-1].age_s
        for got in self._diag.take():
            self._on_diagnostics(got.msg)

    def now(self) -> float:
        """The node's clock, s: the simulator's /clock with ``sim_time``, else system time."""
        return self.node.get_clock().now().nanoseconds * 1e-9

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            self.statuses[status.name] = status

    def diagnosis(self) -> list[str]:
        """What the nodes' /diagnostics say is wrong: each status that is not OK, or whose
        input lags, once per distinct message (the drivers' share one line).
        """
        groups: dict[tuple[str, str], list[str]] = {}
        for name, status in sorted(self.statuses.items()):
            values = {kv.key: kv.value for kv in status.values}
            lag = values.get('lag_mean_ms')
            if status.level == 0 and not (lag and float(lag) > 100.0):
                continue
            node, _, component = name.partition(': ')
            text = status.message
            if lag and 'behind' not in text:
                text += f' (input lag {float(lag):.0f} ms)'
            groups.setdefault((component, text), []).append(node)
        lines = []
        for (component, text), nodes in groups.items():
            who = nodes[0] if len(nodes) == 1 else f'{len(nodes)} nodes ({component})'
            lines.append(f'  {who}: {text}')
        return lines or ['  every node reporting on /diagnostics says OK']

    def _on_active(self, msg) -> None:
        for status in msg.status:
            for kv in status.values:
                if kv.key == 'awake':
                    self.awake = kv.value

    def spin_for(self, seconds: float) -> None:
        """Process callbacks for ``seconds`` of wall time."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=max(0.0, min(0.05, end - time.monotonic())))
            self._read()

    def line(self) -> str:
        """One status line."""
        pose = ''
        if self.odom is not None:
            p = self.odom.pose.pose.position
            pose = f'  odom x {p.x:+.3f} y {p.y:+.3f} m'
        return f'odom msgs {self.odom_count:6d}{pose}  awake [{self.awake}]'

    def close(self) -> None:
        """Shut the private context down."""
        self.executor.shutdown()
        self._reader.destroy()
        self.node.destroy_node()
        self._rclpy.shutdown(context=self.context)


def run(args: argparse.Namespace) -> int:
    """Run the job; returns the exit code."""
    from lsvls_core.paths import default_rig_file, params_dir

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 100)))
    profile = os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE',
                                    str(params_dir() / FASTDDS_PROFILE))
    rig_file = args.rig or default_rig_file()
    try:
        site = load_site(rig_file)
        truth_site = load_site(args.truth_rig) if args.truth_rig else None
        overrides = parse_params_overrides(args.params_file)
    except (ConfigError, ValueError) as exc:
        print(f'lsvls: error: {exc}', file=sys.stderr)
        return 2
    if truth_site is not None and truth_site.camera_ids != site.camera_ids:
        print(f'lsvls: error: --truth-rig {args.truth_rig}: camera ids '
              f"{truth_site.camera_ids} differ from the rig file's {site.camera_ids}",
              file=sys.stderr)
        return 2
    stamp = datetime.datetime.now().strftime('%Y%m%d_%H%M%S')
    out = args.out.resolve()
    bag_path = out / f'bag_{stamp}'
    # the drivers render the true rig: --truth-rig, else the rig file as given (also when
    # the estimator then tracks with a calibrated one)
    truth_rig_file = str(Path(args.truth_rig).resolve()) if args.truth_rig else ''
    calibration = None
    if args.calibrate:
        calibration = run_calibration(site, truth_site, out, overrides)
        if calibration is None:
            return 1
        truth_rig_file = truth_rig_file or str(Path(rig_file).resolve())
        site, args.rig = calibration.site, str(calibration.path)
    nodes = build_graph(site, rig_file=args.rig, ekf_preset=args.preset,
                        scheduler_policy=args.policy, sim_time=args.sim_time,
                        truth_rig_file=truth_rig_file)
    recorder = NodeSpec('bag_recorder', 'lsvls_bringup', 'recorder',
                        'lsvls_bringup.recorder_node',
                        parameters={'bag_path': str(bag_path), 'exclude': list(NOT_RECORDED),
                                    'split_if_exists': True,
                                    **({'use_sim_time': True} if args.sim_time else {})},
                        node_class='lsvls_bringup.recorder_node:BagRecorder',
                        group='background', nice=BACKGROUND_NICE)
    try:
        graph = ProcessGraph([recorder] + nodes, params_dir=params_dir(),
                             log_dir=out / f'logs_{stamp}', overrides=overrides,
                             mode=args.mode,
                             policy=RestartPolicy(max_restarts=args.max_restarts))
    except ValueError as exc:
        print(f'lsvls: error: {exc}', file=sys.stderr)
        return 2
    try:
        for spec in graph.nodes:
            spec.resolve_parameters(graph.params_dir, overrides.get(spec.name, ()))
    except (ConfigError, ParameterError) as exc:
        print(f'lsvls: error: {exc}', file=sys.stderr)
        return 2
    print(f'lsvls: starting {len(graph.nodes)} nodes (ROS_DOMAIN_ID='
          f'{os.environ["ROS_DOMAIN_ID"]}, Fast DDS profile {profile}, logs in '
          f'{graph.log_dir})', flush=True)
    graph.start(supervise=True, defer_spare=True)
    progress = Progress(sim_time=args.sim_time)
    cpu = CpuWindow(graph)
    code = 0
    try:
        started = time.monotonic()
        while progress.odom_count == 0:
            progress.spin_for(0.2)
            dead = report_supervision(graph)
            if dead or time.monotonic() - started > args.startup_timeout:
                if not dead:
                    print(f'lsvls: no /winder/odom after {args.startup_timeout:.0f} s; what '
                          f'the nodes report:\n' + '\n'.join(progress.diagnosis())
                          + f'\n  {cpu.report()}', file=sys.stderr)
                return 1
        graph.release_spare()   # the warm spare's imports, now that the start-up is done
        duration = args.laps * site.route.lap_period + 1.0
        print(f'lsvls: odometry flowing after {time.monotonic() - started:.1f} s; running '
              f'{args.laps:g} laps ({duration:.1f} s)', flush=True)
        t_run = time.monotonic()
        cpu.start()
        events = sorted([(at, True) for at, _ in args.blackouts]
                        + [(at + d, False) for at, d in args.blackouts])
        while args.sim_time and progress.now() == 0.0:  # no /clock taken yet: time 0
            progress.spin_for(0.05)
        sim_start = progress.now()

        def run_time() -> float:
            """Seconds of the run so far: simulated (the simulator's /clock) or wall."""
            if args.sim_time:
                return progress.now() - sim_start
            return time.monotonic() - t_run

        while (elapsed := run_time()) < duration:
            step = 0.5 if not events else max(0.0, min(0.5, events[0][0] - elapsed))
            progress.spin_for(max(step, 0.01) if args.sim_time else step)
            while events and run_time() >= events[0][0]:
                progress.hide_markers(events.pop(0)[1])
            if args.sim_time and time.monotonic() - progress.odom_wall > args.startup_timeout:
                print(f'\nlsvls: no /winder/odom for {args.startup_timeout:.0f} s of wall '
                      'time; what the nodes report:\n' + '\n'.join(progress.diagnosis()),
                      file=sys.stderr)
                code = 1
                break
            if not args.quiet:
                lap = elapsed / site.route.lap_period
                sys.stdout.write(f'\r  t {elapsed:5.1f}/{duration:.0f} s  lap {lap:4.2f}  '
                                 f'{progress.line()}   ')
                sys.stdout.flush()
            if report_supervision(graph):
                code = 1
                break
        print()
        print(f'lsvls: {cpu.report()}')
        if progress.odom_count and time.monotonic() - progress.odom_wall > 1.0:
            print('lsvls: /winder/odom stopped before the end; what the nodes report:\n'
                  + '\n'.join(progress.diagnosis()), file=sys.stderr)
    except KeyboardInterrupt:
        print('\nlsvls: interrupted; stopping the graph')
        code = 130
    finally:
        progress.close()
        codes = graph.stop()
        report_supervision(graph)
        bad = {k: v for k, v in codes.items() if v not in (0, -2, 130)}
        if bad:
            print(f'lsvls: nodes that did not stop cleanly: {bad}', file=sys.stderr)
    from lsvls_bringup.bag import bag_splits, BagError, join_splits
    splits = bag_splits(bag_path)
    if len(splits) > 1:  # a restarted recorder: one bag directory per run all the same
        try:
            join_splits(bag_path)
            print(f'lsvls: joined the bag and its splits {", ".join(p.name for p in splits[1:])}'
                  f' into {bag_path}')
            splits = [bag_path]
        except (BagError, OSError) as exc:
            print(f'lsvls: could not join the bag splits ({exc}); they stay as they are',
                  file=sys.stderr)
    restarts = [event.as_dict() for event in graph.restarts]
    if restarts:
        print(f'lsvls: {len(restarts)} process death(s) during the run: '
              + ', '.join(f'{r["process"]} at {r["died_at_s"]:.1f} s'
                          + (' (not restarted)' if r['gave_up'] else '')
                          for r in restarts))
    print(f'lsvls: bag {bag_path}'
          + (f' and its splits {", ".join(p.name for p in splits[1:])}'
             if len(splits) > 1 else ''))
    if args.no_report or code == 130:
        return code
    extra = ''
    if calibration is not None:
        extra = ("## Calibration\n\nThe run tracked with a rig calibrated from the winder's "
                 'markers first (`--calibrate`, docs/rig_calibration.md): '
                 f'{calibration_summary(calibration)}.\n')
    return max(code, write_reports(splits, site, out / 'report', restarts=restarts,
                                   extra_sections=extra))


def run_calibration(site, truth_site, out: Path, overrides):
    """``--calibrate``: the calibration lap (``lsvls_bringup.calibration_run``); prints
    what it found; None (after a message) when it failed.
    """
    from lsvls_bringup.calibration_run import calibrate_from_winder

    print("lsvls: calibration lap from the winder's markers (every camera awake, without "
          'ROS) ...', flush=True)
    try:
        result = calibrate_from_winder(site, out / 'calibration' / 'rig.yaml',
                                       truth_site=truth_site, extra=overrides)
    except (RuntimeError, ValueError, OSError) as exc:
        print(f'lsvls: calibration failed: {exc}', file=sys.stderr)
        return None
    print(f'lsvls: {calibration_summary(result)}', flush=True)
    return result


def calibration_summary(result) -> str:
    """One paragraph on a calibration lap (console and report)."""
    import numpy as np

    sol = result.solution
    text = (f'calibrated {result.path} in {result.cpu_s:.1f} s CPU: {sol.pair_epochs} pair, '
            f'{sol.single_epochs} single and {sol.anchor_epochs} home epochs, reprojection '
            f'RMS {np.nanmean(sol.rms_px):.2f} px, largest camera move '
            f'{1e3 * result.largest_move_m:.1f} mm')
    if result.plane_error_mm is not None:
        before, after = result.plane_error_mm
        text += (f'; against the true rig, the marker-plane error is {before:.1f} mm with the '
                 f'rig file and {after:.2f} mm calibrated')
    return text


def report_supervision(graph: ProcessGraph) -> bool:
    """Print the supervision's new events (restarts to stdout, the end of the run to stderr
    with the log's tail); True when a process died that is not restarted.
    """
    for event in graph.take_events():
        if not event.gave_up:
            print(f'\nlsvls: {event.line()}', flush=True)
            continue
        node = next(r for r in graph.running if r.name == event.process)
        print(f'\nlsvls: ending the run: {event.line()}; the end of its log '
              f'{node.log_path}:\n{graph.tail(node)}', file=sys.stderr)
    return bool(graph.fatal)


def write_reports(bag_path: Path | list[Path], site, out: Path,
                  restarts: list[dict] | None = None, extra_sections: str = '') -> int:
    """Evaluate the bag or its splits (tuned and paper EKF) and write the report, with the
    processes restarted during the run.
    """
    from lsvls_bringup.bag import open_bag
    from lsvls_bringup.report import write_report
    from lsvls_bringup.report_markdown import comparison_table, offline_presets_section
    from lsvls_bringup.run_evaluation import evaluate
    from lsvls_core.paths import params_dir

    contents = open_bag(bag_path)
    report, truth, est, sched = evaluate(contents, site, strict=False)
    report.restarts = list(restarts or [])
    extra = extra_sections + offline_presets_section(contents, site, params_dir())
    path = write_report(report, truth, est, sched, site, out, extra_sections=extra)
    print(comparison_table(report))
    print(f'\nlsvls: report {path}')
    if not report.evaluated:
        reason = report.fatal or '; '.join(report.not_computed.values())
        print(f'lsvls: cannot evaluate: {reason}', file=sys.stderr)
        return 1
    missed = [g.goal for g in report.goals if g.met is False]
    if missed or report.goals_not_evaluated:
        print(f'lsvls: goals missed: {missed or "none"}; not evaluated: '
              f'{report.goals_not_evaluated or "none"}', file=sys.stderr)
    else:
        print('lsvls: every accuracy goal met')
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point (``ros2 run lsvls_bringup lsvls`` / ``python -m lsvls_bringup.main``)."""
    return run(parse_args(argv))


if __name__ == '__main__':
    sys.exit(main())
