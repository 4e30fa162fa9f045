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
from .geometry import dijkstra, geodesic_profile, planar_profile
from .mesh import chord_graph, corner_sums, face_areas, topology
from .parts import PART_NAMES

__all__ = ["PART_NAMES", "AnnotateParams", "Annotation", "annotate", "geodesic_profile"]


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

    junction_slope: float = 2.0
    """A limb meets the trunk where its section (iso-line length) grows faster than this
    per unit of geodesic distance, measured over one limb radius (2 pi sin(alpha): a
    cone of half-angle 18.6 deg; limbs taper at 0.2-0.8, bent elbows included;
    reconstructed)."""

    shoulder_margin: float = 0.3
    """Arm/trunk boundary this many arm radii beyond the junction (the deltoid belongs
    to the arm; dev bodies: ground truth 0-0.3 radii beyond, more on scans with holes
    in the armpits; reconstructed)."""

    junction_lag: float = 1.0
    """The limb/trunk boundary lies this many profile levels (``level_step``) beyond the
    place where the section growth crosses ``junction_slope``, interpolated between the
    levels, before the margins below.  (The boundary used to be the first level over
    the threshold, rounded up to a level again after the margin: on average about one
    level beyond the crossing, as the margins were set; but it moved by whole levels,
    1-2 cm, between triangulations of one body, and the shoulder, hip and elbow placed
    from the boundary moved with it.  14 clean dev bodies remade at 20K vertices in
    four vertex orders: the largest joint move between the orders 1.12 -> 1.01 cm on
    average per body, the shoulders' 0.67 -> 0.45 cm, the elbows' 0.62 -> 0.56.)"""

    crotch_margin: float = 0.3
    """Leg/trunk boundary this many leg radii before the junction (the buttock belongs
    to the trunk; dev bodies: ground truth 0.1-0.5 radii before; reconstructed)."""

    head_ratio: float = 1.15
    """Head/neck boundary on the planar neck profile (slices perpendicular to the neck
    axis): coming down from the head, the first slice shorter than this times the
    neck's narrowest slice (the slice leaves the chin; dev bodies: 1.13-1.15x at the
    ground-truth jaw line; reconstructed)."""

    neck_base_ratio: float = 1.25
    """Neck/trunk boundary: below the narrowest neck slice, where the slices grow longer
    than this times it (the trapezius slope; reconstructed), interpolated between the two
    slices.  (1.35 before the interpolation; measured on the dev bodies with it: 1.35 vt1
    1.3 cm, 1.25 1.0 cm and parts 92.1 % at least, 1.20 elbows +0.1 cm.)"""

    neck_base_radii: float = 0.8
    """...but at most this many neck radii (``L_min / 2 pi``) below the narrowest slice
    (ground truth 0.6-0.8 radii; reconstructed)."""

    ankle_ratio: float = 1.10
    """Foot/leg boundary on the planar shin profile (slices perpendicular to the shin
    axis): below the narrowest shin slice, the first slice longer than this times it
    (the slice reaches the heel and instep below the ankle joint; reconstructed)."""

    same_limb_ratio: float = 0.75
    """Two tips belong to one limb when the geodesic path between them is shorter than
    this times the sum of their distances to the trunk (a path over the trunk would be
    longer than that sum; reconstructed)."""

    limb_tip_ratio: float = 0.5
    """A limb end nearer the trunk than another is part of that one's limb when the path
    between them is shorter than this times its distance from the trunk (the heel of a
    striding foot behind its toes; reconstructed)."""

    crown_ratio: float = 1.3
    """The head tip (farthest from the trunk along the surface) is replaced by the head
    point farthest from the neck junction in space when that is this many times farther
    (a cavity or a hole's rim of a scan held the surface tip; reconstructed)."""

    tip_cluster: float = 0.1
    """Limb-end tips closer than this fraction of the stature are one limb (fingertips
    of one hand, toes of one foot)."""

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

