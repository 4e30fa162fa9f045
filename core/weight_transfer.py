"""Weights carried from the analysis proxy to the scan's vertices, and pruning (bpy-free).

A large scan's weights are solved on the analysis proxy (:func:`core.weights.solve_weights_on_proxy`)
and reach every input vertex here (:func:`transfer_weights`): interpolated on the closest
proxy triangle around its nearest proxy vertex (numba kernels :func:`_closest_triangles`
and :func:`_blend_prune`), then pruned to ``max_influences`` and renormalised like the
solve's own weights (:func:`_prune`).
"""
import numba as nb
import numpy as np
import scipy.sparse as sp

from .errors import SkelexError

#: Weight below which a bone's share of a vertex is dropped before renormalising
#: (``WeightParams.min_weight``).
MIN_WEIGHT = 1e-3
#: Faces, at most, searched around a proxy vertex for the closest triangle (a proxy's
#: valence is about 6; a fan of more is a decimation artefact).
MAX_VERTEX_FACES = 32


def _prune(W, fallback, max_influences, min_weight):
    """Keep the ``max_influences`` largest weights per row, drop tiny ones, renormalise."""
    W = np.asarray(W, np.float64)
    n, b = W.shape
    k = min(int(max_influences), b)
    if k < b:
        idx = np.argpartition(-W, k - 1, axis=1)[:, :k]
        keep = np.zeros_like(W, dtype=bool)
        np.put_along_axis(keep, idx, True, axis=1)
        W = np.where(keep, W, 0.0)
    s = W.sum(axis=1, keepdims=True)
    W = np.where(s > 0, W / np.where(s > 0, s, 1.0), 0.0)
    W[W < min_weight] = 0.0
    s = W.sum(axis=1)
    empty = s <= 0
    W[empty, fallback[empty]] = 1.0
    s[empty] = 1.0
    return (W / s[:, None]).astype(np.float32)


@nb.njit(cache=True, nogil=True)
def _blend_prune(tri, bary, Wd, k, min_weight):
    """``sum_c bary[:, c] * Wd[tri[:, c]]`` per row, pruned like :func:`_prune` (``(n, b) float32``)."""
    n, b = tri.shape[0], Wd.shape[1]
    out = np.zeros((n, b), np.float32)
    acc = np.empty(b)
    keep = np.empty(b, np.bool_)
    for i in range(n):
        acc[:] = 0.0
        for c in range(3):
            w = bary[i, c]
            if w != 0.0:
                for j in range(b):
                    acc[j] += w * Wd[tri[i, c], j]
        keep[:] = False
        for _ in range(min(k, b)):
            m = -1
            for j in range(b):
                if not keep[j] and acc[j] > 0.0 and (m < 0 or acc[j] > acc[m]):
                    m = j
            if m < 0:
                break
            keep[m] = True
        s = 0.0
        for j in range(b):
            if keep[j]:
                s += acc[j]
        if s <= 0.0:
            continue
        s2 = 0.0
        for j in range(b):
            if keep[j] and acc[j] / s >= min_weight:
                s2 += acc[j]
        for j in range(b):
            if keep[j] and acc[j] / s >= min_weight:
                out[i, j] = acc[j] / s2
    return out


def _vertex_faces(F, n, width):
    """Incident faces of every vertex, ``(n, width) int64`` padded with -1 (capped at ``width``)."""
    f = np.repeat(np.arange(len(F)), 3)
    v = F.ravel()
    order = np.argsort(v, kind="stable")
    v, f = v[order], f[order]
    start = np.searchsorted(v, np.arange(n))
    rank = np.arange(len(v)) - start[v]
    out = -np.ones((n, width), np.int64)
    keep = rank < width
    out[v[keep], rank[keep]] = f[keep]
    return out


