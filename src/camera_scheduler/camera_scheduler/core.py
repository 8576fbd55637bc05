"""ROS-free camera scheduler: for every camera, activate, keep or deactivate (paper section 3.3).

Inputs (time is float seconds on one clock, e.g. the ROS clock of the node):

* ``update_estimate(WinderEstimate)`` -- the winder state from the EKF;
* ``on_frame(camera_id, t, blobs)`` -- every frame a camera delivers ((K, 3) rows u, v, size);
* ``set_wake_up_time(camera_id, seconds)`` -- a wake-up time measured by the driver;
* ``step(t)`` -- decide, returns one ``Decision`` per camera.

Each camera is in one of four states: ``ASLEEP`` (enable false), ``WAKING`` (enabled,
no frame since the wake command yet), ``AWAKE`` (enabled, frames arriving; it is
*delivering* when a good frame -- three blobs consistent with the prediction --
arrived within ``good_frame_timeout_s``) and ``FAILED`` (switched off until
``retry_after_s`` has passed).

Policies (``SchedulerConfig.policy``) only differ in the visibility oracle:

* ``footprint``: project the three markers of the predicted pose into every camera
  (``visibility.FootprintModel``) with ``k_sigma`` standard deviations of their
  projection. A camera *enters* when the markers, within ``k_sigma`` sigma, can be
  ``wake_margin_px`` inside its image (the *may* clearance) at some time within its
  wake-up horizon (the wake-up time of that camera + ``horizon_margin_s``) and the
  markers are not moving out of it (clearance at the end of the horizon >= now); it
  *stays* while the *may* clearance now is >= ``sleep_margin_px`` (<
  ``wake_margin_px``: hysteresis). Failure checks and replacements use the *must*
  clearance (all markers inside even ``k_sigma`` sigma off), so a camera is only
  blamed, or relied on, when it certainly sees the markers.
* ``sector``: the paper's theta-sector table (``sector.derive_sector_table``):
  enters when a predicted azimuth within the horizon is in one of its sectors,
  stays while the azimuth now is within ``sector_hysteresis_deg`` of them.

Shared rules, in order, at every ``step``:

1. failure: an enabled camera that has had its wake-up horizon and surely sees
   the markers (must clearance >= ``fail_margin_px``, footprint model for both
   policies) but delivers no good frame for ``fail_frames`` frame periods -- when
   it delivers frames, only while another camera's frames confirm the estimate
   (else the estimate is as likely wrong as the camera:
   ``unconfirmed_failure_checks`` counts these) -- or that delivers no frame at all
   within max(``wake_timeout_s``, horizon) of its wake command, is marked FAILED and
   switched off; after ``retry_after_s`` it is ASLEEP again and may be woken. Before
   that it is *suspect* (no good frame for ``suspect_frames`` periods, or no frame by its
   wake-up time + ``wake_grace_s``): it does not count as covering in rule 6, so a
   replacement is woken at once. A silence that the other delivering cameras share is
   the host's (a starved process), not the camera's: up to ``stall_grace_s`` of it is
   not counted against any camera (waking more cameras would only add load). With
   ``hold_failed`` a camera that had delivered stays on (held, reported failed) while
   fewer than ``min_cameras`` others deliver and surely see the markers, is recovered at
   its next good frame, and rule 6 wakes such a camera again as last resort when no spare
   sees the markers.
2. search: no fix yet, estimate older than ``odom_timeout_s`` or position sigma
   above ``lost_sigma_m``. The winder is somewhere in a disc about the start pose
   (``initial_pose``, else the route's pose at t = 0) or the last estimate, of
   radius ``k_sigma`` sigma + ``search_speed_m_s`` x the time since then. At most
   ``max_search_cameras`` cameras (at least ``min_cameras``) are awake: those that
   deliver frames with three blobs (*found*) and the cameras that see the place
   their blobs give on the marker plane, else -- the cameras that delivered before
   the loss first -- the cameras that see most of the disc (nominal clearance >=
   ``wake_margin_px`` at its sample points, Gaussian weights; ties by the distance
   of their view). A camera without a frame with three blobs for
   ``search_dwell_s`` (at least its horizon) makes way for the next best one not
   tried yet (the sweep); when all were tried the sweep starts again on the grown
   disc. Failure checks pause.
3. wake every camera that enters (unless it was released, see 5, or switched
   off less than ``min_off_s`` ago: hysteresis in time against estimate noise).
4. a camera that neither stays nor enters is switched off once it has been on
   ``min_on_s`` -- unless it is delivering and fewer than ``min_cameras`` other
   cameras deliver (handover guard: the outgoing pair stays on until the
   incoming pair delivers).
5. ``early_release``: a delivering camera that will have left its footprint
   ``release_lookahead_s`` from now is switched off (and marked *released*
   until it leaves its footprint) once ``min_cameras`` other cameras have
   delivered for ``handover_hold_s`` and will still see the markers then.
6. replacement: if fewer than ``min_cameras`` enabled cameras stay (e.g. after
   a failure), wake the sleeping cameras that see the markers now, best
   clearance first, released ones included.

With ``plan_coverage`` (footprint policy) rules 3 and 5 are the coverage plan instead
(``coverage``; samples every ``horizon_step_s`` over ``plan_lookahead_s``): at every sample
at least ``min_cameras`` cameras must surely see the markers (must clearance >=
``sleep_margin_px``), one more where the covering views are *weak* (markers surely less than
``weak_margin_px`` inside the image, a view more than ``weak_view_angle_deg`` off the
camera's vertical, or a camera whose good frames lie more than ``weak_residual_px`` RMS from
the prediction). A camera is woken only when the first sample short of cameras is within
its horizon + ``handover_hold_s`` (it then delivers that long before the outgoing camera
leaves): of those that see that sample (nominal clearance >= ``wake_margin_px``), the one
that keeps seeing longest. An enabled camera that is not delivering, or (with
``early_release``) a delivering one, sleeps once the others -- for a delivering one, only
cameras that have delivered for ``handover_hold_s`` -- give every sample up to
``release_lookahead_s`` that it covers what the plan needs, shortest remaining view first.
Rules 1, 2, 4 and 6 stay as above.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
import enum
import math

import numpy as np

from camera_scheduler import coverage
from camera_scheduler.prediction import predict_trajectory, WinderEstimate
from camera_scheduler.sector import derive_sector_table, SectorTable
from camera_scheduler.visibility import FootprintModel, match_residual, pose_on_plane
from lsvls_core.camera import WIIMOTE_MAX_BLOBS
from lsvls_core.config import require_positive
from lsvls_core.rig import Site

POLICIES = ('footprint', 'sector')

#: s: a first ``step`` this far from ``start_time`` (or before it) means the clock changed
#: its base since the scheduler was made; the search then starts at that step
CLOCK_JUMP_S = 60.0


def _unit_disc(rings: int = 4) -> np.ndarray:
    """(1 + 3 r (r + 1), 2) sample points of the unit disc: the centre first, then ``rings``
    rings of 6 k points at radius k / rings (about evenly spread over the area).
    """
    pts = [np.zeros((1, 2))]
    for k in range(1, rings + 1):
        ang = np.arange(6 * k) * (2.0 * math.pi / (6 * k))
        pts.append((k / rings) * np.column_stack([np.cos(ang), np.sin(ang)]))
    return np.concatenate(pts)


_DISC = _unit_disc()
#: weights of the disc's samples: a Gaussian with the disc's edge at 2 sigma (the winder is
#: more likely near the centre than at the bound)
_DISC_WEIGHTS = np.exp(-2.0 * np.sum(_DISC ** 2, axis=1))
_DISC_WEIGHTS /= _DISC_WEIGHTS.sum()
#: radius (m) about a find in which the cameras that see the same place are looked for
_PLACE_RADIUS_M = 0.3
#: px: the coverage plan tests a camera in full only when the markers come within this of
#: its image at some sample of the look-ahead (on the predicted pose)
CULL_PX = 300.0
#: gain of each camera's running mean of its good frames' blob residual (about 20 frames)
_RESIDUAL_GAIN = 0.05


class Action(enum.Enum):
    """The paper's three action states of a camera."""

    ACTIVATE = 'activate'
    KEEP = 'keep'
    DEACTIVATE = 'deactivate'


