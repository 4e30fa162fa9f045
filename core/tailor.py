"""Tailor: multi-scale morphological labelling of mesh vertices (paper section 3).

For every vertex ``v`` and every radius ``r`` of an increasing scale set, the
surface region inside the sphere ``S(v, r)`` that contains ``v`` is found (the
other pieces of the sphere/mesh intersection are discarded), and its boundary
``gamma`` is studied: the number of loops of ``gamma`` says whether the
neighbourhood is disc-like (1), tube-like (2) or branching (3+); the length of
``gamma`` against ``2 pi r`` says how sharp it is; the side of ``gamma`` on which
``v`` lies says convex or concave.  Paper Table 1 turns these into the labels
Tip, Pit, Mount, Dip, Blend, Limb, Joint and Split (NOTES.md section 1; Mortara
et al., "Blowing bubbles", 2003).

Implementation.  The numba kernels of :mod:`core.tailor_kernel` compute the loops of
every vertex's regions at all radii in one bounded search per vertex (counts, lengths,
centroids, convexity); the labels are a cheap vectorised rule on top, so thresholds can
be changed without recompiling (``classify``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numba as nb
import scipy.sparse as sp

from .errors import SkelexError
from .mesh import corner_sums, edge_topology, vertex_adjacency, vertex_normals
from .tailor_kernel import MAX_LOOPS, region_loops, spread_subset

__all__ = [
    "TIP", "PIT", "MOUNT", "DIP", "BLEND", "LIMB", "JOINT", "SPLIT",
    "LABEL_NAMES", "LABEL_COLOURS", "TailorParams", "TailorResult",
    "default_radii", "tailor", "classify",
]

# Label codes, in the order of the paper's Table 1.
TIP, PIT, MOUNT, DIP, BLEND, LIMB, JOINT, SPLIT = range(8)
LABEL_NAMES = ("Tip", "Pit", "Mount", "Dip", "Blend", "Limb", "Joint", "Split")
#: Paper Table 1 colours (RGB floats in [0, 1]), indexed by label code.
LABEL_COLOURS = (
    (1.00, 0.00, 0.00),  # Tip: red
    (0.00, 0.00, 1.00),  # Pit: blue
    (1.00, 0.55, 0.00),  # Mount: orange
    (0.00, 0.90, 0.90),  # Dip: cyan
    (1.00, 0.60, 0.80),  # Blend: pink
    (1.00, 0.90, 0.00),  # Limb: yellow
    (0.55, 0.30, 0.10),  # Joint: brown
    (0.00, 0.70, 0.00),  # Split: green
)


@dataclass(frozen=True)
class TailorParams:
    """Thresholds of the Tailor classification (paper section 3, Table 1; NOTES.md 1).

    The NOTES give placeholder values; the reasons and the tuning history of each value
    are in ``docs/tuning/plumber_tailor_pipeline.md``.
    """

    sharp_ratio: float = 0.5
    """(L / 2 pi r) Below = sharp, Tip/Pit: a cone of half-angle < 30 deg (Table 1; NOTES 1)."""

    flat_ratio: float = 1.25
    """(L / 2 pi r) Above = saddle-like, Blend (Table 1 "mixed"); well above 1 so ridges and grooves stay."""

    convexity_threshold: float = 0.12
    """(|convexity|, (x_v - centroid) . n / r) Below = Blend, above = Mount/Dip (Table 1 "rounded")."""

    limb_length_ratio: float = 0.6
    """(min/max loop length) Above = Limb (cylindrical), else Joint (conic) (Table 1; NOTES 1)."""

    joint_divergence: float = 0.35
    """(loop length difference per 2 pi dr) Faster growth between scales = Joint, a cone (section 3)."""

    min_loop_ratio: float = 0.04
    """(fraction of 2 pi r) Shorter loops are not counted: scan noise grazing the sphere (reconstructed)."""

    n_scales: int = 8
    """(radii) Size of the automatic scale set (paper sections 3 and 6)."""

    r_min_fraction: float = 0.008
    """(fraction of the largest extent) Smallest automatic radius: about a finger diameter (NOTES 1)."""

    r_max_fraction: float = 0.08
    """(fraction of the largest extent) Largest automatic radius: about a thigh diameter (NOTES 1)."""

    min_edge_multiple: float = 2.0
    """(median edge lengths) Least smallest radius, so the sphere always cuts a ring of faces."""

    coarse_range_factor: float = 2.0
    """(times r_min) Largest radius of a mesh too coarse for r_max: a usable range (reconstructed)."""

    r_min: float | None = None
    """(mesh units) Explicit smallest radius; overrides r_min_fraction."""

    r_max: float | None = None
    """(mesh units) Explicit largest radius; overrides r_max_fraction."""

    sample_spacing: float | None = None
    """(times radii[0]) Analyse a Poisson-disc subset this sparse, others copy; None = all (section 3)."""

    sample_tiers: int = 1
    """(tiers) With sample_spacing: radii tiers on own subsets, spacing x sqrt(radii[0] r_t); 1 = one."""


@dataclass(frozen=True)
class TailorResult:
    """Per-vertex, per-scale Tailor descriptors and labels.

    Attributes
    ----------
    radii : (k,) float64
        Increasing radii, mesh units.
    labels : (n, k) int8
        Label codes ``TIP .. SPLIT``.
    n_loops : (n, k) int16
        Number of boundary loops of the region (loops shorter than
        ``min_loop_ratio * 2 pi r`` are not counted).
    loop_lengths : (n, k, 3) float32
        Lengths of the up-to-3 longest counted loops, descending, 0 where absent.
    loop_centroids : (n, k, 3, 3) float32
        Length-weighted centroid of each of those loops (0 where absent).
    convexity : (n, k) float32
        ``(x_v - centroid(main loop)) . n / r`` with ``n`` the area-weighted
        normal of the region: > 0 convex, < 0 concave (dimensionless); +1 when
        the region is a whole closed shell inside the sphere.
    open_loops : (n, k) bool
        A piece of the boundary curve ends on a mesh border (a hole).
    region_size : (n, k) int32
        Number of vertices in the region.
    """

    radii: np.ndarray
    labels: np.ndarray
    n_loops: np.ndarray
    loop_lengths: np.ndarray
    loop_centroids: np.ndarray
    convexity: np.ndarray
    open_loops: np.ndarray
    region_size: np.ndarray


# --------------------------------------------------------------------------- #
# Python API
# --------------------------------------------------------------------------- #


def _validate(V, F):
    try:
        V = np.asarray(V, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise SkelexError(f"tailor: vertices are not numeric ({exc})") from None
    if V.ndim != 2 or V.shape[1] != 3 or V.shape[0] == 0:
        raise SkelexError(f"tailor: vertices must have shape (n, 3) with n > 0, got {V.shape}")
    if not np.all(np.isfinite(V)):
        raise SkelexError("tailor: vertices contain NaN or infinite coordinates")
    F = np.asarray(F)
    if F.ndim != 2 or F.shape[1] != 3 or F.shape[0] == 0:
        raise SkelexError(f"tailor: faces must have shape (m, 3) with m > 0 (triangles), got {F.shape}")
    if not np.issubdtype(F.dtype, np.integer):
        if not np.issubdtype(F.dtype, np.floating) or not np.all(F == np.round(F)):
            raise SkelexError("tailor: face indices must be integers")
    F = F.astype(np.int64)
    if F.min() < 0 or F.max() >= V.shape[0]:
        raise SkelexError(
            f"tailor: face indices must lie in [0, {V.shape[0] - 1}], got [{F.min()}, {F.max()}]")
    return V, F


def _median_edge(V, F):
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    L = np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1)
    L = L[L > 0]
    return float(np.median(L)) if L.size else 0.0


def default_radii(V, F, n=None, params=TailorParams()):
    """Automatic scale set between finger and leg diameters (NOTES.md section 1).

    The radii are uniformly spaced (as Plumber samples them, paper section 3)
    between ``r_min = max(r_min_fraction * H, min_edge_multiple * median edge)``
    and ``r_max = r_max_fraction * H``, where ``H`` is the largest bounding-box
    extent (the stature of a standing body).  ``params.r_min`` / ``params.r_max``
    override the derived values.

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
    n : int, optional
        Number of radii (default ``params.n_scales``).
    params : TailorParams

    Returns
    -------
    radii : (k,) float64, increasing, mesh units
    """
    V, F = _validate(V, F)
    n = params.n_scales if n is None else int(n)
    if n < 1:
        raise SkelexError(f"tailor: the number of scales must be >= 1, got {n}")
    H = float(np.max(V.max(0) - V.min(0)))
    if H <= 0:
        raise SkelexError("tailor: the mesh has zero extent")
    r_lo = params.r_min if params.r_min is not None else max(
        params.r_min_fraction * H, params.min_edge_multiple * _median_edge(V, F))
    r_hi = params.r_max if params.r_max is not None else params.r_max_fraction * H
    if r_hi <= r_lo:
        if params.r_max is not None:
            raise SkelexError(f"tailor: r_max ({r_hi:g}) must exceed r_min ({r_lo:g})")
        r_hi = params.coarse_range_factor * r_lo  # a very coarse mesh: keep a usable range
    if n == 1:
        return np.array([r_hi], dtype=np.float64)
    return np.linspace(r_lo, r_hi, n)


def _csr(rows, cols, n_rows, n_cols):
    M = sp.csr_matrix((np.ones(rows.size, np.int8), (rows, cols)), shape=(n_rows, n_cols))
    M.sum_duplicates()
    M.sort_indices()
    return M.indptr.astype(np.int64), M.indices.astype(np.int32)


def classify(n_loops, loop_lengths, convexity, radii, params=TailorParams()):
    """Labels from the Tailor descriptors (paper Table 1).

    Rules, per vertex and scale, with ``rho = L1 / (2 pi r)`` (L1 the longest loop):

    * 0 loops (whole shell inside the sphere) or 1 loop with ``rho < sharp_ratio``:
      Tip if convexity > 0 else Pit;
    * 1 loop: Blend if ``rho > flat_ratio`` (saddle-like excess length) or
      ``|convexity| < convexity_threshold``; otherwise Mount (convex) / Dip (concave);
    * 2 loops: Limb if ``L2 / L1 >= limb_length_ratio`` and the length difference
      does not grow faster than ``joint_divergence * 2 pi dr`` since the previous
      scale; otherwise Joint;
    * 3 or more loops: Split.

    Parameters
    ----------
    n_loops : (n, k) int
    loop_lengths : (n, k, 3) float
    convexity : (n, k) float
    radii : (k,) float
    params : TailorParams

    Returns
    -------
    labels : (n, k) int8
    """
    radii = np.asarray(radii, dtype=np.float64)
    L1 = loop_lengths[..., 0].astype(np.float64)
    L2 = loop_lengths[..., 1].astype(np.float64)
    ratio = L1 / (2.0 * np.pi * radii[None, :])
    conv = convexity.astype(np.float64)
    labels = np.full(n_loops.shape, BLEND, dtype=np.int8)

    one = n_loops <= 1
    sharp = one & ((n_loops == 0) | (ratio < params.sharp_ratio))
    labels[sharp & (conv > 0)] = TIP
    labels[sharp & (conv <= 0)] = PIT
    rounded = one & ~sharp & (ratio <= params.flat_ratio) & (np.abs(conv) >= params.convexity_threshold)
    labels[rounded & (conv > 0)] = MOUNT
    labels[rounded & (conv < 0)] = DIP

    two = n_loops == 2
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.where(L1 > 0, L2 / L1, 0.0)
    conic = q < params.limb_length_ratio
    if radii.size > 1:
        diff = L1 - L2
        growth = np.zeros_like(diff)
        growth[:, 1:] = (diff[:, 1:] - diff[:, :-1]) / (2.0 * np.pi * np.diff(radii)[None, :])
        prev_two = np.zeros_like(two)
        prev_two[:, 1:] = two[:, :-1]
        conic |= prev_two & (growth > params.joint_divergence)
    labels[two & ~conic] = LIMB
    labels[two & conic] = JOINT
    labels[n_loops >= 3] = SPLIT
    return labels


#: Most radii one analysis takes (the kernel keeps a vertex's scale level in an int8).
MAX_RADII = 100

#: (rows) Consecutive vertices a parallel chunk analyses together: mesh neighbours, whose regions share cache.
BLOCK_ROWS = 32

#: (chunks per numba thread) The blocks go round-robin to this many chunks per thread, for balance.
CHUNKS_PER_THREAD = 4

#: Trailing shape and dtype of the kernel's outputs: loop count, loop lengths, loop centroids,
#: convexity, open loops, region size (the fields of :class:`TailorResult`).
_OUTPUTS = (((), np.int16), ((MAX_LOOPS,), np.float32), ((MAX_LOOPS, 3), np.float32), ((), np.float32),
            ((), np.bool_), ((), np.int32))


def _n_chunks():
    return max(1, CHUNKS_PER_THREAD * nb.get_num_threads())


def _checked_radii(V, F, radii, params):
    """``radii`` (default :func:`default_radii`) as a checked increasing ``(k,)`` float64."""
    if radii is None:
        radii = default_radii(V, F, params=params)
    radii = np.asarray(radii, dtype=np.float64).reshape(-1)
    if radii.size == 0 or not np.all(np.isfinite(radii)) or np.any(radii <= 0):
        raise SkelexError("tailor: radii must be a non-empty list of positive finite numbers")
    if np.any(np.diff(radii) <= 0):
        raise SkelexError("tailor: radii must be strictly increasing")
    if radii.size > MAX_RADII:
        raise SkelexError(f"tailor: at most {MAX_RADII} radii are supported, got {radii.size}")
    return radii


def _checked_vertices(vertices, n):
    """The analysed vertices as ``(p,)`` int32 (all ``n`` when ``vertices`` is None)."""
    if vertices is None:
        return np.arange(n, dtype=np.int32)
    verts = np.asarray(vertices).reshape(-1)
    if not np.issubdtype(verts.dtype, np.integer) or (
            verts.size and (verts.min() < 0 or verts.max() >= n)):
        raise SkelexError(f"tailor: vertices must be integer indices in [0, {n - 1}]")
    return verts.astype(np.int32)


def _tiers(params, K):
    """The radii's indices, one array per tier (``sample_tiers`` with ``sample_spacing``)."""
    if params.sample_spacing is None:
        return [np.arange(K)]
    if not (np.isfinite(params.sample_spacing) and params.sample_spacing > 0):
        raise SkelexError(f"tailor: sample_spacing must be a positive number, got {params.sample_spacing}")
    if int(params.sample_tiers) < 1:
        raise SkelexError(f"tailor: sample_tiers must be >= 1, got {params.sample_tiers}")
    return np.array_split(np.arange(K), min(int(params.sample_tiers), K))


