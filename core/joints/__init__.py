"""Knowledge-based joint location (paper section 4.2, NOTES.md sections 3 and 5).

The contribution of Dellas et al.: joints are found where the multi-scale Tailor
analysis marks *curvature variation zones* on each annotated body part, and
anatomical knowledge turns those zones into H-ANIM joints.

How the limbs follow section 4.2
--------------------------------
1. **Tailor candidates (the paper's method, first-class).**  In each annotated arm
   and leg (plus the first part of the hand / foot, so that the wrist / ankle zone is
   included) the regions of uniform Blend and Dip labels are taken at every scale;
   their centroids are the means of the triangle barycentres
   (:func:`limb_candidates`).  Centroids are filtered across scales by the standard
   deviation of their positions (the track of nearest centroids at the other scales;
   position invariance).  K-means with the known number of joints (k = 2: elbow +
   wrist, knee + ankle; solved exactly in one dimension, :func:`kmeans_1d`) splits
   them; in each cluster the most stable pair of centroids across scales is averaged
   and re-projected onto the limb centre line (:func:`_cluster_limb`).  The clusters of k = 3 are kept as the
   "other clusters" the integrity step may choose from.
2. **Added geometric cues (why: on smooth or thin limbs the Tailor zones are often
   missing or merged with the junction; docs/tuning/joints.md).**  The
   centre line of the limb chain is the barycentre of iso-lines of the geodesic
   distance from the trunk junction; planar sections perpendicular to it give the
   section profile (:func:`limb_profile`).  Candidates for the knee / elbow are the
   perimeter narrowings between two bulges, the bend of the centre line (bent poses)
   and, with a lower weight, the weak bony prominence of a thin limb, each located
   between the profile stations (:func:`extremum_centre`).  The upper segment
   starts at the root joint's projection on the straight line of the limb's first
   10 cm (:func:`root_arc_length`).  The wrist lies a little before the place where the
   section, past the narrowest forearm section at the hand boundary, widens into the
   hand; the ankle starts from the narrowest shank section above the foot turn (the
   leg axis turning horizontal, or turning from the shank direction for a lifted
   foot) and moves to where the section widens into the heel.
3. **Integrity check (section 4.2).**  Every knee / elbow candidate (Tailor cluster,
   narrowing, bend) is scored by the proportion of its lower / upper segment along
   the limb's centre line (the paper's control skeleton: 0.95 legs, 0.90 arms; the
   ground truth, measured the same way: 1.03 and 1.0), by its own stability (Tailor: pair
   displacement across scales and number of scales; narrowing: depth) and by the
   agreement of independent cues at the same place (a Tailor cluster on a narrowing
   is strong evidence).  Both sides are chosen together (:func:`mid_pairs`,
   :func:`choose_mids`): the left / right mismatch of the *segment lengths* is added
   (lengths match even when an asymmetric pose bends one side only).  Pairs of nearly
   equal cost share the joint (:func:`pair_mean`, softmin weights): a near tie
   between two places a few centimetres apart gives a place between them, not a
   choice that jumps with the triangulation.  Implausible detections are corrected by
   the most plausible candidates, and every correction (symmetry re-choice,
   proportion outside range, fallback) is recorded on the joint and as a warning.
   A confidence per joint comes from the ratio term, the cue strength and agreement.
   The bones of both sides have the same lengths, so both knees (elbows) are then
   placed at one segment proportion, the cost-weighted mean of the two sides' own
   (:func:`pool_proportions`): a side whose cue is weak follows the side whose cue
   is strong.

Roots, spine and head
---------------------
* **Shoulders**: one upper-arm radius under the top of the armpit junction loop
  (where the top of the upper arm meets the shoulder), perpendicular to the
  upper-arm line, and half a radius up the arm from the loop's centroid; a
  provisional shoulder (upper-arm direction from the centre line) starts the upper
  segment of the arm's proportion check.  When both upper arms
  are held alike the two shoulders are mirror-averaged across the mid-plane
  (:func:`pool_shoulders`).  **Hips**: across, the
  centre of the thigh section just below the crotch; height, raised into the pelvis
  in thigh radii; depth, within the body section cut at that height on that side
  (paper: "the centre of each area that is cut at this height").
* **Spine**: the back is analysed, not the torso centre line.  Dip features on the
  back give the spine's main direction; back points along it are resampled by a 2D
  Catmull-Rom spline in (height, depth); its extrema in three ranges give the
  shoulder height, lumbar minimum and basin.  Spine joints lie inside the trunk:
  the sacroiliac at the basin, vl5 / vl1 / vt10 at measured fractions between the
  hips' height and the dorsal maximum (the lumbar minimum sits high on some bodies,
  low on others, and only bounds the dorsal search); vt1 at the base of the neck
  axis (where the neck sections widen into the shoulders), in the mid-plane.
* **Skull base**: on the head/neck midline profile at the chin height, in the
  posterior part of the head depth (the atlanto-occipital joint is behind the jaw);
  the neck/head junction on the neck axis is the fallback.  Tips: the ends of the
  hand and foot caps (the centre of the cap's last ``tip_cap_depth``), the apex of the
  head's.

All geometry is on the analysis mesh in the canonical frame (metres, +Y up,
+Z front, +X the body's own left).
"""
import numpy as np