class CameraState(enum.Enum):
    """What the scheduler knows about a camera."""

    ASLEEP = 'asleep'
    WAKING = 'waking'
    AWAKE = 'awake'
    FAILED = 'failed'


@dataclass(frozen=True)
class Decision:
    """The action for one camera at one step; ``enabled`` is the command after it."""

    camera_id: int
    action: Action
    enabled: bool
    state: CameraState
    reason: str = ''


@dataclass(frozen=True)
class SchedulerConfig:
    """Parameters of the scheduler (units in the names; see docs/camera_scheduler.md)."""

    policy: str = 'footprint'
    wake_up_time_s: float = 0.3
    horizon_margin_s: float = 0.1
    horizon_step_s: float = 0.05
    k_sigma: float = 3.0
    wake_margin_px: float = 10.0
    sleep_margin_px: float = 0.0
    fail_margin_px: float = 60.0
    min_on_s: float = 0.5
    min_off_s: float = 1.0
    min_cameras: int = 2
    early_release: bool = True
    release_lookahead_s: float = 1.0
    handover_hold_s: float = 0.1
    frame_rate_hz: float = 100.0
    fail_frames: int = 25
    suspect_frames: int = 5
    wake_grace_s: float = 0.1
    stall_grace_s: float = 0.25
    hold_failed: bool = True
    retry_after_s: float = 5.0
    wake_timeout_s: float = 1.0
    good_frame_timeout_s: float = 0.1
    blob_gate_px: float = 30.0
    odom_timeout_s: float = 0.5
    lost_sigma_m: float = 0.5
    accel_sigma_mps2: float = 0.2
    yaw_accel_sigma_rad_s2: float = 0.2
    sector_margin_px: float = 10.0
    sector_hysteresis_deg: float = 1.0
    max_search_cameras: int = 4
    search_dwell_s: float = 1.0
    search_speed_m_s: float = 1.0
    plan_coverage: bool = False
    plan_lookahead_s: float = 1.2
    weak_margin_px: float = 40.0
    weak_view_angle_deg: float = 60.0
    weak_residual_px: float = 5.0

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise ValueError(f'policy must be one of {POLICIES}, got {self.policy!r}')
        if self.sleep_margin_px > self.wake_margin_px:
            raise ValueError('sleep_margin_px must not exceed wake_margin_px (hysteresis)')
        for name, value in self.__dict__.items():
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f'{name} must be finite, got {value!r}')
        for name in ('horizon_step_s', 'frame_rate_hz', 'good_frame_timeout_s',
                     'odom_timeout_s', 'lost_sigma_m', 'search_dwell_s'):
            require_positive('scheduler config', name, getattr(self, name))
        for name in ('wake_up_time_s', 'horizon_margin_s', 'k_sigma', 'min_on_s',
                     'min_off_s', 'wake_timeout_s', 'wake_grace_s', 'stall_grace_s',
                     'release_lookahead_s', 'handover_hold_s', 'retry_after_s', 'blob_gate_px',
                     'accel_sigma_mps2', 'yaw_accel_sigma_rad_s2', 'sector_hysteresis_deg',
                     'search_speed_m_s', 'plan_lookahead_s', 'weak_margin_px',
                     'weak_view_angle_deg', 'weak_residual_px'):
            require_positive('scheduler config', name, getattr(self, name), allow_zero=True)
        if (self.min_cameras < 1 or self.fail_frames < 1 or self.suspect_frames < 1
                or self.max_search_cameras < 1):
            raise ValueError('min_cameras, fail_frames, suspect_frames and max_search_cameras '
                             'must be >= 1')


@dataclass
class _Cam:
    camera_id: int
    enabled: bool = False
    t_on: float = -math.inf
    wake_t: float = -math.inf
    t_off: float = -math.inf
    first_frame_t: float | None = None
    last_frame_t: float = -math.inf
    last_good_t: float = -math.inf
    good_since: float | None = None
    expect_start: float | None = None
    failed_until: float | None = None
    failed_t: float = -math.inf          # when it was last marked failed
    suspect: bool = False                # suspect now (rule 1): a replacement is woken
    released: bool = False
    known_off: bool = False
    wake_up_measured: float | None = None
    wake_up_reported: float | None = None
    failures: int = 0
    activations: int = 0
    search_since: float = -math.inf      # start of its dwell in the current search
    tried: bool = False                  # searched its dwell without a find (this round)
    search_blobs: np.ndarray | None = None   # blobs of its last good frame while searching
    residual_px: float = 0.0             # mean blob-to-prediction distance of its good frames


@dataclass
class SchedulerStats:
    """Counters since start (for diagnostics)."""

    steps: int = 0
    activations: int = 0
    deactivations: int = 0
    failures: int = 0
    suspects: int = 0                    # suspect episodes (a replacement is woken at once)
    held_failures: int = 0               # failures kept on: fewer than min_cameras others deliver
    recoveries: int = 0                  # held failed cameras that delivered again
    unconfirmed_failure_checks: int = 0   # per camera and step: no camera confirmed the estimate
    retries: int = 0
    replacements: int = 0
    frames: int = 0
    good_frames: int = 0
    bad_frames: int = 0
    rejected_inputs: int = 0
    #: camera id -> frames of that camera refused by ``on_frame(s)``
    rejected_frames_by_camera: Counter = field(default_factory=Counter)
    coverage_steps: int = 0
    undercovered_steps: int = 0
    searches: int = 0                    # search episodes (start and every loss)
    search_rounds: int = 0               # sweeps that tried every usable camera
    reasons: list[str] = field(default_factory=list)


