"""The winder EKF: 16-state constant-jerk filter on filterpy (20 states with the
measurement-bias states of ``EkfConfig.bias_sigma``), ROS-free.

Usage (offline)::

    ekf = WinderEkf(EkfConfig.white_snap())
    ekf.update_markers(t, markers, covs)      # (3, 3) m and (3, 3, 3) m^2, world frame
    ekf.update_pose(t, pose, cov)             # (4,) x y z theta and (4, 4)
    ekf.update_pixels(t, camera, blobs)       # one camera's (K, 2+) blobs px (pixel mode)
    mean, cov = ekf.predict_at(t_future)      # (dim,), (dim, dim); does not change the filter
    ekf.state, ekf.covariance, ekf.time, ekf.counters

State order and units: see ``ekf_tracker.model``. Time is float seconds (the
measurement stamps); the step of every prediction is the difference of stamps.

Conventions
-----------
* Every update returns an ``Outcome`` string and increments ``counters[outcome]``.
* A measurement with a stamp before the filter time but within ``history_s``
  is applied at its own stamp: the filter rolls back to the snapshot before it
  and re-applies the later measurements (``replayed``). Older than that:
  rejected (``late``); older than ``backwards_reset_s``: the clock went
  backwards (a restarted bag or simulator), the filter restarts from it
  (``reset_time_backwards``).
* A gap longer than ``max_gap_s`` since the last accepted measurement, or
  ``max_consecutive_gated`` gated measurements in a row (a jump), restarts the
  filter: from the new fixes (``reset_gap``) or from those gated fixes (``reset_jump``).
* Initialisation: a weighted least-squares fit of position, velocity and
  acceleration over the first ``init_fixes`` fixes (or fewer spanning
  ``init_span_s``) within ``init_max_interval_s``; jerks zero with the prior
  sigma of the config. A fix is a triangulated pose or markers, or a camera frame
  whose three blobs give a one-camera planar pose (``pixel_update.planar_pose``).
* Pixel frames (``update_pixels``, ``ekf_tracker.pixel_update``) go through the same
  replay, gap and jump logic; they do not see the bias states (the bias models the
  triangulated pose's error). A frame that says nothing (no blobs, or no marker
  predicted in view) is ``empty`` and leaves the filter untouched.
"""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass, field, replace
import math
from typing import Literal

import numpy as np
from scipy.special import chdtri

from ekf_tracker import model, pixel_update
from ekf_tracker.pixel_update import PixelConfig
from lsvls_core.config import require_positive
from lsvls_core.markers import MarkerLayout, pose_from_markers, pose_jacobian
from lsvls_core.route import CircularRoute

Outcome = Literal['applied', 'replayed', 'gated', 'invalid', 'late', 'init_pending',
                  'initialised', 'reset_gap', 'reset_jump', 'reset_time_backwards', 'empty']

PAPER_R_POSE = (0.005 ** 2, 0.005 ** 2, 0.005 ** 2, 0.0005 ** 2)
PAPER_Q_STEP = (0.01, 0.01, 0.01, 0.001) * 4


#: Assumptions behind the tuned preset (see ``tuned_snap_density``).
TUNED_MARKER_SIGMA_M = 0.003
TUNED_RATE_HZ = 100.0
TUNED_SPEED_IRREGULARITY = 0.01
TUNED_LIFT_SIGMA_MPS = 0.001
TUNED_YAW_RATE_IRREGULARITY = 0.002   # rad/s within TUNED_STEERING_HORIZON_S
TUNED_STEERING_HORIZON_S = 1.0


def tuned_snap_density(route: CircularRoute | None = None) -> tuple[float, float, float, float]:
    """Snap densities (x, y, z in m^2/s^7, theta in rad^2/s^7) of the tuned preset.

    * x, y: the deterministic snap of the circle, amplitude S = r w^4
      (0.0301 m/s^4 on the default route: r 2 m, lap 17.94 s, 0.70 m/s), RMS
      S / sqrt(2), as the equivalent white density ``model.equivalent_snap_density``
      for 3 mm marker noise at 100 Hz, plus the wobble below.
    * wobble: a speed irregularity of 1 % of the route speed per lap
      (``model.wobble_snap_density``); it enters x, y and, divided by r^2, theta
      (the yaw rate of a winder on the circle is v / r).
    * theta, in addition: the route controller's steering corrections. In the full
      simulated graph the true yaw rate wanders by 1.2-1.7 mrad/s (std over a run)
      with a period of about a second; the density is that of a yaw rate moving by
      2 mrad/s within 1 s, 20 sigma^2 / T^5 = 8e-5 rad^2/s^7 (``wobble_snap_density``).
      The circle alone (theta = w t has no snap) would give 1.3e-10, a filter too stiff
      to follow the steering: it gated the fixes of every correction and restarted.
    * z: the mandrel lift, a vertical speed sigma of 1 mm/s per lap.
    """
    route = route or CircularRoute()
    circle = model.equivalent_snap_density(
        model.route_snap_amplitude(route.radius, route.lap_period) / math.sqrt(2.0),
        TUNED_MARKER_SIGMA_M,
        TUNED_RATE_HZ)
    wobble = wobble_snap_densities(route)
    return (circle + wobble[0], circle + wobble[1], wobble[2],
            wobble[3] + steering_snap_density())


