"""The LSVLS node graph, described once.

``build_graph`` lists every node of the simulated system with its package,
executable, module, namespace, parameter files and remappings. The bring-up
program (``lsvls_bringup.bringup``) starts it; the ROS 2 launch file
``launch/lsvls.launch.py`` is generated from it (``python -m lsvls_bringup.graph
--emit-launch``) and a test checks the two cannot drift.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path
import sys
from typing import Any

from lsvls_core.rig import Site


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph.

    ``params_files`` are file names inside the params directory, applied in
    order (later files override earlier ones), then ``parameters``.
    """

    name: str
    package: str
    executable: str
    module: str
    namespace: str = ''
    params_files: tuple[str, ...] = ()
    parameters: dict[str, Any] = field(default_factory=dict)
    remaps: dict[str, str] = field(default_factory=dict)

    @property
    def fqn(self) -> str:
        """Fully qualified node name, e.g. /camera_03/wiimote_driver."""
        return f'{self.namespace.rstrip("/")}/{self.name}' if self.namespace else f'/{self.name}'

    def ros_arguments(self, params_dir: Path, extra_params_files: tuple[str, ...] = ()
                      ) -> list[str]:
        """``--ros-args`` list: node name, namespace, params files, parameters, remaps."""
        args = ['--ros-args', '-r', f'__node:={self.name}']
        if self.namespace:
            args += ['-r', f'__ns:={self.namespace}']
        for name in self.params_files:
            args += ['--params-file', str(params_dir / name)]
        for path in extra_params_files:
            args += ['--params-file', str(path)]
        for key, value in self.parameters.items():
            args += ['-p', f'{key}:={format_parameter(value)}']
        for src, dst in self.remaps.items():
            args += ['-r', f'{src}:={dst}']
        return args

    def command(self, python: str, params_dir: Path,
                extra_params_files: tuple[str, ...] = ()) -> list[str]:
        """The command line that runs this node with the given interpreter."""
        return [python, '-m', self.module, *self.ros_arguments(params_dir, extra_params_files)]


def format_parameter(value: Any) -> str:
    """A value in the ``-p name:=value`` YAML syntax."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ','.join(format_parameter(v) for v in value) + ']'
    if isinstance(value, str):
        return value if value else "''"
    return repr(value)


def build_graph(site: Site, *, rig_file: str = '', ekf_preset: str = 'tuned',
                scheduler_policy: str = 'footprint', paper_ekf: bool = True,
                drivers: bool = True) -> list[NodeSpec]:
    """The simulated system: simulator, 16 drivers, sync, triangulation, EKF(s), scheduler,
    controller.

    ``paper_ekf`` adds a second EKF with the paper's noise preset that publishes
    /winder/odom_paper from the same measurements (for the side-by-side report);
    the controller and scheduler use the ``ekf_preset`` filter on /winder/odom.
    """
    common = {'rig_file': rig_file} if rig_file else {}
    nodes = [NodeSpec('winder_sim', 'winder_controller', 'winder_sim',
                      'winder_controller.winder_sim_node', params_files=('winder_sim.yaml',),
                      parameters=dict(common))]
    if drivers:
        for cam in site.cameras:
            nodes.append(NodeSpec(
                'wiimote_driver', 'wiimote_driver', 'wiimote_driver',
                'wiimote_driver.driver_node', namespace=f'/{cam.name}',
                params_files=('wiimote_driver.yaml',),
                parameters={**common, 'camera_id': cam.camera_id, 'backend': 'sim',
                            'truth_source': 'topic'}))
    nodes += [
        NodeSpec('frame_sync', 'triangulation', 'frame_sync', 'triangulation.frame_sync_node',
                 params_files=('frame_sync.yaml',), parameters=dict(common)),
        NodeSpec('triangulator', 'triangulation', 'triangulator',
                 'triangulation.triangulation_node', params_files=('triangulator.yaml',),
                 parameters=dict(common)),
        NodeSpec('ekf_tracker', 'ekf_tracker', 'ekf_tracker', 'ekf_tracker.ekf_node',
                 params_files=('ekf_tracker.yaml', f'ekf_{ekf_preset}.yaml'),
                 parameters=dict(common)),
    ]
    if paper_ekf:
        nodes.append(NodeSpec('ekf_tracker_paper', 'ekf_tracker', 'ekf_tracker',
                              'ekf_tracker.ekf_node',
                              params_files=('ekf_tracker.yaml', 'ekf_paper.yaml'),
                              parameters=dict(common),
                              remaps={'/winder/odom': '/winder/odom_paper'}))
    nodes += [
        NodeSpec('camera_scheduler', 'camera_scheduler', 'camera_scheduler',
                 'camera_scheduler.scheduler_node', params_files=('camera_scheduler.yaml',),
                 parameters={**common, 'policy': scheduler_policy}),
        NodeSpec('winder_controller', 'winder_controller', 'winder_controller',
                 'winder_controller.controller_node', params_files=('winder_controller.yaml',),
                 parameters=dict(common)),
    ]
    return nodes


LAUNCH_HEADER = '''\
"""ROS 2 launch file for the LSVLS simulated system (full ROS 2 installs).

GENERATED by `python -m lsvls_bringup.graph --emit-launch` from
lsvls_bringup/graph.py -- do not edit; test/lsvls_bringup/test_graph.py checks
that it matches the graph description.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch_ros.actions import Node


def generate_launch_description():
    params = os.path.join(get_package_share_directory('lsvls_bringup'), 'params')
    return LaunchDescription([
'''


def emit_launch(nodes: list[NodeSpec]) -> str:
    """Source of a launch file equivalent to ``nodes``."""
    out = [LAUNCH_HEADER]
    for spec in nodes:
        files = ', '.join(f"os.path.join(params, '{f}')" for f in spec.params_files)
        params = repr(spec.parameters) if spec.parameters else ''
        param_list = ', '.join(p for p in (files, params) if p)
        out.append(f'        Node(package={spec.package!r}, executable={spec.executable!r}, '
                   f'name={spec.name!r}, namespace={spec.namespace!r},\n'
                   f'             parameters=[{param_list}],\n'
                   f'             remappings={sorted(spec.remaps.items())!r}, '
                   f"output='screen'),\n")
    out.append('    ])\n')
    return ''.join(out)


def main(argv: list[str] | None = None) -> int:
    """Print the graph, or emit the launch file."""
    parser = argparse.ArgumentParser(description='The LSVLS node graph.')
    parser.add_argument('--emit-launch', action='store_true',
                        help='print the ROS 2 launch file generated from the graph')
    args = parser.parse_args(argv)
    from lsvls_core.rig import load_site
    from lsvls_ros.site import default_rig_file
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
