"""Volumes of mesh parts closed up by fans over their boundary loops (paper section 4.1:
the shape graph's segments carry their volume)."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numba import njit
from scipy.sparse import csgraph

__all__ = ["closed_volume", "segment_volumes"]


@njit(cache=True, nogil=True)
def _boundary_sides(F, FE, fseg, ef_ptr, ef_idx):
    """Face sides ``a -> b`` (index ``j * m + f``) whose twin ``b -> a`` is not a side of
    a face of the same segment: the boundary half-edges of every segment."""
    m = F.shape[0]
    bnd = np.empty(3 * m, np.bool_)
    for j in range(3):
        for f in range(m):
            a, b = F[f, j], F[f, (j + 1) % 3]
            e = FE[f, j]
            s = fseg[f]
            found = False
            for t in range(ef_ptr[e], ef_ptr[e + 1]):
                g = ef_idx[t]
                if fseg[g] != s:
                    continue
                for jj in range(3):
                    if F[g, jj] == b and F[g, (jj + 1) % 3] == a:
                        found = True
            bnd[j * m + f] = not found
    return bnd


def closed_volume(V, F, face_mask):
    """Volume of a set of faces with every boundary loop closed by a fan to its centroid.

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
        Consistently oriented triangles.
    face_mask : (m,) bool
        The faces of the part.

    Returns
    -------
    float
        Absolute divergence-theorem volume of the closed-up part.
    """
    Fs = F[face_mask]
    if Fs.shape[0] == 0:
        return 0.0
    vol = np.einsum("ij,ij->i", V[Fs[:, 0]], np.cross(V[Fs[:, 1]], V[Fs[:, 2]])).sum()
    # directed half-edges; boundary = half-edges whose twin is not in the set
    h = np.concatenate([Fs[:, [0, 1]], Fs[:, [1, 2]], Fs[:, [2, 0]]])
    n = V.shape[0]
    key = h[:, 0] * n + h[:, 1]
    twin = h[:, 1] * n + h[:, 0]
    bnd = ~np.isin(twin, key)
    hb = h[bnd]
    if hb.size:
        G = sp.coo_matrix((np.ones(len(hb)), (hb[:, 0], hb[:, 1])), shape=(n, n))
        _, lab = csgraph.connected_components(G, directed=False)
        el = lab[hb[:, 0]]
        _, el = np.unique(el, return_inverse=True)
        w = np.linalg.norm(V[hb[:, 0]] - V[hb[:, 1]], axis=1) + 1e-30
        mid = 0.5 * (V[hb[:, 0]] + V[hb[:, 1]])
        cnt = np.bincount(el, weights=w)
        cen = np.stack([np.bincount(el, weights=w * mid[:, d]) for d in range(3)], 1) / cnt[:, None]
        # closing fan: triangle (b, a, centroid) for each boundary half-edge a->b
        P = cen[el]
        vol += np.einsum("ij,ij->i", V[hb[:, 1]], np.cross(V[hb[:, 0]], P)).sum()
    return abs(float(vol) / 6.0)


def segment_volumes(M, fseg, nseg):
    """:func:`closed_volume` of every segment at once.

    Parameters
    ----------
    M : core.sphere_cut.CutMesh
    fseg : (m,) int
        Segment of every face.
    nseg : int

    Returns
    -------
    (nseg,) float
        Volume of each segment's faces with its boundary loops closed by fans.
    """
    V, F = M.V, M.F
    n = np.int64(V.shape[0])
    tri = np.einsum("ij,ij->i", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]]))
    vol = np.bincount(fseg, weights=tri, minlength=nseg)
    h = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    hs = np.tile(fseg, 3).astype(np.int64)
    # boundary of a segment = its half-edges whose twin is not in the same segment
    bnd = _boundary_sides(F, M.FE, np.ascontiguousarray(fseg, dtype=np.int64), M.ef_ptr, M.ef_idx)
    hb, sb = h[bnd], hs[bnd]
    if hb.size:
        # loops = components of the boundary vertices of one segment
        nodes, inv = np.unique(np.concatenate([sb * n + hb[:, 0], sb * n + hb[:, 1]]), return_inverse=True)
        q = hb.shape[0]
        G = sp.coo_matrix((np.ones(q), (inv[:q], inv[q:])), shape=(nodes.size, nodes.size))
        _, lab = csgraph.connected_components(G, directed=False)
        el = lab[inv[:q]]
        w = np.linalg.norm(V[hb[:, 0]] - V[hb[:, 1]], axis=1) + 1e-30
        mid = 0.5 * (V[hb[:, 0]] + V[hb[:, 1]])
        nl = int(lab.max()) + 1
        cnt = np.bincount(el, weights=w, minlength=nl)
        cen = np.stack([np.bincount(el, weights=w * mid[:, d], minlength=nl) for d in range(3)], 1)
        cen = cen / np.maximum(cnt, 1e-300)[:, None]
        fan = np.einsum("ij,ij->i", V[hb[:, 1]], np.cross(V[hb[:, 0]], cen[el]))
        vol += np.bincount(sb, weights=fan, minlength=nseg)
    return np.abs(vol) / 6.0
