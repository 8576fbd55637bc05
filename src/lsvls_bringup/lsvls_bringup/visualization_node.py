"""RViz / Foxglove view of the system: cameras, footprints by awake state, route, markers, path.

Publishes ``/lsvls/visualization`` (visualization_msgs/MarkerArray, 2 Hz): one arrow per
camera (its optical axis), its footprint on the marker plane (green when awake, grey
when asleep, red when failed), the designated route, and the three triangulated IR
markers; and ``/winder/path`` (nav_msgs/Path) of the estimated positions (10 Hz samples,
the last ``path_length`` of them). Everything in the world frame ``map``. Its inputs
(``/winder/odom``, ``/winder/markers``, ``/camera_scheduler/active``) are read in batches
before each publish (``lsvls_ros.polled``), and only while something subscribes to one of
its outputs: with no viewer the node publishes the MarkerArray once (latched) and then
costs nothing; the path starts when the first viewer joins.
"""

from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point, PoseStamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from lsvls_bringup.node_params import VISUALIZATION_SPECS
from lsvls_ros.conversions import stamp_to_seconds
from lsvls_ros.params import declare_parameters
from lsvls_ros.polled import PolledReader
from lsvls_ros.qos import LATCHED_QOS, RELIABLE_QOS
from lsvls_ros.runner import run_node
from lsvls_ros.site import load_rig_parameter

#: Odometry and marker messages kept between two publishes (100 Hz for 2 s).
INPUT_QUEUE_DEPTH = 200

STATE_COLOURS = {'awake': ColorRGBA(r=0.1, g=0.8, b=0.2, a=0.9),
                 'asleep': ColorRGBA(r=0.5, g=0.5, b=0.5, a=0.5),
                 'failed': ColorRGBA(r=0.9, g=0.1, b=0.1, a=0.9)}


