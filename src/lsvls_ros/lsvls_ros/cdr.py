"""Decoding a camera frame (geometry_msgs/PolygonStamped) straight from its CDR bytes.

A subscription with ``raw=True`` hands over the serialized message; this reads the stamp,
the frame_id and the points with ``struct`` and one ``numpy.frombuffer`` instead of the
Python objects rclpy builds for every ``Point32`` (about 10 times faster for a frame of
four blobs, and a flood of 50-point messages costs no more than its bytes). numpy only,
no rclpy.

Layout (XCDR1, ``rmw_fastrtps``): a 4-byte encapsulation header (``00 01`` little endian,
``00 00`` big endian), then ``int32 sec``, ``uint32 nanosec``, the frame_id as ``uint32``
length (with its NUL) and bytes, padding to 4, ``uint32`` point count and ``count x 3``
``float32`` (x, y, z) — for a blob u, v (px) and size.
"""

from __future__ import annotations

import struct

import numpy as np

_LE = struct.Struct('<iII')
_BE = struct.Struct('>iII')
_COUNT_LE = struct.Struct('<I')
_COUNT_BE = struct.Struct('>I')
#: Points of a camera frame beyond which the nodes do not decode it (a Wiimote reports at
#: most 4 blobs; the cores count 5 up to this as too many blobs).
MAX_FRAME_POINTS = 64
#: Largest frame_id accepted, bytes (a camera's is ``camera_NN_optical``).
MAX_FRAME_ID = 256


class CdrError(ValueError):
    """The bytes are not a well-formed serialized PolygonStamped."""


def decode_polygon_stamped(data: bytes, max_points: int = 1 << 16
                           ) -> tuple[float, str, np.ndarray]:
    """(stamp s, frame_id, (K, 3) float64 rows x, y, z) of a serialized PolygonStamped.

    Raises CdrError for a truncated or malformed message, more than ``max_points`` points,
    or a frame_id that is not UTF-8. Values are not checked (NaN passes through).
    """
    n = len(data)
    if n < 4 + 12:
        raise CdrError(f'polygon: {n} bytes, too short')
    kind = data[1]
    if data[0] != 0 or kind not in (0, 1):
        raise CdrError(f'polygon: unknown encapsulation {bytes(data[:2]).hex()}')
    little = kind == 1
    sec, nanosec, length = (_LE if little else _BE).unpack_from(data, 4)
    if length < 1 or length > MAX_FRAME_ID:
        raise CdrError(f'polygon: frame_id length {length}')
    end = 16 + length
    if end > n or data[end - 1] != 0:
        raise CdrError('polygon: frame_id truncated or not terminated')
    try:
        frame_id = bytes(data[16:end - 1]).decode('utf-8')
    except UnicodeDecodeError as exc:
        raise CdrError('polygon: frame_id is not UTF-8') from exc
    pos = 4 + ((end - 4 + 3) & ~3)          # align to 4 from the payload's start
    if pos + 4 > n:
        raise CdrError('polygon: point count truncated')
    (count,) = (_COUNT_LE if little else _COUNT_BE).unpack_from(data, pos)
    if count > max_points:
        raise CdrError(f'polygon: {count} points (at most {max_points})')
    pos += 4
    if pos + 12 * count > n:
        raise CdrError(f'polygon: {count} points truncated')
    points = np.frombuffer(data, dtype='<f4' if little else '>f4', count=3 * count,
                           offset=pos).reshape(count, 3).astype(float)
    return sec + nanosec * 1e-9, frame_id, points
