"""Knowledge-based joint location (paper section 4.2, NOTES.md sections 3 and 5).

The contribution of Dellas et al.: joints are found where the multi-scale
Tailor analysis marks *curvature variation zones* on each annotated body part,
and anatomical knowledge turns those zones into H-ANIM joints.

* **Limbs** (arms, legs): saddle-like (Blend) and concave (Dip) regions mark the
  places where a limb bends or changes section: elbow and wrist, knee and ankle.
  Their centroids are collected at every scale, filtered by their position
  invariance across scales (standard deviation of the centroid's track), split
  into the known number of joints by K-means, and in each cluster the pair of
  centroids with the smallest displacement between scales gives the joint,
  re-projected onto the tube axis (the limb's control skeleton runs on its
  centre line).
* **Spine**: the spine is *not* the torso centre line; the back is analysed
  instead.  Dip features on the back give the spine's main direction, the back
  surface points along it are resampled by a 2D Catmull-Rom spline in
  (height, depth), and the spline's extrema, in three ranges split by the depth
  deviation, give the shoulder height, the lumbar minimum and the basin
  (pelvis) height.  Spine joints are placed inside the trunk below the back.
* **Hips and shoulders**: the centre of the limb section cut at the basin and
  shoulder heights, linked to the nearest limb joints.
* **Tips and neck**: extremal points of the hand, foot and head caps; the skull
  base from the neck/head junction re-projected onto the neck tube axis.
* **Integrity**: symmetric limbs are compared and the lower/upper segment
  ratios are checked against the control-skeleton proportions (0.95 legs,
  0.90 arms); an implausible detection is replaced by the most plausible other
  candidate, and the correction is recorded.

All geometry is on the analysis mesh in the canonical frame (metres, +Y up,
+Z front, +X the body's own left).
"""
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from .errors import SkelexError
from .mesh import vertex_normals

# Tailor label codes (core/tailor.py; paper Table 1), repeated here so that this
# module only depends on the TailorResult arrays.
_DIP, _BLEND = 3, 4

PART_NAMES = ("trunk", "head", "neck", "l_arm", "r_arm", "l_hand", "r_hand",
              "l_leg", "r_leg", "l_foot", "r_foot")


@dataclass(frozen=True)
class JointParams:
    """Parameters of joint location (paper section 4.2; NOTES.md sections 3 and 5)."""

    feature_labels: tuple = (_BLEND, _DIP)
    """Tailor labels whose uniform regions are joint candidates (section 4.2: "regions
    whose vertices have a uniform label of type blends or dips")."""

    distal_margin: float = 0.35
    """Fraction of the hand/foot extent (along the limb) added beyond the limb tube,
    so the wrist/ankle evidence at the junction is included (reconstructed)."""

    min_region_faces: int = 2
    """Regions of fewer faces are noise (reconstructed)."""

    track_radius: float = 1.5
    """A centroid's track across scales is its nearest centroid at every other scale
    within this many limb radii (section 4.2, "position invariance")."""

    track_std: float = 0.8
    """Centroids whose track has a standard deviation above this many limb radii are
    dropped (section 4.2: "we filter across all the scales according to the standard
    deviation")."""

    max_region_spread: float = 1.0
    """Regions whose faces spread along the axis by more than this many limb radii
    (standard deviation) are not localised joint zones (reconstructed)."""

    min_track_scales: int = 2
    """A candidate must be seen at this many scales at least."""

    kmeans_seed: int = 0
    """K-means seed (deterministic; section 4.2 "a K-mean algorithm")."""

    kmeans_n_init: int = 10

    leg_ratio: float = 0.95
    """Control-skeleton lower/upper leg ratio (section 4.2 integrity check; NOTES 5)."""

    arm_ratio: float = 0.90
    """Control-skeleton lower/upper arm ratio (section 4.2 integrity check; NOTES 5)."""

    ratio_tolerance: float = 0.22
    """A limb whose |log(ratio / expected)| exceeds this is implausible (the crural and
    brachial indices vary by about 1% s.d.; the control-skeleton ratios are less exact,
    and poses shorten projected segments; reconstructed)."""

    end_tolerance: float = 2.0
    """The wrist/ankle lies within this many limb radii of the end of the limb tube
    (where the hand/foot cap begins; reconstructed)."""

    stability_weight: float = 0.3
    """Weight of the candidates' instability (pair displacement in limb radii, and
    1 / number of scales) against the proportion terms (reconstructed)."""

    symmetry_tolerance: float = 0.12
    """Left and right segment lengths may differ by this fraction before the less
    plausible side is re-chosen (section 4.2: "the first resulting skeleton is not
    necessarily symmetric")."""

    spine_band: float = 0.25
    """Half-width of the back strip searched for the spine, as a fraction of the trunk
    half-width (section 4.2: the nearest mesh points to the spine's main axis)."""

    hip_probe: float = 0.5
    """The leg section for the hip's lateral position is cut this many leg radii
    below the crotch (the leg tube section nearest the trunk; reconstructed)."""

    spine_samples: int = 120
    """Catmull-Rom resampling density of the back profile (section 4.2)."""

    spine_depth: float = 0.30
    """Spine joints lie this fraction of the trunk depth in front of the back surface
    (the control spine runs inside the torso, a few cm in front of the vertebrae;
    bodies README)."""

    vc4_fraction: float = 0.5
    """vc4 (4th cervical vertebra) along the neck from vt1 to the skull base: the middle
    of the seven cervical vertebrae (anatomy)."""


