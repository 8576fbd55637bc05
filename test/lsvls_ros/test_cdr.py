"""The raw CDR decoder of camera frames against rclpy's own (de)serialisation."""

from __future__ import annotations

from geometry_msgs.msg import Point32, PolygonStamped
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from rclpy.serialization import serialize_message

from lsvls_ros.cdr import CdrError, decode_polygon_stamped
from lsvls_ros.conversions import polygon_to_blobs

F32 = st.floats(width=32, allow_nan=True, allow_infinity=True)


def message(sec: int, nanosec: int, frame_id: str, points: list) -> PolygonStamped:
    msg = PolygonStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    msg.header.frame_id = frame_id
    msg.polygon.points = [Point32(x=x, y=y, z=z) for x, y, z in points]
    return msg


@settings(max_examples=300, deadline=None)
@given(st.integers(-2**31, 2**31 - 1), st.integers(0, 999_999_999),
       st.text(st.characters(blacklist_characters='\x00'), max_size=40),
       st.lists(st.tuples(F32, F32, F32), max_size=60))
def test_the_decoder_reads_what_rclpy_writes(sec, nanosec, frame_id, points):
    msg = message(sec, nanosec, frame_id, points)
    stamp, fid, blobs = decode_polygon_stamped(serialize_message(msg))
    ref_stamp, ref_fid, ref_blobs = polygon_to_blobs(msg)
    assert stamp == ref_stamp and fid == ref_fid
    assert blobs.shape == ref_blobs.shape
    assert np.array_equal(blobs, ref_blobs, equal_nan=True)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=200))
def test_garbage_is_a_clear_error_or_a_frame(data):
    try:
        stamp, fid, blobs = decode_polygon_stamped(data)
    except CdrError:
        return
    assert isinstance(stamp, float) and isinstance(fid, str)
    assert blobs.ndim == 2 and blobs.shape[1] == 3


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(F32, F32, F32), min_size=1, max_size=10), st.data())
def test_every_truncation_is_refused(points, data):
    raw = serialize_message(message(5, 6, 'camera_03_optical', points))
    cut = data.draw(st.integers(0, len(raw) - 1))
    if cut >= len(raw) - 3 and len(raw) % 4 == 0:   # CDR end padding carries nothing
        return
    with pytest.raises(CdrError):
        decode_polygon_stamped(raw[:cut])


def test_too_many_points_are_refused():
    raw = serialize_message(message(1, 2, 'camera_01_optical', [(1.0, 2.0, 3.0)] * 20))
    assert decode_polygon_stamped(raw, max_points=20)[2].shape == (20, 3)
    with pytest.raises(CdrError, match='20 points'):
        decode_polygon_stamped(raw, max_points=19)
