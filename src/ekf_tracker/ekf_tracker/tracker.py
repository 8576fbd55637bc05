"""The ekf_tracker node's logic without ROS: its inputs, what it publishes, and its journal.

``TrackerCore`` holds the filter (``WinderEkf``) and, in pixels mode, the pixel front end
(``PixelFront``), built from the node's parameter values (``ekf_tracker.params``). The
node converts messages and calls ``markers`` / ``pose`` / ``blobs`` for each input and
``odometry`` whenever it is about to publish (its timers decide when); ``odometry`` says
what /winder/odom carries then, or why nothing is published.

The journal: with ``journal=True`` every call that can change the filter or what is
published is appended, in order, to a flat list of floats (``take_journal``), which the
node publishes on /ekf_tracker/inputs (``std_msgs/Float64MultiArray``) and the main job
records. ``replay_journal`` runs a fresh core over a journal: with the same parameter
values it reproduces every published odometry exactly (same floating-point operations in
the same order). Records are ``[kind, now_s, n, payload (n values)]``:

* ``KIND_START``: no payload (a core was created: the node (re)started)
* ``KIND_MARKERS``: t (s), markers (9, m, rows p1 p2 p3), covariances (27, m^2; absent when
  the input had none)
* ``KIND_POSE``: t (s), pose x y z theta (4), covariance (16; absent when none)
* ``KIND_BLOBS``: camera id, stamp (s), blob count K, blobs (3K: u, v px, size)
* ``KIND_ODOMETRY``: no payload (an ``odometry(now_s)`` call)

``now_s`` is the node clock (s) at the call. Times in s, the world frame ``map``.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
import math
from typing import Any, Callable, Iterable, Iterator

import numpy as np

from ekf_tracker.filter import WinderEkf
from ekf_tracker.model import THETA
from ekf_tracker.params import config_from_params, pixel_configs
from ekf_tracker.pixel_front import PixelFront
from lsvls_core.rig import Site

#: Topic of the journal (``std_msgs/Float64MultiArray``, reliable; recorded by the main job).
JOURNAL_TOPIC = '/ekf_tracker/inputs'
#: The node publishes the journal in chunks at most this often, s.
JOURNAL_PERIOD_S = 0.1

KIND_START = 0.0
KIND_MARKERS = 1.0
KIND_POSE = 2.0
KIND_BLOBS = 3.0
KIND_ODOMETRY = 9.0

#: Payload sizes of each record kind (None: any; blobs: 3 + 3K).
_PAYLOAD_SIZES = {KIND_START: (0,), KIND_MARKERS: (10, 37), KIND_POSE: (5, 21),
                  KIND_BLOBS: None, KIND_ODOMETRY: (0,)}

#: Outcomes of an update that publish at once (rate-limited by the node).
ACCEPTED = ('applied', 'replayed')


@dataclass(frozen=True)
class Published:
    """What /winder/odom carries at one publish: the filter state predicted to ``t_s``."""

    t_s: float
    mean: np.ndarray
    covariance: np.ndarray


class JournalError(ValueError):
    """A journal does not follow the record layout."""


class TrackerCore:
    """Filter, pixel front end and publish rules of the ekf_tracker node (module doc).

    values : the node's parameter values (``ekf_tracker.params.EKF_SPECS``, resolved)
    site : the rig (marker layout, cameras, route height)
    journal : keep the journal of inputs and publishes
    Raises ValueError on a bad combination of parameter values.
    """

    def __init__(self, values: dict[str, Any], site: Site, *, journal: bool = False) -> None:
        self.mode = values['measurement_mode']
        config = config_from_params(values, site.markers)
        pixel, front = pixel_configs(values, site)
        pixels = self.mode == 'pixels'
        self.ekf = WinderEkf(config, pixel=pixel if pixels else None)
        self.front = PixelFront(site, self.ekf, front) if pixels else None
        self.publish_timeout_s = float(values['publish_timeout_s'])
        self.unobserved_variance = float(values['unobserved_variance'])
        floor = [float(v) for v in values['pose_variance_floor']]
        if len(floor) != 3:
            raise ValueError('pose_variance_floor: needs 3 values (x, y, yaw)')
        # None (the default, zeros): nothing is added on the 100 Hz publish path
        self._floor = None
        if any(floor):
            self._floor = np.zeros((self.ekf.dim, self.ekf.dim))
            self._floor[[0, 1, THETA], [0, 1, THETA]] = floor
        self.last_published_s = -math.inf   # filter time of the last /winder/odom
        self.counters: Counter[str] = Counter()
        self._journal: list[float] | None = [KIND_START, 0.0, 0.0] if journal else None

    # ------------------------------------------------------------ inputs
    def markers(self, now_s: float, t: float, markers: np.ndarray,
                covs: np.ndarray | None) -> str:
        """One triangulated marker set (3, 3) m with covariances (3, 3, 3) m^2 (or None) at
        ``t`` s.
        """
        if np.shape(markers) == (3, 3) and (covs is None or np.shape(covs) == (3, 3, 3)):
            self._record(KIND_MARKERS, now_s, t, markers, covs)
        # (any other shape is refused by the filter unchanged: nothing to replay)
        return self._after(self.ekf.update_markers(t, markers, covs))

    def pose(self, now_s: float, t: float, pose: np.ndarray, cov: np.ndarray | None) -> str:
        """One triangulated pose (x, y, z m, theta rad) with covariance (4, 4) (or None) at
        ``t`` s.
        """
        if np.size(pose) == 4 and (cov is None or np.shape(cov) == (4, 4)):
            self._record(KIND_POSE, now_s, t, pose, cov)
        return self._after(self.ekf.update_pose(t, pose, cov))

    def _record(self, kind: float, now_s: float, *parts) -> None:
        """Append a journal record of ``parts`` (numbers or arrays, None = absent)."""
        if self._journal is None:
            return
        values = [float(v) for part in parts if part is not None
                  for v in np.ravel(np.asarray(part, dtype=float))]
        self._journal += [kind, float(now_s), float(len(values)), *values]

    def blobs(self, now_s: float, camera_id: int, stamp: float, blobs: np.ndarray
              ) -> tuple[float, str]:
        """One camera frame (pixels mode): (K, 3) rows u, v px, size, stamped ``stamp`` s and
        received at ``now_s``. Returns (corrected time s, outcome; '' = not fused).
        """
        if self.front is None:
            raise RuntimeError('tracker: blobs are fused in pixels mode only')
        blobs = np.asarray(blobs, dtype=float).reshape(-1, 3)
        self._record(KIND_BLOBS, now_s, camera_id, stamp, len(blobs), blobs)
        t, outcome = self.front.push(camera_id, stamp, blobs, receive_time=now_s)
        return t, (self._after(outcome) if outcome else outcome)

    def _after(self, outcome: str) -> str:
        if outcome == 'reset_time_backwards':
            self.last_published_s = -math.inf
        return outcome

    # ------------------------------------------------------------ output
    def odometry(self, now_s: float) -> Published | None:
        """What /winder/odom carries if published at node time ``now_s``, or None: not
        initialised, stale (no accepted measurement for ``publish_timeout_s``; counted
        ``odom_stale_ticks``), not newer than the last one (``odom_skipped_clock``) or not
        finite (the filter is reset; ``nonfinite_resets``).
        """
        self._record(KIND_ODOMETRY, now_s)
        ekf = self.ekf
        if not ekf.initialised:
            return None
        if now_s - ekf.last_accept_time > self.publish_timeout_s:
            self.counters['odom_stale_ticks'] += 1
            return None
        t_pub = max(now_s, ekf.time)
        if t_pub <= self.last_published_s:
            self.counters['odom_skipped_clock'] += 1
            return None
        mean, cov = ekf.predict_at(t_pub)
        if not (np.isfinite(mean).all() and np.isfinite(cov).all()):
            self.counters['nonfinite_resets'] += 1
            ekf.reset()
            return None
        self.last_published_s = t_pub
        return Published(t_pub, mean, self.published_covariance(cov, mean))

    def prediction(self, t_s: float) -> Published | None:
        """The pose predicted to ``t_s`` (/winder/pose_predicted); the filter is unchanged."""
        if not self.ekf.initialised:
            return None
        mean, cov = self.ekf.predict_at(t_s)
        if not (np.isfinite(mean).all() and np.isfinite(cov).all()):
            return None
        return Published(t_s, mean, self.published_covariance(cov, mean))

    def published_covariance(self, cov: np.ndarray, mean: np.ndarray) -> np.ndarray:
        """``cov`` with ``pose_variance_floor`` added to its x, y and yaw variances and, in
        pixels mode, the common time base's share (``PixelFront.published_covariance``).
        """
        if self.front is not None:
            cov = self.front.published_covariance(mean, cov)
        return cov if self._floor is None else cov + self._floor

    # ------------------------------------------------------------ journal
    def take_journal(self) -> list[float]:
        """The journal records since the last call (and forget them)."""
        if self._journal is None:
            return []
        out, self._journal = self._journal, []
        return out


def journal_records(data: Iterable[float]) -> Iterator[tuple[float, float, np.ndarray]]:
    """(kind, now s, payload) of each record of a journal (concatenated chunks in order).
    Raises JournalError on a truncated or malformed record.
    """
    flat = np.asarray(list(data) if not isinstance(data, np.ndarray) else data, dtype=float)
    i = 0
    while i < flat.size:
        if i + 3 > flat.size:
            raise JournalError(f'journal: truncated record header at {i}')
        kind, now, n = flat[i], flat[i + 1], flat[i + 2]
        if kind not in _PAYLOAD_SIZES or not (n >= 0 and n == int(n)) or (
                _PAYLOAD_SIZES[kind] is not None and int(n) not in _PAYLOAD_SIZES[kind]):
            raise JournalError(f'journal: bad record header {flat[i:i + 3].tolist()} at {i}')
        end = i + 3 + int(n)
        if end > flat.size:
            raise JournalError(f'journal: truncated record at {i}')
        payload = flat[i + 3:end]
        if kind == KIND_BLOBS and not (payload.size >= 3 and np.isfinite(payload[:3]).all()
                                       and payload.size == 3 + 3 * payload[2]):
            raise JournalError(f'journal: bad blobs record at {i}')
        yield float(kind), float(now), payload
        i = end


def replay_journal(make_core: Callable[[], TrackerCore], data: Iterable[float]
                   ) -> list[Published]:
    """Run cores built by ``make_core`` (fresh ones, from the live node's parameter values)
    over a journal, a new core at each start record; returns what each publish of the live
    node carried, in order.
    """
    out: list[Published] = []
    core = make_core()
    for kind, now, payload in journal_records(data):
        if kind == KIND_START:
            core = make_core()
        elif kind == KIND_MARKERS:
            core.markers(now, float(payload[0]), payload[1:10].reshape(3, 3),
                         payload[10:37].reshape(3, 3, 3) if payload.size == 37 else None)
        elif kind == KIND_POSE:
            core.pose(now, float(payload[0]), payload[1:5],
                      payload[5:21].reshape(4, 4) if payload.size == 21 else None)
        elif kind == KIND_BLOBS:
            count = int(payload[2])
            core.blobs(now, int(payload[0]), float(payload[1]),
                       payload[3:3 + 3 * count].reshape(count, 3))
        else:
            published = core.odometry(now)
            if published is not None:
                out.append(published)
    return out
