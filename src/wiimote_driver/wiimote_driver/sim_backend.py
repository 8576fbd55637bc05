"""Simulated Wiimote IR camera (ROS-free).

A ``SimulatedWiimote`` projects the winder's three IR markers through a
``PinholeCamera`` and produces the frames a real Wiimote would deliver to the
host, at 100 Hz on the camera's own free-running clock.

Time model (all times float seconds on the *true* time axis, i.e. the clock the
truth provider and the caller's ``t_now`` use)::

    capture_k = t0 + phase + k * period * (1 + drift_ppm * 1e-6)      k = 0, 1, 2, ...
    latency_k = max(latency_min, latency_mean + N(0, latency_jitter))  transport (Bluetooth)
    arrival_k = max(capture_k + latency_k, arrival_{k-1})              FIFO link: no overtaking
    stamp_k   = capture_k + clock_offset + (arrival_k - capture_k - nominal_latency)
              = arrival_k + clock_offset - nominal_latency

``stamp_k`` is what a host gets that stamps each report at receipt (on a clock
that is ``clock_offset`` ahead of true time; the offset also stands for a
per-camera constant link delay the host does not know) and subtracts the nominal
latency it assumes. ``capture_k`` is kept in the ``Frame`` for evaluation only.

    arrival_k = max(arrival_k, release_k)      a link stall holds frame k until release_k

Image model per frame (in this order, each with its parameter in ``SimParams``):
projection of the markers visible to the truth provider; occlusion by the mandrel;
Gaussian pixel noise (per camera, larger for smaller blobs); optional per-blob
misses; blob size from distance (0..15, optionally noisy); fixed world IR sources,
static reflections of this camera and a flashing ghost blob; rounding to the integer
pixels the Wiimote reports; out-of-frame clipping (only 0..1023 x 0..767 survive);
the 4-blob cap (the 4 largest blobs are kept); slot order (optionally shuffled: slot
order carries no marker identity on the real camera). Frames: whole-frame dropouts,
loss bursts (Gilbert-Elliott), link stalls (late bursts), scheduled camera events
(die, freeze, stall, disconnect and reconnect); ``sim_faults`` has the models.

Randomness: every frame draws from its own generator seeded by
``(seed, camera_id, k)``, so a camera's output does not depend on how often the
caller polls; the sources added to the original model (size noise, ghosts other
than the flashing one) draw from a second one, ``(seed, camera_id, k, 0xA0C)``, so
switching them on leaves the other draws unchanged. The camera's clock (phase,
drift, offset) is drawn from ``(seed, camera_id)`` when ``SimParams`` leaves it unset.
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right
from collections import deque
from dataclasses import dataclass
import math
from typing import Callable

import numpy as np

from lsvls_core.camera import PinholeCamera, WIIMOTE_MAX_BLOBS, WIIMOTE_RATE_HZ
from lsvls_core.markers import MarkerLayout
from lsvls_core.route import CircularRoute
from wiimote_driver.sim_faults import (
    BurstLoss,
    camera_noise_factor,
    CameraEvent,
    EventTimeline,
    LateBursts,
    occluded_by_cylinder,
    pixel_noise_sigma_px,
    reconnect_phase_s,
    static_ghost_pixels,
)

#: A truth provider: true time (s) -> (3, 3) world marker rows p1, p2, p3 (m), or None
#: when the winder's pose is not known at that time (then the frame has no blobs).
TruthProvider = Callable[[float], np.ndarray | None]

#: Largest blob size the extended IR format can carry (4 bits).
MAX_BLOB_SIZE = 15
#: Seed tag of the second per-frame generator (size noise, static and world ghosts).
_TAG_AUX = 0xA0C

#: The realistic values of the sources ``SimParams`` (and so the driver's parameters and
#: params/wiimote_driver.yaml) ships off, because the estimator is not yet shown to hold
#: its accuracy under them; the scenario suite's realistic scenarios switch them on. Their
#: sources are in ``SimParams``' docstring and docs/wiimote_driver.md.
REALISTIC: dict[str, float] = {
    'pixel_noise_camera_spread': 0.2,
    'pixel_noise_size_exponent': 1.0,
    'blob_size_noise': 0.5,
    'static_ghosts_mean': 0.3,
    'mandrel_radius_m': 1.5,
    'burst_loss_fraction': 0.01,
    'late_burst_rate_hz': 0.05,
}


@dataclass(frozen=True)
class SimParams:
    """Parameters of the simulated camera; defaults and their sources in docs/wiimote_driver.md.

    Attributes (units in brackets)
    ------------------------------
    rate_hz : [Hz] nominal frame rate; 100 Hz is the paper's (section 2.1).
    phase_s : [s] capture time of frame 0 after ``t0``; None = uniform in [0, period) from seed.
    drift_ppm : [ppm] camera clock rate error; None = N(0, drift_sigma_ppm) from seed.
    drift_sigma_ppm : [ppm] spread of the seeded drift (assumption: 20 ppm crystal).
    clock_offset_s : [s] constant error of the published stamps; None = N(0, clock_offset_sigma_s).
    clock_offset_sigma_s : [s] spread of the seeded offset (assumption: 2 ms).
    pixel_noise_px : [px] std of the Gaussian noise on u and v before rounding (assumption 0.5)
        for a blob of size ``pixel_noise_ref_size`` on a camera with factor 1.
    pixel_noise_camera_spread : [-] log-std of the per-camera noise factor exp(N(0, spread))
        drawn from (seed, camera_id); 0 = the same noise on every camera.
    pixel_noise_size_exponent : [-] sigma ~ (ref_size / size) ** exponent, size the continuous
        apparent blob size ``blob_size_at_1m / depth``; 0 = independent of the size.
    pixel_noise_ref_size : [-] blob size at which the noise is ``pixel_noise_px``.
    quantize : round to integer pixels as the Wiimote reports them (real camera: always).
    blob_size_at_1m : [-] blob size of a marker 1 m away; size = that / depth, clipped to
        1..15 (assumption 8: 3.2 m gives 2-3, as a small IR LED does on a Wiimote).
    blob_size_noise : [-] std of the Gaussian noise on the blob size before rounding.
    blob_miss_prob : [-] probability that one visible marker is not detected in a frame.
    ghost_prob : [-] probability of one flashing spurious blob per frame, uniform in the image.
    static_ghosts_mean : [-] mean (Poisson) number of static reflections per camera, fixed
        pixels drawn from (seed, camera_id), sizes 1..3.
    static_ghost_visible_prob : [-] probability that a static reflection shows in a frame.
    world_ghosts_m : [m] fixed IR sources in the world ((x, y, z), ...), seen by every camera
        that has them in view (consistent across cameras, unlike reflections).
    mandrel_radius_m : [m] radius of the mandrel, a solid vertical cylinder about
        ``mandrel_centre_xy`` from ``mandrel_bottom_m`` to ``mandrel_top_m`` (world z); a
        marker whose line of sight passes through it is not seen. 0 = no occlusion.
    burst_loss_fraction : [-] long-run fraction of frames lost in bursts (Gilbert-Elliott).
    burst_loss_mean_s : [s] mean length of a loss burst.
    late_burst_rate_hz : [Hz] rate of link stalls; the frames of a stall arrive together.
    late_burst_mean_s : [s] mean stall length (exponential, at most the 2 s supervision timeout).
    camera_events : scheduled failures (``sim_faults.CameraEvent``) of any camera; each
        camera applies its own.
    dropout_prob : [-] probability that a whole frame is lost (assumption 1 %, Bluetooth).
    latency_mean_s : [s] mean transport latency capture -> host (assumption 10 ms).
    latency_jitter_s : [s] std of the latency (assumption 2 ms).
    latency_min_s : [s] lower bound of the latency (1 ms).
    nominal_latency_s : [s] latency the host subtracts; None = latency_mean_s.
    wake_delay_s : [s] from the enable command to the earliest capture (assumption 80 ms: the
        eight acknowledged writes of the IR enable sequence at ~10 ms each).
    shuffle_blobs : shuffle the slot order of each frame.
    max_catch_up_s : [s] None (default, offline use: one call may cover a whole run) or
        a limit: when ``frames_until`` is called more than this after the next capture
        (a clock jump, e.g. the first /clock message with use_sim_time), the frames in
        between are skipped (counted in ``SimStats.skipped_catch_up``). The node uses 1 s.
    max_truth_wait_s : [s] a capture newer than the newest truth sample (a ``TruthBuffer``
        fed by /winder/ground_truth from another process, late under CPU load) is held
        back until the truth covers it, for up to this long, so that it is interpolated
        rather than extrapolated or lost (its stamp is unchanged: the delay is the
        simulator's, not the camera's). Then it is rendered with what the truth gives
        (extrapolated, or no blobs: ``SimStats.no_truth``). 0 = never wait.
    """

    rate_hz: float = WIIMOTE_RATE_HZ
    phase_s: float | None = None
    drift_ppm: float | None = None
    drift_sigma_ppm: float = 20.0
    clock_offset_s: float | None = None
    clock_offset_sigma_s: float = 0.002
    pixel_noise_px: float = 0.5
    pixel_noise_camera_spread: float = 0.0   # realistic: REALISTIC
    pixel_noise_size_exponent: float = 0.0   # realistic: REALISTIC
    pixel_noise_ref_size: float = 2.5
    quantize: bool = True
    blob_size_at_1m: float = 8.0
    blob_size_noise: float = 0.0   # realistic: REALISTIC
    blob_miss_prob: float = 0.0
    ghost_prob: float = 0.0
    static_ghosts_mean: float = 0.0   # realistic: REALISTIC
    static_ghost_visible_prob: float = 0.9
    world_ghosts_m: tuple[tuple[float, float, float], ...] = ()
    mandrel_radius_m: float = 0.0   # realistic: REALISTIC
    mandrel_centre_xy: tuple[float, float] = (0.0, 0.0)
    mandrel_bottom_m: float = 0.0
    mandrel_top_m: float = 1.0
    dropout_prob: float = 0.01
    burst_loss_fraction: float = 0.0   # realistic: REALISTIC
    burst_loss_mean_s: float = 0.5
    late_burst_rate_hz: float = 0.0   # realistic: REALISTIC
    late_burst_mean_s: float = 0.1
    camera_events: tuple[CameraEvent, ...] = ()
    latency_mean_s: float = 0.010
    latency_jitter_s: float = 0.002
    latency_min_s: float = 0.001
    nominal_latency_s: float | None = None
    wake_delay_s: float = 0.080
    shuffle_blobs: bool = True
    max_catch_up_s: float | None = None
    max_truth_wait_s: float = 0.5

    def __post_init__(self) -> None:
        def check(name: str, lo: float, hi: float = math.inf) -> None:
            value = getattr(self, name)
            if value is None:
                return
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or not lo <= value <= hi:
                raise ValueError(f'SimParams.{name} must be a finite number in [{lo}, {hi}], '
                                 f'got {value!r}')
        check('rate_hz', 1e-3, 1e4)
        check('drift_ppm', -1e5, 1e5)
        check('drift_sigma_ppm', 0.0, 1e5)
        check('clock_offset_s', -10.0, 10.0)
        check('clock_offset_sigma_s', 0.0, 10.0)
        check('pixel_noise_px', 0.0, 1000.0)
        check('pixel_noise_camera_spread', 0.0, 5.0)
        check('pixel_noise_size_exponent', 0.0, 5.0)
        check('pixel_noise_ref_size', 0.5, float(MAX_BLOB_SIZE))
        check('blob_size_at_1m', 0.0, 1e6)
        check('blob_size_noise', 0.0, float(MAX_BLOB_SIZE))
        for name in ('blob_miss_prob', 'ghost_prob', 'dropout_prob', 'static_ghost_visible_prob',
                     'burst_loss_fraction'):
            check(name, 0.0, 1.0)
        check('static_ghosts_mean', 0.0, 100.0)
        check('mandrel_radius_m', 0.0, 1e3)
        check('mandrel_bottom_m', -1e3, 1e3)
        check('mandrel_top_m', self.mandrel_bottom_m if math.isfinite(self.mandrel_bottom_m)
              else -1e3, 1e3)
        check('burst_loss_mean_s', 1e-3, 1e3)
        check('late_burst_rate_hz', 0.0, 1e3)
        check('late_burst_mean_s', 0.0, 10.0)
        for name, width in (('world_ghosts_m', 3), ('mandrel_centre_xy', None)):
            value = getattr(self, name)
            rows = value if width else (value,)
            for row in rows:
                if len(row) != (width or 2) or not all(
                        isinstance(v, (int, float)) and not isinstance(v, bool)
                        and math.isfinite(v) for v in row):
                    raise ValueError(f'SimParams.{name}: expected rows of {width or 2} finite '
                                     f'numbers, got {value!r}')
        if not all(isinstance(e, CameraEvent) for e in self.camera_events):
            raise ValueError(f'SimParams.camera_events: expected CameraEvent entries, got '
                             f'{self.camera_events!r}')
        check('latency_mean_s', 0.0, 10.0)
        check('latency_jitter_s', 0.0, 10.0)
        check('latency_min_s', 0.0, 10.0)
        check('nominal_latency_s', 0.0, 10.0)
        check('wake_delay_s', 0.0, 100.0)
        check('max_catch_up_s', 0.0, 1e6)
        check('max_truth_wait_s', 0.0, 60.0)
        check('phase_s', 0.0, 1.0 / self.rate_hz if math.isfinite(self.rate_hz) else 0.0)

    @property
    def period_s(self) -> float:
        """Nominal frame period (s)."""
        return 1.0 / self.rate_hz


@dataclass(frozen=True)
class Frame:
    """One camera frame as delivered to the host.

    Attributes
    ----------
    camera_id : int
    index : int, frame counter k on the camera's clock (-1 when unknown, hid backend)
    stamp : float, s, the driver's estimate of the capture time (published as header.stamp)
    capture_time : float, s, true capture time (sim only; NaN on hardware)
    arrival_time : float, s, time the host received the report
    blobs : (K, 3) float64, K in 0..4, rows (u px, v px, size); integer-valued on hardware
    """

    camera_id: int
    index: int
    stamp: float
    capture_time: float
    arrival_time: float
    blobs: np.ndarray


@dataclass
class SimStats:
    """Counters of a SimulatedWiimote (frames and blobs)."""

    captured: int = 0
    delivered: int = 0
    dropped: int = 0
    asleep_skipped: int = 0
    no_truth: int = 0
    truth_waits: int = 0   # frames_until calls that stopped at a capture the truth did not cover
    blobs_clipped: int = 0
    blobs_capped: int = 0
    blobs_missed: int = 0
    blobs_occluded: int = 0  # markers in the image hidden by the mandrel
    ghosts: int = 0          # flashing ghosts
    ghosts_static: int = 0   # static reflections shown
    ghosts_world: int = 0    # world IR sources in view
    skipped_catch_up: int = 0
    lost_burst: int = 0      # frames lost in Gilbert-Elliott bursts
    held_late: int = 0       # frames held by a link stall
    lost_link: int = 0       # frames in flight when the link dropped
    event_suppressed: int = 0   # captures not delivered: dead, stalled or disconnected
    frozen: int = 0          # frames delivered with frozen blobs


def blob_size_from_depth(depth_m: np.ndarray, size_at_1m: float) -> np.ndarray:
    """(N,) blob sizes 1..15 (float, integer-valued) for depths in metres along the axis."""
    depth_m = np.maximum(np.asarray(depth_m, dtype=float), 1e-6)
    return np.clip(np.round(size_at_1m / depth_m), 1.0, float(MAX_BLOB_SIZE))


def render_blobs(camera: PinholeCamera, markers_world: np.ndarray | None, params: SimParams,
                 rng: np.random.Generator, stats: SimStats | None = None, *,
                 aux_rng: np.random.Generator | None = None, noise_factor: float = 1.0,
                 static_ghosts: np.ndarray | None = None) -> np.ndarray:
    """The blobs one frame of ``camera`` reports for the given marker positions.

    ``markers_world``: (M, 3) world points (m) or None. Returns (K, 3) float64 rows
    (u px, v px, size), K <= 4, after occlusion, noise, misses, size, ghosts, rounding,
    clipping and cap (see the module doc). Draws from ``rng`` in a fixed order; size noise
    and the static / world ghosts draw from ``aux_rng`` (default: spawned from ``rng``,
    which leaves ``rng``'s draws unchanged). ``noise_factor``: the camera's factor on the
    pixel noise; ``static_ghosts``: (N, 3) the camera's reflections (u, v, size).
    """
    stats = stats if stats is not None else SimStats()
    p = params
    rows: list[np.ndarray] = []
    static_ghosts = static_ghosts if static_ghosts is not None else np.zeros((0, 3))
    need_aux = p.blob_size_noise > 0.0 or bool(p.world_ghosts_m) or len(static_ghosts) > 0
    if need_aux and aux_rng is None:
        aux_rng = rng.spawn(1)[0]
    if markers_world is not None and len(markers_world):
        markers_world = np.asarray(markers_world, dtype=float).reshape(-1, 3)
        pixels = camera.project(markers_world)
        depth = camera.to_optical(markers_world)[:, 2]
        front = np.isfinite(pixels).all(axis=1)
        apparent = p.blob_size_at_1m / np.maximum(np.where(front, depth, 1.0), 1e-6)
        sigma = pixel_noise_sigma_px(p.pixel_noise_px, noise_factor, apparent,
                                     p.pixel_noise_ref_size, p.pixel_noise_size_exponent)
        noise = rng.normal(0.0, 1.0, size=pixels.shape) * sigma[:, None]
        miss = rng.random(len(pixels)) < p.blob_miss_prob
        occluded = occluded_by_cylinder(camera.position, markers_world, p.mandrel_centre_xy,
                                        p.mandrel_radius_m, p.mandrel_bottom_m,
                                        p.mandrel_top_m)
        pixels = pixels + noise
        sizes = _sizes(apparent, p.blob_size_noise, aux_rng)
        # counted only where the marker would be in the image
        in_image = front & (pixels[:, 0] >= 0) & (pixels[:, 0] <= camera.width - 1) \
            & (pixels[:, 1] >= 0) & (pixels[:, 1] <= camera.height - 1)
        stats.blobs_occluded += int(np.count_nonzero(occluded & in_image))
        stats.blobs_missed += int(np.count_nonzero(miss & front & ~occluded))
        keep = front & ~miss & ~occluded
        rows.append(np.column_stack([pixels[keep], sizes[keep]]))
    if p.world_ghosts_m:
        sources = np.asarray(p.world_ghosts_m, dtype=float)
        pixels = camera.project(sources)
        depth = camera.to_optical(sources)[:, 2]
        seen = np.isfinite(pixels).all(axis=1) & ~occluded_by_cylinder(
            camera.position, sources, p.mandrel_centre_xy, p.mandrel_radius_m,
            p.mandrel_bottom_m, p.mandrel_top_m)
        apparent = p.blob_size_at_1m / np.maximum(np.where(seen, depth, 1.0), 1e-6)
        sigma = pixel_noise_sigma_px(p.pixel_noise_px, noise_factor, apparent,
                                     p.pixel_noise_ref_size, p.pixel_noise_size_exponent)
        pixels = pixels + aux_rng.normal(0.0, 1.0, size=pixels.shape) * sigma[:, None]
        sizes = _sizes(apparent, p.blob_size_noise, aux_rng)
        stats.ghosts_world += int(np.count_nonzero(seen))
        rows.append(np.column_stack([pixels[seen], sizes[seen]]))
    if len(static_ghosts):
        shown = aux_rng.random(len(static_ghosts)) < p.static_ghost_visible_prob
        sigma = pixel_noise_sigma_px(p.pixel_noise_px, noise_factor, static_ghosts[:, 2],
                                     p.pixel_noise_ref_size, p.pixel_noise_size_exponent)
        uv = static_ghosts[:, :2] + aux_rng.normal(0.0, 1.0, (len(static_ghosts), 2)) \
            * sigma[:, None]
        stats.ghosts_static += int(np.count_nonzero(shown))
        rows.append(np.column_stack([uv[shown], static_ghosts[shown, 2]]))
    ghost_draw = rng.random(3)
    if ghost_draw[0] < p.ghost_prob:
        stats.ghosts += 1
        rows.append(np.array([[ghost_draw[1] * camera.width, ghost_draw[2] * camera.height,
                               1.0 + float(rng.integers(0, 3))]]))
    blobs = np.concatenate(rows) if rows else np.zeros((0, 3))
    if p.quantize:
        blobs[:, :2] = np.round(blobs[:, :2])
        inside = ((blobs[:, 0] >= 0) & (blobs[:, 0] <= camera.width - 1)
                  & (blobs[:, 1] >= 0) & (blobs[:, 1] <= camera.height - 1))
    else:
        inside = ((blobs[:, 0] >= 0) & (blobs[:, 0] < camera.width)
                  & (blobs[:, 1] >= 0) & (blobs[:, 1] < camera.height))
    stats.blobs_clipped += int(np.count_nonzero(~inside))
    blobs = blobs[inside]
    if len(blobs) > WIIMOTE_MAX_BLOBS:
        stats.blobs_capped += len(blobs) - WIIMOTE_MAX_BLOBS
        order = np.argsort(-blobs[:, 2], kind='stable')
        blobs = blobs[np.sort(order[:WIIMOTE_MAX_BLOBS])]
    if p.shuffle_blobs and len(blobs) > 1:
        blobs = blobs[rng.permutation(len(blobs))]
    return blobs


def _sizes(apparent: np.ndarray, noise: float, rng: np.random.Generator | None) -> np.ndarray:
    """Reported sizes 1..15 of blobs of continuous apparent size, with optional noise."""
    if noise > 0.0:
        apparent = apparent + rng.normal(0.0, noise, size=apparent.shape)
    return np.clip(np.round(apparent), 1.0, float(MAX_BLOB_SIZE))


class ScriptedTruth:
    """Circular motion along ``route`` at its lap period: the stand-in for the winder simulator.

    The pose at time t is ``route.state_at(t - epoch_s)``; all drivers that share the
    epoch agree on where the winder is. ``hold_start``: before the epoch the winder rests at
    the route's start pose (as a winder waits at home until it is tracked) instead of
    running the route backwards, and starts with its speed ramped up over ``ramp_s``.
    Callable: t (s) -> (3, 3) world markers.
    """

    def __init__(self, route: CircularRoute, layout: MarkerLayout, epoch_s: float = 0.0,
                 hold_start: bool = False, ramp_s: float = 0.0) -> None:
        self.route = route
        self.layout = layout
        self.epoch_s = float(epoch_s)
        self.hold_start = bool(hold_start)
        self.ramp_s = max(float(ramp_s), 0.0)

    def route_time(self, t: float) -> float:
        """The route's time at time t (s): ``t - epoch_s``; with ``hold_start`` 0 before the
        epoch, then the speed rising linearly to the route's over ``ramp_s`` (after the ramp
        the route's time lags ``t - epoch_s`` by ``ramp_s / 2``).
        """
        route_t = t - self.epoch_s
        if not self.hold_start:
            return route_t
        if route_t <= 0.0:
            return 0.0
        if route_t < self.ramp_s:
            return route_t * route_t / (2.0 * self.ramp_s)
        return route_t - 0.5 * self.ramp_s

    def pose(self, t: float) -> np.ndarray:
        """(x, y, z, yaw) at time t (m, rad)."""
        return self.route.state_at(self.route_time(t))[:4]

    def __call__(self, t: float) -> np.ndarray:
        """(3, 3) world marker rows p1, p2, p3 at time t."""
        x, y, z, yaw = self.pose(t)
        return self.layout.world_points(x, y, z, yaw)


class TruthBuffer:
    """Ground-truth samples (t, x, y, z, yaw) interpolated at capture times.

    Linear in x, y, z and in the unwrapped yaw. Before the first sample: None. After
    the last sample the pose is extrapolated from the last two samples for at most
    ``max_extrapolation_s``; beyond that None. Samples older than ``horizon_s``
    behind the newest are discarded. Out-of-order samples older than the newest are
    inserted in order; a non-finite sample is rejected (``rejected`` counts them).
    """

    def __init__(self, layout: MarkerLayout, horizon_s: float = 5.0,
                 max_extrapolation_s: float = 0.1) -> None:
        self.layout = layout
        self.horizon_s = float(horizon_s)
        self.max_extrapolation_s = float(max_extrapolation_s)
        self._t: deque[float] = deque()
        self._pose: deque[np.ndarray] = deque()
        self._hidden: deque[tuple[float, bool]] = deque(maxlen=64)   # (from t, hidden)
        self.rejected = 0

    def __len__(self) -> int:
        """Number of stored samples."""
        return len(self._t)

    def add(self, t: float, x: float, y: float, z: float, yaw: float) -> bool:
        """Store one sample; returns False (and counts it) when it is not finite."""
        sample = np.array([x, y, z, yaw], dtype=float)
        if not (math.isfinite(t) and np.isfinite(sample).all()):
            self.rejected += 1
            return False
        if self._t and t <= self._t[-1]:
            times = list(self._t)
            i = bisect_left(times, t)
            if i < len(times) and times[i] == t:
                self._pose[i] = self._unwrap_to(sample, self._pose[i])
                return True
            ref = self._pose[min(i, len(times) - 1)]
            self._t.insert(i, t)
            self._pose.insert(i, self._unwrap_to(sample, ref))
        else:
            if self._pose:
                sample = self._unwrap_to(sample, self._pose[-1])
            self._t.append(t)
            self._pose.append(sample)
        while len(self._t) > 2 and self._t[-1] - self._t[0] > self.horizon_s:
            self._t.popleft()
            self._pose.popleft()
        return True

    @staticmethod
    def _unwrap_to(sample: np.ndarray, ref: np.ndarray) -> np.ndarray:
        out = sample.copy()
        out[3] = ref[3] + math.remainder(sample[3] - ref[3], 2.0 * math.pi)
        return out

    def set_hidden(self, t: float, hidden: bool) -> None:
        """From time ``t`` (s) on, every marker is hidden (True) or visible (False)."""
        if math.isfinite(t):
            self._hidden.append((float(t), bool(hidden)))

    def hidden(self, t: float) -> bool:
        """True when the markers are hidden at time ``t`` (s)."""
        for since, hidden in reversed(self._hidden):
            if t >= since:
                return hidden
        return False

    def covers(self, t: float) -> bool:
        """True once a sample at or after ``t`` (s) has arrived (``t`` is interpolated)."""
        return bool(self._t) and t <= self._t[-1]

    def pose(self, t: float) -> np.ndarray | None:
        """Interpolated (x, y, z, yaw) at time t, or None (see the class doc)."""
        if not self._t or t < self._t[0]:
            return None
        if len(self._t) == 1:
            return self._pose[0].copy() if t - self._t[0] <= self.max_extrapolation_s \
                else None
        if t >= self._t[-1]:
            if t - self._t[-1] > self.max_extrapolation_s:
                return None
            i = len(self._t) - 1
        else:
            i = bisect_left(self._t, t)
            i = max(i, 1)
        t0, t1 = self._t[i - 1], self._t[i]
        p0, p1 = self._pose[i - 1], self._pose[i]
        w = (t - t0) / (t1 - t0)
        return p0 + w * (p1 - p0)

    def __call__(self, t: float) -> np.ndarray | None:
        """(3, 3) world markers at time t, or None (unknown pose, or markers hidden)."""
        pose = None if self._hidden and self.hidden(t) else self.pose(t)
        if pose is None:
            return None
        return self.layout.world_points(*pose)


class SimulatedWiimote:
    """One simulated Wiimote IR camera (see the module doc for the model).

    Parameters
    ----------
    camera : the camera model (pose, intrinsics, id)
    truth : TruthProvider, t -> (3, 3) world markers or None; if it also has
        ``covers(t) -> bool`` (``TruthBuffer``), captures it does not cover yet wait for it
        (``SimParams.max_truth_wait_s``)
    params : SimParams
    seed : base seed; the camera's streams are seeded with (seed, camera_id, ...)
    t0 : s, start of the camera's clock (frame 0 is captured at t0 + phase)
    enabled : start awake (True: frames from t0 + phase on, no wake delay)
    """

    def __init__(self, camera: PinholeCamera, truth: TruthProvider,
                 params: SimParams | None = None, *, seed: int = 0, t0: float = 0.0,
                 enabled: bool = True) -> None:
        self.camera = camera
        self.truth = truth
        # a truth that arrives over time (TruthBuffer) says whether it covers a capture
        self._truth_covers = getattr(truth, 'covers', None)
        self.params = params if params is not None else SimParams()
        self.seed = int(seed)
        self.t0 = float(t0)
        clock_rng = np.random.default_rng([self.seed, camera.camera_id, 0x5EED])
        draws = clock_rng.random(), clock_rng.normal(), clock_rng.normal()
        p = self.params
        self.phase_s = p.phase_s if p.phase_s is not None else draws[0] * p.period_s
        self.drift_ppm = p.drift_ppm if p.drift_ppm is not None \
            else draws[1] * p.drift_sigma_ppm
        self.clock_offset_s = p.clock_offset_s if p.clock_offset_s is not None \
            else draws[2] * p.clock_offset_sigma_s
        self.nominal_latency_s = p.nominal_latency_s if p.nominal_latency_s is not None \
            else p.latency_mean_s
        self.actual_period_s = p.period_s * (1.0 + self.drift_ppm * 1e-6)
        self.stats = SimStats()
        cid = camera.camera_id
        self.noise_factor = camera_noise_factor(self.seed, cid, p.pixel_noise_camera_spread)
        self.static_ghosts = static_ghost_pixels(self.seed, cid, p.static_ghosts_mean,
                                                 camera.width, camera.height)
        self._burst_loss = BurstLoss(self.seed, cid, p.burst_loss_fraction,
                                     p.burst_loss_mean_s / self.actual_period_s)
        self._late = LateBursts(self.seed, cid, p.late_burst_rate_hz, p.late_burst_mean_s,
                                self.actual_period_s, self.capture_time)
        self.timeline = EventTimeline(p.camera_events, cid, self.t0)
        self._aux = p.blob_size_noise > 0.0 or bool(p.world_ghosts_m) \
            or len(self.static_ghosts) > 0
        self._last_blobs = np.zeros((0, 3))
        # Camera-clock segments (first frame index, its capture time): a reconnect restarts
        # the clock with a new phase after the enable sequence.
        self._seg_k: list[int] = [0]
        self._seg_t: list[float] = [self.t0 + self.phase_s]
        for i, t_back in enumerate(self.timeline.reconnects()):
            k = self.first_index_at_or_after(t_back)
            self._seg_k.append(k)
            self._seg_t.append(t_back + p.wake_delay_s
                               + reconnect_phase_s(self.seed, cid, i, self.actual_period_s))
        self._next_k = 0
        self._last_arrival = -math.inf
        self._pending: deque[Frame] = deque()
        # Frames are produced for captures in [awake_from, asleep_from).
        self._awake_from = -math.inf if enabled else math.inf
        self._asleep_from = math.inf
        self.enabled = bool(enabled)

    # ------------------------------------------------------------ clock
    def capture_time(self, k: int) -> float:
        """True capture time (s) of frame k."""
        i = bisect_right(self._seg_k, k) - 1
        return self._seg_t[i] + (k - self._seg_k[i]) * self.actual_period_s

    def first_index_at_or_after(self, t: float) -> int:
        """Smallest k with capture_time(k) >= t (0 if t is before frame 0)."""
        i = bisect_right(self._seg_t, t) - 1
        if i < 0:
            return 0
        k = self._seg_k[i] + max(0, math.ceil((t - self._seg_t[i]) / self.actual_period_s
                                              - 1e-9))
        if i + 1 < len(self._seg_k):
            k = min(k, self._seg_k[i + 1])
        return int(k)

    def connection(self, t: float) -> str:
        """Link state at true time ``t`` (s): ``disconnected`` (dead or disconnected),
        ``configuring`` (reconnected, enable sequence running), ``asleep`` or ``streaming``
        (also while frozen or stalled: the link itself reports nothing wrong).
        """
        event = self.timeline.active(t) if self.timeline else None
        if event is not None and event.kind in ('die', 'disconnect'):
            return 'disconnected'
        if not self.enabled:
            return 'asleep'
        for t_back in self.timeline.reconnects() if self.timeline else ():
            if t_back <= t < t_back + self.params.wake_delay_s:
                return 'configuring'
        return 'streaming'

    @property
    def in_flight(self) -> int:
        """Frames captured but not yet arrived at the host."""
        return len(self._pending)

    # ------------------------------------------------------------ sleep / wake
    def set_enabled(self, enabled: bool, t: float) -> None:
        """Wake (True) or put to sleep (False) at true time ``t`` (s).

        Asleep: no frame captured at or after ``t`` is produced; frames captured
        before it and still in flight are delivered (the link is FIFO). Waking at
        ``t``: the first frame is the first capture at or after ``t + wake_delay_s``.
        Repeating the current state is a no-op.
        """
        enabled = bool(enabled)
        if enabled == self.enabled:
            return
        self.enabled = enabled
        if enabled:
            self._awake_from = t + self.params.wake_delay_s
            self._asleep_from = math.inf
            self._next_k = max(self._next_k, self.first_index_at_or_after(self._awake_from))
        else:
            self._asleep_from = t
            while self._pending and self._pending[-1].capture_time >= t:
                self._pending.pop()
                self.stats.asleep_skipped += 1

    # ------------------------------------------------------------ frames
    def _rng(self, k: int) -> np.random.Generator:
        return np.random.default_rng([self.seed, self.camera.camera_id, k])

    def _make_frame(self, k: int, capture: float) -> Frame | None:
        p = self.params
        rng = self._rng(k)
        dropped = rng.random() < p.dropout_prob
        latency = max(p.latency_min_s, p.latency_mean_s + p.latency_jitter_s * rng.normal())
        self.stats.captured += 1
        if dropped:
            self.stats.dropped += 1
            return None
        if self._burst_loss.lost(k):
            self.stats.lost_burst += 1
            return None
        arrival = capture + latency
        release = self._late.release_time(k)
        if release > arrival:
            self.stats.held_late += 1
            arrival = release
        if self.timeline and self.timeline.link_lost_between(capture, arrival):
            self.stats.lost_link += 1
            return None
        event = self.timeline.active(capture) if self.timeline else None
        if event is not None and event.kind == 'freeze':
            self.stats.frozen += 1
            blobs = self._last_blobs.copy()
        else:
            markers = self.truth(capture)
            if markers is None:
                self.stats.no_truth += 1
            aux = np.random.default_rng([self.seed, self.camera.camera_id, k, _TAG_AUX]) \
                if self._aux else None
            blobs = render_blobs(self.camera, markers, p, rng, self.stats, aux_rng=aux,
                                 noise_factor=self.noise_factor,
                                 static_ghosts=self.static_ghosts)
            self._last_blobs = blobs
        arrival = max(arrival, self._last_arrival)
        self._last_arrival = arrival
        stamp = arrival + self.clock_offset_s - self.nominal_latency_s
        return Frame(self.camera.camera_id, k, stamp, capture, arrival, blobs)

    def frames_until(self, t_now: float) -> list[Frame]:
        """All frames that have arrived at the host by true time ``t_now`` (s), in order.

        Each frame is returned exactly once. Call with non-decreasing ``t_now``.
        """
        out: list[Frame] = []
        while self._pending and self._pending[0].arrival_time <= t_now:
            out.append(self._pending.popleft())
        limit = self.params.max_catch_up_s
        behind = t_now - limit if limit is not None else -math.inf
        if self.capture_time(self._next_k) < behind:
            k = self.first_index_at_or_after(behind)
            self.stats.skipped_catch_up += k - self._next_k
            self._next_k = k
        while True:
            capture = self.capture_time(self._next_k)
            if capture > t_now:
                break
            k = self._next_k
            self._next_k += 1
            if capture < self._awake_from:
                self._next_k = max(self._next_k, self.first_index_at_or_after(
                    min(self._awake_from, t_now)))
                continue
            if capture >= self._asleep_from:
                self.stats.asleep_skipped += 1
                self._next_k = max(self._next_k, self.first_index_at_or_after(t_now))
                continue
            event = self.timeline.active(capture) if self.timeline else None
            if event is not None and event.kind != 'freeze':
                # dead, stalled or disconnected: nothing until the next event start or end
                # (or now)
                resume = self.first_index_at_or_after(
                    min(self.timeline.next_change_after(capture), t_now))
                self._next_k = max(self._next_k, resume)
                self.stats.event_suppressed += self._next_k - k
                continue
            if (self._truth_covers is not None and not self._truth_covers(capture)
                    and t_now - capture < self.params.max_truth_wait_s):
                self._next_k = k   # the truth of this capture is late: render it next call
                self.stats.truth_waits += 1
                break
            frame = self._make_frame(k, capture)
            if frame is None:
                continue
            if frame.arrival_time <= t_now and not self._pending:
                out.append(frame)
            else:
                self._pending.append(frame)
        self.stats.delivered += len(out)
        return out


def simulate_frames(camera: PinholeCamera, truth: TruthProvider, t_start: float,
                    t_end: float, params: SimParams | None = None, *, seed: int = 0
                    ) -> list[Frame]:
    """Offline helper: every frame one camera delivers between ``t_start`` and ``t_end`` (s).

    The camera's clock starts at ``t_start`` (awake); frames arriving after ``t_end``
    are not included.
    """
    sim = SimulatedWiimote(camera, truth, params, seed=seed, t0=t_start)
    return sim.frames_until(t_end)
