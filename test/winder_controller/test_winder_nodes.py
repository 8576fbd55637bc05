"""Process-level tests: winder_sim and winder_controller over real (loopback) DDS."""

import math
import pathlib
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray, TwistStamped
from nav_msgs.msg import Odometry, Path
import numpy as np
import pytest
from ros_helpers import node_process, private_node, ros_args, spin_until
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from lsvls_core.route import CircularRoute
from lsvls_ros.conversions import stamp_to_seconds, state_from_odometry
from lsvls_ros.qos import LATCHED_QOS, RELIABLE_QOS
from winder_controller.controller_core import SIGNAL_FIELDS
from winder_controller.offline import cross_track, lap_times

ROUTE = CircularRoute()
SIM = 'winder_controller.winder_sim_node'
CTL = 'winder_controller.controller_node'

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def arrays(states):
    return {k: np.array([s[k] for s in states]) for k in ('t', 'x', 'y', 'yaw', 'v_forward')}


def test_closed_loop_on_the_simulator():
    """The controller on the simulator's ground truth, on the simulator's paced clock (the
    graph's --sim-time setting): what it measures does not depend on how loaded the machine
    is (on the wall clock, 1.2-2.2 mm alone and 5.6-6.4 mm in two make test runs)."""
    with node_process(SIM, params={'publish_clock': True, 'adaptive_time_scale': True}) as sim, \
            node_process(CTL, params={'use_sim_time': True},
                         remaps={'/winder/odom': '/winder/ground_truth'}) as ctl, \
            private_node('closed_loop_probe') as (node, ex):
        truth, signals, markers, helix = [], [], [], []
        node.create_subscription(Odometry, '/winder/ground_truth',
                                 lambda m: truth.append(state_from_odometry(m)), RELIABLE_QOS)
        node.create_subscription(Float64MultiArray, '/winder/control_signals', signals.append,
                                 RELIABLE_QOS)
        node.create_subscription(PoseArray, '/winder/markers_true', markers.append,
                                 RELIABLE_QOS)
        node.create_subscription(Path, '/winder/helix', helix.append, LATCHED_QOS)
        diags = {}

        def on_diag(msg):
            for status in msg.status:
                diags[status.name] = {kv.key: kv.value for kv in status.values}
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
        client = node.create_client(SetBool, '/winder_controller/enable_winding')
        assert spin_until(ex, lambda: len(truth) > 0 and len(signals) > 0, 60.0), \
            (sim.poll(), ctl.poll())
        t0 = truth[0]['t']
        span = 5.0 + ROUTE.lap_period + 2.0
        assert spin_until(ex, lambda: truth[-1]['t'] - t0 > span, 180.0)
        gt = arrays(truth)
        after = gt['t'] > t0 + 5.0
        e = cross_track(ROUTE, gt['x'][after], gt['y'][after])
        rms = float(np.sqrt(np.mean(e ** 2)))
        ref = math.atan2(gt['y'][after][0], gt['x'][after][0]) + 0.05
        laps = np.diff(lap_times(ROUTE, gt['t'][after], gt['x'][after], gt['y'][after], ref))
        print(f'\nROS closed loop on ground truth: cross-track RMS {rms * 1e3:.4f} mm, '
              f'max {np.abs(e).max() * 1e3:.4f} mm, laps {laps}, '
              f'ground truth {len(truth) / (gt["t"][-1] - t0):.1f} msg/s')
        assert rms < 5e-3
        assert len(laps) >= 1
        assert np.all(np.abs(laps - ROUTE.lap_period) < 0.01 * ROUTE.lap_period)

        # the controlling signals: documented layout, speed and steering of the bicycle model
        sig = signals[-1]
        assert sig.layout.dim[0].label.split(',') == list(SIGNAL_FIELDS)
        row = dict(zip(SIGNAL_FIELDS, sig.data))
        assert row['speed'] == pytest.approx(ROUTE.speed, rel=1e-3)
        assert row['direction'] == 1.0
        assert row['steering_angle'] == pytest.approx(
            math.atan(0.5 * ROUTE.angular_rate / ROUTE.speed), abs=2e-3)
        assert row['mode'] == 2.0 and row['watchdog_ok'] == 1.0

        # true markers: p1, p2, p3 with the rig's layout; the helix: latched, above the lay height
        pts = np.array([[p.position.x, p.position.y, p.position.z] for p in markers[-1].poses])
        assert pts.shape == (3, 3)
        assert np.linalg.norm(pts[0] - pts[1]) == pytest.approx(0.4, abs=1e-9)
        assert np.linalg.norm(pts[2] - 0.5 * (pts[0] + pts[1])) == pytest.approx(0.5, abs=1e-9)
        assert spin_until(ex, lambda: len(helix) > 0, 10.0)
        hz = np.array([p.pose.position.z for p in helix[-1].poses])
        assert len(hz) > 100 and np.all(hz >= ROUTE.height - 1e-9)
        assert np.all(np.diff(hz) <= 1e-12)   # older fibre has risen further

        # diagnostics of both nodes
        assert spin_until(ex, lambda: {'winder_controller: route following',
                                       'winder_sim: plant'} <= set(diags), 10.0), diags
        ctl_diag = diags['winder_controller: route following']
        assert ctl_diag['mode'] == 'FOLLOW' and ctl_diag['watchdog_ok'] == 'True'
        assert abs(float(ctl_diag['cross_track_rms_last_lap'])) < 5e-3
        assert float(diags['winder_sim: plant']['speed']) == pytest.approx(ROUTE.speed, rel=1e-3)

        # stop and restart winding through the service
        assert client.wait_for_service(timeout_sec=30.0)
        future = client.call_async(SetBool.Request(data=False))
        assert spin_until(ex, future.done, 30.0) and future.result().success
        assert spin_until(ex, lambda: abs(truth[-1]['v_forward']) < 1e-3, 60.0)
        future = client.call_async(SetBool.Request(data=True))
        assert spin_until(ex, future.done, 30.0) and future.result().success
        assert spin_until(ex, lambda: truth[-1]['v_forward'] > 0.5, 60.0)
        assert sim.poll() is None and ctl.poll() is None


