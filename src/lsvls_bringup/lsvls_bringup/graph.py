"""The LSVLS node graph, described once.

``build_graph`` lists every node of the simulated system with its package,
executable, module, namespace, parameter files and remappings. The bring-up
program (``lsvls_bringup.bringup``) starts it; the ROS 2 launch file
``launch/lsvls.launch.py`` is generated from it (``python -m lsvls_bringup.graph
--emit-launch``) and a test checks the two cannot drift.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field, replace
from pathlib import Path
import sys
from typing import Any

import yaml

from lsvls_core.params import load_node_parameters, ParamSpec, read_sections, section_keys
from lsvls_core.rig import Site

#: Node module -> its ROS-free parameter table (``module:attribute``).
PARAMETER_TABLES = {
    'winder_controller.winder_sim_node': 'winder_controller.params:WINDER_SIM_SPECS',
    'winder_controller.controller_node': 'winder_controller.params:CONTROLLER_SPECS',
    'wiimote_driver.driver_node': 'wiimote_driver.params:DRIVER_SPECS',
    'wiimote_driver.multi_driver': 'wiimote_driver.params:MULTI_DRIVER_SPECS',
    'triangulation.frame_sync_node': 'triangulation.params:FRAME_SYNC_SPECS',
    'triangulation.triangulation_node': 'triangulation.params:TRIANGULATOR_SPECS',
    'ekf_tracker.ekf_node': 'ekf_tracker.params:EKF_SPECS',
    'camera_scheduler.scheduler_node': 'camera_scheduler.params:SCHEDULER_SPECS',
    'lsvls_bringup.visualization_node': 'lsvls_bringup.node_params:VISUALIZATION_SPECS',
    'lsvls_bringup.recorder_node': 'lsvls_bringup.node_params:RECORDER_SPECS',
    'lsvls_bringup.player_node': 'lsvls_bringup.node_params:PLAYER_SPECS',
}


#: Node name -> (its module, the params files it reads, in order; ``{preset}`` = the EKF
#: preset). The graph, the offline replay and the simulations read the same files.
NODE_PARAMS = {
    'winder_sim': ('winder_controller.winder_sim_node', ('winder_sim.yaml',)),
    'wiimote_driver': ('wiimote_driver.driver_node', ('wiimote_driver.yaml',)),
    'frame_sync': ('triangulation.frame_sync_node', ('frame_sync.yaml',)),
    'triangulator': ('triangulation.triangulation_node', ('triangulator.yaml',)),
    'ekf_tracker': ('ekf_tracker.ekf_node', ('ekf_tracker.yaml', 'ekf_{preset}.yaml')),
    'camera_scheduler': ('camera_scheduler.scheduler_node', ('camera_scheduler.yaml',)),
    'winder_controller': ('winder_controller.controller_node', ('winder_controller.yaml',)),
}


def node_params_files(name: str, ekf_preset: str = 'tuned') -> tuple[str, ...]:
    """The params files (names in params/) node ``name`` of the graph reads, in order."""
    return tuple(f.format(preset=ekf_preset) for f in NODE_PARAMS[name][1])


def node_parameters(name: str, params_dir: Path, *, ekf_preset: str = 'tuned',
                    extra_params_files: tuple[str | Path, ...] = (),
                    overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Every parameter node ``name`` of the graph runs with: its params files in
    ``params_dir``, then ``extra_params_files`` (a user's ``--params-file NODE=FILE``), then
    ``overrides``, checked against its table. The loader of the offline replay and of the
    simulations; the graph's ``NodeSpec.resolve_parameters`` reads the same way.
    """
    files = [params_dir / f for f in node_params_files(name, ekf_preset)]
    files += [Path(p) for p in extra_params_files]
    return load_node_parameters(parameter_table(NODE_PARAMS[name][0]), files, name,
                                overrides=overrides)


