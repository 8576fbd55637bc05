"""Synchronising the frames of free-running 100 Hz cameras into frame sets (ROS-free).

Every Wiimote runs its own 100 Hz clock: its frames are regularly spaced in the
camera's time base, but the host stamps them with jitter, and the phases of two
cameras are unrelated (up to half a period, 5 ms, apart with nearest-frame
pairing). ``FrameSynchroniser`` does three things per camera and per set:

1. **Clock model.** Each camera's stamps are fitted online by a straight line
   ``t(n) = a + b n`` over its frame index ``n`` (exponentially forgotten
   weighted least squares with a weak prior of the nominal period on ``b``).
   The index comes from the model: a dropout of k frames advances ``n`` by
   ``round(gap / b)``. Stamps whose residual exceeds ``outlier_sigma`` times the
   running jitter estimate are kept out of the fit. The *corrected* stamp of a
   frame is ``a + b n``: the jitter is averaged away and drift is followed.
   A silence longer than ``reset_gap`` (camera slept, woke) restarts the model.
2. **Approximate-time grouping.** Sets are made on a regular epoch grid
   ``k * period`` of the host clock. A camera joins the set of epoch ``e`` when
   it has a frame within ``slop`` of ``e`` (corrected stamps), or frames on
   both sides of ``e`` at most ``max_interp_gap`` apart (across a lost frame). The set of ``e``
   is emitted once every awake, live camera has a frame after ``e`` or once the
   newest stamp seen is ``max_wait`` past ``e``; cameras that are asleep
   (``set_awake``) or silent for ``max_wait`` are not waited for.
3. **Common epoch.** Each camera's blobs are brought to ``e`` by linear
   interpolation of each blob's pixel track between the camera's consecutive
   frames around ``e`` (blobs associated by nearest neighbour), so that the
   skew between cameras does not become a position error. After a camera's
   last frame its track is extrapolated from its last two frames; a camera's
   first frame after waking joins only if within ``max_uncompensated_skew``.

Units: seconds (host clock, float) and pixels. Blob arrays are (K, 3) float64
rows ``(u px, v px, size)`` of the interpolated 1024 x 768 Wiimote image.

Conventions
-----------
* A camera's constant latency between capture and its stamp is not observable
  from the stamps alone; the driver's stamp is taken to be unbiased.
* Bad frames (unknown camera, more than ``max_blobs`` blobs, non-monotonic,
  future or far-past stamps) are dropped whole; NaN or out-of-range blobs are
  dropped singly. Each drop is counted in ``FrameSynchroniser.counters``.
"""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass, field
import math
from typing import Iterable

import numpy as np

from lsvls_core.camera import camera_id_from_frame
from lsvls_core.params import default_of as _d
from triangulation.params import FRAME_SYNC_SPECS

NOMINAL_PERIOD_S = 0.01
EMPTY_BLOBS = np.zeros((0, 3))
EMPTY_BLOBS.setflags(write=False)


@dataclass(frozen=True)
class CameraObservation:
    """One camera's blobs at a set's epoch.

    Attributes
    ----------
    camera_id : int
    blobs : (K, 3) float64, rows (u px, v px, size), brought to the set epoch
    raw_stamp : float, s, host stamp of the camera's frame nearest to the epoch
    corrected_stamp : float, s, clock-model capture time of that frame
    interpolated : bool, True when the blobs were interpolated to the epoch
    timing_sigma : float, s, standard error of the corrected stamp (clock model)
    sigma_scale : (K,) float64, pixel noise of each blob relative to one raw frame's:
        interpolating between frames a and b with weight alpha averages their
        noise, sqrt((1 - alpha)^2 + alpha^2); 1 for blobs taken as they are
    """

    camera_id: int
    blobs: np.ndarray
    raw_stamp: float
    corrected_stamp: float
    interpolated: bool
    timing_sigma: float
    sigma_scale: np.ndarray | None = None

    def scales(self) -> np.ndarray:
        """(K,) sigma_scale, ones when not given."""
        if self.sigma_scale is None:
            return np.ones(self.blobs.shape[0])
        return self.sigma_scale


@dataclass(frozen=True)
class FrameSet:
    """A synchronised frame set: the observations of all cameras at one epoch (s)."""

    epoch: float
    observations: tuple[CameraObservation, ...]

    @property
    def camera_ids(self) -> tuple[int, ...]:
        """Ids of the cameras in the set."""
        return tuple(o.camera_id for o in self.observations)

    @property
    def skew_before(self) -> np.ndarray:
        """(C,) s: raw stamp of each camera's nearest frame minus the epoch."""
        return np.array([o.raw_stamp - self.epoch for o in self.observations])

    @property
    def skew_after(self) -> np.ndarray:
        """(C,) s: remaining timing error of each observation (estimated).

        For an interpolated observation this is the clock model's standard error;
        otherwise the corrected stamp of the frame used minus the epoch.
        """
        return np.array([o.timing_sigma if o.interpolated else o.corrected_stamp - self.epoch
                         for o in self.observations])


