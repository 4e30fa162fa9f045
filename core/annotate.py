"""Semantic annotation of the Plumber segments as human body parts (paper section 4.1).

The paper's rules, applied to the shape graph of :mod:`core.plumber`, in order:

1. the trunk is the blob of maximum volume;
2. the segments beyond the trunk form *limb groups* (connected pieces of the shape
   graph once the trunk is removed); 4 groups are the arms and legs, 5 include the
   neck (with the head);
3. the neck group is the one ending in the head: heads are up, and it is the
   shortest (the paper: the shortest trunk tube adjacent to a cap);
4. the legs are the longer, thicker groups ending in a cap (the foot) -- the
   paper's text says "arms" by a typo -- and feet are down;
5. the other two are the arms; the cap after an arm is the hand;
6. left/right from the canonical +X (the body's own left).

Groups the body does not have (small tubes on the trunk, a hat or a stick seen as
a tube) are folded back into the trunk, and every such resolution is recorded in
``Annotation.warnings``.  A limb split by Plumber into several tubes along its
length stays one group, so it is resolved by construction.

Part boundaries (reconstructed, the method's knowledge made geometric).  Plumber's
tube ends do not fall on the anatomical boundaries of the ground-truth convention
(arm from the shoulder joint, hand from the wrist, foot from the ankle; the
shoulder region is trunk).  Each limb is therefore profiled from its tip (the
point of its group farthest from the trunk): the geodesic distance from the tip
is computed over the whole surface, and for each level ``d`` the iso-line of that
distance -- a cross-section loop running around the limb, whatever its pose -- is
measured (length and barycentre).  Along this profile:

* the limb ends where the cross-section jumps (the iso-line runs from the limb
  onto the trunk: armpit, crotch, base of the neck);
* the hand/arm boundary is the wrist, the narrowest section between the widest
  section of the hand (palm and fingers) and the middle of the arm; the foot/leg
  boundary is the ankle, found the same way between the foot and the middle of
  the leg;
* the head/neck boundary is where the section, coming down from the head, has
  shrunk to near the neck's own minimum (under the jaw).

Level sets of the distance from a single source are connected, so each part is a
connected band of the limb; the iso-line barycentres give the part axes.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from .errors import SkelexError
from .mesh import edge_topology

__all__ = ["PART_NAMES", "AnnotateParams", "Annotation", "annotate", "geodesic_profile"]

#: Part labels (paper section 4.1 label set, with sides), index = value in ``parts``.
PART_NAMES = ("trunk", "head", "neck", "l_arm", "r_arm", "l_hand", "r_hand",
              "l_leg", "r_leg", "l_foot", "r_foot")


@dataclass(frozen=True)
class AnnotateParams:
    """Parameters of the annotation (paper section 4.1; boundary refinement reconstructed)."""

    min_group_fraction: float = 0.012
    """Limb groups holding less than this fraction of the body's surface vertices
    are not body limbs (small tubes on the trunk: folded into the trunk)."""

    min_group_extent: float = 0.08
    """Limb groups reaching less than this fraction of the stature from the trunk
    are folded into the trunk (bumps, not limbs)."""

    level_step: float = 1.0
    """Profile level spacing, in median edge lengths of the mesh."""

    smooth_levels: int = 3
    """Moving-average width (levels) applied to the section profile."""

    merge_ratio: float = 1.35
    """The limb ends where the section exceeds this times the smallest section of
    the preceding ``merge_window`` (the iso-line has left the limb for the trunk)."""

    merge_window: float = 0.045
    """Trailing window of the merge test, fraction of stature (8 cm on 1.8 m:
    limbs taper slowly, junctions widen within a few cm)."""

    neck_ratio: float = 1.15
    """Head/neck boundary: coming down from the head, the first level whose section
    is below this times the neck minimum (the jaw line)."""

    arm_floor_clearance: float = 0.15
    """A human's arms end above the feet: arm tips lower than this fraction of the
    stature above the lowest foot tip mean the shape is not a standing human."""


@dataclass(frozen=True)
class Annotation:
    """Body parts of the analysis mesh.

    Attributes
    ----------
    parts : (n,) int8
        Index into ``part_names`` per vertex; -1 for vertices that are not body.
    part_names : tuple of str
    segment_part : dict of int to str
        Plumber segment id -> the part holding most of its vertices.
    axes : dict of str to (p, 3) float
        Ordered centre-line of each part (iso-line barycentres): arms and legs from
        the trunk outwards, neck from the trunk to the head, head from the neck up,
        hands and feet from the wrist/ankle outwards.
    sections : dict of str to (p,) float
        Cross-section (iso-line) length at each axis point.
    warnings : list of str
    """

    parts: np.ndarray
    part_names: tuple
    segment_part: dict
    axes: dict
    sections: dict
    warnings: list = field(default_factory=list)


# --------------------------------------------------------------------------- #
# geodesic profiles
# --------------------------------------------------------------------------- #

def _edge_graph(V, F):
    E, _, _ = edge_topology(F, V.shape[0])
    w = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
    n = V.shape[0]
    W = sp.coo_matrix((np.concatenate([w, w]), (np.concatenate([E[:, 0], E[:, 1]]),
                                               np.concatenate([E[:, 1], E[:, 0]]))), shape=(n, n)).tocsr()
    return E, w, W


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
    f = dist[F]
    ok = np.isfinite(f).all(1)
    Fo, f = F[ok], f[ok]
    order = np.argsort(f, axis=1)
    Fs = np.take_along_axis(Fo, order, 1)
    fs = np.take_along_axis(f, order, 1)
    lo = np.floor(fs[:, 0] / step).astype(np.int64) + 1
    hi = np.minimum(np.ceil(fs[:, 2] / step).astype(np.int64) - 1, K)
    cnt = np.maximum(hi - lo + 1, 0)
    face = np.repeat(np.arange(len(Fs)), cnt)
    k = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt) + lo[face]
    t = k * step
    a, b, c = (V[Fs[face, j]] for j in range(3))
    fa, fb, fc = (fs[face, j] for j in range(3))

    def lerp(p, q, fp, fq):
        u = np.where(fq > fp, (t - fp) / np.where(fq > fp, fq - fp, 1.0), 0.5)
        return p + np.clip(u, 0, 1)[:, None] * (q - p)

    p1 = lerp(a, c, fa, fc)  # the long side always crosses
    below = t < fb
    p2 = np.where(below[:, None], lerp(a, b, fa, fb), lerp(b, c, fb, fc))
    L = np.linalg.norm(p2 - p1, axis=1)
    mid = 0.5 * (p1 + p2)
    idx = k - 1
    lengths = np.bincount(idx, weights=L, minlength=K)[:K]
    cen = np.stack([np.bincount(idx, weights=L * mid[:, d], minlength=K)[:K] for d in range(3)], 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cen = cen / lengths[:, None]
    return levels, lengths, cen


def _smooth(x, w):
    if w <= 1 or x.size < w:
        return x.copy()
    k = np.ones(w) / w
    pad = w // 2
    xp = np.concatenate([np.full(pad, x[0]), x, np.full(w - 1 - pad, x[-1])])
    return np.convolve(xp, k, mode="valid")


# --------------------------------------------------------------------------- #
# annotation
# --------------------------------------------------------------------------- #

def _validate(V, F, seg):
    try:
        V = np.asarray(V, dtype=np.float64)
        F = np.asarray(F, dtype=np.int64)
    except (TypeError, ValueError) as exc:
        raise SkelexError(f"annotate: the mesh arrays are not numeric ({exc})") from None
    if V.ndim != 2 or V.shape[1] != 3 or F.ndim != 2 or F.shape[1] != 3:
        raise SkelexError("annotate: expected vertices (n, 3) and triangles (m, 3)")
    if seg is None or not hasattr(seg, "segment_of_vertex"):
        raise SkelexError("annotate: the Plumber segmentation is missing (run plumber.segment first)")
    if np.asarray(seg.segment_of_vertex).shape != (V.shape[0],):
        raise SkelexError("annotate: the segmentation does not match the mesh (one segment id per vertex)")
    return V, F


def _not_human(msg):
    return SkelexError("annotate: this shape does not look like a standing human body: " + msg +
                       " (Skelex rigs a single standing person whose arms, legs and head are free, "
                       "paper section 4.1).")


def annotate(V, F, segmentation, params=None):
    """Label the Plumber segments as body parts (paper section 4.1).

    Parameters
    ----------
    V : (n, 3) float
        Analysis mesh in the canonical frame (metres, +Y up, +Z front, +X the body's left).
    F : (m, 3) int
    segmentation : core.plumber.Segmentation
    params : AnnotateParams, optional

    Returns
    -------
    Annotation

    Raises
    ------
    SkelexError
        The shape graph is not that of a human (no trunk with head, two arms and
        two legs), or bad input.
    """
    p = params or AnnotateParams()
    V, F = _validate(V, F, segmentation)
    seg = segmentation
    n = V.shape[0]
    sov = np.asarray(seg.segment_of_vertex)
    warnings = []
    H = float(np.ptp(V[:, 1]))
    blobs = [s for s in seg.segments if s.kind == "blob"]
    tubes = [s for s in seg.segments if s.kind == "tube"]
    if not tubes:
        raise _not_human("no tubular part (arm, leg, neck) was found")
    if not blobs:
        raise _not_human("no body (trunk) was found: the shape is made of tubes only")
    # rule 1: trunk = blob of maximum volume
    trunk = max(blobs, key=lambda s: s.volume).id

    # rule 2: limb groups = components of the shape graph without the trunk
    ns = len(seg.segments)
    pairs = np.array([(a, b) for a, b in seg.adjacency if a != trunk and b != trunk], np.int64).reshape(-1, 2)
    G = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(ns, ns))
    _, gid = csgraph.connected_components(G, directed=False)
    touching = set(seg.neighbours(trunk))
    groups = {}
    for s in range(ns):
        if s != trunk:
            groups.setdefault(gid[s], []).append(s)
    E, ew, W = _edge_graph(V, F)
    a, b = sov[E[:, 0]], sov[E[:, 1]]
    info = []
    for g, members in groups.items():
        members = sorted(members)
        if not touching.intersection(members):
            continue
        vmask = np.isin(sov, members)
        verts = np.flatnonzero(vmask)
        # attach: group vertices on an edge to the trunk
        at = np.concatenate([E[(a == trunk) & vmask[E[:, 1]], 1], E[(b == trunk) & vmask[E[:, 0]], 0]])
        attach = V[np.unique(at)].mean(0) if at.size else V[verts].mean(0)
        far = verts[np.argmax(np.linalg.norm(V[verts] - attach, axis=1))]
        gt = [seg.segments[i] for i in members if seg.segments[i].kind == "tube"]
        info.append(dict(members=members, verts=verts, attach=attach, tip=int(far),
                         extent=float(np.linalg.norm(V[far] - attach)),
                         length=float(sum(t.length for t in gt)),
                         max_section=float(max((t.section_max for t in gt), default=0.0)),
                         tubes=gt))
    limbs = []
    for g in info:
        if g["verts"].size < p.min_group_fraction * n or g["extent"] < p.min_group_extent * H:
            warnings.append(
                f"a small protrusion of {g['verts'].size} vertices at height {g['attach'][1]:.2f} m is "
                "not a limb: merged into the trunk")
            continue
        limbs.append(g)
    if len(limbs) < 4:
        raise _not_human(f"{len(limbs)} limb(s) leave the trunk where a human has 5 (head and neck, "
                         "two arms, two legs) or at least 4")
    # rule 3: the head group: heads are up (the tip highest above its attach)
    up = np.array([g["tip"] for g in limbs])
    rise = V[up, 1] - np.array([g["attach"][1] for g in limbs])
    head_g = None
    if len(limbs) >= 5:
        cand = [i for i in np.argsort(-rise) if rise[i] > 0]
        if not cand:
            raise _not_human("no part rises above the trunk (no head)")
        head_g = limbs[cand[0]]
        rest = [g for i, g in enumerate(limbs) if i != cand[0]]
    else:
        warnings.append("the neck was not segmented as a tube: the head is searched on the trunk")
        rest = list(limbs)
    # rule 4: legs = the longer, thicker groups whose tips are lowest (feet are down)
    tip_y = np.array([V[g["tip"], 1] for g in rest])
    order = np.argsort(tip_y)
    legs = [rest[i] for i in order[:2]]
    others = [rest[i] for i in order[2:]]
    # rule 5: arms = the two longest of the others; the rest are not body limbs
    others.sort(key=lambda g: -g["extent"])
    arms = others[:2]
    for g in others[2:]:
        warnings.append(f"an extra tubular part ({g['verts'].size} vertices, tip at height "
                        f"{V[g['tip'], 1]:.2f} m) is not a body part: merged into the trunk")
    if len(arms) < 2:
        raise _not_human("fewer than two arms were found")
    arm_len = [g["length"] + g["extent"] for g in arms]
    leg_len = [g["length"] + g["extent"] for g in legs]
    if min(leg_len) < max(arm_len) or min(g["max_section"] for g in legs) < max(g["max_section"] for g in arms):
        warnings.append("the legs (the lowest limbs) are not both longer and thicker than the arms "
                        "(paper rule 4): kept by the up direction (feet are down)")
    floor = min(V[g["tip"], 1] for g in legs)
    if min(V[g["tip"], 1] for g in arms) - floor < p.arm_floor_clearance * H:
        raise _not_human("four limbs reach the floor (an animal or a piece of furniture?)")
    if head_g is None:
        raise _not_human("no head and neck above the trunk were found")
    if np.mean([g["attach"][1] for g in arms]) < np.mean([g["attach"][1] for g in legs]):
        raise _not_human("the arms leave the trunk below the legs")
    if head_g["attach"][1] < max(g["attach"][1] for g in legs):
        raise _not_human("the head is not above the legs")

    # rule 6: sides from +X
    def sided(pair, what):
        x = [g["attach"][0] + V[g["tip"], 0] for g in pair]
        left, right = (pair[0], pair[1]) if x[0] >= x[1] else (pair[1], pair[0])
        if not (left["attach"][0] > right["attach"][0]):
            warnings.append(f"the two {what} leave the trunk on the same side: left/right taken from their tips")
        return left, right

    l_arm, r_arm = sided(arms, "arms")
    l_leg, r_leg = sided(legs, "legs")

    # geometric part boundaries along the geodesic profiles from the tips
    med_edge = float(np.median(ew))
    step = p.level_step * med_edge
    parts = np.zeros(n, np.int8)  # trunk by default
    claimed = np.full(n, np.inf)
    axes, sections = {}, {}
    name_id = {nm: i for i, nm in enumerate(PART_NAMES)}
    for g, limb, extremity in ((l_arm, "l_arm", "l_hand"), (r_arm, "r_arm", "r_hand"),
                               (l_leg, "l_leg", "l_foot"), (r_leg, "r_leg", "r_foot"),
                               (head_g, "neck", "head")):
        res = _limb_parts(V, F, W, g, step, H, p, limb, warnings)
        dist, d_ext, d_end, lev, L, C = res
        inside = dist < d_end
        better = inside & (dist < claimed)
        claimed[better] = dist[better]
        parts[better & (dist < d_ext)] = name_id[extremity]
        parts[better & (dist >= d_ext)] = name_id[limb]
        m_ext = lev < d_ext
        m_limb = (lev >= d_ext) & (lev < d_end)
        # ordered from the trunk outwards (the profile runs from the tip inwards)
        axes[limb] = C[m_limb][::-1]
        sections[limb] = L[m_limb][::-1]
        axes[extremity] = C[m_ext][::-1]
        sections[extremity] = L[m_ext][::-1]
    if "neck" in axes:
        # the neck axis from the trunk to the head, the head axis from the neck up
        pass
    segment_part = {}
    for s in seg.segments:
        v = s.vertices
        segment_part[s.id] = PART_NAMES[int(np.bincount(parts[v], minlength=len(PART_NAMES)).argmax())]
    for nm in PART_NAMES:
        if not np.any(parts == name_id[nm]):
            warnings.append(f"no vertex was labelled {nm}")
    return Annotation(parts=parts, part_names=PART_NAMES, segment_part=segment_part, axes=axes,
                      sections=sections, warnings=warnings)


def _limb_parts(V, F, W, g, step, H, p, limb, warnings):
    """Profile one limb group from its tip; returns the distance field and the boundaries.

    Returns
    -------
    dist : (n,) float
        Geodesic distance from the tip.
    d_ext : float
        Level of the extremity boundary (wrist, ankle, jaw line).
    d_end : float
        Level where the limb meets the trunk.
    levels, lengths, centroids : profile arrays
    """
    tip = g["tip"]
    dist = csgraph.dijkstra(W, directed=False, indices=tip)
    # profile as far as the trunk: the attach point's distance plus a margin
    at_d = float(np.median(dist[g["verts"]][np.argsort(np.linalg.norm(V[g["verts"]] - g["attach"], axis=1))[:20]]))
    d_max = min(at_d + 0.25 * H, float(np.nanmax(dist[np.isfinite(dist)])))
    lev, L, C = geodesic_profile(V, F, dist, step, d_max)
    Ls = _smooth(L, p.smooth_levels)
    # the main tube of the group: the longest; its vertices' median distance = mid-limb
    tubes = g["tubes"]
    if tubes:
        main = max(tubes, key=lambda t: t.length)
        d_mid = float(np.median(dist[main.vertices]))
        d_tube_lo = float(np.percentile(dist[main.vertices], 5))
    else:
        d_mid = 0.5 * at_d
        d_tube_lo = 0.25 * at_d
    i_mid = max(int(np.searchsorted(lev, d_mid)), 2)
    # limb end: the first level beyond mid-limb whose section jumps above the trailing minimum
    win = max(int(p.merge_window * H / step), 2)
    i_end = len(lev) - 1
    for i in range(i_mid, len(lev)):
        # the neck is a short cylinder: its reference is its own minimum so far (the
        # trapezius slope widens it slowly into the shoulders); limbs taper over their
        # whole length, so theirs is the trailing window's minimum
        lo = i_mid if limb == "neck" else max(i - win, 0)
        ref = Ls[lo:i].min() if i > lo else Ls[i]
        if Ls[i] > p.merge_ratio * ref:
            i_end = i - 1
            break
    else:
        warnings.append(f"{limb}: the limb/trunk junction was not seen in the section profile")
    d_end = float(lev[i_end])
    # extremity boundary
    if limb == "neck":
        # coming down from the head: the neck minimum between the head's widest section and
        # the trunk; the head ends where the section has shrunk to near that minimum
        i_top = int(np.argmax(Ls[: max(i_end, 2)]))
        seg_ = Ls[i_top: i_end + 1]
        i_min = i_top + int(np.argmin(seg_)) if seg_.size else i_end
        i_ext = i_top + int(np.argmax(Ls[i_top: i_min + 1] <= p.neck_ratio * Ls[i_min]))
    else:
        # wrist / ankle: the narrowest section between the widest section of the hand/foot and mid-limb
        i_lo = max(int(np.searchsorted(lev, d_tube_lo)), 1)
        i_hi = max(i_mid, i_lo + 1)
        i_top = int(np.argmax(Ls[: i_lo + 1]))
        seg_ = Ls[i_top: i_hi + 1]
        i_ext = i_top + int(np.argmin(seg_)) if seg_.size else i_lo
    d_ext = float(lev[min(i_ext, len(lev) - 1)])
    if d_ext >= d_end:
        warnings.append(f"{limb}: the extremity boundary was found beyond the limb/trunk junction")
        d_ext = 0.5 * d_end
    return dist, d_ext, d_end, lev, L, C
