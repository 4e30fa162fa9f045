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

Modules: :mod:`.params` (AnnotateParams, Annotation), :mod:`.graph` (the edge and chord
graph with cached shortest paths), :mod:`.profiles` (1-d section profiles),
:mod:`.rules` (the paper's rules 1-6), :mod:`.boundaries` (part boundaries and labels);
:func:`annotate` runs them in order.
"""
from __future__ import annotations

import numpy as np

from ..geometry import geodesic_profile
from ..parts import PART_NAMES
from .boundaries import label_parts, limb_profile
from .graph import MeshGraph
from .params import AnnotateParams, Annotation
from .profiles import extremity_level, junction_level
from .rules import (LimbEnds, check_legs, find_head_limb, find_head_tip, find_limb_ends, pick_arms,
                    side_names, trunk_and_tubes, tube_owners, validate)

__all__ = ["PART_NAMES", "AnnotateParams", "Annotation", "annotate", "geodesic_profile", "MeshGraph",
           "junction_level", "extremity_level"]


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
    V, F = validate(V, F, segmentation)
    seg = segmentation
    H = float(np.ptp(V[:, 1]))
    trunk, tubes = trunk_and_tubes(seg)  # rule 1
    graph = MeshGraph(V, F)
    tmask = np.asarray(seg.segment_of_vertex) == trunk
    d_trunk = graph.dijkstra(np.flatnonzero(tmask))
    # rule 2: the limbs end in tips (terminal segments' farthest points from the trunk;
    # tips close together, the fingers of one hand, are one limb).  Tips rather than graph
    # components: a junction tube on the shoulder can touch both the arm and the neck.
    ends = LimbEnds(V, seg, trunk, graph, tmask, d_trunk, H, p)
    _, tips, warnings = find_limb_ends(ends)
    # rule 4 first, by the up direction: feet are down (length and section checked below);
    # rule 3: the neck's tip is the head candidate nearest the trunk
    legs, rest, top, tmask, d_trunk, w = find_head_limb(V, F, graph, ends, tips, tmask, d_trunk, H, p)
    head_tip, d_head, rest, w2 = find_head_tip(V, graph, tmask, d_trunk, rest, top, p)
    arms, w3 = pick_arms(V, d_trunk, rest, head_tip, legs, H, p)  # rule 5
    warnings += w + w2 + w3
    roles = [(arms[0], "arm"), (arms[1], "arm"), (legs[0], "leg"), (legs[1], "leg"), (head_tip, "neck")]
    dists = [d_head if v == head_tip else graph.dijkstra(v) for v, _ in roles]
    owner = tube_owners(tubes, dists)
    step = p.level_step * float(np.median(graph.w))
    prof = []
    for k, (_, role) in enumerate(roles):
        pr, w = limb_profile(V, F, dists[k], [t for t in tubes if owner[t.id] == k], tmask, step, H, p, role)
        prof.append(pr)
        warnings += w
    warnings += check_legs(prof)  # rule 4's check
    names = side_names(V, roles, prof, p)  # rule 6
    parts, axes, w = label_parts(V, F, roles, names, prof, step, p)
    warnings += w
    segment_part = {s.id: PART_NAMES[int(np.bincount(parts[s.vertices], minlength=len(PART_NAMES)).argmax())]
                    for s in seg.segments}
    warnings += [f"no vertex was labelled {nm}" for i, nm in enumerate(PART_NAMES) if not np.any(parts == i)]
    return Annotation(parts=parts, part_names=PART_NAMES, segment_part=segment_part, axes=axes,
                      warnings=warnings)
