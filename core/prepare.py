"""Mesh preparation: validation, the body frame, the main shell and the analysis proxy.

Every later stage works in the *canonical frame*: metres, +Y up, the body
facing +Z, its own left along +X (the H-ANIM frame, NOTES.md section 4),
origin on the floor below the body's centre.  :class:`BodyFrame` maps results
back to the input's own coordinates and units.
"""
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from .errors import SkelexError
from .mesh import connected_components, face_areas, vertex_adjacency

#: Candidate unit scales (metres per input unit) and their names.
UNIT_SCALES = ((1.0, "m"), (0.01, "cm"), (0.001, "mm"), (0.0254, "in"))


@dataclass(frozen=True)
class PrepareParams:
    """Parameters of mesh preparation.

    Attributes
    ----------
    min_stature_m, max_stature_m : float
        Plausible standing height of a person, metres; used to infer units
        (a standing adult is 1.4-2.1 m; children and margins widen it).
    proxy_vertices : int
        The analysis runs on a decimated proxy of about this many vertices
        when the body shell is larger than ``proxy_margin`` times it (labels
        are transferred back); a mesh barely larger is analysed as it is.
    proxy_margin : float
    uniform_factor : float
        A body shell larger than this many times ``proxy_vertices`` is first
        clustered to a uniform mesh of about that many times ``proxy_vertices``
        (:func:`cluster_decimate`), then decimated to the proxy: quadric
        decimation alone keeps the vertices where the input is detailed, so the
        proxy of a finely remeshed body would depend on the remeshing (the legs
        of a 1M-vertex body got 100 proxy vertices, against 650 from 20K).
    uniform_max_fraction : float
        The uniform clustering goes to at most this fraction of the body's vertices
        (1: to ``uniform_factor * proxy_vertices`` whenever the body is larger; the
        pipeline's second try on an implausible result uses 1/3, so that every cluster
        averages several scan vertices).
    cluster_smoothing : int
        Umbrella smoothing passes of the copy on which the uniform clustering assigns
        its cells (:func:`cluster_decimate`) when the body is rough at its own vertex
        spacing (``cluster_noise_ratio``): 1M-vertex remakes of dev bodies with 2 mm of
        vertex noise, limb error 1.88 -> 1.00 cm (dev17), 1.35 -> 0.95 (dev06), 1.63 ->
        1.33 (dev01); with 1 mm 0.80 / 0.86 / 1.16; 0 = off.
    cluster_noise_ratio : float
        The cells are assigned on the smoothed copy only when the body's roughness
        (:func:`surface_roughness`: median normal offset of a vertex from its
        neighbours' mean, in its edge lengths) exceeds this.  A clean dense mesh is
        near 0 (a 1M remake of a dev body: 0.00); 1M remakes with 0.1 / 0.2 / 0.3 / 0.5
        / 1 / 2 mm of noise measure 0.05 / 0.10 / 0.14 / 0.19 / 0.27 / 0.32.  At 0.3 mm
        the raw assignment tore dev06's 1M remake (limb error 5.67 cm, 0.86 smoothed).
        Only bodies above ``uniform_factor * proxy_vertices`` vertices are clustered:
        of the dev set, the 100K scans dev11 (0.055, raw) and dev13 (0.104, smoothed:
        limb error 1.2 -> 1.1 cm).  Applied to clean bodies too, the smoothed
        assignment moved the 1M remakes' skeletons away from their 20K versions (worst
        joint per body 0.75 -> 1.03 cm on average).
    max_vertices : int
        Refuse meshes larger than this (memory safety on small machines).
    frame_samples : int
        Area-uniform surface samples the frame is measured on (drawn in an order of the
        faces that does not depend on the input's order, :func:`_surface_samples`).
        With 12,000 the walking body's front came 1.8-5.2 degrees off over six seeds of
        the draw, the asymmetric scan's 1.0-3.1; with 24,000, 2.0-2.3 and 1.1-1.8 (the
        19 dev bodies: front error 0.76 -> 0.53 degrees on average, 5.2 -> 2.0 at most),
        for 50 ms more.
    symmetry_samples : int
        Points used for the left/right mirror-symmetry test of the frame.
    symmetry_quantile : float
    symmetry_median_weight : float
        The mirror error of a plane: this quantile of the distances from the mirrored
        samples to the surface (the part of the body that is symmetric: trunk, head),
        plus ``symmetry_median_weight`` of the median (weights ``1 - w`` and ``w``).
        With the median alone the swung legs and arms of a walking body and the pose of
        an asymmetric scan decided: over six vertex orders of each dev body the front
        was up to 21 (walk) and 12 (asymmetric scan) degrees off, and one order of the
        walk turned 55 degrees and swapped its legs.  With the 0.4 quantile alone, at
        most 2.6 degrees, but the objective is flat about a long cylindrical trunk (a
        four-legged animal's plane ended 9 degrees off); with a fifth of the median,
        at most 3.4 degrees on the bodies, 3.2 on the animal.
    canonical_decimals : int
        Canonical coordinates (metres) are rounded to this many decimals (6: one
        micrometre), so that a body given in other units, up axis or yaw gives
        bit-identical analysis input.
    smooth_iterations : int
        Taubin smoothing passes (:func:`taubin_smooth`) giving the denoised copy of
        the proxy (``PreparedMesh.proxy_V_smooth``) that Tailor, Plumber and the
        joints measure: scanner noise of a few millimetres along the normals
        lengthens the sphere intersection curves and wrinkles the limb sections;
        Taubin's two-step filter removes it without shrinking the body (3 mm noise:
        worst limb-joint shift 1.2 -> 0.6 cm on the dev bodies).  0 = off.
    """

    min_stature_m: float = 0.9
    max_stature_m: float = 2.5
    proxy_vertices: int = 12000
    proxy_margin: float = 1.25
    uniform_factor: float = 4.0
    uniform_max_fraction: float = 1.0
    cluster_smoothing: int = 2
    cluster_noise_ratio: float = 0.08
    max_vertices: int = 3_000_000
    frame_samples: int = 24000
    symmetry_samples: int = 800
    symmetry_quantile: float = 0.4
    symmetry_median_weight: float = 0.2
    canonical_decimals: int = 6
    smooth_iterations: int = 5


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


