"""winder_sim: the simulated filament winder (the plant) with ground truth.

Subscribes ``/winder/cmd_vel`` and, with ``teleop_input``, the higher-priority
``/winder/cmd_vel_teleop`` (geometry_msgs/Twist, RELIABLE), arbitrated by
``winder_controller.command_mux``: the winder follows exactly one fresh source and stops
on a second publisher, a stale input or a rejected message (status
``winder_sim: command arbitration`` on /diagnostics). Publishes
``/winder/ground_truth`` (nav_msgs/Odometry, RELIABLE, every step),
``/winder/markers_true`` (geometry_msgs/PoseArray p1, p2, p3, every step while it has a
subscriber),
``/winder/helix`` (nav_msgs/Path, LATCHED, at ``helix_publish_rate``),
``~/applied_cmd`` (geometry_msgs/TwistStamped: the command the plant is
integrating and the simulator time it took effect; published when it changes),
``/winder/markers_hidden`` (std_msgs/Bool, LATCHED: true while every IR marker of the
winder is hidden -- occluded or switched off -- so the simulated cameras see no blobs;
set with the ``~/hide_markers`` service, std_srvs/SetBool) and, with
``publish_clock``, ``/clock``. The model is ``winder_controller.plant``.
"""

from __future__ import annotations

import math
import sys

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Pose, PoseArray, PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry, Path
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Bool
from std_srvs.srv import SetBool

from lsvls_core.route import CircularRoute
from lsvls_ros.conversions import odometry_from_state, seconds_to_stamp, yaw_to_quaternion
from lsvls_ros.diagnostics import DiagnosticsReporter, ERROR, OK, ThrottledWarnings, WARN
from lsvls_ros.params import declare_parameters, ParameterError
from lsvls_ros.qos import LATCHED_QOS, RELIABLE_QOS
from lsvls_ros.runner import run_node
from lsvls_ros.site import load_rig_parameter
from lsvls_ros.topics import GROUND_TRUTH_TOPIC, MARKERS_HIDDEN_TOPIC
from winder_controller.command_mux import (
    CommandMux,
    MuxDecision,
    MuxInput,
    STOP_CONTENTION,
    STOP_NONE,
    STOP_REJECTED,
    TwistBounds,
)
from winder_controller.pacing import Pacer, PacingConfig
from winder_controller.params import WINDER_SIM_SPECS
from winder_controller.plant import MandrelModel, PlantLimits, WinderPlant, WinderState
from winder_controller.ros_util import shutdown_safe

NODE_NAME = 'winder_sim'
CMD_TOPIC = '/winder/cmd_vel'
TELEOP_TOPIC = '/winder/cmd_vel_teleop'
#: Priorities of the two inputs (higher wins): a person's teleop overrides the controller.
CMD_PRIORITY = 10
TELEOP_PRIORITY = 100



