"""Geometry on triangle meshes and curves, shared by the annotation and the joints.

Polylines with an arc-length parameter, Catmull-Rom resampling, planar sections of a
mesh (local loops around stations, and parallel slices of a region), iso-line
profiles of a scalar field, one shortest-path distance (Dijkstra on a CSR graph),
and least-squares sphere fits.  ``V (n, 3) float`` vertices, ``F (m, 3) int`` faces.
The compiled kernels (numba) of these operations live here too.
"""
import numba as nb
import numpy as np
import scipy.sparse as sp

from .errors import SkelexError
from .mesh import iso_line_sums

__all__ = ["unit", "Polyline", "catmull_rom", "running_mean", "plane_sections", "sagittal_cut_depths",
           "iso_lines", "iso_centres", "geodesic_profile", "planar_profile", "dijkstra", "geodesic_distance",
           "sphere_fit"]


# --------------------------------------------------------------------------- #
# vectors and curves
# --------------------------------------------------------------------------- #

def unit(v):
    """``v (d,)`` scaled to length 1 (a zero vector is returned unchanged)."""
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


@nb.njit(cache=True, nogil=True)
def _project_on_segments(P, segs, A, dirs, seg_len, cum, extend):
    """Kernel of :meth:`Polyline.project`: each point ``P (m, 3)`` onto the nearest of
    its candidate segments ``segs (m, c)`` (first on ties); the end segments are lines
    beyond the ends with ``extend``.  Returns ``t (m,)``, ``Q (m, 3)``, ``d (m,)``."""
    m, c = segs.shape
    nseg = seg_len.shape[0]
    t = np.empty(m)
    Q = np.empty((m, 3))
    d = np.empty(m)
    for i in range(m):
        best = np.inf
        for j in range(c):
            g = segs[i, j]
            wx = P[i, 0] - A[g, 0]
            wy = P[i, 1] - A[g, 1]
            wz = P[i, 2] - A[g, 2]
            s = wx * dirs[g, 0] + wy * dirs[g, 1] + wz * dirs[g, 2]
            lo = -np.inf if (g == 0 and extend) else 0.0
            hi = np.inf if (g == nseg - 1 and extend) else seg_len[g]
            s = min(max(s, lo), hi)
            qx = A[g, 0] + s * dirs[g, 0]
            qy = A[g, 1] + s * dirs[g, 1]
            qz = A[g, 2] + s * dirs[g, 2]
            ex = P[i, 0] - qx
            ey = P[i, 1] - qy
            ez = P[i, 2] - qz
            dd = np.sqrt(ex * ex + ey * ey + ez * ez)
            if dd < best or j == 0:
                best = dd
                t[i] = cum[g] + s
                Q[i, 0] = qx
                Q[i, 1] = qy
                Q[i, 2] = qz
                d[i] = dd
    return t, Q, d