def parameter_table(module: str) -> tuple[ParamSpec, ...]:
    """The parameter table of the node in ``module`` (imports no rclpy)."""
    import importlib

    try:
        target = PARAMETER_TABLES[module]
    except KeyError:
        raise KeyError(f'no parameter table for node module {module!r}') from None
    mod, attr = target.split(':')
    return getattr(importlib.import_module(mod), attr)


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph.

    ``params_files`` are file names inside the params directory, applied in
    order (later files override earlier ones), then ``parameters``. The
    section of a file that applies is the one keyed by the node's name, full
    name, ``/**`` or ``/**/<name>``. ``node_class`` is ``module:Class`` for running
    the node inside a container process; ``group`` names the container it runs in;
    ``shared_poll`` marks a node a container polls from one shared timer (the
    simulated drivers, ``own_poll_timer=False``). ``nice`` (0..19) lowers the CPU
    priority of the node's process: the nodes that may fall behind without harm (bag
    recorder, visualisation) yield the CPU to the estimator; a container runs at the
    lowest ``nice`` of its nodes. ``respawn``: the node's process is restarted when it dies
    (``lsvls_bringup.supervisor``; ``respawn=True`` in the launch file); false for the
    simulated winder, which stands for the physical world.
    """

    name: str
    package: str
    executable: str
    module: str
    namespace: str = ''
    params_files: tuple[str, ...] = ()
    parameters: dict[str, Any] = field(default_factory=dict)
    remaps: dict[str, str] = field(default_factory=dict)
    node_class: str = ''
    group: str = 'main'
    shared_poll: bool = False
    nice: int = 0
    respawn: bool = True

    @property
    def fqn(self) -> str:
        """Fully qualified node name, e.g. /camera_03/wiimote_driver."""
        return f'{self.namespace.rstrip("/")}/{self.name}' if self.namespace else f'/{self.name}'

    @property
    def file_stem(self) -> str:
        """A file-name-safe form of the full name, e.g. camera_03_wiimote_driver."""
        return self.fqn.strip('/').replace('/', '_')

    def section_keys(self) -> set[str]:
        """Keys of a ros__parameters file whose section applies to this node."""
        return section_keys(self.name, self.namespace)

    @property
    def specs(self) -> tuple[ParamSpec, ...] | None:
        """The node's parameter table (``PARAMETER_TABLES``; ROS-free); None for a node of
        another project, whose parameters are passed on unchecked.
        """
        return parameter_table(self.module) if self.module in PARAMETER_TABLES else None

    def resolve_parameters(self, params_dir: Path, extra_params_files: tuple[str, ...] = ()
                           ) -> dict[str, Any]:
        """Every parameter of the node, as it will run: the files (in order), then
        ``parameters``, checked against its table, defaults for the rest.

        Raises ConfigError naming the file for unreadable or malformed files and
        ParameterError for unknown names or bad values (a former name warns).
        """
        files = [params_dir / name for name in self.params_files]
        files += [Path(p) for p in extra_params_files]
        if self.specs is None:
            merged = read_sections(files, self.section_keys())
            return {**merged, **self.parameters}
        return load_node_parameters(self.specs, files, self.name, self.namespace,
                                    self.parameters)

    def write_params_file(self, params_dir: Path, out_dir: Path,
                          extra_params_files: tuple[str, ...] = ()) -> Path:
        """Write the merged parameters keyed by the full node name; returns the path."""
        out_dir.mkdir(parents=True, exist_ok=True)
        path = out_dir / f'{self.file_stem}.yaml'
        params = self.resolve_parameters(params_dir, extra_params_files)
        path.write_text(yaml.safe_dump({self.fqn: {'ros__parameters': params}},
                                       sort_keys=False), encoding='utf-8')
        return path

    def ros_arguments(self, params_file: Path | None = None) -> list[str]:
        """``--ros-args``: node name, namespace, the (merged) params file, remaps."""
        args = ['--ros-args', '-r', f'__node:={self.name}']
        if self.namespace:
            args += ['-r', f'__ns:={self.namespace}']
        if params_file is not None:
            args += ['--params-file', str(params_file)]
        for src, dst in self.remaps.items():
            args += ['-r', f'{src}:={dst}']
        return args

    def command(self, python: str, params_file: Path | None = None) -> list[str]:
        """The command line that runs this node alone with the given interpreter."""
        return [python, '-m', self.module, *self.ros_arguments(params_file)]


def format_parameter(value: Any) -> str:
    """A value in the ``-p name:=value`` YAML syntax."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ','.join(format_parameter(v) for v in value) + ']'
    if isinstance(value, str):
        return value if value else "''"
    return repr(value)


#: Ground-truth rate of the simulator in the full graph (the node's default is 200 Hz):
#: every driver consumes it, and 100 Hz halves that load on a 2-core machine.
SIM_RATE_HZ = 100.0

#: CPU priority (``nice``) of the nodes that yield first under load: they run together in
#: the ``background`` container of the groups mode.
BACKGROUND_NICE = 10

#: CPU priority of the ``control`` container (scheduler, controller): when the CPU is
#: short, the estimator (nice 0) comes first, since neither can act on a stale estimate.
#: Measured with the graph on half of one core (``scripts/measure_runs.py --cpu-quota
#: 0.5``): the estimator got 9 % of one core with control at nice 0, 13 % at nice 5.
CONTROL_NICE = 5

