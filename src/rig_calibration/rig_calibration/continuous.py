"""The cameras' poses from the winder's own markers, intrinsics held (issue 14; ROS-free).

Used for a calibration lap (the winder at home, then one lap, every camera awake: one
``solve``; ``lsvls --calibrate``, the scenario suite's ``_calibrated`` rows); ``due`` /
``solve`` every ``solve_period_s`` while tracking also works, but with the scheduler's one
or two cameras awake the poses stay too uncertain to help (docs/rig_calibration.md).

Frames in, camera poses out. ``ContinuousCalibrator.add`` takes every camera frame: the
camera, its capture time (s, from the camera's clock model), its blobs (px, raw image) and,
optionally, the tracker's state at that time (x, y m, theta rad, vx, vy m/s, w rad/s in
``map``; only a fallback).
The three markers are labelled by the triangle's shape (``world_frame.label_winder``), not
by the estimate, so a camera that is off cannot mislabel its own markers.

Epochs. Each epoch is the winder's state (x, y, theta and their rates) at one time, an
unknown of the solve. Two frames of different cameras captured within ``pair_window_s``
share one epoch (the later frame sees the pose moved on by the epoch's own velocity): these
*pair epochs*, from hand-overs and pairs, tie the cameras to one another most directly. Each
camera also keeps one frame every ``single_period_s`` as an epoch of its own (*single
epochs*). A frame taken while the winder is at rest within ``anchor_radius_m`` of the
route's start pose is an *anchor epoch*: at rest = the camera's markers within
``anchor_still_px`` of where they were in its frame ``anchor_still_s`` earlier, and where =
the pose this camera alone sees (both from the images, not from the tracker, which lags a
start and which cameras that are off move); the winder is parked at home, whose pose
defines the world frame (as the rig file's), known to ``anchor_sigma_m`` and
``anchor_sigma_deg``. All anchor epochs share that one prior (each weighs 1 / their
number): the home pose is one fact, not one per frame. The stores are bounded
(``max_pair_epochs`` per camera pair, ``max_single_epochs`` and ``max_anchor_epochs`` per
camera; the oldest go first), so memory is fixed.

Motion. The epochs in time order form a chain: consecutive ones at most ``link_max_s``
apart are tied by a constant-velocity model (the pose moves by the mean of the two
velocities times the gap, the velocity by the epochs' own centripetal acceleration w x v
times the gap), within an unmodelled acceleration of ``link_accel_sigma_mps2`` and
``link_yaw_accel_sigma_rad_s2`` and the epochs' timing error ``time_sigma_s``. The chain
carries one camera's view of the winder to the next camera's across a hand-over even when
they never see it at the same time (one camera awake), and it is what the tracker's filter
also assumes. Each epoch starts from its own frame (its markers back-projected to their
plane through the current camera) and the velocity of its camera's neighbouring epochs,
never from the tracker's estimate, which cameras that are off can put centimetres and a
jump away.

Solve (``solve``, every ``solve_period_s`` of data once ``min_frames`` are stored): robust
Levenberg-Marquardt over every camera's pose (rotation about world axes, position) and every
epoch, a sparse direct solve with the epochs in time order (a narrow band) and the cameras
last (the border). Residuals: each labelled marker's pixel error over ``pixel_sigma_px``
(plus the pixel motion times ``time_sigma_s``), soft_l1 at ``loss_scale_px``; a frame whose
worst marker is off by more than ``gate_px`` after the adjustment is dropped and the
adjustment repeated. Priors: each camera's position within ``position_prior_sigma_m`` per
axis and its rotation within ``rotation_prior_sigma_deg`` per axis of the rig file (how well
the site was surveyed). Markers lie in the plane z = the route's height.

What the winder's markers determine (and what they do not), with the intrinsics known:

* one camera alone: its height above the marker plane (from the markers' spacing) and,
  weakly, its tilt (perspective); never its horizontal position or its yaw, which trade
  exactly against the winder's planar pose, and a tilt trades nearly with a horizontal move;
* two cameras seeing the winder at once, or one after the other through the motion chain:
  their relative pose;
* the rig as a whole: its planar placement (x, y, yaw of every camera together) is not in
  the images at all. The home pose sets it (anchor epochs); without them the priors hold it
  at the rig file's mean, i.e. to about a camera's apparent offset (its position error plus
  its height times its tilt error) over the square root of the number of cameras seen.
  A camera's along-track position and a constant error of its stamps trade at the winder's
  speed (absorbed together).

Units: m, rad, s, px. Frames: ``map`` (z up); camera rotation = optical frame -> world.
"""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass, replace
import math

import numpy as np
from scipy import sparse
from scipy.sparse import linalg as splinalg
from scipy.spatial.transform import Rotation

