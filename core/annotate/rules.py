"""The paper's rules (section 4.1): trunk, limb tips, head, arms and legs, sides.

Each rule returns its findings and the warnings it raised (a new list); none changes
its caller's lists or dicts.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from ..errors import SkelexError
from ..geometry import geodesic_profile, planar_profile
from ..mesh import corner_sums, face_areas
from .graph import vertex_graph
from .profiles import narrowing_then_widening, smooth

__all__ = ["validate", "not_human", "trunk_and_tubes", "LimbEnds", "find_limb_ends", "find_head_limb",
           "find_head_tip", "pick_arms", "tube_owners", "check_legs", "side_names"]


def validate(V, F, seg):
    """The mesh arrays as float64 ``(n, 3)`` and int64 ``(m, 3)``; SkelexError on bad input."""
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


def not_human(msg):
    """The SkelexError for a shape that is not a standing human, with ``msg`` as the reason."""
    return SkelexError("annotate: this shape does not look like a standing human body: " + msg +
                       " (Skelex rigs a single standing person whose arms, legs and head are free, "
                       "paper section 4.1).")


def trunk_and_tubes(seg):
    """Rule 1: the trunk is the blob of maximum volume.  Returns ``(trunk id, tubes)``."""
    blobs = [s for s in seg.segments if s.kind == "blob"]
    tubes = [s for s in seg.segments if s.kind == "tube"]
    if not tubes:
        raise not_human("no tubular part (arm, leg, neck) was found")
    if not blobs:
        raise not_human("no body (trunk) was found: the shape is made of tubes only")
    return max(blobs, key=lambda s: s.volume).id, tubes


# --------------------------------------------------------------------------- #
# rule 2: the limb ends
# --------------------------------------------------------------------------- #

def terminal_candidates(seg, trunk, tmask, d_trunk, min_dist):
    """Candidate limb ends (vertex ids): the farthest point from the trunk of each terminal
    segment (caps and tubes with one neighbour) and of each piece of the shape graph beyond
    the trunk (a head whose tubes and blobs form a cycle has no terminal segment), kept
    when at least ``min_dist`` from the trunk."""
    sov = np.asarray(seg.segment_of_vertex)
    cand = []
    for s in seg.segments:
        if s.id == trunk:
            continue
        nb = seg.neighbours(s.id)
        if len(nb) <= 1 and nb != [trunk] or (len(nb) == 1 and s.kind == "blob" and nb == [trunk]):
            v = s.vertices[np.argmax(d_trunk[s.vertices])]
            cand.append(int(v))
    ns = len(seg.segments)
    pairs = np.array([(a, b) for a, b in seg.adjacency if a != trunk and b != trunk], np.int64).reshape(-1, 2)
    G = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(ns, ns))
    _, gid = csgraph.connected_components(G, directed=False)
    vg = gid[sov]
    for g in np.unique(gid[np.arange(ns) != trunk]):
        vs = np.flatnonzero((vg == g) & ~tmask)
        if vs.size:
            cand.append(int(vs[np.argmax(d_trunk[vs])]))
    return [v for v in cand if np.isfinite(d_trunk[v]) and d_trunk[v] >= min_dist]


def limb_tips(V, graph, cands, d_trunk, H, p):
    """The limb ends among ``cands``: candidates closer than ``tip_cluster`` are one limb, a
    heel and its toes are one foot.  Sorted farthest from the trunk first."""
    if not cands:
        return []
    return merge_limb_tips(graph, cluster_tips(V, cands, d_trunk, p.tip_cluster * H), d_trunk, p.limb_tip_ratio)


class LimbEnds:
    """The limb ends of rule 2 and, computed on first use, the same with the segments'
    extremities added (reconstructed: limb ends without a terminal segment).

    Attributes
    ----------
    cand : list of int
        Candidate limb-end vertices (terminal segments, pieces of the shape graph).
    tips : list of int
        The limb ends among them, farthest from the trunk first.
    """

    def __init__(self, V, seg, trunk, graph, tmask, d_trunk, H, p):
        self._args = (V, seg, trunk, graph, d_trunk, H, p)
        self.cand = terminal_candidates(seg, trunk, tmask, d_trunk, p.min_group_extent * H)
        self.tips = limb_tips(V, graph, self.cand, d_trunk, H, p)
        self._extended = None

    def extended(self):
        """``(cand, tips)`` with the segments' extremities (their farthest points from the
        trunk that are local maxima of that distance on the surface) as candidates too."""
        if self._extended is None:
            V, seg, trunk, graph, d_trunk, H, p = self._args
            extra = segment_extremities(seg, trunk, graph, d_trunk, p.min_group_extent * H)
            c2 = self.cand + [v for v in extra if v not in self.cand]
            self._extended = (c2, limb_tips(V, graph, c2, d_trunk, H, p))
        return self._extended


def find_limb_ends(ends):
    """Rule 2: the limb ends ``(cand, tips, warnings)`` of :class:`LimbEnds` ``ends``, with the
    segments' extremities when they give more of the 5 limbs; raises below 4."""
    cand, tips, warnings = ends.cand, ends.tips, []
    if len(tips) < 5:
        # a limb can end in no terminal segment: touching thighs join the legs' pieces of
        # the shape graph (one farthest point for both) and a foot's tube and blob can
        # close a cycle
        cand2, tips2 = ends.extended()
        if len(tips2) > len(tips):
            warnings.append(f"{5 - len(tips)} limb(s) end in no terminal segment of the shape graph "
                            "(touching limbs, a cycle of segments): the segments' extremities were "
                            "used as limb ends")
            cand, tips = cand2, tips2
    if len(cand) < 4:
        raise not_human(f"{len(cand)} limb end(s) leave the trunk where a human has 5 (head, two "
                        "hands, two feet)")
    if len(tips) < 4:
        raise not_human(f"{len(tips)} limb(s) leave the trunk where a human has 5 (head and neck, "
                        "two arms, two legs)")
    return cand, tips, warnings


