"""Coverage planning: which cameras to wake, and which to let sleep, so that at least
``need`` cameras see the markers at every sample of the look-ahead (ROS-free).

The scheduler (``core.CameraScheduler``, with ``plan_coverage``) samples the predicted
trajectory at times ``taus`` (s from now) and gives, per sample and camera:

* ``covers`` (S, C) bool: the camera surely sees the markers there (the *must* clearance,
  k_sigma sigma of the prediction, at least the sleep margin);
* ``sees`` (S, C) bool: it sees them there on the predicted pose (nominal clearance at
  least the wake margin): where a sleeping camera would be woken for;
* ``weak`` (S, C) bool: its view there is weak (markers near the image edge, a grazing
  view, or a camera whose frames lately disagreed with the estimate): a second camera is
  needed beside it;
* ``ready_s`` (C,): from when (s from now) each camera delivers: 0 for a delivering
  camera, the rest of its wake-up time for one that is waking, inf for one asleep;
* ``horizon_s`` (C,): the time a sleeping camera takes from the wake command to its first
  frame, plus the margin.

``need_per_sample`` gives the cameras wanted at each sample: ``min_cameras``, one more
where every covering camera's view is weak. ``plan_wakes`` is the greedy interval cover:
at the first sample short of cameras it wakes, among the candidates that see it, the one
that keeps seeing longest (fewest hand-overs), and only once waiting longer would leave
the gap uncovered (the sample is within the candidate's horizon plus ``overlap_s``, so the
incoming camera delivers ``overlap_s`` before the outgoing one leaves). ``redundant`` picks
the delivering cameras whose absence still leaves every sample up to ``release_s``
covered: they may sleep.
"""

from __future__ import annotations

import numpy as np


def run_lengths(mask: np.ndarray) -> np.ndarray:
    """(S, C) int: for each sample, how many consecutive samples from it (itself included)
    are True in ``mask`` (S, C).
    """
    mask = np.asarray(mask, dtype=bool)
    n = mask.shape[0]
    index = np.arange(n)[:, None]
    # the first False at or after each sample (n when none): the run ends there
    stop = np.where(mask, n, index)
    stop = np.minimum.accumulate(stop[::-1], axis=0)[::-1]
    return stop - index


def covered_counts(covers: np.ndarray, weak: np.ndarray, taus: np.ndarray,
                   ready_s: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(S,) cameras of ``active`` (C,) bool that cover each sample once ready, and (S,) of
    those whose view there is strong (not weak).
    """
    on = covers & active[None, :] & (taus[:, None] >= ready_s[None, :] - 1e-9)
    return on.sum(axis=1), (on & ~weak).sum(axis=1)


def need_per_sample(n_cover: np.ndarray, n_strong: np.ndarray, min_cameras: int) -> np.ndarray:
    """(S,) cameras wanted: ``min_cameras``, plus one where fewer than ``min_cameras`` of the
    covering cameras have a strong view.
    """
    return np.where(n_strong >= min_cameras, min_cameras, min_cameras + 1)


def plan_wakes(covers: np.ndarray, sees: np.ndarray, weak: np.ndarray, taus: np.ndarray,
               ready_s: np.ndarray, horizon_s: np.ndarray, active: np.ndarray,
               candidates: np.ndarray, min_cameras: int, overlap_s: float
               ) -> list[tuple[int, float]]:
    """(column, s from now of the sample it is woken for) of the cameras to wake now (see
    the module doc), in the order chosen.

    ``active`` (C,) bool: the cameras on now that count towards the cover; ``candidates``
    (C,) bool: the sleeping cameras that may be woken.
    """
    ready = np.asarray(ready_s, dtype=float).copy()
    active = np.asarray(active, dtype=bool).copy()
    free = np.asarray(candidates, dtype=bool).copy()
    runs = run_lengths(sees)
    woken: list[tuple[int, float]] = []
    skip = np.zeros(len(taus), dtype=bool)       # samples no candidate can cover
    for _ in range(covers.shape[1]):
        n_cover, n_strong = covered_counts(covers, weak, taus, ready, active)
        short = (n_cover < need_per_sample(n_cover, n_strong, min_cameras)) & ~skip
        if not short.any():
            break
        k = int(np.argmax(short))
        able = free & sees[k]
        if not able.any():
            skip[k] = True
            continue
        # longest view from the short sample on; ties: the sooner ready
        score = runs[k] * 1e3 - horizon_s
        best = int(np.argmax(np.where(able, score, -np.inf)))
        if taus[k] > horizon_s[best] + overlap_s + 1e-9:
            break                                 # not urgent yet: decided at a later step
        woken.append((best, float(taus[k])))
        free[best] = False
        active[best] = True
        ready[best] = horizon_s[best]
    return woken


def redundant(covers: np.ndarray, weak: np.ndarray, taus: np.ndarray, ready_s: np.ndarray,
              active: np.ndarray, releasable: np.ndarray, min_cameras: int,
              release_s: float) -> list[int]:
    """Columns of ``releasable`` (C,) bool cameras that may sleep: with each of them off
    (shortest remaining view first), the other ``active`` cameras still give every sample
    up to ``release_s`` that it covers the cameras ``need_per_sample`` wants.
    """
    window = taus <= release_s + 1e-9
    active = np.asarray(active, dtype=bool).copy()
    runs = run_lengths(covers)[0]
    out: list[int] = []
    for c in sorted(np.flatnonzero(releasable), key=lambda c: (runs[c], c)):
        trial = active.copy()
        trial[c] = False
        n_cover, n_strong = covered_counts(covers, weak, taus, ready_s, trial)
        need = need_per_sample(n_cover, n_strong, min_cameras)
        its = window & covers[:, c] & (taus >= ready_s[c] - 1e-9)
        if np.all(n_cover[its] >= need[its]):
            active = trial
            out.append(int(c))
    return out
