"""The analysis proxy's operations: quadric and uniform decimation, smoothing, roughness."""
import numpy as np
import scipy.sparse as sp

from ..mesh import face_areas, vertex_adjacency
from .params import PrepareParams
from .validation import _group_rows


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
        Shrinking and inflating factors (``0 < lam < -mu``; Taubin's pass band, about 0.1 of
        the spectrum).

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
        Noise of the order of the vertex spacing otherwise tears the result
        (docs/tuning/prepare_weights.md, ``cluster_smoothing``).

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