@dataclass
class _Frame:
    index: int
    raw: float
    stamp: float
    blobs: np.ndarray
    rows: list   # the blobs as Python rows: the interpolation works on them


#: ``CameraClock.observe``'s model of the link: a frame is late beyond the jitter (a stall)
#: with this probability, by an exponential delay of this mean (s); frames are lost in runs
#: (each lost frame after the first costs this much: a run continues with p = 0.9).
LATE_PROB = 0.01
LATE_SCALE_S = 0.1
LOSS_RUN_COST = -math.log(0.9)
#: ``CameraClock.loss_prob`` is learnt over about 1 / LOSS_GAIN frames, and kept at least
#: MIN_LOSS_PROB (the default prior).
LOSS_GAIN = 0.005
MIN_LOSS_PROB = 0.02
#: A model with fewer frames than this starts again at a queued frame (``observe``).
YOUNG_FRAMES = 8
#: Residuals beyond this many sigma teach the jitter estimate as if they were at it.
JITTER_CLIP = 2.5
#: A stamp less than this fraction of a frame period after the previous one of the same
#: camera came queued behind it (``CameraClock.observe``).
QUEUE_GAP = 0.1


def _neg_log_phi(z: float) -> float:
    """-log of the standard normal distribution function at ``z``."""
    if z < -30.0:
        return 0.5 * z * z + math.log(-z * math.sqrt(2.0 * math.pi))
    return -math.log(0.5 * math.erfc(-z / math.sqrt(2.0)))


