"""Command arbitration over real DDS: a second /winder/cmd_vel publisher stops the winder.

winder_sim and winder_controller run as separate processes (real time, the controller on
the ground truth); this test's process is the second publisher and a stock subscriber of
``/winder_sim/applied_cmd``. The stop is measured with stamps: the simulator stamp of the
first zero command it applies (the start of the 5 ms step that integrates it) minus the wall
(system) time at which this process's publisher matched the simulator's subscription (both
on the system clock of this machine). The simulator may match, and stop, first: then it is
negative.

The stale source is this process's publisher after the controller has left: it drives the
winder, then stops sending and stays in the graph (as a dead controller's publisher does
until its lease ends). Not a ``kill -9`` of the controller: a process killed while it holds
the lock of its Fast DDS shared-memory port makes the simulator's next publish to it wait
for that lock's timeout (1 s, Boost.Interprocess in Fast DDS 2.14), and the simulator stands
still meanwhile (a clock jump: it holds the state), so the stop came about 1 s after the
last command whatever the arbitration did.
"""

import signal
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped
import pytest
from rclpy.event_handler import PublisherEventCallbacks
from ros_helpers import node_process, private_node, spin_until

from lsvls_ros.conversions import stamp_to_seconds
from lsvls_ros.qos import RELIABLE_QOS

SIM = 'winder_controller.winder_sim_node'
CTL = 'winder_controller.controller_node'
STOP_BOUND_S = 0.1          # the goal (issue 16, item 3)
INTRUDER = (0.3, -0.2)      # what the second publisher sends (the controller: ~0.7, 0.35)
SOURCE = (0.2, 0.1)         # what the stale source sends before it falls silent
CMD_TIMEOUT_S = 0.5         # winder_sim's cmd_timeout_s (the default)

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_a_second_cmd_vel_publisher_stops_the_winder_within_100_ms():
    with node_process(SIM) as sim, \
            node_process(CTL, remaps={'/winder/odom': '/winder/ground_truth'}) as ctl, \
            private_node('cmd_intruder') as (node, ex):
        applied = []          # (sim stamp s, v, w, wall receipt s)
        node.create_subscription(
            TwistStamped, '/winder_sim/applied_cmd',
            lambda m: applied.append((stamp_to_seconds(m.header.stamp), m.twist.linear.x,
                                      m.twist.angular.z, time.time())), RELIABLE_QOS)
        commands = []         # DDS source timestamp (system clock, s) of every cmd_vel message
        node.create_subscription(
            Twist, '/winder/cmd_vel',
            lambda _m, info: commands.append(info['source_timestamp'] * 1e-9), RELIABLE_QOS)
        arbitration = []      # DiagnosticStatus of 'winder_sim: command arbitration'
        said_at = []          # (its stamp s: the simulator's system clock, its message)

        def on_diag(msg):
            mine = [s for s in msg.status if s.name == 'winder_sim: command arbitration']
            arbitration.extend(mine)
            said_at.extend((stamp_to_seconds(msg.header.stamp), s.message) for s in mine)
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
        # the controller drives the winder (generous: start-up and discovery on a loaded host)
        assert spin_until(ex, lambda: applied and applied[-1][1] > 0.1, 60.0), \
            (sim.poll(), ctl.poll(), applied[-3:])

        matched = []

        def on_matched(info):
            if info.current_count > 0 and not matched:
                matched.append(time.time())
        t_create = time.time()
        pub = node.create_publisher(Twist, '/winder/cmd_vel', RELIABLE_QOS,
                                    event_callbacks=PublisherEventCallbacks(matched=on_matched))
        cmd = Twist()
        cmd.linear.x, cmd.angular.z = INTRUDER
        timer = node.create_timer(0.02, lambda: pub.publish(cmd))

        def first_zero_after(t):
            # received after t (its stamp, the start of the simulator step that applies it,
            # may precede t by up to one step)
            return next((a for a in applied if a[3] >= t and a[1:3] == (0.0, 0.0)), None)
        assert spin_until(ex, lambda: matched and first_zero_after(t_create), 30.0), \
            (matched, applied[-3:])
        t_match = matched[0]
        t_zero, _, _, t_recv = first_zero_after(t_create)
        stop_s = t_zero - t_match
        # it stays stopped while the second publisher is there, whatever it sends
        t_hold = time.time()
        spin_until(ex, lambda: time.time() - t_hold > 1.0, 2.0)
        after = [a for a in applied if a[0] > t_zero]
        assert all(a[1:3] == (0.0, 0.0) for a in after), after
        # and says why, naming both publishers (the graph learns a node's name shortly
        # after its endpoints: the first report may name it _NODE_NAME_UNKNOWN_)

        def contention_named():
            return next((s for s in arbitration if s.level == DiagnosticStatus.ERROR
                         and 'contention' in s.message and '/cmd_intruder' in s.message
                         and '/winder_controller' in s.message), None)
        assert spin_until(ex, contention_named, 10.0), [s.message for s in arbitration]
        status = contention_named()
        intruder_applied = sum(1 for a in applied if a[1:3] == INTRUDER)

        # the second publisher leaves: the controller drives again
        timer.cancel()
        node.destroy_timer(timer)
        node.destroy_publisher(pub)
        t_leave = time.time()
        assert spin_until(ex, lambda: any(a[0] > t_leave and a[1] > 0.0 for a in applied),
                          30.0), applied[-3:]
        t_resume = next(a[0] for a in applied if a[0] > t_leave and a[1] > 0.0)
        assert sim.poll() is None and ctl.poll() is None

        # a stale source makes the winder stop within 100 ms of its 0.5 s cmd_timeout. The
        # controller leaves (Ctrl-C: a last zero command, its publisher goes); this process's
        # publisher drives the winder, then stops sending and stays (module doc)
        ctl.send_signal(signal.SIGINT)
        ctl.wait(timeout=30)
        t_source = time.time()
        source = node.create_publisher(Twist, '/winder/cmd_vel', RELIABLE_QOS)
        source_cmd = Twist()
        source_cmd.linear.x, source_cmd.angular.z = SOURCE
        timer = node.create_timer(0.02, lambda: source.publish(source_cmd))

        def driven_by_source():
            return next((a for a in applied if a[3] >= t_source and a[1:3] == SOURCE), None)
        assert spin_until(ex, driven_by_source, 30.0), applied[-3:]
        t_driven = driven_by_source()[0]
        timer.cancel()
        node.destroy_timer(timer)

        def stale_zero():
            return next((a for a in applied if a[0] > t_driven and a[1:3] == (0.0, 0.0)), None)
        assert spin_until(ex, stale_zero, 30.0), applied[-3:]
        t_stale_zero = stale_zero()[0]
        t_last_cmd = max(commands)                 # this process's, before it fell silent
        stale_s = t_stale_zero - (t_last_cmd + CMD_TIMEOUT_S)
        # it stopped because the source timed out, not because the graph changed (a status
        # stamped well after the source drove: one from before cannot say that)

        def timed_out():
            return any(t > t_driven + CMD_TIMEOUT_S / 2 and 'no command within the timeout' in m
                       for t, m in said_at)
        assert spin_until(ex, timed_out, 10.0), [(round(t - t_driven, 3), m) for t, m in said_at
                                                 if t > t_driven - 1.0]
        assert source.get_subscription_count() > 0   # it stayed in the graph
        print(f'\narbitration: zero command applied {stop_s * 1e3:.1f} ms after the second '
              f'publisher matched (received here {(t_recv - t_match) * 1e3:.1f} ms after), '
              f'{(t_zero - t_create) * 1e3:.1f} ms after it was created; its command was '
              f'applied {intruder_applied} times; driving again {(t_resume - t_leave) * 1e3:.1f}'
              f' ms after it left; status: {status.message!r}; a source fell silent: zero '
              f'{stale_s * 1e3:.1f} ms after its last command + cmd_timeout')
        assert stop_s < STOP_BOUND_S
        assert -0.03 < stale_s < STOP_BOUND_S
        assert sim.poll() is None