class Polyline:
    """An axis polyline with arc-length parameter, extended straight beyond its ends."""

    def __init__(self, A):
        A = np.asarray(A, dtype=np.float64)
        keep = np.r_[True, np.linalg.norm(np.diff(A, axis=0), axis=1) > 1e-9]
        A = A[keep]
        if len(A) < 2:
            raise SkelexError("joints: a tube axis needs at least two distinct points.")
        self.A = A
        seg = np.diff(A, axis=0)
        self.seg_len = np.linalg.norm(seg, axis=1)
        self.cum = np.r_[0.0, np.cumsum(self.seg_len)]
        self.length = float(self.cum[-1])
        self.dirs = seg / self.seg_len[:, None]

    def project(self, P, extend=True):
        """Arc-length parameter ``t (k,)``, nearest axis point ``(k, 3)``, distance ``(k,)``.

        With ``extend``, points beyond an end project on the end segment's line
        (``t < 0`` or ``t > length``).
        """
        from scipy.spatial import cKDTree

        P = np.ascontiguousarray(np.atleast_2d(np.asarray(P, dtype=np.float64)))
        nseg = len(self.seg_len)
        if not hasattr(self, "_tree"):
            self._tree = cKDTree(self.A)
        # candidate segments: the ones around the few nearest axis vertices
        kq = min(3, len(self.A))
        _, J = self._tree.query(P, k=kq)
        J = np.asarray(J).reshape(len(P), kq)
        segs = np.ascontiguousarray(np.clip(np.concatenate([J, J - 1], axis=1), 0, nseg - 1), dtype=np.int64)
        return _project_on_segments(P, segs, self.A, self.dirs, self.seg_len, self.cum, bool(extend))

    def point(self, t):
        """Axis point(s) at arc length ``t`` (extrapolated beyond the ends)."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        i = np.clip(np.searchsorted(self.cum, t, side="right") - 1, 0, len(self.seg_len) - 1)
        return self.A[i] + (t - self.cum[i])[:, None] * self.dirs[i]


def catmull_rom(P, n_out):
    """Centripetal-free (uniform) Catmull-Rom spline through ``P (m, d)``, resampled
    uniformly by arc length to ``n_out`` points ``(n_out, d)``."""
    P = np.asarray(P, dtype=np.float64)
    if len(P) < 2:
        return P.copy()
    ext = np.vstack([2 * P[0] - P[1], P, 2 * P[-1] - P[-2]])
    dense = []
    s = np.linspace(0.0, 1.0, 12, endpoint=False)[:, None]
    for i in range(1, len(ext) - 2):
        p0, p1, p2, p3 = ext[i - 1], ext[i], ext[i + 1], ext[i + 2]
        dense.append(0.5 * ((2 * p1) + (-p0 + p2) * s + (2 * p0 - 5 * p1 + 4 * p2 - p3) * s ** 2
                            + (-p0 + 3 * p1 - 3 * p2 + p3) * s ** 3))
    dense.append(P[-1:])
    D = np.vstack(dense)
    cl = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(D, axis=0), axis=1))]
    tt = np.linspace(0.0, cl[-1], n_out)
    return np.stack([np.interp(tt, cl, D[:, j]) for j in range(D.shape[1])], axis=1)


def running_mean(X, w):
    """Mean over the window ``[i - w, i + w]`` (truncated at the ends) of ``X (k, d)``."""
    X = np.asarray(X, dtype=np.float64)
    n = len(X)
    c = np.vstack([np.zeros((1,) + X.shape[1:]), np.cumsum(X, axis=0)])
    i = np.arange(n)
    a, b = np.maximum(i - w, 0), np.minimum(i + w + 1, n)
    return (c[b] - c[a]) / (b - a).reshape((-1,) + (1,) * (X.ndim - 1))

# --------------------------------------------------------------------------- #
# planar sections
# --------------------------------------------------------------------------- #

@nb.njit(cache=True, nogil=True)
def _section_segments(X, P, T, rmax, mid, L, st):
    """Kernel of :func:`plane_sections`: the segments cut from the faces ``X (f, 3, 3)``
    by the planes through ``P (k, 3)`` of unit normals ``T (k, 3)``, face by face and,
    within a face, station by station.  A face is tried at a station when its barycentre
    is within a face size of the plane and within ``rmax[station] + 2 cm`` of the
    station; a segment is kept when the plane crosses exactly two of its sides and the
    segment's middle is within ``rmax`` of the station.  Returns the number of segments;
    the first ``len(L)`` of them are written: their middles (relative to the station)
    ``mid (s, 3)``, lengths ``L (s,)`` and stations ``st (s,)``."""
    f = X.shape[0]
    k = P.shape[0]
    pt = np.empty(k)
    for j in range(k):
        pt[j] = P[j, 0] * T[j, 0] + P[j, 1] * T[j, 1] + P[j, 2] * T[j, 2]
    q = np.empty((3, 3))
    dd = np.empty(3)
    ends = np.empty((2, 3))
    n = 0
    cap = L.shape[0]
    for i in range(f):
        bx = (X[i, 0, 0] + X[i, 1, 0] + X[i, 2, 0]) / 3.0
        by = (X[i, 0, 1] + X[i, 1, 1] + X[i, 2, 1]) / 3.0
        bz = (X[i, 0, 2] + X[i, 1, 2] + X[i, 2, 2]) / 3.0
        reach = 0.0
        for c in range(3):
            ex = X[i, c, 0] - bx
            ey = X[i, c, 1] - by
            ez = X[i, c, 2] - bz
            reach = max(reach, np.sqrt(ex * ex + ey * ey + ez * ez))
        for j in range(k):
            if abs(bx * T[j, 0] + by * T[j, 1] + bz * T[j, 2] - pt[j]) > reach:
                continue
            gx = bx - P[j, 0]
            gy = by - P[j, 1]
            gz = bz - P[j, 2]
            lim = rmax[j] + 0.02
            if not gx * gx + gy * gy + gz * gz < lim * lim:
                continue
            for c in range(3):
                q[c, 0] = X[i, c, 0] - P[j, 0]
                q[c, 1] = X[i, c, 1] - P[j, 1]
                q[c, 2] = X[i, c, 2] - P[j, 2]
                dd[c] = q[c, 0] * T[j, 0] + q[c, 1] * T[j, 1] + q[c, 2] * T[j, 2]
            ne = 0
            for c in range(3):  # sides (0, 1), (1, 2), (2, 0)
                c1 = (c + 1) % 3
                if dd[c] * dd[c1] < 0:
                    if ne < 2:
                        u = dd[c] / (dd[c] - dd[c1])
                        for a in range(3):
                            ends[ne, a] = q[c, a] + u * (q[c1, a] - q[c, a])
                    ne += 1
            if ne != 2:
                continue
            mx = (ends[0, 0] + ends[1, 0]) / 2.0
            my = (ends[0, 1] + ends[1, 1]) / 2.0
            mz = (ends[0, 2] + ends[1, 2]) / 2.0
            if not np.sqrt(mx * mx + my * my + mz * mz) < rmax[j]:
                continue
            if n < cap:
                mid[n, 0] = mx
                mid[n, 1] = my
                mid[n, 2] = mz
                lx = ends[1, 0] - ends[0, 0]
                ly = ends[1, 1] - ends[0, 1]
                lz = ends[1, 2] - ends[0, 2]
                L[n] = np.sqrt(lx * lx + ly * ly + lz * lz)
                st[n] = j
            n += 1
    return n


def plane_sections(V, F, fmask, P, T, rmax):
    """Planar sections of the faces ``fmask`` perpendicular to ``T`` at ``P``.

    Only intersection segments within ``rmax`` of the station are kept (the loop
    around the limb, not the neighbouring limb or trunk).  Returns centres
    ``(k, 3)`` (NaN where no section), perimeters ``(k,)`` and mean radii ``(k,)``.
    The segments come from a compiled kernel (:func:`_section_segments`).
    """
    k = len(P)
    cen = np.full((k, 3), np.nan)
    per = np.zeros(k)
    rad = np.zeros(k)
    Fi = F[fmask]
    if len(Fi) == 0 or k == 0:
        return cen, per, rad
    X = np.ascontiguousarray(V[Fi], dtype=np.float64)   # (f, 3 corners, 3)
    P = np.ascontiguousarray(P, dtype=np.float64)
    T = np.ascontiguousarray(T, dtype=np.float64)
    rmax = np.ascontiguousarray(np.broadcast_to(np.asarray(rmax, dtype=np.float64), (k,)))
    # room for a few segments per face (a face is cut by the few stations within its
    # size); the kernel runs again only if they were more
    cap = 4 * len(Fi)
    while True:
        mid, L, st = np.empty((cap, 3)), np.empty(cap), np.empty(cap, np.int64)
        n = _section_segments(X, P, T, rmax, mid, L, st)
        if n <= cap:
            break
        cap = n
    if n == 0:
        return cen, per, rad
    mid, L, st = mid[:n], L[:n], st[:n]
    n_seg = np.bincount(st, minlength=k)
    Ls = np.bincount(st, weights=L, minlength=k)
    good = (n_seg >= 4) & (Ls > 0)
    c0 = np.stack([np.bincount(st, weights=L * mid[:, j], minlength=k) for j in range(3)], 1)
    c0[good] /= Ls[good, None]
    dmid = np.linalg.norm(mid - c0[st], axis=1)
    rad_all = np.bincount(st, weights=dmid, minlength=k) / np.maximum(n_seg, 1)
    cen[good] = P[good] + c0[good]
    per[good] = Ls[good]
    rad[good] = rad_all[good]
    return cen, per, rad


@nb.njit(cache=True, nogil=True)
def sagittal_cut_depths(T, xc, y_bot, y_top, yq, zbest):
    """Kernel of :func:`_back_profile`: each face of ``T (f, 3, 3)`` cut by a plane
    ``x = xc[p]`` on two of its sides gives a segment in the (y, z) plane (its crossing
    sides in side order); at every height of ``yq (nb,)`` the segment spans, its depth
    lowers ``zbest (nb,)`` (changed in place)."""
    nb_ = yq.shape[0]
    ey = np.empty(2)
    ez = np.empty(2)
    for pi in range(xc.shape[0]):
        x = xc[pi]
        for i in range(T.shape[0]):
            ne = 0
            for c in range(3):
                c1 = (c + 1) % 3
                da = T[i, c, 0] - x
                db = T[i, c1, 0] - x
                if da * db < 0:
                    if ne < 2:
                        u = da / (da - db)
                        ey[ne] = T[i, c, 1] + u * (T[i, c1, 1] - T[i, c, 1])
                        ez[ne] = T[i, c, 2] + u * (T[i, c1, 2] - T[i, c, 2])
                    ne += 1
            if ne != 2:
                continue
            y0, y1 = ey[0], ey[1]
            lo, hi = min(y0, y1), max(y0, y1)
            i0 = np.int64(np.ceil((lo - y_bot) / (y_top - y_bot) * nb_ - 0.5))
            i1 = np.int64(np.floor((hi - y_bot) / (y_top - y_bot) * nb_ - 0.5))
            i0 = min(max(i0, 0), nb_)
            i1 = min(max(i1, -1), nb_ - 1)
            for q in range(i0, i1 + 1):
                t = (yq[q] - y0) / ((y1 - y0) if y1 != y0 else 1.0)
                zq = ez[0] + t * (ez[1] - ez[0])
                if zq < zbest[q]:
                    zbest[q] = zq


def planar_profile(V, F, mask, origin, u, h_lo, h_hi, step):
    """Slices of the faces inside ``mask`` by the planes ``(x - origin) . u = h``.

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
    mask : (n,) bool
        Vertices of the region sliced (faces with all three corners inside).
    origin : (3,) float
    u : (3,) float
        Unit normal of the planes.
    h_lo, h_hi : float
        Range of the plane offsets.
    step : float

    Returns
    -------
    levels : (K,) float
        Plane offsets ``h``.
    lengths : (K,) float
        Slice length per plane (restricted to the region).
    centroids : (K, 3) float
    h : (n,) float
        Offset of every vertex.
    """
    h = np.einsum("ij,j->i", V - origin, u)  # no BLAS call (its idle threads spin on a shared machine)
    Fm = F[mask[F].all(1)]
    lev, L, C = geodesic_profile(V, Fm, h - h_lo, step, max(h_hi - h_lo, step))
    return lev + h_lo, L, C, h

# --------------------------------------------------------------------------- #
# iso-line profiles
# --------------------------------------------------------------------------- #

def iso_lines(V, F, dist, step, K):
    """Length and length-weighted barycentre of the iso-lines ``dist = k * step``.

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
    dist : (n,) float
        A scalar field on the vertices, linear on faces.
    step : float
        Level spacing.
    K : int
        Number of levels (k = 1 .. K).

    Returns
    -------
    lengths : (K,) float
    centroids : (K, 3) float
        NaN where a level has no iso-line.
    """
    lengths, cen = iso_line_sums(np.ascontiguousarray(V, dtype=np.float64), np.ascontiguousarray(F, dtype=np.int64),
                                 np.ascontiguousarray(dist, dtype=np.float64), float(step), K)
    with np.errstate(invalid="ignore", divide="ignore"):
        cen = cen / lengths[:, None]
    return lengths, cen


def iso_centres(V, F, dist, step):
    """Barycentres ``(k, 3)`` and lengths ``(k,)`` of the non-empty iso-lines ``dist = j * step``
    up to the largest finite ``dist`` (levels without an iso-line left out)."""
    fin = np.isfinite(dist)
    K = max(int(dist[fin].max() / step), 1)
    lengths, cen = iso_lines(V, F, dist, step, K)
    ok = np.isfinite(cen).all(1) & (lengths > 0)
    return cen[ok], lengths[ok]


def geodesic_profile(V, F, dist, step, d_max):
    """Length and barycentre of the iso-lines ``dist = k * step`` (k = 1 .. K).

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
    dist : (n,) float
        A scalar field on the vertices (geodesic distance from a tip), linear on faces.
    step : float
        Level spacing.
    d_max : float
        Largest level.

    Returns
    -------
    levels : (K,) float
    lengths : (K,) float
        Total iso-line length per level.
    centroids : (K, 3) float
        Length-weighted iso-line barycentres (NaN where a level has no iso-line).
    """
    K = max(int(d_max / step), 1)
    levels = step * np.arange(1, K + 1)
    lengths, cen = iso_lines(V, F, dist, step, K)
    return levels, lengths, cen

# --------------------------------------------------------------------------- #
# shortest paths
# --------------------------------------------------------------------------- #

@nb.njit(cache=True, nogil=True)
def dijkstra(ptr, nbr, wt, sources):
    """Multi-source Dijkstra with a binary heap (lazy deletion) on the CSR graph ``ptr (n+1,)``,
    ``nbr (k,)``, ``wt (k,)`` (non-negative); returns the distance ``(n,) float`` of every
    vertex from the nearest of ``sources (s,) int64`` (inf if unreached)."""
    n = ptr.size - 1
    dist = np.full(n, np.inf)
    done = np.zeros(n, np.bool_)
    cap = sources.size + nbr.size + 1
    hk = np.empty(cap)
    hv = np.empty(cap, np.int64)
    size = 0
    for s in sources:
        if dist[s] > 0.0:
            dist[s] = 0.0
            # push (0, s)
            i = size
            size += 1
            while i > 0:
                par = (i - 1) // 2
                if hk[par] <= 0.0:
                    break
                hk[i], hv[i] = hk[par], hv[par]
                i = par
            hk[i], hv[i] = 0.0, s
    while size > 0:
        d, u = hk[0], hv[0]
        size -= 1
        # pop: sift the last item down from the root
        if size > 0:
            kk, vv = hk[size], hv[size]
            i = 0
            while True:
                ch = 2 * i + 1
                if ch >= size:
                    break
                if ch + 1 < size and hk[ch + 1] < hk[ch]:
                    ch += 1
                if hk[ch] >= kk:
                    break
                hk[i], hv[i] = hk[ch], hv[ch]
                i = ch
            hk[i], hv[i] = kk, vv
        if done[u]:
            continue
        done[u] = True
        for j in range(ptr[u], ptr[u + 1]):
            w = nbr[j]
            nd = d + wt[j]
            if nd < dist[w]:
                dist[w] = nd
                i = size
                size += 1
                while i > 0:
                    par = (i - 1) // 2
                    if hk[par] <= nd:
                        break
                    hk[i], hv[i] = hk[par], hv[par]
                    i = par
                hk[i], hv[i] = nd, w
    return dist


def geodesic_distance(V, E, within, sources):
    """Shortest edge-path distance within a vertex subset from the nearest source.

    Parameters
    ----------
    V : (n, 3) float
    E : (e, 2) int
        The mesh's unique edges (:func:`core.mesh.edge_topology`).
    within : (n,) bool
        The vertices paths may use; edges with both ends inside are the graph.
    sources : (s,) int
        Source vertices.

    Returns
    -------
    (n,) float
        Distance from the nearest source; inf outside ``within`` or where unreached.
    """
    Ek = E[within[E[:, 0]] & within[E[:, 1]]]
    w = np.linalg.norm(V[Ek[:, 0]] - V[Ek[:, 1]], axis=1)
    G = sp.csr_matrix((np.r_[w, w], (np.r_[Ek[:, 0], Ek[:, 1]], np.r_[Ek[:, 1], Ek[:, 0]])),
                      shape=(len(V), len(V)))
    dist = dijkstra(G.indptr.astype(np.int64), G.indices.astype(np.int64), G.data.astype(np.float64),
                    np.atleast_1d(np.asarray(sources, dtype=np.int64)))
    dist[~within] = np.inf
    return dist


# --------------------------------------------------------------------------- #
# fits
# --------------------------------------------------------------------------- #

def sphere_fit(P):
    """Least-squares sphere through ``P`` (m, 3): returns ``(centre (3,), radius)``."""
    A = np.c_[2.0 * P, np.ones(len(P))]
    x = np.linalg.lstsq(A, (P ** 2).sum(1), rcond=None)[0]
    c = x[:3]
    return c, float(np.sqrt(max(x[3] + c @ c, 0.0)))