from lsvls_core.camera import PinholeCamera
from lsvls_core.config import require_positive
from lsvls_core.rig import Site
from rig_calibration.world_frame import label_winder

#: Frames kept for pairing (s): a frame older than this behind the newest is not paired.
RECENT_S = 0.05
#: Unknowns per epoch: x, y, theta, vx, vy, w.
EPOCH_DIM = 6


@dataclass(frozen=True)
class ContinuousCalibrationConfig:
    """Settings of ``ContinuousCalibrator`` (module doc); units in the names."""

    position_prior_sigma_m: float = 0.02
    rotation_prior_sigma_deg: float = 1.0
    pixel_sigma_px: float = 1.0
    time_sigma_s: float = 0.001
    pair_window_s: float = 0.006
    single_period_s: float = 0.05
    max_pair_epochs: int = 600
    max_single_epochs: int = 400
    solve_period_s: float = 2.0
    min_frames: int = 60
    loss_scale_px: float = 3.0
    gate_px: float = 12.0
    max_iterations: int = 30
    label_tolerance: float = 0.3
    link_max_s: float = 0.25
    link_accel_sigma_mps2: float = 0.5
    link_yaw_accel_sigma_rad_s2: float = 0.5
    anchor: bool = True
    anchor_radius_m: float = 0.15
    anchor_still_px: float = 1.5
    anchor_still_s: float = 0.1
    anchor_sigma_m: float = 0.001
    anchor_sigma_deg: float = 0.1
    anchor_speed_sigma_mps: float = 0.005
    max_anchor_epochs: int = 100

    def __post_init__(self) -> None:
        for name in ('position_prior_sigma_m', 'rotation_prior_sigma_deg', 'pixel_sigma_px',
                     'time_sigma_s', 'pair_window_s', 'single_period_s', 'solve_period_s',
                     'loss_scale_px', 'gate_px', 'label_tolerance', 'link_max_s',
                     'link_accel_sigma_mps2', 'link_yaw_accel_sigma_rad_s2',
                     'anchor_radius_m', 'anchor_still_px',
                     'anchor_still_s', 'anchor_sigma_m', 'anchor_sigma_deg',
                     'anchor_speed_sigma_mps'):
            require_positive('continuous calibration', name, getattr(self, name))
        for name in ('max_pair_epochs', 'max_single_epochs', 'min_frames', 'max_iterations',
                     'max_anchor_epochs'):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f'continuous calibration: {name} must be an integer >= 1, '
                                 f'got {value!r}')


@dataclass(frozen=True)
class _Frame:
    ident: int
    camera: int            # index into the site's cameras
    t: float               # capture time, s
    pixels: np.ndarray     # (3, 2) p1, p2, p3, px
    state: np.ndarray      # (6,) x, y, theta, vx, vy, w of the tracker at t