class _Graph:
    """The mesh's edge graph (built once per call) and its shortest-path distances.

    Attributes
    ----------
    E : (e, 2) int64
    w : (e,) float
        Edge lengths.
    ptr, nbr : CSR rows of the edge neighbours (vertex -> neighbours)
    gptr, gnbr, gwt : CSR rows of :func:`core.mesh.chord_graph` (the edges and, across
        each edge, the chord of its two opposite vertices), on which distances run
    """

    def __init__(self, V, F):
        n = V.shape[0]
        topo = topology(np.ascontiguousarray(F, dtype=np.int64), n)
        self.E = E = topo[0]
        self.w = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
        self.ptr, self.nbr = topo[3], topo[4]
        G = chord_graph(V, F)
        self.gptr = G.indptr.astype(np.int64)
        self.gnbr = G.indices.astype(np.int64)
        self.gwt = G.data
        self._from_vertex = {}

    def dijkstra(self, sources):
        """Shortest-path distance over edges and chords from the nearest of ``sources``
        to every vertex ``(n,) float`` (inf if unreached): within 1.5 % of the geodesic,
        where edge paths alone are 8 % longer by an amount that varies with the
        triangulation (the limb/trunk junctions moved with it between remeshings).
        Distances from one vertex are kept (the tips are asked for several times)."""
        src = np.atleast_1d(np.asarray(sources, np.int64))
        if src.size != 1:
            return dijkstra(self.gptr, self.gnbr, self.gwt, src)
        key = int(src[0])
        if key not in self._from_vertex:
            self._from_vertex[key] = dijkstra(self.gptr, self.gnbr, self.gwt, src)
        return self._from_vertex[key].copy()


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


def _head_in_trunk(V, F, graph, tmask, tips, y_mid, H, p):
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
    dist = graph.dijkstra(crown)
    step = p.level_step * float(np.median(graph.w))
    reach = min(float(d_c[crown]), float(np.max(dist[np.isfinite(dist)])))
    fa = face_areas(V, F) / 3.0
    A = corner_sums(F, fa, V.shape[0])
    # the neck is looked for on plane slices perpendicular to the head's direction (the
    # trunk's area-weighted centre -> the crown; vertex counts would be dominated by a finely
    # meshed face): the iso-lines of the surface distance from the crown run obliquely over
    # a scan's finely meshed, noisy face (the graph distance grows faster there than on the
    # back of the head) and widen under the chin, above the neck.  They are the fallback when
    # the slices show no neck (reconstructed).
    head = None
    u = V[crown] - (A[tv, None] * V[tv]).sum(axis=0) / max(A[tv].sum(), 1e-300)
    hu = float(np.linalg.norm(u))
    if hu > 0.0:
        lev, L, _, h = planar_profile(V, F, tmask, V[crown], -u / hu, 0.0, hu, step)
        i = _narrowing_then_widening(_smooth(L, p.smooth_levels), p)
        if i is not None:
            # the head: the piece above the widening that holds the crown
            cut = tmask & (h < lev[i])
            _, lab = csgraph.connected_components(_vertex_graph(graph, cut), directed=False)
            head = cut & (lab == lab[crown])
    if head is None:
        lev, L, _ = geodesic_profile(V, F, dist, step, reach)
        i = _narrowing_then_widening(_smooth(L, p.smooth_levels), p)
        if i is None:
            return None
        head = tmask & (dist < lev[i])
    # a head and neck are a small part of the trunk blob's surface (vertex counts would
    # not do: a face is meshed more finely than a back)
    if A[head].sum() > 0.5 * A[tmask].sum():
        return None
    return crown, tmask & ~head


def _vertex_graph(graph, mask):
    """The mesh edges between vertices of ``mask`` as a sparse adjacency (n, n)."""
    E = graph.E[mask[graph.E].all(1)]
    n = mask.shape[0]
    return sp.coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n))


