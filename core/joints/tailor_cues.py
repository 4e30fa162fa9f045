"""Limb region: the paper's Tailor cues (section 4.2).

Centroids of uniform Blend/Dip regions on a limb at every scale, filtered across
scales, clustered along the limb by an exact one-dimensional K-means.
"""
import numpy as np

from ..errors import SkelexError
from ..mesh import face_regions
from .types import Cand


def limb_candidates(V, F, tr_labels, feature_labels, region_mask, poly, radius, p):
    """Centroids of uniform Blend/Dip regions on a limb, at every scale (section 4.2).

    Returns ``cand (c, 4)`` rows ``(t, scale, faces, track_std)`` and positions ``(c, 3)``.
    """
    # only the faces of the region can be uniform-label faces of the region
    F = F[region_mask[F].all(axis=1)]
    bary = V[F].mean(axis=1)
    face_t = poly.project(bary)[0] if len(F) else np.zeros(0)
    rows, pos = [], []
    nf = len(F)
    combos = [(k, lab) for k in range(tr_labels.shape[1]) for lab in feature_labels]
    if nf and combos:
        # the connected regions (faces sharing a vertex) of uniform-label faces of
        # every (scale, label), numbered combo by combo in order of their first face
        lab_f = tr_labels[F]                                    # (nf, 3 corners, scales)
        good = np.stack([(lab_f[:, :, k] == lab).all(axis=1) for k, lab in combos], 0)   # (c, nf)
        ci, fi_ = np.nonzero(good)
        region = face_regions(np.ascontiguousarray(F, dtype=np.int64), good, len(V))
        nreg = int(region.max()) + 1 if region.size else 0
        if nreg:
            cnt = np.bincount(region, minlength=nreg)
            cen = np.stack([np.bincount(region, weights=bary[fi_, j], minlength=nreg) for j in range(3)], 1)
            cen /= np.maximum(cnt, 1)[:, None]
            # a joint zone is localised along the limb: regions spreading along the
            # tube (small scales label whole limbs Blend) carry no position
            tf = face_t[fi_]
            m1 = np.bincount(region, weights=tf, minlength=nreg) / np.maximum(cnt, 1)
            m2 = np.bincount(region, weights=tf ** 2, minlength=nreg) / np.maximum(cnt, 1)
            spread = np.sqrt(np.maximum(m2 - m1 ** 2, 0.0))
            reg_combo = np.zeros(nreg, int)
            reg_combo[region] = ci
            for r in np.flatnonzero((cnt >= p.min_region_faces) & (spread <= p.max_region_spread * radius)):
                rows.append((combos[reg_combo[r]][0], cnt[r]))
                pos.append(cen[r])
    if not rows:
        return np.zeros((0, 4)), np.zeros((0, 3))
    pos = np.array(pos)
    sc = np.array([r[0] for r in rows])
    sz = np.array([r[1] for r in rows], dtype=np.float64)
    t, _, _ = poly.project(pos)
    # position invariance: the track of a centroid = its nearest centroid at every
    # other scale (within track_radius limb radii); std of the track positions.
    R = p.track_radius * radius
    D = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    scales = np.unique(sc)
    W = np.zeros((len(pos), len(pos)))          # track membership (self + nearest per other scale)
    np.fill_diagonal(W, 1.0)
    rows_ = np.arange(len(pos))
    for k in scales:
        cols = np.flatnonzero(sc == k)
        j = cols[np.argmin(D[:, cols], axis=1)]
        ok = (sc != k) & (D[rows_, j] <= R)
        W[rows_[ok], j[ok]] = 1.0
    nsc = W.sum(1).astype(int)
    mean_ = (W @ pos) / nsc[:, None]
    sq = W @ (pos ** 2).sum(1) / nsc - (mean_ ** 2).sum(1)
    std = np.where(nsc >= 2, np.sqrt(np.maximum(sq, 0.0)), np.inf)
    keep = (nsc >= p.min_track_scales) & (std <= p.track_std * radius)
    cand = np.stack([t, sc, sz, std], axis=1)[keep]
    return cand, pos[keep]


def _stable_pair(cand, pos, idx):
    """The pair of centroids at different scales with the smallest displacement
    (section 4.2: "the most plausible couple of centroids"); returns
    (position (3,), displacement, number of scales in the cluster)."""
    if idx.size == 0:
        return None
    if idx.size == 1:
        return pos[idx[0]], np.inf, 1
    P = pos[idx]
    sc = cand[idx, 1]
    D = np.linalg.norm(P[:, None] - P[None], axis=2)
    D[sc[:, None] == sc[None, :]] = np.inf
    i, j = np.unravel_index(np.argmin(D), D.shape)
    if not np.isfinite(D[i, j]):
        return P.mean(0), np.inf, 1
    return 0.5 * (P[i] + P[j]), float(D[i, j]), int(np.unique(sc).size)


#: Largest number of values whose K-means costs are tabulated at once (memory ``n^2``).
KMEANS_MATRIX_MAX = 1500


