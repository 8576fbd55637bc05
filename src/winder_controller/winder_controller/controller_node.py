"""winder_controller: drives the winder along the designated route from /winder/odom.

Subscribes ``/winder/odom`` (nav_msgs/Odometry, RELIABLE; the estimator's output,
never the ground truth); publishes ``/winder/cmd_vel`` (geometry_msgs/Twist,
RELIABLE) at ``control_rate`` and ``/winder/control_signals``
(std_msgs/Float64MultiArray, RELIABLE, one row in the order of
``controller_core.SIGNAL_FIELDS``, named in ``layout.dim[0].label``); serves
``~/enable_winding`` (std_srvs/SetBool). The law, limits and watchdog live in
the ROS-free ``controller_core``.
"""

from __future__ import annotations

from collections import deque
import dataclasses
import math
import sys

from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import SetBool

from lsvls_ros.conversions import pose_covariance_6x6, state_from_odometry
from lsvls_ros.diagnostics import (
    DiagnosticsReporter,
    ERROR,
    OK,
    ThrottledWarnings,
    TopicDrops,
    WARN,
)
from lsvls_ros.params import declare_parameters, ParameterError
from lsvls_ros.polled import PolledReader
from lsvls_ros.qos import RELIABLE_QOS
from lsvls_ros.runner import run_node
from lsvls_ros.site import load_rig_parameter
from winder_controller.control_law import CommandLimits, ControlGains, Mode
from winder_controller.controller_core import CoreOutput, SIGNAL_FIELDS, WinderControllerCore
from winder_controller.params import CONTROLLER_SPECS
from winder_controller.ros_util import shutdown_safe
from winder_controller.watchdog import OdometryWatchdog

NODE_NAME = 'winder_controller'




