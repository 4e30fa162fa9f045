"""The paper's rules (section 4.1): trunk, limb tips, head, arms and legs."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from ..errors import SkelexError
from ..geometry import geodesic_profile, planar_profile
from ..mesh import corner_sums, face_areas
from .graph import _vertex_graph
from .profiles import _narrowing_then_widening, _smooth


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


def _split_tips(V, tips, y_mid):
    """Legs (the two lowest tips), the rest, and the rest above ``y_mid`` (head candidates)."""
    tips_by_y = sorted(tips, key=lambda v: V[v, 1])
    legs, rest = tips_by_y[:2], tips_by_y[2:]
    return legs, rest, [v for v in rest if V[v, 1] > y_mid]
