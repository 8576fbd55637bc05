"""Which blobs of different cameras are the same marker, and which marker is p1, p2, p3.

The Wiimote's four blob slots carry no identity, and reflections add ghosts. The
matching is global over the set and ROS-free:

1. **Epipolar pairs.** Every pair of blobs from two different cameras whose
   symmetric epipolar distance (fundamental matrix from the cameras' P) is
   within ``epipolar_gate_px`` is a candidate; it is triangulated (2-view DLT)
   and kept if it lies in front of both cameras and within ``z_range``.
2. **Reprojection support.** Each candidate point is projected into every
   camera and takes that camera's nearest blob if within
   ``reprojection_gate_px``. Candidates of the same marker from different
   camera pairs end with the same support signature and are merged.
3. **Clusters** (signature = blob index per camera, -1 = none) are
   triangulated from all their views (N-view DLT); the chosen three are then
   refined by the caller (``triangulation.triangulate``).
4. **Labelling.** Among blob-disjoint triples of clusters, the one whose three
   distances match the marker layout (``lsvls_core.markers.MarkerLayout``)
   within ``geometry_tolerance_m`` and which uses the most views (then: the
   smallest geometry error) wins. The vertex opposite the rear pair is p3; p1
   is the rear marker left of the heading P -> p3 (positive z of the cross
   product (p3 - P) x (p1 - P)).

A ghost seen by one camera has no epipolar partner, or makes a point that fits
no triple; a ghost that happens to sit on an epipolar line costs a candidate but
loses to the true triple, which has more views or a smaller geometry error.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
import itertools

import numpy as np

from triangulation.geometry import (
    dlt_triangulate,
    epipolar_distance,
    project_batch,
)

_FAR = 1e9


@dataclass(frozen=True)
class Clusters:
    """Marker candidates of one frame set.

    Attributes
    ----------
    signature : (C, N) int, blob index in each camera of the set, -1 = not seen
    points : (C, 3) float64, world metres (N-view DLT over the cluster's views)
    uv : (C, N, 2) float64, the pixels of each view (0 where not seen)
    views : (C,) int, number of cameras per cluster
    weights : (C, N) inverse-variance scale of each view (0 = not seen)
    """

    signature: np.ndarray
    points: np.ndarray
    uv: np.ndarray
    views: np.ndarray
    weights: np.ndarray


@lru_cache(maxsize=64)
def _triples(count: int) -> np.ndarray:
    if count < 3:
        return np.zeros((0, 3), dtype=int)
    return np.array(list(itertools.combinations(range(count), 3)), dtype=int)


_PERMS = np.array(list(itertools.permutations(range(3))), dtype=int)  # (6, 3)


@lru_cache(maxsize=256)
def camera_slots(counts: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(N, kmax) global blob index of each camera's k-th blob (0 where the camera has
    fewer) and the (N, kmax) mask of real entries, for a set with ``counts`` blobs per
    camera (cached: sets repeat).
    """
    kmax = max(counts) if counts else 0
    starts = layout_indices(counts)[6]
    k = np.arange(kmax)
    valid = k[None, :] < np.array(counts)[:, None]
    return np.where(valid, starts[:, None] + k[None, :], 0), valid


@lru_cache(maxsize=256)
def layout_indices(counts: tuple[int, ...]) -> tuple[np.ndarray, ...]:
    """Index arrays of a set with ``counts`` blobs per camera (cached: sets repeat).

    Returns (camera of each blob, index within its camera, pair rows i, j of blobs
    of different cameras, their cameras, first blob of each camera, signature key
    powers).
    """
    counts_a = np.array(counts, dtype=int)
    cam = np.repeat(np.arange(len(counts)), counts_a)
    offsets = np.concatenate([[0], np.cumsum(counts_a)[:-1]]).astype(int)
    local = np.arange(cam.size) - offsets[cam]
    i, j = np.triu_indices(cam.size, 1)
    diff = cam[i] != cam[j]
    i, j = i[diff], j[diff]
    kmax = int(counts_a.max()) if counts_a.size else 0
    powers = (kmax + 1) ** np.arange(len(counts), dtype=np.int64)
    return cam, local, i, j, cam[i], cam[j], offsets, powers


def find_clusters(P: np.ndarray, F: np.ndarray, uv: np.ndarray, counts: tuple[int, ...], *,
                  epipolar_gate_px: float, reprojection_gate_px: float,
                  z_range: tuple[float, float], weights: np.ndarray | None = None,
                  max_clusters: int = 24) -> Clusters:
    """Marker candidates from the blobs of N cameras.

    ``P`` (N, 3, 4) projection matrices of the set's cameras; ``F`` (N, N, 3, 3)
    with ``F[a, b]`` mapping pixels of camera a to epipolar lines of camera b;
    ``uv`` (M, 2) valid pixels of all cameras, camera after camera, ``counts[c]``
    of camera c; ``weights`` (M,) inverse-variance scale of each blob (default 1).
    """
    n = len(counts)
    empty = Clusters(np.zeros((0, n), dtype=int), np.zeros((0, 3)), np.zeros((0, n, 2)),
                     np.zeros(0, dtype=int), np.zeros((0, n)))
    cam, local, i, j, ci, cj, offsets, powers = layout_indices(tuple(counts))
    if i.size == 0:
        return empty
    d = epipolar_distance(F[ci, cj], uv[i], uv[j])
    ok = d <= epipolar_gate_px
    if not ok.any():
        return empty
    i, j, ci, cj = i[ok], j[ok], ci[ok], cj[ok]
    X = dlt_triangulate(np.stack([P[ci], P[cj]], axis=1), np.stack([uv[i], uv[j]], axis=1),
                        np.ones((i.size, 2), dtype=bool))
    z = np.where(np.isfinite(X[:, 2]), X[:, 2], _FAR)
    valid = (z >= z_range[0]) & (z <= z_range[1])
    if not valid.all():
        if not valid.any():
            return empty
        X, i, j, ci, cj = X[valid], i[valid], j[valid], ci[valid], cj[valid]
    k = X.shape[0]
    # support: nearest blob in every camera
    proj, w = project_batch(P, X)  # (K, N, 2), (K, N)
    slot, valid = camera_slots(tuple(counts))
    blobs = np.where(valid[..., None], uv[slot], _FAR)  # (N, kmax, 2)
    dist = np.hypot(proj[:, :, None, 0] - blobs[None, :, :, 0],
                    proj[:, :, None, 1] - blobs[None, :, :, 1])  # (K, N, Kmax)
    best = dist.argmin(axis=2)
    best_d = dist.min(axis=2)
    sig = np.where((best_d <= reprojection_gate_px) & (w > 0), best, -1)
    rows = np.arange(k)
    sig[rows, ci] = local[i]
    sig[rows, cj] = local[j]
    front = (w[rows, ci] > 0) & (w[rows, cj] > 0)
    if not front.all():
        sig = sig[front]
        if sig.shape[0] == 0:
            return empty
    _, first = np.unique((sig + 1) @ powers, return_index=True)
    sig = sig[first]
    mask = sig >= 0
    views = mask.sum(axis=1)
    if sig.shape[0] > max_clusters:
        order = np.argsort(-views, kind='stable')[:max_clusters]
        sig, mask, views = sig[order], mask[order], views[order]
    flat_idx = np.where(mask, offsets[None, :] + sig, 0)
    uv_c = np.where(mask[..., None], uv[flat_idx], 0.0)  # (C, N, 2)
    wts = mask.astype(float) if weights is None else np.where(mask, weights[flat_idx], 0.0)
    X0 = dlt_triangulate(np.broadcast_to(P, (sig.shape[0],) + P.shape), uv_c, mask)
    good = np.isfinite(X0).all(axis=1)
    if not good.all():
        sig, X0, uv_c, views, wts = sig[good], X0[good], uv_c[good], views[good], wts[good]
    return Clusters(sig, X0, uv_c, views, wts)


@dataclass(frozen=True)
class Labelling:
    """The chosen triple: cluster indices in order p1, p2, p3 and its geometry error (m)."""

    clusters: np.ndarray
    geometry_error: float


def label_markers(clusters: Clusters, expected: tuple[float, float, float],
                  tolerance_m: float) -> Labelling | None:
    """Choose and order the triple of clusters that forms the markers.

    ``expected`` = (|p1 p2|, |p1 p3|, |p2 p3|) in metres. Returns None when no
    blob-disjoint triple matches within ``tolerance_m``.
    """
    c = clusters.points.shape[0]
    triples = _triples(c)
    if triples.shape[0] == 0:
        return None
    pts = clusters.points
    D = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=-1)
    sig = clusters.signature
    conflict = ((sig[:, None, :] == sig[None, :, :]) & (sig[:, None, :] >= 0)).any(axis=2)
    a, b, cc = triples[:, 0], triples[:, 1], triples[:, 2]
    disjoint = ~(conflict[a, b] | conflict[a, cc] | conflict[b, cc])
    if not disjoint.any():
        return None
    triples = triples[disjoint]
    roles = triples[:, _PERMS]  # (T, 6, 3): role p1, p2, p3
    r1, r2, r3 = roles[..., 0], roles[..., 1], roles[..., 2]
    err = np.maximum.reduce([np.abs(D[r1, r2] - expected[0]), np.abs(D[r1, r3] - expected[1]),
                             np.abs(D[r2, r3] - expected[2])])  # (T, 6)
    best_perm = err.argmin(axis=1)
    best_err = err[np.arange(err.shape[0]), best_perm]
    fits = best_err <= tolerance_m
    if not fits.any():
        return None
    views = clusters.views[triples].sum(axis=1)
    score = np.where(fits, views - best_err / (tolerance_m + 1e-12) * 0.5, -np.inf)
    t = int(np.argmax(score))
    order = roles[t, best_perm[t]].copy()
    p1, p2, p3 = pts[order[0]], pts[order[1]], pts[order[2]]
    centre = 0.5 * (p1 + p2)
    heading, left = p3 - centre, p1 - centre
    if heading[0] * left[1] - heading[1] * left[0] < 0.0:
        order[[0, 1]] = order[[1, 0]]
    return Labelling(order, float(best_err[t]))
