"""The body frame: up, front, left and units of a standing body (:func:`detect_frame`)."""
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..errors import SkelexError
from ..geometry import unit
from ..mesh import face_areas
from .params import PrepareParams

#: Candidate unit scales (metres per input unit) and their names.
UNIT_SCALES = ((1.0, "m"), (0.01, "cm"), (0.001, "mm"), (0.0254, "in"))
#: Metres; of the units giving a person's stature, the one nearest this (a mean adult) wins.
REFERENCE_STATURE_M = 1.7
#: Normals of a hemisphere (Fibonacci spiral) the mirror plane is first ranked over.
COARSE_DIRECTIONS = 160
#: Best coarse normals the descent refines (the mirror plane of a posed body is among them).
COARSE_CANDIDATES = 2
#: The coarse ranking uses this share (1/8) of ``symmetry_samples``, at least ``COARSE_MIN_SAMPLES``.
COARSE_SAMPLE_DIVISOR = 8
#: Samples, at least, of the coarse ranking (a stable error on small sample counts).
COARSE_MIN_SAMPLES = 200
#: Degrees; the tilts of the descent refining a candidate normal, coarse then fine.
DESCENT_STEPS_DEG = (2.5, 0.6)
#: Moves, at most, of the descent at each tilt (it stops when no tilt lowers the error).
DESCENT_MAX_STEPS = 60
#: Fraction of the body's length; mirror distances are capped there (a swung limb is an outlier).
MIRROR_BOUND = 0.05
#: Closest-point steps refining a plane's offset, so the error measures symmetry, not the centroid.
MIRROR_ITERATIONS = 2
#: Fraction of the height; the end slices compared: the feet (two, with toes) make the wider end.
END_BAND = 0.05
#: Fraction of the height; the toes' slice above the floor (front is where the toes point).
FOOT_BAND = 0.06
#: Fraction of the height; the ankles' slice, from ``FOOT_BAND`` up to this.
ANKLE_BAND = 0.12


@dataclass(frozen=True)
class BodyFrame:
    """The body's frame in input coordinates.

    Attributes
    ----------
    up, front, left : (3,) float
        Unit vectors in input coordinates (left = up x front: the humanoid's own left).
    metres_per_unit : float
        Input units to metres.
    units : str
        'm', 'cm', 'mm' or 'in'.
    origin : (3,) float
        Input-coordinate point that becomes the canonical origin.
    stature_m : float
        Extent of the body along ``up``, metres.
    """

    up: np.ndarray
    front: np.ndarray
    left: np.ndarray
    metres_per_unit: float
    units: str
    origin: np.ndarray
    stature_m: float

    @property
    def rotation(self):
        """(3, 3) float: rows ``left, up, front``; canonical = s * R (p - origin)."""
        return np.stack([self.left, self.up, self.front])

    def to_canonical(self, P):
        """Input points ``(k, 3)`` to canonical metres ``(k, 3)``."""
        P = np.asarray(P, dtype=np.float64)
        return (P - self.origin) @ self.rotation.T * self.metres_per_unit

    def to_input(self, P):
        """Canonical metres ``(k, 3)`` back to input coordinates ``(k, 3)``."""
        P = np.asarray(P, dtype=np.float64)
        return P / self.metres_per_unit @ self.rotation + self.origin

    def to_json(self):
        return {
            "up": [float(x) for x in self.up],
            "front": [float(x) for x in self.front],
            "left": [float(x) for x in self.left],
            "metres_per_unit": float(self.metres_per_unit),
            "units": self.units,
            "origin": [float(x) for x in self.origin],
            "stature_m": float(self.stature_m),
        }

def _sample(P, k):
    if len(P) <= k:
        return P
    idx = np.linspace(0, len(P) - 1, k).round().astype(np.int64)
    return P[idx]


