"""The report on degenerate bags (issue #18): it never crashes and says what it could not compute.

Synthetic bags are built in memory (``BagContents`` of CDR messages from the rosbags
typestore) or written with ``BagWriter``; no ROS context, no DDS.
"""

import json
import math
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from lsvls_bringup.bag import BagContents, BagMessage, BagWriter, TYPESTORE
from lsvls_bringup.report import write_report
from lsvls_bringup.report_markdown import offline_presets_section
from lsvls_bringup.run_data import ACTIVE, GROUND_TRUTH, MARKERS_HIDDEN, ODOM
from lsvls_bringup.run_evaluation import evaluate
from lsvls_core.paths import params_dir

T = TYPESTORE.types
ODOM_TYPE = 'nav_msgs/msg/Odometry'
ACTIVE_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'
BLOBS_TYPE = 'geometry_msgs/msg/PolygonStamped'
ALL_FIGURES = {'fig7_truth_vs_estimate.png', 'fig8_relative_errors.png',
               'fig6b_camera_schedule.png', 'top_view.png'}


def _header(t: float):
    ns = int(round(t * 1e9))
    return T['std_msgs/msg/Header'](
        stamp=T['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9),
        frame_id='map')


def odom_cdr(t, x, y, yaw, vx_world, vy_world, w, var=1e-6) -> bytes:
    """nav_msgs/Odometry with a world-frame velocity (stored in the body frame)."""
    c, s = math.cos(yaw), math.sin(yaw)
    cov = np.zeros(36)
    cov[[0, 7, 35]] = var
    pose = T['geometry_msgs/msg/Pose'](
        position=T['geometry_msgs/msg/Point'](x=x, y=y, z=0.3),
        orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=math.sin(yaw / 2),
                                                      w=math.cos(yaw / 2)))
    twist = T['geometry_msgs/msg/Twist'](
        linear=T['geometry_msgs/msg/Vector3'](x=c * vx_world + s * vy_world,
                                              y=-s * vx_world + c * vy_world, z=0.0),
        angular=T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=w))
    msg = T[ODOM_TYPE](
        header=_header(t), child_frame_id='base_link',
        pose=T['geometry_msgs/msg/PoseWithCovariance'](pose=pose, covariance=cov),
        twist=T['geometry_msgs/msg/TwistWithCovariance'](twist=twist, covariance=np.zeros(36)))
    return TYPESTORE.serialize_cdr(msg, ODOM_TYPE)


def active_cdr(t, awake, states=None) -> bytes:
    kv = T['diagnostic_msgs/msg/KeyValue']
    values = [kv(key='awake', value=','.join(str(c) for c in awake))]
    values += [kv(key=f'camera_{cid:02d}', value=st) for cid, st in (states or {}).items()]
    status = T['diagnostic_msgs/msg/DiagnosticStatus'](
        level=0, name='camera_scheduler', message='test', hardware_id='camera_scheduler',
        values=values)
    return TYPESTORE.serialize_cdr(T[ACTIVE_TYPE](header=_header(t), status=[status]),
                                   ACTIVE_TYPE)


def blobs_cdr(t) -> bytes:
    polygon = T['geometry_msgs/msg/Polygon'](points=[T['geometry_msgs/msg/Point32'](
        x=500.0, y=400.0, z=1.0)])
    return TYPESTORE.serialize_cdr(T[BLOBS_TYPE](header=_header(t), polygon=polygon),
                                   BLOBS_TYPE)


def circle(t, radius=2.0, period=17.94):
    w = 2 * math.pi / period
    phi = w * t
    return (radius * math.cos(phi), radius * math.sin(phi), phi + math.pi / 2,
            -radius * w * math.sin(phi), radius * w * math.cos(phi), w)


def at_rest(t):
    return 2.0, 0.0, math.pi / 2, 0.0, 0.0, 0.0


def times(span, rate):
    return span[0] + np.arange(round((span[1] - span[0]) * rate)) / rate


