"""Small topology helpers on triangle meshes (``V (n,3) float``, ``F (m,3) int``)."""
import numpy as np
import scipy.sparse as sp
from numba import njit
from scipy.sparse import csgraph


def edge_topology(F, n_vertices):
    """Unique undirected edges of a triangle mesh and their incidences.

    Parameters
    ----------
    F : (m, 3) int
        Triangles.
    n_vertices : int
        Number of vertices ``n``.

    Returns
    -------
    edges : (e, 2) int64
        Unique edges, ``edges[:, 0] < edges[:, 1]``.
    face_edges : (m, 3) int64
        Edge index of face side ``k`` (side k joins corner k and k+1).
    edge_face_count : (e,) int64
        Number of faces using each edge (1 = border, >2 = non-manifold).
    """
    F = np.asarray(F, dtype=np.int64)
    a = F.reshape(-1)
    b = np.roll(F, -1, axis=1).reshape(-1)
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    key = lo * np.int64(n_vertices) + hi
    uniq, inv, counts = np.unique(key, return_inverse=True, return_counts=True)
    edges = np.stack([uniq // n_vertices, uniq % n_vertices], axis=1)
    return edges, inv.reshape(-1, 3), counts


def chord_graph(V, F):
    """Edge-length graph of a mesh with, across every interior edge, the chord between
    the two vertices opposite it (the edge ``(k, l)`` of the two faces ``(i, j, k)``,
    ``(j, i, l)``), for shortest-path distances close to the geodesic ones.

    Edge paths alone zig-zag: on an icosphere they are 8 % longer than the great circle
    (sd 3.5 %), by an amount that depends on how the surface is triangulated; with the
    chords, 1.5 % (sd 1 %).  A chord between two vertices that already share an edge
    is that edge (one entry).

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int

    Returns
    -------
    G : (n, n) scipy.sparse.csr_matrix of float64
        Symmetric, one entry per connected vertex pair, the Euclidean distance.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    n = V.shape[0]
    a = F.reshape(-1)
    b = np.roll(F, -1, axis=1).reshape(-1)
    c = np.roll(F, -2, axis=1).reshape(-1)
    key = np.minimum(a, b) * np.int64(n) + np.maximum(a, b)
    o = np.argsort(key, kind="stable")
    ks, cs = key[o], c[o]
    same = np.flatnonzero(ks[1:] == ks[:-1])  # the two faces of an interior edge
    p, q = cs[same], cs[same + 1]
    p, q = p[p != q], q[p != q]
    i = np.concatenate([a, b, p, q])
    j = np.concatenate([b, a, q, p])
    # (a pair listed twice, an edge of two faces or a chord that is also an edge, is
    # summed by the conversion; every entry is then set to its pair's distance)
    G = sp.csr_matrix((np.ones(i.size), (i, j)), shape=(n, n))
    G.sum_duplicates()
    r = np.repeat(np.arange(n), np.diff(G.indptr))
    G.data = np.linalg.norm(V[r] - V[G.indices], axis=1)
    return G


def vertex_adjacency(F, n_vertices):
    """Symmetric vertex adjacency matrix (CSR, ones on edges).

    Parameters
    ----------
    F : (m, 3) int
    n_vertices : int

    Returns
    -------
    A : (n, n) scipy.sparse.csr_matrix of int8
    """
    F = np.asarray(F, dtype=np.int64)
    i = np.concatenate([F[:, 0], F[:, 1], F[:, 2], F[:, 1], F[:, 2], F[:, 0]])
    j = np.concatenate([F[:, 1], F[:, 2], F[:, 0], F[:, 0], F[:, 1], F[:, 2]])
    A = sp.csr_matrix((np.ones(i.size, dtype=np.int8), (i, j)), shape=(n_vertices, n_vertices))
    A.data[:] = 1
    return A


def connected_components(F, n_vertices):
    """Label each vertex with its shell (connected component) index.

    Returns
    -------
    n_comp : int
    labels : (n,) int32
    """
    A = vertex_adjacency(F, n_vertices)
    return csgraph.connected_components(A, directed=False)


def face_areas(V, F):
    """Triangle areas, ``(m,) float``."""
    V = np.asarray(V, dtype=np.float64)
    e1 = V[F[:, 1]] - V[F[:, 0]]
    e2 = V[F[:, 2]] - V[F[:, 0]]
    return 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1)


def corner_sums(F, x, n):
    """Per-vertex sums of per-face values: each face of ``F (m, 3)`` adds its ``x (m,)``
    or ``x (m, d)`` to each of its three corners; ``(n,)`` or ``(n, d) float``.  The sums
    run corner 0 of every face, then 1, then 2 (the bits of ``np.add.at`` per corner)."""
    corner = np.asarray(F).T.reshape(-1)
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 1:
        return np.bincount(corner, np.tile(x, 3), minlength=n)
    return np.stack([np.bincount(corner, np.tile(x[:, d], 3), minlength=n) for d in range(x.shape[1])], axis=1)


def vertex_normals(V, F):
    """Area-weighted unit vertex normals, ``(n, 3) float``."""
    V = np.asarray(V, dtype=np.float64)
    fn = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    N = corner_sums(F, fn, len(V))
    norm = np.linalg.norm(N, axis=1, keepdims=True)
    norm[norm == 0] = 1.0
    return N / norm


@njit(cache=True, nogil=True)
def iso_line_sums(V, F, dist, step, K):
    """Iso-line length ``(K,)`` and length-weighted midpoint sums ``(K, 3)`` of the levels
    ``dist = k * step``, k = 1..K, of a scalar ``dist (n,) float`` on the mesh
    (``V (n, 3) float64``, ``F (m, 3) int64``; contiguous arrays).

    Each face with finite values is crossed by the levels strictly between its
    smallest and largest corner value; the crossing segment joins the points
    interpolated linearly on the long side (min to max corner) and on the side
    the level falls on.
    """
    lengths = np.zeros(K)
    W = np.zeros((K, 3))
    for fi in range(F.shape[0]):
        i0, i1, i2 = F[fi, 0], F[fi, 1], F[fi, 2]
        f0, f1, f2 = dist[i0], dist[i1], dist[i2]
        if not (np.isfinite(f0) and np.isfinite(f1) and np.isfinite(f2)):
            continue
        # stable sort of the three corners by value
        if f1 < f0:
            i0, i1, f0, f1 = i1, i0, f1, f0
        if f2 < f1:
            i1, i2, f1, f2 = i2, i1, f2, f1
            if f1 < f0:
                i0, i1, f0, f1 = i1, i0, f1, f0
        lo = max(np.int64(np.floor(f0 / step)) + 1, 1)
        hi = min(np.int64(np.ceil(f2 / step)) - 1, K)
        for k in range(lo, hi + 1):
            t = k * step
            # p1 on the long side (min to max corner: it always crosses), p2 on the
            # side the level falls on
            u = min(max((t - f0) / (f2 - f0) if f2 > f0 else 0.5, 0.0), 1.0)
            if t < f1:
                s0, s1, g0, g1 = i0, i1, f0, f1
            else:
                s0, s1, g0, g1 = i1, i2, f1, f2
            w = min(max((t - g0) / (g1 - g0) if g1 > g0 else 0.5, 0.0), 1.0)
            p1x = V[i0, 0] + u * (V[i2, 0] - V[i0, 0])
            p1y = V[i0, 1] + u * (V[i2, 1] - V[i0, 1])
            p1z = V[i0, 2] + u * (V[i2, 2] - V[i0, 2])
            p2x = V[s0, 0] + w * (V[s1, 0] - V[s0, 0])
            p2y = V[s0, 1] + w * (V[s1, 1] - V[s0, 1])
            p2z = V[s0, 2] + w * (V[s1, 2] - V[s0, 2])
            d0, d1, d2 = p2x - p1x, p2y - p1y, p2z - p1z
            L = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            lengths[k - 1] += L
            W[k - 1, 0] += L * (0.5 * (p1x + p2x))
            W[k - 1, 1] += L * (0.5 * (p1y + p2y))
            W[k - 1, 2] += L * (0.5 * (p1z + p2z))
    return lengths, W


@njit(cache=True, nogil=True)
def topology(F, n):
    """Edges and incidences of a triangle mesh, in one pass.

    Returns the arrays of :func:`core.mesh.edge_topology` (same edge numbering:
    edges sorted by ``(lo, hi)``) and CSR incidences: vertex -> (neighbour, edge)
    (edges with the vertex as ``lo`` first, then as ``hi``, by edge id), vertex ->
    faces (ascending) and edge -> faces (ascending).
    """
    m = F.shape[0]
    # vertex -> faces
    vf_ptr = np.zeros(n + 1, np.int64)
    for f in range(m):
        for j in range(3):
            vf_ptr[F[f, j] + 1] += 1
    for v in range(n):
        vf_ptr[v + 1] += vf_ptr[v]
    vf_idx = np.empty(3 * m, np.int64)
    fill = vf_ptr[:n].copy()
    for f in range(m):
        for j in range(3):
            v = F[f, j]
            vf_idx[fill[v]] = f
            fill[v] += 1
    # edges (lo, hi) in lexicographic order: per vertex, the distinct his of its sides
    his = np.empty(3 * m, np.int64)
    e_ptr = np.zeros(n + 1, np.int64)
    buf = np.empty(64, np.int64)
    ne = 0
    for v in range(n):
        k = 0
        for t in range(vf_ptr[v], vf_ptr[v + 1]):
            f = vf_idx[t]
            for j in range(3):
                a, b = F[f, j], F[f, (j + 1) % 3]
                lo, hi = min(a, b), max(a, b)
                if lo != v:
                    continue
                dup = False
                for i in range(k):
                    if buf[i] == hi:
                        dup = True
                        break
                if dup:
                    continue
                if k == buf.size:
                    nb = np.empty(2 * k, np.int64)
                    nb[:k] = buf
                    buf = nb
                # insertion keeps the row sorted
                i = k
                while i > 0 and buf[i - 1] > hi:
                    buf[i] = buf[i - 1]
                    i -= 1
                buf[i] = hi
                k += 1
        for i in range(k):
            his[ne + i] = buf[i]
        ne += k
        e_ptr[v + 1] = ne
    E = np.empty((ne, 2), np.int64)
    for v in range(n):
        for e in range(e_ptr[v], e_ptr[v + 1]):
            E[e, 0] = v
            E[e, 1] = his[e]
    FE = np.empty((m, 3), np.int64)
    efc = np.zeros(ne, np.int64)
    for f in range(m):
        for j in range(3):
            a, b = F[f, j], F[f, (j + 1) % 3]
            lo, hi = min(a, b), max(a, b)
            for e in range(e_ptr[lo], e_ptr[lo + 1]):
                if his[e] == hi:
                    FE[f, j] = e
                    efc[e] += 1
                    break
    # vertex -> (neighbour, edge)
    adj_ptr = np.zeros(n + 1, np.int64)
    for e in range(ne):
        adj_ptr[E[e, 0] + 1] += 1
        adj_ptr[E[e, 1] + 1] += 1
    for v in range(n):
        adj_ptr[v + 1] += adj_ptr[v]
    adj_nbr = np.empty(2 * ne, np.int64)
    adj_eid = np.empty(2 * ne, np.int64)
    fill = adj_ptr[:n].copy()
    for side in range(2):
        for e in range(ne):
            v, w = E[e, side], E[e, 1 - side]
            adj_nbr[fill[v]] = w
            adj_eid[fill[v]] = e
            fill[v] += 1
    # edge -> faces
    ef_ptr = np.zeros(ne + 1, np.int64)
    for e in range(ne):
        ef_ptr[e + 1] = ef_ptr[e] + efc[e]
    ef_idx = np.empty(3 * m, np.int64)
    fill = ef_ptr[:ne].copy()
    for f in range(m):
        for j in range(3):
            e = FE[f, j]
            ef_idx[fill[e]] = f
            fill[e] += 1
    return E, FE, efc, adj_ptr, adj_nbr, adj_eid, vf_ptr, vf_idx, ef_ptr, ef_idx


@njit(cache=True, nogil=True)
def face_regions(F, good, n_vertices):
    """Region of each good face, for :func:`_limb_candidates`: ``F (f, 3)`` faces,
    ``good (c, f)`` bool (face uniform for combination c).  The good faces of one
    combination that share a vertex are one region (union-find over their corners).
    Returns ``(g,)`` region ids, in the order of ``np.nonzero(good)``, numbered
    combination by combination in order of each region's first face."""
    c, nf = good.shape
    parent = np.arange(n_vertices)
    rid = np.full(n_vertices, -1, np.int64)
    out = np.empty(int(good.sum()), np.int64)
    nreg = 0
    pos = 0
    for ci in range(c):
        for i in range(nf):
            if good[ci, i]:
                for j in range(2):
                    a = F[i, j]
                    while parent[a] != a:
                        parent[a] = parent[parent[a]]
                        a = parent[a]
                    b = F[i, j + 1]
                    while parent[b] != b:
                        parent[b] = parent[parent[b]]
                        b = parent[b]
                    if a != b:
                        parent[b] = a
        for i in range(nf):
            if good[ci, i]:
                a = F[i, 0]
                while parent[a] != a:
                    a = parent[a]
                if rid[a] < 0:
                    rid[a] = nreg
                    nreg += 1
                out[pos] = rid[a]
                pos += 1
        for i in range(nf):
            if good[ci, i]:
                for j in range(3):
                    parent[F[i, j]] = F[i, j]
                    rid[F[i, j]] = -1
    return out