def test_watchdog_stops_the_winder_on_the_simulators_clock():
    """Slow-motion simulated time (x0.25): 100 ms of sim time are 400 ms of wall time."""
    sim_params = {'publish_clock': True, 'time_scale': 0.25}
    ctl_params = {'use_sim_time': True, 'odom_timeout_s': 0.2}
    with node_process(SIM, params=sim_params) as sim, \
            node_process(CTL, params=ctl_params, remaps={'/winder/odom': '/test/odom'}) as ctl, \
            private_node('watchdog_probe') as (node, ex):
        relay = {'on': True, 'variance': 0.0, 'last': None}
        pub = node.create_publisher(Odometry, '/test/odom', RELIABLE_QOS)
        stamps, applied, clocks = [], [], []

        def on_truth(msg):
            stamps.append(stamp_to_seconds(msg.header.stamp))
            if relay['on']:
                msg.pose.covariance[0] = relay['variance']
                pub.publish(msg)
                relay['last'] = state_from_odometry(msg)
        node.create_subscription(Odometry, '/winder/ground_truth', on_truth, RELIABLE_QOS)
        node.create_subscription(TwistStamped, '/winder_sim/applied_cmd',
                                 lambda m: applied.append((stamp_to_seconds(m.header.stamp),
                                                           m.twist.linear.x, m.twist.angular.z)),
                                 RELIABLE_QOS)
        node.create_subscription(Clock, '/clock', clocks.append, 10)
        assert spin_until(ex, lambda: relay['last'] is not None
                          and relay['last']['v_forward'] > 0.3, 120.0), (sim.poll(), ctl.poll())
        # fixed simulated steps of 1/rate = 5 ms: ground truth at 200 Hz of simulated time
        # (a sample the loaded probe missed shows as a gap of whole steps: keep-last QoS)
        steps = np.diff(stamps) / 0.005
        whole = np.round(steps)
        assert np.allclose(steps, whole, atol=2e-4) and (whole >= 1).all(), steps
        assert np.mean(whole == 1) > 0.95, steps
        assert clocks and stamp_to_seconds(clocks[-1].clock) >= stamps[0]

        relay['on'] = False
        t_last = relay['last']['t']
        assert spin_until(ex, lambda: any(t > t_last and v == 0.0 and w == 0.0
                                          for t, v, w in applied), 60.0)
        t_zero = min(t for t, v, w in applied if t > t_last and v == 0.0 and w == 0.0)
        print(f'\nwatchdog: zero command applied {(t_zero - t_last) * 1e3:.1f} ms (sim time) '
              f'after the last odometry, {(t_zero - t_last - 0.2) * 1e3:.1f} ms after the '
              f'0.2 s timeout')
        assert t_zero - t_last > 0.2 - 0.02          # not before the timeout ...
        assert t_zero - (t_last + 0.2) < 0.1         # ... and within 100 ms of it

        # odometry back but with a position variance above the bound: still stopped
        relay['variance'] = 1.0
        relay['on'] = True
        t_bad = stamps[-1]
        assert spin_until(ex, lambda: stamps[-1] > t_bad + 1.0, 60.0)
        assert all(v == 0.0 for t, v, w in applied if t > t_bad)
        # good odometry: winding resumes
        relay['variance'] = 0.0
        assert spin_until(ex, lambda: applied[-1][1] > 0.05, 60.0)
        assert sim.poll() is None and ctl.poll() is None


