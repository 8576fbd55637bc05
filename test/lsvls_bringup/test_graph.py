import ast
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

from lsvls_bringup.bringup import parse_params_overrides, ProcessGraph
from lsvls_bringup.graph import build_graph, emit_launch, FASTDDS_PROFILE, RESPAWN_DELAY_S
from lsvls_bringup.supervisor import RestartPolicy
from lsvls_core.paths import params_dir

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope='module')
def nodes(site):
    return build_graph(site)


def test_graph_has_every_node(nodes):
    names = [n.fqn for n in nodes]
    assert len([n for n in names if n.endswith('/wiimote_driver')]) == 16
    for fqn in ('/winder_sim', '/frame_sync', '/triangulator', '/ekf_tracker',
                '/camera_scheduler', '/winder_controller'):
        assert fqn in names
    assert len(set(names)) == len(names)


def test_every_params_file_exists(nodes):
    for spec in nodes:
        for name in spec.params_files:
            assert (params_dir() / name).is_file(), f'{spec.fqn}: params/{name} missing'


def test_launch_file_matches_graph(nodes):
    launch = ROOT / 'src/lsvls_bringup/launch/lsvls.launch.py'
    assert launch.read_text() == emit_launch(nodes), (
        'regenerate with: python -m lsvls_bringup.graph --emit-launch > ' + str(launch))


def test_launch_file_respawns_every_node_but_the_plant(nodes):
    tree = ast.parse((ROOT / 'src/lsvls_bringup/launch/lsvls.launch.py').read_text())
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
             and getattr(n.func, 'id', '') in ('Node', 'SetEnvironmentVariable')]
    env = [c for c in calls if c.func.id == 'SetEnvironmentVariable']
    assert len(env) == 1 and env[0].args[0].value == 'FASTRTPS_DEFAULT_PROFILES_FILE'
    assert FASTDDS_PROFILE in ast.unparse(env[0].args[1])
    assert (params_dir() / FASTDDS_PROFILE).is_file()
    launched = [c for c in calls if c.func.id == 'Node']
    assert len(launched) == len(nodes)
    for call, spec in zip(launched, nodes):
        kw = {k.arg: ast.literal_eval(k.value) for k in call.keywords
              if k.arg in ('name', 'namespace', 'respawn', 'respawn_delay',
                           'respawn_max_retries')}
        assert (kw['name'], kw['namespace']) == (spec.name, spec.namespace)
        if spec.respawn:
            assert kw['respawn'] is True and kw['respawn_delay'] == RESPAWN_DELAY_S
            assert kw['respawn_max_retries'] == RestartPolicy().max_restarts
        else:
            assert 'respawn' not in kw
    assert [s.fqn for s in nodes if not s.respawn] == ['/winder_sim']


def test_params_override_parsing(tmp_path):
    f = tmp_path / 'x.yaml'
    f.write_text('ekf_tracker:\n  ros__parameters: {}\n')
    assert parse_params_overrides([f'ekf_tracker={f}']) == {'ekf_tracker': (str(f),)}
    with pytest.raises(ValueError, match='NODE=FILE'):
        parse_params_overrides(['nonsense'])
    with pytest.raises(ValueError, match='no such file'):
        parse_params_overrides(['ekf_tracker=/nonexistent.yaml'])


def test_unknown_override_node(nodes, tmp_path):
    with pytest.raises(ValueError, match='unknown node'):
        ProcessGraph(nodes, params_dir=params_dir(), log_dir=tmp_path,
                     overrides={'no_such_node': ('x',)})


@pytest.mark.slow
def test_colcon_build_installs_executables(tmp_path):
    colcon = shutil.which('colcon') or str(Path(sys.executable).parent / 'colcon')
    result = subprocess.run(
        [colcon, '--log-base', str(tmp_path / 'log'), 'build', '--base-paths', str(ROOT / 'src'),
         '--build-base', str(tmp_path / 'build'), '--install-base', str(tmp_path / 'install')],
        cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    install = tmp_path / 'install'
    expected = {
        'wiimote_driver': ['wiimote_driver'],
        'triangulation': ['frame_sync', 'triangulator'],
        'ekf_tracker': ['ekf_tracker'],
        'camera_scheduler': ['camera_scheduler'],
        'winder_controller': ['winder_controller', 'winder_sim'],
        'lsvls_bringup': ['lsvls', 'recorder', 'player', 'report', 'offline', 'visualization',
                          'container'],
    }
    for package, executables in expected.items():
        for exe in executables:
            assert (install / package / 'lib' / package / exe).is_file(), f'{package}/{exe}'
    share = install / 'lsvls_bringup' / 'share' / 'lsvls_bringup'
    assert (share / 'params' / 'rig.yaml').is_file()
    assert (share / 'launch' / 'lsvls.launch.py').is_file()
    # `ros2 run wiimote_driver wiimote_driver --help` equivalent, from the install tree only.
    env_cmd = (f'. {install}/setup.bash && '
               f'{sys.executable} {install}/wiimote_driver/lib/wiimote_driver/wiimote_driver '
               f'--help')
    run = subprocess.run(['bash', '-c', env_cmd], capture_output=True, text=True, timeout=120,
                         env={'PATH': '/usr/bin:/bin', 'HOME': str(tmp_path)})
    assert run.returncode == 0, run.stdout + run.stderr
    assert 'camera_id' in run.stdout