def make_messages(*, truth=circle, truth_span=(0.0, 12.0), odom_span=(-0.5, 12.0), rate=50.0,
                  noise=2e-4, nan_every=0, schedule=True, blobs=(1, 2, 3, 4), failed=None,
                  odom_hole=None, hidden=None):
    """Messages of a synthetic run: truth and odometry at ``rate`` Hz (t = 1000 s + ...).

    The odometry is stamped 5 ms after its grid time, so that the evaluation window (6 s
    after the truth's start) never begins exactly on a sample.
    """
    rng = np.random.default_rng(7)
    base = 1000.0
    msgs = []
    if truth is not None:
        for t in times(truth_span, rate):
            msgs.append(BagMessage(GROUND_TRUTH, ODOM_TYPE, int((base + t) * 1e9),
                                   odom_cdr(base + t, *truth(t))))
    if odom_span is not None:
        for i, t in enumerate(times(odom_span, rate) + 0.005):
            if odom_hole and odom_hole[0] < t < odom_hole[1]:
                continue
            x, y, yaw, vx, vy, w = truth(t) if truth is not None else circle(t)
            e = rng.normal(0.0, noise, 6)
            values = [x + e[0], y + e[1], yaw + e[2], vx + e[3], vy + e[4], w + e[5]]
            if nan_every and i % nan_every == 0:
                values[0] = values[4] = math.nan
            msgs.append(BagMessage(ODOM, ODOM_TYPE, int((base + t + 0.02) * 1e9),
                                   odom_cdr(base + t, *values)))
    if hidden:     # (from, to) s: the simulator's markers blackout
        bool_type = 'std_msgs/msg/Bool'
        for t, value in ((hidden[0], True), (hidden[1], False)):
            msgs.append(BagMessage(MARKERS_HIDDEN, bool_type, int((base + t) * 1e9),
                                   TYPESTORE.serialize_cdr(T[bool_type](data=value),
                                                           bool_type)))
    if schedule:
        for k, t in enumerate(np.arange(0.0, 12.0, 2.0)):
            awake = (1, 2) if k % 2 == 0 else (3, 4)
            states = {cid: 'failed' for cid in (failed or ()) if k >= 2}
            msgs.append(BagMessage(ACTIVE, ACTIVE_TYPE, int((base + t) * 1e9),
                                   active_cdr(base + t, awake, states)))
    for cid in blobs:
        for t in np.arange(0.0, 12.0, 0.5):
            msgs.append(BagMessage(f'/camera_{cid:02d}/blobs', BLOBS_TYPE,
                                   int((base + t) * 1e9), blobs_cdr(base + t)))
    msgs.sort(key=lambda m: m.t_ns)
    return msgs


def contents_of(msgs, path='synthetic') -> BagContents:
    return BagContents(Path(path), msgs, truncated=False,
                       topics={m.topic: m.msgtype for m in msgs})


def write_and_load(report, truth, est, sched, site, out):
    path = write_report(report, truth, est, sched, site, out)
    md = path.read_text()
    # strict JSON: no NaN / Infinity tokens
    data = json.loads((out / 'report.json').read_text(),
                      parse_constant=lambda c: pytest.fail(f'{c} in report.json'))
    written = {p.name for p in out.glob('*.png') if p.stat().st_size > 5000}
    return md, data, written


def test_healthy_run_computes_everything(site, tmp_path):
    contents = contents_of(make_messages())
    report, truth, est, sched = evaluate(contents, site)
    assert report.evaluated and not report.fatal
    assert report.samples > 250
    assert all(not m.not_computed for m in report.metrics.values()), report.not_computed
    assert math.isfinite(report.position_rmse_m) and math.isfinite(report.nees_mean)
    assert math.isfinite(report.coverage_fraction) and report.switches == 5
    md, data, written = write_and_load(report, truth, est, sched, site, tmp_path)
    assert written == ALL_FIGURES
    assert data['evaluated'] and data['goals_not_evaluated'] == []
    assert {g['verdict'] for g in data['goals']} <= {'met', 'missed'}
    assert '## Not computed' in md  # the latencies: no /winder/markers here
    assert 'latency capture → markers' in md
    assert 'not evaluated' not in md.split('## Accuracy goals')[1].split('## Errors')[0]


