"""How the default rig is laid out, and how well a rig covers the route.

The default rig (``design_ring_rig``) follows the paper's section 3.1: 16
cameras in two rings of 8 round the mandrel centre, directly above the circular
route. Cameras 2k-1 (inner ring, radius R - d) and 2k (outer ring, R + d) share
the azimuth ``phi_k = azimuth_offset + (k - 1) * 360/8`` and both look at the
route point at that azimuth, with the image's long (45 deg) axis along the
route. The pair's baseline 2d gives the stereo depth; the height sets the
footprint length along the route and so the on-time of a pair.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from lsvls_core.camera import focal_lengths_from_fov, PinholeCamera, rotation_look_at
from lsvls_core.markers import MarkerLayout
from lsvls_core.rig import Site
from lsvls_core.route import CircularRoute


def design_ring_rig(route: CircularRoute, markers: MarkerLayout, *, azimuth_count: int = 8,
                    camera_height: float = 3.2, radial_offset: float = 0.45,
                    azimuth_offset: float = math.radians(22.5)) -> Site:
    """Two rings of ``azimuth_count`` cameras, paired by azimuth, looking at the route.

    ``camera_height`` is measured above the marker plane (m); ``radial_offset`` is
    d, half the pair baseline (m).
    """
    fx, fy = focal_lengths_from_fov(1024, 768, math.radians(45.0), math.radians(30.0))
    cameras = []
    for k in range(azimuth_count):
        phi = azimuth_offset + 2.0 * math.pi * k / azimuth_count
        radial = np.array([math.cos(phi), math.sin(phi), 0.0])
        tangent = np.array([-math.sin(phi), math.cos(phi), 0.0])
        centre = np.array([route.centre_x, route.centre_y, route.height])
        target = centre + route.radius * radial
        for ring, sign in enumerate((-1.0, 1.0)):
            position = target + sign * radial_offset * radial + [0.0, 0.0, camera_height]
            rotation = rotation_look_at(position, target, tangent)
            cameras.append(PinholeCamera(camera_id=2 * k + ring + 1, position=position,
                                         rotation=rotation, fx=fx, fy=fy))
    return Site(cameras=tuple(cameras), markers=markers, route=route)


@dataclass(frozen=True)
class Coverage:
    """Coverage of the route by a rig, sampled along one lap.

    Attributes
    ----------
    times : (N,) s since the lap start
    seeing : (N, C) bool, camera c sees all three markers at sample n
    camera_ids : (C,) ids matching the columns of ``seeing``
    """

    times: np.ndarray
    seeing: np.ndarray
    camera_ids: tuple[int, ...]

    @property
    def min_cameras(self) -> int:
        """Fewest cameras that see all three markers at any sample."""
        return int(self.seeing.sum(axis=1).min())

    def on_intervals(self, camera_id: int) -> list[tuple[float, float]]:
        """Time intervals (s) during which ``camera_id`` sees all three markers."""
        col = self.seeing[:, self.camera_ids.index(camera_id)]
        dt = self.times[1] - self.times[0]
        padded = np.concatenate([[False], col, [False]])
        edges = np.flatnonzero(np.diff(padded.astype(int)))
        return [(self.times[a], self.times[b - 1] + dt)
                for a, b in zip(edges[::2], edges[1::2])]

    def pair_on_time(self, first_id: int) -> float:
        """Seconds per lap during which both cameras of the pair see all markers."""
        i = self.camera_ids.index(first_id)
        both = self.seeing[:, i] & self.seeing[:, i + 1]
        return float(both.sum() * (self.times[1] - self.times[0]))

    def pair_overlap(self, first_id: int, next_first_id: int) -> float:
        """Seconds per lap during which both pairs see all markers with both cameras."""
        i = self.camera_ids.index(first_id)
        j = self.camera_ids.index(next_first_id)
        both = (self.seeing[:, i] & self.seeing[:, i + 1]
                & self.seeing[:, j] & self.seeing[:, j + 1])
        return float(both.sum() * (self.times[1] - self.times[0]))


def route_coverage(site: Site, *, samples: int = 3588, margin_px: float = 10.0) -> Coverage:
    """Which cameras see all three markers of a winder driving the route, over one lap.

    ``margin_px`` is the border a marker must keep from the image edge.
    """
    route = site.route
    times = np.linspace(0.0, route.lap_period, samples, endpoint=False)
    seeing = np.zeros((samples, len(site.cameras)), dtype=bool)
    for n, t in enumerate(times):
        x, y, z, theta = route.state_at(t)[:4]
        points = site.markers.world_points(x, y, z, theta)
        for c, cam in enumerate(site.cameras):
            seeing[n, c] = bool(cam.sees(points, margin_px).all())
    return Coverage(times=times, seeing=seeing, camera_ids=site.camera_ids)