class WinderSimNode(Node):
    """Thin wrapper: parameters and messages around ``WinderPlant``."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        p = declare_parameters(self, WINDER_SIM_SPECS)
        site = load_rig_parameter(p['rig_file'])
        self._frame = site.frame_id
        self._base_frame = p['base_frame']
        self._route: CircularRoute = site.route
        try:
            limits = PlantLimits(p['max_speed_mps'], p['max_reverse_speed_mps'],
                                 p['max_acceleration_mps2'],
                                 p['max_yaw_rate_rad_s'], p['max_yaw_acceleration_rad_s2'],
                                 p['actuator_time_constant_s'])
            mandrel = MandrelModel(p['mandrel_rise_rate_mps'], None, p['helix_sample_period_s'],
                                   p['helix_max_points'])
            inputs = [MuxInput('cmd_vel', CMD_PRIORITY, p['cmd_timeout_s'])]
            if p['teleop_input']:
                inputs.append(MuxInput('teleop', TELEOP_PRIORITY, p['teleop_timeout_s']))
            self._mux = CommandMux(inputs, TwistBounds(p['reject_speed_above_m_s'],
                                                       p['reject_yaw_rate_above_rad_s']))
        except ValueError as exc:
            raise ParameterError(f'node {NODE_NAME!r}: {exc}') from exc
        self._dt = 1.0 / p['rate_hz']
        self._publish_clock = p['publish_clock']
        self._time_scale = p['time_scale']
        if self._publish_clock and self.get_parameter('use_sim_time').value:
            raise ParameterError(f'node {NODE_NAME!r}: publish_clock and use_sim_time are both '
                                 f'true: the simulator is the clock source; do not give it '
                                 f'use_sim_time')
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        t0 = Clock(clock_type=ClockType.SYSTEM_TIME).now().nanoseconds * 1e-9 \
            if self._publish_clock else self._now()
        if p['start_on_route']:
            self._plant = WinderPlant.on_route(self._route, azimuth=p['initial_azimuth_rad'],
                                               speed=p['initial_speed_mps'], t0=t0, limits=limits,
                                               layout=site.markers, mandrel=mandrel)
        else:
            yaw = p['initial_yaw_rad']
            self._plant = WinderPlant(limits=limits, layout=site.markers, mandrel=mandrel,
                                      initial=WinderState(t0, p['initial_x_m'], p['initial_y_m'],
                                                          self._route.height, yaw,
                                                          p['initial_speed_mps'], 0.0))
        self._topics = {'cmd_vel': CMD_TOPIC, 'teleop': TELEOP_TOPIC}
        self._check_period_s = p['publisher_check_period_s']
        self._next_check_s = -math.inf
        self._decision: MuxDecision | None = None
        self._applied: tuple[float, float] | None = None
        self._wall_start = self._wall.now().nanoseconds * 1e-9
        self._steps = 0

        self._pub_odom = self.create_publisher(Odometry, GROUND_TRUTH_TOPIC, RELIABLE_QOS)
        self._pub_markers = self.create_publisher(PoseArray, '/winder/markers_true',
                                                  RELIABLE_QOS)
        self._pub_helix = self.create_publisher(Path, '/winder/helix', LATCHED_QOS)
        self._pub_applied = self.create_publisher(TwistStamped, '~/applied_cmd', RELIABLE_QOS)
        self._pub_clock = (self.create_publisher(ClockMsg, '/clock', 10)
                           if self._publish_clock else None)
        for spec in self._mux.inputs:
            self.create_subscription(
                Twist, self._topics[spec.name],
                lambda msg, name=spec.name: self._on_cmd(name, msg), RELIABLE_QOS,
                event_callbacks=SubscriptionEventCallbacks(
                    matched=lambda _info, name=spec.name: self._check_publishers(name)))
        self._pub_hidden = self.create_publisher(Bool, MARKERS_HIDDEN_TOPIC, LATCHED_QOS)
        self._pub_hidden.publish(Bool(data=False))
        self.create_service(SetBool, '~/hide_markers', self._on_hide_markers)
        self._diag = DiagnosticsReporter(self, 'plant', hardware_id='winder')
        self._warnings = ThrottledWarnings(self)
        self._arb_diag = DiagnosticsReporter(self, 'command arbitration', hardware_id='winder')
        self._helix_every = max(1, round(p['rate_hz'] / p['helix_publish_rate_hz']))
        self._pacer = None
        if self._publish_clock and p['adaptive_time_scale']:
            try:
                pacing = PacingConfig(max_scale=self._time_scale,
                                      min_scale=min(p['min_time_scale'], self._time_scale),
                                      lag_high_s=p['lag_high_s'], lag_low_s=p['lag_low_s'])
            except ValueError as exc:
                raise ParameterError(f'node {NODE_NAME!r}: {exc}') from exc
            self._pacer = Pacer(pacing, self._wall_now())
            self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                     50)
        if self._publish_clock:
            self._timer = self.create_timer(self._dt / self._time_scale, self._on_tick,
                                            clock=self._wall)
        else:
            self._timer = self.create_timer(self._dt, self._on_tick)
        self._publish(self._plant.state)
        self._publish_helix()
        timing = (f'simulated time x{self._time_scale:.3g}' if self._publish_clock
                  else 'real time')
        self.get_logger().info(f'winder_sim: {p["rate_hz"]:.0f} Hz, {timing}, route '
                               f'R={self._route.radius:.3f} m, start {self._plant.state}')

    # ------------------------------------------------------------ time
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _wall_now(self) -> float:
        return self._wall.now().nanoseconds * 1e-9

    def sim_time(self) -> float:
        """The simulator's time, s (= the plant's)."""
        return self._plant.time

    # ------------------------------------------------------------ callbacks
    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        """Each node's lag behind the simulated time: how old its clock is (the stamp of
        its /diagnostics) plus the lag of its input it reports (``lag_mean_ms``).
        """
        clock_lag = self._plant.time - (msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
        for status in msg.status:
            if status.name.startswith(f'{self.get_name()}:'):
                continue
            lag = clock_lag
            for kv in status.values:
                if kv.key == 'lag_mean_ms':
                    try:
                        lag += float(kv.value) * 1e-3
                    except ValueError:
                        pass
                    break
            self._pacer.observe(lag)

    def _pace(self) -> None:
        """Apply the pacer's real-time factor to the step timer (when it changed)."""
        scale = self._pacer.update(self._wall_now())
        if scale != self._time_scale:
            self._time_scale = scale
            self._timer.cancel()
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(self._dt / scale, self._on_tick, clock=self._wall)
            self._diag.count('time_scale_changes')

    def _on_hide_markers(self, request: SetBool.Request, response: SetBool.Response
                         ) -> SetBool.Response:
        """Hide (data true) or show every IR marker: the cameras see no blobs meanwhile."""
        self._pub_hidden.publish(Bool(data=bool(request.data)))
        self._diag.count('markers_hidden' if request.data else 'markers_shown')
        self.get_logger().info(f'winder_sim: markers {"hidden" if request.data else "shown"} '
                               f'at t = {self._plant.time:.3f} s')
        response.success = True
        response.message = 'markers hidden' if request.data else 'markers shown'
        return response

    def _on_cmd(self, name: str, msg: Twist) -> None:
        """One Twist on input ``name``: checked and recorded by the mux (applied at the next
        step if the mux selects it).
        """
        lin, ang = msg.linear, msg.angular
        # stamped with the plant's time (the start of the step that will apply it): the mux
        # compares it with the plant's time, so a clock jump cannot make it look fresh
        reason = self._mux.on_twist(name, self._plant.time, (lin.x, lin.y, lin.z),
                                    (ang.x, ang.y, ang.z))
        self._arb_diag.count(f'{name}_received')
        if reason:
            self._arb_diag.count(f'{name}_rejected_{reason}')
            self._warnings.warn(f'reject_{name}', lambda: (
                f'winder_sim: {self._topics[name]} message rejected ({reason}); publishers: '
                f'{", ".join(self._mux.publishers(name)) or "(none seen yet)"}'))

    def _check_publishers(self, name: str) -> None:
        """Read the publishers on input ``name``'s topic from the ROS graph into the mux."""
        infos = self.get_publishers_info_by_topic(self._topics[name])
        publishers = {bytes(i.endpoint_gid).hex():
                      f'{i.node_namespace.rstrip("/")}/{i.node_name}' for i in infos}
        if self._mux.set_publishers(name, publishers):
            self._arb_diag.count(f'{name}_publisher_changes')

    def _arbitrate(self) -> tuple[float, float]:
        """Refresh the publisher counts (every ``publisher_check_period_s`` of wall time),
        decide the command at the plant's time and report a change of the decision.
        """
        wall = self._wall_now()
        if wall >= self._next_check_s:
            self._next_check_s = wall + self._check_period_s
            for spec in self._mux.inputs:
                self._check_publishers(spec.name)
        decision = self._mux.decide(self._plant.time)
        previous = self._decision
        self._decision = decision
        if previous is None or (decision.reason, decision.source) != (previous.reason,
                                                                       previous.source) \
                or (decision.stopped and decision.detail != previous.detail):
            if decision.stopped:
                self._arb_diag.count(f'stops_{decision.reason}')
                if decision.reason in (STOP_CONTENTION, STOP_REJECTED):
                    self.get_logger().warn(f'winder_sim: stopped: {decision.reason}: '
                                           f'{decision.detail}')
            elif previous is not None:
                self.get_logger().info(f'winder_sim: driving on {decision.detail}')
            self._report_arbitration()
            self._arb_diag.publish()
        return decision.v, decision.w

    def _report_arbitration(self) -> None:
        d = self._decision
        if d is None:
            return
        self._arb_diag.set_value('reason', d.reason)
        self._arb_diag.set_value('source', d.source or '')
        for spec in self._mux.inputs:
            self._arb_diag.set_value(f'{spec.name}_publishers',
                                     ', '.join(self._mux.publishers(spec.name)))
        if d.reason == STOP_NONE:
            self._arb_diag.set_status(OK, f'driving on {d.detail}')
        elif d.reason in (STOP_CONTENTION, STOP_REJECTED):
            self._arb_diag.set_status(ERROR, f'stopped: {d.reason}: {d.detail}')
        else:
            self._arb_diag.set_status(WARN, f'stopped: {d.reason}: {d.detail}')

    @shutdown_safe
    def _on_tick(self) -> None:
        if self._publish_clock:
            target = self._plant.time + self._dt
        else:
            target = self._now()
            if target - self._plant.time > 1.0 or target < self._plant.time:
                # clock jump (or a stall of more than a second): re-anchor, do not integrate
                self._diag.count('clock_jumps')
                self._warnings.warn('clock_jump', 'winder_sim: clock jumped; holding the state')
                self._plant = self._reanchor(target)
                return
        if target <= self._plant.time:
            return
        cmd = self._arbitrate()
        applied = self._plant.saturate(*cmd)
        if applied != self._applied:
            self._applied = applied
            out = TwistStamped()
            out.header.stamp = seconds_to_stamp(self._plant.time)
            out.header.frame_id = self._base_frame
            out.twist.linear.x, out.twist.angular.z = applied
            self._pub_applied.publish(out)
        state = self._plant.step(target - self._plant.time, *cmd)
        self._steps += 1
        if self._pub_clock is not None:
            self._pub_clock.publish(ClockMsg(clock=seconds_to_stamp(state.t)))
        self._publish(state)
        if self._steps % self._helix_every == 0:
            self._publish_helix()
            self._update_diagnostics(state)
        if self._pacer is not None:
            self._pace()

    def _reanchor(self, t: float) -> WinderPlant:
        s = self._plant.state
        plant = WinderPlant(limits=self._plant.limits, layout=self._plant.layout,
                            mandrel=self._plant.mandrel,
                            initial=WinderState(t, s.x, s.y, s.z, s.yaw, s.v, s.w),
                            max_substep=self._plant.max_substep)
        return plant

    # ------------------------------------------------------------ output
    def _publish(self, s: WinderState) -> None:
        self._pub_odom.publish(odometry_from_state(
            s.t, self._frame, self._base_frame, x=s.x, y=s.y, z=s.z, yaw=s.yaw, vx=s.vx,
            vy=s.vy, vz=0.0, yaw_rate=s.w))
        if not self._pub_markers.get_subscription_count():
            return  # optional output (the markers follow from the ground truth)
        msg = PoseArray()
        msg.header.stamp = seconds_to_stamp(s.t)
        msg.header.frame_id = self._frame
        q = yaw_to_quaternion(s.yaw)
        for point in self._plant.markers():
            pose = Pose()
            pose.position.x, pose.position.y, pose.position.z = (float(c) for c in point)
            pose.orientation = q
            msg.poses.append(pose)
        self._pub_markers.publish(msg)

    def _publish_helix(self) -> None:
        msg = Path()
        msg.header.stamp = seconds_to_stamp(self._plant.time)
        msg.header.frame_id = self._frame
        for t, point in zip(self._plant.helix_stamps(), self._plant.helix_points()):
            pose = PoseStamped()
            pose.header.stamp = seconds_to_stamp(float(t))
            pose.header.frame_id = self._frame
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = \
                (float(c) for c in point)
            pose.pose.orientation.w = 1.0
            msg.poses.append(pose)
        self._pub_helix.publish(msg)

    def _update_diagnostics(self, s: WinderState) -> None:
        wall = self._wall.now().nanoseconds * 1e-9 - self._wall_start
        sim = s.t - self._plant.initial.t
        self._diag.set_value('sim_time', s.t)
        self._diag.set_value('speed', s.v)
        self._diag.set_value('yaw_rate', s.w)
        self._diag.set_value('real_time_factor', sim / wall if wall > 0 else 0.0)
        self._diag.set_value('time_scale', self._time_scale)
        if self._pacer is not None:
            self._diag.set_value('worst_lag_s', self._pacer.last_worst_s)
        self._diag.set_value('mandrel_rise', self._plant.mandrel_height())
        self._diag.set_value('steps', self._steps)
        self._report_arbitration()
        if self._decision is not None and self._decision.stopped:
            self._diag.set_status(WARN, f'holding zero command: {self._decision.reason}')
        else:
            self._diag.set_status(OK, 'ok')


def main(argv: list[str] | None = None) -> int:
    """Entry point ``winder_sim``."""
    return run_node(WinderSimNode, executable='winder_sim', specs=WINDER_SIM_SPECS, argv=argv,
                    summary='Kinematic filament-winder simulator with ground truth, markers '
                            'and the fibre helix.')


if __name__ == '__main__':
    sys.exit(main())