class CameraClock:
    """Online clock model ``t(n) = a + b n`` of one free-running camera.

    Exponentially forgotten least squares (factor ``forgetting`` per frame
    index) of host stamps over frame index, with a prior ``b ~ period`` of
    weight ``prior_weight`` (frames^2). Sums are kept relative to the newest
    frame so that long runs stay well conditioned.
    """

    def __init__(self, period: float = NOMINAL_PERIOD_S, *, forgetting: float = 0.995,
                 prior_weight: float = 2.5e5, jitter_guess: float = 1e-3,
                 outlier_sigma: float = 4.0, min_outlier_gate: float = 1.5e-3,
                 loss_prob: float = 0.02, commit_delay: int = 4) -> None:
        self.period = period
        self.loss_prob = loss_prob
        self.commit_delay = commit_delay
        self._pending: deque[tuple[float, bool]] = deque()   # (stamp s, came queued)
        self._last_stamp = -math.inf
        self._queue_run = 0
        self.index_sigma = 0.0
        self.newest_index = -1                # index ``observe`` gave the newest frame
        self.forgetting = forgetting
        self.prior_weight = prior_weight
        self.outlier_sigma = outlier_sigma
        self.min_outlier_gate = min_outlier_gate
        self.jitter_guess = jitter_guess
        self.reset()

    def reset(self) -> None:
        """Forget everything (new segment: the camera restarted or was silent)."""
        self._pending.clear()
        self._queue_run = 0
        self.count = 0
        self.index = -1
        self.t_ref = 0.0
        self._w = self._sn = self._st = self._snn = self._snt = 0.0
        self._a = 0.0
        self._b = self.period
        self.jitter_var = self.jitter_guess ** 2
        self.last_residual = 0.0

    @property
    def slope(self) -> float:
        """Estimated frame period in host seconds."""
        return self._b

    @property
    def drift_ppm(self) -> float:
        """Estimated drift of the camera clock against the nominal period, ppm."""
        return (self._b / self.period - 1.0) * 1e6

    def predict(self, index: int) -> float:
        """Corrected capture time (s) of frame ``index``."""
        return self.t_ref + self._a + self._b * (index - self.index)

    def index_of(self, stamp: float) -> int:
        """Frame index of a new stamp (rounded from the model; ``observe`` numbers the
        frames of an in-order link better).
        """
        if self.count == 0:
            return 0
        return self.index + int(round((stamp - self.predict(self.index)) / self._b))

    def observe(self, stamp: float) -> tuple[int, float, bool]:
        """Add the next frame of a link that delivers in order, stamped ``stamp`` s (not
        before the previous one); returns (its frame index, its corrected capture time s,
        whether its stamp is an outlier of the model).

        The frames' indices are the most likely numbering of the last ``commit_delay``
        stamps together (Viterbi over the skips: each stamp's residual from the model ~
        N(0, jitter), each frame lost in between with probability ``loss_prob``): one stamp
        alone cannot tell a late frame from a lost one once the jitter nears the period,
        the ones behind it can (a late frame's successor is on time, a lost frame's is not).
        A stamp is committed to the fit ``commit_delay`` frames later, with the index the
        frames since have settled; the newest frame's corrected time is the model at its
        most likely index, and ``index_sigma`` (s) the spread of its time over the
        numberings the stamps leave open (a frame after a long silence: late or after lost
        ones; 0 when one numbering is certain).
        """
        self.index_sigma = 0.0
        if self.count == 0:
            self._last_stamp = stamp
            self.newest_index = 0
            corrected, outlier = self.update(0, stamp)
            return 0, corrected, outlier
        queued = stamp - self._last_stamp < QUEUE_GAP * self._b
        if queued and self.count + len(self._pending) < YOUNG_FRAMES:
            # a queue while the model is young: the newest frame of it is the one nearest
            # its stamp (the earlier ones waited), so the model starts again from it
            self.reset()
            return self.observe(stamp)
        self._last_stamp = stamp
        self._queue_run = self._queue_run + 1 if queued else 0
        self._pending.append((stamp, queued))
        path = self._best_path()
        # frames lost inside a queue leave no trace in the stamps: the k-th queued frame in
        # a row is off by a Poisson count of lost frames (variance k loss_prob periods^2)
        self.index_sigma = math.hypot(self.index_sigma,
                                      self._b * math.sqrt(self.loss_prob * self._queue_run))
        while len(self._pending) > self.commit_delay:
            first, was_queued = self._pending.popleft()
            index = path.pop(0)
            self._learn_loss(index - self.index - 1)
            self.update(index, first, learn=not was_queued)
        index = self.newest_index = path[-1]
        corrected = self.predict(index)
        gate = max(self.outlier_sigma * math.sqrt(self.jitter_var), self.min_outlier_gate)
        if corrected > stamp + gate:
            # a frame is not captured after it arrived: the numbering ran ahead
            self.index_sigma = max(self.index_sigma, corrected - stamp)
            return index, stamp, True
        return index, corrected, abs(stamp - corrected) > gate

    def _learn_loss(self, skipped: int) -> None:
        """Teach ``loss_prob`` whether frames were lost before a committed one: the running
        share (about the last 1 / LOSS_GAIN frames) of frames that a run of lost frames came
        before -- the chance a run starts, which is what the Viterbi's first lost frame costs;
        a long burst is one run -- at least ``MIN_LOSS_PROB`` (the prior: learning a rarer
        loss than that makes a late frame look lost less often than it is, measured worse).
        """
        self.loss_prob += LOSS_GAIN * (float(skipped > 0) - self.loss_prob)
        self.loss_prob = max(self.loss_prob, MIN_LOSS_PROB)

    def _best_path(self) -> list[int]:
        """Most likely indices of the pending stamps (see ``observe``)."""
        sigma = math.sqrt(max(self.jitter_var, 1e-10))
        loss_start = -math.log(min(max(self.loss_prob, 1e-9), 0.5))
        late = -math.log(LATE_PROB)
        t0 = self.predict(self.index)
        costs: dict[int, float] = {self.index: 0.0}
        back: list[dict[int, int]] = []
        for stamp, queued in self._pending:
            low = min(costs) + 1
            centre = self.index + int(round((stamp - t0) / self._b))
            # a frame right behind the previous one waited for it (in-order link): its
            # own delay was at most the wait, P = Phi(residual / sigma); else the
            # residual's density
            layer: dict[int, float] = {}
            links: dict[int, int] = {}
            # the next indices (a late frame) and those about the model's (lost frames)
            for n in sorted(set(range(low, low + 4))
                            | set(range(max(centre - 3, low), centre + 4))):
                residual = stamp - self.predict(n)
                z = residual / sigma
                if queued:
                    fit = _neg_log_phi(z)
                elif z > 0.0:
                    # the link's delay has a long right tail (stalls): a late frame
                    fit = min(0.5 * z * z, late + residual / LATE_SCALE_S)
                else:
                    fit = 0.5 * z * z
                best_prev, best = None, math.inf
                for prev, cost in costs.items():
                    if prev < n:
                        skipped = n - prev - 1
                        total = cost + (loss_start + (skipped - 1) * LOSS_RUN_COST
                                        if skipped else 0.0)
                        if total < best:
                            best_prev, best = prev, total
                if best_prev is not None:
                    layer[n] = best + fit
                    links[n] = best_prev
            costs = layer
            back.append(links)
        n = min(costs, key=costs.get)
        # the spread of the newest frame's time over the numberings still in the running
        t_best, best = self.predict(n), costs[n]
        weights = {m: math.exp(best - c) for m, c in costs.items() if c - best < 20.0}
        spread = sum(w * (self.predict(m) - t_best) ** 2 for m, w in weights.items())
        self.index_sigma = math.sqrt(spread / sum(weights.values()))
        path = [n]
        for links in reversed(back[1:]):
            n = links[n]
            path.append(n)
        return path[::-1]

    def timing_sigma(self) -> float:
        """Standard error (s) of the corrected stamp of the newest frame."""
        if self.count == 0:
            return math.sqrt(self.jitter_var)
        det = self._w * (self._snn + self.prior_weight) - self._sn * self._sn
        if det <= 0.0:
            return math.sqrt(self.jitter_var)
        return math.sqrt(self.jitter_var * (self._snn + self.prior_weight) / det)

    def update(self, index: int, stamp: float, learn: bool = True) -> tuple[float, bool]:
        """Add frame ``index`` stamped ``stamp``; returns (corrected stamp, was_outlier).
        ``learn``: its residual teaches the jitter (not for a frame that came queued behind
        another: its delay is the wait, not the link's jitter).
        """
        if self.count == 0:
            self.index = index
            self.t_ref = stamp
            self._w, self._st = 1.0, 0.0
            self._a, self._b = 0.0, self.period
            self.count = 1
            return stamp, False
        d = index - self.index
        e = stamp - self.t_ref
        predicted = self._a + self._b * d
        residual = e - predicted
        # move the reference to (index, stamp): exact algebra on the sums
        decay = self.forgetting ** d
        sn_old = self._sn
        self._snn = (self._snn - 2.0 * d * sn_old + d * d * self._w) * decay
        self._snt = (self._snt - d * self._st - e * (sn_old - d * self._w)) * decay
        self._sn = (sn_old - d * self._w) * decay
        self._st = (self._st - e * self._w) * decay
        self._w *= decay
        self.index, self.t_ref = index, stamp
        gate = max(self.outlier_sigma * math.sqrt(self.jitter_var), self.min_outlier_gate)
        outlier = abs(residual) > gate and self.count >= 3
        if self.count > 3 and learn:
            # every residual, clipped at 2.5 sigma, teaches the jitter (an outlier too: a
            # jitter larger than the guess would otherwise never be learnt)
            clip = JITTER_CLIP ** 2 * self.jitter_var
            self.jitter_var += (min(residual * residual, clip) - self.jitter_var) * 0.02
        if not outlier:
            # the new point sits at (n_rel, t_rel) = (0, 0): only the weight grows
            self._w += 1.0
            self.count += 1
        rho = self.prior_weight
        m00, m01, m11 = self._w, self._sn, self._snn + rho
        det = m00 * m11 - m01 * m01
        r0, r1 = self._st, self._snt + rho * self._b
        if det > 0.0:
            self._a = (m11 * r0 - m01 * r1) / det
            self._b = (m00 * r1 - m01 * r0) / det
        else:  # pragma: no cover - the prior keeps det > 0
            self._a = r0 / max(m00, 1e-12)
        self.last_residual = residual
        return self.t_ref + self._a, outlier