class VisualizationNode(Node):
    """Builds the MarkerArray and the Path from the graph's topics."""

    def __init__(self, **kwargs) -> None:
        super().__init__('lsvls_visualization', **kwargs)
        self.params = declare_parameters(self, VISUALIZATION_SPECS)
        self.site = load_rig_parameter(self.params['rig_file'])
        self.states = {cam.camera_id: 'awake' for cam in self.site.cameras}
        self.markers: list[Point] = []
        self.path = Path()
        self.path.header.frame_id = self.site.frame_id
        self._last_path_t = -1e18
        self.viz_pub = self.create_publisher(MarkerArray, '/lsvls/visualization', LATCHED_QOS)
        self.path_pub = self.create_publisher(Path, '/winder/path', RELIABLE_QOS)
        # read in batches before each publish (lsvls_ros.polled): the display changes at
        # publish_rate_hz, so the inputs cost one wake-up per publish, not one per message
        self._reader = PolledReader(self)
        self._inputs: list = []
        self._published = False
        self.create_timer(1.0 / self.params['publish_rate_hz'], self._publish)

    def watched(self) -> bool:
        """Whether anything subscribes to /lsvls/visualization or /winder/path."""
        return self.viz_pub.get_subscription_count() + self.path_pub.get_subscription_count() > 0

    def set_reading(self, on: bool) -> None:
        """Subscribe to the inputs (``on``) or drop those subscriptions."""
        if on and not self._inputs:
            depth = QoSProfile(depth=INPUT_QUEUE_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
            self._inputs = [
                (self._reader.subscribe(Odometry, '/winder/odom', depth), self._on_odom),
                (self._reader.subscribe(DiagnosticArray, '/camera_scheduler/active',
                                        LATCHED_QOS), self._on_active),
                (self._reader.subscribe(PointCloud2, '/winder/markers', depth),
                 self._on_markers),
            ]
        elif not on and self._inputs:
            for sub, _ in self._inputs:
                self._reader.unsubscribe(sub)
            self._inputs = []

    def read_inputs(self) -> None:
        """Apply every input message received since the last call, oldest first."""
        for sub, handler in self._inputs:
            for got in sub.take():
                handler(got.msg)

    def destroy_node(self) -> None:
        """Destroy the polled subscriptions' node, then this one."""
        self._reader.destroy()
        super().destroy_node()

    def _on_odom(self, msg: Odometry) -> None:
        t = stamp_to_seconds(msg.header.stamp)
        if t - self._last_path_t < self.params['path_period_s'] - 1e-6:
            return
        self._last_path_t = t
        pose = PoseStamped(header=msg.header, pose=msg.pose.pose)
        self.path.poses.append(pose)
        del self.path.poses[:-self.params['path_length']]
        self.path.header.stamp = msg.header.stamp

    def _on_active(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            for kv in status.values:
                if kv.key.startswith('camera_') and kv.key[7:].isdigit():
                    cid = int(kv.key[7:])
                    if cid in self.states and kv.value in STATE_COLOURS:
                        self.states[cid] = kv.value

    def _on_markers(self, msg: PointCloud2) -> None:
        from triangulation.conversions import cloud_to_markers
        try:
            _, markers, _, _ = cloud_to_markers(msg)
        except ValueError:
            return
        self.markers = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in markers]

    def _marker(self, ns: str, mid: int, kind: int) -> Marker:
        m = Marker()
        m.header.frame_id = self.site.frame_id
        m.header.stamp = self.get_clock().now().to_msg()
        m.ns, m.id, m.type, m.action = ns, mid, kind, Marker.ADD
        m.pose.orientation.w = 1.0
        return m

    def build(self) -> MarkerArray:
        """The current MarkerArray."""
        out = MarkerArray()
        z = self.site.route.height
        for cam in self.site.cameras:
            colour = STATE_COLOURS[self.states[cam.camera_id]]
            fp = self._marker('footprints', cam.camera_id, Marker.LINE_STRIP)
            corners = cam.footprint(z)
            fp.points = [Point(x=float(c[0]), y=float(c[1]), z=z)
                         for c in list(corners) + [corners[0]]]
            fp.scale.x = 0.01
            fp.color = colour
            axis = self._marker('cameras', cam.camera_id, Marker.ARROW)
            tip = cam.position + 0.4 * cam.rotation[:, 2]
            axis.points = [Point(x=float(v[0]), y=float(v[1]), z=float(v[2]))
                           for v in (cam.position, tip)]
            axis.scale.x, axis.scale.y, axis.scale.z = 0.03, 0.06, 0.08
            axis.color = colour
            label = self._marker('camera_ids', cam.camera_id, Marker.TEXT_VIEW_FACING)
            label.pose.position = Point(x=float(cam.position[0]), y=float(cam.position[1]),
                                        z=float(cam.position[2]) + 0.15)
            label.text = str(cam.camera_id)
            label.scale.z = 0.15
            label.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
            out.markers += [fp, axis, label]
        route = self._marker('route', 0, Marker.LINE_STRIP)
        pts = self.site.route.sample(180)
        route.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
                        for p in list(pts) + [pts[0]]]
        route.scale.x = 0.02
        route.color = ColorRGBA(r=0.2, g=0.4, b=1.0, a=0.8)
        out.markers.append(route)
        if self.markers:
            spheres = self._marker('ir_markers', 0, Marker.SPHERE_LIST)
            spheres.points = list(self.markers)
            spheres.scale.x = spheres.scale.y = spheres.scale.z = 0.06
            spheres.color = ColorRGBA(r=1.0, g=0.6, b=0.0, a=1.0)
            out.markers.append(spheres)
        return out

    def _publish(self) -> None:
        watched = self.watched()
        self.set_reading(watched)
        if not watched and self._published:
            return
        self.read_inputs()
        self._published = True
        self.viz_pub.publish(self.build())
        if self.path.poses:
            self.path_pub.publish(self.path)


def main(argv: list[str] | None = None) -> int:
    """Entry point: ``python -m lsvls_bringup.visualization_node``."""
    return run_node(VisualizationNode, executable='visualization',
                    summary=__doc__.splitlines()[0], specs=VISUALIZATION_SPECS, argv=argv)


if __name__ == '__main__':
    sys.exit(main())