class WinderControllerNode(Node):
    """Thin wrapper: parameters, messages and the service around ``WinderControllerCore``."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        p = declare_parameters(self, CONTROLLER_SPECS)
        site = load_rig_parameter(p['rig_file'])
        route = site.route
        try:
            if p['route_radius_m'] > 0.0:
                route = dataclasses.replace(route, radius=p['route_radius_m'])
            if p['lap_period_s'] > 0.0:
                route = dataclasses.replace(route, lap_period=p['lap_period_s'])
            self._core = WinderControllerCore(
                route, ControlGains(p['field_gain'], p['heading_gain']),
                CommandLimits(p['max_speed_mps'], p['max_acceleration_mps2'],
                              p['max_yaw_rate_rad_s'],
                              p['max_yaw_acceleration_rad_s2'], p['wheelbase_m'],
                              p['max_steering_angle_rad']),
                OdometryWatchdog(p['odom_timeout_s'], p['max_position_variance_m2'],
                                 p['odom_future_tolerance_s']),
                enabled=p['autostart'], predict=p['predict_latency'],
                approach_speed=p['approach_speed_mps'] or None,
                follow_tolerance=p['follow_tolerance_m'])
        except ValueError as exc:
            raise ParameterError(f'node {NODE_NAME!r}: {exc}') from exc
        self._route = route
        self._pub_cmd = self.create_publisher(Twist, '/winder/cmd_vel', RELIABLE_QOS)
        self._pub_signals = self.create_publisher(Float64MultiArray, '/winder/control_signals',
                                                  RELIABLE_QOS)
        # read at each tick (lsvls_ros.polled): the tick acts on the newest odometry anyway
        self._reader = PolledReader(self)
        self._odom = self._reader.subscribe(Odometry, '/winder/odom', RELIABLE_QOS)
        self.create_service(SetBool, '~/enable_winding', self._on_enable)
        self._diag = DiagnosticsReporter(self, 'route following', hardware_id='winder')
        #: refused odometry, reported with the publishers of /winder/odom
        self._topic_drops = TopicDrops(self, self._diag)
        self._warnings = ThrottledWarnings(self)
        self._layout_label = ','.join(SIGNAL_FIELDS)
        window = max(2, round(route.lap_period * p['control_rate_hz']))
        self._errors: deque[float] = deque(maxlen=window)
        self._last_reason = ''
        self._last: CoreOutput | None = None
        self._timer = self.create_timer(1.0 / p['control_rate_hz'], self._on_tick)
        self._diag_timer = self.create_timer(1.0, self._update_diagnostics)
        self.get_logger().info(
            f'winder_controller: route R={route.radius:.3f} m about ({route.centre_x:.3f}, '
            f'{route.centre_y:.3f}), lap {route.lap_period:.3f} s, speed {route.speed:.4f} m/s'
            f', {"winding" if p["autostart"] else "waiting for enable_winding"}')

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_odom(self, msg: Odometry, now: float) -> None:
        """One odometry message, received at ``now`` (s, node clock)."""
        s = state_from_odometry(msg)
        cov = pose_covariance_6x6(msg)
        variance = float(max(cov[0, 0], cov[1, 1]))
        self._diag.count('odom_received')
        if not self._core.on_odometry(s['t'], s['x'], s['y'], s['yaw'], s['v_forward'],
                                      s['yaw_rate'], variance, now):
            self._diag.count('odom_not_good')
            self._topic_drops.add('odom', '/winder/odom')
            reason = self._core.watchdog.check(now).reason or 'non-finite odometry'
            self._warnings.warn('refused', lambda: f'winder_controller: odometry refused: '
                                f'{reason}', 2.0)

    def _on_enable(self, request: SetBool.Request, response: SetBool.Response
                   ) -> SetBool.Response:
        self._core.set_enabled(request.data)
        response.success = True
        response.message = 'winding started' if request.data else 'winding stopping'
        self.get_logger().info(f'winder_controller: {response.message}')
        return response

    @shutdown_safe
    def _on_tick(self) -> None:
        now = self._now()
        for got in self._odom.take():
            self._on_odom(got.msg, now - got.age_s)
        out = self._core.tick(now)
        self._last = out
        cmd = Twist()
        cmd.linear.x = float(out.control.v)
        cmd.angular.z = float(out.control.w)
        self._pub_cmd.publish(cmd)
        sig = Float64MultiArray()
        sig.layout.dim = [MultiArrayDimension(label=self._layout_label, size=len(SIGNAL_FIELDS),
                                              stride=len(SIGNAL_FIELDS))]
        sig.data = [float(v) for v in out.signal_array()]
        self._pub_signals.publish(sig)
        if out.control.mode == Mode.FOLLOW and out.control.errors is not None:
            self._errors.append(out.control.errors.cross_track)
        # once per kind of reason ('odometry stale: 0.21 s old ...' changes every tick)
        if out.watchdog.reason.partition(':')[0] != self._last_reason.partition(':')[0]:
            if out.watchdog.ok:
                self.get_logger().info('winder_controller: odometry good: steering')
            else:
                self.get_logger().warn(f'winder_controller: zero command: '
                                       f'{out.watchdog.reason}')
            self._last_reason = out.watchdog.reason

    @shutdown_safe
    def _update_diagnostics(self) -> None:
        out = self._last
        if out is None:
            return
        d = self._diag
        d.set_value('mode', out.control.mode.name)
        d.set_value('winding_enabled', self._core.enabled)
        d.set_value('watchdog_ok', out.watchdog.ok)
        d.set_value('watchdog_trips', self._core.watchdog.trips)
        d.set_value('odom_age', out.watchdog.age if math.isfinite(out.watchdog.age) else -1.0)
        d.set_value('cmd_v', out.control.v)
        d.set_value('cmd_w', out.control.w)
        d.set_value('steering_angle', out.control.signals.steering_angle)
        if out.control.errors is not None:
            d.set_value('cross_track_error', out.control.errors.cross_track)
            d.set_value('heading_error', out.control.errors.heading)
        if self._errors:
            rms = math.sqrt(sum(e * e for e in self._errors) / len(self._errors))
            d.set_value('cross_track_rms_last_lap', rms)
        if not out.watchdog.ok:
            d.set_status(ERROR, f'stopped: {out.watchdog.reason}')
        elif out.control.mode == Mode.APPROACH:
            d.set_status(WARN, 'driving onto the route')
        else:
            d.set_status(OK, out.control.mode.name.lower())
        refused = self._topic_drops.report()
        if refused and d.level == OK:
            d.set_status(WARN, 'odometry refused in the last period: ' + '; '.join(refused))

    def destroy_node(self) -> None:
        """Send one zero command before going away."""
        try:
            self._pub_cmd.publish(Twist())
        except Exception:  # noqa: BLE001 - the context may already be shut down
            pass
        self._reader.destroy()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    """Entry point ``winder_controller``."""
    return run_node(WinderControllerNode, executable='winder_controller', specs=CONTROLLER_SPECS,
                    argv=argv, summary='Route-following controller of the filament winder '
                                       '(reads /winder/odom, writes /winder/cmd_vel).')


if __name__ == '__main__':
    sys.exit(main())