@dataclass(frozen=True)
class PreparedMesh:
    """A validated body mesh in the canonical frame, with its analysis proxy.

    Attributes
    ----------
    V_input : (n, 3) float
        Input vertices, input coordinates (untouched).
    F : (m, 3) int
        Input faces less degenerate ones.
    V : (n, 3) float
        Input vertices in the canonical frame (metres).
    frame : BodyFrame
    shell : (n,) int
        Connected-component index per input vertex.
    body_mask : (n,) bool
        Vertices of the main shell (the body); the rest is debris.
    proxy_V : (p, 3) float
        Analysis mesh vertices (canonical metres): the body shell, decimated when large.
    proxy_F : (q, 3) int
    proxy_of_input : (n,) int
        Nearest proxy vertex of every input vertex (for label transfer).
    proxy_V_smooth : (p, 3) float
        The proxy's vertices after Taubin smoothing (same faces ``proxy_F``; the
        proxy itself when smoothing is off): the denoised surface the shape
        analysis measures.
    decimated : bool
        Whether the proxy is a decimation of the body shell (else its own copy).
    warnings : list of str
    body_V : (b, 3) float
        The welded, consistently wound body shell (canonical metres) the proxy was
        built from (for :func:`rebuild_proxy` and :func:`fine_surface`).
    body_F : (c, 3) int
    body_of_input : (n,) int
        Vertex of ``body_V`` of every input vertex (-1 for debris).
    cells_smoothed : bool
        Whether the uniform clustering of the proxy assigned its cells on the smoothed
        copy of the body (``cluster_smoothing``; the body measured rough).
    """

    V_input: np.ndarray
    F: np.ndarray
    V: np.ndarray
    frame: BodyFrame
    shell: np.ndarray
    body_mask: np.ndarray
    proxy_V: np.ndarray
    proxy_F: np.ndarray
    proxy_of_input: np.ndarray
    proxy_V_smooth: np.ndarray = None
    decimated: bool = False
    warnings: list = field(default_factory=list)
    body_V: np.ndarray = None
    body_F: np.ndarray = None
    body_of_input: np.ndarray = None
    cells_smoothed: bool = False


def validate_mesh(V, F, max_vertices=PrepareParams.max_vertices):
    """Check raw arrays and drop degenerate faces.

    Parameters
    ----------
    V : (n, 3) array_like of float
    F : (m, 3) array_like of int

    Returns
    -------
    V : (n, 3) float64
    F : (m', 3) int64
        Faces with three distinct, in-range vertices and non-zero area.
    warnings : list of str

    Raises
    ------
    SkelexError
    """
    try:
        V = np.asarray(V, dtype=np.float64)
        F = np.asarray(F)
    except (TypeError, ValueError) as exc:
        raise SkelexError(f"vertices/faces are not numeric arrays: {exc}") from None
    if V.ndim != 2 or V.shape[1] != 3 or len(V) == 0:
        raise SkelexError(f"vertices must be an (n, 3) array with n > 0, got shape {V.shape}.")
    if F.size == 0:
        raise SkelexError("the mesh has no faces (a point cloud?); a triangle mesh is needed.")
    if F.ndim != 2 or F.shape[1] != 3:
        raise SkelexError(f"faces must be an (m, 3) array of triangles, got shape {F.shape}.")
    if not np.issubdtype(F.dtype, np.integer):
        if not np.all(np.isfinite(F)) or not np.all(F == np.round(F)):
            raise SkelexError("face indices must be integers.")
    F = F.astype(np.int64)
    if len(V) > max_vertices:
        raise SkelexError(
            f"the mesh has {len(V):,} vertices, more than this machine is set to handle "
            f"({max_vertices:,}); decimate it first (for example to 500K vertices)."
        )
    if not np.all(np.isfinite(V)):
        bad = int((~np.isfinite(V)).any(axis=1).sum())
        raise SkelexError(f"{bad} vertices have NaN or infinite coordinates; repair or re-export the scan.")
    if F.min() < 0 or F.max() >= len(V):
        raise SkelexError(
            f"face indices out of range (min {F.min()}, max {F.max()}, {len(V)} vertices): the file is corrupt."
        )
    warnings = []
    distinct = (F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 0] != F[:, 2])
    scale = float(np.ptp(V, axis=0).max())
    if scale <= 0:
        raise SkelexError("all vertices coincide: the mesh has no extent.")
    area = face_areas(V, F)
    keep = distinct & (area > (scale * 1e-9) ** 2)
    if not keep.all():
        warnings.append(f"dropped {int((~keep).sum())} degenerate faces (repeated vertices or zero area).")
    F = F[keep]
    if len(F) == 0:
        raise SkelexError("every face is degenerate (zero area); the mesh has no surface.")
    return V, F, warnings


def _main_shell(V, F):
    n_comp, comp = connected_components(F, len(V))
    area = face_areas(V, F)
    shell_area = np.bincount(comp[F[:, 0]], weights=area, minlength=n_comp)
    main = int(np.argmax(shell_area))
    return comp, comp == main, shell_area, main


