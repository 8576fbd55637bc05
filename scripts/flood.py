"""A misbehaving publisher: malformed blob messages on the cameras' topics at a fixed rate.

    python scripts/flood.py [--rate 2000] [--seconds 20] [--cameras 16]

Publishes on ``/camera_NN/blobs`` (NN = 1 .. ``--cameras``, in turn), SENSOR QoS, one of
five kinds in turn: NaN pixels, an unknown camera id in the frame_id (``camera_77_optical``),
more blobs than a Wiimote reports (50), a stamp 100 s in the future, pixels far outside
the image. Every message is something the graph must count and drop (issue 16, item 2):
none of them carries a plausible frame of the camera it names. Paced by the wall clock in
batches every 10 ms; prints how many it sent. Runs on the environment's ROS_DOMAIN_ID.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def malformed(kind: int, cid: int, now_s: float):
    """(stamp s, frame_id, blobs (K, 3)) of message kind ``kind`` (0 .. 4) for camera cid."""
    frame = f'camera_{cid:02d}_optical'
    if kind == 0:
        return now_s, frame, np.full((3, 3), np.nan)
    if kind == 1:
        return now_s, 'camera_77_optical', np.array([[500.0, 400.0, 3.0]] * 3)
    if kind == 2:
        return now_s, frame, np.tile([[500.0, 400.0, 3.0]], (50, 1))
    if kind == 3:
        return now_s + 100.0, frame, np.array([[500.0, 400.0, 3.0]] * 3)
    return now_s, frame, np.array([[1e6, -1e6, 3.0]] * 3)


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rate', type=float, default=2000.0, help='messages per second')
    parser.add_argument('--seconds', type=float, default=20.0)
    parser.add_argument('--cameras', type=int, default=16)
    args = parser.parse_args(argv)
    from geometry_msgs.msg import PolygonStamped
    import rclpy

    from lsvls_ros.conversions import blobs_to_polygon
    from lsvls_ros.qos import SENSOR_QOS

    rclpy.init()
    node = rclpy.create_node('lsvls_flood', enable_rosout=False,
                             start_parameter_services=False)
    pubs = [node.create_publisher(PolygonStamped, f'/camera_{cid:02d}/blobs', SENSOR_QOS)
            for cid in range(1, args.cameras + 1)]
    time.sleep(1.0)   # discovery
    period = 0.01
    sent = 0
    start = time.monotonic()
    while True:
        elapsed = time.monotonic() - start
        if elapsed >= args.seconds:
            break
        due = min(args.seconds, elapsed + period) * args.rate
        now_s = time.time()
        while sent < due:
            cid = sent % args.cameras + 1
            pubs[cid - 1].publish(blobs_to_polygon(*malformed(sent // args.cameras % 5, cid,
                                                              now_s)))
            sent += 1
        time.sleep(max(0.0, start + (int(elapsed / period) + 1) * period - time.monotonic()))
    spent = time.monotonic() - start
    print(f'flood: {sent} malformed messages in {spent:.1f} s ({sent / spent:.0f} per s)',
          flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