def test_teleop_overrides_cmd_vel_and_hands_back_after_its_timeout():
    with node_process(SIM, params={'teleop_timeout_s': 0.3}) as sim, \
            private_node('teleop_probe') as (node, ex):
        applied = []          # (sim stamp s, v, w)
        node.create_subscription(
            TwistStamped, '/winder_sim/applied_cmd',
            lambda m: applied.append((stamp_to_seconds(m.header.stamp), m.twist.linear.x,
                                      m.twist.angular.z)), RELIABLE_QOS)
        counters = {}

        def on_diag(msg):
            for s in msg.status:
                if s.name == 'winder_sim: command arbitration':
                    counters.update({kv.key: kv.value for kv in s.values})
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
        cmd_pub = node.create_publisher(Twist, '/winder/cmd_vel', RELIABLE_QOS)
        teleop_pub = node.create_publisher(Twist, '/winder/cmd_vel_teleop', RELIABLE_QOS)
        cmd, teleop, bad = Twist(), Twist(), Twist()
        cmd.linear.x, cmd.angular.z = 0.5, 0.1
        teleop.linear.x = 0.2
        bad.linear.y = 0.4                       # a holonomic command: not for this winder
        state = {'teleop': None}

        def publish():
            cmd_pub.publish(cmd)
            if state['teleop'] is not None:
                teleop_pub.publish(state['teleop'])
        node.create_timer(0.02, publish)
        assert spin_until(ex, lambda: cmd_pub.get_subscription_count() > 0
                          and teleop_pub.get_subscription_count() > 0
                          and applied and applied[-1][1:] == (0.5, 0.1), 60.0), \
            (sim.poll(), applied[-3:])
        state['teleop'] = teleop
        assert spin_until(ex, lambda: applied[-1][1:] == (0.2, 0.0), 30.0), applied[-3:]
        state['teleop'] = bad                    # rejected on the selected input: stop
        assert spin_until(ex, lambda: applied[-1][1:] == (0.0, 0.0), 30.0), applied[-3:]
        state['teleop'] = None                   # teleop silent: cmd_vel drives again
        t_silent = time.time()
        assert spin_until(ex, lambda: applied[-1][1:] == (0.5, 0.1), 30.0), applied[-3:]
        handed_back_s = applied[-1][0] - t_silent
        print(f'\nteleop: cmd_vel drives again {handed_back_s * 1e3:.0f} ms after teleop '
              f'went silent (teleop_timeout_s 0.3)')
        assert handed_back_s > 0.3 - 0.05        # not before teleop's timeout
        assert spin_until(ex, lambda: int(counters.get('teleop_rejected_unused_axis', 0)) > 0,
                          10.0), counters
        assert sim.poll() is None