@pytest.mark.parametrize('odom_end, samples', [(5.9, 0), (6.03, 3)])
def test_empty_evaluation_window(site, tmp_path, odom_end, samples):
    # the run lost the track: odometry stops at the end of (or just after) the settle time
    contents = contents_of(make_messages(odom_span=(-0.5, odom_end), rate=100.0))
    report, truth, est, sched = evaluate(contents, site)  # strict: still no exception
    assert report.samples == samples and not report.fatal
    reason = f'only {samples} {ODOM} samples in the evaluation window'
    stated = report.notes + list(report.not_computed.values())
    assert any(reason in r for r in stated), stated
    md, data, written = write_and_load(report, truth, est, sched, site, tmp_path)
    assert reason in md and 'not computed' in md
    assert {'fig6b_camera_schedule.png', 'top_view.png'} <= written
    if samples == 0:
        assert written == {'fig6b_camera_schedule.png', 'top_view.png'}
        assert 'fig7_truth_vs_estimate.png: not drawn' in md
        assert data['goals_not_evaluated'] and not data['all_goals_met']
        assert all(g['verdict'] == 'not evaluated' for g in data['goals'])
        assert data['position_rmse_m'] is None and data['coverage_fraction'] is None
        assert not data['evaluated']
    else:
        assert written == ALL_FIGURES
        # 3 samples: errors computed, ANOVA not
        assert data['metrics']['x']['rmse'] is not None
        assert data['metrics']['x']['anova_f'] is None
        assert data['metrics']['x']['anova_passes'] is None
        assert 'ANOVA x: F < F critical' in data['goals_not_evaluated']


def test_five_sample_window(site, tmp_path):
    contents = contents_of(make_messages(odom_span=(-0.5, 6.05), rate=100.0))
    report, truth, est, sched = evaluate(contents, site)
    assert report.samples == 5 and report.evaluated
    assert any('short evaluation window' in n for n in report.notes)
    for m in report.metrics.values():
        assert math.isfinite(m.rmse)
        assert m.anova_passes is None
        assert 'only 5 samples' in m.not_computed['anova']
    md, data, written = write_and_load(report, truth, est, sched, site, tmp_path)
    assert written == ALL_FIGURES
    assert 'only 5 samples in the window (the ANOVA needs 20)' in md
    # the numbers are there, the verdicts are not given on 5 samples
    assert data['metrics']['x']['amplitude_relative_pct'] < 0.5
    assert data['position_rmse_m'] < 0.005
    goals = {g['goal']: g for g in data['goals']}
    assert goals['ANOVA w: F < F critical']['verdict'] == 'not evaluated'
    assert goals['position RMSE <= 5 mm']['verdict'] == 'not evaluated'
    assert goals['position RMSE <= 5 mm']['reason'] == (
        'only 5 samples in the evaluation window (a verdict needs 20)')
    assert len(data['goals_not_evaluated']) == len(data['goals'])
    assert '| ANOVA x: F < F critical | n/a |' in md


def test_no_ground_truth(site, tmp_path):
    contents = contents_of(make_messages(truth=None))
    with pytest.raises(ValueError, match=f'nothing to evaluate: no {GROUND_TRUTH}'):
        evaluate(contents, site)  # what main.write_reports catches: exit code 1
    report, truth, est, sched = evaluate(contents, site, strict=False)
    assert report.fatal.startswith(f'no {GROUND_TRUTH}') and not report.evaluated
    assert report.samples > 250
    assert all('errors' in m.not_computed for m in report.metrics.values())
    assert 'needs the ground truth' in report.not_computed['coverage']
    assert math.isfinite(report.mean_awake)  # the schedule alone
    md, data, written = write_and_load(report, truth, est, sched, site, tmp_path)
    assert '**Nothing could be evaluated**' in md
    assert written == {'fig7_truth_vs_estimate.png', 'fig6b_camera_schedule.png',
                       'top_view.png'}
    assert 'fig8_relative_errors.png: not drawn — no ground truth' in md
    assert data['fatal'] and all(g['verdict'] == 'not evaluated' for g in data['goals'])