@dataclass(frozen=True)
class CalibrationSolution:
    """One solve's result.

    cameras : the corrected cameras, in the site's order (intrinsics unchanged)
    position_sigma_m, rotation_sigma_deg : (C,) marginal 1-sigma of each camera's position
        (largest axis) and rotation (largest axis) after the solve
    rms_px : (C,) reprojection RMS (over u and v) of each camera's kept markers, NaN = none
    frames : (C,) frames of each camera in the solve; dropped: frames over ``gate_px``
    pair_epochs, single_epochs, anchor_epochs, links : in the solve; iterations, cost : of
        the last Levenberg-Marquardt
    """

    cameras: tuple[PinholeCamera, ...]
    position_sigma_m: np.ndarray
    rotation_sigma_deg: np.ndarray
    rms_px: np.ndarray
    frames: np.ndarray
    dropped: int
    pair_epochs: int
    single_epochs: int
    anchor_epochs: int
    links: int
    iterations: int
    cost: float


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angles (rad) wrapped to [-pi, pi)."""
    return (np.asarray(angle) + math.pi) % (2.0 * math.pi) - math.pi


def _skew(v: np.ndarray) -> np.ndarray:
    """(..., 3) -> (..., 3, 3) cross-product matrices."""
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def _solve_spd(h: sparse.csc_matrix, rhs: np.ndarray, order: np.ndarray) -> np.ndarray:
    """Solve the symmetric positive definite ``h`` x = ``rhs`` with the unknowns permuted to
    ``order`` (a band plus a border: no fill-in beyond them).
    """
    hp = h[order][:, order].tocsc()
    lu = splinalg.splu(hp, permc_spec='NATURAL', diag_pivot_thresh=0.0,
                       options={'SymmetricMode': True})
    out = np.empty(rhs.shape, dtype=float)
    out[order] = lu.solve(np.ascontiguousarray(rhs[order]))
    return out


class _Problem:
    """The arrays of one solve: frames (F), epochs (E), links (L), cameras (C)."""

    def __init__(self, cal: ContinuousCalibrator, epochs: list[tuple[_Frame, ...]],
                 anchors: int) -> None:
        cfg = cal.config
        frames = [(e, f) for e, members in enumerate(epochs) for f in members]
        self.n_epochs = len(epochs)
        self.cam = np.array([f.camera for _, f in frames], dtype=int)
        self.ep = np.array([e for e, _ in frames], dtype=int)
        ref = [members[0] for members in epochs]
        times = np.array([r.t for r in ref])
        self.dt = np.array([f.t - ref[e].t for e, f in frames])
        self.pixels = np.array([f.pixels for _, f in frames])
        self.states = np.array([r.state for r in ref]).reshape(-1, EPOCH_DIM)
        # start each epoch's pose from its own first frame seen through the current camera
        # (its markers back-projected to their plane, the layout fitted), not from the
        # tracker's estimate, which cameras that are off can put centimetres away
        self.states[:, :3] = cal.frame_poses([r.camera for r in ref],
                                             np.array([r.pixels for r in ref]),
                                             self.states[:, :3])
        # and its velocity from the neighbouring epochs of the same camera (the tracker's
        # velocity, a filter's, can be far off while the cameras are)
        ref_cam = np.array([r.camera for r in ref], dtype=int)
        for k in np.unique(ref_cam):
            idx = np.flatnonzero(ref_cam == k)
            idx = idx[np.argsort(times[idx], kind='stable')]
            if len(idx) < 2:
                continue
            prev = np.r_[idx[0], idx[:-1]]
            nxt = np.r_[idx[1:], idx[-1]]
            span = times[nxt] - times[prev]
            ok = (span > 1e-3) & (span <= 0.3)
            step = self.states[nxt, :3] - self.states[prev, :3]
            step[:, 2] = _wrap(step[:, 2])
            self.states[idx[ok], 3:] = step[ok] / span[ok, None]
        self.height = cal.height_m
        self.body = cal.body_points
        self.keep = np.ones(len(self.ep), dtype=bool)
        # pixel sigma^2 per frame: the noise and the image motion over the timing error
        state = self.states[self.ep]
        depth = np.maximum(cal.heights[self.cam], 0.5)
        image_speed = np.hypot(state[:, 3], state[:, 4]) * cal.focal[self.cam] / depth
        self.pixel_var = cfg.pixel_sigma_px ** 2 + (image_speed * cfg.time_sigma_s) ** 2
        # the home pose: one prior (and at rest) shared among the anchor epochs
        share = 1.0 / max(anchors, 1)
        sig = np.array([cfg.anchor_sigma_m, cfg.anchor_sigma_m, math.radians(cfg.anchor_sigma_deg),
                        cfg.anchor_speed_sigma_mps, cfg.anchor_speed_sigma_mps,
                        cfg.anchor_speed_sigma_mps])
        self.anchor_weight = np.zeros((self.n_epochs, EPOCH_DIM))
        self.anchor_weight[:anchors] = share / sig ** 2
        self.anchor_state = np.r_[cal.start_pose, 0.0, 0.0, 0.0]
        # the motion chain
        order = np.argsort(times, kind='stable')
        self.time_order = order
        gap = np.diff(times[order])
        ok = gap <= cfg.link_max_s
        self.link_i, self.link_j = order[:-1][ok], order[1:][ok]
        dt = gap[ok]
        self.link_dt = dt
        mid = 0.5 * (self.states[self.link_i] + self.states[self.link_j])
        acc = np.array([cfg.link_accel_sigma_mps2, cfg.link_accel_sigma_mps2,
                        cfg.link_yaw_accel_sigma_rad_s2])
        rate = np.abs(mid[:, 3:6])
        pos_var = (acc[None] * dt[:, None] ** 2) ** 2 / 20.0 \
            + 2.0 * (rate * cfg.time_sigma_s) ** 2 + 1e-12
        vel_var = (acc[None] * dt[:, None]) ** 2 / 3.0 + 1e-10
        self.link_weight = 1.0 / np.column_stack([pos_var, vel_var])

    def points(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(F, 3, 3) world marker points of every frame and (F, 3, 3) their d/d theta."""
        st = states[self.ep]
        dt = self.dt
        x = st[:, 0] + st[:, 3] * dt
        y = st[:, 1] + st[:, 4] * dt
        th = st[:, 2] + st[:, 5] * dt
        c, s = np.cos(th)[:, None], np.sin(th)[:, None]
        bx, by = self.body[None, :, 0], self.body[None, :, 1]
        rx, ry = c * bx - s * by, s * bx + c * by
        pts = np.stack([x[:, None] + rx, y[:, None] + ry,
                        np.full(rx.shape, self.height)], axis=2)
        d_theta = np.stack([-ry, rx, np.zeros(rx.shape)], axis=2)
        return pts, d_theta

    def links(self, states: np.ndarray) -> np.ndarray:
        """(L, 6) motion residuals: pose step minus mean velocity x gap; velocity step minus
        the expected acceleration x gap.
        """
        a, b = states[self.link_i], states[self.link_j]
        dt = self.link_dt[:, None]
        pos = b[:, :3] - a[:, :3] - 0.5 * (a[:, 3:] + b[:, 3:]) * dt
        pos[:, 2] = _wrap(pos[:, 2])
        # the expected acceleration: centripetal, w x v, of the epochs' own mean state (held
        # constant in the Jacobian)
        mid = 0.5 * (a + b)
        accel = np.column_stack([-mid[:, 5] * mid[:, 4], mid[:, 5] * mid[:, 3],
                                 np.zeros(len(mid))])
        vel = b[:, 3:] - a[:, 3:] - accel * dt
        return np.column_stack([pos, vel])

    def anchor_residual(self, states: np.ndarray) -> np.ndarray:
        """(E, 6) epoch state minus the home state (weights zero except anchor epochs)."""
        out = states - self.anchor_state
        out[:, 2] = _wrap(out[:, 2])
        return out


