"""The cores, the offline replay, the simulations and the report run without rclpy."""

from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[2]

#: The modules that are ROS nodes or ROS glue; every other module must import and run with
#: rclpy unimportable. (A new module is checked unless it is added here.)
ROS_MODULES = {
    'camera_scheduler.scheduler_node', 'ekf_tracker.ekf_node', 'lsvls_bringup.container',
    'lsvls_bringup.player_node', 'lsvls_bringup.recorder_node',
    'lsvls_bringup.visualization_node', 'lsvls_ros.diagnostics', 'lsvls_ros.params',
    'lsvls_ros.polled', 'lsvls_ros.qos', 'lsvls_ros.runner', 'triangulation.frame_sync_node',
    'triangulation.triangulation_node', 'wiimote_driver.driver_node',
    'wiimote_driver.multi_driver', 'winder_controller.controller_node',
    'winder_controller.winder_sim_node',
}

BLOCK = """
import sys
class _NoRclpy:
    def find_spec(self, name, path=None, target=None):
        if name == 'rclpy' or name.startswith('rclpy.'):
            raise ImportError('rclpy is blocked in this test')
        return None
sys.meta_path.insert(0, _NoRclpy())
"""


def project_modules() -> list[str]:
    """Every module of the project's packages (src/<pkg>/<pkg>/*.py)."""
    out = []
    for pkg in sorted((ROOT / 'src').iterdir()):
        if not (pkg / 'package.xml').exists():
            continue
        for path in sorted((pkg / pkg.name).glob('*.py')):
            out.append(pkg.name if path.stem == '__init__' else f'{pkg.name}.{path.stem}')
    return out


def run_blocked(code: str, timeout_s: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-c', BLOCK + code], capture_output=True, text=True,
                          timeout=timeout_s, env=os.environ.copy(), cwd=ROOT)


def test_every_module_but_the_nodes_imports_without_rclpy():
    modules = [m for m in project_modules() if m not in ROS_MODULES]
    code = ('import importlib, traceback\nbad = []\n'
            f'for name in {modules!r}:\n'
            '    try:\n        importlib.import_module(name)\n'
            '    except ImportError as exc:\n        bad.append(f"{name}: {exc}")\n'
            'print("\\n".join(bad))\nsys.exit(1 if bad else 0)\n')
    proc = run_blocked(code)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'rclpy' not in run_blocked('import rclpy').stdout  # the block itself works
    assert run_blocked('import rclpy').returncode != 0


def test_the_simulated_pipeline_and_the_closed_loop_run_without_rclpy():
    code = """
from lsvls_bringup import core_configs
from lsvls_bringup.closed_loop import node_rates, run_closed_loop
from lsvls_bringup.simulated_pipeline import run_simulated_pipeline
from lsvls_core.paths import default_rig_file
from lsvls_core.rig import load_site
site = load_site(default_rig_file())
run = run_simulated_pipeline(site, core_configs.ekf_config(site, mode='markers'),
                             duration_s=3.0, seed=1, burn_in_s=1.0)
assert run.state.shape[0] > 100, run.state.shape
loop = run_closed_loop(site, core_configs.ekf_config(site, mode='markers'),
                       core_configs.scheduler_config(), core_configs.sim_params(site),
                       duration_s=3.0, seed=1, rates=node_rates())
assert loop.t.size > 100, loop.t.size
assert 'rclpy' not in sys.modules
print('ok', run.state.shape[0], loop.t.size)
"""
    proc = run_blocked(code)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.startswith('ok')