def _rows(blobs) -> list[list[float]]:
    """Blobs as a list of [u, v, ...] rows (arrays converted; lists as they are)."""
    return blobs.tolist() if isinstance(blobs, np.ndarray) else blobs


def associate_blobs(a, b, gate_px: float) -> list[tuple[int, int]]:
    """Greedy nearest-neighbour pairs (i, j) between (Ka, >=2) and (Kb, >=2) blobs
    (arrays or lists of rows).

    Pairs further apart than ``gate_px`` pixels are not made; each blob is used
    once. Pure Python: the Wiimote reports at most four blobs.
    """
    la = _rows(a)
    lb = _rows(b)
    cands = sorted((math.hypot(pa[0] - pb[0], pa[1] - pb[1]), i, j)
                   for i, pa in enumerate(la) for j, pb in enumerate(lb))
    pairs: list[tuple[int, int]] = []
    used_a: set[int] = set()
    used_b: set[int] = set()
    for d, i, j in cands:
        if d > gate_px:
            break
        if i in used_a or j in used_b:
            continue
        pairs.append((i, j))
        used_a.add(i)
        used_b.add(j)
    return pairs


def interpolate_blobs(frame_a, t_a: float, frame_b, t_b: float,
                      epoch: float, gate_px: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Blobs of the frame nearer to ``epoch`` moved along their tracks to ``epoch``.

    ``frame_a`` (t_a <= epoch) and ``frame_b`` (t_b >= epoch) are (K, 3) arrays (or
    lists of rows) of the same camera. Returns ((K, 3) blobs, (K,) noise scale of each blob (see
    ``CameraObservation.sigma_scale``), number of blobs left unmoved because they
    had no partner within ``gate_px``).
    """
    alpha = (epoch - t_a) / (t_b - t_a) if t_b > t_a else 0.0
    near_a = alpha <= 0.5
    base, other = (frame_a, frame_b) if near_a else (frame_b, frame_a)
    beta = alpha if near_a else 1.0 - alpha
    out = [list(row) for row in _rows(base)]
    if not out:
        return EMPTY_BLOBS, np.ones(0), 0
    scale = [1.0] * len(out)
    lo = _rows(other)
    pairs = associate_blobs(out, lo, gate_px) if lo else []
    s = math.sqrt((1.0 - beta) ** 2 + beta ** 2)
    for i, j in pairs:
        row, o = out[i], lo[j]
        row[0] += beta * (o[0] - row[0])
        row[1] += beta * (o[1] - row[1])
        scale[i] = s
    return np.array(out), np.array(scale), len(out) - len(pairs)


@dataclass
class _CameraState:
    clock: CameraClock
    frames: deque = field(default_factory=lambda: deque(maxlen=16))
    last_raw: float = -math.inf
    newest: float = -math.inf
    pending: tuple[float, np.ndarray] | None = None


@dataclass(frozen=True)
class SyncConfig:
    """Settings of ``FrameSynchroniser``; the defaults are the frame_sync node's
    (``triangulation.params.FRAME_SYNC_SPECS``).

    period_s : nominal frame period, s (Wiimote: 0.01)
    slop_s : a camera joins a set when it has a frame within this many s of the epoch
    max_wait_s : longest time (s, stream time) a set waits for a late camera
    max_interp_gap_s : longest gap (s) between two frames that are interpolated
    compensate : False = nearest frame, raw stamps (the baseline without skew compensation)
    min_cameras_per_set : sets with fewer cameras that have blobs are not emitted
    width_px, height_px : image size; blobs outside [0, width] x [0, height] are dropped
    max_blobs : frames with more blobs are dropped (Wiimote: 4)
    max_size : largest valid blob size (Wiimote size units, 1..15)
    track_gate_px : largest pixel motion of a blob between consecutive frames
    reset_gap_s : a camera silent this long (s) restarts its clock model
    max_future_s, max_age_s : with ``receive_time``, frames stamped more than
        ``max_future_s`` after it or more than ``max_age_s`` before it are dropped
    clock_window_frames : effective number of frames in the clock fit
    jitter_guess_s : initial stamp jitter (s), sets the outlier gate until learnt
    drift_prior_ppm : one-sigma prior on the clock drift, ppm
    outlier_sigma : stamps further from the clock line (in jitter sigmas) stay out of the fit
    max_uncompensated_skew_s : with ``compensate``, an observation that can be neither
        interpolated nor extrapolated (a camera's first frame after waking) is left out
        of the set when its frame is further than this (s) from the epoch
    """

    period_s: float = _d(FRAME_SYNC_SPECS, 'period_s')
    slop_s: float = _d(FRAME_SYNC_SPECS, 'slop_s')
    max_wait_s: float = _d(FRAME_SYNC_SPECS, 'max_wait_s')
    max_interp_gap_s: float = _d(FRAME_SYNC_SPECS, 'max_interp_gap_s')
    compensate: bool = _d(FRAME_SYNC_SPECS, 'compensate')
    min_cameras_per_set: int = _d(FRAME_SYNC_SPECS, 'min_cameras_per_set')
    width_px: float = 1024.0
    height_px: float = 768.0
    max_blobs: int = _d(FRAME_SYNC_SPECS, 'max_blobs')
    max_size: float = 15.0
    track_gate_px: float = _d(FRAME_SYNC_SPECS, 'track_gate_px')
    reset_gap_s: float = _d(FRAME_SYNC_SPECS, 'reset_gap_s')
    max_future_s: float = _d(FRAME_SYNC_SPECS, 'max_future_s')
    max_age_s: float = _d(FRAME_SYNC_SPECS, 'max_age_s')
    clock_window_frames: float = _d(FRAME_SYNC_SPECS, 'clock_window_frames')
    jitter_guess_s: float = _d(FRAME_SYNC_SPECS, 'jitter_guess_s')
    drift_prior_ppm: float = _d(FRAME_SYNC_SPECS, 'drift_prior_ppm')
    outlier_sigma: float = _d(FRAME_SYNC_SPECS, 'outlier_sigma')
    max_uncompensated_skew_s: float = _d(FRAME_SYNC_SPECS, 'max_uncompensated_skew_s')

    def __post_init__(self) -> None:
        if not self.period_s > 0 or not self.slop_s > 0 or not self.max_wait_s >= 0:
            raise ValueError('frame sync: period_s and slop_s must be positive, '
                             'max_wait_s >= 0')
        if not self.min_cameras_per_set >= 1 or not self.max_blobs >= 1:
            raise ValueError('frame sync: min_cameras_per_set and max_blobs must be >= 1')


class FrameSynchroniser:
    """Groups per-camera frames into synchronised ``FrameSet`` s (see module doc).

    camera_ids : the ids of the rig's cameras; frames from others are dropped;
    config : the settings (``SyncConfig``; None = the node's defaults)
    """

    def __init__(self, camera_ids: Iterable[int], config: SyncConfig | None = None) -> None:
        config = config or SyncConfig()
        self.config = config
        self.period = period = config.period_s
        self.slop = config.slop_s
        self.max_wait = config.max_wait_s
        self.max_interp_gap = config.max_interp_gap_s
        self.max_uncompensated_skew = config.max_uncompensated_skew_s
        self.compensate = config.compensate
        self.min_cameras = config.min_cameras_per_set
        self.width, self.height = config.width_px, config.height_px
        self.max_blobs = config.max_blobs
        self.max_size = config.max_size
        self.track_gate_px = config.track_gate_px
        self.reset_gap = config.reset_gap_s
        self.max_future = config.max_future_s
        self.max_age = config.max_age_s
        clock_window = config.clock_window_frames
        drift_prior_ppm = config.drift_prior_ppm
        jitter_guess = config.jitter_guess_s
        outlier_sigma = config.outlier_sigma
        forgetting = 1.0 - 1.0 / max(clock_window, 2.0)
        sigma_b = period * drift_prior_ppm * 1e-6
        prior_weight = (jitter_guess / sigma_b) ** 2 if sigma_b > 0 else 1e12
        self._cams: dict[int, _CameraState] = {
            int(c): _CameraState(CameraClock(period, forgetting=forgetting,
                                             prior_weight=prior_weight,
                                             jitter_guess=jitter_guess,
                                             outlier_sigma=outlier_sigma))
            for c in camera_ids}
        self._awake: set[int] = set(self._cams)
        self._awake_states = list(self._cams.values())
        self._next_epoch: float | None = None
        self._newest = -math.inf
        self.counters: Counter[str] = Counter()
        # running skew statistics (sums of squares over observations of emitted sets)
        self._skew_n = 0
        self._skew_before_ss = 0.0
        self._skew_after_ss = 0.0
        self._skew_before_max = 0.0

    # ------------------------------------------------------------------ state
    @property
    def camera_ids(self) -> tuple[int, ...]:
        """The rig's camera ids."""
        return tuple(self._cams)

    def set_awake(self, camera_ids: Iterable[int]) -> None:
        """Declare which cameras are awake (streaming); the others are not waited for."""
        self._awake = {int(c) for c in camera_ids if int(c) in self._cams}
        self._awake_states = [self._cams[c] for c in sorted(self._awake)]

    def set_camera_awake(self, camera_id: int, awake: bool) -> None:
        """Mark one camera awake or asleep."""
        if camera_id in self._cams:
            (self._awake.add if awake else self._awake.discard)(camera_id)
            self._awake_states = [self._cams[c] for c in sorted(self._awake)]

    @property
    def awake(self) -> frozenset[int]:
        """Ids of the cameras currently declared awake."""
        return frozenset(self._awake)

    def clock(self, camera_id: int) -> CameraClock:
        """The clock model of one camera."""
        return self._cams[camera_id].clock

    def skew_stats(self) -> dict[str, float]:
        """Inter-camera skew of the emitted sets, s: RMS before/after correction, max before.

        ``before`` is the raw stamp of each camera's nearest frame minus the set
        epoch (what nearest-frame pairing leaves); ``after`` the remaining timing
        error estimated by the clock model (interpolated observations) or the
        corrected stamp minus the epoch (observations that could not be
        interpolated).
        """
        n = max(self._skew_n, 1)
        return {'skew_before_rms': math.sqrt(self._skew_before_ss / n),
                'skew_after_rms': math.sqrt(self._skew_after_ss / n),
                'skew_before_max': self._skew_before_max,
                'observations': float(self._skew_n)}

    # ------------------------------------------------------------------ input
    def _clean_blobs(self, blobs: np.ndarray) -> tuple[np.ndarray, list] | None:
        """(valid blobs (K, 3), the same as Python rows), or None for a bad frame."""
        arr = np.array(blobs, dtype=float)  # a copy: the caller may reuse its buffer
        if arr.size == 0:
            return EMPTY_BLOBS, []
        if arr.ndim != 2 or arr.shape[1] != 3:
            self.counters['malformed_frame'] += 1
            return None
        if arr.shape[0] > self.max_blobs:
            self.counters['too_many_blobs'] += 1
            return None
        width, height, max_size = self.width, self.height, self.max_size
        rows = arr.tolist()
        if all(0.0 <= u <= width and 0.0 <= v <= height and 0.0 <= size <= max_size
               for u, v, size in rows):
            return arr, rows  # all finite (NaN fails every comparison) and in range
        # a camera reports "no blob" by leaving a slot out, never by a NaN or an off-image
        # value: such a message is not this camera's frame, and it must not reach the
        # camera's clock model (a misbehaving publisher on the topic would reset it)
        with np.errstate(invalid='ignore'):
            ok = (np.isfinite(arr).all(axis=1) & (arr[:, 0] >= 0.0) & (arr[:, 0] <= self.width)
                  & (arr[:, 1] >= 0.0) & (arr[:, 1] <= self.height) & (arr[:, 2] >= 0.0)
                  & (arr[:, 2] <= self.max_size))
        self.counters['invalid_blobs'] += int(arr.shape[0] - np.count_nonzero(ok))
        self.counters['invalid_frames'] += 1
        return None

    def accepts_frame_id(self, camera_id: int, frame_id: str | None) -> bool:
        """True when ``frame_id`` names camera ``camera_id`` of the rig (``camera_NN_...``)
        for a frame that came on that camera's topic; else False, counted:
        ``malformed_frame`` (None: the message was not a frame), ``unknown_camera_id`` (no
        camera id in it), ``camera_not_in_rig`` or ``frame_id_mismatch``.
        """
        counters = self.counters
        if frame_id is None:
            counters['malformed_frame'] += 1
            return False
        frame_cid = camera_id_from_frame(frame_id)
        if frame_cid is None:
            counters['unknown_camera_id'] += 1
        elif frame_cid not in self._cams:
            counters['camera_not_in_rig'] += 1
        elif frame_cid != camera_id:
            counters['frame_id_mismatch'] += 1
        else:
            return True
        return False

    def push(self, camera_id: int, stamp: float, blobs: np.ndarray,
             receive_time: float | None = None) -> list[FrameSet]:
        """Add one camera frame; returns the frame sets that became complete (maybe none).

        ``stamp`` is the host capture stamp (s); ``blobs`` (K, 3) rows (u, v, size);
        ``receive_time`` (s, same clock) enables the future/far-past checks. Without
        it (offline), a frame more than ``max_future`` s ahead of every other frame
        is held until the camera's next frame confirms the jump (a stream resuming
        after a silence) and is otherwise dropped as ``future_stamp``.
        """
        state = self._cams.get(camera_id) if isinstance(camera_id, (int, np.integer)) else None
        if state is None:
            self.counters['unknown_camera'] += 1
            return []
        if not isinstance(stamp, (int, float)) or not math.isfinite(stamp):
            self.counters['bad_stamp'] += 1
            return []
        out: list[FrameSet] = []
        if receive_time is not None:
            if stamp > receive_time + self.max_future:
                self.counters['future_stamp'] += 1
                return []
            if stamp < receive_time - self.max_age:
                self.counters['stale_stamp'] += 1
                return []
        else:
            pending = state.pending
            if pending is not None:
                state.pending = None
                if 0.0 < stamp - pending[0] <= 3.0 * self.period:
                    out += self._accept(state, camera_id, *pending)
                else:
                    self.counters['future_stamp'] += 1
            if self._newest > -math.inf and stamp > self._newest + self.max_future:
                state.pending = (stamp, blobs)
                return out
        return out + self._accept(state, camera_id, stamp, blobs)

    def _accept(self, state: _CameraState, camera_id: int, stamp: float,
                blobs: np.ndarray) -> list[FrameSet]:
        if stamp < state.last_raw:
            self.counters['non_monotonic_stamp'] += 1
            return []
        cleaned = self._clean_blobs(blobs)
        if cleaned is None:
            return []
        clean, rows = cleaned
        clock = state.clock
        if stamp - state.last_raw > self.reset_gap:
            if clock.count:
                self.counters['clock_resets'] += 1
            clock.reset()
            state.frames.clear()
        newest = state.frames[-1].index if state.frames else None
        index, corrected, outlier = clock.observe(stamp)
        if newest is not None and index <= newest:
            # the numbering of the frames held was revised (a queue or a loss placed
            # differently): the held frames are not interpolated across
            state.frames.clear()
        elif newest is not None and index - newest > 1:
            self.counters['lost_frames'] += index - newest - 1
        if outlier:
            self.counters['stamp_outliers'] += 1
        t = corrected if self.compensate else stamp
        state.last_raw = stamp
        state.newest = t
        state.frames.append(_Frame(index, stamp, t, clean, rows))
        self.counters['frames'] += 1
        if self._next_epoch is None:
            self._next_epoch = math.ceil(t / self.period) * self.period
        elif t + self.max_interp_gap < self._next_epoch:
            self.counters['late_frames'] += 1
        self._newest = max(self._newest, t)
        return self._emit()

    # ------------------------------------------------------------------ output
    def _ready(self, epoch: float) -> bool:
        if self._newest >= epoch + self.max_wait:
            return True
        if self._newest < epoch:
            return False
        live_after = self._newest - self.max_wait
        for st in self._awake_states:
            newest = st.newest
            if newest < epoch and newest > live_after:
                return False  # awake, live, and its frame after the epoch is still due
        return True

    def flush(self) -> list[FrameSet]:
        """Emit every set that can still be made from buffered frames (end of stream)."""
        self._newest += self.max_wait + self.period
        return self._emit()

    def _emit(self) -> list[FrameSet]:
        out: list[FrameSet] = []
        if self._next_epoch is None:
            return out
        # after a silence of every camera, jump the grid forward
        horizon = self._newest - self.max_wait - self.max_interp_gap - self.period
        if self._next_epoch < horizon:
            self._next_epoch = math.floor(horizon / self.period) * self.period
        while self._ready(self._next_epoch):
            epoch = self._next_epoch
            self._next_epoch = round((epoch + self.period) / self.period) * self.period
            fs = self._make_set(epoch)
            if fs is not None:
                out.append(fs)
        return out

    def _observe(self, cid: int, st: _CameraState, epoch: float) -> CameraObservation | None:
        frames = st.frames
        while len(frames) > 2 and frames[1].stamp <= epoch - self.max_interp_gap:
            frames.popleft()
        before = after = None
        for fr in frames:
            if fr.stamp <= epoch:
                before = fr
            else:
                after = fr
                break
        sigma = st.clock.timing_sigma()
        if (self.compensate and before is not None and after is not None
                and after.stamp - before.stamp <= self.max_interp_gap):
            # bracketing frames (also across a lost frame): interpolate to the epoch
            nearest = before if epoch - before.stamp <= after.stamp - epoch else after
            blobs, scale, unmatched = interpolate_blobs(before.rows, before.stamp,
                                                        after.rows, after.stamp, epoch,
                                                        self.track_gate_px)
            if unmatched:
                self.counters['blobs_not_interpolated'] += unmatched
            return CameraObservation(cid, blobs, nearest.raw, nearest.stamp, True, sigma,
                                     scale)
        if self.compensate and before is not None and after is None and len(frames) >= 2:
            # the camera's last frames (it is going to sleep): extrapolate the track
            prev = frames[-2]
            if (before is frames[-1] and before.stamp - prev.stamp <= self.max_interp_gap
                    and epoch - before.stamp <= self.slop):
                blobs, scale, unmatched = interpolate_blobs(prev.rows, prev.stamp,
                                                            before.rows, before.stamp, epoch,
                                                            self.track_gate_px)
                if unmatched:
                    self.counters['blobs_not_interpolated'] += unmatched
                self.counters['observations_extrapolated'] += 1
                return CameraObservation(cid, blobs, before.raw, before.stamp, True, sigma,
                                         scale)
        cands = [f for f in (before, after) if f is not None and abs(f.stamp - epoch)
                 <= self.slop]
        if not cands:
            return None
        nearest = min(cands, key=lambda f: abs(f.stamp - epoch))
        if self.compensate:
            if abs(nearest.stamp - epoch) > self.max_uncompensated_skew:
                # e.g. the first frame of a camera that just woke: too far from the epoch
                self.counters['observations_dropped_skew'] += 1
                return None
            self.counters['observations_not_interpolated'] += 1
        return CameraObservation(cid, nearest.blobs, nearest.raw, nearest.stamp, False, sigma)

    def _make_set(self, epoch: float) -> FrameSet | None:
        observations = []
        stale = epoch - self.max_interp_gap - self.slop
        for cid, st in self._cams.items():
            if not st.frames or st.newest < stale:
                continue
            obs = self._observe(cid, st, epoch)
            if obs is not None:
                observations.append(obs)
        with_blobs = sum(1 for o in observations if o.blobs.shape[0])
        if with_blobs < self.min_cameras:
            if observations:
                self.counters['sets_too_few_cameras'] += 1
            return None
        fs = FrameSet(epoch, tuple(observations))
        for o in observations:
            before = o.raw_stamp - epoch
            after = o.timing_sigma if o.interpolated else o.corrected_stamp - epoch
            self._skew_before_ss += before * before
            self._skew_after_ss += after * after
            self._skew_before_max = max(self._skew_before_max, abs(before))
            self._skew_n += 1
        self.counters['sets'] += 1
        return fs
