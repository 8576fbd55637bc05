"""quaternion_to_yaw and stamp_to_seconds on duck-typed objects and on ROS messages."""

import math
from types import SimpleNamespace

from hypothesis import given
from hypothesis import strategies as st

from lsvls_core.markers import quaternion_to_yaw
from lsvls_core.stamps import stamp_to_seconds


@given(st.floats(-math.pi, math.pi, exclude_min=True))
def test_yaw_of_a_rotation_about_z(yaw):
    q = SimpleNamespace(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))
    assert math.isclose(quaternion_to_yaw(q), yaw, abs_tol=1e-12)


def test_stamp_to_seconds_duck_typed():
    assert stamp_to_seconds(SimpleNamespace(sec=12, nanosec=500_000_000)) == 12.5


def test_ros_conversions_use_the_core_definitions():
    from lsvls_ros import conversions

    assert conversions.quaternion_to_yaw is quaternion_to_yaw
    assert conversions.stamp_to_seconds is stamp_to_seconds
    stamp = conversions.seconds_to_stamp(3.25)
    assert stamp_to_seconds(stamp) == 3.25
    assert math.isclose(quaternion_to_yaw(conversions.yaw_to_quaternion(-2.0)), -2.0)
