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

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from ..geometry import geodesic_profile
from ..parts import PART_NAMES
from .boundaries import _ankle_plane, _limb_parts, _neck_planes
from .graph import _Graph
from .params import AnnotateParams, Annotation
from .profiles import _extremity_level, _junction_level
from .rules import (_cluster_tips, _head_in_trunk, _merge_limb_tips, _not_human, _segment_extremities,
                    _split_tips, _validate)

__all__ = ["PART_NAMES", "AnnotateParams", "Annotation", "annotate", "geodesic_profile"]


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

    # rule 2: the limbs.  The segments beyond the trunk end in terminal segments (caps and
    # tubes with one neighbour): their points farthest from the trunk are limb tips; tips
    # close together (the fingers of one hand, the toes of one foot) are one limb.  Tips
    # rather than graph components, because a junction tube on the shoulder can touch
    # both the arm and the neck and join their components.
    graph = _Graph(V, F)
    ew = graph.w
    tmask = sov == trunk
    d_trunk = graph.dijkstra(np.flatnonzero(tmask))
    cand = []
    for s in seg.segments:
        if s.id == trunk:
            continue
        nb = seg.neighbours(s.id)
        if len(nb) <= 1 and nb != [trunk] or (len(nb) == 1 and s.kind == "blob" and nb == [trunk]):
            v = s.vertices[np.argmax(d_trunk[s.vertices])]
            cand.append(int(v))
    # and each piece of the graph beyond the trunk has its farthest point as a tip (a head
    # whose tubes and blobs form a cycle has no terminal segment)
    ns = len(seg.segments)
    pairs = np.array([(a, b) for a, b in seg.adjacency if a != trunk and b != trunk], np.int64).reshape(-1, 2)
    G = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(ns, ns))
    _, gid = csgraph.connected_components(G, directed=False)
    vg = gid[sov]
    for g in np.unique(gid[np.arange(ns) != trunk]):
        vs = np.flatnonzero((vg == g) & ~tmask)
        if vs.size:
            cand.append(int(vs[np.argmax(d_trunk[vs])]))
    cand = [v for v in cand if np.isfinite(d_trunk[v]) and d_trunk[v] >= p.min_group_extent * H]
    def limb_tips(cands):
        # candidates closer than tip_cluster are one limb; a heel and its toes are one foot
        if not cands:
            return []
        return _merge_limb_tips(graph, _cluster_tips(V, cands, d_trunk, p.tip_cluster * H), d_trunk,
                                p.limb_tip_ratio)

    with_ext = {}

    def with_extremities():
        # (reconstructed) limb ends without a terminal segment: the segments' own
        # extremities (their farthest points from the trunk that are local maxima of that
        # distance on the surface) are limb ends too; computed once, for both uses below
        if not with_ext:
            extra = _segment_extremities(seg, trunk, graph, d_trunk, p.min_group_extent * H)
            c2 = cand + [v for v in extra if v not in cand]
            with_ext.update(cand=c2, tips=limb_tips(c2))
        return with_ext["cand"], with_ext["tips"]

    tips = limb_tips(cand)
    if len(tips) < 5:
        # a limb can end in no terminal segment: touching thighs join the legs' pieces of
        # the shape graph (one farthest point for both) and a foot's tube and blob can
        # close a cycle
        cand2, tips2 = with_extremities()
        if len(tips2) > len(tips):
            warnings.append(f"{5 - len(tips)} limb(s) end in no terminal segment of the shape graph "
                            "(touching limbs, a cycle of segments): the segments' extremities were "
                            "used as limb ends")
            cand, tips = cand2, tips2
    if len(cand) < 4:
        raise _not_human(f"{len(cand)} limb end(s) leave the trunk where a human has 5 (head, two "
                         "hands, two feet)")
    if len(tips) < 4:
        raise _not_human(f"{len(tips)} limb(s) leave the trunk where a human has 5 (head and neck, "
                         "two arms, two legs)")
    # rule 4 first, by the up direction: feet are down (the two lowest tips); length and
    # section are checked below
    # rule 3: the neck is the shortest limb ending in a cap, and heads are up: the tip
    # nearest the trunk among those above the legs' junctions (an arm raised above the
    # head is longer than the neck)
    y_mid = np.median(V[tmask, 1])
    legs, rest, top = _split_tips(V, tips, y_mid)
    if not top:
        # (reconstructed) the head can share its piece of the shape graph with an arm (a
        # shoulder tube touching both) and end in no terminal segment
        _, tips2 = with_extremities()
        legs2, rest2, top2 = _split_tips(V, tips2, y_mid)
        if top2:
            warnings.append("the head ends in no terminal segment of the shape graph (it shares a graph "
                            "piece with an arm): the segments' extremities were used as limb ends")
            tips, legs, rest, top = tips2, legs2, rest2, top2
    if not top:
        # (reconstructed) Plumber found no tube on the neck or the head (coarse proxies, a
        # bent body): the head is then part of the trunk blob.  It is still a limb by the
        # paper's knowledge -- an extremity above the trunk joined to it by a narrowing --
        # so it is looked for on the surface and carved out of the trunk.
        carved = _head_in_trunk(V, F, graph, tmask, tips, y_mid, H, p)
        if carved is not None:
            crown, tmask = carved
            warnings.append(f"the head is not a segment of its own (no neck or head tube): it was found as "
                            f"the extremity of the trunk at height {V[crown, 1]:.2f} m above a narrowing")
            d_trunk = graph.dijkstra(np.flatnonzero(tmask))
            tips = tips + [crown]
            rest, top = rest + [crown], [crown]
    if not top:
        raise _not_human("no part rises above the trunk (no head)")
    head_tip = min(top, key=lambda v: d_trunk[v])
    # a bump of the head (chin, nose, a hole's rim on a scan) can be a tip of its own: the
    # head's tip is the farthest tip of the same limb (tips joined by a path much shorter
    # than their ways to the trunk)
    d_head = graph.dijkstra(head_tip)
    d_head_src = head_tip
    same = [v for v in rest if v != head_tip and d_trunk[v] > d_trunk[head_tip] and
            d_head[v] < p.same_limb_ratio * (d_trunk[v] + d_trunk[head_tip])]
    if same:
        far = max(same, key=lambda v: d_trunk[v])
        warnings.append(f"the head has several tips (at heights {V[head_tip, 1]:.2f} and {V[far, 1]:.2f} m): "
                        "the farthest from the trunk is the crown")
        rest = [v for v in rest if v not in same or v == far]
        rest = [v for v in rest if v != head_tip]
        # (the head's distances from its new tip: from the bump's, the crown search below
        # ran over the bump's neighbourhood and put a thin scan's head on its shoulder)
        head_tip = far
        d_head = graph.dijkstra(head_tip)
        d_head_src = head_tip
    # the crown: the point of the head farthest from where the neck meets the trunk (a
    # scan's cavities or a hole's rim can hold points farther from the trunk along the surface)
    tv = np.flatnonzero(tmask)
    junction = V[tv[np.argmin(d_head[tv])]]
    region = np.flatnonzero(d_head < d_trunk[head_tip])
    if region.size:
        far = np.linalg.norm(V[region] - junction, axis=1)
        crown = int(region[np.argmax(far)])
        if far.max() > p.crown_ratio * np.linalg.norm(V[head_tip] - junction):
            warnings.append(f"the head tip found along the surface (height {V[head_tip, 1]:.2f} m) lies well "
                            f"inside the head: the crown (height {V[crown, 1]:.2f} m) is used")
            d_c = graph.dijkstra(crown)
            rest = [crown if v == head_tip else v for v in rest]
            head_tip, d_head, d_head_src = crown, d_c, crown
    others = [v for v in rest if v != head_tip]
    # rule 5: arms: the two farthest from the trunk among the others; extra tips are not body parts
    others.sort(key=lambda v: -d_trunk[v])
    arms = others[:2]
    for v in others[2:]:
        warnings.append(f"an extra protrusion (tip at height {V[v, 1]:.2f} m, {d_trunk[v]:.2f} m from "
                        "the trunk) is not a body part: left to the trunk")
    if len(arms) < 2:
        raise _not_human("fewer than two arms were found")
    if max(V[v, 1] for v in legs) > min(V[v, 1] for v in arms) - p.arm_floor_clearance * H:
        raise _not_human("four limbs reach the floor (an animal or a piece of furniture?)")
    roles = [(arms[0], "arm"), (arms[1], "arm"), (legs[0], "leg"), (legs[1], "leg"), (head_tip, "neck")]
    # (the head tip's distances are reused when they are already known)
    dists = [d_head if v == d_head_src else graph.dijkstra(v) for v, _ in roles]
    # each tube belongs to the limb whose tip is nearest (median geodesic distance)
    owner_of_tube = {}
    for t in tubes:
        owner_of_tube[t.id] = int(np.argmin([np.median(d[t.vertices]) for d in dists]))

    med_edge = float(np.median(ew))
    step = p.level_step * med_edge
    prof = []
    for k, (v, role) in enumerate(roles):
        mine = [t for t in tubes if owner_of_tube[t.id] == k]
        prof.append(_limb_parts(V, F, dists[k], mine, tmask, step, H, p, role, warnings))
    # paper rule 4 check: legs are the longer, thicker limbs
    plen = [pr[2] for pr in prof]
    psec = [np.max(pr[4][pr[3] < pr[2]], initial=0.0) for pr in prof]
    if min(plen[2:4]) < max(plen[0:2]) or min(psec[2:4]) < max(psec[0:2]):
        warnings.append("the legs (the lowest limbs) are not both longer and thicker than the arms "
                        "(paper rule 4): kept by the up direction (feet are down)")

    # rule 6: sides from +X, at the limb's junction with the trunk (and its tip)
    def side_x(k):
        lev, C, d_end = prof[k][3], prof[k][5], prof[k][2]
        i = min(int(np.searchsorted(lev, d_end)), len(lev) - 1)
        c = C[i] if np.all(np.isfinite(C[i])) else V[roles[k][0]]
        return c[0] + 0.5 * V[roles[k][0], 0]

    names = {}
    for a_, b_, what in ((0, 1, "arm"), (2, 3, "leg")):
        xa, xb = side_x(a_), side_x(b_)
        left, right = (a_, b_) if xa >= xb else (b_, a_)
        names[left] = ("l_" + what, "l_" + ("hand" if what == "arm" else "foot"))
        names[right] = ("r_" + what, "r_" + ("hand" if what == "arm" else "foot"))
    names[4] = ("neck", "head")

    parts = np.zeros(n, np.int8)  # trunk by default
    claimed = np.full(n, np.inf)
    axes, sections = {}, {}
    name_id = {nm: i for i, nm in enumerate(PART_NAMES)}
    for k in range(5):
        limb, extremity = names[k]
        d_ext, d_end, lev, L, C = prof[k][1:]
        dist = dists[k]
        tip = V[roles[k][0]]
        if roles[k][1] == "neck":
            cut = _neck_planes(V, F, dist, d_end, lev, L, C, tip, step, p, warnings)
        elif roles[k][1] == "leg":
            cut = _ankle_plane(V, F, dist, d_ext, d_end, lev, L, C, step, p, warnings)
        else:
            cut = None
        if cut is None:
            inside = dist < d_end
            is_ext = dist < d_ext
            m_ext = lev < d_ext
            m_limb = (lev >= d_ext) & (lev < d_end)
            ax_limb, sec_limb = C[m_limb][::-1], L[m_limb][::-1]
            ax_ext, sec_ext = C[m_ext][::-1], L[m_ext][::-1]
        else:
            inside, is_ext, ax_limb, sec_limb, ax_ext, sec_ext = cut
        better = inside & (dist / d_end < claimed)
        claimed[better] = dist[better] / d_end
        parts[better & is_ext] = name_id[extremity]
        parts[better & ~is_ext] = name_id[limb]
        # ordered from the trunk outwards (the profile runs from the tip inwards)
        axes[limb], sections[limb] = ax_limb, sec_limb
        axes[extremity], sections[extremity] = ax_ext, sec_ext
    segment_part = {}
    for s in seg.segments:
        v = s.vertices
        segment_part[s.id] = PART_NAMES[int(np.bincount(parts[v], minlength=len(PART_NAMES)).argmax())]
    for nm in PART_NAMES:
        if not np.any(parts == name_id[nm]):
            warnings.append(f"no vertex was labelled {nm}")
    return Annotation(parts=parts, part_names=PART_NAMES, segment_part=segment_part, axes=axes,
                      sections=sections, warnings=warnings)