class CameraScheduler:
    """Sleep/wake decisions for the cameras of ``site`` (see module doc).

    Until the first estimate the scheduler searches about the start pose:
    ``initial_pose`` (x, y, yaw) in m / rad if given, else the route's pose at
    t = 0, with ``initial_sigma_m`` position sigma at ``start_time`` (s).
    """

    def __init__(self, site: Site, config: SchedulerConfig | None = None, *,
                 initial_pose: tuple[float, float, float] | None = None,
                 initial_sigma_m: float = 0.05, start_time: float = 0.0) -> None:
        self.site = site
        self.config = config or SchedulerConfig()
        self.model = FootprintModel(site)
        self.camera_ids = self.model.camera_ids
        self._cams = {cid: _Cam(cid) for cid in self.camera_ids}
        self._image_px = {cam.camera_id: np.array([cam.width, cam.height], dtype=float)
                          for cam in site.cameras}
        self._positions = np.stack([cam.position for cam in site.cameras])   # (C, 3) m
        self.stats = SchedulerStats()
        self.estimate: WinderEstimate | None = None
        self._lost = True
        self._searching = False
        self._search_start = math.inf
        self.last_reason = 'start'
        self.sector_table: SectorTable | None = None
        if self.config.policy == 'sector':
            self.sector_table = derive_sector_table(site, margin_px=self.config.sector_margin_px)
        if initial_pose is None:
            x, y, _, yaw = site.route.state_at(0.0)[:4]
            initial_pose = (x, y, yaw)
        self.start_pose = tuple(float(v) for v in initial_pose)
        self._centres: tuple[float, np.ndarray] | None = None
        self._start_sigma = float(initial_sigma_m)
        self._start_time = float(start_time)
        self._stepped = False

    # ------------------------------------------------------------------ inputs
    def update_estimate(self, estimate: WinderEstimate) -> bool:
        """Take a new winder estimate; False (and counted) if it is not finite."""
        if not estimate.is_finite():
            self.stats.rejected_inputs += 1
            return False
        self.estimate = estimate
        return True

    def set_wake_up_time(self, camera_id: int, seconds: float) -> bool:
        """Use a driver-measured wake-up time (s) for ``camera_id``; False if rejected."""
        cam = self._cams.get(camera_id)
        if cam is None or not math.isfinite(seconds) or not 0.0 <= seconds <= 10.0:
            self.stats.rejected_inputs += 1
            return False
        cam.wake_up_reported = float(seconds)
        return True

    def wake_up_time(self, camera_id: int) -> float:
        """Wake-up time (s) of a camera: driver-reported, else measured here, else config."""
        cam = self._cams[camera_id]
        if cam.wake_up_reported is not None:
            return cam.wake_up_reported
        if cam.wake_up_measured is not None:
            return cam.wake_up_measured
        return self.config.wake_up_time_s

    def horizon(self, camera_id: int) -> float:
        """Look-ahead (s) for waking ``camera_id``: its wake-up time + ``horizon_margin_s``."""
        return self.wake_up_time(camera_id) + self.config.horizon_margin_s

    def on_frame(self, camera_id: int, t: float, blobs: np.ndarray,
                 arrival_t: float | None = None) -> bool:
        """Register one frame of ``camera_id`` captured at ``t`` (s); True if it is good.

        ``blobs`` (K, 3) rows (u px, v px, size). Good = >= 3 blobs and, once there is
        an estimate, three of them within the gate of the predicted markers at ``t``.
        ``arrival_t`` (s, default ``t``) is when the frame reached the scheduler: the
        liveness of the camera (delivering, failure, wake-up time) is judged on it.
        Frames of unknown cameras or with non-finite values are counted and ignored.
        """
        return self.on_frames([(camera_id, t, blobs, arrival_t)])[0]

    def on_frames(self, frames: Sequence[tuple[int, float, np.ndarray, float | None]]
                  ) -> list[bool]:
        """Register frames ``(camera_id, t, blobs, arrival_t)`` in this order, as
        :meth:`on_frame` does one by one; one prediction of the estimate serves them all.
        Returns whether each is good.
        """
        checked = [self._checked_frame(*frame) for frame in frames]
        good, residuals = self._frames_good(checked)
        for item, ok, residual in zip(checked, good, residuals):
            if item is not None:
                self._register_frame(*item, ok)
                if ok and math.isfinite(residual):
                    cam = self._cams[item[0]]
                    cam.residual_px += _RESIDUAL_GAIN * (residual - cam.residual_px)
        return good

    def _checked_frame(self, camera_id: int, t: float, blobs: np.ndarray,
                       arrival_t: float | None) -> tuple[int, float, np.ndarray, float] | None:
        """(camera id, t, (K, 3) blobs, arrival) of a valid frame; None (counted) if not."""
        cam = self._cams.get(camera_id)
        blobs = np.asarray(blobs, dtype=float)
        arrival = t if arrival_t is None else arrival_t
        # more blobs than the camera reports (its matching tries every triple), non-finite
        # values or pixels off the image: not this camera's frame
        if (cam is None or not math.isfinite(t) or not math.isfinite(arrival)
                or (blobs.size and (blobs.size % 3 or blobs.size > 3 * WIIMOTE_MAX_BLOBS
                                    or not np.all(np.isfinite(blobs))))):
            self.stats.rejected_inputs += 1
            self.stats.rejected_frames_by_camera[camera_id] += 1
            return None
        blobs = blobs.reshape(-1, 3) if blobs.size else np.zeros((0, 3))
        if blobs.size and not np.all((blobs[:, :2] >= 0.0)
                                     & (blobs[:, :2] <= self._image_px[camera_id])):
            self.stats.rejected_inputs += 1
            self.stats.rejected_frames_by_camera[camera_id] += 1
            return None
        return camera_id, float(t), blobs, float(arrival)

    def _frames_good(self, checked: list[tuple[int, float, np.ndarray, float] | None]
                     ) -> tuple[list[bool], list[float]]:
        """(good, residual px) per frame. Good = >= 3 blobs and, with an estimate (not
        searching), three of them within the gate of the markers predicted at the frame's
        capture time, in its camera; the residual is that match's (``match_residual``), NaN
        where no prediction was matched.
        """
        good = [item is not None and item[2].shape[0] >= 3 for item in checked]
        residuals = [math.nan] * len(checked)
        if self.estimate is None or self._searching:
            return good, residuals  # searching: no prediction to check the blobs against
        todo = [i for i, ok in enumerate(good) if ok]
        if not todo:
            return good, residuals
        cfg = self.config
        taus = np.array([checked[i][1] - self.estimate.t for i in todo])
        poses, covs = predict_trajectory(self.estimate, taus,
                                         accel_sigma_mps2=cfg.accel_sigma_mps2,
                                         yaw_accel_sigma_rad_s2=cfg.yaw_accel_sigma_rad_s2)
        columns = sorted({self.model.index(checked[i][0]) for i in todo})
        pixels, sigma, _ = self.model.project(poses, covs, columns)
        for row, i in enumerate(todo):
            col = columns.index(self.model.index(checked[i][0]))
            residual = match_residual(pixels[row, col], sigma[row, col], checked[i][2],
                                      gate_px=cfg.blob_gate_px, k_sigma=cfg.k_sigma)
            good[i] = math.isfinite(residual)
            residuals[i] = residual
        return good, residuals

    def _register_frame(self, camera_id: int, t: float, blobs: np.ndarray, arrival: float,
                        good: bool) -> None:
        cam = self._cams[camera_id]
        self.stats.frames += 1
        if cam.enabled and cam.first_frame_t is None and arrival >= cam.t_on:
            cam.first_frame_t = arrival
            measured = arrival - cam.t_on
            # only a camera known to have been asleep measures a wake-up
            if cam.known_off and 0.0 <= measured <= 10.0:
                old = cam.wake_up_measured
                cam.wake_up_measured = measured if old is None else 0.5 * (old + measured)
        cam.last_frame_t = max(cam.last_frame_t, arrival)
        if good:
            self.stats.good_frames += 1
            if (cam.good_since is None
                    or arrival - cam.last_good_t > self.config.good_frame_timeout_s):
                cam.good_since = arrival
            cam.last_good_t = max(cam.last_good_t, arrival)
            if self.estimate is None or self._searching:
                cam.search_blobs = blobs
        else:
            self.stats.bad_frames += 1

    # ------------------------------------------------------------------ queries
    def enabled(self) -> dict[int, bool]:
        """{camera_id: enable command}."""
        return {cid: c.enabled for cid, c in self._cams.items()}

    def state(self, camera_id: int, t: float) -> CameraState:
        """The state of ``camera_id`` at time ``t`` (s)."""
        cam = self._cams[camera_id]
        if cam.failed_until is not None:
            return CameraState.FAILED
        if not cam.enabled:
            return CameraState.ASLEEP
        if cam.first_frame_t is None:
            return CameraState.WAKING
        return CameraState.AWAKE

    def delivering(self, camera_id: int, t: float) -> bool:
        """Enabled and a good frame within ``good_frame_timeout_s`` of ``t``."""
        cam = self._cams[camera_id]
        return cam.enabled and t - cam.last_good_t <= self.config.good_frame_timeout_s

    def set_cameras(self, cameras) -> None:
        """Use ``cameras`` (PinholeCamera, the rig's ids in its order) from now on: a
        calibration's new poses. The footprints, sectors and positions are rebuilt and the
        cameras' failures forgotten (``forget_failures``).
        """
        from dataclasses import replace

        cameras = tuple(cameras)
        if tuple(c.camera_id for c in cameras) != self.site.camera_ids:
            raise ValueError("scheduler: new cameras must have the rig's camera ids, in its "
                             'order')
        self.site = site = replace(self.site, cameras=cameras)
        self.model = FootprintModel(site)
        self._positions = np.stack([cam.position for cam in site.cameras])
        self._centres = None
        if self.config.policy == 'sector':
            self.sector_table = derive_sector_table(site, margin_px=self.config.sector_margin_px)
        self.forget_failures()

    def forget_failures(self) -> None:
        """Clear every camera's failure, suspicion and blob residual: they were judged
        against camera models that have since changed (a calibration); the next frames judge
        again.
        """
        for cam in self._cams.values():
            cam.failed_until = None
            cam.suspect = False
            cam.residual_px = 0.0

    def failed(self) -> list[int]:
        """Ids of the cameras currently marked failed."""
        return [cid for cid, c in self._cams.items() if c.failed_until is not None]

    def awake(self) -> list[int]:
        """Ids of the enabled cameras."""
        return [cid for cid, c in self._cams.items() if c.enabled]

    # ------------------------------------------------------------------ oracle
    def _oracle(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(C,) bool enters, stays, will_see (t + release_lookahead); (C,) *must* clearance now."""
        cfg = self.config
        est = self.estimate
        assert est is not None
        horizons = np.array([self.horizon(cid) for cid in self.camera_ids])
        h_max = float(horizons.max())
        n = max(int(math.ceil(h_max / cfg.horizon_step_s)), 1)
        taus_future = np.linspace(0.0, h_max, n + 1)
        taus = np.concatenate([taus_future, [cfg.release_lookahead_s]]) + (t - est.t)
        poses, covs = predict_trajectory(est, taus, accel_sigma_mps2=cfg.accel_sigma_mps2,
                                         yaw_accel_sigma_rad_s2=cfg.yaw_accel_sigma_rad_s2)
        must, may = self.model.clearances(poses[:-1], covs[:-1], k_sigma=cfg.k_sigma)
        clear_later = self.model.clearance(poses[-1:])[0]                   # (C,), nominal
        in_horizon = taus_future[:, None] <= horizons[None, :] + 1e-9       # (S, C)
        clear_now = must[0]
        if cfg.policy == 'footprint':
            # the may clearance at the end of each camera's own horizon
            last = np.maximum(in_horizon.sum(axis=0) - 1, 0)
            at_end = may[last, np.arange(may.shape[1])]
            approaching = at_end >= may[0] - 1e-6
            enters = np.any((may >= cfg.wake_margin_px) & in_horizon, axis=0) & approaching
            stays = may[0] >= cfg.sleep_margin_px
            will_see = clear_later >= cfg.wake_margin_px
        else:
            table = self.sector_table
            assert table is not None
            route = self.site.route
            thetas = np.arctan2(poses[:, 1] - route.centre_y, poses[:, 0] - route.centre_x)
            index = {cid: i for i, cid in enumerate(self.camera_ids)}
            working = np.zeros((len(taus), len(self.camera_ids)), dtype=bool)
            for s, theta in enumerate(thetas):
                for cid in table.cameras_at(theta):
                    working[s, index[cid]] = True
            hyst = math.radians(cfg.sector_hysteresis_deg)
            stays = np.zeros(len(self.camera_ids), dtype=bool)
            for dtheta in (-hyst, 0.0, hyst):
                for cid in table.cameras_at(thetas[0] + dtheta):
                    stays[index[cid]] = True
            enters = np.any(working[:-1] & in_horizon, axis=0)
            will_see = working[-1]
        return enters, stays, will_see, clear_now

    def _coverage_inputs(self, t: float, suspects: set[int]) -> dict[str, np.ndarray]:
        """The arrays ``coverage.plan_wakes`` and ``coverage.redundant`` take, on samples
        every ``horizon_step_s`` up to ``plan_lookahead_s`` (at least the longest horizon +
        ``handover_hold_s`` and ``release_lookahead_s``) from ``t`` (s).
        """
        cfg = self.config
        est = self.estimate
        assert est is not None
        horizons = np.array([self.horizon(cid) for cid in self.camera_ids])
        span = max(cfg.plan_lookahead_s, float(horizons.max()) + cfg.handover_hold_s,
                   cfg.release_lookahead_s)
        n = max(int(math.ceil(span / cfg.horizon_step_s - 1e-9)), 1)
        taus = np.linspace(0.0, n * cfg.horizon_step_s, n + 1)
        poses, covs = predict_trajectory(est, taus + (t - est.t),
                                         accel_sigma_mps2=cfg.accel_sigma_mps2,
                                         yaw_accel_sigma_rad_s2=cfg.yaw_accel_sigma_rad_s2)
        # only the cameras the markers come near (nominal clearance above -CULL_PX at every
        # fourth sample, or enabled) get the full test with the covariance
        c_all = len(self.camera_ids)
        rough = self.model.clearance(poses[::4])                              # (S/4, C)
        near = [i for i in range(c_all) if rough[:, i].max() > -CULL_PX
                or self._cams[self.camera_ids[i]].enabled]
        must = np.full((len(taus), c_all), -np.inf)
        nominal = np.full((len(taus), c_all), -np.inf)
        if near:
            m, nom, _ = self.model.clearance_bands(poses, covs, k_sigma=cfg.k_sigma,
                                                   columns=near)
            must[:, near], nominal[:, near] = m, nom
        covers = must >= cfg.sleep_margin_px
        sees = nominal >= cfg.wake_margin_px
        # a grazing view: the ray to the winder far from the camera's vertical
        ray = poses[:, None, :3] - self._positions[None, :, :]            # (S, C, 3)
        cos_view = np.abs(ray[..., 2]) / np.maximum(np.linalg.norm(ray, axis=-1), 1e-9)
        weak = ((must < cfg.weak_margin_px)
                | (cos_view < math.cos(math.radians(cfg.weak_view_angle_deg))))
        residual = np.array([self._cams[c].residual_px for c in self.camera_ids])
        weak |= (residual > cfg.weak_residual_px)[None, :]
        ready = np.full(len(self.camera_ids), math.inf)
        active = np.zeros(len(self.camera_ids), dtype=bool)
        for i, cid in enumerate(self.camera_ids):
            cam = self._cams[cid]
            if not cam.enabled or cam.failed_until is not None or cid in suspects:
                continue
            active[i] = True
            ready[i] = (0.0 if cam.first_frame_t is not None
                        else max(horizons[i] - (t - cam.t_on), 0.0))
        return {'taus': taus, 'covers': covers, 'sees': sees, 'weak': weak, 'ready': ready,
                'active': active, 'horizons': horizons}

    def _plan_coverage(self, t: float, suspects: set[int], usable: list[int],
                       reasons: dict[int, str]) -> None:
        """Rules 3-5 with ``plan_coverage``: release the cameras the cover does not need
        (those not delivering first, then the delivering ones, which only confirmed
        deliverers may replace), then wake what the coverage plan needs now.
        """
        cfg = self.config
        ids = self.camera_ids
        col = {cid: i for i, cid in enumerate(ids)}
        plan = self._coverage_inputs(t, suspects)
        taus, covers, weak = plan['taus'], plan['covers'], plan['weak']
        active, ready = plan['active'], plan['ready']
        delivering = np.array([self.delivering(cid, t) for cid in ids])
        settled = np.array([self._cams[cid].enabled and t - self._cams[cid].t_on >= cfg.min_on_s
                            and cid not in reasons for cid in ids])
        # a camera not delivering (waking, or the markers not in view yet) the others make
        # up for
        idle = active & settled & ~delivering
        for i in coverage.redundant(covers, weak, taus, ready, active, idle,
                                    cfg.min_cameras, cfg.release_lookahead_s):
            cid = ids[i]
            self._switch(self._cams[cid], False, t)
            active[i] = False
            reasons[cid] = f'camera_{cid:02d} deactivate: not needed for the cover'
        if cfg.early_release:
            confirmed = np.array([
                bool(active[col[c]]) and bool(delivering[col[c]])
                and self._cams[c].good_since is not None
                and t - self._cams[c].good_since >= cfg.handover_hold_s for c in ids])
            candidates = active & settled & delivering
            pool = confirmed | candidates
            for i in coverage.redundant(covers, weak, taus, np.where(pool, 0.0, math.inf),
                                        pool, candidates, cfg.min_cameras,
                                        cfg.release_lookahead_s):
                cid = ids[i]
                cam = self._cams[cid]
                self._switch(cam, False, t)
                cam.released = True
                active[i] = False
                takers = ', '.join(f'camera_{ids[o]:02d}' for o in np.flatnonzero(pool)
                                   if o != i and active[o])
                reasons[cid] = f'camera_{cid:02d} deactivate: handover to {takers}'
        free = np.array([cid in usable and not self._cams[cid].enabled
                         and t - self._cams[cid].t_off >= cfg.min_off_s for cid in ids])
        for i, tau in coverage.plan_wakes(covers, plan['sees'], weak, taus, ready,
                                          plan['horizons'], active, free, cfg.min_cameras,
                                          cfg.handover_hold_s):
            cid = ids[i]
            cam = self._cams[cid]
            self._switch(cam, True, t)
            cam.released = False
            if tau <= 0.0:
                self.stats.replacements += 1
                failed = ', '.join(f'camera_{c:02d}' for c in self.failed()) or 'none'
                reasons[cid] = (f'camera_{cid:02d} activate: replacement, the cover is short '
                                f'now (failed: {failed})')
            else:
                reasons[cid] = (f'camera_{cid:02d} activate: the cover needs it in '
                                f'{tau:.2f} s')

    # ------------------------------------------------------------------ decide
    def step(self, t: float) -> list[Decision]:
        """Decide the action of every camera at time ``t`` (s); apply and return them."""
        cfg = self.config
        self.stats.steps += 1
        if not self._stepped:
            self._stepped = True
            if not 0.0 <= t - self._start_time <= CLOCK_JUMP_S:
                # the clock changed base since construction (a node on use_sim_time reads 0
                # until the first /clock): the start pose's disc grows from the first step
                self._start_time = t
        for cam in self._cams.values():
            if not cam.known_off and not cam.enabled and cam.last_frame_t > -math.inf:
                # frames before the first command: the driver started awake (it does by
                # default). It is on, and the rules (handover guard included) apply to it.
                cam.enabled = True
                cam.first_frame_t = cam.last_frame_t
        before = {cid: c.enabled for cid, c in self._cams.items()}
        reasons: dict[int, str] = {}
        for cid, cam in self._cams.items():
            if cam.failed_until is not None and not cam.enabled and t >= cam.failed_until:
                cam.failed_until = None
                self.stats.retries += 1
                reasons[cid] = f'camera_{cid:02d} retry after failure'

        est = self.estimate
        lost_reason = None
        if est is None:
            lost_reason = 'init: no fix yet'
        elif t - est.t > cfg.odom_timeout_s:
            lost_reason = f'lost: no estimate for {t - est.t:.2f} s'
        elif est.position_sigma > cfg.lost_sigma_m:
            lost_reason = (f'lost: position sigma {est.position_sigma:.2f} m > '
                           f'{cfg.lost_sigma_m:.2f} m')

        if lost_reason is None and self._lost:
            # leaving init/lost: cameras woken then that never delivered get a fresh
            # wake-up deadline (their drivers may have started late), and those the search
            # switched off may be woken at once (min_off_s is against estimate noise)
            for cam in self._cams.values():
                if cam.enabled and cam.first_frame_t is None:
                    cam.wake_t = t
                if cam.t_off >= self._search_start:
                    cam.t_off = -math.inf
        self._lost = lost_reason is not None
        if lost_reason is not None:
            for cam in self._cams.values():
                cam.expect_start = None
            self._search(t, lost_reason, reasons)
        else:
            self._searching = False
            self._decide(t, reasons)

        decisions = []
        for cid, cam in self._cams.items():
            if not cam.enabled:
                cam.known_off = True      # every decision is published, 'off' included
            if cam.enabled != before[cid]:
                action = Action.ACTIVATE if cam.enabled else Action.DEACTIVATE
                reason = reasons.get(cid, '')
                self.last_reason = reason
                self.stats.reasons.append(f'{t:.3f} {reason}')
                del self.stats.reasons[:-100]
            else:
                action = Action.KEEP
                reason = reasons.get(cid, '')
            decisions.append(Decision(cid, action, cam.enabled, self.state(cid, t), reason))
        self._count_coverage(t)
        return decisions

    # ------------------------------------------------------------------ search
    @property
    def searching(self) -> bool:
        """True while the last step searched (no fix yet, or lost)."""
        return self._searching

    def search_budget(self) -> int:
        """Cameras awake at most while searching: ``max_search_cameras``, at least
        ``min_cameras`` (a fix needs them), at most the cameras that have not failed.
        """
        cfg = self.config
        usable = sum(1 for c in self._cams.values() if c.failed_until is None)
        return min(max(cfg.max_search_cameras, cfg.min_cameras), usable)

    def search_region(self, t: float) -> tuple[float, float, float, float]:
        """(x m, y m, yaw rad, radius m) of the disc the winder is in at ``t`` (s).

        About the last estimate, radius ``k_sigma`` x its position sigma +
        ``search_speed_m_s`` x its age; before the first estimate about the start pose
        with ``initial_sigma_m``, growing from ``start_time``.
        """
        cfg = self.config
        est = self.estimate
        if est is None:
            x, y, yaw = self.start_pose
            sigma, since = self._start_sigma, self._start_time
        else:
            x, y, yaw = est.x, est.y, est.yaw
            sigma, since = est.position_sigma, est.t
        radius = cfg.k_sigma * sigma + cfg.search_speed_m_s * max(t - since, 0.0)
        return x, y, yaw, radius

    def search_scores(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """How well each camera sees the search disc at ``t`` (s), columns in ``camera_ids``
        order.

        Returns (score (C,): weighted fraction of the disc's 61 sample poses whose three
        markers are ``wake_margin_px`` inside its image, nominal clearance, the weights a
        Gaussian with the disc's edge at 2 sigma; distance (C,) m from the disc's centre
        to the point the camera's optical axis meets the marker plane).
        """
        x, y, yaw, radius = self.search_region(t)
        return self._disc_scores(x, y, yaw, radius)

    def _plane_z(self) -> float:
        return self.site.route.height if self.estimate is None else self.estimate.z

    def _disc_scores(self, x: float, y: float, yaw: float, radius: float
                     ) -> tuple[np.ndarray, np.ndarray]:
        z = self._plane_z()
        pts = np.array([x, y]) + radius * _DISC
        poses = np.column_stack([pts, np.full(len(pts), z), np.full(len(pts), yaw)])
        sees = self.model.clearance(poses) >= self.config.wake_margin_px   # (S, C)
        distance = np.linalg.norm(self._view_centres(z) - [x, y], axis=1)
        return _DISC_WEIGHTS @ sees, distance

    def _view_centres(self, z: float) -> np.ndarray:
        """(C, 2) where each camera's optical axis meets the plane at height ``z`` (m)
        (the camera's own position when it does not look down at it).
        """
        if self._centres is None or self._centres[0] != z:
            rows = []
            for cam in self.site.cameras:
                point = cam.pixel_to_plane(np.array([[cam.cx, cam.cy]]), z)[0, :2]
                rows.append(point if np.all(np.isfinite(point)) else cam.position[:2])
            self._centres = (z, np.array(rows))
        return self._centres[1]

    def _place_of(self, cameras: list[int], t: float) -> tuple[float, float, float]:
        """(x, y, yaw) where ``cameras`` see the winder: the pose their last blobs give on
        the marker plane (averaged), else the centre of their image on it.
        """
        z = self._plane_z()
        poses = []
        for cid in cameras:
            cam = self.site.camera(cid)
            blobs = self._cams[cid].search_blobs
            pose = None if blobs is None else pose_on_plane(cam, blobs, z, self.site.markers)
            if pose is None:
                point = self._view_centres(z)[self.model.index(cid)]
                pose = (float(point[0]), float(point[1]), self.search_region(t)[2])
            poses.append(pose)
        xy = np.mean([p[:2] for p in poses], axis=0)
        yaw = math.atan2(sum(math.sin(p[2]) for p in poses), sum(math.cos(p[2]) for p in poses))
        return float(xy[0]), float(xy[1]), yaw

    def _search(self, t: float, why: str, reasons: dict[int, str]) -> None:
        """Rule 2: wake at most ``search_budget()`` cameras where the winder can be."""
        cfg = self.config
        col = {cid: i for i, cid in enumerate(self.camera_ids)}
        usable = [cid for cid in self.camera_ids if self._cams[cid].failed_until is None]
        budget = self.search_budget()
        if not self._searching:
            # a new search: the cameras that delivered up to the loss are kept on first
            self._searching = True
            self._search_start = t
            self.stats.searches += 1
            for cam in self._cams.values():
                cam.tried = False
                cam.search_since = t
        score, distance = self.search_scores(t)
        ranked = sorted(usable, key=lambda c: (-score[col[c]], distance[col[c]], c))
        found = [cid for cid in ranked if self.delivering(cid, t)]
        want: list[int] = []
        note: dict[int, str] = {}
        names = ', '.join(f'camera_{c:02d}' for c in found[:budget])
        verb = 'sees' if len(found) == 1 else 'see'

        # members keep their place until their dwell (since they were switched on or last
        # delivered a good frame, at least their horizon) ran out without a find; those
        # that delivered before the loss first
        members = [cid for cid in ranked if self._cams[cid].enabled and cid not in found]
        for cid in members:
            cam = self._cams[cid]
            since = max(cam.search_since, cam.last_good_t)
            if t - since >= max(cfg.search_dwell_s, self.horizon(cid)) - 1e-9:
                cam.tried = True
        expired = {c for c in members if self._cams[c].tried}
        keep = [c for c in members if c not in expired]
        keep.sort(key=lambda c: self._cams[c].last_good_t < self._cams[c].t_on)
        if found:
            # keep the cameras that see three blobs and wake those that see the same place
            # (enough for min_cameras first; those awake already before others: no switching
            # while the fix forms), then the members within their dwell
            found = found[:budget]
            x, y, yaw = self._place_of(found, t)
            near, near_distance = self._disc_scores(x, y, yaw, _PLACE_RADIUS_M)
            others = [c for c in usable if c not in found]
            neighbours = sorted((c for c in others if near[col[c]] > 0.0),
                                key=lambda c: (not self._cams[c].enabled, -near[col[c]],
                                               near_distance[col[c]], c))
            neighbours += sorted((c for c in others if c not in neighbours),
                                 key=lambda c: (near_distance[col[c]], c))
            n_pair = max(min(cfg.min_cameras, budget) - len(found), 0)
            seeing = [c for c in neighbours[n_pair:] if near[col[c]] > 0.0]
            order = found + neighbours[:n_pair] + seeing + keep
            for cid in dict.fromkeys(order):
                if len(want) < budget:
                    want.append(cid)
            for cid in want:
                note[cid] = f'{names} {verb} three blobs at ({x:.2f}, {y:.2f}): same place'
        else:
            # the sweep: the best cameras not tried yet fill the budget; a new round on
            # the grown disc when every camera was tried
            want = keep[:budget]
            if len(want) < budget and not any(not self._cams[c].tried and c not in want
                                                for c in usable):
                self.stats.search_rounds += 1
                for cid in usable:
                    self._cams[cid].tried = False
            x, y, _, radius = self.search_region(t)
            candidates = [c for c in ranked if c not in want and not self._cams[c].tried
                          and not self._cams[c].enabled
                          and t - self._cams[c].t_off >= cfg.min_off_s]
            for cid in candidates[:budget - len(want)]:
                want.append(cid)
                note[cid] = (f'rank {ranked.index(cid) + 1} of {len(ranked)}, sees '
                             f'{100.0 * score[col[cid]]:.0f} % of {radius:.2f} m about '
                             f'({x:.2f}, {y:.2f})')
        for cid in self.camera_ids:
            cam = self._cams[cid]
            if cam.enabled and cid not in want:
                self._switch(cam, False, t)
                if cam.failed_until is not None:
                    continue
                if cid in expired:
                    reasons[cid] = (f'camera_{cid:02d} deactivate: search: {why}, no three '
                                    f'blobs for {t - max(cam.search_since, cam.last_good_t):.2f}'
                                    f' s, next cameras')
                elif found:
                    reasons[cid] = (f'camera_{cid:02d} deactivate: search: {why}, makes way '
                                    f'for the cameras that see the find of {names}')
                else:
                    reasons[cid] = (f'camera_{cid:02d} deactivate: search: {why}, '
                                    f'over the budget of {budget} cameras')
            elif not cam.enabled and cid in want:
                self._switch(cam, True, t)
                cam.search_since = t
                reasons[cid] = f'camera_{cid:02d} activate: search: {why}, {note.get(cid, "")}'

    def _estimate_confirmed(self, camera_id: int, t: float) -> bool:
        """True when another enabled camera's frames match the estimate now (a good frame
        within ``good_frame_timeout_s``): then a camera whose frames do not is to blame.
        """
        return any(self.delivering(cid, t) for cid in self.camera_ids if cid != camera_id)

    def _switch(self, cam: _Cam, on: bool, t: float) -> None:
        if on == cam.enabled:
            return
        cam.enabled = on
        cam.expect_start = None
        if on:
            cam.t_on = t
            cam.wake_t = t
            cam.first_frame_t = None
            cam.good_since = None
            cam.activations += 1
            self.stats.activations += 1
        else:
            cam.known_off = True
            cam.t_off = t
            self.stats.deactivations += 1

    def _decide(self, t: float, reasons: dict[int, str]) -> None:
        cfg = self.config
        enters, stays, will_see, clear_now = self._oracle(t)
        ids = self.camera_ids
        col = {cid: i for i, cid in enumerate(ids)}
        frame_period = 1.0 / cfg.frame_rate_hz

        # 1. failure detection (footprint prediction for both policies)
        suspects: set[int] = set()
        stalls = self._common_stalls(t)
        for cid in ids:
            cam = self._cams[cid]
            i = col[cid]
            stall = stalls.get(cid, 0.0)
            if cam.failed_until is not None:
                if cam.enabled:
                    self._check_held(cam, t, bool(stays[i]),
                                     self._sure_others(cid, t, clear_now), reasons)
                    if cam.failed_until is not None:
                        suspects.add(cid)
                if cam.failed_until is not None:
                    continue
            if cam.enabled and cam.first_frame_t is None:
                # still waking: suspect once past its wake-up time + wake_grace_s (a
                # replacement is woken), failed if no frame at all within wake_timeout_s
                waited = t - stall - cam.wake_t
                if waited >= max(cfg.wake_timeout_s, self.horizon(cid)):
                    self._fail(cam, t, False, reasons,
                               f'camera_{cid:02d} failed: no frame {waited:.2f} s after the '
                               f'wake command')
                elif waited >= self.wake_up_time(cid) + cfg.wake_grace_s - 1e-9:
                    self._suspect(cam, suspects, reasons,
                                  f'camera_{cid:02d} suspect: no frame {waited:.2f} s after the '
                                  f'wake command (wake-up {self.wake_up_time(cid):.2f} s)')
                continue
            # Only a camera whose markers are surely well inside its image (the must
            # clearance >= fail_margin_px) is blamed: near an edge a lagging estimate
            # would otherwise fail a healthy camera (seen on a loaded 2-core machine).
            expected = (cam.enabled and t >= cam.t_on + self.horizon(cid)
                        and clear_now[i] >= cfg.fail_margin_px)
            if not expected:
                cam.expect_start = None
                cam.suspect = False
                continue
            if cam.expect_start is None:
                cam.expect_start = t
            silent = t - stall - max(cam.expect_start, cam.last_good_t)
            if silent < min(cfg.suspect_frames, cfg.fail_frames) * frame_period - 1e-9:
                cam.suspect = False
                continue
            # frames came after the last good one (a camera that went silent has its last
            # frame and its last good frame at the same time)
            delivering_frames = cam.last_frame_t > max(cam.expect_start, cam.last_good_t)
            if delivering_frames and not self._estimate_confirmed(cid, t):
                # frames arrive but none matches the prediction, and no other camera's
                # do either: the estimate is as likely wrong as the camera (a stalled
                # estimator extrapolating); it is not blamed. The EKF times out, the
                # scheduler goes 'lost' and searches, keeping this camera on first.
                if silent >= cfg.fail_frames * frame_period - 1e-9:
                    self.stats.unconfirmed_failure_checks += 1
                continue
            what = 'no good frames' if delivering_frames else 'no frames'
            if silent < cfg.fail_frames * frame_period - 1e-9:
                self._suspect(cam, suspects, reasons,
                              f'camera_{cid:02d} suspect: should see the markers, {what} for '
                              f'{silent:.2f} s ({cfg.suspect_frames} frames)')
                continue
            others = self._sure_others(cid, t, clear_now)
            hold = cfg.hold_failed and bool(stays[i]) and others < cfg.min_cameras
            self._fail(cam, t, hold, reasons,
                       f'camera_{cid:02d} failed: should see the markers, {what} for '
                       f'{silent:.2f} s ({cfg.fail_frames} frames)'
                       + (f', kept on: {others} other cameras cover' if hold else ''))
            if hold:
                suspects.add(cid)

        usable = [cid for cid in ids if self._cams[cid].failed_until is None]

        # released cameras that left their footprint may be woken normally again
        for cid in usable:
            if self._cams[cid].released and not stays[col[cid]]:
                self._cams[cid].released = False

        planned = cfg.plan_coverage and cfg.policy == 'footprint'
        if planned:
            self._plan_coverage(t, suspects, usable, reasons)

        # 3. wake the cameras the target enters
        for cid in usable if not planned else ():
            cam = self._cams[cid]
            i = col[cid]
            if (not cam.enabled and not cam.released and enters[i]
                    and t - cam.t_off >= cfg.min_off_s):
                self._switch(cam, True, t)
                reasons[cid] = (f'camera_{cid:02d} activate: markers in its '
                                f'{cfg.policy} within {self.horizon(cid):.2f} s')

        delivering = {cid: self.delivering(cid, t) for cid in ids}

        # 4. switch off the cameras the target has left (handover guard)
        for cid in usable:
            cam = self._cams[cid]
            i = col[cid]
            if not cam.enabled or cid in reasons or stays[i] or enters[i]:
                continue
            if t - cam.t_on < cfg.min_on_s:
                continue
            others = [o for o in ids if o != cid and delivering[o] and self._cams[o].enabled]
            if delivering[cid] and len(others) < cfg.min_cameras:
                continue
            self._switch(cam, False, t)
            reasons[cid] = f'camera_{cid:02d} deactivate: markers left its {cfg.policy}'

        # 5. early release of the outgoing cameras once the incoming ones deliver
        if cfg.early_release and not planned:
            confirmed = [o for o in ids if delivering[o] and self._cams[o].enabled
                         and will_see[col[o]] and self._cams[o].good_since is not None
                         and t - self._cams[o].good_since >= cfg.handover_hold_s]
            for cid in usable:
                cam = self._cams[cid]
                i = col[cid]
                if (not cam.enabled or cid in reasons or will_see[i] or not delivering[cid]
                        or t - cam.t_on < cfg.min_on_s):
                    continue
                takers = [o for o in confirmed if o != cid]
                if len(takers) >= cfg.min_cameras:
                    self._switch(cam, False, t)
                    cam.released = True
                    names = ', '.join(f'camera_{o:02d}' for o in takers)
                    reasons[cid] = f'camera_{cid:02d} deactivate: handover to {names}'

        # 6. replacement when too few enabled cameras cover the target
        covering = [cid for cid in usable if self._cams[cid].enabled and stays[col[cid]]
                    and cid not in suspects]
        if len(covering) < cfg.min_cameras:
            spare = sorted((cid for cid in usable if not self._cams[cid].enabled
                            and stays[col[cid]] and clear_now[col[cid]] >= cfg.sleep_margin_px),
                           key=lambda c: -clear_now[col[c]])
            failed = ', '.join(f'camera_{c:02d}' for c in self.failed()) or 'none'
            suspect = ', '.join(f'camera_{c:02d}' for c in sorted(suspects)
                                if self._cams[c].failed_until is None)
            for cid in spare[:cfg.min_cameras - len(covering)]:
                cam = self._cams[cid]
                self._switch(cam, True, t)
                cam.released = False
                self.stats.replacements += 1
                reasons[cid] = (f'camera_{cid:02d} activate: replacement, only '
                                f'{len(covering)} cameras cover (failed: {failed}'
                                + (f'; suspect: {suspect})' if suspect else ')'))
            if cfg.hold_failed and len(covering) + len(spare) < cfg.min_cameras:
                # last resort: a failed camera that delivered good frames within
                # retry_after_s and sees the markers is woken again (kept on as held, still
                # reported failed): its loss may have been a burst or a stall
                resort = sorted((cid for cid in ids if cid not in usable
                                 and not self._cams[cid].enabled and stays[col[cid]]
                                 and t - self._cams[cid].last_good_t <= cfg.retry_after_s),
                                key=lambda c: -clear_now[col[c]])
                for cid in resort[:cfg.min_cameras - len(covering) - len(spare)]:
                    cam = self._cams[cid]
                    self._switch(cam, True, t)
                    cam.failed_t = t
                    self.stats.replacements += 1
                    reasons[cid] = (f'camera_{cid:02d} activate: last resort, failed but '
                                    f'delivered {t - cam.last_good_t:.2f} s ago, only '
                                    f'{len(covering)} cameras cover')

    def _common_stalls(self, t: float) -> dict[int, float]:
        """Per camera id, s: how long (at most ``stall_grace_s``) every *other* delivering
        camera has been silent too at ``t``. Nothing for a camera no other one delivers
        beside (no evidence that the host, not the camera, stalled).
        """
        grace = self.config.stall_grace_s
        arrivals = sorted(((c.last_frame_t, cid) for cid, c in self._cams.items()
                           if c.enabled and c.first_frame_t is not None), reverse=True)
        if len(arrivals) < 2 or grace <= 0.0:
            return {}
        (newest, newest_id), (second, _) = arrivals[0], arrivals[1]
        out = {}
        for cid in self._cams:
            others_newest = second if cid == newest_id else newest
            out[cid] = min(max(t - others_newest, 0.0), grace)
        return out

    def _suspect(self, cam: _Cam, suspects: set[int], reasons: dict[int, str],
                 reason: str) -> None:
        """Mark ``cam`` suspect for this step (rule 6 wakes a replacement); a new episode is
        counted and its reason given once.
        """
        suspects.add(cam.camera_id)
        if not cam.suspect:
            cam.suspect = True
            self.stats.suspects += 1
            reasons[cam.camera_id] = reason

    def _fail(self, cam: _Cam, t: float, hold: bool, reasons: dict[int, str],
              reason: str) -> None:
        """Mark ``cam`` FAILED at ``t`` (s); switched off unless ``hold`` (kept on: without
        it fewer than ``min_cameras`` cameras deliver, and its frames may come back).
        """
        cam.failed_until = t + self.config.retry_after_s
        cam.failed_t = t
        cam.suspect = False
        cam.failures += 1
        self.stats.failures += 1
        if hold:
            self.stats.held_failures += 1
        else:
            self._switch(cam, False, t)
        reasons[cam.camera_id] = reason

    def _sure_others(self, camera_id: int, t: float, clear_now: np.ndarray) -> int:
        """Cameras other than ``camera_id`` that deliver and surely see the markers (must
        clearance >= ``fail_margin_px``): those that will still cover for a while.
        """
        return sum(1 for o in self.camera_ids if o != camera_id and self.delivering(o, t)
                   and clear_now[self.model.index(o)] >= self.config.fail_margin_px)

    def _check_held(self, cam: _Cam, t: float, stays: bool, others: int,
                    reasons: dict[int, str]) -> None:
        """A failed camera kept on: recovered when a good frame arrived since it failed;
        switched off when it left its footprint / sector (``stays``) or ``others`` (other
        cameras that deliver and surely see) reach ``min_cameras`` (the retry time then
        counts from now).
        """
        cfg = self.config
        cid = cam.camera_id
        if cam.last_good_t > cam.failed_t:
            cam.failed_until = None
            cam.expect_start = None
            self.stats.recoveries += 1
            reasons[cid] = (f'camera_{cid:02d} recovered: good frames again '
                            f'{t - cam.failed_t:.2f} s after it failed')
            return
        if stays and (not cfg.hold_failed or others < cfg.min_cameras):
            return
        self._switch(cam, False, t)
        cam.failed_until = t + cfg.retry_after_s
        why = f'{others} other cameras cover' if stays else f'markers left its {cfg.policy}'
        reasons[cid] = f'camera_{cid:02d} failed: switched off, {why}'

    def _count_coverage(self, t: float) -> None:
        n = sum(1 for cid in self.camera_ids if self.delivering(cid, t))
        self.stats.coverage_steps += 1
        if n < self.config.min_cameras:
            self.stats.undercovered_steps += 1