from ..errors import SkelexError
from ..geometry import Polyline
from ..mesh import edge_topology, vertex_normals
from ..parts import PART_NAMES
from .head_tips import hand_and_foot_tips, head_joints, neck_axis, neck_base_joints
from .limb_choice import place_mids
from .limbs import (ankle_offset, boundary_arc_length, end_joint, front_offset, limb_profile, mid_pool,
                    root_arc_length)
from .params import JointParams
from .plausibility import implausible
from .roots import pool_shoulders, provisional_roots, shoulder_from_profile
from .spine import spine_joints, spine_profile
from .tailor_cues import kmeans_1d, limb_candidates, tailor_mid_candidates, tailor_region
from .types import Body, Joint, JointSet, Limb, LimbSide, part_mask

__all__ = ["find_joints", "JointParams", "JointSet", "Joint", "implausible", "kmeans_1d"]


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
    return V, F, np.asarray(labels)


def _validate_fine(fine, n):
    """``fine`` as float/int arrays, checked against an ``n``-vertex analysis mesh."""
    if fine is None:
        return None
    try:
        Vf, Ff, pof = fine
    except (TypeError, ValueError):
        raise SkelexError("joints: the full-resolution surface must be (vertices, faces, proxy index per vertex).")
    Vf, Ff, pof = np.asarray(Vf, dtype=np.float64), np.asarray(Ff, dtype=np.int64), np.asarray(pof, dtype=np.int64)
    if Vf.ndim != 2 or Vf.shape[1] != 3 or Ff.ndim != 2 or Ff.shape[1] != 3 or pof.shape != (len(Vf),):
        raise SkelexError("joints: the full-resolution surface needs (N, 3) vertices, (M, 3) faces and N proxy "
                          "indices.")
    if len(Vf) == 0 or pof.min() < 0 or pof.max() >= n or (Ff.size and (Ff.min() < 0 or Ff.max() >= len(Vf))):
        raise SkelexError("joints: the full-resolution surface's indices are out of range.")
    return Vf, Ff, pof