def _check_single_body(V, shell, shell_area, main, min_fraction=0.25):
    """Refuse meshes holding several people: a large shell standing apart from the main one.

    Large shells that overlap the body (clothes, hair) are allowed; they are debris.
    """
    lo = V[shell == main].min(axis=0)
    hi = V[shell == main].max(axis=0)
    vol = np.prod(hi - lo)
    for s in np.flatnonzero(shell_area > min_fraction * shell_area[main]):
        if s == main:
            continue
        lo2 = V[shell == s].min(axis=0)
        hi2 = V[shell == s].max(axis=0)
        inter = np.prod(np.clip(np.minimum(hi, hi2) - np.maximum(lo, lo2), 0, None))
        if inter < 0.2 * min(vol, np.prod(hi2 - lo2)):
            raise SkelexError(
                f"the mesh holds {int((shell_area > min_fraction * shell_area[main]).sum())} separate shells of "
                "body size standing apart (several people?); split it so that each file holds one body."
            )


def _sample(P, k):
    if len(P) <= k:
        return P
    idx = np.linspace(0, len(P) - 1, k).round().astype(np.int64)
    return P[idx]


def _mirror_errors(P, tree, c, N, iterations=2, bound=np.inf, q=(0.5,), w=(1.0,), offset=None):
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


def _mix64(x):
    """splitmix64's finaliser on ``(k,) uint64`` (wrapping arithmetic): a well-spread hash."""
    x = x.astype(np.uint64)
    with np.errstate(over="ignore"):
        x ^= x >> np.uint64(30)
        x *= np.uint64(0xBF58476D1CE4E5B9)
        x ^= x >> np.uint64(27)
        x *= np.uint64(0x94D049BB133111EB)
        x ^= x >> np.uint64(31)
    return x


def _part1by2(x):
    """The bits of ``(k,) uint64`` values below 2**21 spread to every third bit."""
    x = x.astype(np.uint64) & np.uint64(0x1FFFFF)
    for shift, mask in ((32, 0x1F00000000FFFF), (16, 0x1F0000FF0000FF), (8, 0x100F00F00F00F00F),
                        (4, 0x10C30C30C30C30C3), (2, 0x1249249249249249)):
        x = (x | (x << np.uint64(shift))) & np.uint64(mask)
    return x