def _kernel_mesh(V, F):
    """The mesh as :func:`core.tailor_kernel.region_loops` reads it: ``(adj_ptr, adj_idx,
    vf_ptr, inc_F, inc_E, border, vnraw, varea, vnorm)`` (see there)."""
    n, m = V.shape[0], F.shape[0]
    edges, FE, efc = edge_topology(F, n)
    A = vertex_adjacency(F, n)
    A.setdiag(0)  # degenerate faces (repeated corners) would add self-loops
    A.eliminate_zeros()
    A.sort_indices()
    adj_ptr = A.indptr.astype(np.int64)
    adj_idx = A.indices.astype(np.int32)
    vf_ptr, vf_idx = _csr(F.reshape(-1), np.repeat(np.arange(m), 3), n, m)
    # area-weighted normal and area carried by each vertex (a third of each face)
    fn = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]) / 6.0
    farea = np.linalg.norm(fn, axis=1)
    vnraw, varea = corner_sums(F, fn, n), corner_sums(F, farea, n)
    vn = vertex_normals(V, F)
    F32 = F.astype(np.int32)
    inc_F, inc_E, border = F32[vf_idx], FE.astype(np.int32)[vf_idx], efc == 1
    return adj_ptr, adj_idx, vf_ptr, inc_F, inc_E, border, vnraw, varea, vn


