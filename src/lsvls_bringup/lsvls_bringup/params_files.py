"""The shipped params/*.yaml, rendered from the nodes' parameter tables.

Each node's file lists every parameter of its table (``lsvls_core.params``) with its
description, unit and range as a comment and its default as the value, so a setting's
default is written once, in its package's ``params`` module. The EKF's three files hold
the ``tuned`` and ``paper`` presets (``ekf_tracker.params.render``).

``python -m lsvls_bringup.params_files --check`` exits 1 naming each file that differs
from its table (a test runs it); ``--write`` rewrites them; ``--rig FILE`` takes the EKF's
tuned snap densities from that rig's route.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

from lsvls_bringup.graph import NODE_PARAMS, parameter_table
from lsvls_core.params import render_yaml
from lsvls_core.route import CircularRoute

#: File -> (section key, header, parameters left out of the file).
NODE_FILES = {
    'winder_sim.yaml': ('winder_sim', """\
# winder_sim: the simulated filament winder (winder_controller/winder_sim_node.py).
# Units in brackets; docs/winder_controller.md explains the model.""", ()),
    'wiimote_driver.yaml': ('/**/wiimote_driver', """\
# wiimote_driver: one Nintendo Wiimote IR camera (see docs/wiimote_driver.md).
# Run one node per camera in namespace camera_NN with -p camera_id:=NN;
# camera_id is deliberately not set here. Defaults of the sim model: paper
# (100 Hz, 1024x768, 4 blobs) or stated assumptions (docs/wiimote_driver.md).
# The realism sources shipped off (0) name their realistic value
# (wiimote_driver.sim_backend.REALISTIC) in their comment.""", ('camera_id',)),
    'frame_sync.yaml': ('frame_sync', """\
# frame_sync (triangulation.frame_sync_node): groups the blobs of all rig cameras into
# synchronised frame sets on /ir_frames. Times in seconds of the host (or /clock) time.""",
                        ()),
    'triangulator.yaml': ('triangulator', """\
# triangulator (triangulation.triangulation_node): markers p1, p2, p3 and the winder pose
# from /ir_frames; publishes /winder/pose_measured and /winder/markers.""", ()),
    'camera_scheduler.yaml': ('camera_scheduler', """\
# camera_scheduler: sleep/wake of the IR cameras from the EKF prediction.
# Node camera_scheduler (python -m camera_scheduler.scheduler_node --ros-args
#   --params-file params/camera_scheduler.yaml). docs/camera_scheduler.md explains every
# rule; the comment above each key gives its unit, range and meaning.""", ()),
    'winder_controller.yaml': ('winder_controller', """\
# winder_controller: route following from /winder/odom (winder_controller/controller_node.py).
# Units in brackets; docs/winder_controller.md gives the law and its equations.""", ()),
}

#: The EKF preset files (``ekf_tracker.params.render``).
EKF_FILES = ('ekf_tracker.yaml', 'ekf_tuned.yaml', 'ekf_paper.yaml')

HEADER_NOTE = ('# Rendered from the parameter table by '
               '`python -m lsvls_bringup.params_files --write`.')


def _node_of(section: str) -> str:
    return section.rsplit('/', 1)[-1]


def render(file_name: str, route: CircularRoute | None = None) -> str:
    """The text params/``file_name`` should hold."""
    if file_name in EKF_FILES:
        from ekf_tracker.params import render as render_ekf

        return render_ekf(file_name[:-len('.yaml')], route)
    section, header, left_out = NODE_FILES[file_name]
    specs = parameter_table(NODE_PARAMS[_node_of(section)][0])
    specs = tuple(s for s in specs if s.name not in left_out)
    return render_yaml(section, header + '\n' + HEADER_NOTE, specs)


def file_names() -> tuple[str, ...]:
    """Every params file rendered from a table."""
    return (*NODE_FILES, *EKF_FILES)


def differing(params_dir: Path, route: CircularRoute | None = None) -> list[str]:
    """The files in ``params_dir`` that differ from their table (or are missing)."""
    out = []
    for name in file_names():
        path = params_dir / name
        if not path.is_file() or path.read_text(encoding='utf-8') != render(name, route):
            out.append(name)
    return out


def main(argv: list[str] | None = None) -> int:
    """Command line: --check (default) or --write."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--write', action='store_true', help='rewrite the files')
    parser.add_argument('--check', action='store_true', help='exit 1 if a file differs')
    parser.add_argument('--dir', type=Path, default=None, help='params directory')
    parser.add_argument('--rig', default='', help="rig file for the EKF's route ('' = default)")
    args = parser.parse_args(argv)
    from lsvls_core.paths import params_dir

    directory = args.dir or params_dir()
    route = None
    if args.rig:
        from lsvls_core.rig import load_site
        route = load_site(args.rig).route
    if args.write:
        for name in file_names():
            (directory / name).write_text(render(name, route), encoding='utf-8')
            print(f'wrote {directory / name}')
        return 0
    bad = differing(directory, route)
    for name in bad:
        print(f'{directory / name}: differs from its parameter table (run python -m '
              f'lsvls_bringup.params_files --write)', file=sys.stderr)
    return 1 if bad else 0


if __name__ == '__main__':
    sys.exit(main())