def canonical_order(V, F, decimals=6, spread=False):
    """The mesh ``V (n, 3), F (m, 3)`` renumbered in an order that depends on its
    geometry only (coordinates rounded to ``decimals``), each face starting at its
    lowest-numbered corner (winding kept), faces in lexicographic order of their corners.

    Applied in the canonical frame, it makes the analysis the same for the same mesh in
    any vertex and face order (the decimation collapses edges in face order; Tailor's
    subset is taken in vertex order).  Vertices follow a Morton (Z-order) curve through
    the body, so that neighbours on the mesh stay near in memory; with ``spread`` they
    follow a hash of their coordinates instead, as spread over the body as a random
    order, for the decimation (which swept in a coordinate order was biased: the thin
    100K scan's 7,000-vertex proxy lost its parts).

    Returns
    -------
    V2 : (n, 3) float
    F2 : (m, 3) int64
    rank : (n,) int64
        New index of every old vertex (``V2[rank] == V``).
    """
    V = np.asarray(V, dtype=np.float64)
    Q = np.round(V * 10.0 ** decimals).astype(np.int64)
    if spread:
        u = Q.view(np.uint64)
        key = _mix64(_mix64(_mix64(u[:, 0]) ^ u[:, 1]) ^ u[:, 2])
    else:  # (cells of a rounding step while the body spans under 2**21 of them)
        lo = Q.min(axis=0)
        g = ((Q - lo) // ((int((Q.max(axis=0) - lo).max()) >> 21) + 1)).astype(np.uint64)
        key = _part1by2(g[:, 0]) | (_part1by2(g[:, 1]) << np.uint64(1)) | (_part1by2(g[:, 2]) << np.uint64(2))
    # (distinct vertices have distinct keys: a Morton cell is a rounding step, and 64-bit
    # hashes do not collide; equal keys, welded duplicates, keep the input's order)
    perm = np.argsort(key, kind="stable")
    n = len(V)
    rank = np.empty(n, np.int64)
    rank[perm] = np.arange(n)
    G = rank[np.asarray(F, dtype=np.int64)]
    k = np.argmin(G, axis=1)
    rows = np.arange(len(G))
    G = np.stack([G[rows, (k + j) % 3] for j in range(3)], axis=1)
    if spread:  # faces as spread as the vertices
        kv = key[perm]
        G = G[np.argsort(_mix64(_mix64(_mix64(kv[G[:, 0]]) ^ kv[G[:, 1]]) ^ kv[G[:, 2]]), kind="stable")]
    elif n < 2_000_000:  # (one integer key: n**3 fits in 64 bits)
        G = G[np.argsort((G[:, 0] * n + G[:, 1]) * n + G[:, 2], kind="stable")]
    else:
        G = G[np.lexsort((G[:, 2], G[:, 1], G[:, 0]))]
    return V[perm], G, rank


def _unit(v):
    return v / np.linalg.norm(v)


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
    _, _, axes = np.linalg.svd(Q, full_matrices=False)  # rows: largest .. smallest variance
    # Orient each axis by the sign of the third moment, so that the search below
    # is the same for the body in any pose of the input frame (equivariance:
    # a rotated, rescaled input gives the same canonical mesh).
    skew = np.sum((Q @ axes.T) ** 3, axis=0)
    axes = axes * np.where(skew < 0, -1.0, 1.0)[:, None]
    S = _sample(P, params.symmetry_samples)
    S0 = _sample(P, max(params.symmetry_samples // 8, 200))
    tree = cKDTree(P)
    # The lateral axis is the normal of the body's mirror plane (sagittal
    # symmetry holds in every standing pose far better than any other): a
    # coarse search over a hemisphere of normals, then a local refinement of
    # the best few candidates.
    bound = 0.05 * float(np.ptp(Q @ axes[0]))
    k = 160
    i = np.arange(k) + 0.5
    zc = i / k  # hemisphere z in (0, 1]
    phi = np.pi * (1 + 5 ** 0.5) * i
    rc = np.sqrt(1 - zc ** 2)
    dirs = np.stack([rc * np.cos(phi), rc * np.sin(phi), zc], axis=1) @ axes
    mw = params.symmetry_median_weight
    qs = dict(q=(params.symmetry_quantile, 0.5), w=(1.0 - mw, mw))
    # The coarse ranking takes every plane through the centroid (refining each offset
    # tripled its cost and changed no frame of the dev bodies by more than 0.24 degrees).
    coarse, _ = _mirror_errors(S0, tree, c, dirs, iterations=0, bound=bound, **qs)
    cands = dirs[np.argsort(coarse)[:2]]
    best = (np.inf, None)
    moves = np.array([(1, 0), (-1, 0), (0, 1), (0, -1)], dtype=np.float64)
    for n0 in cands:
        # the candidate's offset is refined once; the tilts of the descent keep it, so
        # the plane turns about a point of the candidate's plane (one query per step)
        e0, off0 = _mirror_errors(S, tree, c, n0[None, :], bound=bound, **qs)
        off = np.full(len(moves), off0[0])
        cur = (float(e0[0]), n0)
        o1 = _unit(np.cross(n0, axes[2] if abs(n0 @ axes[2]) < 0.9 else axes[0]))
        o2 = _unit(np.cross(n0, o1))
        for step in (np.radians(2.5), np.radians(0.6)):
            # steepest descent: the four tilts of the current normal are measured in one
            # batched query; the best one is taken while it lowers the error
            for _ in range(60):
                N = cur[1][None, :] + np.tan(step) * (moves[:, :1] * o1 + moves[:, 1:] * o2)
                N /= np.linalg.norm(N, axis=1, keepdims=True)
                e, _ = _mirror_errors(S, tree, c, N, iterations=0, bound=bound, offset=off, **qs)
                j = int(np.argmin(e))
                if not e[j] < cur[0] - 1e-12:
                    break
                cur = (float(e[j]), N[j])
            o1 = _unit(np.cross(cur[1], o2))
            o2 = _unit(np.cross(cur[1], o1))
        if cur[0] < best[0]:
            best = cur
    lat = best[1]
    # up: the long direction of the sagittal projection
    Qs = Q - np.outer(Q @ lat, lat)
    _, _, vt2 = np.linalg.svd(Qs, full_matrices=False)
    up = _unit(vt2[0] - (vt2[0] @ lat) * lat)
    h = Q @ up
    lo, hi = h.min(), h.max()
    height = hi - lo
    if height <= 0:
        raise SkelexError("the mesh is flat; a standing body is needed.")
    band = 0.05 * height

    def end_extent(mask):
        X = Q[mask]
        X = X - np.outer(X @ up, up)
        if len(X) < 3:
            return 0.0
        d1 = X @ lat
        d2 = X @ _unit(np.cross(up, lat))
        return float(np.ptp(d1) * np.ptp(d2) + 1e-12)

    bottom = end_extent(h < lo + band)
    top = end_extent(h > hi - band)
    if top > bottom:  # the feet (two of them, with toes) make the wider end
        up = -up
        h = -h
        lo, hi = -hi, -lo
    depth = _unit(np.cross(lat, up))  # either front or back
    # front: the toes point forwards from the ankles, on each side
    z = Q @ depth
    x = Q @ lat
    score = 0.0
    for side in (x > 0, x <= 0):
        foot = side & (h < lo + 0.06 * height)
        ankle = side & (h > lo + 0.06 * height) & (h < lo + 0.12 * height)
        if foot.sum() >= 3 and ankle.sum() >= 3:
            zc = np.median(z[ankle])
            score += (z[foot].max() - zc) + (z[foot].min() - zc)
    if score == 0.0:
        score = 1.0
    front = depth if score > 0 else -depth
    left = _unit(np.cross(up, front))
    front = _unit(np.cross(left, up))
    # units from the stature
    best_unit = None
    for s, name in UNIT_SCALES:
        hm = height * s
        if params.min_stature_m <= hm <= params.max_stature_m:
            if best_unit is None or abs(np.log(hm / 1.7)) < abs(np.log(best_unit[0] * height / 1.7)):
                best_unit = (s, name)
    if best_unit is None:
        raise SkelexError(
            f"the body is {height:.4g} units tall; no unit (m, cm, mm, inch) makes that a standing "
            f"person of {params.min_stature_m}-{params.max_stature_m} m. Check the scan's scale."
        )
    s, name = best_unit
    # origin: on the floor (lowest vertex along up) below the centroid
    h_all = (V - c) @ up
    origin = c + h_all.min() * up
    stature = float((h_all.max() - h_all.min()) * s)
    return BodyFrame(up=up, front=front, left=left, metres_per_unit=s, units=name,
                     origin=origin, stature_m=stature)


def _group_rows(key):
    """Group equal rows of an integer array, in order of first occurrence.

    Returns ``first`` (index of the first row of each group, increasing) and
    ``inv`` (group of every row), exactly as a row-wise ``np.unique`` would group
    them.  Rows are hashed to one int64 (a single 1-D sort instead of a
    lexicographic one); a hash collision is detected and falls back to the
    row-wise sort.
    """
    key = np.ascontiguousarray(key, dtype=np.int64)
    h = np.zeros(len(key), np.int64)
    with np.errstate(over="ignore"):
        for j, mult in enumerate((np.int64(-7046029254386353131), np.int64(-4658895280553007687),
                                  np.int64(1442695040888963407))[: key.shape[1]]):
            h = (h ^ key[:, j]) * mult
    _, first, inv = np.unique(h, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    if not np.array_equal(key[first][inv], key):  # a collision: group exactly
        _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
        inv = inv.reshape(-1)
    order = np.argsort(first, kind="stable")
    rank = np.empty(len(first), np.int64)
    rank[order] = np.arange(len(first))
    return first[order], rank[inv]


def weld(V, F, tol):
    """Merge vertices that coincide within ``tol`` (unwelded seams, duplicates).

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
    tol : float

    Returns
    -------
    Vw : (k, 3) float
        One vertex per cluster (the first of each), in input order; ``Vw is V``
        when nothing merges.
    Fw : (m', 3) int64
        Faces on ``Vw``, less faces that became degenerate or repeated.
    inv : (n,) int64
        Welded vertex of every input vertex.
    """
    V = np.asarray(V)
    F = np.asarray(F, dtype=np.int64)
    first, inv = _group_rows(np.round(V / tol).astype(np.int64))
    if len(first) == len(V):  # already welded (the common case): no remapping
        Vw, Fw = V, F
    else:
        Vw = V[first]
        Fw = inv[F]
        ok = (Fw[:, 0] != Fw[:, 1]) & (Fw[:, 1] != Fw[:, 2]) & (Fw[:, 0] != Fw[:, 2])
        Fw = Fw[ok]
    keep, _ = _group_rows(np.sort(Fw, axis=1))
    if len(keep) < len(Fw):
        Fw = Fw[keep]
    return Vw, Fw, inv


def orient_faces(V, F):
    """Make the winding consistent across manifold edges and outward per shell.

    Scans come with flipped triangles; Tailor's convexity reads the normals.
    A spanning tree of the face adjacency (manifold edges only) carries the
    flip parity from a root face to every face (pointer jumping, vectorised);
    each shell is then turned outward by the sign of its enclosed volume.

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int

    Returns
    -------
    F2 : (m, 3) int64
        Re-wound faces.
    n_flipped : int
    """
    import scipy.sparse as sp
    from scipy.sparse import csgraph

    F = np.asarray(F, dtype=np.int64)
    m, n = len(F), len(V)
    a = F.reshape(-1)
    b = np.roll(F, -1, axis=1).reshape(-1)
    face = np.repeat(np.arange(m), 3)
    key = np.minimum(a, b) * n + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    # manifold edges: exactly two face sides share the key
    start = np.r_[True, ks[1:] != ks[:-1]]
    grp = np.cumsum(start) - 1
    cnt = np.bincount(grp)
    first = np.flatnonzero(start)
    two = first[cnt == 2]
    s1, s2 = order[two], order[two + 1]
    f1, f2 = face[s1], face[s2]
    parity = (a[s1] == a[s2]).astype(np.int8)  # same direction: one of them must flip
    G = sp.coo_matrix((parity.astype(np.float64) + 1.0, (f1, f2)), shape=(m, m)).tocsr()
    n_comp, comp = csgraph.connected_components(G, directed=False)
    if not parity.any():  # consistently wound already (the common case): only the outward test
        return _outward(V, F.copy(), comp, n_comp, np.zeros(m, bool))
    T = csgraph.minimum_spanning_tree(G + G.T)
    T = (T + T.T).tocsr()
    # one breadth-first search over the whole forest, from a virtual face m joined to the
    # first face of every component (one search per component cost O(m) each: minutes
    # for a re-clustered 1M-vertex scan whose non-manifold edges split it into thousands)
    roots = np.unique(comp, return_index=True)[1]
    k = len(roots)
    T = sp.bmat([[T, sp.csr_matrix((np.ones(k), (roots, np.zeros(k, np.int64))), shape=(m, 1))],
                 [sp.csr_matrix((np.ones(k), (np.zeros(k, np.int64), roots)), shape=(1, m)), None]],
                format="csr")
    _, pred = csgraph.breadth_first_order(T, m, directed=False, return_predecessors=True)
    pred = pred[:m]
    pred[roots] = roots
    # the parity of each face's tree edge to its predecessor, looked up in the sorted
    # face-pair keys (a pair sharing two edges counts once, not as their summed weight)
    pair = np.minimum(f1, f2) * m + np.maximum(f1, f2)
    po = np.argsort(pair, kind="stable")
    i = np.arange(m)
    q = np.minimum(i, pred) * m + np.maximum(i, pred)
    at = np.minimum(np.searchsorted(pair[po], q), len(po) - 1)
    x = np.where(pred != i, parity[po[at]], 0).astype(np.int8)
    p = pred.copy()
    for _ in range(64):
        x = x ^ x[p]
        p2 = p[p]
        if np.array_equal(p2, p):
            break
        p = p2
    flip = x.astype(bool)
    F2 = F.copy()
    F2[flip] = F2[flip][:, ::-1]
    return _outward(V, F2, comp, n_comp, flip)


def _outward(V, F2, comp, n_comp, flip):
    """Turn each face component of ``F2`` (in place) outward by its enclosed volume."""
    m = len(F2)
    Vd = np.asarray(V, dtype=np.float64)
    vol = np.einsum("ij,ij->i", Vd[F2[:, 0]], np.cross(Vd[F2[:, 1]], Vd[F2[:, 2]]))
    shell_vol = np.bincount(comp, weights=vol, minlength=n_comp)
    inward = shell_vol[comp] < 0
    F2[inward] = F2[inward][:, ::-1]
    n_flipped = int((flip ^ inward).sum())
    return F2, min(n_flipped, m - n_flipped)


def prepare(V, F, params=PrepareParams()):
    """Validate a scan, find its body frame and build the analysis proxy.

    The analysis mesh is the body shell, welded (coincident vertices merged),
    consistently wound outward, and decimated when large.  The input arrays
    are never modified.

    Parameters
    ----------
    V : (n, 3) float
        Input vertices, any units, any axis-aligned or slightly tilted up, any yaw.
    F : (m, 3) int

    Returns
    -------
    PreparedMesh
    """
    V, F, warnings = validate_mesh(V, F, params.max_vertices)
    scale = float(np.ptp(V, axis=0).max())
    Vw, Fw, inv = weld(V, F, scale * 1e-7)
    if len(Vw) < len(V):
        warnings.append(f"merged {len(V) - len(Vw)} duplicate vertices for the analysis.")
    shell_w, body_w, shell_area, main = _main_shell(Vw, Fw)
    shell = shell_w[inv]
    body_mask = body_w[inv]
    n_shells = len(shell_area)
    if n_shells > 1:
        other = np.delete(shell_area, main)
        warnings.append(
            f"{n_shells - 1} extra shell(s) besides the body ({int((~body_mask).sum())} vertices, "
            f"{100 * other.sum() / shell_area.sum():.1f}% of the area): treated as debris, not as body parts."
        )
    _check_single_body(Vw, shell_w, shell_area, main)
    used = np.zeros(len(Vw), bool)
    used[Fw.ravel()] = True
    body_w &= used
    body_mask &= body_w[inv]
    if body_w.sum() < 100:
        raise SkelexError(
            f"the main shell has only {int(body_w.sum())} vertices; a body scan needs thousands."
        )
    bf = Fw[body_w[Fw[:, 0]]]
    frame = detect_frame(Vw, bf, params=params)
    # canonical coordinates quantised to a micrometre: the same body given in other
    # units, axes or yaw then yields bit-identical analysis input (rounding noise of
    # the frame change would otherwise flip discrete choices downstream)
    Vc = np.round(frame.to_canonical(V), params.canonical_decimals)
    # body shell as its own mesh
    idx = np.flatnonzero(body_w)
    remap = -np.ones(len(Vw), np.int64)
    remap[idx] = np.arange(len(idx))
    pV, pF = np.round(frame.to_canonical(Vw[idx]), params.canonical_decimals), remap[bf]
    pF, n_flipped = orient_faces(pV, pF)
    if n_flipped:
        warnings.append(f"re-wound {n_flipped} inconsistently oriented faces for the analysis.")
    # in an order of its own geometry: the same mesh in any vertex and face order gives
    # the same proxy and the same analysis (the frame's samples are order-free too)
    pV, pF, rank = canonical_order(pV, pF, params.canonical_decimals)
    remap = np.where(remap >= 0, rank[np.maximum(remap, 0)], -1)
    decimated = _decimates(len(pV), params)
    if decimated:
        qV, qF, proxy_of_input, note, smoothed = _decimated_proxy(pV, pF, Vc, params)
        warnings.append(note)
    else:  # the proxy is the welded body shell
        qV, qF, smoothed = pV, pF, False
        proxy_of_input = _shell_of_input(pV, remap[inv], Vc)
    return PreparedMesh(V_input=V, F=F, V=Vc, frame=frame, shell=shell, body_mask=body_mask,
                        proxy_V=qV, proxy_F=qF, proxy_of_input=proxy_of_input.astype(np.int64),
                        proxy_V_smooth=_smoothed(qV, qF, params), decimated=bool(decimated),
                        warnings=warnings, body_V=pV, body_F=pF, body_of_input=remap[inv],
                        cells_smoothed=smoothed)


def _decimates(n, params):
    """Whether a body shell of ``n`` vertices is analysed on a decimated proxy."""
    return n > params.proxy_margin * params.proxy_vertices


def _shell_of_input(body_V, body_of_input, Vc):
    """Shell vertex of every input vertex ``(n,) int64`` when the proxy is the body shell
    ``body_V (b, 3)``: ``body_of_input (n,)`` (-1 off the shell), debris to its nearest
    shell vertex (``Vc (n, 3)``, canonical input vertices)."""
    near = np.array(body_of_input, dtype=np.int64)
    off = near < 0
    if off.any():
        _, near[off] = cKDTree(body_V).query(Vc[off], k=1)
    return near


def _smoothed(V, F, params):
    return taubin_smooth(V, F, params.smooth_iterations) if params.smooth_iterations > 0 else V


#: The warning of a decimated analysis (replaced when the proxy is built again).
_PROXY_NOTE = "analysed on a {:,}-vertex proxy of the {:,}-vertex body."


def _decimated_proxy(V, F, Vc, params):
    """The analysis proxy of a large body shell ``V (b, 3), F (c, 3)``: uniform
    clustering (:func:`uniform_target`), then quadric decimation to ``proxy_vertices``;
    with the nearest proxy vertex of each of the input vertices ``Vc (n, 3)``, the
    warning that says so and whether the clustering assigned its cells on the smoothed
    copy."""
    n0 = len(V)
    target = uniform_target(n0, params)
    rough = False
    # the decimation in a spread order of the body's own geometry, its proxy then in the
    # body's Morton order (:func:`canonical_order`)
    V, F, _ = canonical_order(V, F, params.canonical_decimals, spread=True)
    if target:
        rough = params.cluster_smoothing > 0 and surface_roughness(V, F) > params.cluster_noise_ratio
        V, F = cluster_decimate(V, F, target, params.cluster_smoothing if rough else 0)
    qV, qF = decimate(V, F, params.proxy_vertices)
    qV, qF, _ = canonical_order(qV, qF, params.canonical_decimals)
    _, near = cKDTree(qV).query(Vc, k=1, workers=-1)
    return qV, qF, near, _PROXY_NOTE.format(len(qV), n0), bool(rough)


def rebuild_proxy(prep, params):
    """The same prepared body with its analysis proxy built again with ``params``
    (another ``uniform_max_fraction``; or a ``proxy_margin`` that leaves the body
    undecimated, when the proxy is the body shell itself): the frame, the shells and
    the canonical vertices are kept, so only the decimation is redone.

    Parameters
    ----------
    prep : PreparedMesh
        A decimated body (``prep.decimated``).
    params : PrepareParams

    Returns
    -------
    PreparedMesh
    """
    if not prep.decimated or prep.body_V is None:
        raise SkelexError("prepare: only a decimated body's proxy can be built again.")
    head = _PROXY_NOTE.split("{")[0]
    warnings = [w for w in prep.warnings if not w.startswith(head)]
    if not _decimates(len(prep.body_V), params):  # the body shell itself
        qV, qF = prep.body_V, prep.body_F
        near = _shell_of_input(qV, prep.body_of_input, prep.V)
        return replace(prep, proxy_V=qV, proxy_F=qF, proxy_of_input=near.astype(np.int64),
                       proxy_V_smooth=_smoothed(qV, qF, params), warnings=warnings,
                       decimated=False, cells_smoothed=False)
    qV, qF, near, note, smoothed = _decimated_proxy(prep.body_V, prep.body_F, prep.V, params)
    return replace(prep, proxy_V=qV, proxy_F=qF, proxy_of_input=near.astype(np.int64),
                   proxy_V_smooth=_smoothed(qV, qF, params), warnings=warnings + [note],
                   cells_smoothed=smoothed)


def fine_surface(prep):
    """The full-resolution body shell of a prepared body, for the measurements the joint
    stage takes there (extremal points, foot sections): ``(body_V (b, 3), body_F (c, 3),
    proxy_of_body (b,))``, the last the proxy vertex of each shell vertex (that of its
    input vertices)."""
    m = prep.body_of_input >= 0
    proxy_of_body = np.zeros(len(prep.body_V), dtype=np.int64)
    proxy_of_body[prep.body_of_input[m]] = prep.proxy_of_input[m]
    return prep.body_V, prep.body_F, proxy_of_body


def uniform_target(n, params=PrepareParams()):
    """Vertex count the uniform clustering brings an ``n``-vertex body to before the
    quadric decimation (``uniform_factor`` proxies, at most ``uniform_max_fraction`` of
    ``n``), or 0 when the body is not clustered (the target is not below ``n`` or not
    above the proxy)."""
    target = int(min(params.uniform_factor * params.proxy_vertices, params.uniform_max_fraction * n))
    return target if n > target > params.proxy_vertices else 0


def _umbrella_operator(F, n):
    """Uniform umbrella averaging: ``W (n, n)`` sparse, row ``i`` the mean over the
    neighbours of vertex ``i``, and ``has (n, 1)`` bool, the vertices with neighbours."""
    A = vertex_adjacency(F, n).astype(np.float64)
    deg = np.asarray(A.sum(axis=1)).ravel()
    W = sp.diags(np.where(deg > 0, 1.0 / np.maximum(deg, 1), 0.0)) @ A
    return W, (deg > 0)[:, None]


def taubin_smooth(V, F, iterations, lam=0.5, mu=-0.53):
    """Taubin lambda/mu smoothing (uniform umbrella weights): removes high-frequency
    noise while keeping the volume (Taubin 1995).

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
    iterations : int
        Number of lambda/mu pass pairs.
    lam, mu : float
        Shrinking and inflating factors (``0 < lam < -mu``).

    Returns
    -------
    (n, 3) float
        Smoothed copy of ``V`` (isolated vertices unchanged).
    """
    W, has = _umbrella_operator(F, len(V))
    X = np.asarray(V, dtype=np.float64).copy()
    for _ in range(int(iterations)):
        for f in (lam, mu):
            X = np.where(has, X + f * (W @ X - X), X)
    return X


def decimate(V, F, target_vertices):
    """Quadric decimation to about ``target_vertices`` (fast-simplification).

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
    target_vertices : int

    Returns
    -------
    V2 : (p, 3) float64
    F2 : (q, 3) int64
    """
    import fast_simplification

    reduction = 1.0 - float(target_vertices) / float(len(V))
    if reduction <= 0:
        return V, F
    V2, F2 = fast_simplification.simplify(np.ascontiguousarray(V, dtype=np.float32),
                                          np.ascontiguousarray(F, dtype=np.int32),
                                          target_reduction=reduction)
    V2 = np.asarray(V2, np.float64)
    F2 = np.asarray(F2, np.int64)
    used = np.zeros(len(V2), bool)
    used[F2.ravel()] = True
    if not used.all():
        remap = -np.ones(len(V2), np.int64)
        remap[used] = np.arange(used.sum())
        V2, F2 = V2[used], remap[F2]
    return V2, F2


def _cluster_once(V, F, h):
    """Cluster ids ``(n,)`` and their count for cells of size ``h`` (see :func:`cluster_decimate`)."""
    import scipy.sparse as sp
    from scipy.sparse import csgraph

    cell = np.floor((V - V.min(axis=0)) / h).astype(np.int64)
    dims = cell.max(axis=0) + 1
    key = (cell[:, 0] * dims[1] + cell[:, 1]) * dims[2] + cell[:, 2]
    a = F.reshape(-1)
    b = np.roll(F, -1, axis=1).reshape(-1)
    same = key[a] == key[b]
    n = len(V)
    G = sp.coo_matrix((np.ones(int(same.sum()), np.int8), (a[same], b[same])), shape=(n, n)).tocsr()
    n_cl, cid = csgraph.connected_components(G, directed=False)
    return cid.astype(np.int64), int(n_cl)


def surface_roughness(V, F, sample=50_000):
    """Roughness of a mesh at its own vertex spacing: the median over the vertices of
    the offset, along the vertex normal, of a vertex from the mean of its neighbours,
    divided by the mean length of its edges.

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
    sample : int
        A larger mesh is measured at about this many of its vertices (every k-th).

    Returns
    -------
    float
        About 0 for a finely tessellated smooth surface (the offset is the curvature
        sag, ``edge * curvature / 2``), 0.2-0.3 for vertex noise of the order of the
        vertex spacing.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    n = len(V)
    if len(F) == 0:
        return 0.0
    use = np.ones(n, bool)
    if n > sample:  # every k-th vertex, with all its faces (the median needs no more)
        use = np.zeros(n, bool)
        use[:: n // sample] = True
        F = F[use[F].any(axis=1)]
    # per face corner: the two other corners (each neighbour of a vertex on a closed
    # surface is met twice, so this is the umbrella mean), the corner's two edge
    # lengths and the face's area-weighted normal, summed per vertex with bincount
    X = V[F]                                            # (m, 3, 3)
    Fn = np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])  # (m, 3), twice the area
    idx = F.ravel()
    others = (np.roll(X, -1, axis=1) + np.roll(X, -2, axis=1)).reshape(-1, 3)
    L = np.linalg.norm(np.roll(X, -1, axis=1) - X, axis=2)          # edge c -> c+1
    Lc = (L + np.roll(L, 1, axis=1)).ravel()                        # both edges of corner c
    cnt = np.bincount(idx, minlength=n).astype(np.float64)
    ok = cnt > 0
    M = np.stack([np.bincount(idx, weights=others[:, d], minlength=n) for d in range(3)], 1)
    M[ok] /= 2.0 * cnt[ok, None]
    N = np.stack([np.bincount(idx, weights=np.repeat(Fn[:, d], 3), minlength=n) for d in range(3)], 1)
    nl = np.linalg.norm(N, axis=1)
    el = np.bincount(idx, weights=Lc, minlength=n) / np.maximum(2.0 * cnt, 1.0)
    ok &= (nl > 0) & (el > 0) & use
    if not ok.any():
        return 0.0
    dn = np.abs(np.einsum("ij,ij->i", V[ok] - M[ok], N[ok])) / nl[ok]
    return float(np.median(dn / el[ok]))


def _umbrella_smooth(V, F, iterations):
    """``iterations`` passes of half-step uniform Laplacian smoothing of ``V (n, 3)``
    (isolated vertices unchanged)."""
    W, has = _umbrella_operator(F, len(V))
    P = np.asarray(V, dtype=np.float64)
    for _ in range(int(iterations)):
        P = np.where(has, 0.5 * (P + W @ P), P)
    return P


def cluster_decimate(V, F, target_vertices, cell_smoothing=0):
    """Uniform decimation by vertex clustering, to about ``target_vertices``.

    Space is cut into cubic cells whose size follows from the surface area and
    the target; the vertices of one cell that are connected through edges
    inside the cell become one vertex at their mean (two sheets crossing one
    cell, like an arm against the trunk or two fingers, stay apart).  The
    result has about the same vertex density everywhere, whatever the density
    of the input.

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
    target_vertices : int
    cell_smoothing : int
        Assign the cells on a copy of ``V`` smoothed by this many umbrella passes
        (:func:`_umbrella_smooth`); the cluster positions stay the means of ``V``.
        Noise of the order of the vertex spacing otherwise tears the result (a 1M-vertex
        body with 1 mm of vertex noise: 24,902 boundary edges among 68K faces, against
        5,364 with 2 passes; 2,461 / 2,263 without noise).

    Returns
    -------
    V2 : (p, 3) float64
    F2 : (q, 3) int64
        Faces of three distinct clusters, duplicates removed, winding kept.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    if len(V) <= target_vertices:
        return V, F
    # the cells are assigned on a smoothed copy (the output keeps the mean of the
    # original positions): vertex noise about the size of the vertex spacing scatters
    # the vertices near a cell border into the neighbouring cells, and the scattered
    # ones became clusters of their own, tearing the clustered surface
    P = _umbrella_smooth(V, F, cell_smoothing) if cell_smoothing > 0 else V
    area = float(face_areas(P, F).sum())
    h = np.sqrt(area / float(target_vertices))
    cid, n_cl = _cluster_once(P, F, h)
    h *= np.sqrt(n_cl / float(target_vertices))  # clusters per area scale as 1 / h^2
    cid, n_cl = _cluster_once(P, F, h)
    cnt = np.bincount(cid, minlength=n_cl).astype(np.float64)
    V2 = np.stack([np.bincount(cid, V[:, d], minlength=n_cl) for d in range(3)], axis=1) / cnt[:, None]
    F2 = cid[F]
    ok = (F2[:, 0] != F2[:, 1]) & (F2[:, 1] != F2[:, 2]) & (F2[:, 0] != F2[:, 2])
    F2 = F2[ok]
    keep, _ = _group_rows(np.sort(F2, axis=1))
    F2 = F2[keep]
    used = np.zeros(n_cl, bool)
    used[F2.ravel()] = True
    remap = -np.ones(n_cl, np.int64)
    remap[used] = np.arange(int(used.sum()))
    return V2[used], remap[F2]