def merge_limb_tips(graph, tips, d_trunk, ratio):
    """Tips of one limb (the toes and the heel of a foot in a stride, a hand's fingers and
    its wrist bump) are one limb end: a tip whose path to a tip farther from the trunk is
    shorter than ``ratio`` times its own distance from the trunk is dropped (the way between
    two different limbs runs over the trunk, or at least back up one of them).  ``tips``
    sorted farthest first; returns the kept tips in that order."""
    kept = []
    for v in tips:
        if all(graph.dijkstra(k)[v] >= ratio * d_trunk[v] for k in kept):
            kept.append(v)
    return kept


def segment_extremities(seg, trunk, graph, d_trunk, min_dist):
    """Each non-trunk segment's farthest vertex from the trunk when it is a local maximum
    of that distance on the surface and at least ``min_dist`` from the trunk (list of
    vertex ids): the limb ends a shape graph without terminal segments still has."""
    out = []
    for s_ in seg.segments:
        if s_.id == trunk:
            continue
        v = int(s_.vertices[np.argmax(d_trunk[s_.vertices])])
        nb_ = graph.nbr[graph.ptr[v]:graph.ptr[v + 1]]
        if np.isfinite(d_trunk[v]) and d_trunk[v] >= min_dist and np.all(d_trunk[nb_] <= d_trunk[v]):
            out.append(v)
    return out


def cluster_tips(V, cand, d_trunk, radius):
    """Limb ends: candidate tips closer than ``radius`` are one limb (fingertips of one hand);
    each cluster keeps its point farthest from the trunk.  Sorted farthest first."""
    P = V[cand]
    D = np.linalg.norm(P[:, None] - P[None], axis=2) < radius
    _, cl = csgraph.connected_components(sp.csr_matrix(D), directed=False)
    tips = [max((cand[i] for i in np.flatnonzero(cl == c)), key=lambda v: d_trunk[v]) for c in np.unique(cl)]
    tips.sort(key=lambda v: -d_trunk[v])
    return tips