#: Topics the main job does not record: derivable from recorded ones, and each recorded
#: message costs the recorder and its publisher CPU (/winder/pose_measured, the pose of
#: the recorded /winder/markers, is then not published at all: nobody reads it; the
#: visualisation reads its inputs only while a viewer subscribes, so recording its
#: outputs would keep it busy; /ir_frames is what frame_sync makes of the recorded blobs,
#: and ``offline BAG --source blobs`` makes it again).
NOT_RECORDED = ('/rosout', '/parameter_events', '/winder/markers_true',
                '/winder/pose_predicted', '/winder/pose_predicted_paper',
                '/winder_sim/applied_cmd', '/winder/pose_measured',
                '/lsvls/visualization', '/winder/path', '/ir_frames')


def build_graph(site: Site, *, rig_file: str = '', ekf_preset: str = 'tuned',
                scheduler_policy: str = 'footprint', paper_ekf: bool = False,
                drivers: bool = True, sim_time: bool = False,
                truth_rig_file: str = '') -> list[NodeSpec]:
    """The simulated system: simulator, 16 drivers, sync, triangulation, EKF(s), scheduler,
    controller.

    ``paper_ekf`` adds a second, live EKF with the paper's noise preset that publishes
    /winder/odom_paper from the same measurements; by default the report instead runs
    the paper preset offline over the recorded /winder/markers (same measurements,
    no CPU taken from the live graph). The controller and scheduler use the
    ``ekf_preset`` filter on /winder/odom.

    ``sim_time``: the simulator publishes /clock, slowed down while a node falls behind
    (``adaptive_time_scale``), and every other node runs on it (``use_sim_time``).
    ``truth_rig_file``: the simulated drivers render the blobs with this rig's cameras (the
    true rig) while every node is given ``rig_file``.
    """
    common = {'rig_file': rig_file} if rig_file else {}
    sim = {'publish_clock': True, 'adaptive_time_scale': True} if sim_time else {}
    nodes = [NodeSpec('winder_sim', 'winder_controller', 'winder_sim',
                      'winder_controller.winder_sim_node',
                      params_files=node_params_files('winder_sim'),
                      parameters={**common, **sim, 'rate_hz': SIM_RATE_HZ},
                      node_class='winder_controller.winder_sim_node:WinderSimNode',
                      group='plant', respawn=False)]
    if drivers:
        for cam in site.cameras:
            nodes.append(NodeSpec(
                'wiimote_driver', 'wiimote_driver', 'wiimote_driver',
                'wiimote_driver.driver_node', namespace=f'/{cam.name}',
                params_files=node_params_files('wiimote_driver'),
                # asleep until the scheduler's first (latched) enable: 16 cameras streaming
                # before the scheduler is up would load the start-up it has to win
                parameters={**common, 'camera_id': cam.camera_id, 'backend': 'sim',
                            'truth_source': 'topic', 'start_enabled': False,
                            **({'truth_rig_file': truth_rig_file} if truth_rig_file else {})},
                node_class='wiimote_driver.driver_node:WiimoteDriverNode', group='cameras',
                shared_poll=True))
    nodes += [
        NodeSpec('frame_sync', 'triangulation', 'frame_sync', 'triangulation.frame_sync_node',
                 params_files=node_params_files('frame_sync'), parameters=dict(common),
                 node_class='triangulation.frame_sync_node:FrameSyncNode', group='estimator'),
        NodeSpec('triangulator', 'triangulation', 'triangulator',
                 'triangulation.triangulation_node',
                 params_files=node_params_files('triangulator'),
                 parameters=dict(common),
                 node_class='triangulation.triangulation_node:TriangulatorNode',
                 group='estimator'),
        NodeSpec('ekf_tracker', 'ekf_tracker', 'ekf_tracker', 'ekf_tracker.ekf_node',
                 params_files=node_params_files('ekf_tracker', ekf_preset),
                 parameters=dict(common), node_class='ekf_tracker.ekf_node:EkfNode',
                 group='estimator'),
    ]
    if paper_ekf:
        nodes.append(NodeSpec('ekf_tracker', 'ekf_tracker', 'ekf_tracker',
                              'ekf_tracker.ekf_node', namespace='/paper_preset',
                              params_files=node_params_files('ekf_tracker', 'paper'),
                              parameters={**common, 'lookahead_s': 0.0},
                              remaps={'/winder/odom': '/winder/odom_paper',
                                      '/winder/pose_predicted': '/winder/pose_predicted_paper'},
                              node_class='ekf_tracker.ekf_node:EkfNode', group='estimator'))
    nodes += [
        NodeSpec('camera_scheduler', 'camera_scheduler', 'camera_scheduler',
                 'camera_scheduler.scheduler_node',
                 params_files=node_params_files('camera_scheduler'),
                 parameters={**common, 'policy': scheduler_policy},
                 node_class='camera_scheduler.scheduler_node:CameraSchedulerNode',
                 group='control', nice=CONTROL_NICE),
        NodeSpec('winder_controller', 'winder_controller', 'winder_controller',
                 'winder_controller.controller_node',
                 params_files=node_params_files('winder_controller'),
                 parameters=dict(common),
                 node_class='winder_controller.controller_node:WinderControllerNode',
                 group='control', nice=CONTROL_NICE),
        NodeSpec('lsvls_visualization', 'lsvls_bringup', 'visualization',
                 'lsvls_bringup.visualization_node', parameters=dict(common),
                 node_class='lsvls_bringup.visualization_node:VisualizationNode',
                 group='background', nice=BACKGROUND_NICE),
    ]
    if sim_time:
        nodes = [spec if spec.name == 'winder_sim' else
                 replace(spec, parameters={**spec.parameters, 'use_sim_time': True})
                 for spec in nodes]
    return nodes