def _mirror_errors(P, tree, c, N, iterations=MIRROR_ITERATIONS, bound=np.inf, q=(0.5,), w=(1.0,), offset=None):
    """Mirror errors of the samples ``P (p, 3)`` across the planes of normals ``N (k, 3)``
    through ``c (3,)``: ``(k,)`` weighted sums (weights ``w``) of the quantiles ``q`` of
    the distances from each mirror image of ``P`` to the surface samples in ``tree``,
    and the planes' ``(k,)`` offsets from ``c`` along their normals.

    Each plane's offset (from ``offset (k,)``, default 0) is refined by ``iterations``
    closest-point steps, so the error measures the symmetry of the shape, not where its
    centroid happens to lie.  The mirror images across all planes go to the tree in one
    query.
    """
    k, p = len(N), len(P)
    d0 = (P - c) @ N.T  # (p, k)
    offset = np.zeros(k) if offset is None else np.array(offset, dtype=np.float64)
    med = np.full(k, float(bound))
    alive = np.ones(k, bool)
    for it in range(iterations + 1):
        d = d0 - offset[None, :]
        Q = P[None, :, :] - 2.0 * d.T[:, :, None] * N[:, None, :]  # (k, p, 3)
        dist, idx = tree.query(Q.reshape(-1, 3), k=1, distance_upper_bound=bound, workers=-1)
        dist, idx = dist.reshape(k, p), idx.reshape(k, p)
        hit = idx < tree.n
        alive &= hit.any(axis=1)
        if it == iterations:
            break
        ii = np.where(hit, idx, 0)
        proj = np.einsum("kpj,kj->kp", tree.data[ii] - Q, N)
        proj = np.where(hit, proj, np.nan)
        with np.errstate(all="ignore"):
            shift = np.nanmedian(proj, axis=1) if hit.any() else np.zeros(k)
        offset += 0.5 * np.where(alive, np.nan_to_num(shift), 0.0)
    med[alive] = np.asarray(w) @ np.quantile(np.minimum(dist[alive], bound), q, axis=1)
    return med, offset


def _lex_less(a, b):
    """``(m,) bool``: the points ``a (m, 3)`` come before ``b (m, 3)`` in lexicographic order."""
    return (a[:, 0] < b[:, 0]) | ((a[:, 0] == b[:, 0]) & (
        (a[:, 1] < b[:, 1]) | ((a[:, 1] == b[:, 1]) & (a[:, 2] < b[:, 2]))))


def _corners_in_coordinate_order(V, F):
    """The faces ``F (m, 3)`` with their corners in lexicographic order of their
    coordinates ``V (n, 3)`` (the winding is not kept): what is computed from a face then
    has the same bits whichever corner the file lists first."""
    P = V[F]
    l01, l02, l12 = _lex_less(P[:, 0], P[:, 1]), _lex_less(P[:, 0], P[:, 2]), _lex_less(P[:, 1], P[:, 2])
    # rank of each corner among the three (0 = first in lexicographic order)
    rank = np.stack([(~l01).astype(np.int64) + ~l02, l01.astype(np.int64) + ~l12, l02.astype(np.int64) + l12], 1)
    Fs = np.empty_like(F)
    np.put_along_axis(Fs, rank, F, axis=1)
    return Fs


def _surface_samples(V, F, k, seed=0):
    """Area-uniform surface samples: ``(k, 3)`` face centroids drawn by area (seeded).

    The faces are drawn from an order of their own that does not depend on the order of
    the input's vertices and faces, nor on its position, units or rotation: by the
    distance of each face's centroid from the surface's centroid (exact ties, which only
    an exactly mirror-symmetric mesh has, keep the input's order).  The same mesh in
    another order thus gets the same samples, hence the same frame."""
    F = _corners_in_coordinate_order(V, F)
    area, C = face_areas(V, F), V[F].mean(axis=1)
    c = (area @ C) / area.sum()
    # (c's last bits follow the order of the sum; two faces swap only where their
    # distances agree to those bits)
    order = np.argsort(((C - c) ** 2).sum(axis=1), kind="stable")
    area, C = area[order], C[order]
    rng = np.random.RandomState(seed)
    idx = rng.choice(len(F), size=k, p=area / area.sum())
    return C[idx]

