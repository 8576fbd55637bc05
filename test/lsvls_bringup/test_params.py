"""One source per setting: the parameter tables, the shipped files, the shared loader."""

from __future__ import annotations

from dataclasses import fields
import os
from pathlib import Path
import subprocess
import sys
import warnings

import pytest
import yaml

from lsvls_bringup import core_configs
from lsvls_bringup.graph import (
    build_graph,
    node_parameters,
    NODE_PARAMS,
    parameter_table,
    PARAMETER_TABLES,
)
from lsvls_bringup.params_files import differing, file_names, render
from lsvls_core.params import (
    canonical_names,
    defaults,
    DeprecatedParameterWarning,
    load_node_parameters,
    ParameterError,
    ParamSpec,
    render_yaml,
    resolve,
)
from lsvls_core.paths import params_dir
from triangulation.params import FRAME_SYNC_SPECS, TRIANGULATOR_SPECS
from triangulation.sync import SyncConfig
from triangulation.triangulate import TriangulatorConfig

ROOT = Path(__file__).resolve().parents[2]



# ------------------------------------------------------------------ the shipped files
def test_every_shipped_params_file_is_what_its_table_renders():
    assert differing(params_dir()) == []


def test_a_changed_default_makes_the_check_fail(tmp_path):
    for name in file_names():
        (tmp_path / name).write_text(render(name))
    assert differing(tmp_path) == []
    path = tmp_path / 'frame_sync.yaml'
    path.write_text(path.read_text().replace('slop_s: 0.0075', 'slop_s: 0.008'))
    assert differing(tmp_path) == ['frame_sync.yaml']


@pytest.mark.parametrize('preset', ['tuned', 'paper'])
def test_every_node_of_the_graph_resolves_its_files_against_its_table(site, preset):
    for spec in build_graph(site, ekf_preset=preset, paper_ekf=True, sim_time=True):
        values = spec.resolve_parameters(params_dir())
        assert set(values) >= {s.name for s in spec.specs}, spec.fqn


def test_every_table_renders_a_file_that_reads_back_exactly():
    for module in PARAMETER_TABLES:
        specs = parameter_table(module)
        text = render_yaml('node', '# test', specs)
        read = yaml.safe_load(text)['node']['ros__parameters']
        assert read == defaults(specs), module
        assert all(type(read[s.name]) is type(defaults(specs)[s.name]) for s in specs), module


# ------------------------------------------------------------------ one default
def test_config_dataclass_defaults_are_the_tables():
    for cls, specs in ((SyncConfig, FRAME_SYNC_SPECS), (TriangulatorConfig, TRIANGULATOR_SPECS)):
        table = defaults(specs)
        for f in fields(cls):
            if f.name in table:
                assert getattr(cls(), f.name) == table[f.name], f'{cls.__name__}.{f.name}'


def test_offline_configurations_follow_an_edited_params_file(tmp_path):
    """The offline replay and the simulations read the params files, not code defaults."""
    extra = tmp_path / 'sync.yaml'
    extra.write_text(yaml.safe_dump({'frame_sync': {'ros__parameters': {
        'slop_s': 0.004, 'max_wait': 0.02}}}))
    deprecated = "'max_wait' is deprecated, use 'max_wait_s'"
    with pytest.warns(DeprecatedParameterWarning, match=deprecated):
        cfg = core_configs.sync_config(extra_params_files=(extra,))
    assert (cfg.slop_s, cfg.max_wait_s) == (0.004, 0.02)
    assert core_configs.sync_config() == SyncConfig()
    tri = tmp_path / 'tri.yaml'
    tri.write_text(yaml.safe_dump({'/**': {'ros__parameters': {'epipolar_gate_px': 6}}}))
    assert core_configs.triangulator_config(extra_params_files=(tri,)).epipolar_gate_px == 6.0


def test_the_ekf_configuration_is_the_preset_files(site):
    tuned = core_configs.ekf_config(site, 'tuned')
    paper = core_configs.ekf_config(site, 'paper')
    assert tuned.process_model == 'white_snap' and paper.process_model == 'per_step'
    assert tuned.state_dim == 20 and paper.state_dim == 16   # bias states in tuned only