def _tier(V, m, mesh, verts, radii, g, params):
    """The kernel's outputs (:data:`_OUTPUTS`) for the rows ``verts`` at the radii ``radii[g]``
    of one tier: on the tier's Poisson-disc subset with ``sample_spacing`` (the other rows
    copied from their nearest analysed vertex)."""
    # the radii of one tier; their results per vertex do not depend on the
    # other radii (each region is its own connected component)
    rows, rows_of = verts, None
    if params.sample_spacing is not None:
        spacing = params.sample_spacing * np.sqrt(radii[0] * radii[g[0]])
        _, owner = spread_subset(V, mesh[0], mesh[1], float(spacing))
        uniq, rows_of = np.unique(owner[verts], return_inverse=True)
        rows = uniq.astype(np.int32)
    q, kg = rows.size, g.size
    out = [np.zeros((q, kg) + shape, dtype) for shape, dtype in _OUTPUTS]
    if q:
        region_loops(V, rows, *mesh, np.ascontiguousarray(radii[g]), float(params.min_loop_ratio), m,
                     min(_n_chunks(), q), BLOCK_ROWS, *out)
    sel = slice(None) if rows_of is None else rows_of
    return [o[sel] for o in out]


def tailor(V, F, radii=None, params=TailorParams(), vertices=None):
    """Tailor descriptors and labels for every vertex at every scale (paper section 3).

    Parameters
    ----------
    V : (n, 3) float
        Vertex positions (mesh units; metres for bodies).
    F : (m, 3) int
        Triangles.  Border edges (holes), non-manifold edges, degenerate faces and
        several shells are accepted: only the shell of each vertex is analysed.
    radii : (k,) float, optional
        Increasing positive radii; default ``default_radii(V, F, params=params)``.
    params : TailorParams
    vertices : (p,) int, optional
        Analyse only these vertices (rows of the result follow this order);
        default all ``n`` vertices.  With ``params.sample_spacing`` the rows of
        vertices outside the analysed subset are copies of the nearest analysed
        vertex's rows.

    Returns
    -------
    TailorResult
        Arrays with one row per requested vertex (``n``, or ``p`` with ``vertices``).
    """
    V, F = _validate(V, F)
    radii = _checked_radii(V, F, radii, params)
    verts = _checked_vertices(vertices, V.shape[0])
    mesh = _kernel_mesh(V, F)
    groups = _tiers(params, radii.size)
    out = [np.zeros((verts.size, radii.size) + shape, dtype) for shape, dtype in _OUTPUTS]
    for g in groups:
        for o, t in zip(out, _tier(V, F.shape[0], mesh, verts, radii, g, params)):
            o[:, g] = t
    nloops, lengths, centroids, conv, open_loops, size = out
    labels = classify(nloops, lengths, conv, radii, params)
    return TailorResult(radii=radii, labels=labels, n_loops=nloops, loop_lengths=lengths,
                        loop_centroids=centroids, convexity=conv, open_loops=open_loops,
                        region_size=size)