class ContinuousCalibrator:
    """Keeps the cameras' poses right from the tracked winder (module doc)."""

    def __init__(self, site: Site, config: ContinuousCalibrationConfig | None = None) -> None:
        self.config = cfg = config or ContinuousCalibrationConfig()
        self.site = site
        self._index = {c.camera_id: k for k, c in enumerate(site.cameras)}
        self.height_m = float(site.route.height)
        self.body_points = site.markers.body_points
        d = site.markers.pairwise_distances
        self._apex_ratio = d[(0, 1)] / d[(0, 2)]
        n = len(site.cameras)
        self._p0 = np.array([c.position for c in site.cameras], dtype=float)
        self._r0 = np.array([c.rotation for c in site.cameras], dtype=float)
        self.positions = self._p0.copy()          # (C, 3) m, the current estimate
        self.rotations = self._r0.copy()          # (C, 3, 3) optical -> world
        self._current: tuple[PinholeCamera, ...] | None = None   # cameras() of these
        self._fx = np.array([c.fx for c in site.cameras])
        self._fy = np.array([c.fy for c in site.cameras])
        self._cx = np.array([c.cx for c in site.cameras])
        self._cy = np.array([c.cy for c in site.cameras])
        self._dist = np.array([c.distortion for c in site.cameras], dtype=float)
        self.focal = 0.5 * (self._fx + self._fy)
        self.heights = self._p0[:, 2] - self.height_m
        self._recent: deque[_Frame] = deque()
        self._paired: set[int] = set()
        self._pairs: dict[tuple[int, int], deque] = {}
        self._singles = [deque(maxlen=cfg.max_single_epochs) for _ in range(n)]
        self._history: list[deque] = [deque() for _ in range(n)]   # (t, pixels) per camera
        self._anchors = [deque(maxlen=cfg.max_anchor_epochs) for _ in range(n)]
        start = site.route.state_at(0.0)
        self.start_pose = np.array([start[0], start[1], start[3]])
        self._last_single = np.full(n, -math.inf)
        self._next_id = 0
        self._stored = 0
        self._next_solve_t = -math.inf
        self.counters: Counter[str] = Counter({k: 0 for k in (
            'frames', 'unknown_camera', 'bad_input', 'no_winder', 'unlabelled', 'pair_epochs',
            'single_epochs', 'anchor_epochs', 'solves', 'dropped_frames')})
        self.last_solution: CalibrationSolution | None = None

    # ------------------------------------------------------------------ data
    def add(self, camera_id: int, t: float, blobs: np.ndarray,
            state: np.ndarray | None = None) -> bool:
        """Store one frame (module doc); True when it was kept. ``t``: its capture time (s);
        ``blobs``: (K, 2+) px; ``state``: (6,) x, y, theta, vx, vy, w of the tracker at
        ``t``, or None (it is only a fallback: an epoch starts from its own frame and its
        camera's neighbouring frames).
        """
        cfg = self.config
        self.counters['frames'] += 1
        k = self._index.get(camera_id)
        if k is None:
            self.counters['unknown_camera'] += 1
            return False
        blobs = np.asarray(blobs, dtype=float)
        state = np.zeros(EPOCH_DIM) if state is None else np.asarray(state, dtype=float)
        if blobs.ndim != 2 or blobs.shape[1] < 2 or not math.isfinite(t) \
                or state.shape != (6,) or not np.isfinite(state).all():
            self.counters['bad_input'] += 1
            return False
        finite = blobs[np.isfinite(blobs[:, :2]).all(axis=1), :2]
        pixels = label_winder(finite, self._apex_ratio, cfg.label_tolerance) \
            if len(finite) >= 3 else None
        if pixels is None:
            self.counters['no_winder' if len(finite) < 3 else 'unlabelled'] += 1
            return False
        frame = _Frame(self._next_id, k, float(t), pixels, state.copy())
        self._next_id += 1
        while self._recent and self._recent[0].t < t - RECENT_S:
            self._paired.discard(self._recent.popleft().ident)
        partner = None
        for other in self._recent:
            if other.camera != k and other.ident not in self._paired \
                    and abs(other.t - t) <= cfg.pair_window_s \
                    and (partner is None or abs(other.t - t) < abs(partner.t - t)):
                partner = other
        kept = False
        history = self._history[k]
        while history and history[0][0] < t - 2.0 * cfg.anchor_still_s:
            history.popleft()
        still = bool(history) and history[0][0] <= t - cfg.anchor_still_s and float(
            np.max(np.hypot(*(pixels - history[0][1]).T))) < cfg.anchor_still_px
        history.append((float(t), pixels))
        at_home = False
        if cfg.anchor and still:
            # where this camera sees it (not the tracker, which inconsistent cameras move)
            pose = self.frame_poses([k], pixels[None], state[None, :3])[0]
            at_home = math.hypot(*(pose[:2] - self.start_pose[:2])) < cfg.anchor_radius_m
        if at_home:
            self._anchors[k].append((frame,))
            self.counters['anchor_epochs'] += 1
            self._stored += 1
            return True
        if partner is not None:
            first, second = sorted((partner, frame), key=lambda f: f.t)
            key = (min(k, partner.camera), max(k, partner.camera))
            store = self._pairs.setdefault(key, deque(maxlen=cfg.max_pair_epochs))
            store.append((first, second))
            self._paired.add(partner.ident)
            self._paired.add(frame.ident)
            self.counters['pair_epochs'] += 1
            kept = True
        elif t - self._last_single[k] >= cfg.single_period_s:
            self._singles[k].append((frame,))
            self._last_single[k] = t
            self.counters['single_epochs'] += 1
            kept = True
        self._recent.append(frame)
        self._stored += kept
        return kept

    def due(self, t: float) -> bool:
        """True when a solve is due at data time ``t`` s (``solve_period_s``, ``min_frames``)."""
        return self._stored >= self.config.min_frames and t >= self._next_solve_t

    def _epochs(self) -> tuple[list[tuple[_Frame, ...]], int]:
        """Every stored epoch, the anchor epochs first, and how many are anchors."""
        paired = {f.ident for store in self._pairs.values() for e in store for f in e}
        out = [e for store in self._anchors for e in store]
        anchors = len(out)
        out += [e for store in self._pairs.values() for e in store]
        out += [e for store in self._singles for e in store if e[0].ident not in paired]
        return out, anchors

    def frame_poses(self, cams: list[int], pixels: np.ndarray, fallback: np.ndarray
                    ) -> np.ndarray:
        """(N, 3) x, y, theta of the winder from single frames: camera indices ``cams``,
        labelled pixels (N, 3, 2), through the current camera estimates; ``fallback`` (N, 3)
        where a frame gives none (a ray missing the plane).
        """
        out = np.array(fallback, dtype=float, copy=True)
        cams = np.asarray(cams, dtype=int)
        body = self.body_points[:, :2]
        body_c = body - body.mean(axis=0)
        current = self.cameras()
        for k in np.unique(cams):
            sel = np.flatnonzero(cams == k)
            pts = current[k].pixel_to_plane(pixels[sel].reshape(-1, 2), self.height_m)
            pts = pts[:, :2].reshape(len(sel), 3, 2)
            ok = np.isfinite(pts).all(axis=(1, 2))
            centre = pts.mean(axis=1)
            cov = np.einsum('nki,kj->nij', pts - centre[:, None], body_c)
            theta = np.arctan2(cov[:, 1, 0] - cov[:, 0, 1], cov[:, 0, 0] + cov[:, 1, 1])
            c, s_ = np.cos(theta), np.sin(theta)
            mean_b = body.mean(axis=0)
            origin = centre - np.column_stack([c * mean_b[0] - s_ * mean_b[1],
                                               s_ * mean_b[0] + c * mean_b[1]])
            out[sel[ok], :2] = origin[ok]
            out[sel[ok], 2] = theta[ok]
        return out

    # ------------------------------------------------------------------ model
    def _project(self, cam: np.ndarray, xc: np.ndarray) -> np.ndarray:
        """(F, 3, 2) pixels of optical-frame points ``xc`` (F, 3, 3) of cameras ``cam`` (F,)."""
        x = xc[..., 0] / xc[..., 2]
        y = xc[..., 1] / xc[..., 2]
        k1, k2, p1, p2, k3 = (self._dist[cam, i][:, None] for i in range(5))
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        return np.stack([self._fx[cam][:, None] * xd + self._cx[cam][:, None],
                         self._fy[cam][:, None] * yd + self._cy[cam][:, None]], axis=2)

    def _evaluate(self, prob: _Problem, positions: np.ndarray, rotations: np.ndarray,
                  states: np.ndarray, jacobians: bool):
        """Residuals (F, 3, 2) px (None when a point is behind a camera) and, with
        ``jacobians``, d/d camera (F, 3, 2, 6: rotation about world axes, position) and
        d/d epoch (F, 3, 2, 6).
        """
        cam = prob.cam
        r_cw = np.transpose(rotations[cam], (0, 2, 1))          # (F, 3, 3)
        pts, d_theta = prob.points(states)
        d = pts - positions[cam][:, None, :]                      # (F, 3, 3)
        xc = np.einsum('fij,fkj->fki', r_cw, d)
        if np.any(xc[..., 2] <= 1e-6):
            return None
        pix = self._project(cam, xc)
        res = pix - prob.pixels
        if not jacobians:
            return res
        # d pixel / d optical point, numerically (distortion included)
        d_pix = np.empty(xc.shape[:2] + (2, 3))
        step = 1e-6 * np.maximum(np.abs(xc[..., 2]), 1.0)
        for i in range(3):
            moved = xc.copy()
            moved[..., i] += step
            d_pix[..., i] = (self._project(cam, moved) - pix) / step[..., None]
        # xc = R_cw (X - p); a world rotation eps of the camera (R_wc <- Exp(eps) R_wc) moves
        # it by R_cw [X - p]x eps, a position step by -R_cw
        d_rot = np.einsum('fij,fkjl->fkil', r_cw, _skew(d))
        d_pos = -np.broadcast_to(r_cw[:, None], d_rot.shape)
        j_cam = np.einsum('fkab,fkbc->fkac', d_pix, np.concatenate([d_rot, d_pos], axis=3))
        d_point = np.einsum('fkab,fbc->fkac', d_pix, r_cw)        # (F, 3, 2, 3) world
        j_pose = np.stack([d_point[..., 0], d_point[..., 1],
                           np.einsum('fkab,fkb->fka', d_point, d_theta)], axis=3)
        j_ep = np.concatenate([j_pose, j_pose * prob.dt[:, None, None, None]], axis=3)
        return res, j_cam, j_ep

    def _prior(self, positions: np.ndarray, rotations: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        """(C, 6) prior residuals (rotation, position; in prior sigmas) and (6,) 1/sigma."""
        cfg = self.config
        rot = Rotation.from_matrix(np.einsum('cij,ckj->cik', rotations, self._r0)).as_rotvec()
        inv = np.r_[np.full(3, 1.0 / math.radians(cfg.rotation_prior_sigma_deg)),
                    np.full(3, 1.0 / cfg.position_prior_sigma_m)]
        return np.column_stack([rot, positions - self._p0]) * inv, inv

    def _robust(self, prob: _Problem, res: np.ndarray) -> tuple[float, np.ndarray]:
        """soft_l1 cost of the kept frames' markers (in sigmas^2) and weights (F, 3)."""
        scale = self.config.loss_scale_px
        z = np.sum(res ** 2, axis=2) / scale ** 2
        rho = 2.0 * scale ** 2 * (np.sqrt(1.0 + z) - 1.0) / prob.pixel_var[:, None]
        w = np.where(prob.keep[:, None], 1.0 / np.sqrt(1.0 + z), 0.0) / prob.pixel_var[:, None]
        return float(np.sum(rho[prob.keep])), w

    def _cost(self, prob: _Problem, positions, rotations, states) -> float:
        res = self._evaluate(prob, positions, rotations, states, False)
        if res is None:
            return math.inf
        cost, _ = self._robust(prob, res)
        prior, _ = self._prior(positions, rotations)
        return (cost + float(np.sum(prior ** 2))
                + float(np.sum(prob.anchor_weight * prob.anchor_residual(states) ** 2))
                + float(np.sum(prob.link_weight * prob.links(states) ** 2)))

    def _normal(self, prob: _Problem, positions, rotations, states
                ) -> tuple[sparse.csc_matrix, np.ndarray]:
        """The Gauss-Newton normal equations (H, g): cameras first (6 each: world rotation,
        position), then the epochs (6 each: x, y, theta, vx, vy, w).
        """
        n_cam = len(self.site.cameras)
        n_c, m = 6 * n_cam, EPOCH_DIM
        evaluated = self._evaluate(prob, positions, rotations, states, True)
        if evaluated is None:
            return None
        res, j_cam, j_ep = evaluated
        _, w = self._robust(prob, res)
        a_f = np.einsum('fkai,fk,fkaj->fij', j_cam, w, j_cam)
        b_f = np.einsum('fkai,fk,fkaj->fij', j_cam, w, j_ep)
        d_f = np.einsum('fkai,fk,fkaj->fij', j_ep, w, j_ep)
        gc_f = np.einsum('fkai,fk,fka->fi', j_cam, w, res)
        ge_f = np.einsum('fkai,fk,fka->fi', j_ep, w, res)
        a = np.zeros((n_cam, 6, 6))
        np.add.at(a, prob.cam, a_f)
        prior, inv = self._prior(positions, rotations)
        a += np.diag(inv ** 2)[None]
        gc = np.zeros((n_cam, 6))
        np.add.at(gc, prob.cam, gc_f)
        gc += prior * inv[None]
        ge = np.zeros((prob.n_epochs, m))
        np.add.at(ge, prob.ep, ge_f)
        ge += prob.anchor_weight * prob.anchor_residual(states)
        # links: r = J_i s_i + J_j s_j (+ const), J_i = [[-I, -dt/2 I], [0, -I]],
        # J_j = [[I, -dt/2 I], [0, I]]
        link = prob.links(states)
        lw = prob.link_weight
        n_l = len(link)
        eye = np.eye(3)
        half = -0.5 * prob.link_dt[:, None, None] * eye
        j_i = np.zeros((n_l, m, m))
        j_i[:, :3, :3], j_i[:, :3, 3:], j_i[:, 3:, 3:] = -eye, half, -eye
        j_j = np.zeros((n_l, m, m))
        j_j[:, :3, :3], j_j[:, :3, 3:], j_j[:, 3:, 3:] = eye, half, eye
        np.add.at(ge, prob.link_i, np.einsum('lri,lr,lr->li', j_i, lw, link))
        np.add.at(ge, prob.link_j, np.einsum('lri,lr,lr->li', j_j, lw, link))
        rows, cols, vals = [], [], []

        def block(r0: np.ndarray, c0: np.ndarray, mat: np.ndarray) -> None:
            rr = r0[:, None, None] + np.arange(mat.shape[1])[None, :, None]
            cc = c0[:, None, None] + np.arange(mat.shape[2])[None, None, :]
            rows.append(np.broadcast_to(rr, mat.shape).ravel())
            cols.append(np.broadcast_to(cc, mat.shape).ravel())
            vals.append(mat.ravel())

        block(6 * np.arange(n_cam), 6 * np.arange(n_cam), a)
        fc, fe = 6 * prob.cam, n_c + m * prob.ep
        block(fc, fe, b_f)
        block(fe, fc, np.transpose(b_f, (0, 2, 1)))
        block(fe, fe, d_f)
        ep0 = n_c + m * np.arange(prob.n_epochs)
        block(ep0, ep0, prob.anchor_weight[:, :, None] * np.eye(m))
        li, lj = n_c + m * prob.link_i, n_c + m * prob.link_j
        block(li, li, np.einsum('lri,lr,lrj->lij', j_i, lw, j_i))
        block(lj, lj, np.einsum('lri,lr,lrj->lij', j_j, lw, j_j))
        cross = np.einsum('lri,lr,lrj->lij', j_i, lw, j_j)
        block(li, lj, cross)
        block(lj, li, np.transpose(cross, (0, 2, 1)))
        n = n_c + m * prob.n_epochs
        h = sparse.csc_matrix((np.concatenate(vals), (np.concatenate(rows),
                                                      np.concatenate(cols))), shape=(n, n))
        return h, np.concatenate([gc.ravel(), ge.ravel()])

    def _ordering(self, prob: _Problem) -> np.ndarray:
        """Unknowns in the order that keeps the factor sparse: the epochs in time order (the
        motion chain makes that a narrow band), then the cameras (the border).
        """
        n_c = 6 * len(self.site.cameras)
        ep = n_c + EPOCH_DIM * prob.time_order[:, None] + np.arange(EPOCH_DIM)[None, :]
        return np.concatenate([ep.ravel(), np.arange(n_c)])

    def _step(self, prob, positions, rotations, states, damping, normal):
        n_cam = len(self.site.cameras)
        h, g = normal
        damped = h + sparse.diags(damping * h.diagonal() + 1e-12, format='csc')
        step = -_solve_spd(damped, g, self._ordering(prob))
        dc = step[:6 * n_cam].reshape(n_cam, 6)
        de = step[6 * n_cam:].reshape(-1, EPOCH_DIM)
        new_rot = np.einsum('cij,cjk->cik', Rotation.from_rotvec(dc[:, :3]).as_matrix(),
                            rotations)
        return positions + dc[:, 3:], new_rot, states + de

    def _adjust(self, prob: _Problem, positions, rotations, states):
        cfg = self.config
        cost = self._cost(prob, positions, rotations, states)
        damping, iterations = 1e-4, 0
        while iterations < cfg.max_iterations:
            iterations += 1
            improved = False
            normal = self._normal(prob, positions, rotations, states)
            if normal is None:
                break
            while damping < 1e6:
                cand = self._step(prob, positions, rotations, states, damping, normal)
                new_cost = self._cost(prob, *cand)
                if new_cost < cost:
                    gain = (cost - new_cost) / max(cost, 1e-300)
                    positions, rotations, states = cand
                    cost = new_cost
                    damping = max(damping / 3.0, 1e-9)
                    improved = True
                    break
                damping *= 4.0
            if not improved or gain < 1e-9:
                break
        return positions, rotations, states, cost, iterations

    # ------------------------------------------------------------------ solve
    def solve(self, t: float | None = None) -> CalibrationSolution | None:
        """Adjust the cameras to the stored frames (module doc); None when nothing is stored
        or the adjustment failed (the cameras are then left as they were). ``t`` (s): the
        data time, for ``due``.
        """
        cfg = self.config
        if t is not None:
            self._next_solve_t = t + cfg.solve_period_s
        epochs, anchors = self._epochs()
        if not epochs:
            return None
        prob = _Problem(self, epochs, anchors)
        positions, rotations = self.positions.copy(), self.rotations.copy()
        states = prob.states.copy()
        positions, rotations, states, cost, iterations = self._adjust(
            prob, positions, rotations, states)
        res = self._evaluate(prob, positions, rotations, states, False)
        if res is None:
            return None
        worst = np.max(np.hypot(res[..., 0], res[..., 1]), axis=1)
        prob.keep = worst <= cfg.gate_px
        dropped = int(np.sum(~prob.keep))
        if dropped:
            positions, rotations, states, cost, more = self._adjust(
                prob, positions, rotations, states)
            iterations += more
            res = self._evaluate(prob, positions, rotations, states, False)
            if res is None:
                return None
        self.positions, self.rotations = positions, rotations
        self._current = None
        self.counters['solves'] += 1
        self.counters['dropped_frames'] += dropped
        n_cam = len(self.site.cameras)
        normal = self._normal(prob, positions, rotations, states)
        if normal is None:
            return None
        h = normal[0]
        cols = _solve_spd(h + sparse.identity(h.shape[0], format='csc') * 1e-12,
                          np.eye(h.shape[0], 6 * n_cam), self._ordering(prob))[:6 * n_cam]
        blocks = np.array([cols[6 * c:6 * c + 6, 6 * c:6 * c + 6] for c in range(n_cam)])
        diag = np.sqrt(np.maximum(np.einsum('cii->ci', blocks), 0.0))
        sq = np.sum(res ** 2, axis=(1, 2))
        count = np.bincount(prob.cam[prob.keep], minlength=n_cam)
        sums = np.bincount(prob.cam[prob.keep], weights=sq[prob.keep], minlength=n_cam)
        with np.errstate(invalid='ignore', divide='ignore'):
            rms = np.sqrt(sums / (6.0 * count))
        solution = CalibrationSolution(
            cameras=self.cameras(), position_sigma_m=diag[:, 3:].max(axis=1),
            rotation_sigma_deg=np.degrees(diag[:, :3].max(axis=1)), rms_px=rms,
            frames=np.bincount(prob.cam, minlength=n_cam), dropped=dropped,
            pair_epochs=int(sum(len(e) == 2 for e in epochs)),
            single_epochs=int(sum(len(e) == 1 for e in epochs)) - anchors,
            anchor_epochs=anchors, links=len(prob.link_dt), iterations=iterations, cost=cost)
        self.last_solution = solution
        return solution

    def cameras(self) -> tuple[PinholeCamera, ...]:
        """The site's cameras with the current pose estimates (built once per solve)."""
        if self._current is None:
            self._current = tuple(replace(cam, position=self.positions[k].copy(),
                                          rotation=self.rotations[k].copy())
                                  for k, cam in enumerate(self.site.cameras))
        return self._current