def _narrowing_then_widening(Ls, p):
    """Index of the first level, coming down from a crown, where the section has narrowed
    by ``neck_ratio`` below its peak (the neck) and then widened by ``merge_ratio`` over
    that valley (the shoulders); None when the profile shows no such neck."""
    i_peak = 0
    for i in range(1, len(Ls)):
        valley = Ls[i_peak: i].min()
        if valley >= Ls[i_peak] / p.neck_ratio:
            if Ls[i] > Ls[i_peak]:
                i_peak = i  # still on the head, from the crown (no narrowing below it yet)
            continue
        if Ls[i] > p.merge_ratio * valley:
            return i
    return None


def _merge_limb_tips(graph, tips, d_trunk, ratio):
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


def _segment_extremities(seg, trunk, graph, d_trunk, min_dist):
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


def _cluster_tips(V, cand, d_trunk, radius):
    """Limb ends: candidate tips closer than ``radius`` are one limb (fingertips of one hand);
    each cluster keeps its point farthest from the trunk.  Sorted farthest first."""
    P = V[cand]
    D = np.linalg.norm(P[:, None] - P[None], axis=2) < radius
    _, cl = csgraph.connected_components(sp.csr_matrix(D), directed=False)
    tips = [max((cand[i] for i in np.flatnonzero(cl == c)), key=lambda v: d_trunk[v]) for c in np.unique(cl)]
    tips.sort(key=lambda v: -d_trunk[v])
    return tips


def _extremity_level(Ls, i_lo, i_hi, min_drop=0.05):
    """Level index of the wrist or ankle on a limb's section profile from its tip: the
    deepest narrowing ``max(Ls[:j+1]) - Ls[i]`` (``j = min(i, i_lo)``) up to ``i_hi``,
    the narrowest section after the widest section of the hand or foot.  Without a
    narrowing of ``min_drop`` of the widest section, the narrowest section after the
    widest one.

    Parameters
    ----------
    Ls : (K,) float
        Smoothed section lengths, from the tip.
    i_lo : int
        Last level where the hand/foot's widest section may lie (the main tube's start).
    i_hi : int
        Last level of the search (mid-limb).
    min_drop : float
        Smallest narrowing, as a fraction of the widest section, taken as the wrist or
        ankle.

    Returns
    -------
    int
    """
    i_hi = min(int(i_hi), len(Ls) - 1)
    i_lo = min(int(i_lo), i_hi)
    if i_hi < 0:
        return int(i_lo)
    upto = np.where(np.arange(i_hi + 1) <= i_lo, Ls[: i_hi + 1], -np.inf)
    drop = np.maximum.accumulate(upto) - Ls[: i_hi + 1]
    i = int(np.argmax(drop))
    if drop[i] >= min_drop * float(np.max(Ls[: i_lo + 1])):
        return i
    # no narrowing (a capsule limb): the narrowest section after the widest one
    i_top = int(np.argmax(Ls[: i_lo + 1]))
    return i_top + int(np.argmin(Ls[i_top: i_hi + 1]))


def _split_tips(V, tips, y_mid):
    """Legs (the two lowest tips), the rest, and the rest above ``y_mid`` (head candidates)."""
    tips_by_y = sorted(tips, key=lambda v: V[v, 1])
    legs, rest = tips_by_y[:2], tips_by_y[2:]
    return legs, rest, [v for v in rest if V[v, 1] > y_mid]


