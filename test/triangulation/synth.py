"""Synthetic Wiimote observations for the triangulation tests (no ROS, no driver).

A test helper module, not a script: imported by the tests in test/triangulation,
test/benchmarks/test_triangulation_bench.py and by scripts/measure_accuracy.py and
scripts/bench_triangulation_peers.py (which put test/triangulation on sys.path).

Each camera runs a free-running 100 Hz clock with its own phase and drift; the
host stamps each frame with Gaussian jitter. Pixels are the exact projections
of the markers (``MarkerLayout.world_points`` along ``CircularRoute.state_at``)
plus Gaussian noise, rounded to integers like the Wiimote's.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from lsvls_core.rig import Site


@dataclass(frozen=True)
class ClockModel:
    """Capture time of frame n: phase + n * period * (1 + drift_ppm 1e-6); stamp += jitter."""

    phase: float
    drift_ppm: float
    jitter: float
    period: float = 0.01

    def capture_times(self, start: float, stop: float) -> np.ndarray:
        step = self.period * (1.0 + 1e-6 * self.drift_ppm)
        n0 = math.ceil((start - self.phase) / step)
        n1 = math.floor((stop - self.phase) / step)
        return self.phase + step * np.arange(n0, n1 + 1)


def make_clocks(camera_ids, rng: np.random.Generator, jitter: float = 1e-3,
                drift_ppm: float = 100.0) -> dict[int, ClockModel]:
    """Random phases in [0, 10 ms), drifts uniform in +-drift_ppm."""
    return {cid: ClockModel(float(rng.uniform(0.0, 0.01)),
                            float(rng.uniform(-drift_ppm, drift_ppm)), jitter)
            for cid in camera_ids}


@dataclass
class Frame:
    camera_id: int
    stamp: float
    blobs: np.ndarray
    capture: float


def truth_markers(site: Site, t: float, speed_scale: float = 1.0) -> np.ndarray:
    """(3, 3) p1, p2, p3 at time t (s); speed_scale 0 = standing still at t = 0."""
    state = site.route.state_at(t * speed_scale)
    return site.markers.world_points(*state[:4])


def truth_pose(site: Site, t: float, speed_scale: float = 1.0) -> np.ndarray:
    state = site.route.state_at(t * speed_scale)
    return state[:4]


def cameras_seeing(site: Site, t: float, margin_px: float = 10.0) -> list[int]:
    """Cameras that see all three markers at least ``margin_px`` inside the image."""
    pts = truth_markers(site, t)
    return [c.camera_id for c in site.cameras if c.sees(pts, margin_px).all()]


def observe(site: Site, camera_id: int, markers: np.ndarray, rng: np.random.Generator,
            pixel_sigma: float = 0.5, quantise: bool = True) -> np.ndarray:
    """(K, 3) blobs (u, v, size) of the visible markers, in random slot order."""
    cam = site.camera(camera_id)
    uv = cam.project(markers)
    vis = cam.sees(markers)
    uv = uv[vis]
    if pixel_sigma > 0:
        uv = uv + rng.normal(0.0, pixel_sigma, uv.shape)
    if quantise:
        uv = np.round(uv)
    uv = np.clip(uv, 0.0, [cam.width - 1, cam.height - 1])
    blobs = np.column_stack([uv, np.full(uv.shape[0], 3.0)])
    return blobs[rng.permutation(blobs.shape[0])]


def simulate(site: Site, start: float, stop: float, camera_ids, rng: np.random.Generator, *,
             clocks: dict[int, ClockModel] | None = None, pixel_sigma: float = 0.5,
             quantise: bool = True, drop_prob: float = 0.0, speed_scale: float = 1.0,
             ghost_prob: float = 0.0, awake=None,
             stamp_offsets: dict[int, float] | None = None) -> list[Frame]:
    """Frames of ``camera_ids`` captured in [start, stop], in stamp (arrival) order.

    ``awake(camera_id, t) -> bool`` (optional) says whether a camera streams at t;
    ``stamp_offsets`` (s) are constant errors of a camera's stamps (its unknown latency).
    """
    clocks = clocks or make_clocks(camera_ids, rng)
    frames = []
    for cid in camera_ids:
        clock = clocks[cid]
        for t in clock.capture_times(start, stop):
            if drop_prob and rng.uniform() < drop_prob:
                continue
            if awake is not None and not awake(cid, t):
                continue
            blobs = observe(site, cid, truth_markers(site, t, speed_scale), rng, pixel_sigma,
                            quantise)
            if ghost_prob and rng.uniform() < ghost_prob and blobs.shape[0] < 4:
                ghost = [rng.uniform(0, 1023), rng.uniform(0, 767), 2.0]
                blobs = np.vstack([blobs, ghost])
            stamp = t + (rng.normal(0.0, clock.jitter) if clock.jitter else 0.0)
            stamp += (stamp_offsets or {}).get(cid, 0.0)
            frames.append(Frame(cid, float(stamp), blobs, float(t)))
    frames.sort(key=lambda f: f.stamp)
    return frames


def ring_site(count: int, target=(2.0, 0.0, 0.3), ring_radius: float = 1.2,
              height: float = 3.5):
    """A Site of ``count`` cameras on a ring above ``target``, all looking at it."""
    from lsvls_core.camera import focal_lengths_from_fov, PinholeCamera, rotation_look_at
    from lsvls_core.markers import MarkerLayout
    from lsvls_core.route import CircularRoute

    fx, fy = focal_lengths_from_fov(1024, 768, math.radians(45), math.radians(30))
    target = np.asarray(target, dtype=float)
    cams = []
    for k in range(count):
        a = 2 * math.pi * k / count
        pos = target + [ring_radius * math.cos(a), ring_radius * math.sin(a), height - target[2]]
        rot = rotation_look_at(pos, target, [-math.sin(a), math.cos(a), 0.0])
        cams.append(PinholeCamera(k + 1, pos, rot, fx, fy))
    return Site(cameras=tuple(cams), markers=MarkerLayout(), route=CircularRoute(),
                source='<ring>')