def detect_frame(V, F=None, params=PrepareParams()):
    """Find the up axis, the facing direction and the units of a standing body.

    The method: the body is thinnest front-to-back, so the smallest principal
    axis is the depth direction; of the two other principal axes, the body is
    mirror-symmetric across the sagittal plane only, which identifies the
    lateral axis (refined by a local search on the mirror error); up is the
    long axis of the body in the sagittal plane, pointing from the two feet
    (a wide end slice) to the head (a narrow one); front is where the toes
    point.  Units follow from the stature.

    Parameters
    ----------
    V : (n, 3) float
        Body vertices (main shell), input coordinates.
    F : (m, 3) int, optional
        Faces; with them the shape is sampled by area (scans have uneven vertex density).

    Returns
    -------
    BodyFrame

    Raises
    ------
    SkelexError
        When no plausible unit gives a human stature or the shape is degenerate.
    """
    V = np.asarray(V, dtype=np.float64)
    ns = params.frame_samples
    P = _surface_samples(V, F, ns) if F is not None else _sample(V, ns)
    c = P.mean(axis=0)
    Q = P - c
    axes = _principal_axes(Q)
    lat = _lateral_axis(P, Q, c, axes, params)
    up, h, lo, height = _up_axis(Q, lat)
    front, left = _front_left(Q, lat, up, h, lo, height)
    s, name = _unit_scale(height, params)
    # origin: on the floor (lowest vertex along up) below the centroid
    h_all = (V - c) @ up
    origin = c + h_all.min() * up
    stature = float((h_all.max() - h_all.min()) * s)
    return BodyFrame(up=up, front=front, left=left, metres_per_unit=s, units=name,
                     origin=origin, stature_m=stature)


def _principal_axes(Q):
    """Principal axes ``(3, 3)`` (rows: largest .. smallest variance) of the centred
    samples ``Q (p, 3)``, each oriented by the sign of its third moment, so that the
    search is the same for the body in any pose of the input frame (equivariance: a
    rotated, rescaled input gives the same canonical mesh)."""
    _, _, axes = np.linalg.svd(Q, full_matrices=False)
    skew = np.sum((Q @ axes.T) ** 3, axis=0)
    return axes * np.where(skew < 0, -1.0, 1.0)[:, None]