PARAMS_DIR = pathlib.Path(__file__).resolve().parents[2] / 'params'
PARAMS = {SIM: str(PARAMS_DIR / 'winder_sim.yaml'),
          CTL: str(PARAMS_DIR / 'winder_controller.yaml')}


def run_expecting_failure(module, params, timeout=60.0):
    cmd = [sys.executable, '-m', module, *ros_args(params, params_file=PARAMS[module])]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    return done.returncode, done.stdout + done.stderr


@pytest.mark.parametrize('module, params, needle', [
    (CTL, {'route_radius_m': -1.0}, 'route_radius_m'),
    (CTL, {'max_speed_mps': 0.0}, 'max_speed_mps'),
    (CTL, {'max_speed': 0.0}, 'max_speed_mps'),   # the former name still works
    (CTL, {'lap_period_s': '.nan'}, 'lap_period_s'),
    (CTL, {'max_speed': 0.5}, 'exceeds max_speed'),
    (SIM, {'max_acceleration_mps2': -1.0}, 'max_acceleration_mps2'),
    (SIM, {'rate_hz': 50.0}, 'rate_hz'),
    (SIM, {'publish_clock': True, 'use_sim_time': True}, 'clock source'),
])
def test_bad_parameters_are_refused_at_start(module, params, needle):
    code, output = run_expecting_failure(module, params)
    assert code == 2, output
    assert needle in output


def test_bad_rig_route_is_refused(tmp_path):
    from lsvls_core.paths import default_rig_file
    text = open(default_rig_file(), encoding='utf-8').read().replace('radius: 2.0',
                                                                     'radius: -2.0')
    rig = tmp_path / 'rig.yaml'
    rig.write_text(text, encoding='utf-8')
    code, output = run_expecting_failure(CTL, {'rig_file': str(rig)})
    assert code == 2, output
    assert 'radius' in output and str(rig) in output


def test_simulator_survives_bad_commands_and_times_out_to_zero():
    from geometry_msgs.msg import Twist
    with node_process(SIM, params={'cmd_timeout_s': 0.3}) as sim, \
            private_node('sim_probe') as (node, ex):
        pub = node.create_publisher(Twist, '/winder/cmd_vel', RELIABLE_QOS)
        truth, applied = [], []
        node.create_subscription(Odometry, '/winder/ground_truth',
                                 lambda m: truth.append(state_from_odometry(m)), RELIABLE_QOS)
        node.create_subscription(TwistStamped, '/winder_sim/applied_cmd',
                                 lambda m: applied.append((m.twist.linear.x, m.twist.angular.z)),
                                 RELIABLE_QOS)
        assert spin_until(ex, lambda: len(truth) > 0 and pub.get_subscription_count() > 0,
                          60.0), sim.poll()
        good = Twist()
        good.linear.x, good.angular.z = 5.0, 0.2        # above max_speed: saturated to 1.5
        bad = Twist()
        bad.linear.x = math.nan

        def send_for(msg, n):
            for _ in range(n):
                pub.publish(msg)
                ex.spin_once(timeout_sec=0.05)
        send_for(good, 10)
        assert spin_until(ex, lambda: (1.5, 0.2) in applied, 30.0), applied
        send_for(bad, 5)
        assert spin_until(ex, lambda: applied[-1] == (0.0, 0.0), 30.0)
        send_for(good, 5)
        assert spin_until(ex, lambda: applied[-1] == (1.5, 0.2), 30.0)
        # no more commands: after cmd_timeout the simulator applies zero
        assert spin_until(ex, lambda: applied[-1] == (0.0, 0.0), 30.0)
        assert all(math.isfinite(s['x']) and math.isfinite(s['v_forward']) for s in truth)
        assert sim.poll() is None


@pytest.mark.parametrize('module, banner', [(SIM, 'winder_sim: 200 Hz'),
                                            (CTL, 'lap 17.940 s, speed 0.7005 m/s')])
def test_nodes_start_with_their_params_file_and_stop_cleanly(module, banner):
    import signal
    import time
    cmd = [sys.executable, '-m', module, *ros_args(params_file=PARAMS[module])]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    deadline = time.monotonic() + 60.0
    try:
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            if banner in line:
                break
        assert any(banner in line for line in lines), ''.join(lines)
        proc.send_signal(signal.SIGINT)
        rest = proc.communicate(timeout=30.0)[0]
        assert proc.returncode == 0, ''.join(lines) + rest
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