def _limb_parts(V, F, dist, tubes, tmask, step, H, p, limb, warnings):
    """Profile one limb from its tip and find its boundaries.

    Parameters
    ----------
    dist : (n,) float
        Geodesic distance from the limb's tip.
    tubes : list of Segment
        The Plumber tubes of this limb.
    tmask : (n,) bool
        Trunk vertices.

    Returns
    -------
    dist, d_ext, d_end, levels, lengths, centroids
        ``d_ext`` is the extremity boundary level (wrist, ankle, jaw line), ``d_end``
        the level where the limb meets the trunk.
    """
    at_d = float(np.min(dist[tmask]))
    fin = dist[np.isfinite(dist)]
    d_max = min(at_d + 0.25 * H, float(fin.max()))
    lev, L, C = geodesic_profile(V, F, dist, step, d_max)
    Ls = _smooth(L, p.smooth_levels)
    # the main tube of the group: the longest; its vertices' median distance = mid-limb

    if tubes:
        main = max(tubes, key=lambda t: t.length)  # the limb's main tube: mid-limb
        d_mid = float(np.median(dist[main.vertices]))
        d_tube_lo = float(np.percentile(dist[main.vertices], 5))
    else:
        d_mid = 0.5 * at_d
        d_tube_lo = 0.25 * at_d
    i_mid = max(int(np.searchsorted(lev, d_mid)), 2)
    # limb end.  Limbs: the first place beyond mid-limb where the section grows faster
    # than ``junction_slope`` per unit of distance, measured over one limb radius (the
    # iso-line runs from the limb onto the trunk: armpit, crotch; :func:`_junction_level`,
    # between the levels), ``junction_lag`` levels and the margin beyond it; a bent elbow
    # or a muscle widens the section slowly.  The neck: below a narrowing, the section
    # widens by ``merge_ratio`` at or beyond the trunk (the trapezius slope widens it
    # slowly into the shoulders); its boundaries are refined by planar slices later.
    win = max(int(p.merge_window * H / step), 2)
    i_end = len(lev) - 1
    d_junction = None
    found = False
    if limb == "neck":
        # the neck ends where the section, having narrowed below the head (the neck),
        # widens again into the shoulders, on the trunk; a widening nearer the crown than
        # the trunk (the face of a noisy scan, a hole's rim, the chin) is not the neck's
        # end.  Without one the neck runs to the trunk.
        i_a = min(max(int(np.searchsorted(lev, at_d)), i_mid), len(lev) - 1)
        i_end, found, i0 = i_a, True, i_mid
        while i0 < len(lev):
            i_w = _narrowing_then_widening(Ls[i0:], p)
            if i_w is None:
                break
            if i0 + i_w >= i_a:
                i_end = i0 + i_w - 1
                break
            i0 += i_w
    else:
        j = _junction_level(lev, Ls, i_mid, step, p.junction_slope)
        if j is not None:
            lev_j, r_j = j
            margin = p.shoulder_margin if limb == "arm" else -p.crotch_margin
            # (not rounded to a level: the boundary then moved by whole levels)
            d_junction = float(np.clip(lev_j + p.junction_lag * step + margin * r_j, lev[i_mid], lev[-1]))
            found = True
    if not found:
        warnings.append(f"{limb}: the limb/trunk junction was not seen in the section profile")
    d_end = float(lev[i_end]) if d_junction is None else d_junction
    # extremity boundary
    if limb == "neck":
        # coming down from the head: the neck minimum between the head's widest section and
        # the trunk; the head ends where the section has shrunk to near that minimum
        i_top = int(np.argmax(Ls[: max(i_end, 2)]))
        seg_ = Ls[i_top: i_end + 1]
        i_min = i_top + int(np.argmin(seg_)) if seg_.size else i_end
        i_ext = i_top + int(np.argmax(Ls[i_top: i_min + 1] <= p.neck_ratio * Ls[i_min]))
    else:
        # wrist / ankle: the narrowest section after the widest section of the hand/foot,
        # before mid-limb: the level of the deepest narrowing below the widest section
        # before it (up to the main tube's start).  The widest section alone, searched up
        # to the main tube's start, was a muscular calf's as often as the heel's when the
        # main tube was the thigh, and the ankle then went to the knee.
        i_lo = max(int(np.searchsorted(lev, d_tube_lo)), 1)
        i_ext = _extremity_level(Ls, i_lo, max(i_mid, i_lo + 1))
    d_ext = float(lev[min(i_ext, len(lev) - 1)])
    if d_ext >= d_end:
        warnings.append(f"{limb}: the extremity boundary was found beyond the limb/trunk junction")
        d_ext = 0.5 * d_end
    return dist, d_ext, d_end, lev, L, C