def test_ground_truth_not_overlapping(site):
    contents = contents_of(make_messages(truth_span=(0.0, 5.0), odom_span=(6.0, 12.0)))
    with pytest.raises(ValueError, match='does not overlap'):
        evaluate(contents, site)


def test_no_odometry(site, tmp_path):
    contents = contents_of(make_messages(odom_span=None))
    with pytest.raises(ValueError, match=f'nothing to evaluate: no {ODOM} samples in the bag'):
        evaluate(contents, site)
    report, truth, est, sched = evaluate(contents, site, strict=False)
    assert report.samples == 0 and report.fatal
    md, data, written = write_and_load(report, truth, est, sched, site, tmp_path)
    assert written == {'fig6b_camera_schedule.png', 'top_view.png'}
    assert data['switches'] == 5 and data['mean_awake'] is None


def test_winder_at_rest_has_no_absurd_percentages(site, tmp_path):
    contents = contents_of(make_messages(truth=at_rest, noise=1e-4))
    report, truth, est, sched = evaluate(contents, site)
    assert report.evaluated
    for name in ('y', 'v_x', 'v_y', 'w'):
        m = report.metrics[name]
        assert math.isnan(m.amplitude_relative_pct) and math.isnan(m.pointwise_relative_pct)
        assert 'below the' in m.not_computed['amplitude_relative_pct']
        assert math.isfinite(m.rmse)
        assert m.anova_passes is not None  # the ANOVA needs variance, not amplitude
    for name in ('x', 'theta'):  # |truth| of 2 m and pi/2 rad: well defined
        assert report.metrics[name].amplitude_relative_pct < 1.0
    md, data, written = write_and_load(report, truth, est, sched, site, tmp_path)
    assert written == ALL_FIGURES
    assert 'amplitude of the truth 0 m/s is below the 0.005 m/s floor' in md
    assert data['metrics']['v_x']['amplitude_relative_pct'] is None
    verdicts = {g['goal']: g['verdict'] for g in data['goals']}
    assert verdicts['mean relative error w < 5.0 %'] == 'not evaluated'
    assert verdicts['mean relative error x < 0.5 %'] == 'met'
    pcts = [m['amplitude_relative_pct'] for m in data['metrics'].values()]
    assert all(p is None or p < 100.0 for p in pcts)


def test_odometry_with_nan(site, tmp_path):
    contents = contents_of(make_messages(nan_every=7))
    report, truth, est, sched = evaluate(contents, site)
    assert report.evaluated
    assert any('non-finite' in n and 'left out' in n for n in report.notes)
    for m in report.metrics.values():
        assert not m.not_computed and math.isfinite(m.rmse) and math.isfinite(m.anova_f)
    assert math.isfinite(report.position_rmse_m) and report.position_rmse_m < 0.005
    md, data, written = write_and_load(report, truth, est, sched, site, tmp_path)
    assert written == ALL_FIGURES and data['all_goals_met']


def test_all_odometry_nan(site):
    contents = contents_of(make_messages(nan_every=1))
    with pytest.raises(ValueError, match='with finite values'):
        evaluate(contents, site)


def test_missing_scheduler_topic(site, tmp_path):
    contents = contents_of(make_messages(schedule=False))
    report, truth, est, sched = evaluate(contents, site)
    assert report.evaluated and sched == [] and report.switches is None
    for key in ('coverage', 'mean awake cameras', 'schedule changes'):
        assert report.not_computed[key] == f'no {ACTIVE} messages in the bag'
    md, data, written = write_and_load(report, truth, est, sched, site, tmp_path)
    assert written == ALL_FIGURES - {'fig6b_camera_schedule.png'}
    assert f'fig6b_camera_schedule.png: not drawn — no {ACTIVE} messages' in md
    assert data['coverage_fraction'] is None and data['switches'] is None
    assert data['goals_not_evaluated'] == []  # coverage is not an accuracy goal