@nb.njit(cache=True, nogil=True)
def _closest_triangles(X, pV, pF, VF, nearest):
    """Closest triangle among those around each vertex's nearest proxy vertex.

    Returns the triangle's corners ``(n, 3) int64`` and the barycentric
    coordinates ``(n, 3) float64`` of the closest point (Ericson, "Real-Time
    Collision Detection", 5.1.5: Voronoi regions of the corners and edges).
    A vertex with no incident triangle gets its nearest vertex with weight 1.
    """
    n = X.shape[0]
    tri = np.empty((n, 3), np.int64)
    bary = np.zeros((n, 3))
    for i in range(n):
        q = nearest[i]
        tri[i, 0] = q
        tri[i, 1] = q
        tri[i, 2] = q
        bary[i, 0] = 1.0
        best = np.inf
        for s in range(VF.shape[1]):
            f = VF[q, s]
            if f < 0:
                break
            a, b, c = pF[f, 0], pF[f, 1], pF[f, 2]
            ab0, ab1, ab2 = pV[b, 0] - pV[a, 0], pV[b, 1] - pV[a, 1], pV[b, 2] - pV[a, 2]
            ac0, ac1, ac2 = pV[c, 0] - pV[a, 0], pV[c, 1] - pV[a, 1], pV[c, 2] - pV[a, 2]
            ap0, ap1, ap2 = X[i, 0] - pV[a, 0], X[i, 1] - pV[a, 1], X[i, 2] - pV[a, 2]
            d1 = ab0 * ap0 + ab1 * ap1 + ab2 * ap2
            d2 = ac0 * ap0 + ac1 * ap1 + ac2 * ap2
            bp0, bp1, bp2 = X[i, 0] - pV[b, 0], X[i, 1] - pV[b, 1], X[i, 2] - pV[b, 2]
            d3 = ab0 * bp0 + ab1 * bp1 + ab2 * bp2
            d4 = ac0 * bp0 + ac1 * bp1 + ac2 * bp2
            cp0, cp1, cp2 = X[i, 0] - pV[c, 0], X[i, 1] - pV[c, 1], X[i, 2] - pV[c, 2]
            d5 = ab0 * cp0 + ab1 * cp1 + ab2 * cp2
            d6 = ac0 * cp0 + ac1 * cp1 + ac2 * cp2
            vc = d1 * d4 - d3 * d2
            vb = d5 * d2 - d1 * d6
            va = d3 * d6 - d5 * d4
            if d1 <= 0.0 and d2 <= 0.0:
                u, v, w = 1.0, 0.0, 0.0
            elif d3 >= 0.0 and d4 <= d3:
                u, v, w = 0.0, 1.0, 0.0
            elif vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
                t = d1 / (d1 - d3)
                u, v, w = 1.0 - t, t, 0.0
            elif d6 >= 0.0 and d5 <= d6:
                u, v, w = 0.0, 0.0, 1.0
            elif vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
                t = d2 / (d2 - d6)
                u, v, w = 1.0 - t, 0.0, t
            elif va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
                t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
                u, v, w = 0.0, 1.0 - t, t
            else:
                den = va + vb + vc
                if den <= 0.0:  # degenerate triangle
                    continue
                v = vb / den
                w = vc / den
                u = 1.0 - v - w
            e0 = u * pV[a, 0] + v * pV[b, 0] + w * pV[c, 0] - X[i, 0]
            e1 = u * pV[a, 1] + v * pV[b, 1] + w * pV[c, 1] - X[i, 1]
            e2 = u * pV[a, 2] + v * pV[b, 2] + w * pV[c, 2] - X[i, 2]
            d = e0 * e0 + e1 * e1 + e2 * e2
            if d < best:
                best = d
                tri[i, 0], tri[i, 1], tri[i, 2] = a, b, c
                bary[i, 0], bary[i, 1], bary[i, 2] = u, v, w
    return tri, bary


def transfer_weights(W_proxy, proxy_V, proxy_F, X, nearest, max_influences=4, method="barycentric",
                     chunk=100_000, min_weight=MIN_WEIGHT):
    """Carry per-vertex weights of a proxy mesh to other vertices.

    Parameters
    ----------
    W_proxy : (p, b) float array or sparse
        Weights of the proxy vertices.
    proxy_V : (p, 3) float
    proxy_F : (q, 3) int
    X : (n, 3) float
        Vertices to weight, same coordinates as ``proxy_V``.
    nearest : (n,) int
        Nearest proxy vertex of every ``X`` (e.g. ``PreparedMesh.proxy_of_input``).
    max_influences : int
    method : {"barycentric", "nearest"}
        ``"barycentric"`` interpolates on the closest of the triangles around
        ``nearest`` (the same region the part labels come from);
        ``"nearest"`` copies ``W_proxy[nearest]``.
    chunk : int
        Vertices processed at a time.
    min_weight : float

    Returns
    -------
    W : (n, b) scipy.sparse.csr_matrix of float32
        Rows sum to 1 where the proxy rows did; at most ``max_influences`` non-zeros.

    Raises
    ------
    SkelexError
        On inconsistent shapes or an unknown method.
    """
    Wp = sp.csr_matrix(W_proxy, dtype=np.float32)
    pV = np.asarray(proxy_V, np.float64)
    pF = np.asarray(proxy_F, np.int64)
    X = np.asarray(X, np.float64)
    nearest = np.asarray(nearest, np.int64)
    p = len(pV)
    if Wp.shape[0] != p or X.ndim != 2 or X.shape[1] != 3 or nearest.shape != (len(X),):
        raise SkelexError("weights: proxy weights, proxy vertices, target vertices and nearest indices disagree.")
    if len(nearest) and (nearest.min() < 0 or nearest.max() >= p):
        raise SkelexError("weights: a nearest proxy index is out of range.")
    if method not in ("barycentric", "nearest"):
        raise SkelexError(f"weights: unknown transfer method '{method}' (use 'barycentric' or 'nearest').")
    if int(max_influences) < 1:
        raise SkelexError("weights: max_influences must be at least 1.")
    n, b = len(X), Wp.shape[1]
    if method == "nearest" or len(pF) == 0:
        return sp.csr_matrix(Wp[nearest])
    valence = np.bincount(pF.ravel(), minlength=p)
    width = int(min(max(valence.max(), 1), MAX_VERTEX_FACES))
    VF = _vertex_faces(pF, p, width)
    k = min(int(max_influences), b)
    Wd = Wp.toarray().astype(np.float64)
    has = Wd.sum(axis=1) > 0
    out_rows, out_cols, out_vals = [], [], []
    for s in range(0, n, chunk):
        near = nearest[s:s + chunk]
        t, bw = _closest_triangles(X[s:s + chunk], pV, pF, VF, near)
        Wc = _blend_prune(t, bw, Wd, k, float(min_weight))
        empty = (Wc.max(axis=1) <= 0) & has[near]           # cannot happen with rows summing to 1
        Wc[empty] = _prune(Wd[near[empty]], Wd[near[empty]].argmax(axis=1), k, min_weight)
        rr, cc = np.nonzero(Wc)
        out_rows.append(rr + s)
        out_cols.append(cc)
        out_vals.append(Wc[rr, cc])
    W = sp.csr_matrix((np.concatenate(out_vals), (np.concatenate(out_rows), np.concatenate(out_cols))),
                      shape=(n, b), dtype=np.float32)
    return W