# ------------------------------------------------------------------ names
SPECS = (ParamSpec('rate_hz', 100.0, 'rate', 'Hz', 1.0, 1000.0, aliases=('rate',)),
         ParamSpec('name', 'a', 'a name'), ParamSpec('sizes', [1.0, 2.0], 'sizes', 'm'))


def test_a_former_name_works_with_a_deprecation_warning_naming_the_new_one():
    with pytest.warns(DeprecatedParameterWarning, match="'rate' is deprecated, use 'rate_hz'"):
        values = resolve(SPECS, {'rate': 50}, 'node x')
    assert values['rate_hz'] == 50.0 and isinstance(values['rate_hz'], float)


@pytest.mark.parametrize('given, needle', [
    ({'rte_hz': 1.0}, "unknown parameter 'rte_hz'"),
    ({'rate': 1.0, 'rate_hz': 2.0}, "give only 'rate_hz'"),
    ({'rate_hz': 0.5}, 'below the minimum'),
    ({'rate_hz': float('nan')}, 'must be finite'),
    ({'rate_hz': 'fast'}, 'must be a float'),
    ({'name': 3}, 'must be a str'),
    ({'sizes': [1.0, 'x']}, 'every item must be a float'),
    ({'sizes': 2.0}, 'must be a list'),
])
def test_unknown_names_and_bad_values_are_clear_errors(given, needle):
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', DeprecatedParameterWarning)
        with pytest.raises(ParameterError, match=needle):
            resolve(SPECS, given, 'node x')


def test_rclpy_builtin_parameters_pass_through():
    values = resolve(SPECS, {'use_sim_time': True}, 'node x')
    assert values['use_sim_time'] is True
    assert 'use_sim_time' not in canonical_names({'use_sim_time': True}, SPECS, 'node x')


def test_a_params_file_with_an_unknown_name_is_refused(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump({'frame_sync': {'ros__parameters': {'slop_ms': 4.0}}}))
    with pytest.raises(ParameterError, match="node 'frame_sync': unknown parameter 'slop_ms'"):
        load_node_parameters(FRAME_SYNC_SPECS, [path], 'frame_sync')
    with pytest.raises(ParameterError, match='slop_ms'):
        node_parameters('frame_sync', params_dir(), extra_params_files=(path,))


def test_the_main_job_refuses_an_unknown_parameter_before_starting(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump({'triangulator': {'ros__parameters': {'gate': 1.0}}}))
    proc = subprocess.run(
        [sys.executable, '-m', 'lsvls_bringup.main', '--laps', '0.1', '--quiet', '--out',
         str(tmp_path / 'out'), '--params-file', f'triangulator={path}'],
        capture_output=True, text=True, timeout=120, env=os.environ.copy())
    assert proc.returncode == 2, proc.stderr
    assert "unknown parameter 'gate'" in proc.stderr


def test_every_node_in_the_graph_has_a_table():
    for name, (module, _) in NODE_PARAMS.items():
        assert module in PARAMETER_TABLES, name


def test_a_node_takes_a_former_name_and_refuses_an_unknown_one():
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from triangulation.frame_sync_node import FrameSyncNode

    context = Context()
    rclpy.init(context=context)
    try:
        node = FrameSyncNode(context=context,
                             parameter_overrides=[Parameter('slop', value=0.004),
                                                  Parameter('max_wait_s', value=0.02)])
        try:
            assert node.sync.config.slop_s == 0.004 and node.sync.config.max_wait_s == 0.02
            assert node.get_parameter('slop_s').value == 0.004
        finally:
            node.destroy_node()
        with pytest.raises(ParameterError, match="unknown parameter 'slopp_s'"):
            FrameSyncNode(context=context, parameter_overrides=[Parameter('slopp_s', value=1.0)])
        with pytest.raises(ParameterError, match="'max_wait_s'.*must be a float"):
            FrameSyncNode(context=context,
                          parameter_overrides=[Parameter('max_wait_s', value='soon')])
    finally:
        rclpy.shutdown(context=context)
