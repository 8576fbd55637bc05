"""The main job end to end: 1.5 laps of the whole graph, the report's goals, the bag, replay.

The graph runs on the simulator's clock (``--sim-time``), which slows down while a node falls
behind, so the goals are checked the same way on a fast and on a slow machine; the real-time
default of ``make run`` is measured in docs/results.md.
"""

import json
import os
from pathlib import Path
import shutil
import subprocess
import sys

from mcap.reader import make_reader
import pytest
from rosbags.rosbag2 import Reader

from lsvls_bringup.bag import open_bag
from lsvls_bringup.replay import compare_odometry, replay
from lsvls_bringup.run_evaluation import evaluate, GOAL_POSITION_RMSE_M, GOAL_RELATIVE_ERROR_PCT
from lsvls_core.paths import default_rig_file
from lsvls_core.rig import load_site

pytestmark = [pytest.mark.slow, pytest.mark.ros]


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp('e2e')
    result = subprocess.run(
        [sys.executable, '-m', 'lsvls_bringup.main', '--laps', '1.5', '--out', str(out),
         '--quiet', '--sim-time'], capture_output=True, text=True, timeout=900, env=os.environ)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    bag = next(out.glob('bag_*'))
    return out, bag, result.stdout


def test_report_is_complete_and_states_every_goal(run):
    out, _, stdout = run
    assert 'lsvls: report' in stdout
    md = (out / 'report' / 'report.md').read_text()
    for fig in ('fig6b_camera_schedule.png', 'fig7_truth_vs_estimate.png',
                'fig8_relative_errors.png', 'top_view.png'):
        assert (out / 'report' / fig).stat().st_size > 10_000
        assert fig in md
    report = json.loads((out / 'report' / 'report.json').read_text())
    assert set(report['metrics']) == set(GOAL_RELATIVE_ERROR_PCT)
    for name in GOAL_RELATIVE_ERROR_PCT:
        assert f'mean relative error {name} <' in md
        assert report['metrics'][name]['anova_f_critical'] > 6.0
    assert "## The paper's and the tuned EKF presets on the same measurements" in md
    assert report['samples'] > 1000
    assert report['coverage_fraction'] > 0.8
    assert 1.5 <= report['mean_awake'] <= 6.0
    assert report['position_rmse_m'] < 0.1
    assert 0.0 < report['latency_ms']['capture_to_odom_mean'] < 1000.0
    assert 'Latency capture to odom mean' in md


def test_live_run_meets_the_accuracy_goals(run):
    # the issue's goals on the live closed loop (docs/results.md, "Accuracy of the default
    # run and per component")
    out, _, _ = run
    report = json.loads((out / 'report' / 'report.json').read_text())
    missed = [f"{name}: {m['amplitude_relative_pct']:.3g} %"
              for name, m in report['metrics'].items()
              if not m['amplitude_relative_pct'] < GOAL_RELATIVE_ERROR_PCT[name]]
    missed += [f"ANOVA {name}: F {m['anova_f']:.3g}" for name, m in report['metrics'].items()
               if not m['anova_passes']]
    assert not missed, missed
    assert report['position_rmse_m'] <= GOAL_POSITION_RMSE_M


def test_filter_meets_the_goals_on_the_recorded_measurements(run):
    from lsvls_bringup.offline import run_ekf_on_markers
    from lsvls_bringup.run_evaluation import evaluate_series
    from lsvls_core.paths import params_dir
    _, bag, _ = run
    contents = open_bag(bag)
    site = load_site(default_rig_file())
    result = run_ekf_on_markers(contents, site, 'tuned', params_dir())
    report, *_ = evaluate_series(contents, site, result.estimate, result.covariances)
    for name in ('x', 'y', 'theta'):
        assert report.metrics[name].amplitude_relative_pct < GOAL_RELATIVE_ERROR_PCT[name]
        assert report.metrics[name].anova_passes
    assert report.position_rmse_m <= GOAL_POSITION_RMSE_M


def test_bag_reads_with_rosbags_and_mcap(run):
    _, bag, _ = run
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        total = reader.message_count
    assert counts['/winder/odom'] > 1000 and counts['/winder/ground_truth'] > 1000
    assert any(t.endswith('/blobs') for t in counts)
    with open(next(bag.glob('*.mcap')), 'rb') as f:
        assert sum(1 for _ in make_reader(f).iter_messages()) == total


def test_replay_reproduces_the_odometry(run, tmp_path):
    _, bag, _ = run
    new_bag, code = replay(bag, tmp_path)
    assert code == 0
    cmp = compare_odometry(open_bag(bag), open_bag(new_bag))
    assert cmp.samples > 1000
    assert cmp.position_median_m < 0.002


def test_truncated_bag_is_reported_and_still_evaluates(run, tmp_path):
    _, bag, _ = run
    cut = tmp_path / 'cut'
    shutil.copytree(bag, cut)
    (cut / 'metadata.yaml').unlink()
    mcap = next(cut.glob('*.mcap'))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: int(len(data) * 0.7)])
    contents = open_bag(cut)
    assert contents.truncated and 'metadata.yaml missing' in contents.problem
    report, *_ = evaluate(contents, load_site(default_rig_file()))
    assert report.truncated and report.samples > 500
    from lsvls_bringup.report import main as report_main
    assert report_main([str(cut), '--out', str(tmp_path / 'report')]) == 0
    assert 'Truncated bag' in (tmp_path / 'report' / 'report.md').read_text()


def test_main_job_help_and_bad_arguments(tmp_path):
    assert subprocess.run([sys.executable, '-m', 'lsvls_bringup.main', '--help'],
                          capture_output=True).returncode == 0
    bad = subprocess.run([sys.executable, '-m', 'lsvls_bringup.main', '--laps', 'nan'],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and 'laps' in bad.stderr
    missing = subprocess.run([sys.executable, '-m', 'lsvls_bringup.main', '--params-file',
                              'ekf_tracker=/nonexistent.yaml', '--out', str(tmp_path)],
                             capture_output=True, text=True)
    assert missing.returncode == 2 and 'no such file' in missing.stderr
    bad_rig = Path(tmp_path) / 'rig.yaml'
    bad_rig.write_text('lsvls_rig: {cameras: [{id: 1, fx: -1}]}\n')
    rig = subprocess.run([sys.executable, '-m', 'lsvls_bringup.main', '--rig', str(bad_rig),
                          '--out', str(tmp_path)], capture_output=True, text=True)
    assert rig.returncode == 2 and str(bad_rig) in rig.stderr
    # a true rig whose cameras are not the rig file's
    from dataclasses import replace

    from rig_calibration.rig_io import write_rig

    site = load_site(default_rig_file())
    other = write_rig(replace(site, cameras=site.cameras[:2]), tmp_path / 'two.yaml')
    truth = subprocess.run([sys.executable, '-m', 'lsvls_bringup.main', '--truth-rig',
                            str(other), '--out', str(tmp_path)], capture_output=True, text=True)
    assert truth.returncode == 2 and 'camera ids' in truth.stderr