def split_tips(V, tips, y_mid):
    """Legs (the two lowest tips), the rest, and the rest above ``y_mid`` (head candidates)."""
    tips_by_y = sorted(tips, key=lambda v: V[v, 1])
    legs, rest = tips_by_y[:2], tips_by_y[2:]
    return legs, rest, [v for v in rest if V[v, 1] > y_mid]


# --------------------------------------------------------------------------- #
# rules 3 and 4: the legs (feet are down) and the head (heads are up)
# --------------------------------------------------------------------------- #

def find_head_limb(V, F, graph, ends, tips, tmask, d_trunk, H, p):
    """Rules 4 and 3 by the up direction: the legs are the two lowest tips, the head
    candidates the other tips above the middle of the trunk.

    Falls back on the segments' extremities (the head shares a piece of the shape graph
    with an arm) and then on a head carved out of the trunk blob (no neck or head tube).

    Returns
    -------
    legs, rest, top : lists of int
        Leg tips, the other tips, the head candidates among them.
    tmask : (n,) bool
        Trunk vertices (without a carved head).
    d_trunk : (n,) float
        Distance from the trunk (from ``tmask``).
    warnings : list of str
    """
    warnings = []
    y_mid = np.median(V[tmask, 1])
    legs, rest, top = split_tips(V, tips, y_mid)
    if not top:
        # (reconstructed) the head can share its piece of the shape graph with an arm (a
        # shoulder tube touching both) and end in no terminal segment
        _, tips2 = ends.extended()
        legs2, rest2, top2 = split_tips(V, tips2, y_mid)
        if top2:
            warnings.append("the head ends in no terminal segment of the shape graph (it shares a graph "
                            "piece with an arm): the segments' extremities were used as limb ends")
            tips, legs, rest, top = tips2, legs2, rest2, top2
    if not top:
        # (reconstructed) Plumber found no tube on the neck or the head (coarse proxies, a
        # bent body): the head is then part of the trunk blob.  It is still a limb by the
        # paper's knowledge -- an extremity above the trunk joined to it by a narrowing --
        # so it is looked for on the surface and carved out of the trunk.
        carved = head_in_trunk(V, F, graph, tmask, tips, y_mid, H, p)
        if carved is not None:
            crown, tmask = carved
            warnings.append(f"the head is not a segment of its own (no neck or head tube): it was found as "
                            f"the extremity of the trunk at height {V[crown, 1]:.2f} m above a narrowing")
            d_trunk = graph.dijkstra(np.flatnonzero(tmask))
            rest, top = rest + [crown], [crown]
    if not top:
        raise not_human("no part rises above the trunk (no head)")
    return legs, rest, top, tmask, d_trunk, warnings


def find_head_tip(V, graph, tmask, d_trunk, rest, top, p):
    """Rule 3: the head's tip, the head candidate nearest the trunk (an arm raised above
    the head is longer than the neck), moved to the farthest tip of the same limb and then
    to the crown.

    Returns
    -------
    head_tip : int
    d_head : (n,) float
        Distance from the head tip.
    rest : list of int
        The non-leg tips with the head's other tips removed and the head tip moved.
    warnings : list of str
    """
    warnings = []
    head_tip = min(top, key=lambda v: d_trunk[v])
    # a bump of the head (chin, nose, a hole's rim on a scan) can be a tip of its own: the
    # head's tip is the farthest tip of the same limb (tips joined by a path much shorter
    # than their ways to the trunk)
    d_head = graph.dijkstra(head_tip)
    same = [v for v in rest if v != head_tip and d_trunk[v] > d_trunk[head_tip] and
            d_head[v] < p.same_limb_ratio * (d_trunk[v] + d_trunk[head_tip])]
    if same:
        far = max(same, key=lambda v: d_trunk[v])
        warnings.append(f"the head has several tips (at heights {V[head_tip, 1]:.2f} and {V[far, 1]:.2f} m): "
                        "the farthest from the trunk is the crown")
        rest = [v for v in rest if v not in same or v == far]
        rest = [v for v in rest if v != head_tip]
        # (the head's distances are the new tip's: the crown search below runs over them)
        head_tip = far
        d_head = graph.dijkstra(head_tip)
    crown = crown_of_head(V, tmask, d_trunk, head_tip, d_head, p)
    if crown is not None:
        warnings.append(f"the head tip found along the surface (height {V[head_tip, 1]:.2f} m) lies well "
                        f"inside the head: the crown (height {V[crown, 1]:.2f} m) is used")
        rest = [crown if v == head_tip else v for v in rest]
        head_tip, d_head = crown, graph.dijkstra(crown)
    return head_tip, d_head, rest, warnings