@dataclass(frozen=True)
class Joint:
    """One detected joint or site.

    Attributes
    ----------
    position : (3,) float
        Canonical metres.
    confidence : float
        0..1, from the stability and consistency of the evidence.
    kind : str
        'joint' (inside the body) or 'site' (on the skin).
    source : str
        The rule that produced it (for reports).
    corrections : tuple of str
        Integrity corrections applied to it.
    """

    position: np.ndarray
    confidence: float
    kind: str = "joint"
    source: str = ""
    corrections: tuple = ()


@dataclass(frozen=True)
class JointSet:
    """All joints found on one body.

    Attributes
    ----------
    joints : dict of str to Joint
        H-Anim 2.0 names.
    warnings : tuple of str
    """

    joints: dict
    warnings: tuple = field(default_factory=tuple)

    def positions(self, names=None):
        """``(k, 3)`` positions of ``names`` (default: all, in dict order)."""
        names = list(self.joints) if names is None else names
        return np.array([self.joints[n].position for n in names], dtype=np.float64)


# --------------------------------------------------------------------------- #
# geometry helpers
# --------------------------------------------------------------------------- #

def _unit(v):
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


class _Polyline:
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
        P = np.atleast_2d(np.asarray(P, dtype=np.float64))
        best_d = np.full(len(P), np.inf)
        best_t = np.zeros(len(P))
        best_q = np.zeros_like(P)
        nseg = len(self.seg_len)
        for i in range(nseg):
            a, u, L = self.A[i], self.dirs[i], self.seg_len[i]
            s = (P - a) @ u
            lo = -np.inf if (extend and i == 0) else 0.0
            hi = np.inf if (extend and i == nseg - 1) else L
            s = np.clip(s, lo, hi)
            Q = a + s[:, None] * u
            d = np.linalg.norm(P - Q, axis=1)
            better = d < best_d
            best_d[better] = d[better]
            best_t[better] = self.cum[i] + s[better]
            best_q[better] = Q[better]
        return best_t, best_q, best_d

    def point(self, t):
        """Axis point(s) at arc length ``t`` (extrapolated beyond the ends)."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        i = np.clip(np.searchsorted(self.cum, t, side="right") - 1, 0, len(self.seg_len) - 1)
        return self.A[i] + (t - self.cum[i])[:, None] * self.dirs[i]


def _face_regions(F, good):
    """Connected regions of faces whose three corners are all ``good``.

    Returns
    -------
    faces : (q,) int
        Indices of the qualifying faces.
    region : (q,) int
        Region id per qualifying face (0..r-1).
    """
    fmask = good[F].all(axis=1)
    fi = np.flatnonzero(fmask)
    if fi.size == 0:
        return fi, fi
    sub = F[fi]
    n = len(good)
    rows = np.repeat(np.arange(fi.size), 3)
    inc = sp.csr_matrix((np.ones(rows.size), (rows, sub.ravel())), shape=(fi.size, n))
    adj = inc @ inc.T
    _, region = csgraph.connected_components(adj, directed=False)
    return fi, region


def _catmull_rom(P, n_out):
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


# --------------------------------------------------------------------------- #
# limbs
# --------------------------------------------------------------------------- #

@dataclass
class _Limb:
    name: str            # 'l_arm', ...
    side: str            # 'l' / 'r'
    kind: str            # 'arm' / 'leg'
    axis: _Polyline
    radius: float        # typical tube radius, metres
    candidates: np.ndarray   # (c, 4): t, scale index, region size, stability (track std)
    cand_pos: np.ndarray     # (c, 3) centroid positions
    joints: dict = field(default_factory=dict)   # 'mid'/'end' -> (t, confidence, source)


def _limb_radius(ann, part, V, verts, poly):
    secs = ann.sections.get(part) if getattr(ann, "sections", None) else None
    if secs is not None and len(secs) and np.all(np.isfinite(secs)) and np.median(secs) > 0:
        return float(np.median(secs) / (2 * np.pi))
    _, _, d = poly.project(V[verts])
    return float(np.median(d)) if d.size else 0.03


def _limb_candidates(V, F, tr_labels, feature_labels, region_mask, poly, radius, p):
    """Centroids of uniform Blend/Dip regions on a limb, at every scale (section 4.2).

    Returns ``cand (c, 4)`` rows ``(t, scale, faces, track_std)`` and positions ``(c, 3)``.
    """
    bary = V[F].mean(axis=1)
    face_t = np.zeros(len(F))
    inreg = region_mask[F].any(axis=1)
    face_t[inreg] = poly.project(bary[inreg])[0]
    rows, pos = [], []
    for k in range(tr_labels.shape[1]):
        for lab in feature_labels:
            good = region_mask & (tr_labels[:, k] == lab)
            fi, region = _face_regions(F, good)
            if fi.size == 0:
                continue
            nreg = region.max() + 1
            cnt = np.bincount(region, minlength=nreg)
            cen = np.stack([np.bincount(region, weights=bary[fi, j], minlength=nreg) for j in range(3)], 1)
            cen /= np.maximum(cnt, 1)[:, None]
            # a joint zone is localised along the limb: regions spreading along the
            # tube (small scales label whole limbs Blend) carry no position
            tf = face_t[fi]
            m1 = np.bincount(region, weights=tf, minlength=nreg) / np.maximum(cnt, 1)
            m2 = np.bincount(region, weights=tf ** 2, minlength=nreg) / np.maximum(cnt, 1)
            spread = np.sqrt(np.maximum(m2 - m1 ** 2, 0.0))
            for r in range(nreg):
                if cnt[r] >= p.min_region_faces and spread[r] <= p.max_region_spread * radius:
                    rows.append((k, cnt[r]))
                    pos.append(cen[r])
    if not rows:
        return np.zeros((0, 4)), np.zeros((0, 3))
    pos = np.array(pos)
    sc = np.array([r[0] for r in rows])
    sz = np.array([r[1] for r in rows], dtype=np.float64)
    t, _, _ = poly.project(pos)
    # position invariance: the track of a centroid = its nearest centroid at every
    # other scale (within track_radius limb radii); std of the track positions.
    std = np.full(len(pos), np.inf)
    nsc = np.zeros(len(pos), int)
    R = p.track_radius * radius
    for i in range(len(pos)):
        track = [pos[i]]
        for k in np.unique(sc):
            if k == sc[i]:
                continue
            m = np.flatnonzero(sc == k)
            d = np.linalg.norm(pos[m] - pos[i], axis=1)
            j = np.argmin(d)
            if d[j] <= R:
                track.append(pos[m[j]])
        track = np.array(track)
        nsc[i] = len(track)
        if len(track) >= 2:
            std[i] = float(np.sqrt(((track - track.mean(0)) ** 2).sum(1).mean()))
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


def _cluster_limb(limb, p, n_joints=2):  # noqa: C901
    """K-means (k = 2: elbow/wrist or knee/ankle) on the candidates' axis parameter;
    the stable pair of each cluster re-projected onto the axis (section 4.2)."""
    from sklearn.cluster import KMeans

    cand, pos = limb.candidates, limb.cand_pos
    out = []
    if len(cand) < n_joints:
        return out
    t = cand[:, 0:1]
    km = KMeans(n_clusters=n_joints, random_state=p.kmeans_seed, n_init=p.kmeans_n_init).fit(t)
    for c in range(n_joints):
        idx = np.flatnonzero(km.labels_ == c)
        sp_ = _stable_pair(cand, pos, idx)
        if sp_ is None:
            continue
        q, disp, nsc = sp_
        tq, _, _ = limb.axis.project(q[None])
        out.append((float(tq[0]), disp, nsc, idx))
    out.sort(key=lambda o: o[0])
    return out


def _confidence(disp, nsc, radius, n_scales):
    if not np.isfinite(disp):
        return 0.2
    return float(np.clip(np.exp(-disp / max(radius, 1e-6)) * min(1.0, nsc / max(2.0, 0.5 * n_scales)), 0.05, 1.0))


# --------------------------------------------------------------------------- #
# main entry
# --------------------------------------------------------------------------- #

def _part_mask(ann, name):
    try:
        i = list(ann.part_names).index(name)
    except ValueError:
        return None
    return np.asarray(ann.parts) == i


def _validate(V, F, tailor_result, annotation):
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    if V.ndim != 2 or V.shape[1] != 3 or F.ndim != 2 or F.shape[1] != 3:
        raise SkelexError("joints: expected an (n, 3) vertex array and an (m, 3) face array.")
    labels = getattr(tailor_result, "labels", None)
    if labels is None or np.asarray(labels).shape[0] != len(V):
        raise SkelexError("joints: the Tailor labels do not match the analysis mesh (one row per vertex needed).")
    parts = getattr(annotation, "parts", None)
    if parts is None or len(parts) != len(V):
        raise SkelexError("joints: the annotation does not match the analysis mesh (one part per vertex needed).")
    names = tuple(getattr(annotation, "part_names", ()))
    missing = [n for n in PART_NAMES if n not in names or not np.any(np.asarray(parts) == names.index(n))]
    if missing:
        raise SkelexError(
            "joints: the body parts " + ", ".join(missing) + " were not recognised, so their joints cannot be "
            "located (the scan must show a standing person with arms and legs apart from the body)."
        )
    for n in ("l_arm", "r_arm", "l_leg", "r_leg", "neck"):
        ax = getattr(annotation, "axes", {}).get(n)
        if ax is None or len(ax) < 2:
            raise SkelexError(f"joints: the {n.replace('_', ' ')} has no tube axis; its joints cannot be located.")
    return V, F, np.asarray(labels)


def find_joints(V, F, tailor_result, segmentation, annotation, params=None):
    """Locate the H-ANIM joints of an annotated body (paper section 4.2).

    Parameters
    ----------
    V : (n, 3) float
        Analysis mesh, canonical frame (metres, +Y up, +Z front, +X left).
    F : (m, 3) int
    tailor_result : core.tailor.TailorResult
        ``labels (n, k)`` are used.
    segmentation : core.plumber.Segmentation
        Not needed beyond the annotation (kept for the pipeline's signature).
    annotation : core.annotate.Annotation
        ``parts (n,)``, ``part_names``, ``axes`` (part -> (p, 3) ordered from the
        trunk outwards), ``sections`` (part -> (p,) lengths).
    params : JointParams, optional

    Returns
    -------
    JointSet
        Every joint and site of the H-ANIM hierarchy of ``core.skeleton``.

    Raises
    ------
    SkelexError
        Missing body parts or tube axes.
    """
    p = params or JointParams()
    V, F, labels = _validate(V, F, tailor_result, annotation)
    warnings = []
    joints = {}
    N = vertex_normals(V, F)
    n_scales = labels.shape[1]

    masks = {n: _part_mask(annotation, n) for n in PART_NAMES}
    axes = {n: _Polyline(annotation.axes[n]) for n in ("l_arm", "r_arm", "l_leg", "r_leg", "neck")}

    # ---- limbs: candidates -------------------------------------------------
    limbs = {}
    for s in "lr":
        for kind, distal in (("arm", "hand"), ("leg", "foot")):
            name = f"{s}_{kind}"
            poly = axes[name]
            lm = masks[name]
            dm = masks[f"{s}_{distal}"]
            radius = _limb_radius(annotation, name, V, np.flatnonzero(lm), poly)
            td, _, _ = poly.project(V[dm])
            extent = max(float(np.percentile(td, 98) - poly.length), 0.0) if td.size else 0.0
            near = np.zeros(len(V), bool)
            near[np.flatnonzero(dm)[td <= poly.length + p.distal_margin * extent]] = True
            region = lm | near
            cand, pos = _limb_candidates(V, F, labels, p.feature_labels, region, poly, radius, p)
            limbs[name] = _Limb(name=name, side=s, kind=kind, axis=poly, radius=radius,
                                candidates=cand, cand_pos=pos)

    # ---- spine (back profile) -----------------------------------------------
    spine = _spine(V, N, labels, masks, axes, p, warnings)

    # ---- hips and shoulders -------------------------------------------------
    roots = {}
    for s in "lr":
        roots[f"{s}_leg"] = _hip_joint(V, masks, limbs[f"{s}_leg"], spine, s, p)
        roots[f"{s}_arm"] = _root_joint(V, masks, limbs[f"{s}_arm"], spine["shoulder_y"], s, p)

    # ---- limb joints: cluster, then integrity --------------------------------
    _limb_joints(limbs, roots, p, warnings, n_scales)

    names_mid = {"arm": "elbow", "leg": "knee"}
    names_end = {"arm": "radiocarpal", "leg": "talocrural"}
    names_root = {"arm": "shoulder", "leg": "hip"}
    for name, limb in limbs.items():
        s, kind = limb.side, limb.kind
        rp, rc, rsrc = roots[name]
        joints[f"{s}_{names_root[kind]}"] = Joint(rp, rc, "joint", rsrc)
        for key, jn in (("mid", names_mid[kind]), ("end", names_end[kind])):
            t, conf, src, corr = limb.joints[key]
            joints[f"{s}_{jn}"] = Joint(limb.axis.point(t)[0], conf, "joint", src, tuple(corr))

    # ---- tips, neck, head -----------------------------------------------------
    _tips_and_neck(V, masks, axes, joints, limbs, p, warnings)

    # ---- spine joints -----------------------------------------------------------
    _spine_joints(V, masks, spine, joints, p, warnings)
    return JointSet(joints=joints, warnings=tuple(warnings))


# --------------------------------------------------------------------------- #
# limb joints with integrity check
# --------------------------------------------------------------------------- #

def _cluster_pool(limb, p, kmax=6):
    """Joint candidates of a limb: the stable pair of every K-means cluster, for
    k = 2 (the paper's choice) up to ``kmax`` (the "other clusters" the integrity
    check may choose from).  Returns a list of (t, displacement, n_scales, k)."""
    pool = []
    for k in range(2, kmax + 1):
        if len(limb.candidates) < k:
            break
        for t, disp, nsc, _ in _cluster_limb(limb, p, k):
            if not any(abs(t - q[0]) < 0.25 * limb.radius for q in pool):
                pool.append((t, disp, nsc, k))
    return pool


def _limb_joints(limbs, roots, p, warnings, n_scales):
    """Mid (elbow/knee) and end (wrist/ankle) joints of every limb, checked against the
    control-skeleton proportions and the other side (section 4.2, integrity check).

    The paper's detection is K-means with k = 2 on the stable candidates.  It is
    accepted when it is plausible: the lower/upper ratio within ``ratio_tolerance``
    of the control-skeleton proportion and the end joint at the junction of the
    tube with its cap (the wrist/ankle is where the hand/foot begins, within
    ``end_tolerance`` limb radii).  Otherwise the most plausible pair among the
    clusters of finer K-means partitions is chosen, and the correction recorded.
    """
    def cost(limb, root_t, a, b):
        up, lo = a[0] - root_t, b[0] - a[0]
        if up <= limb.radius or lo <= limb.radius:
            return np.inf
        expect = p.arm_ratio if limb.kind == "arm" else p.leg_ratio
        c = abs(np.log((lo / up) / expect)) / p.ratio_tolerance
        c += abs(b[0] - limb.axis.length) / (p.end_tolerance * limb.radius)
        for q in (a, b):
            c += p.stability_weight * (min(q[1], 2 * limb.radius) / limb.radius + 1.0 / max(q[2], 1))
        return c

    for name, limb in limbs.items():
        root_t = float(limb.axis.project(roots[name][0][None])[0][0])
        first = _cluster_limb(limb, p, 2)
        pool = _cluster_pool(limb, p)
        corr = []
        chosen = None
        if len(first) == 2:
            a, b = first
            ok_ratio = cost(limb, root_t, a, b) < np.inf
            up, lo = a[0] - root_t, b[0] - a[0]
            expect = p.arm_ratio if limb.kind == "arm" else p.leg_ratio
            if ok_ratio and abs(np.log((lo / up) / expect)) <= p.ratio_tolerance \
                    and abs(b[0] - limb.axis.length) <= p.end_tolerance * limb.radius:
                chosen = (a, b)
        src = "Blend/Dip clusters (K-means k=2, stable pair)"
        if chosen is None:
            best = None
            for i, a in enumerate(pool):
                for b in pool:
                    if b[0] <= a[0]:
                        continue
                    c = cost(limb, root_t, a, b)
                    if best is None or c < best[0]:
                        best = (c, a, b)
            if (best is None or not np.isfinite(best[0])) and len(first) == 2:
                best = (0.0, first[0], first[1])
            if best is None or not np.isfinite(best[0]):
                raise SkelexError(f"joints: no stable joint features were found on the "
                                  f"{name.replace('_', ' ')}; its joints cannot be located.")
            chosen = (best[1], best[2])
            msg = (f"{name}: the two K-means clusters were implausible (proportions or end position); "
                   f"the joints were re-chosen among the other stable clusters")
            warnings.append(msg)
            corr.append("integrity: re-chosen among the other stable clusters (proportions)")
            src = "Blend/Dip clusters (integrity-checked)"
        a, b = chosen
        conf_m = _confidence(a[1], a[2], limb.radius, n_scales) * (0.6 if corr else 1.0)
        conf_e = _confidence(b[1], b[2], limb.radius, n_scales) * (0.6 if corr else 1.0)
        limb.joints["mid"] = [a[0], max(conf_m, 0.05), src, list(corr)]
        limb.joints["end"] = [b[0], max(conf_e, 0.05), src, list(corr)]
        limb.joints["root_t"] = root_t
        limb.joints["pool"] = pool
        limb.joints["cost"] = cost(limb, root_t, a, b)

    # symmetry: left and right segments should match (section 4.2: "the first
    # resulting skeleton is not necessarily symmetric"); the side whose choice is
    # less plausible is re-chosen among its own clusters to match the other side.
    for kind in ("arm", "leg"):
        L, R = limbs[f"l_{kind}"], limbs[f"r_{kind}"]

        def segs(limb):
            rt = limb.joints["root_t"]
            return np.array([limb.joints["mid"][0] - rt, limb.joints["end"][0] - limb.joints["mid"][0]])

        sl, sr = segs(L), segs(R)
        rel = np.abs(sl - sr) / np.maximum(np.maximum(sl, sr), 1e-6)
        if rel.max() <= p.symmetry_tolerance:
            continue
        cl, cr = L.joints["cost"], R.joints["cost"]
        worse, other = (L, R) if cl > cr else (R, L)
        target = segs(other)
        rt = worse.joints["root_t"]
        best = None
        for a in worse.joints["pool"]:
            for b in worse.joints["pool"]:
                if b[0] <= a[0]:
                    continue
                c = cost(worse, rt, a, b)
                if not np.isfinite(c):
                    continue
                mis = np.abs(np.array([a[0] - rt, b[0] - a[0]]) - target) / np.maximum(target, 1e-6)
                c += mis.sum() / p.symmetry_tolerance
                if best is None or c < best[0]:
                    best = (c, a, b)
        if best is None:
            warnings.append(f"{kind}s: left and right segments differ by {100 * rel.max():.0f}% "
                            f"and no symmetric alternative was found")
            continue
        _, a, b = best
        new_rel = np.abs(np.array([a[0] - rt, b[0] - a[0]]) - target) / np.maximum(target, 1e-6)
        if new_rel.max() < rel.max():
            note = f"symmetry: re-chosen to match the {other.name.replace('_', ' ')}"
            warnings.append(f"{worse.name}: segments differed from the other side by {100 * rel.max():.0f}%; "
                            f"joints re-chosen among its stable clusters")
            for key, q in (("mid", a), ("end", b)):
                worse.joints[key] = [q[0], max(0.05, 0.6 * _confidence(q[1], q[2], worse.radius, n_scales)),
                                     "Blend/Dip clusters (symmetry-checked)", worse.joints[key][3] + [note]]
        else:
            warnings.append(f"{kind}s: the left and right segments differ by {100 * rel.max():.0f}% (pose?)")


# --------------------------------------------------------------------------- #
# spine
# --------------------------------------------------------------------------- #

def _spine(V, N, labels, masks, axes, p, warnings):
    """The back profile and its three characteristic heights (section 4.2, torso)."""
    trunk = masks["trunk"]
    legs = masks["l_leg"] | masks["r_leg"]
    neck = masks["neck"]
    T = V[trunk]
    # vertical range of the back: from the crotch (lowest trunk point) to the neck junction
    neck_base = axes["neck"].A[0]
    y_top = float(neck_base[1])
    y_bot = float(np.percentile(T[:, 1], 0.5))
    # spine main direction: the Dip features on the back
    back = trunk & (N[:, 2] < -0.3)
    dip = back & (labels == _DIP).any(axis=1)
    pts = V[dip] if dip.sum() >= 10 else V[back]
    x0 = float(np.median(pts[:, 0]))
    half_w = float(np.percentile(np.abs(T[:, 0] - x0), 95))
    band = p.spine_band * half_w
    body = trunk | legs | neck
    # back surface points along the axis: the most posterior vertex near the midline
    nb = max(int((y_top - y_bot) / 0.01), 12)
    edges = np.linspace(y_bot, y_top, nb + 1)
    ys, zs = [], []
    sel = body & (np.abs(V[:, 0] - x0) < band) & (N[:, 2] < 0.2)
    Vs = V[sel]
    for i in range(nb):
        m = (Vs[:, 1] >= edges[i]) & (Vs[:, 1] < edges[i + 1])
        if m.sum() == 0:
            continue
        j = np.argmin(Vs[m, 2])
        ys.append(Vs[m][j, 1])
        zs.append(Vs[m][j, 2])
    if len(ys) < 8:
        raise SkelexError("joints: the back of the trunk could not be traced (too few points).")
    prof = np.stack([ys, zs], 1)
    prof = prof[np.argsort(prof[:, 0])]
    C = _catmull_rom(prof, p.spine_samples)
    y, z = C[:, 0], C[:, 1]
    # curvature of the (y, z) curve
    dy, dz = np.gradient(y), np.gradient(z)
    ddy, ddz = np.gradient(dy), np.gradient(dz)
    kappa = (dy * ddz - dz * ddy) / np.maximum((dy ** 2 + dz ** 2) ** 1.5, 1e-12)
    # three ranges by the depth deviation: posterior (basin), anterior (lumbar), posterior (dorsal)
    dev = z - np.polyval(np.polyfit(y, z, 1), y)
    sd = float(np.std(dev)) or 1e-6
    # basin: most posterior point in the lower part; lumbar: most anterior above it;
    # dorsal: most posterior above the lumbar minimum
    n = len(y)
    lower = np.arange(n) < n // 2
    i_basin = int(np.argmin(np.where(lower, dev, np.inf)))
    above = np.arange(n) > i_basin
    i_lumbar = int(np.argmax(np.where(above & (y < y[i_basin] + 0.6 * (y_top - y[i_basin])), dev, -np.inf)))
    above2 = np.arange(n) > i_lumbar
    i_dorsal = int(np.argmin(np.where(above2, dev, np.inf)))
    # shoulder height: the curvature extremum where the dorsal curve turns into the neck
    top = np.arange(n) > i_dorsal
    i_sh = int(np.argmax(np.where(top, -kappa * np.sign(np.median(kappa[top]) if top.any() else 1), -np.inf))) \
        if top.any() else n - 1
    if dev[i_lumbar] - dev[i_basin] < 0.5 * sd:
        warnings.append("spine: the lumbar curve is weak; spine heights are less certain.")
    return {"y": y, "z": z, "kappa": kappa, "x0": x0, "half_w": half_w,
            "basin_y": float(y[i_basin]), "lumbar_y": float(y[i_lumbar]), "dorsal_y": float(y[i_dorsal]),
            "shoulder_y": float(y[i_sh]), "top_y": y_top, "bottom_y": y_bot,
            "confidence": float(np.clip((dev[i_lumbar] - dev[i_basin]) / (2 * sd), 0.2, 1.0))}


def _back_z(spine, yq):
    return float(np.interp(yq, spine["y"], spine["z"]))


def _slice(V, mask, y, half=0.01):
    m = mask & (np.abs(V[:, 1] - y) < half)
    return V[m]


def _spine_point(V, masks, spine, y, p):
    """A spine joint at height ``y``: below the back surface by ``spine_depth`` of the
    trunk depth at that height (section 4.2; bodies README)."""
    body = masks["trunk"] | masks["neck"] | masks["l_leg"] | masks["r_leg"]
    S = _slice(V, body, y, 0.012)
    x0 = spine["x0"]
    zb = _back_z(spine, y)
    if len(S):
        mid = S[np.abs(S[:, 0] - x0) < 0.05]
        zf = float(mid[:, 2].max()) if len(mid) else float(S[:, 2].max())
    else:
        zf = zb + 0.2
    return np.array([x0, y, zb + p.spine_depth * (zf - zb)])


def _spine_joints(V, masks, spine, joints, p, warnings):
    c = spine["confidence"]
    hip_mid = 0.5 * (joints["l_hip"].position + joints["r_hip"].position)
    joints["humanoid_root"] = Joint(hip_mid, min(joints["l_hip"].confidence, joints["r_hip"].confidence),
                                    "joint", "midpoint of the hips")
    vt1 = joints["vt1"].position
    yb, yl, yd = spine["basin_y"], spine["lumbar_y"], spine["dorsal_y"]
    sac = _spine_point(V, masks, spine, max(hip_mid[1], yb), p)
    joints["sacroiliac"] = Joint(sac, c, "joint", "spine: basin height")
    # vl5 between the basin and the lumbar minimum, vl1 at the lumbar minimum,
    # vt10 at the dorsal maximum (section 4.2: the spine's curvature extrema)
    yd = min(max(yd, yl + 0.04), vt1[1] - 0.02)
    joints["vl5"] = Joint(_spine_point(V, masks, spine, yl, p), c, "joint", "spine: lumbar minimum")
    joints["vl1"] = Joint(_spine_point(V, masks, spine, 0.5 * (yl + yd), p), c, "joint",
                          "spine: between the lumbar minimum and the dorsal maximum")
    joints["vt10"] = Joint(_spine_point(V, masks, spine, yd, p), c, "joint", "spine: dorsal maximum")


# --------------------------------------------------------------------------- #
# hips and shoulders
# --------------------------------------------------------------------------- #

def _hip_joint(V, masks, limb, spine, side, p):
    """Hip: the centre of the leg section at the basin height (section 4.2).

    Across: the centre of the leg tube's section nearest the trunk (just below the
    crotch, where the thigh is still a tube of its own); height: the basin height
    of the back profile; depth: the centre of that side's half of the trunk
    section at the basin height.
    """
    x0 = spine["x0"]
    sgn = 1.0 if side == "l" else -1.0
    trunk = masks["trunk"]
    legs = masks["l_leg"] | masks["r_leg"]
    near_mid = np.abs(V[:, 0] - x0) < 0.25 * p.spine_band * spine["half_w"] + 0.01
    low = (trunk | legs) & near_mid & (V[:, 1] < spine["lumbar_y"])
    crotch = float(V[low, 1].min()) if low.any() else spine["bottom_y"]
    yb = spine["basin_y"]
    conf = 0.8
    S = _slice(V, masks[limb.name] & (sgn * (V[:, 0] - x0) > 0), crotch - p.hip_probe * limb.radius, 0.008)
    if len(S) < 6:
        S = _slice(V, masks[limb.name], crotch - p.hip_probe * limb.radius, 0.008)
        conf = 0.4
    if len(S) >= 6:
        x = 0.5 * (S[:, 0].min() + S[:, 0].max())
    else:
        x = float(limb.axis.A[0][0])
        conf = 0.3
    H = _slice(V, (trunk | legs) & (sgn * (V[:, 0] - x0) > 0), yb, 0.01)
    z = 0.5 * (H[:, 2].min() + H[:, 2].max()) if len(H) >= 6 else float(limb.axis.A[0][2])
    return np.array([x, yb, z]), conf * spine["confidence"] ** 0.5, "leg section at the basin height"


def _root_joint(V, masks, limb, height, side, p):
    """Hip or shoulder: the centre of the limb section cut at the basin or shoulder
    height (section 4.2), found on the limb's own tube axis extended towards the trunk.

    The axis point at the requested height is used when the axis crosses it (legs,
    lowered arms); a horizontal arm never reaches the shoulder height, and the start
    of its tube is used instead.
    """
    poly = limb.axis
    ts = np.linspace(-2.0 * limb.radius * 2, poly.length * 0.5, 200)
    P = poly.point(ts)
    dy = np.abs(P[:, 1] - height)
    i = int(np.argmin(dy))
    if dy[i] < 0.5 * limb.radius:
        q = P[i]
        conf = 0.8
        src = "limb section at the spine height"
    else:
        q = poly.A[0]
        conf = 0.4
        src = "start of the limb tube"
    # the centre of the section: mean of the body vertices in a slab perpendicular to the axis
    t, _, _ = poly.project(q[None])
    u = poly.dirs[0] if t[0] <= poly.seg_len[0] else poly.dirs[min(np.searchsorted(poly.cum, t[0]) - 1,
                                                                    len(poly.dirs) - 1)]
    body = masks["trunk"] | masks[limb.name]
    d = (V - q) @ u
    slab = body & (np.abs(d) < 0.01)
    R = V[slab]
    if len(R):
        r = np.linalg.norm((R - q) - np.outer((R - q) @ u, u), axis=1)
        near = R[r < 2.0 * limb.radius]
        if len(near) >= 6:
            c = near.mean(0)
            q = q + (c - q) - ((c - q) @ u) * u
    return q, conf, src


# --------------------------------------------------------------------------- #
# tips, neck and head
# --------------------------------------------------------------------------- #

def _boundary_centroid(V, masks, a, b):
    """Mean of the vertices of part ``a`` adjacent... approximated by the vertices of
    ``a`` closest to part ``b``."""
    from scipy.spatial import cKDTree

    A, B = V[masks[a]], V[masks[b]]
    d, _ = cKDTree(B).query(A)
    thr = np.percentile(d, 10)
    return A[d <= thr].mean(0)


def _tips_and_neck(V, masks, axes, joints, limbs, p, warnings):
    # hand and foot tips: extremal points of the cap along the limb direction
    for s in "lr":
        wr = joints[f"{s}_radiocarpal"].position
        H = V[masks[f"{s}_hand"]]
        d = _unit(H.mean(0) - wr)
        tip = H[np.argmax((H - wr) @ d)]
        joints[f"{s}_hand_tip"] = Joint(tip, 0.8, "site", "hand cap: extremal point")
        an = joints[f"{s}_talocrural"].position
        Ft = V[masks[f"{s}_foot"]]
        d = Ft.mean(0) - an
        d[1] = 0.0
        d = _unit(d)
        tip = Ft[np.argmax((Ft - an) @ d)]
        joints[f"{s}_forefoot_tip"] = Joint(tip, 0.8, "site", "foot cap: extremal point")
        # ball of the foot: the widest foot section between the ankle and the tip
        tv = (Ft - an) @ d
        L = float(tv.max())
        side = _unit(np.cross(np.array([0.0, 1.0, 0.0]), d))
        best = None
        for f in np.linspace(0.45, 0.9, 10) * L:
            m = np.abs(tv - f) < 0.01
            if m.sum() < 4:
                continue
            w = np.ptp(Ft[m] @ side)
            if best is None or w > best[0]:
                best = (w, Ft[m].mean(0))
        mtp = best[1] if best is not None else an + 0.7 * (tip - an)
        joints[f"{s}_metatarsophalangeal"] = Joint(mtp, 0.5, "joint", "widest foot section")
    # head
    neck = axes["neck"]
    Hd = V[masks["head"]]
    d = _unit(Hd.mean(0) - neck.A[0])
    joints["skull_tip"] = Joint(Hd[np.argmax(Hd @ d)], 0.8, "site", "head cap: extremal point")
    jb = _boundary_centroid(V, masks, "neck", "head")
    _, q, _ = neck.project(jb[None])
    joints["skullbase"] = Joint(q[0], 0.7, "joint", "neck/head junction on the neck axis")
    jt = _boundary_centroid(V, masks, "neck", "trunk")
    _, q1, _ = neck.project(jt[None])
    joints["vt1"] = Joint(q1[0], 0.7, "joint", "neck/trunk junction on the neck axis")
    tq = neck.project(np.stack([q1[0], q[0]]))[0]
    joints["vc4"] = Joint(neck.point(tq[0] + p.vc4_fraction * (tq[1] - tq[0]))[0], 0.6, "joint",
                          "cervical middle on the neck axis")
    # sternoclavicular: top front of the trunk, between the neck and the shoulder
    for s in "lr":
        sh = joints[f"{s}_shoulder"].position
        v1 = q1[0]
        y = v1[1] - 0.5 * abs(sh[0] - v1[0]) * 0.5
        x = v1[0] + 0.15 * (sh[0] - v1[0])
        joints[f"{s}_sternoclavicular"] = Joint(np.array([x, min(y, sh[1] + 0.03), v1[2]]), 0.4, "joint",
                                                "between the neck base and the shoulder")
