from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
import rclpy
from rclpy.context import Context
from visualization_msgs.msg import Marker, MarkerArray

from lsvls_bringup.visualization_node import STATE_COLOURS, VisualizationNode
from lsvls_ros.conversions import seconds_to_stamp
from lsvls_ros.qos import LATCHED_QOS


def test_marker_array_colours_follow_the_awake_set_and_path_grows():
    context = Context()
    rclpy.init(context=context)
    try:
        node = VisualizationNode(context=context)
        active = DiagnosticArray(status=[DiagnosticStatus(values=[
            KeyValue(key='awake', value='3,4'), KeyValue(key='camera_01', value='asleep'),
            KeyValue(key='camera_03', value='awake'), KeyValue(key='camera_05', value='failed'),
            KeyValue(key='camera_99', value='awake'), KeyValue(key='camera_02', value='bogus')])])
        node._on_active(active)
        markers = node.build().markers
        footprints = {m.id: m for m in markers if m.ns == 'footprints'}
        assert len(footprints) == 16
        assert footprints[1].color == STATE_COLOURS['asleep']
        assert footprints[3].color == STATE_COLOURS['awake']
        assert footprints[5].color == STATE_COLOURS['failed']
        assert footprints[2].color == STATE_COLOURS['awake']  # bogus value ignored
        assert all(len(m.points) == 5 for m in footprints.values())
        assert any(m.ns == 'route' and m.type == Marker.LINE_STRIP for m in markers)
        for i in range(30):
            odom = Odometry()
            odom.header.frame_id = 'map'
            odom.header.stamp = seconds_to_stamp(100.0 + 0.05 * i)
            node._on_odom(odom)
        assert len(node.path.poses) == 15  # one sample per 0.1 s
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_inputs_are_read_only_while_a_viewer_subscribes():
    context = Context()
    rclpy.init(context=context)
    try:
        node = VisualizationNode(context=context)
        node._publish()
        assert node._published and node._inputs == []   # published once, reads nothing
        viewer = rclpy.create_node('viewer', context=context)
        viewer.create_subscription(MarkerArray, '/lsvls/visualization', lambda m: None,
                                   LATCHED_QOS)
        assert node.watched()
        node._publish()
        assert [sub.topic for sub, _ in node._inputs] == [
            '/winder/odom', '/camera_scheduler/active', '/winder/markers']
        viewer.destroy_node()
        assert not node.watched()
        node._publish()
        assert node._inputs == [] and node._reader.subscriptions == []
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