def _junction_level(lev, Ls, i_mid, step, slope_max):
    """Where a limb meets the trunk on its section profile: the first place beyond
    mid-limb where the section grows faster than ``slope_max`` per unit of distance,
    measured over one limb radius, interpolated between the levels.

    Parameters
    ----------
    lev : (k,) float
        Profile levels (geodesic distance from the tip), increasing, ``step`` apart.
    Ls : (k,) float
        Smoothed section length at each level.
    i_mid : int
        Level index of mid-limb (the search starts there).

    Returns
    -------
    (level, radius) or None
        The crossing's distance and the limb radius just before it; None if the
        section never grows that fast.
    """
    prev = None
    for i in range(i_mid, len(lev)):
        # the window: one limb radius (at least two levels), back from this level
        W = max(float(Ls[i]) / (2 * np.pi), 2 * step)
        if lev[i] - W < lev[i_mid]:
            continue
        L0 = float(np.interp(lev[i] - W, lev, Ls))
        slope = (Ls[i] - L0) / W
        if slope > slope_max:
            lev_j = float(lev[i])
            if prev is not None and prev < slope_max:  # the crossing between the levels
                lev_j = float(lev[i - 1] + (slope_max - prev) / (slope - prev) * (lev[i] - lev[i - 1]))
            return lev_j, L0 / (2 * np.pi)
        prev = slope
    return None


def _neck_planes(V, F, dist, d_end, lev_g, L_g, C_g, tip, step, p, warnings):
    """Head and neck by slices perpendicular to the neck axis (reconstructed).

    The neck is the narrowest slice between the head and the trunk; the head ends
    where the slice, coming down, has shrunk to near it (the jaw line); the neck
    ends where the slices widen into the shoulders.  Returns ``inside, is_head,
    neck axis, neck sections, head axis, head sections`` (axes upwards), or None.
    """
    i_b = min(int(np.searchsorted(lev_g, d_end)), len(lev_g) - 1)
    base = C_g[i_b]
    if not np.all(np.isfinite(base)):
        return None
    u = tip - base
    reach = float(np.linalg.norm(u))
    if reach <= 4 * step:
        return None
    u = u / reach
    r_b = L_g[i_b] / (2 * np.pi)
    # the geodesic junction level is only a first guess (the iso-lines from the crown are
    # oblique at the chin): slice on well below it
    region = dist < d_end + 3 * r_b
    lev, L, C, h = planar_profile(V, F, region, base, u, -3 * r_b, reach, step)
    Ls = _smooth(L, 3)
    up = np.flatnonzero(lev >= -2 * r_b)
    if up.size < 6:
        return None
    # the neck: the narrowest slice with a wider head above it and wider shoulders below
    suf = np.maximum.accumulate(Ls[::-1])[::-1]
    pre = np.maximum.accumulate(Ls)
    ok = (suf[up] >= 1.3 * Ls[up]) & (pre[up] >= 1.3 * Ls[up])
    if not ok.any():
        return None
    cand = up[ok]
    i_min = cand[int(np.argmin(Ls[cand]))]
    i_top = i_min + int(np.argmax(Ls[i_min:]))
    Lmin = Ls[i_min]
    if not Lmin > 0:
        return None
    # head/neck: going up from the narrowest slice, the last one below head_ratio * Lmin
    j = i_min
    while j + 1 <= i_top and Ls[j + 1] <= p.head_ratio * Lmin:
        j += 1
    h_head = float(lev[j])
    # neck/trunk: going down, the first slice wider than neck_base_ratio * Lmin, within
    # neck_base_radii neck radii
    r_n = Lmin / (2 * np.pi)
    h_cap = float(lev[i_min]) - p.neck_base_radii * r_n
    i = i_min
    thr = p.neck_base_ratio * Lmin
    while i - 1 >= 0 and Ls[i - 1] <= thr and lev[i - 1] >= h_cap:
        i -= 1
    h_base = float(lev[i])
    base_pt = None
    if i - 1 >= 0 and np.isfinite(C[i - 1]).all() and np.isfinite(C[i]).all():
        # the crossing of the threshold between the two slices, interpolated (or the cap
        # itself when it lies between them): the neck's base moves continuously with the
        # shape, not by whole slices
        t_cap = float((lev[i] - h_cap) / (lev[i] - lev[i - 1]))
        t = min(float((thr - Ls[i]) / (Ls[i - 1] - Ls[i])), t_cap) if Ls[i - 1] > thr else t_cap
        t = min(max(t, 0.0), 1.0)
        h_base = float(lev[i] - t * (lev[i] - lev[i - 1]))
        base_pt = (C[i] + t * (C[i - 1] - C[i]), float(L[i] + t * (L[i - 1] - L[i])))
    inside = region & (h >= h_base)
    is_head = h >= h_head
    mn = (lev >= h_base) & (lev <= h_head) & np.isfinite(C[:, 0])
    mh = (lev > h_head) & np.isfinite(C[:, 0])
    ax_n, sec_n = C[mn], L[mn]
    if base_pt is not None and len(ax_n):
        ax_n, sec_n = np.vstack([base_pt[0][None], ax_n]), np.concatenate([[base_pt[1]], sec_n])
    if len(ax_n) < 2:
        warnings.append("neck: too few neck slices; the neck axis is the straight line from the "
                        "neck base to the jaw line")
        ax_n = np.array([base + h_base * u, base + max(h_head, h_base + step) * u])
        sec_n = np.full(2, Lmin)
    return inside, is_head, ax_n, sec_n, C[mh], L[mh]