def crown_of_head(V, tmask, d_trunk, head_tip, d_head, p):
    """The crown, the point of the head farthest in space from where the neck meets the
    trunk, when it is ``crown_ratio`` times farther than the head tip (a scan's cavities or a
    hole's rim can hold points farther from the trunk along the surface); else None."""
    tv = np.flatnonzero(tmask)
    junction = V[tv[np.argmin(d_head[tv])]]
    region = np.flatnonzero(d_head < d_trunk[head_tip])
    if not region.size:
        return None
    far = np.linalg.norm(V[region] - junction, axis=1)
    if far.max() > p.crown_ratio * np.linalg.norm(V[head_tip] - junction):
        return int(region[np.argmax(far)])
    return None


def head_in_trunk(V, F, graph, tmask, tips, y_mid, H, p):
    """The head as an extremity of the trunk blob (reconstructed; for when Plumber saw no
    neck or head tube).

    The candidate crown is the trunk point above ``y_mid`` farthest along the surface from
    the trunk's centre, away from the other limb tips.  It is the head when its sections,
    coming down, narrow (the neck) and then widen by ``merge_ratio`` (the shoulders); the
    trunk then loses what lies above that widening.  The sections are plane slices
    perpendicular to the direction from the trunk's area-weighted centre to the crown,
    or, when those show no neck, the iso-lines of the surface distance from the crown.

    Returns
    -------
    (crown, trunk_mask) or None
        The crown vertex and the trunk mask without the head and neck.
    """
    tv = np.flatnonzero(tmask)
    centre = tv[np.argmin(np.linalg.norm(V[tv] - V[tv].mean(axis=0), axis=1))]
    d_c = graph.dijkstra(centre)
    ok = tmask & (V[:, 1] > y_mid) & np.isfinite(d_c)
    for t in tips:
        ok &= np.linalg.norm(V - V[t], axis=1) > p.tip_cluster * H
    if not ok.any():
        return None
    crown = int(np.flatnonzero(ok)[np.argmax(d_c[ok])])
    fa = face_areas(V, F) / 3.0
    A = corner_sums(F, fa, V.shape[0])
    step = p.level_step * float(np.median(graph.w))
    head = _head_by_slices(V, F, graph, tmask, A, crown, step, p)
    if head is None:
        dist = graph.dijkstra(crown)
        reach = min(float(d_c[crown]), float(np.max(dist[np.isfinite(dist)])))
        lev, L, _ = geodesic_profile(V, F, dist, step, reach)
        i = narrowing_then_widening(smooth(L, p.smooth_levels), p)
        if i is None:
            return None
        head = tmask & (dist < lev[i])
    # a head and neck are a small part of the trunk blob's surface (vertex counts would
    # not do: a face is meshed more finely than a back)
    if A[head].sum() > p.head_max_area * A[tmask].sum():
        return None
    return crown, tmask & ~head