def _lateral_axis(P, Q, c, axes, params):
    """The lateral axis ``(3,)``: the normal of the body's mirror plane (sagittal symmetry
    holds in every standing pose far better than any other), from a coarse search over a
    hemisphere of normals, then a descent from the best few candidates; ``P (p, 3)`` the
    samples, ``Q`` the same centred on ``c``, ``axes`` their principal axes."""
    S = _sample(P, params.symmetry_samples)
    S0 = _sample(P, max(params.symmetry_samples // COARSE_SAMPLE_DIVISOR, COARSE_MIN_SAMPLES))
    tree = cKDTree(P)
    bound = MIRROR_BOUND * float(np.ptp(Q @ axes[0]))
    k = COARSE_DIRECTIONS
    i = np.arange(k) + 0.5
    zc = i / k  # hemisphere z in (0, 1]
    phi = np.pi * (1 + 5 ** 0.5) * i
    rc = np.sqrt(1 - zc ** 2)
    dirs = np.stack([rc * np.cos(phi), rc * np.sin(phi), zc], axis=1) @ axes
    mw = params.symmetry_median_weight
    qs = dict(q=(params.symmetry_quantile, 0.5), w=(1.0 - mw, mw))
    # The coarse ranking takes every plane through the centroid (docs/tuning: COARSE_DIRECTIONS).
    coarse, _ = _mirror_errors(S0, tree, c, dirs, iterations=0, bound=bound, **qs)
    cands = dirs[np.argsort(coarse)[:COARSE_CANDIDATES]]
    best = (np.inf, None)
    for n0 in cands:
        cur = _descend(S, tree, c, n0, axes, bound, qs)
        if cur[0] < best[0]:
            best = cur
    return best[1]


def _descend(S, tree, c, n0, axes, bound, qs):
    """``(error, normal (3,))`` of the steepest descent of the mirror error from the
    candidate normal ``n0 (3,)`` (samples ``S``, surface ``tree``, centre ``c``,
    ``bound`` and the quantile weights ``qs`` of :func:`_mirror_errors`)."""
    moves = np.array([(1, 0), (-1, 0), (0, 1), (0, -1)], dtype=np.float64)
    # the candidate's offset is refined once; the tilts of the descent keep it, so
    # the plane turns about a point of the candidate's plane (one query per step)
    e0, off0 = _mirror_errors(S, tree, c, n0[None, :], bound=bound, **qs)
    off = np.full(len(moves), off0[0])
    cur = (float(e0[0]), n0)
    o1 = unit(np.cross(n0, axes[2] if abs(n0 @ axes[2]) < 0.9 else axes[0]))
    o2 = unit(np.cross(n0, o1))
    for step in (np.radians(DESCENT_STEPS_DEG[0]), np.radians(DESCENT_STEPS_DEG[1])):
        # steepest descent: the four tilts of the current normal are measured in one
        # batched query; the best one is taken while it lowers the error
        for _ in range(DESCENT_MAX_STEPS):
            N = cur[1][None, :] + np.tan(step) * (moves[:, :1] * o1 + moves[:, 1:] * o2)
            N /= np.linalg.norm(N, axis=1, keepdims=True)
            e, _ = _mirror_errors(S, tree, c, N, iterations=0, bound=bound, offset=off, **qs)
            j = int(np.argmin(e))
            if not e[j] < cur[0] - 1e-12:
                break
            cur = (float(e[j]), N[j])
        o1 = unit(np.cross(cur[1], o2))
        o2 = unit(np.cross(cur[1], o1))
    return cur


def _up_axis(Q, lat):
    """Up ``(3,)``: the long direction of the sagittal projection of the centred samples
    ``Q (p, 3)`` (lateral axis ``lat``), pointing from the wider end (the feet) to the
    narrower (the head); with the heights ``h (p,)`` along it, the lowest ``lo`` and the
    body's ``height``."""
    Qs = Q - np.outer(Q @ lat, lat)
    _, _, vt2 = np.linalg.svd(Qs, full_matrices=False)
    up = unit(vt2[0] - (vt2[0] @ lat) * lat)
    h = Q @ up
    lo, hi = h.min(), h.max()
    height = hi - lo
    if height <= 0:
        raise SkelexError("the mesh is flat; a standing body is needed.")
    band = END_BAND * height

    def end_extent(mask):
        X = Q[mask]
        X = X - np.outer(X @ up, up)
        if len(X) < 3:
            return 0.0
        d1 = X @ lat
        d2 = X @ unit(np.cross(up, lat))
        return float(np.ptp(d1) * np.ptp(d2) + 1e-12)

    bottom = end_extent(h < lo + band)
    top = end_extent(h > hi - band)
    if top > bottom:  # the feet (two of them, with toes) make the wider end
        up = -up
        h = -h
        lo, hi = -hi, -lo
    return up, h, lo, height


def _front_left(Q, lat, up, h, lo, height):
    """Front and left ``(3,)``: the toes point forwards from the ankles, on each side
    (centred samples ``Q``, lateral axis ``lat``, ``up``, heights ``h`` from ``lo``)."""
    depth = unit(np.cross(lat, up))  # either front or back
    z = Q @ depth
    x = Q @ lat
    score = 0.0
    for side in (x > 0, x <= 0):
        foot = side & (h < lo + FOOT_BAND * height)
        ankle = side & (h > lo + FOOT_BAND * height) & (h < lo + ANKLE_BAND * height)
        if foot.sum() >= 3 and ankle.sum() >= 3:
            zc = np.median(z[ankle])
            score += (z[foot].max() - zc) + (z[foot].min() - zc)
    if score == 0.0:
        score = 1.0
    front = depth if score > 0 else -depth
    left = unit(np.cross(up, front))
    front = unit(np.cross(left, up))
    return front, left


def _unit_scale(height, params):
    """``(metres per unit, name)`` of the unit that makes ``height`` (input units) a
    standing person's stature, nearest :data:`REFERENCE_STATURE_M` when several do."""
    best_unit = None
    for s, name in UNIT_SCALES:
        hm = height * s
        if params.min_stature_m <= hm <= params.max_stature_m:
            if best_unit is None or abs(np.log(hm / REFERENCE_STATURE_M)) < abs(
                    np.log(best_unit[0] * height / REFERENCE_STATURE_M)):
                best_unit = (s, name)
    if best_unit is None:
        raise SkelexError(
            f"the body is {height:.4g} units tall; no unit (m, cm, mm, inch) makes that a standing "
            f"person of {params.min_stature_m}-{params.max_stature_m} m. Check the scan's scale."
        )
    return best_unit