def test_dead_camera(site, tmp_path):
    # camera 1 is in the awake set but never sends a frame; the scheduler marks it failed
    contents = contents_of(make_messages(blobs=(2, 3, 4), failed=(1,)))
    report, truth, est, sched = evaluate(contents, site)
    assert report.evaluated
    assert 1 in report.cameras_without_frames and 1 in report.cameras_failed
    assert any('dead?' in n and ': 1;' in n for n in report.notes)
    assert any('marked failed: 1' in n for n in report.notes)
    md, data, written = write_and_load(report, truth, est, sched, site, tmp_path)
    assert written == ALL_FIGURES and 'dead?' in md
    assert data['cameras_failed'] == {'1': pytest.approx(1004.0)}


def test_undecodable_messages_are_skipped(site, tmp_path):
    msgs = make_messages()
    msgs.append(BagMessage(ODOM, ODOM_TYPE, msgs[-1].t_ns, b'\x00\x01garbage'))
    msgs.append(BagMessage(ACTIVE, ACTIVE_TYPE, msgs[-1].t_ns, b'\x00\x01'))
    report, truth, est, sched = evaluate(contents_of(msgs), site)
    assert report.evaluated
    assert any(f'1 {ODOM} messages could not be decoded' in n for n in report.notes)
    write_report(report, truth, est, sched, site, tmp_path)


def test_offline_presets_section_without_markers(site):
    assert offline_presets_section(contents_of(make_messages()), site, params_dir()) == ''


def _write_bag(path: Path, msgs) -> None:
    with BagWriter(path) as writer:
        for m in msgs:
            writer.write(m.topic, m.msgtype, m.t_ns, m.data)


def _report_cli(*args):
    return subprocess.run([sys.executable, '-m', 'lsvls_bringup.report', *map(str, args)],
                          capture_output=True, text=True, timeout=120)


def test_cli_on_a_bag_with_nothing_to_evaluate(tmp_path):
    bag = tmp_path / 'tiny'
    _write_bag(bag, make_messages(truth=None, odom_span=(0.0, 0.05), schedule=False,
                                  blobs=()))
    result = _report_cli(bag, '--out', tmp_path / 'out')
    assert result.returncode == 2, result.stderr
    assert 'Traceback' not in result.stderr
    assert f'error: cannot evaluate {bag}: no {GROUND_TRUTH}' in result.stderr
    assert 'Nothing could be evaluated' in (tmp_path / 'out' / 'report.md').read_text()
    missing = _report_cli(tmp_path / 'nonexistent', '--out', tmp_path / 'out2')
    assert missing.returncode == 2 and 'Traceback' not in missing.stderr
    assert 'no such bag' in missing.stderr


def test_cli_on_a_short_run_writes_a_partial_report(tmp_path):
    bag = tmp_path / 'short'
    _write_bag(bag, make_messages(odom_span=(-0.5, 6.03), rate=100.0))
    result = _report_cli(bag, '--out', tmp_path / 'out')
    assert result.returncode == 0, result.stderr
    assert 'goals not evaluated' in result.stderr and 'Traceback' not in result.stderr
    md = (tmp_path / 'out' / 'report.md').read_text()
    assert 'only 3 /winder/odom samples in the evaluation window' in md


@pytest.mark.parametrize('hidden, met', [(None, False), ((8.0, 8.8), True)])
def test_a_hole_in_the_odometry_misses_the_gap_goal_unless_markers_were_hidden(site, hidden,
                                                                               met):
    """0.6 s without odometry at 8.2-8.8 s: the run does not pass on the samples left, unless
    the markers were hidden then (a blackout's own gap)."""
    contents = contents_of(make_messages(odom_hole=(8.2, 8.8), hidden=hidden))
    report, *_ = evaluate(contents, site)
    verdicts = {g.goal: g.met for g in report.goals}
    goal = 'largest odometry gap <= 100 ms (outside blackouts)'
    assert verdicts[goal] is met
    assert report.max_odom_gap_s == pytest.approx(0.62, abs=0.03)
    assert report.position_rmse_m < 0.005 and report.all_goals_met is met
