"""The sphere cut: the piece of a surface inside a sphere and its boundary loops.

Plumber's primitive (Mortara et al. 2004; paper section 3): a sphere at an arbitrary
centre cuts the mesh; the connected piece of the surface inside it that holds most of
given anchor vertices is kept, and the curves where that piece leaves the sphere are
its boundary loops, with their lengths and barycentres.  The search is a numba kernel
over CSR incidences built once per mesh (:class:`CutMesh`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .mesh import topology

__all__ = ["Cut", "CutMesh", "cut", "sphere_cut", "label_components"]

#: (times the item count) _sorted_marked scans the flags instead of sorting items spanning at most this.
SCAN_RANGE_FACTOR = 16


@njit(cache=True, nogil=True)
def _sorted_marked(items, mark):
    """``np.sort(items)`` for distinct items flagged in ``mark`` (flags cleared).

    A scan of the flags over the items' range replaces the sort when that range
    is short (local pieces of a spatially ordered mesh).
    """
    k = items.size
    if k == 0:
        return items.copy()
    lo, hi = items.min(), items.max()
    if hi - lo + 1 <= SCAN_RANGE_FACTOR * k:
        out = np.empty(k, np.int64)
        q = 0
        for x in range(lo, hi + 1):
            if mark[x]:
                out[q] = x
                q += 1
                mark[x] = False
        return out
    for x in items:
        mark[x] = False
    return np.sort(items)


@njit(cache=True, nogil=True)
def _cut_kernel(V, E, FE, adj_ptr, adj_nbr, adj_eid, vf_ptr, vf_idx, c, r, anchors, min_len, comp, queue, cbuf, fmark):
    """Piece of surface inside the sphere S(c, r) holding most anchors, and its boundary loops.

    Components of the inside vertices reachable from the inside anchors are
    labelled by breadth-first search restricted to the ball (``comp``, ``queue``,
    ``cbuf`` and ``fmark`` are scratch buffers, reset before returning); the
    search records the edges it finds leaving the ball, which are the crossing
    edges of the component.  The piece is the
    component holding most anchors (ties: the one with the smallest vertex id).
    Its crossing edges (one end in the piece, the other outside the sphere) are
    the nodes of the loop graph; faces with two crossing sides link them.

    Returns
    -------
    status : int
        0 = no anchor inside the sphere, 1 = ok.
    piece : (k,) int64, in search order
    lengths : (l,) float64
        Lengths of the loops not shorter than ``min_len``, descending (stable).
    centroids : (l, 3) float64
        Their length-weighted barycentres.
    lv : (s,) int64
        Loop vertices, loop after loop: for each loop the inside ends of its
        crossing edges, then the outside ends (crossing edges in edge order).
    lv_ptr : (l + 1,) int64
        Offsets of each loop in ``lv``.
    """
    r2 = r * r
    c0, c1, c2 = c[0], c[1], c[2]
    nq = 0
    ncomp = 0
    nc = 0
    starts = np.zeros(anchors.size + 1, np.int64)
    cstarts = np.zeros(anchors.size + 1, np.int64)
    minv = np.zeros(anchors.size, np.int64)
    for ia in range(anchors.size):
        a = anchors[ia]
        if comp[a] >= 0:
            continue
        dx, dy, dz = V[a, 0] - c0, V[a, 1] - c1, V[a, 2] - c2
        if dx * dx + dy * dy + dz * dz > r2:
            continue
        starts[ncomp] = nq
        cstarts[ncomp] = nc
        comp[a] = ncomp
        queue[nq] = a
        nq += 1
        head = starts[ncomp]
        mv = a
        while head < nq:
            u = queue[head]
            head += 1
            if u < mv:
                mv = u
            for j in range(adj_ptr[u], adj_ptr[u + 1]):
                w = adj_nbr[j]
                if comp[w] >= 0:
                    continue
                dx, dy, dz = V[w, 0] - c0, V[w, 1] - c1, V[w, 2] - c2
                if dx * dx + dy * dy + dz * dz <= r2:
                    comp[w] = ncomp
                    queue[nq] = w
                    nq += 1
                else:
                    cbuf[nc] = adj_eid[j]
                    nc += 1
        minv[ncomp] = mv
        ncomp += 1
    starts[ncomp] = nq
    cstarts[ncomp] = nc
    empty_i = np.zeros(0, np.int64)
    if ncomp == 0:
        return 0, empty_i, np.zeros(0), np.zeros((0, 3)), empty_i, np.zeros(1, np.int64)
    cnt = np.zeros(ncomp, np.int64)
    for ia in range(anchors.size):
        k = comp[anchors[ia]]
        if k >= 0:
            cnt[k] += 1
    best = 0
    for k in range(1, ncomp):
        if cnt[k] > cnt[best] or (cnt[k] == cnt[best] and minv[k] < minv[best]):
            best = k
    piece = queue[starts[best]:starts[best + 1]].copy()
    # crossing edges (found by the search) and the faces around them
    ce = np.sort(cbuf[cstarts[best]:cstarts[best + 1]])
    q = ce.size
    nf = 0
    for e in ce:
        for v in (E[e, 0], E[e, 1]):
            nf += vf_ptr[v + 1] - vf_ptr[v]
    faces = np.empty(nf, np.int64)
    nf = 0
    for e in ce:
        u = E[e, 0] if comp[E[e, 0]] == best else E[e, 1]
        for j in range(vf_ptr[u], vf_ptr[u + 1]):
            f = vf_idx[j]
            if not fmark[f]:
                fmark[f] = True
                faces[nf] = f
                nf += 1
    faces = _sorted_marked(faces[:nf], fmark)
    pin = np.empty(q, np.int64)
    pout = np.empty(q, np.int64)
    X = np.empty((q, 3))
    for i in range(q):
        a, b = E[ce[i], 0], E[ce[i], 1]
        if comp[a] == best:
            pin[i], pout[i] = a, b
        else:
            pin[i], pout[i] = b, a
        # exact sphere/segment intersection: |p + t d - c| = r, t in [0, 1]
        vi, vo = pin[i], pout[i]
        p00, p01, p02 = V[vi, 0] - c0, V[vi, 1] - c1, V[vi, 2] - c2
        d0, d1, d2 = V[vo, 0] - V[vi, 0], V[vo, 1] - V[vi, 1], V[vo, 2] - V[vi, 2]
        A = d0 * d0 + d1 * d1 + d2 * d2
        B = 2.0 * (p00 * d0 + p01 * d1 + p02 * d2)
        C = (p00 * p00 + p01 * p01 + p02 * p02) - r2
        t = (-B + np.sqrt(max(B * B - 4 * A * C, 0.0))) / (2 * A)
        t = min(max(t, 0.0), 1.0)
        X[i, 0] = V[vi, 0] + t * d0
        X[i, 1] = V[vi, 1] + t * d1
        X[i, 2] = V[vi, 2] + t * d2
    # links: faces with two crossing sides (in face order), as local crossing-edge indices
    l0 = np.empty(nf, np.int64)
    l1 = np.empty(nf, np.int64)
    nl_ = 0
    for f in faces:
        k = 0
        e0 = -1
        e1 = -1
        for s in range(3):
            e = FE[f, s]
            if (comp[E[e, 0]] == best) != (comp[E[e, 1]] == best):
                if k == 0:
                    e0 = e
                else:
                    e1 = e
                k += 1
        if k == 2:
            l0[nl_] = np.searchsorted(ce, e0)
            l1[nl_] = np.searchsorted(ce, e1)
            nl_ += 1
    # reset the component marks
    for i in range(nq):
        comp[queue[i]] = -1
    # loops = connected components of the link graph, labelled in crossing-edge order
    deg = np.zeros(q + 1, np.int64)
    for i in range(nl_):
        deg[l0[i] + 1] += 1
        deg[l1[i] + 1] += 1
    for i in range(q):
        deg[i + 1] += deg[i]
    nb = np.empty(2 * nl_, np.int64)
    fill = deg[:q].copy()
    for i in range(nl_):
        nb[fill[l0[i]]] = l1[i]
        fill[l0[i]] += 1
        nb[fill[l1[i]]] = l0[i]
        fill[l1[i]] += 1
    lab = np.full(q, -1, np.int64)
    nloops = 0
    stack = np.empty(q, np.int64)
    for s0 in range(q):
        if lab[s0] >= 0:
            continue
        lab[s0] = nloops
        top = 1
        stack[0] = s0
        while top > 0:
            top -= 1
            u = stack[top]
            for j in range(deg[u], deg[u + 1]):
                w = nb[j]
                if lab[w] < 0:
                    lab[w] = nloops
                    stack[top] = w
                    top += 1
        nloops += 1
    L = np.zeros(nloops)
    W = np.zeros((nloops, 3))
    for i in range(nl_):
        i0, i1 = l0[i], l1[i]
        dx, dy, dz = X[i0, 0] - X[i1, 0], X[i0, 1] - X[i1, 1], X[i0, 2] - X[i1, 2]
        sl = np.sqrt(dx * dx + dy * dy + dz * dz)
        k = lab[i0]
        L[k] += sl
        for j in range(3):
            W[k, j] += sl * (0.5 * (X[i0, j] + X[i1, j]))
    # kept loops, longest first (stable), their barycentres and vertices
    keep = np.empty(nloops, np.int64)
    nk = 0
    for k in range(nloops):
        if L[k] >= min_len:
            j = nk
            while j > 0 and L[keep[j - 1]] < L[k]:
                keep[j] = keep[j - 1]
                j -= 1
            keep[j] = k
            nk += 1
    lengths = np.empty(nk)
    cen = np.zeros((nk, 3))
    size = np.zeros(nloops, np.int64)
    for i in range(q):
        size[lab[i]] += 2
    lv_ptr = np.zeros(nk + 1, np.int64)
    for i in range(nk):
        k = keep[i]
        lengths[i] = L[k]
        if L[k] > 0:
            for j in range(3):
                cen[i, j] = W[k, j] / L[k]
        lv_ptr[i + 1] = lv_ptr[i] + size[k]
    lv = np.empty(lv_ptr[nk], np.int64)
    pos = np.full(nloops, -1, np.int64)
    for i in range(nk):
        pos[keep[i]] = lv_ptr[i]
    half = size // 2
    for i in range(q):
        k = lab[i]
        if pos[k] >= 0:
            lv[pos[k]] = pin[i]
            lv[pos[k] + half[k]] = pout[i]
            pos[k] += 1
    return 1, piece, lengths, cen, lv, lv_ptr


@njit(cache=True, nogil=True)
def label_components(adj_ptr, adj_nbr, mask):
    """Connected components of the vertices in ``mask`` (edges with both ends in it).

    Returns ``(n,)`` labels, -1 outside the mask; components are numbered in the
    order of their smallest vertex (as ``scipy.sparse.csgraph`` numbers them).
    """
    n = mask.size
    lab = np.full(n, -1, np.int64)
    stack = np.empty(n, np.int64)
    k = 0
    for s0 in range(n):
        if not mask[s0] or lab[s0] >= 0:
            continue
        lab[s0] = k
        top = 1
        stack[0] = s0
        while top > 0:
            top -= 1
            u = stack[top]
            for j in range(adj_ptr[u], adj_ptr[u + 1]):
                w = adj_nbr[j]
                if mask[w] and lab[w] < 0:
                    lab[w] = k
                    stack[top] = w
                    top += 1
        k += 1
    return lab


class CutMesh:
    """Topology shared by all sphere cuts (built once per mesh).

    Vertex -> (neighbour, edge) and vertex -> face incidences are CSR arrays
    (:func:`core.mesh.topology`), so that a cut is a bounded search from its anchor
    vertices over the piece of surface inside the sphere (:func:`cut`).
    ``vertex_mark`` is an all-False ``(n,)`` scratch mask for callers, who leave it
    all False.
    """

    def __init__(self, V, F):
        self.V = np.ascontiguousarray(V, dtype=np.float64)
        self.F = np.ascontiguousarray(F, dtype=np.int64)
        V, F = self.V, self.F
        n = V.shape[0]
        self.n = n
        (self.E, self.FE, self.efc, self.adj_ptr, self.adj_nbr, self.adj_eid, self.vf_ptr, self.vf_idx,
         self.ef_ptr, self.ef_idx) = topology(F, n)
        m = F.shape[0]
        # scratch buffers of the kernel (left reset after every use)
        self._comp = np.full(n, -1, np.int64)
        self._queue = np.zeros(n, np.int64)
        self._fmark = np.zeros(m, np.bool_)
        self.vertex_mark = np.zeros(n, np.bool_)
        self._cbuf = np.zeros(self.adj_nbr.size, np.int64)


@dataclass(frozen=True)
class Cut:
    """The piece of surface inside a sphere that contains given anchor vertices.

    Attributes
    ----------
    piece : (k,) int64
        Vertices of the piece (inside the sphere, connected through inside edges).
    lengths : (l,) float
        Boundary loop lengths, descending (loops shorter than the noise bound dropped).
    centroids : (l, 3) float
        Length-weighted barycentres of those loops.
    loop_vertices : tuple of (q,) int64
        For each loop, the vertices of its crossing edges (both ends).
    """

    piece: np.ndarray
    lengths: np.ndarray
    centroids: np.ndarray
    loop_vertices: tuple


def cut(M, c, r, anchors, min_len):
    """The sphere cut S(c, r) of the mesh ``M`` (see :class:`Cut`).

    Parameters
    ----------
    M : CutMesh
        The mesh and its incidences (its scratch buffers are used and left reset).
    c : (3,) float
        Centre.
    r : float
        Radius.
    anchors : (a,) int
        The piece of the surface inside the sphere holding most of these is kept.
    min_len : float
        Loops shorter than this are dropped.

    Returns
    -------
    Cut or None
        None when no anchor lies inside the sphere.
    """
    anchors = np.asarray(anchors, dtype=np.int64)
    status, piece, lengths, cen, lv, ptr = _cut_kernel(
        M.V, M.E, M.FE, M.adj_ptr, M.adj_nbr, M.adj_eid, M.vf_ptr, M.vf_idx,
        np.asarray(c, np.float64), float(r), anchors, float(min_len), M._comp, M._queue, M._cbuf, M._fmark)
    if status == 0:
        return None
    return Cut(piece, lengths, cen, tuple(lv[ptr[i]:ptr[i + 1]] for i in range(lengths.size)))


def sphere_cut(V, F, centre, radius, anchors, min_loop_length=0.0):
    """Intersect the mesh with a sphere at an arbitrary centre (Plumber's primitive).

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
    centre : (3,) float
    radius : float
    anchors : (a,) int
        Vertices that identify the piece wanted: the connected piece of the
        surface inside the sphere holding most of them is kept.
    min_loop_length : float
        Loops shorter than this are dropped.

    Returns
    -------
    Cut or None
        None when no anchor lies inside the sphere.
    """
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64)
    return cut(CutMesh(V, F), np.asarray(centre, np.float64), float(radius), anchors, min_loop_length)