def _ankle_plane(V, F, dist, d_ext, d_end, lev_g, L_g, C_g, step, p, warnings):
    """Foot/leg boundary by slices perpendicular to the shin (reconstructed).

    The ankle joint lies where the slices, going down from the narrowest shin
    section, start to widen into the heel and instep (the leg axis turns into the
    horizontal foot).  Returns ``inside, is_foot, leg axis, leg sections, foot axis,
    foot sections`` or None.
    """
    i_a = min(int(np.searchsorted(lev_g, d_ext)), len(lev_g) - 1)
    c_a = C_g[i_a]
    r_a = L_g[i_a] / (2 * np.pi)
    if not (np.all(np.isfinite(c_a)) and r_a > 0):
        return None
    # shin direction: towards the section a few radii further up the leg
    i_u = min(int(np.searchsorted(lev_g, d_ext + 4 * r_a)), len(lev_g) - 1)
    u = C_g[i_u] - c_a
    nu = float(np.linalg.norm(u))
    if not nu > 0:
        return None
    u = u / nu
    region = dist < d_end
    lev, L, C, h = planar_profile(V, F, region, c_a, u, -8 * r_a, 3 * r_a, step)
    Ls = _smooth(L, 3)
    near = np.flatnonzero((lev >= -1.5 * r_a) & (lev <= 2 * r_a))
    if near.size < 3:
        return None
    i0 = near[int(np.argmin(Ls[near]))]
    Lmin = Ls[i0]
    i = i0
    while i - 1 >= 0 and Ls[i - 1] <= p.ankle_ratio * Lmin:
        i -= 1
    if i == 0 or not Ls[i - 1] > p.ankle_ratio * Lmin:
        warnings.append("leg: the slices never widen into a foot below the shin; the foot starts "
                        "at the narrowest section")
        return None
    h_b = float(lev[i])
    inside = region
    is_foot = h < h_b
    hc = np.einsum("ij,j->i", C_g - c_a, u)
    ok = np.isfinite(hc)
    ml = ok & (lev_g < d_end) & (hc >= h_b)
    mf = ok & (lev_g < d_end) & (hc < h_b)
    return inside, is_foot, C_g[ml][::-1], L_g[ml][::-1], C_g[mf][::-1], L_g[mf][::-1]
