"""ROS-free simulator of a calibration session: a true rig, a wand wave, a winder lap.

Everything is in the world frame ``map`` of the site (metres, z up). The *true
rig* is a perturbed copy of the rig file's cameras (what is really mounted);
the rig file stays what the estimator is told. Blob frames are what the
Wiimotes report: per frame a dict ``camera_id -> (K, 2)`` float pixels (u, v),
unlabelled and shuffled, at most 4 blobs, only cameras that see something.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math

import numpy as np
from scipy.spatial.transform import Rotation

from lsvls_core.camera import PinholeCamera, WIIMOTE_MAX_BLOBS
from lsvls_core.rig import Site

BlobFrame = dict[int, np.ndarray]


@dataclass(frozen=True)
class RigPerturbation:
    """How far the mounted cameras are off the rig file (issue 14's start error).

    position_sigma_m : per-axis sigma of the camera position, m
    axis_sigma_deg : per-axis sigma of a small rotation applied to each camera, deg
    focal_sigma : relative sigma of the focal length (fx and fy scaled together)
    principal_point_sigma_px : sigma of cx and cy, px
    k1_max : k1 drawn uniformly in [-k1_max, k1_max] (other coefficients zero)
    """

    position_sigma_m: float = 0.03
    axis_sigma_deg: float = 2.0
    focal_sigma: float = 0.05
    principal_point_sigma_px: float = 15.0
    k1_max: float = 0.05


@dataclass(frozen=True)
class Wand:
    """A straight wand with markers at ``marker_offsets_m`` (m, along the wand).

    The default is 0.5 m long with the middle marker 0.15 m from one end: the
    unequal gaps tell the ends apart in every image.
    """

    marker_offsets_m: tuple[float, ...] = (0.0, 0.15, 0.5)

    @property
    def length_m(self) -> float:
        """Distance between the end markers, m."""
        return self.marker_offsets_m[-1] - self.marker_offsets_m[0]

    @property
    def centred_offsets_m(self) -> np.ndarray:
        """(M,) offsets about their mean, m: marker k is at centre + offset_k * direction."""
        offsets = np.asarray(self.marker_offsets_m, dtype=float)
        return offsets - offsets.mean()

    def points(self, centres: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """(F, 3) centres and unit directions -> (F, M, 3) marker positions, m."""
        return centres[:, None, :] + self.centred_offsets_m[None, :, None] * directions[:, None]


@dataclass(frozen=True)
class WaveConfig:
    """A person walks round the route waving the wand.

    duration_s : length of the wave, s; laps : walks round the route centre
    azimuth_start_deg : where the walk starts, from the route's start azimuth, deg
    rate_hz : frames kept (the Wiimote runs at 100 Hz; neighbouring frames add little)
    height_min_m, height_max_m : wand centre above the marker plane, m
    radial_amplitude_m : how far in and out of the route radius the walker strays, m
    planar : keep the wand horizontal at ``height_min_m`` (a degenerate wave, for tests)
    """

    duration_s: float = 60.0
    laps: float = 1.0
    azimuth_start_deg: float = 0.0
    rate_hz: float = 20.0
    height_min_m: float = 0.1
    height_max_m: float = 1.5
    radial_amplitude_m: float = 0.7
    planar: bool = False


@dataclass(frozen=True)
class ImagingConfig:
    """What the cameras do to the points.

    pixel_noise_px : sigma of the Gaussian blob centre noise per axis, px
    ghost_probability : chance per camera and frame of one spurious blob anywhere
    merge_distance_px : blobs closer than this merge into one (their mean)
    max_blobs : the Wiimote reports at most this many blobs
    """

    pixel_noise_px: float = 1.0
    ghost_probability: float = 0.05
    merge_distance_px: float = 4.0
    max_blobs: int = WIIMOTE_MAX_BLOBS


def _small_rotation(rng: np.random.Generator, sigma_rad: float) -> np.ndarray:
    return Rotation.from_rotvec(rng.normal(0.0, sigma_rad, 3)).as_matrix()


def perturb_site(site: Site, rng: np.random.Generator,
                 perturbation: RigPerturbation = RigPerturbation()) -> Site:
    """A 'true rig': the site with every camera moved, turned and re-lensed at random."""
    p = perturbation
    cams = []
    for cam in site.cameras:
        scale = 1.0 + rng.normal(0.0, p.focal_sigma)
        k1 = rng.uniform(-p.k1_max, p.k1_max)
        cams.append(replace(
            cam, position=cam.position + rng.normal(0.0, p.position_sigma_m, 3),
            rotation=_small_rotation(rng, math.radians(p.axis_sigma_deg)) @ cam.rotation,
            fx=cam.fx * scale, fy=cam.fy * scale,
            cx=cam.cx + rng.normal(0.0, p.principal_point_sigma_px),
            cy=cam.cy + rng.normal(0.0, p.principal_point_sigma_px),
            distortion=(k1, 0.0, 0.0, 0.0, 0.0)))
    return replace(site, cameras=tuple(cams), source=f'{site.source} (perturbed)')


def wand_trajectory(site: Site, wave: WaveConfig, wand: Wand, rng: np.random.Generator
                    ) -> np.ndarray:
    """(F, M, 3) wand marker positions (m, world) of a wave round the route."""
    route = site.route
    t = np.arange(0.0, wave.duration_s, 1.0 / wave.rate_hz)
    ph = rng.uniform(0.0, 2.0 * math.pi, 4)
    azimuth = (route.start_azimuth + math.radians(wave.azimuth_start_deg)
               + 2.0 * math.pi * wave.laps * t / wave.duration_s)
    radius = route.radius + wave.radial_amplitude_m * np.sin(2.0 * math.pi * 0.37 * t + ph[0])
    mid = 0.5 * (wave.height_min_m + wave.height_max_m)
    half = 0.5 * (wave.height_max_m - wave.height_min_m)
    if wave.planar:
        height = np.full_like(t, wave.height_min_m)
        tilt = np.full_like(t, 0.5 * math.pi)
    else:
        height = mid + half * np.sin(2.0 * math.pi * 0.23 * t + ph[1])
        tilt = 0.5 * math.pi + 1.3 * np.sin(2.0 * math.pi * 0.31 * t + ph[2])
    heading = 2.0 * math.pi * 0.17 * t + ph[3]
    centres = np.column_stack([route.centre_x + radius * np.cos(azimuth),
                               route.centre_y + radius * np.sin(azimuth),
                               route.height + height])
    directions = np.column_stack([np.sin(tilt) * np.cos(heading),
                                  np.sin(tilt) * np.sin(heading), np.cos(tilt)])
    return wand.points(centres, directions)


def winder_trajectory(site: Site, lap_frames: int, rest_frames: int
                      ) -> tuple[np.ndarray, np.ndarray]:
    """The winder's markers (p1, p2, p3) over one lap and at rest at its start pose.

    Returns (lap (lap_frames, 3, 3), rest (rest_frames, 3, 3)), m, world.
    """
    route = site.route
    lap = []
    for t in np.linspace(0.0, route.lap_period, lap_frames, endpoint=False):
        x, y, z, theta = route.state_at(float(t))[:4]
        lap.append(site.markers.world_points(x, y, z, theta))
    x, y, z, theta = route.state_at(0.0)[:4]
    rest = np.repeat(site.markers.world_points(x, y, z, theta)[None], rest_frames, axis=0)
    return np.asarray(lap), rest


def _merge_close(pixels: np.ndarray, distance_px: float) -> np.ndarray:
    out: list[np.ndarray] = []
    for pix in pixels:
        for i, other in enumerate(out):
            if np.hypot(*(pix - other)) < distance_px:
                out[i] = 0.5 * (pix + other)
                break
        else:
            out.append(pix)
    return np.asarray(out)


def render(cameras: tuple[PinholeCamera, ...], points: np.ndarray, imaging: ImagingConfig,
           rng: np.random.Generator) -> list[BlobFrame]:
    """Blob frames of (F, M, 3) world points seen by ``cameras`` (the true rig).

    A point is reported when it projects inside the image in front of the camera;
    noise, merging, ghosts and the blob limit as ``imaging`` says.
    """
    n_frames, n_points = points.shape[:2]
    frames: list[BlobFrame] = [{} for _ in range(n_frames)]
    flat = points.reshape(-1, 3)
    for cam in cameras:
        pix = cam.project(flat).reshape(n_frames, n_points, 2)
        with np.errstate(invalid='ignore'):
            inside = ((pix[..., 0] >= 0) & (pix[..., 0] < cam.width) & (pix[..., 1] >= 0)
                      & (pix[..., 1] < cam.height))
        noisy = pix + rng.normal(0.0, imaging.pixel_noise_px, pix.shape)
        ghosts = rng.random(n_frames) < imaging.ghost_probability
        for f in np.flatnonzero(inside.any(axis=1) | ghosts):
            blobs = noisy[f][inside[f]]
            if len(blobs) > 1:
                blobs = _merge_close(blobs, imaging.merge_distance_px)
            if ghosts[f]:
                ghost = rng.uniform([0.0, 0.0], [cam.width, cam.height])[None]
                blobs = np.vstack([blobs.reshape(-1, 2), ghost])
            blobs = blobs[rng.permutation(len(blobs))][:imaging.max_blobs]
            frames[f][cam.camera_id] = blobs
    return frames


@dataclass
class SimulatedSession:
    """A simulated calibration session: truth, and what the cameras reported."""

    truth: Site
    wand: Wand
    wave_points: np.ndarray
    wave: list[BlobFrame]
    winder_lap: list[BlobFrame]
    winder_rest: list[BlobFrame]


def simulate_session(site: Site, seed: int, *, perturbation: RigPerturbation = RigPerturbation(),
                     wave: WaveConfig = WaveConfig(), wand: Wand = Wand(),
                     imaging: ImagingConfig = ImagingConfig(), lap_frames: int = 1794,
                     rest_frames: int = 200, hidden_cameras: tuple[int, ...] = ()
                     ) -> SimulatedSession:
    """Perturb ``site`` into a true rig and render a wand wave and a winder lap through it.

    ``hidden_cameras`` never report anything (a camera left switched off).
    """
    rng = np.random.default_rng(seed)
    truth = perturb_site(site, rng, perturbation)
    visible = tuple(c for c in truth.cameras if c.camera_id not in hidden_cameras)
    points = wand_trajectory(site, wave, wand, rng)
    lap, rest = winder_trajectory(site, lap_frames, rest_frames)
    return SimulatedSession(
        truth=truth, wand=wand, wave_points=points,
        wave=render(visible, points, imaging, rng),
        winder_lap=render(visible, lap, imaging, rng),
        winder_rest=render(visible, rest, imaging, rng))