def wobble_snap_densities(route: CircularRoute | None = None
                          ) -> tuple[float, float, float, float]:
    """The lap-scale random part of the tuned densities: speed irregularity and lift
    (x, y, z, theta); the synthetic truth's wobble.
    """
    route = route or CircularRoute()
    wobble = model.wobble_snap_density(TUNED_SPEED_IRREGULARITY * route.speed, route.lap_period)
    lift = model.wobble_snap_density(TUNED_LIFT_SIGMA_MPS, route.lap_period)
    return (wobble, wobble, lift, wobble / route.radius ** 2)


def steering_snap_density() -> float:
    """Heading snap density (rad^2/s^7) of the route controller's steering corrections."""
    return model.wobble_snap_density(TUNED_YAW_RATE_IRREGULARITY, TUNED_STEERING_HORIZON_S)


@dataclass(frozen=True)
class EkfConfig:
    """Filter settings. Units: m, rad, s; variances in squared units.

    process_model : 'white_snap' (Q = exact discretisation of continuous white
        snap with ``snap_density``) or 'per_step' (Q = diag(``q_per_step``) added
        once per prediction, whatever its length: the paper's Simulink model).
    q_per_step : (16,) diagonal of the per-step Q, derivative-block order.
    snap_density : (4,) snap spectral densities of x, y, z (m^2/s^7), theta (rad^2/s^7).
    use_measurement_covariance : True: R = the covariance sent with each
        measurement; False: R fixed (``r_pose`` / ``r_marker``).
    r_pose : (4,) fixed R diagonal of the pose mode (m^2, m^2, m^2, rad^2).
    r_marker : fixed variance of each marker coordinate in the markers mode, m^2.
    measurement_cov_scale : factor on each measurement's own covariance (with
        ``use_measurement_covariance``); the shipped tuned preset uses 1.25
        (``presets.TUNED_COV_SCALE``).
    gate_probability : chi-square gate; a measurement whose NIS exceeds the
        quantile of this probability (dof = measurement size) is rejected. 1.0 = off.
    max_consecutive_gated : this many gated measurements in a row restart the filter.
    max_gap_s : a longer gap since the last accepted measurement restarts the filter.
    history_s : late measurements up to this age are applied at their stamp.
    backwards_reset_s : a stamp this much before the filter time restarts it.
    init_max_interval_s : the initialising fixes must lie within this span (s).
    init_fixes, init_span_s : the filter starts from a weighted least-squares fit
        (position, velocity, acceleration with the ``init_sigma_acc`` prior) of the
        first ``init_fixes`` fixes, or of fewer (>= 2) once they span ``init_span_s``
        (a slow start-up stream); after ``max_consecutive_gated`` gated fixes in a
        row it restarts from the fit of those fixes. On the synthetic stream (50
        starts) the velocity error of the 20-fix fit is 10-28 times smaller than the
        difference of two fixes 10 ms apart: 0.03 vs 0.35 m/s in x, 0.034 vs
        1.13 rad/s in theta rate -- the spike a two-fix start used to send to the
        controller.
    init_sigma_acc, init_sigma_jerk : (4,) prior sigmas of acceleration (m/s^2,
        rad/s^2) and jerk (m/s^3, rad/s^3) at initialisation.
    min_variance : floor of measurement variances (m^2), guards against R = 0.
    bias_sigma : (4,) stationary sigmas of the measurement bias b (x, y, z in m, theta
        in rad): the triangulated pose is the true pose + b + white noise, b a
        first-order Gauss-Markov process (``bias_time_constant_s``) carried as four
        extra states (20 in all). All zero (default) = no bias states (16).
    bias_time_constant_s : correlation time of the bias, s.
    markers : the marker layout (body offsets of p1, p2, p3).
    """

    process_model: str = 'white_snap'
    q_per_step: tuple[float, ...] = PAPER_Q_STEP
    snap_density: tuple[float, ...] = field(default_factory=lambda: tuned_snap_density())
    use_measurement_covariance: bool = True
    r_pose: tuple[float, ...] = PAPER_R_POSE
    r_marker: float = 0.005 ** 2
    gate_probability: float = 0.9999
    measurement_cov_scale: float = 1.0
    max_consecutive_gated: int = 25
    max_gap_s: float = 1.0
    history_s: float = 0.3
    backwards_reset_s: float = 1.0
    init_max_interval_s: float = 0.5
    init_fixes: int = 20
    init_span_s: float = 0.19
    init_sigma_acc: tuple[float, ...] = (0.5, 0.5, 0.1, 0.5)
    init_sigma_jerk: tuple[float, ...] = (0.2, 0.2, 0.05, 0.2)
    min_variance: float = 1e-10
    bias_sigma: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    bias_time_constant_s: float = 1.5
    markers: MarkerLayout = field(default_factory=MarkerLayout)

    def __post_init__(self) -> None:
        if self.process_model not in ('white_snap', 'per_step'):
            raise ValueError(f'ekf: process_model must be white_snap or per_step, '
                             f'got {self.process_model!r}')
        for name, size in (('q_per_step', 16), ('snap_density', 4), ('r_pose', 4),
                           ('init_sigma_acc', 4), ('init_sigma_jerk', 4), ('bias_sigma', 4)):
            values = getattr(self, name)
            if len(values) != size or not all(math.isfinite(v) and v >= 0 for v in values):
                raise ValueError(f'ekf: {name} must be {size} finite values >= 0, got {values!r}')
        if not 0.0 < self.gate_probability <= 1.0:
            raise ValueError('ekf: gate_probability must be in (0, 1]')
        for name in ('measurement_cov_scale', 'max_gap_s', 'history_s', 'backwards_reset_s',
                     'init_max_interval_s', 'init_span_s', 'r_marker', 'min_variance',
                     'bias_time_constant_s'):
            require_positive('ekf', name, getattr(self, name))
        if self.max_consecutive_gated < 1:
            raise ValueError('ekf: max_consecutive_gated must be >= 1')
        if self.init_fixes < 2:
            raise ValueError('ekf: init_fixes must be >= 2')

    @classmethod
    def paper(cls, **overrides) -> EkfConfig:
        """The paper's section 3.2 noise: fixed R, Q = diag(0.01 0.01 0.01 0.001) x 4 per step."""
        base = dict(process_model='per_step', q_per_step=PAPER_Q_STEP,
                    use_measurement_covariance=False, r_pose=PAPER_R_POSE,
                    r_marker=0.005 ** 2)
        base.update(overrides)
        return cls(**base)

    @classmethod
    def white_snap(cls, route: CircularRoute | None = None, **overrides) -> EkfConfig:
        """White-snap Q from the route's dynamics, R = the covariance of each measurement,
        no R factor and no bias states (16 states): the filter for white measurement errors,
        as the synthetic stream (``ekf_tracker.synthetic``) has them. The shipped ``tuned``
        preset (params/ekf_tuned.yaml, ``presets.preset_config('tuned')``) adds the R factor
        and the four bias states (20 states). See ``tuned_snap_density``.
        """
        base = dict(process_model='white_snap', snap_density=tuned_snap_density(route),
                    use_measurement_covariance=True)
        base.update(overrides)
        return cls(**base)

    @property
    def has_bias(self) -> bool:
        """True when the filter carries the four measurement-bias states."""
        return any(v > 0.0 for v in self.bias_sigma)

    @property
    def state_dim(self) -> int:
        """Number of filter states: 16, or 20 with the bias states (``model.BIAS``)."""
        return model.DIM_X + (model.N_AXES if self.has_bias else 0)

    def with_(self, **changes) -> EkfConfig:
        """A copy with some fields changed."""
        return replace(self, **changes)


