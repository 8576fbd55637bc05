"""The executors of the containers and node processes (``lsvls_ros.runner``).

The EventsExecutor of the PyPI wheels must be spun with a timeout (``runner.spin``); these
tests check that with it every kind of entity the graph uses works: timers, subscriptions,
services (the controller's ``enable_winding``, the simulator's ``hide_markers``), parameter
services, simulated time, Ctrl-C.
"""

import json
import math
import signal
import subprocess
import sys
import textwrap

from nav_msgs.msg import Odometry
import pytest
from rcl_interfaces.srv import GetParameters, ListParameters
from ros_helpers import node_process, private_node, spin_until
from rosgraph_msgs.msg import Clock
from std_srvs.srv import SetBool

from lsvls_ros.conversions import stamp_to_seconds, state_from_odometry
from lsvls_ros.qos import RELIABLE_QOS
from lsvls_ros.runner import DEFAULT_EXECUTOR, EXECUTOR_ENV, executor_kind, EXECUTORS


def test_executor_kind_from_flag_environment_and_default(monkeypatch):
    monkeypatch.delenv(EXECUTOR_ENV, raising=False)
    assert executor_kind([]) == DEFAULT_EXECUTOR == 'events'
    assert executor_kind(['--executor', 'single']) == 'single'
    assert executor_kind(['--executor=single', '--ros-args', '-p', 'a:=1']) == 'single'
    # after --ros-args it belongs to ROS, not to us
    assert executor_kind(['--ros-args', '--executor', 'single']) == 'events'
    monkeypatch.setenv(EXECUTOR_ENV, 'single')
    assert executor_kind([]) == 'single'
    assert executor_kind(['--executor', 'events']) == 'events'
    monkeypatch.setenv(EXECUTOR_ENV, 'multi')
    with pytest.raises(ValueError, match='multi'):
        executor_kind([])


# Two nodes in one process on one executor, spun by runner.spin: a 100 Hz timer publishes,
# a subscription counts, a client calls a service from a timer; another thread shuts the
# context down after 2 s, which must end spin with ExternalShutdownException.
IN_PROCESS = textwrap.dedent("""
    import json, sys, threading, time
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from std_msgs.msg import UInt32
    from std_srvs.srv import SetBool
    from lsvls_ros.runner import make_executor, spin
    rclpy.init()
    a, b = Node('exec_test_a'), Node('exec_test_b')
    n = dict(ticks=0, received=0, served=0, answered=0)
    pub = a.create_publisher(UInt32, '/exec_test/data', 10)
    def tick():
        n['ticks'] += 1
        pub.publish(UInt32(data=n['ticks']))
    a.create_timer(0.01, tick)
    b.create_subscription(UInt32, '/exec_test/data',
                          lambda m: n.__setitem__('received', n['received'] + 1), 10)
    def serve(req, resp):
        n['served'] += 1
        resp.success = req.data
        return resp
    b.create_service(SetBool, '/exec_test/enable', serve)
    client = a.create_client(SetBool, '/exec_test/enable')
    def call():
        if client.service_is_ready():
            client.call_async(SetBool.Request(data=True)).add_done_callback(
                lambda f: n.__setitem__('answered', n['answered'] + f.result().success))
    a.create_timer(0.1, call)
    executor = make_executor(sys.argv[1])
    executor.add_node(a)
    executor.add_node(b)
    def stop():
        time.sleep(2.0)
        n['at_stop'] = dict(n)
        rclpy.shutdown()
    threading.Thread(target=stop, daemon=True).start()
    t0 = time.monotonic()
    try:
        spin(executor)
        n['ended'] = 'returned'
    except ExternalShutdownException:
        n['ended'] = 'ExternalShutdownException'
    n['spun_s'] = time.monotonic() - t0
    print(json.dumps(n), flush=True)
""")


