"""The paper's theta-sector table (section 3.2), derived from the rig geometry.

theta is the azimuth of P about the route centre (the angle between the world x
axis and OP, paper Fig. 3b), radians in [0, 2 pi). The table is a sorted list
of sectors [theta_k, theta_{k+1}); each lists the cameras that "work" while P is
in it. It is built from the route coverage (``lsvls_core.rig_design.route_coverage``,
computed here vectorised by ``fast_route_coverage`` with the same result): a camera
works over the route azimuths at which it sees all three markers at least
``margin_px`` inside its image (the on-intervals of one lap converted to
azimuth with phi = start_azimuth + 2 pi t / lap_period). Sector boundaries are
the union of all the cameras' entry and exit azimuths, so no threshold is typed
in; changing ``params/rig.yaml`` changes the table.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass
import math

import numpy as np

from camera_scheduler.visibility import FootprintModel
from lsvls_core.rig import Site
from lsvls_core.rig_design import Coverage

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class Sector:
    """Cameras working while theta is in [start, end) (radians, 0 <= start < end <= 2 pi)."""

    start: float
    end: float
    cameras: tuple[int, ...]


@dataclass(frozen=True)
class SectorTable:
    """Sorted sectors covering [0, 2 pi) and the per-camera azimuth intervals they come from.

    Attributes
    ----------
    sectors : tuple of Sector, contiguous, sorted by ``start``
    intervals : {camera_id: ((start, end), ...)}, radians in [0, 2 pi), ``end`` may be
        < ``start`` for an interval that wraps through 0
    margin_px : float, the image border used to derive the table
    """

    sectors: tuple[Sector, ...]
    intervals: dict[int, tuple[tuple[float, float], ...]]
    margin_px: float

    def cameras_at(self, theta: float) -> tuple[int, ...]:
        """Cameras working at azimuth ``theta`` (rad, any value; wrapped to [0, 2 pi))."""
        theta = float(np.mod(theta, TWO_PI))
        starts = [s.start for s in self.sectors]
        k = max(bisect_right(starts, theta) - 1, 0)
        return self.sectors[k].cameras

    def format(self) -> str:
        """The table as text, one sector per line, as the paper's listing."""
        lines = [f'theta-sector table ({len(self.sectors)} sectors, markers >= '
                 f'{self.margin_px:g} px inside the image):']
        for k, sec in enumerate(self.sectors):
            cams = ','.join(f'c{c}' for c in sec.cameras) or '(none)'
            lines.append(f'  theta{k:<2d} {math.degrees(sec.start):7.2f} deg <= theta < '
                         f'{math.degrees(sec.end):7.2f} deg: {cams} working, the other sleeping')
        return '\n'.join(lines)


def _azimuth_intervals(times: list[tuple[float, float]], lap: float, start_azimuth: float
                       ) -> list[tuple[float, float]]:
    """Time intervals of one lap -> azimuth intervals, merging the one split at the lap start."""
    out = [(float(np.mod(start_azimuth + TWO_PI * a / lap, TWO_PI)),
            float(np.mod(start_azimuth + TWO_PI * b / lap, TWO_PI))) for a, b in times]
    # An interval running through t = 0 appears as (0, b) and (a, lap): join them.
    if len(times) >= 2 and times[0][0] <= 1e-9 and abs(times[-1][1] - lap) <= 1e-6:
        out = [(out[-1][0], out[0][1])] + out[1:-1]
    return out


def _contains(interval: tuple[float, float], theta: float) -> bool:
    a, b = interval
    if a <= b:
        return a <= theta < b
    return theta >= a or theta < b


def fast_route_coverage(site: Site, *, samples: int = 3588, margin_px: float = 10.0
                        ) -> Coverage:
    """Same result as ``lsvls_core.rig_design.route_coverage``, vectorised (~100x faster).

    A camera sees the winder at a sample when all three markers are >= ``margin_px``
    inside its image (``FootprintModel.clearance``, equal to ``PinholeCamera.sees``).
    """
    route = site.route
    times = np.linspace(0.0, route.lap_period, samples, endpoint=False)
    poses = np.array([route.state_at(t)[:4] for t in times])
    model = FootprintModel(site)
    seeing = np.concatenate([model.clearance(chunk) >= margin_px
                             for chunk in np.array_split(poses, max(samples // 512, 1))])
    return Coverage(times=times, seeing=seeing, camera_ids=site.camera_ids)


def derive_sector_table(site: Site, *, margin_px: float = 10.0, samples: int = 3588
                        ) -> SectorTable:
    """Build the theta-sector table of ``site`` (see module doc).

    ``samples`` per lap sets the resolution: 2 pi / samples rad (0.1 deg for 3588).
    """
    route = site.route
    cov = fast_route_coverage(site, samples=samples, margin_px=margin_px)
    intervals = {cid: tuple(_azimuth_intervals(cov.on_intervals(cid), route.lap_period,
                                               route.start_azimuth))
                 for cid in site.camera_ids}
    edges = sorted({0.0} | {e for ivs in intervals.values() for iv in ivs for e in iv
                            if 0.0 < e < TWO_PI})
    bounds = edges + [TWO_PI]
    sectors = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        if b - a < 1e-9:
            continue
        mid = 0.5 * (a + b)
        cams = tuple(cid for cid, ivs in intervals.items() if any(_contains(iv, mid)
                                                                   for iv in ivs))
        if sectors and sectors[-1].cameras == cams:
            sectors[-1] = Sector(sectors[-1].start, b, cams)
        else:
            sectors.append(Sector(a, b, cams))
    return SectorTable(sectors=tuple(sectors), intervals=intervals, margin_px=margin_px)