def _head_by_slices(V, F, graph, tmask, A, crown, step, p):
    """The head above the neck on plane slices of the trunk blob perpendicular to the
    head's direction (the trunk's area-weighted centre -> the crown; vertex counts would be
    dominated by a finely meshed face): the piece above the shoulders' widening holding the
    crown, ``(n,) bool``, or None when the slices show no neck.  (The iso-lines of the
    surface distance from the crown run obliquely over a scan's finely meshed, noisy face
    and widen under the chin, above the neck: they are only the fallback; reconstructed.)"""
    tv = np.flatnonzero(tmask)
    u = V[crown] - (A[tv, None] * V[tv]).sum(axis=0) / max(A[tv].sum(), 1e-300)
    hu = float(np.linalg.norm(u))
    if not hu > 0.0:
        return None
    lev, L, _, h = planar_profile(V, F, tmask, V[crown], -u / hu, 0.0, hu, step)
    i = narrowing_then_widening(smooth(L, p.smooth_levels), p)
    if i is None:
        return None
    cut = tmask & (h < lev[i])
    _, lab = csgraph.connected_components(vertex_graph(graph, cut), directed=False)
    return cut & (lab == lab[crown])


# --------------------------------------------------------------------------- #
# rules 4-6: arms, the legs' check, sides
# --------------------------------------------------------------------------- #

def pick_arms(V, d_trunk, rest, head_tip, legs, H, p):
    """Rule 5: the arms are the two tips farthest from the trunk besides the head; extra
    tips are not body parts.  Returns ``(arms, warnings)``; raises when the shape is not a
    standing human (fewer than two arms, arms reaching the floor)."""
    others = [v for v in rest if v != head_tip]
    others.sort(key=lambda v: -d_trunk[v])
    arms = others[:2]
    warnings = [f"an extra protrusion (tip at height {V[v, 1]:.2f} m, {d_trunk[v]:.2f} m from "
                "the trunk) is not a body part: left to the trunk" for v in others[2:]]
    if len(arms) < 2:
        raise not_human("fewer than two arms were found")
    if max(V[v, 1] for v in legs) > min(V[v, 1] for v in arms) - p.arm_floor_clearance * H:
        raise not_human("four limbs reach the floor (an animal or a piece of furniture?)")
    return arms, warnings


def tube_owners(tubes, dists):
    """Each tube's limb (index into ``dists``): the tip nearest by median geodesic distance."""
    return {t.id: int(np.argmin([np.median(d[t.vertices]) for d in dists])) for t in tubes}


def check_legs(prof):
    """Rule 4's check: the legs (profiles 2, 3) are longer and thicker than the arms (0, 1).
    Returns the warnings (kept by the up direction when they are not)."""
    plen = [pr.d_end for pr in prof]
    psec = [np.max(pr.L[pr.lev < pr.d_end], initial=0.0) for pr in prof]
    if min(plen[2:4]) < max(plen[0:2]) or min(psec[2:4]) < max(psec[0:2]):
        return ["the legs (the lowest limbs) are not both longer and thicker than the arms "
                "(paper rule 4): kept by the up direction (feet are down)"]
    return []


def side_names(V, roles, prof, p):
    """Rule 6: left/right from +X (the body's own left), at each limb's junction with the
    trunk and its tip (weighted ``tip_side_weight``).  Returns ``{limb index: (limb part, extremity part)}``."""
    def side_x(k):
        lev, C, d_end = prof[k].lev, prof[k].C, prof[k].d_end
        i = min(int(np.searchsorted(lev, d_end)), len(lev) - 1)
        c = C[i] if np.all(np.isfinite(C[i])) else V[roles[k][0]]
        return c[0] + p.tip_side_weight * V[roles[k][0], 0]

    names = {}
    for a_, b_, what in ((0, 1, "arm"), (2, 3, "leg")):
        xa, xb = side_x(a_), side_x(b_)
        left, right = (a_, b_) if xa >= xb else (b_, a_)
        names[left] = ("l_" + what, "l_" + ("hand" if what == "arm" else "foot"))
        names[right] = ("r_" + what, "r_" + ("hand" if what == "arm" else "foot"))
    names[4] = ("neck", "head")
    return names