def kmeans_1d(x, k):
    """Exact K-means of scalars: the partition of ``x (n,)`` into ``k`` clusters of least
    within-cluster sum of squares.

    In one dimension the clusters of an optimal partition are intervals of the sorted
    values, so dynamic programming over the split points finds the global optimum
    (``O(k n^2)``; a limb has a few dozen candidates).  Lloyd's iterations
    (scikit-learn's ``KMeans``) can stop at a local optimum, and cost far more.

    Parameters
    ----------
    x : (n,) float
    k : int
        ``1 <= k <= n``.

    Returns
    -------
    labels : (n,) int
        Cluster of each value, numbered by increasing value.
    inertia : float
        The within-cluster sum of squares of the partition.
    """
    x = np.asarray(x, dtype=np.float64).reshape(-1)
    n = x.size
    if not 1 <= k <= n:
        raise SkelexError(f"joints: K-means needs 1 <= k <= {n} values, got k = {k}.")
    order = np.argsort(x, kind="stable")
    xs = x[order] - x[order].mean()
    c1 = np.r_[0.0, np.cumsum(xs)]
    c2 = np.r_[0.0, np.cumsum(xs * xs)]
    idx = np.arange(n + 1)

    def cost(i, j):
        # sum of squares of the sorted values i .. j-1 about their mean (inf: empty)
        sse = (c2[j] - c2[i]) - (c1[j] - c1[i]) ** 2 / np.maximum(j - i, 1)
        return np.where(j > i, np.maximum(sse, 0.0), np.inf)

    # (n+1, n+1) costs at once for the usual few dozen values; a column at a time beyond
    C = cost(idx[:, None], idx[None, :]) if n <= KMEANS_MATRIX_MAX else None
    D = cost(0, idx)             # D[j]: best cost of the first j values in q clusters
    back = np.zeros((k, n + 1), dtype=np.int64)
    for q in range(1, k):
        if C is not None:
            T = D[:, None] + C    # last cluster = values i .. j-1
            back[q] = np.argmin(T, axis=0)
            D = T[back[q], idx]
        else:
            Dn = np.empty(n + 1)
            for j in range(n + 1):
                t = D + cost(idx, j)
                back[q, j] = int(np.argmin(t))
                Dn[j] = t[back[q, j]]
            D = Dn
    labels = np.empty(n, dtype=np.int64)
    end = n
    for q in range(k - 1, 0, -1):
        start = int(back[q, end])
        labels[order[start:end]] = q
        end = start
    labels[order[:end]] = 0
    return labels, float(D[n])


def _cluster_limb(limb, p, n_joints=2):  # noqa: C901
    """K-means (k = 2: elbow/wrist or knee/ankle) on the candidates' axis parameter;
    the stable pair of each cluster re-projected onto the axis (section 4.2)."""
    cand, pos = limb.candidates, limb.cand_pos
    out = []
    if len(cand) < n_joints:
        return out
    labels, _ = kmeans_1d(cand[:, 0], n_joints)
    for c in range(n_joints):
        idx = np.flatnonzero(labels == c)
        sp_ = _stable_pair(cand, pos, idx)
        if sp_ is None:
            continue
        q, disp, nsc = sp_
        tq, _, _ = limb.axis.project(q[None])
        out.append((float(tq[0]), disp, nsc, idx))
    out.sort(key=lambda o: o[0])
    return out


def tailor_mid_candidates(limb, prof, root_s, s_end, n_scales, p, mid_margin):
    """The paper's candidates (section 4.2): K-means with the known number of joints
    (k = 2: elbow + wrist, knee + ankle) on the stable Blend/Dip centroids of the
    limb, the most stable pair of centroids of each cluster re-projected on the limb
    centre line.  Finer partitions (k = 3, 4) add the "other clusters" the integrity
    check may choose from.  Returns knee/elbow candidates and end candidates."""
    mids, ends = [], []
    r_typ = float(np.median(prof.r))
    for k in range(2, p.tailor_kmax + 1):
        for t, disp, nsc, idx in _cluster_limb(limb, p, k):
            stab = float(np.exp(-min(disp, p.tailor_disp_cap * r_typ) / max(r_typ, 1e-6))
                         * min(1.0, nsc / max(p.tailor_full_scales[0], p.tailor_full_scales[1] * n_scales)))
            c = Cand(s=float(t), cue="tailor", strength=stab)
            if root_s + mid_margin * r_typ < t < s_end - mid_margin * r_typ:
                if not any(abs(q.s - t) < p.tailor_dedupe_radius * r_typ for q in mids):
                    mids.append(c)
            elif abs(t - s_end) < p.end_tolerance * r_typ:
                ends.append(c)
    return mids, ends


def tailor_region(V, masks, name, distal, poly, p):
    """Vertex mask ``(n,)`` of the limb ``name`` plus the first ``distal_margin`` of its
    ``distal`` part (hand, foot) along the limb's centre line ``poly``: the region whose
    uniform Tailor labels give the limb's candidates (the wrist / ankle zone included)."""
    dm = masks[distal]
    region = masks[name].copy()
    if dm.any() and masks[name].any():
        td = poly.project(V[dm])[0]
        ext = float(np.max(td)) - float(np.min(td))
        near = td <= float(np.min(td)) + p.distal_margin * ext
        region[np.flatnonzero(dm)[near]] = True
    return region