#: File name (in params/) of the Fast DDS XML profile every process of the graph runs with
#: (``FASTRTPS_DEFAULT_PROFILES_FILE``): a short participant lease, so that a killed
#: process leaves the ROS graph within seconds.
FASTDDS_PROFILE = 'fastdds_lease.xml'

#: Delay before launch respawns a dead node, s (the launch file; launch has no back-off).
RESPAWN_DELAY_S = 0.5

LAUNCH_HEADER = '''\
"""ROS 2 launch file for the LSVLS simulated system (full ROS 2 installs).

GENERATED by `python -m lsvls_bringup.graph --emit-launch` from
lsvls_bringup/graph.py -- do not edit; test/lsvls_bringup/test_graph.py checks
that it matches the graph description. Each node gets the sections of its
params files that apply to it (by name, full name, /** or /**/name), merged in
order, exactly as the bring-up program does.

Supervision: every node but the simulated winder (it stands for the physical world) is
respawned when it dies, after respawn_delay s, at most respawn_max_retries times
(launch has no back-off and no window; the main job's supervisor has both). Every
process runs with the Fast DDS profile params/fastdds_lease.xml (a 2.5 s participant
lease), so a killed node leaves the ROS graph within about 2.5 s, not 20 s.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import SetEnvironmentVariable
from launch_ros.actions import Node
import yaml


def _parameters(files, keys):
    params = os.path.join(get_package_share_directory('lsvls_bringup'), 'params')
    merged = {}
    for name in files:
        with open(os.path.join(params, name), encoding='utf-8') as stream:
            for key, section in (yaml.safe_load(stream) or {}).items():
                if key in keys:
                    merged.update(section.get('ros__parameters', {}))
    return merged


def generate_launch_description():
    params = os.path.join(get_package_share_directory('lsvls_bringup'), 'params')
    return LaunchDescription([
        SetEnvironmentVariable('FASTRTPS_DEFAULT_PROFILES_FILE',
                               os.path.join(params, FASTDDS_PROFILE)),
'''


def emit_launch(nodes: list[NodeSpec]) -> str:
    """Source of a launch file equivalent to ``nodes`` (respawn as ``RESPAWN_DELAY_S`` and
    ``RestartPolicy().max_restarts``; the Fast DDS profile ``FASTDDS_PROFILE``).
    """
    from lsvls_bringup.supervisor import RestartPolicy

    retries = RestartPolicy().max_restarts
    out = [LAUNCH_HEADER.replace('os.path.join(params, FASTDDS_PROFILE)',
                                 f'os.path.join(params, {FASTDDS_PROFILE!r})')]
    for spec in nodes:
        respawn = (f'\n             respawn=True, respawn_delay={RESPAWN_DELAY_S!r}, '
                   f'respawn_max_retries={retries},' if spec.respawn else '')
        out.append(f'        Node(package={spec.package!r}, executable={spec.executable!r}, '
                   f'name={spec.name!r}, namespace={spec.namespace!r},\n'
                   f'             parameters=[_parameters({list(spec.params_files)!r}, '
                   f'{sorted(spec.section_keys())!r}),\n'
                   f'                         {spec.parameters!r}],\n'
                   f'             remappings={sorted(spec.remaps.items())!r},{respawn} '
                   + (f"prefix='nice -n {spec.nice}', " if spec.nice else '')
                   + "output='screen'),\n")
    out.append('    ])\n')
    return ''.join(out)


def main(argv: list[str] | None = None) -> int:
    """Print the graph, or emit the launch file."""
    parser = argparse.ArgumentParser(description='The LSVLS node graph.')
    parser.add_argument('--emit-launch', action='store_true',
                        help='print the ROS 2 launch file generated from the graph')
    args = parser.parse_args(argv)
    from lsvls_core.paths import default_rig_file
    from lsvls_core.rig import load_site
    nodes = build_graph(load_site(default_rig_file()))
    if args.emit_launch:
        sys.stdout.write(emit_launch(nodes))
    else:
        for spec in nodes:
            print(f'{spec.fqn:34s} {spec.package}/{spec.executable}  '
                  f'{" ".join(spec.params_files)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