@dataclass
class _Measurement:
    t: float
    kind: str            # 'pose', 'markers' or 'pixels'
    z: np.ndarray        # (4,), (9,) or (K, 2) blobs px
    r: np.ndarray | None  # (4, 4), (9, 9); None for pixels (made at each update)
    camera: object = None          # pixels: the PinholeCamera
    timing_sigma_s: float = 0.0    # pixels: sigma of the capture time, s
    noise_scale: float = 1.0       # pixels: factor on the pixel noise variance
    fix: tuple | None = None       # pixels: cached (pose, cov) of the one-camera pose, or ()

    def pose_and_cov(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Pose (4,) x y z theta and its (4, 4) covariance, for initialisation; None for a
        camera frame without a one-camera pose (set by ``WinderEkf._make_pixels``).
        """
        if self.kind == 'pose':
            return self.z, self.r
        if self.kind == 'pixels':
            return self.fix or None
        markers = self.z.reshape(3, 3)
        jac = pose_jacobian(markers)
        return pose_from_markers(markers), jac @ self.r @ jac.T

    @property
    def is_fix(self) -> bool:
        """True when the measurement can start the filter (``pose_and_cov`` is not None)."""
        return self.kind != 'pixels' or bool(self.fix)


@dataclass
class _Snapshot:
    t: float
    x: np.ndarray
    p: np.ndarray
    last_accept_t: float
    consecutive_gated: int


class WinderEkf:
    """Constant-jerk EKF of the winder pose, 16 states or 20 with the bias (see module
    docstring).

    Attributes after construction: ``counters`` (Counter of outcomes and
    events), ``nis_sum`` / ``nis_count`` per measurement kind, ``last_nis``.
    """

    def __init__(self, config: EkfConfig | None = None, *, engine: str = 'numpy',
                 pixel: PixelConfig | None = None) -> None:
        """``engine``: 'numpy' (hot path with precomputed blocks) or 'filterpy' (reference:
        filterpy's ExtendedKalmanFilter.predict/update do the algebra). ``pixel``: the pixel
        measurement model of ``update_pixels`` (default ``PixelConfig()``).
        """
        if engine not in ('numpy', 'filterpy'):
            raise ValueError(f'ekf: engine must be numpy or filterpy, got {engine!r}')
        self.config = config or EkfConfig.white_snap()
        self.pixel = pixel or PixelConfig()
        self.engine = engine
        #: the prepared update of the last pixel frame applied in order (or replayed),
        #: ``pixel_update.PixelUpdate``; None before one
        self.last_pixel_update: pixel_update.PixelUpdate | None = None
        self._body = self.config.markers.body_points
        #: number of states (``EkfConfig.state_dim``)
        self.dim = self.config.state_dim
        self._biased = self.dim > model.DIM_X
        self._kf = None
        if engine == 'filterpy':
            # imported here: filterpy pulls in scipy.stats, 1.1 s of the node's start-up
            from filterpy.kalman import ExtendedKalmanFilter
            self._kf = ExtendedKalmanFilter(dim_x=self.dim, dim_z=4)
        self._fast = model.FastModel(self.config.snap_density)
        self._h_pose4 = np.eye(4)   # the pose measurement's H = [I4 0 (I4)], its pose block
        # pixel frames are gated per blob (``pixel_update``), not as a whole
        self._gates = {'pose': self._gate(4), 'markers': self._gate(9), 'pixels': math.inf}
        self._q_step = np.diag(np.asarray(self.config.q_per_step, dtype=float))
        self._zero_q = np.zeros((model.DIM_X, model.DIM_X))
        self._eye = np.eye(self.dim)
        self._bias_var = np.asarray(self.config.bias_sigma, dtype=float) ** 2
        self._bias_rate = 1.0 / self.config.bias_time_constant_s
        self._bias_index = np.arange(model.DIM_X, self.dim)
        self._full_zero = np.zeros((self.dim, self.dim))
        floor = self.config.min_variance
        self._floor4, self._floor9 = np.eye(4) * floor, np.eye(9) * floor
        self._r_pose_fixed = np.diag(self.config.r_pose) + self._floor4
        self._r_marker_fixed = np.eye(9) * (self.config.r_marker + floor)
        self.counters: Counter[str] = Counter()
        self.nis_sum: Counter[str] = Counter()
        self.nis_count: Counter[str] = Counter()
        self.last_nis = math.nan
        self._reset_state()

    # ------------------------------------------------------------ public state
    @property
    def initialised(self) -> bool:
        """True once the filter has a state (its initialising fixes seen)."""
        return self._initialised

    @property
    def time(self) -> float:
        """Stamp (s) of the current state; nan before initialisation."""
        return self._t

    @property
    def state(self) -> np.ndarray:
        """(dim,) copy of the current state (derivative-block order, bias states last)."""
        return self._x.copy()

    @property
    def covariance(self) -> np.ndarray:
        """(dim, dim) copy of the current covariance."""
        return self._p.copy()

    @property
    def last_accept_time(self) -> float:
        """Stamp (s) of the last accepted measurement; nan if none."""
        return self._last_accept_t

    def nis_mean(self, kind: str | None = None) -> float:
        """Mean NIS of the applied measurements (of ``kind``, or all); nan if none."""
        if kind is None:
            n = sum(self.nis_count.values())
            return sum(self.nis_sum.values()) / n if n else math.nan
        n = self.nis_count[kind]
        return self.nis_sum[kind] / n if n else math.nan

    def reset(self) -> None:
        """Forget the state (counters are kept); the next fixes re-initialise."""
        self._reset_state()

    # ------------------------------------------------------------ prediction
    def process_noise(self, dt: float) -> np.ndarray:
        """(16, 16) Q of the motion states over ``dt`` s (per-step Q if dt != 0 in that
        model); ``transition_and_noise`` adds the bias states.
        """
        if self.config.process_model == 'per_step':
            return self._q_step if dt != 0.0 else self._zero_q
        return self._fast.white_snap_q(dt)

    def transition_and_noise(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """F and Q (``dim`` x ``dim``) over ``dt`` s. The bias states decay by
        a = exp(-|dt| / tau) with noise bias_sigma^2 (1 - a^2), so that their variance
        stays at bias_sigma^2 (exact discretisation of the Gauss-Markov process).
        """
        f16, q16 = self._fast.transition(dt), self.process_noise(dt)
        if not self._biased:
            return f16, q16
        f, q = self._full_zero.copy(), self._full_zero.copy()
        f[:model.DIM_X, :model.DIM_X] = f16
        q[:model.DIM_X, :model.DIM_X] = q16
        a = math.exp(-abs(dt) * self._bias_rate)
        idx = self._bias_index
        f[idx, idx] = a
        q[idx, idx] = self._bias_var * (1.0 - a * a)
        return f, q

    def predict_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """State (dim,) and covariance (dim, dim) predicted to ``t`` s; the filter is not
        changed.

        For ``t`` before the filter time the mean is extrapolated back exactly and
        the covariance is inflated by Q(|dt|) (conservative). Raises RuntimeError
        before initialisation.
        """
        if not self._initialised:
            raise RuntimeError('ekf: not initialised')
        f, q = self.transition_and_noise(float(t) - self._t)
        p = f @ self._p @ f.T + q
        return f @ self._x, 0.5 * (p + p.T)

    # ------------------------------------------------------------ updates
    def update_pose(self, t: float, pose: np.ndarray, cov: np.ndarray | None = None) -> Outcome:
        """Fuse a triangulated pose (x, y, z m, theta rad), world frame, stamp ``t`` s.

        ``cov`` (4, 4) over (x, y, z, theta); required when the config uses the
        measurement covariance, ignored otherwise. theta may be wrapped.
        """
        meas = self._make_pose(t, pose, cov)
        if meas is None:
            return self._count('invalid')
        return self._ingest(meas)

    def update_markers(self, t: float, markers: np.ndarray,
                       covs: np.ndarray | None = None) -> Outcome:
        """Fuse the triangulated markers: ``markers`` (3, 3) rows p1 p2 p3, metres, world frame.

        ``covs`` (3, 3, 3): the 3x3 covariance (m^2) of each marker; required when the
        config uses the measurement covariance, ignored otherwise.
        """
        meas = self._make_markers(t, markers, covs)
        if meas is None:
            return self._count('invalid')
        return self._ingest(meas)

    def update_pixels(self, t: float, camera, blobs_px: np.ndarray,
                      timing_sigma_s: float = 0.0, noise_scale: float = 1.0) -> Outcome:
        """Fuse one camera frame: ``blobs_px`` (K, 2+) rows (u, v px[, size]) of ``camera``
        (``lsvls_core.camera.PinholeCamera``), captured at ``t`` s (the frame's corrected
        capture time). ``timing_sigma_s``: sigma (s) of that time, carried into the pixel
        noise by each marker's predicted pixel velocity. ``noise_scale``: factor on the
        pixel noise variance ``pixel_sigma_px``^2 of this frame (a camera's estimated noise).

        The blobs are matched to the predicted markers and gated per blob
        (``pixel_update.prepare_update``). Before initialisation a frame whose blobs give a
        one-camera planar pose (``pixel_update.planar_pose``) is an initialising fix.
        Outcomes as the other updates, plus ``empty`` (no blob, or no marker predicted in
        view: the filter is not changed); ``gated`` when every blob fails the gate.
        Counters ``pixel_blobs_applied``, ``pixel_blobs_unassigned`` and
        ``pixel_markers_unmatched`` count the blobs of the frames applied in order.
        """
        meas = self._make_pixels(t, camera, blobs_px, timing_sigma_s)
        if meas is not None:
            if not (math.isfinite(noise_scale) and noise_scale > 0.0):
                return self._count('invalid')
            meas.noise_scale = float(noise_scale)
        if meas is None:
            return self._count('invalid')
        if meas.z.shape[0] == 0:
            return self._count('empty')
        return self._ingest(meas)

    # ------------------------------------------------------------ internals
    def _gate(self, dof: int) -> float:
        p = self.config.gate_probability
        return math.inf if p >= 1.0 else float(chdtri(dof, 1.0 - p))   # chi2.ppf(p, dof)

    def _reset_state(self) -> None:
        self._initialised = False
        self._t = math.nan
        self._last_accept_t = math.nan
        self._consecutive_gated = 0
        self._init_fixes: list[_Measurement] = []
        self._gated_run: list[_Measurement] = []
        self._history: deque[tuple[_Measurement, _Snapshot]] = deque()
        self._x = np.zeros(self.dim)
        self._p = np.eye(self.dim)

    def _count(self, outcome: str) -> str:
        self.counters[outcome] += 1
        return outcome

    @staticmethod
    def _check_cov3(cov: np.ndarray) -> bool:
        """True if the (3, 3) ``cov`` is finite, symmetric and positive definite."""
        (a, b, c), (d, e, f), (g, h, i) = cov.tolist()
        scale = abs(a) + abs(e) + abs(i)
        tol = 1e-9 * scale
        if not (abs(b - d) <= tol and abs(c - g) <= tol and abs(f - h) <= tol):
            return False  # also False for nan
        if not (a > 0.0 and a * e - b * b > 0.0):
            return False
        det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
        return det > 0.0 and math.isfinite(det)

    @staticmethod
    def _check_cov(cov: np.ndarray | None, size: int) -> np.ndarray | None:
        """The symmetrised ``cov`` if it is finite, symmetric and positive definite, else None."""
        if cov is None:
            return None
        cov = np.asarray(cov, dtype=float)
        if cov.shape != (size, size) or not np.isfinite(cov).all():
            return None
        tol = 1e-9 * float(np.abs(np.diag(cov)).sum())
        if float(np.abs(cov - cov.T).max()) > tol:
            return None
        cov = 0.5 * (cov + cov.T)
        try:
            np.linalg.cholesky(cov)
        except np.linalg.LinAlgError:
            return None
        return cov

    def _make_pose(self, t: float, pose, cov) -> _Measurement | None:
        pose = np.array(pose, dtype=float).reshape(-1)
        if pose.shape != (4,) or not np.isfinite(pose).all() or not math.isfinite(t):
            return None
        checked = self._check_cov(cov, 4)
        if cov is not None and checked is None:
            return None
        if self.config.use_measurement_covariance:
            if checked is None:
                return None
            r = checked * self.config.measurement_cov_scale + self._floor4
        else:
            r = self._r_pose_fixed
        return _Measurement(float(t), 'pose', pose, r)

    def _make_markers(self, t: float, markers, covs) -> _Measurement | None:
        markers = np.array(markers, dtype=float)
        if markers.shape != (3, 3) or not np.isfinite(markers).all() or not math.isfinite(t):
            return None
        r = np.zeros((9, 9))
        if covs is not None:
            covs = np.asarray(covs, dtype=float)
            if covs.shape != (3, 3, 3):
                return None
            for i in range(3):
                if not self._check_cov3(covs[i]):
                    return None
                r[3 * i:3 * i + 3, 3 * i:3 * i + 3] = covs[i]
            r = 0.5 * (r + r.T)
        if self.config.use_measurement_covariance:
            if covs is None:
                return None
            r = r * self.config.measurement_cov_scale + self._floor9
        else:
            r = self._r_marker_fixed
        # a degenerate layout (p3 on P) cannot give a heading
        centre = 0.5 * (markers[0] + markers[1])
        if math.hypot(markers[2, 0] - centre[0], markers[2, 1] - centre[1]) < 1e-3:
            return None
        return _Measurement(float(t), 'markers', markers.reshape(-1), r)

    def _make_pixels(self, t: float, camera, blobs, timing_sigma_s: float
                     ) -> _Measurement | None:
        blobs = np.array(blobs, dtype=float)
        if blobs.size == 0:
            blobs = np.zeros((0, 2))
        if (blobs.ndim != 2 or blobs.shape[1] < 2 or blobs.shape[0] > self.pixel.max_blobs
                or not math.isfinite(t) or not (math.isfinite(timing_sigma_s)
                                                and timing_sigma_s >= 0.0)
                or not hasattr(camera, 'project')):
            return None
        uv = blobs[:, :2]
        if not np.isfinite(uv).all():
            return None
        meas = _Measurement(float(t), 'pixels', uv, None, camera, float(timing_sigma_s))
        if not self._initialised and uv.shape[0] >= 3:
            fix = pixel_update.planar_pose(camera, uv, self._body, self.pixel)
            meas.fix = fix[:2] if fix is not None else ()
        return meas

    def _snapshot(self) -> _Snapshot:
        return _Snapshot(self._t, self._x.copy(), self._p.copy(), self._last_accept_t,
                         self._consecutive_gated)

    def _restore(self, snap: _Snapshot) -> None:
        self._t = snap.t
        self._x = snap.x.copy()
        self._p = snap.p.copy()
        self._last_accept_t = snap.last_accept_t
        self._consecutive_gated = snap.consecutive_gated
        # the gated run is state too: what was gated after the snapshot is re-stepped
        self._gated_run = [m for m in self._gated_run if m.t <= snap.t]

    def _ingest(self, meas: _Measurement) -> str:
        cfg = self.config
        if not self._initialised:
            return self._count(self._initialise(meas))
        dt = meas.t - self._t
        if dt < 0.0:
            if -dt > cfg.backwards_reset_s:
                return self._count(self._restart(meas, 'reset_time_backwards'))
            return self._count(self._replay(meas))
        if meas.t - self._last_accept_t > cfg.max_gap_s:
            return self._count(self._restart(meas, 'reset_gap'))
        outcome = self._step(meas)
        if outcome == 'gated' and self._consecutive_gated >= cfg.max_consecutive_gated:
            run = [m for m in self._gated_run if 0.0 <= meas.t - m.t <= cfg.init_max_interval_s
                   and self._ensure_fix(m)]
            self._reset_state()
            if len(run) >= 2:
                self._start_from_fit(run)
            else:
                self._init_fixes = run
            return self._count('reset_jump')
        return self._count(outcome)

    def _restart(self, meas: _Measurement, reason: str) -> str:
        self._reset_state()
        self._init_fixes = [meas] if self._ensure_fix(meas) else []
        return reason

    def _ensure_fix(self, meas: _Measurement) -> bool:
        """True if ``meas`` can be an initialising fix; a camera frame seen while the
        filter ran gets its one-camera pose computed here.
        """
        if meas.kind == 'pixels' and meas.fix is None:
            fix = (pixel_update.planar_pose(meas.camera, meas.z, self._body, self.pixel)
                   if meas.z.shape[0] >= 3 else None)
            meas.fix = fix[:2] if fix is not None else ()
        return meas.is_fix

    def _initialise(self, meas: _Measurement) -> str:
        """Collect ``meas``; once the fixes of the last ``init_max_interval_s`` number
        ``init_fixes`` or span ``init_span_s``, start from their fit (``_start_from_fit``).
        """
        cfg = self.config
        if not self._ensure_fix(meas):
            return 'init_pending'
        by_stamp = {m.t: m for m in self._init_fixes}
        by_stamp[meas.t] = meas
        newest = max(by_stamp)
        window = [by_stamp[t] for t in sorted(by_stamp) if newest - t <= cfg.init_max_interval_s]
        if len(window) < cfg.init_fixes and not (
                len(window) >= 2 and window[-1].t - window[0].t >= cfg.init_span_s):
            self._init_fixes = window
            return 'init_pending'
        self._start_from_fit(window)
        return 'initialised'

    def _start_from_fit(self, fixes: list[_Measurement]) -> None:
        """State and covariance at the last of ``fixes`` (>= 2, increasing stamps) from a
        weighted least-squares fit, per pose coordinate, of position, velocity and
        acceleration (prior N(0, init_sigma_acc^2)); jerks N(0, init_sigma_jerk^2).
        theta is unwrapped along the fixes. Coordinates are fitted independently
        (the cross-covariances of one fix are dropped).
        """
        cfg = self.config
        poses, variances = [], []
        for m in fixes:
            pose, cov = m.pose_and_cov()
            poses.append(pose)
            variances.append(np.diag(cov))
        z = np.array(poses)                                        # (N, 4)
        z[:, 3] = np.unwrap(z[:, 3])
        w = 1.0 / np.maximum(np.array(variances), cfg.min_variance)  # (N, 4)
        tau = np.array([m.t for m in fixes]) - fixes[-1].t
        basis = np.column_stack([np.ones_like(tau), tau, 0.5 * tau * tau])  # (N, 3)
        normal = np.einsum('nj,na,nb->jab', w, basis, basis)       # (4, 3, 3)
        normal[:, 2, 2] += 1.0 / np.maximum(np.asarray(cfg.init_sigma_acc) ** 2, 1e-12)
        cov = np.linalg.inv(normal)
        coef = np.einsum('jab,nj,nb,nj->ja', cov, w, basis, z)     # (4, 3)
        x = np.zeros(self.dim)
        p = np.zeros((self.dim, self.dim))
        for j in range(4):
            idx = [model.POS.start + j, model.VEL.start + j, model.ACC.start + j]
            x[idx] = coef[j]
            p[np.ix_(idx, idx)] = cov[j]
        p[model.JERK, model.JERK] = np.diag(np.asarray(cfg.init_sigma_jerk) ** 2)
        if self._biased:
            # the fit is of pose + bias: with b ~ N(0, B), pose = fit - b has the extra
            # variance B and the covariance -B with b
            bias = np.diag(self._bias_var)
            p[model.POS, model.POS] += bias
            p[model.BIAS, model.BIAS] = bias
            p[model.POS, model.BIAS] = -bias
            p[model.BIAS, model.POS] = -bias
        x[model.THETA] = model.wrap_pi(float(x[model.THETA]))
        self._x = x
        self._p = 0.5 * (p + p.T)
        self._t = fixes[-1].t
        self._last_accept_t = fixes[-1].t
        self._consecutive_gated = 0
        self._gated_run = []
        self._init_fixes = []
        self._history.clear()
        self._initialised = True

    def _predict(self, t: float) -> None:
        dt = t - self._t
        if dt != 0.0:
            f, q = self.transition_and_noise(dt)
            if self._kf is not None:
                kf = self._kf
                kf.x, kf.P, kf.F, kf.Q = self._x, self._p, f, q
                kf.predict()
                self._x, self._p = kf.x, kf.P
            else:
                self._x = f @ self._x
                self._p = f @ self._p @ f.T + q
        self._t = t

    def _step(self, meas: _Measurement, *, count_stats: bool = True) -> str:
        """Predict to the measurement stamp, gate and update, recording the step in the
        history (for replays) and the gated run. Returns applied / gated.
        """
        before = self._snapshot()
        self._predict(meas.t)
        x, p = self._x, self._p
        # the measurement sees u = pose + bias (u = pose without bias states); H = H4 M
        # with M = [I4 0 (I4)] picking u out of the state. Pixels see the pose itself.
        biased = self._biased and meas.kind != 'pixels'
        u = x[:4] + x[model.BIAS] if biased else x
        r = meas.r
        prep = None
        if meas.kind == 'pose':
            h4 = self._h_pose4
            y = model.pose_residual(meas.z, u[:4])
        elif meas.kind == 'markers':
            h4 = model.markers_jacobian_h(u, self._body)[:, :4]
            y = meas.z - model.h_markers(u, self._body)
        else:
            prep = pixel_update.prepare_update(meas.camera, x[:4], x[model.VEL], p[:4, :4],
                                               meas.z, self._body, self.pixel,
                                               meas.timing_sigma_s, meas.noise_scale)
            if prep is None:   # nothing in view: as if the frame had not come
                self._restore(before)
                return 'empty'
            h4, y, r = prep.h4, prep.y, prep.r
        pm = p[:, :4] + p[:, model.BIAS] if biased else p[:, :4]  # P M^T
        pht = pm @ h4.T
        mpm = pm[:4] + pm[model.BIAS] if biased else pm[:4]   # M P M^T
        s = h4 @ mpm @ h4.T + r
        sol = None
        if y.size:
            try:
                sol = np.linalg.solve(s, np.column_stack([y, pht.T]))
            except np.linalg.LinAlgError:
                pass
        nis = float(y @ sol[:, 0]) if sol is not None else math.inf
        if prep is not None and count_stats:
            self.last_pixel_update = prep
            self.counters['pixel_blobs_applied'] += prep.accepted
            self.counters['pixel_blobs_unassigned'] += prep.unassigned_blobs
            self.counters['pixel_markers_unmatched'] += prep.candidates - prep.accepted
        self._history.append((meas, before))
        self._trim_history(meas.t)
        if sol is None or not nis <= self._gates[meas.kind]:
            self._consecutive_gated += 1
            self._gated_run.append(meas)
            del self._gated_run[:-self.config.max_consecutive_gated]
            return 'gated'
        if self._kf is not None:
            kf = self._kf
            kf.x, kf.P = x, p
            h = np.zeros((h4.shape[0], self.dim))
            h[:, :4] = h4
            if biased:
                h[:, model.BIAS] = h4

            def measured(v: np.ndarray) -> np.ndarray:
                return v[:4] + v[model.BIAS] if biased else v[:4]
            if meas.kind == 'pose':
                kf.update(meas.z, lambda _x: h, measured, R=meas.r,
                          residual=model.pose_residual)
            elif meas.kind == 'pixels':
                # the innovation is made by the correspondence: z = y, h(x) = 0
                kf.update(y, lambda _x: h, lambda _x: np.zeros_like(y), R=r)
            else:
                kf.update(meas.z, lambda _x: h,
                          lambda v: model.h_markers(measured(v), self._body), R=meas.r)
            self._x, new_p = kf.x, kf.P
        else:
            k = sol[:, 1:].T
            self._x = x + k @ y
            i_kh = self._eye.copy()
            kh4 = k @ h4
            i_kh[:, :4] -= kh4
            if biased:
                i_kh[:, model.BIAS] -= kh4
            new_p = i_kh @ p @ i_kh.T + k @ r @ k.T
        self._p = 0.5 * (new_p + new_p.T)
        self._consecutive_gated = 0
        self._gated_run = []
        self._last_accept_t = meas.t
        if count_stats:
            self.last_nis = nis
            self.nis_sum[meas.kind] += nis
            self.nis_count[meas.kind] += 1
        return 'applied'

    def _trim_history(self, now: float) -> None:
        horizon = now - self.config.history_s
        while self._history and self._history[0][0].t < horizon:
            self._history.popleft()

    def _replay(self, late: _Measurement) -> str:
        """Apply ``late`` at its stamp: roll back to the snapshot before it, re-run the rest."""
        if self._t - late.t > self.config.history_s:
            return 'late'
        entries = list(self._history)
        k = next((i for i, (m, _) in enumerate(entries) if m.t > late.t), None)
        if k is None or entries[k][1].t > late.t:
            return 'late'
        self._restore(entries[k][1])
        self._history = deque(entries[:k])
        outcome = self._step(late)
        for meas, _ in entries[k:]:
            self._step(meas, count_stats=False)
        if outcome == 'empty':
            return outcome
        return 'replayed' if outcome == 'applied' else 'gated'