def find_joints(V, F, tailor_result, annotation, params=None, fine=None):
    """Locate the H-ANIM joints of an annotated body (paper section 4.2).

    Parameters
    ----------
    V : (n, 3) float
        Analysis mesh, canonical frame (metres, +Y up, +Z front, +X left).
    F : (m, 3) int
    tailor_result : core.tailor.TailorResult
        ``labels (n, k)`` are used.
    annotation : core.annotate.Annotation
        ``parts (n,)``, ``part_names``, ``axes`` (part -> (p, 3) ordered from the
        trunk outwards), ``sections`` (part -> (p,) lengths).
    params : JointParams, optional
    fine : tuple, optional
        ``(V_fine (N, 3) float, F_fine (M, 3) int, proxy_of_fine (N,) int)``: the
        full-resolution body surface in the same frame and, per vertex, its nearest
        vertex of ``V`` (the decimated proxy's).  When given, the tips (crown, hand and
        toe tips) are the ends of the full-resolution surface's caps and the ball
        of the foot its widest section: an extremal vertex or a section of a proxy is
        wherever the decimation happened to leave its few vertices.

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
    fine = _validate_fine(fine, len(np.asarray(V)))
    V, F, labels = _validate(V, F, tailor_result, annotation)
    masks = {n: part_mask(annotation, n) for n in PART_NAMES}
    body = Body(V=V, F=F, N=vertex_normals(V, F), labels=labels, masks=masks,
                edges=edge_topology(F, len(V))[0], fine=fine)  # (edges: the limbs' geodesic distances)
    limbs = {f"{s}_{kind}": _limb(body, s, kind, p) for s in "lr" for kind in ("arm", "leg")}
    neck, warnings = neck_axis(V, masks, annotation, p.head)
    spine, w = spine_profile(body, neck, p.spine)
    warnings += w
    roots = provisional_roots(body, {n: lb.profile for n, lb in limbs.items()}, spine.x0, p.hip, p.shoulder)
    joints, s_end = {}, {}
    for kind in ("arm", "leg"):
        new, w, ends = _limb_joints(body, limbs, roots, kind, tuple(warnings), p)
        joints.update(new)
        warnings += w
        s_end.update(ends)
    joints.update(pool_shoulders(joints, spine.x0, p.shoulder))
    joints.update(hand_and_foot_tips(body, joints, p.tips))
    new, w = head_joints(body, neck, p.head, p.tips, p.limb.profile_step)
    joints.update(new)
    warnings += w
    joints.update(neck_base_joints(neck, joints, spine.x0, p.head))
    # the ankle between the malleoli, behind and medial of the shank section's centre
    # (after the feet: their axis and tips were measured from the section centre)
    for s in "lr":
        J0 = joints[f"{s}_talocrural"]
        off = ankle_offset(limbs[f"{s}_leg"].profile, s_end[f"{s}_leg"], s, p.limb)
        joints[f"{s}_talocrural"] = Joint(J0.position + off, J0.confidence, J0.kind, J0.source, J0.corrections)
    joints.update(spine_joints(body, spine, joints, p.spine))
    return JointSet(joints=joints, warnings=tuple(warnings))


_DISTAL = {"arm": "hand", "leg": "foot"}
_MID, _END, _ROOT = {"arm": "elbow", "leg": "knee"}, {"arm": "radiocarpal", "leg": "talocrural"}, \
    {"arm": "shoulder", "leg": "hip"}


def _limb(body, s, kind, p):
    """One limb (side ``s``, ``kind`` 'arm' / 'leg'): its section profile, centre line,
    typical radius and Tailor candidates (:class:`Limb`)."""
    V, F, masks = body.V, body.F, body.masks
    name, distal = f"{s}_{kind}", f"{s}_{_DISTAL[kind]}"
    prof = limb_profile(V, F, body.edges, masks, name, distal, p.limb)
    poly = Polyline(prof.P)
    radius = float(np.median(prof.r[prof.r > 0])) if np.any(prof.r > 0) else p.tailor.limb_radius_fallback
    region = tailor_region(V, masks, name, distal, poly, p.tailor)
    cand, pos = limb_candidates(V, F, body.labels, p.tailor.feature_labels, region, poly, radius, p.tailor)
    return Limb(name=name, side=s, kind=kind, axis=poly, radius=radius, candidates=cand, cand_pos=pos,
                 profile=prof)


def _limb_side(body, limb, root, p):
    """Root and end joints of one limb and its costed knee/elbow candidates
    (:class:`LimbSide`); ``root``: the provisional root joint ``(position, confidence,
    source)``."""
    s, kind, name, prof = limb.side, limb.kind, limb.name, limb.profile
    rp, rc, rsrc = root
    if p.limb.root_line > 0:
        root_s = root_arc_length(prof, rp, p.limb)
    else:
        root_s = float(limb.axis.project(rp[None])[0][0])
    s_bound = boundary_arc_length(body.V, body.masks, prof, name, f"{s}_{_DISTAL[kind]}", p.limb)
    s_end, conf_end, src_end, i_min, notes = end_joint(prof, kind, s_bound, p.limb)
    tmid, tend = tailor_mid_candidates(limb, prof, root_s, s_end, body.labels.shape[1], p.tailor,
                                        p.limb.mid_margin)
    pool = mid_pool(prof, kind, root_s, s_end, i_min, tmid, p.limb, p.integrity)
    if any(abs(c.s - s_end) < p.tailor.tailor_support * prof.r[i_min] for c in tend):
        conf_end = min(1.0, conf_end + p.tailor.end_support_bonus)
    jn = _END[kind]
    joints = {f"{s}_{_ROOT[kind]}": Joint(rp, rc, "joint", rsrc),
              f"{s}_{jn}": Joint(prof.at(s_end), conf_end, "joint", src_end,
                                 tuple(nt for nt in notes if nt.startswith(jn[:4])))}
    return LimbSide(name=name, kind=kind, profile=prof, root_s=root_s, s_end=s_end, pool=pool, joints=joints,
                    warnings=tuple(f"{name}: {nt}" for nt in notes))


def _limb_joints(body, limbs, roots, kind, seen, p):
    """The joints of both arms or both legs (section 4.2): root, end, and the knees /
    elbows chosen together (:func:`place_mids`); for the arms the shoulders again, from
    the elbow.  ``seen``: the warnings so far.  Returns ``(name -> Joint, warnings,
    limb name -> end joint arc length)``."""
    sides = {s: _limb_side(body, limbs[f"{s}_{kind}"], roots[f"{s}_{kind}"], p) for s in "lr"}
    joints, warnings = {}, []
    for s in "lr":
        joints.update(sides[s].joints)
        warnings += sides[s].warnings
    jn = _MID[kind]
    placed, w = place_mids(sides, jn, seen + tuple(warnings), p.integrity, p.limb.agree_radius)
    warnings += w
    for s in "lr":
        prof, q = sides[s].profile, placed[s]
        pos = prof.at(q.s) + front_offset(prof, q.s, p.limb.knee_front if kind == "leg" else p.limb.elbow_front)
        joints[f"{s}_{jn}"] = Joint(pos, q.confidence, "joint", q.source, tuple(q.corrections))
        if kind == "arm":
            # (from the elbow's section centre: the shoulder's rules were measured on it)
            sq, cf, src = shoulder_from_profile(body.V, body.F, body.masks, sides[s].name, prof, prof.at(q.s),
                                                 p.shoulder)
            conf = cf * joints[f"{s}_elbow"].confidence ** p.shoulder.elbow_confidence_exponent
            joints[f"{s}_shoulder"] = Joint(sq, conf, "joint", src)
    return joints, warnings, {sides[s].name: sides[s].s_end for s in "lr"}