@pytest.mark.parametrize('kind', EXECUTORS)
def test_spin_runs_timers_subscriptions_and_services(kind):
    done = subprocess.run([sys.executable, '-c', IN_PROCESS, kind], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr
    n = json.loads(done.stdout.strip().splitlines()[-1])
    at_stop = n['at_stop']
    assert at_stop['ticks'] >= 150, n          # 100 Hz for 2 s, on a loaded machine
    assert at_stop['received'] >= at_stop['ticks'] - 5, n
    assert at_stop['answered'] >= 5 and at_stop['served'] >= at_stop['answered'], n
    if kind == 'events':
        assert n['ended'] == 'ExternalShutdownException', n
    assert n['spun_s'] < 2.0 + 2.0, n           # shut down within a spin slice


SIM = {'node_class': 'winder_controller.winder_sim_node:WinderSimNode',
       'ros_args': ['--ros-args', '-r', '__node:=winder_sim', '-p', 'publish_clock:=true',
                    '-p', 'rate_hz:=100.0'],
       'shared_poll': False}
CTL = {'node_class': 'winder_controller.controller_node:WinderControllerNode',
       'ros_args': ['--ros-args', '-r', '__node:=winder_controller', '-p', 'use_sim_time:=true',
                    '-p', 'autostart:=false', '-r', '/winder/odom:=/winder/ground_truth'],
       'shared_poll': False}


def call(executor, client, request, timeout_s=30.0):
    assert client.wait_for_service(timeout_sec=timeout_s), client.srv_name
    future = client.call_async(request)
    assert spin_until(executor, future.done, timeout_s), client.srv_name
    return future.result()


@pytest.mark.slow
@pytest.mark.parametrize('kind', EXECUTORS)
def test_container_runs_simulator_and_controller(tmp_path, kind):
    """winder_sim (publishes /clock) and the controller (on sim time, waiting for
    enable_winding, steering on the ground truth) in one container."""
    spec = tmp_path / 'container.json'
    spec.write_text(json.dumps([SIM, CTL]))
    proc = subprocess.Popen([sys.executable, '-m', 'lsvls_bringup.container', str(spec),
                             '--executor', kind], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        with private_node('executor_probe') as (node, ex):
            truth, clocks = [], []
            node.create_subscription(Odometry, '/winder/ground_truth',
                                     lambda m: truth.append(state_from_odometry(m)),
                                     RELIABLE_QOS)
            node.create_subscription(Clock, '/clock', clocks.append, 10)
            assert spin_until(ex, lambda: len(truth) > 20 and len(clocks) > 20, 60.0), \
                proc.poll()
            # the controller waits: the winder does not move
            assert abs(truth[-1]['v_forward']) < 1e-6
            # parameter services of a node in the container (and use_sim_time applied)
            got = call(ex, node.create_client(GetParameters,
                                              '/winder_controller/get_parameters'),
                       GetParameters.Request(names=['use_sim_time', 'autostart']))
            assert [v.bool_value for v in got.values] == [True, False]
            names = call(ex, node.create_client(ListParameters,
                                                '/winder_sim/list_parameters'),
                         ListParameters.Request()).result.names
            assert 'publish_clock' in names
            # services: the simulator's hide_markers, the controller's enable_winding
            assert call(ex, node.create_client(SetBool, '/winder_sim/hide_markers'),
                        SetBool.Request(data=False)).success
            assert call(ex, node.create_client(SetBool, '/winder_controller/enable_winding'),
                        SetBool.Request(data=True)).success
            # the loop closes: ground truth -> controller (sim time) -> cmd_vel -> simulator
            assert spin_until(ex, lambda: truth[-1]['v_forward'] > 0.3, 60.0), truth[-1]
            rate = (len(truth) - 1) / (truth[-1]['t'] - truth[0]['t'])
            assert rate == pytest.approx(100.0, rel=0.2)
            assert math.isclose(stamp_to_seconds(clocks[-1].clock), truth[-1]['t'],
                                abs_tol=0.5)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=15) == 0
        output = proc.stdout.read()
        # a clean stop: no callback runs into a shut-down context
        assert 'FATAL' not in output and 'Traceback' not in output, output
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.parametrize('kind', EXECUTORS)
def test_node_process_runs_and_stops_cleanly(kind):
    """run_node (one node per process) with the executor from $LSVLS_EXECUTOR."""
    with private_node('executor_probe') as (node, ex):
        truth = []
        node.create_subscription(Odometry, '/winder/ground_truth', truth.append, RELIABLE_QOS)
        with node_process('winder_controller.winder_sim_node', {'rate_hz': 100.0},
                          env={EXECUTOR_ENV: kind}) as sim:
            assert spin_until(ex, lambda: len(truth) > 50, 60.0), sim.poll()
            assert call(ex, node.create_client(SetBool, '/winder_sim/hide_markers'),
                        SetBool.Request(data=True)).success
            sim.send_signal(signal.SIGINT)
            assert sim.wait(timeout=15) == 0
            output = sim.stdout.read()
            assert 'FATAL' not in output and 'Traceback' not in output, output
