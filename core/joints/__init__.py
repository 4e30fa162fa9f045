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
   (:func:`_limb_candidates`).  Centroids are filtered across scales by the standard
   deviation of their positions (the track of nearest centroids at the other scales;
   position invariance).  K-means with the known number of joints (k = 2: elbow +
   wrist, knee + ankle; solved exactly in one dimension, :func:`kmeans_1d`) splits
   them; in each cluster the most stable pair of centroids across scales is averaged
   and re-projected onto the limb centre line (:func:`_cluster_limb`).  The clusters of k = 3 are kept as the
   "other clusters" the integrity step may choose from.
2. **Added geometric cues (why: on smooth or thin limbs the Tailor zones are often
   missing or merged with the junction, see the dev-body study in the report).**  The
   centre line of the limb chain is the barycentre of iso-lines of the geodesic
   distance from the trunk junction; planar sections perpendicular to it give the
   section profile (:func:`_limb_profile`).  Candidates for the knee / elbow are the
   perimeter narrowings between two bulges, the bend of the centre line (bent poses)
   and, with a lower weight, the weak bony prominence of a thin limb, each located
   between the profile stations (:func:`_extremum_centre`).  The upper segment
   starts at the root joint's projection on the straight line of the limb's first
   10 cm (:func:`_root_s`).  The wrist lies a little before the place where the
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
   is strong evidence).  Both sides are chosen together (:func:`_mid_pairs`,
   :func:`_choose_mids`): the left / right mismatch of the *segment lengths* is added
   (lengths match even when an asymmetric pose bends one side only).  Pairs of nearly
   equal cost share the joint (:func:`_pair_mean`, softmin weights): a near tie
   between two places a few centimetres apart gives a place between them, not a
   choice that jumps with the triangulation.  Implausible detections are corrected by
   the most plausible candidates, and every correction (symmetry re-choice,
   proportion outside range, fallback) is recorded on the joint and as a warning.
   A confidence per joint comes from the ratio term, the cue strength and agreement.
   The bones of both sides have the same lengths, so both knees (elbows) are then
   placed at one segment proportion, the cost-weighted mean of the two sides' own
   (:func:`_pool_proportions`): a side whose cue is weak follows the side whose cue
   is strong.

Roots, spine and head
---------------------
* **Shoulders**: one upper-arm radius under the top of the armpit junction loop
  (where the top of the upper arm meets the shoulder), perpendicular to the
  upper-arm line, and half a radius up the arm from the loop's centroid; a
  provisional shoulder (upper-arm direction from the centre line) starts the upper
  segment of the arm's proportion check.  When both upper arms
  are held alike the two shoulders are mirror-averaged across the mid-plane
  (:func:`_pool_shoulders`).  **Hips**: across, the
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
from .head_tips import _neck_axis, _tips_and_neck
from .limb_choice import _choose_mids, _cue_merged, _mid_pairs, _pair_mean, _pool_proportions
from .limbs import _boundary_s, _end_joint, _front_offset, _limb_profile, _mid_pool, _root_s
from .params import JointParams
from .plausibility import implausible
from .roots import _crotch_height, _hip_from_profile, _pool_shoulders, _shoulder_from_profile
from .spine import _spine, _spine_joints
from .tailor_cues import _limb_candidates, _tailor_mid_candidates, kmeans_1d
from .types import Joint, JointSet, _Limb, _part_mask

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


def find_joints(V, F, tailor_result, segmentation, annotation, params=None, fine=None):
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
    fine : tuple, optional
        ``(V_fine (N, 3) float, F_fine (M, 3) int, proxy_of_fine (N,) int)``: the
        full-resolution body surface in the same frame and, per vertex, its nearest
        vertex of ``V`` (the decimated proxy's).  When given, the tips (crown, hand and
        toe tips) are the ends of the full-resolution surface's caps and the ball
        of the foot its widest section: an extremal vertex or a section of a proxy is
        wherever the decimation happened to leave its few vertices (1M vs 20K versions
        of a body: tips up to 2 cm apart on the flat crown).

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
    warnings = []
    joints = {}
    N = vertex_normals(V, F)
    n_scales = labels.shape[1]

    masks = {n: _part_mask(annotation, n) for n in PART_NAMES}
    edges = edge_topology(F, len(V))[0]  # shared by the limbs' geodesic distances

    # ---- limbs: section profiles and Tailor candidates ------------------------
    limbs, profs, axes = {}, {}, {}
    for s in "lr":
        for kind, distal in (("arm", "hand"), ("leg", "foot")):
            name = f"{s}_{kind}"
            prof = _limb_profile(V, F, edges, masks, name, f"{s}_{distal}", p)
            profs[name] = prof
            poly = Polyline(prof.P)
            axes[name] = poly
            radius = float(np.median(prof.r[prof.r > 0])) if np.any(prof.r > 0) else 0.03
            # the limb plus the first part of the hand / foot (the wrist / ankle zone)
            dm = masks[f"{s}_{distal}"]
            region = masks[name].copy()
            if dm.any() and masks[name].any():
                td = poly.project(V[dm])[0]
                ext = float(np.max(td)) - float(np.min(td))
                near = td <= float(np.min(td)) + p.distal_margin * ext
                region[np.flatnonzero(dm)[near]] = True
            cand, pos = _limb_candidates(V, F, labels, p.feature_labels, region, poly, radius, p)
            limbs[name] = _Limb(name=name, side=s, kind=kind, axis=poly, radius=radius,
                                candidates=cand, cand_pos=pos)
    axes["neck"] = _neck_axis(V, masks, annotation, warnings)

    # ---- spine (back profile) -----------------------------------------------
    spine = _spine(V, F, N, labels, masks, axes, p, warnings)

    # ---- hips and shoulders -------------------------------------------------
    roots = {}
    crotch = _crotch_height(V, F, masks, spine["x0"], p)
    for s in "lr":
        roots[f"{s}_leg"] = _hip_from_profile(V, F, masks, profs[f"{s}_leg"], spine["x0"], p, masks[f"{s}_leg"],
                                              crotch)
        # provisional shoulder (upper-arm direction from the centre line) so that the
        # upper segment of the proportion check starts at the joint, not at the loop
        pa = profs[f"{s}_arm"]
        ok = np.isfinite(pa.c).all(1)
        k0 = int(np.flatnonzero(ok)[0]) if ok.any() else 0
        below = pa.at(pa.s[k0] + p.upper_arm_probe)
        roots[f"{s}_arm"] = _shoulder_from_profile(V, F, masks, f"{s}_arm", pa, below, p)

    # ---- limb joints: end joints, then the knee/elbow candidate pools -------------
    names_mid = {"arm": "elbow", "leg": "knee"}
    names_end = {"arm": "radiocarpal", "leg": "talocrural"}
    names_root = {"arm": "shoulder", "leg": "hip"}
    distal_of = {"arm": "hand", "leg": "foot"}
    for kind in ("arm", "leg"):
        pools, lens, ends = {}, {}, {}
        for s in "lr":
            name = f"{s}_{kind}"
            limb, prof = limbs[name], profs[name]
            rp, rc, rsrc = roots[name]
            joints[f"{s}_{names_root[kind]}"] = Joint(rp, rc, "joint", rsrc)
            root_s = _root_s(prof, rp, p) if p.root_line > 0 else float(limb.axis.project(rp[None])[0][0])
            s_bound = _boundary_s(V, masks, prof, name, f"{s}_{distal_of[kind]}")
            s_end, conf_end, src_end, i_min, notes = _end_joint(prof, kind, s_bound, p)
            tmid, tend = _tailor_mid_candidates(limb, prof, root_s, s_end, n_scales, p)
            pool = _mid_pool(prof, kind, root_s, s_end, i_min, tmid, p)
            if any(abs(c.s - s_end) < p.tailor_support * prof.r[i_min] for c in tend):
                conf_end = min(1.0, conf_end + 0.2)
            for nt in notes:
                warnings.append(f"{name}: {nt}")
            jn = names_end[kind]
            joints[f"{s}_{jn}"] = Joint(prof.at(s_end), conf_end, "joint", src_end,
                                        tuple(nt for nt in notes if nt.startswith(jn[:4])))
            pools[s], lens[s], ends[s] = pool, (root_s, s_end), (s_end, i_min)
            limb.joints["pool"] = pool
            limb.joints["end_s"] = s_end
        pairs = _mid_pairs(pools, lens, p)
        chosen = _choose_mids(pools, lens, p, pairs)
        placed = {}
        for s in "lr":
            name = f"{s}_{kind}"
            prof, jn = profs[name], names_mid[kind]
            root_s, s_end = lens[s]
            c, by_sym = chosen[s]
            rejected = None
            if c is not None and c.ratio_term > p.max_ratio_term:
                # integrity: a candidate this far off the control-skeleton proportion is
                # no knee/elbow (a bulge of the shin 10 cm below the knee on one scan)
                rejected, c = c, None
            corr = []
            ratio = p.leg_ratio if kind == "leg" else p.arm_ratio
            if c is None:
                s_mid = root_s + (s_end - root_s) / (1.0 + ratio)
                msg = f"{jn}: no section narrowing, bend or stable Tailor cluster; placed by the " \
                      f"control-skeleton proportion"
                if rejected is not None:
                    msg = (f"{jn}: integrity: the best candidate ({rejected.cue}) is "
                           f"{rejected.ratio_term:.1f} tolerances off the control-skeleton proportion; "
                           f"placed by the proportion")
                warnings.append(f"{name}: {msg}")
                corr.append(msg)
                conf, src = 0.2, "control-skeleton proportion (no cue)"
            else:
                if p.pair_temperature > 0:
                    # near-ties between pairs (the narrowing above the elbow against the
                    # bony prominence at it, 4 cm apart) share the joint
                    s_mid = _pair_mean(pairs, 0 if s == "l" else 1,
                                       lambda q, pool=pools[s]: _cue_merged(q, pool, p), p.pair_temperature)
                else:
                    s_mid = _cue_merged(c, pools[s], p)
                cues = {c.cue} | {q.cue for q in pools[s] if q.cue != c.cue
                                  and abs(q.s - c.s) < p.agree_radius * prof.r[prof.index(c.s)]}
                src = {"narrowing": "narrowest section between the two bulges", "bend": "bend of the limb axis",
                       "tailor": "Tailor Blend/Dip cluster (K-means, stable pair)",
                       "bulge": "bony prominence between the narrowings",
                       "mirror": "the other side's segment proportion (symmetry)"}[c.cue]
                if len(cues) > 1:
                    src += " + " + ", ".join(sorted(cues - {c.cue}))
                rt = abs(np.log(((s_end - s_mid) / max(s_mid - root_s, 1e-6)) / ratio)) / p.ratio_tolerance
                conf = float(np.clip(np.exp(-rt) * (0.4 + 0.3 * c.strength + 0.3 * c.agree), 0.05, 1.0))
                if c.cue == "bulge" and not any(q.cue not in ("bulge", "mirror") and q.ratio_term <= 1.0
                                                for q in pools[s]):
                    msg = (f"{jn}: integrity: no narrowing, bend or Tailor cluster with plausible "
                           f"proportions; the bony prominence between the narrowings was used")
                    warnings.append(f"{name}: {msg}")
                    corr.append(msg)
                other = "right" if s == "l" else "left"
                if c.cue == "mirror":
                    msg = (f"{jn}: integrity (symmetry): no candidate of this side has plausible proportions; "
                           f"placed by the segment proportion of the {other} side")
                    warnings.append(f"{name}: {msg}")
                    corr.append(msg)
                elif by_sym:
                    msg = (f"{jn}: integrity (symmetry): the most plausible candidate alone was replaced by "
                           f"the {c.cue} candidate whose segment lengths match the {other} side")
                    warnings.append(f"{name}: {msg}")
                    corr.append(msg)
                if rt > 1.0:
                    msg = (f"{jn}: lower/upper ratio {(s_end - s_mid) / max(s_mid - root_s, 1e-6):.2f} "
                           f"outside the control-skeleton range")
                    warnings.append(f"{name}: {msg}")
                    corr.append(msg)
            placed[s] = (s_mid, conf, src, corr, c)
        _pool_proportions(placed, lens, p)
        for s in "lr":
            name, prof, jn = f"{s}_{kind}", profs[f"{s}_{kind}"], names_mid[kind]
            s_mid, conf, src, corr, _ = placed[s]
            for msg in corr:  # (the shared proportion's move is reported here)
                if not any(msg in w for w in warnings):
                    warnings.append(f"{name}: {jn}: {msg}")
            limbs[name].joints["mid_s"] = s_mid
            q = prof.at(s_mid) + _front_offset(prof, s_mid, p.knee_front if kind == "leg" else p.elbow_front)
            joints[f"{s}_{jn}"] = Joint(q, conf, "joint", src, tuple(corr))
            if kind == "arm":
                # (from the elbow's section centre: the shoulder's rules were measured on it)
                q, cf, src = _shoulder_from_profile(V, F, masks, name, prof, prof.at(s_mid), p)
                joints[f"{s}_shoulder"] = Joint(q, cf * joints[f"{s}_elbow"].confidence ** 0.5, "joint", src)

    _pool_shoulders(joints, spine["x0"], p)

    # ---- tips, neck, head -----------------------------------------------------
    _tips_and_neck(V, F, masks, axes, joints, limbs, p, warnings, spine["x0"], fine)

    # the ankle between the malleoli, behind and medial of the shank section's centre
    # (after the feet: their axis and tips were measured from the section centre)
    for s in "lr":
        prof, J0 = profs[f"{s}_leg"], joints[f"{s}_talocrural"]
        s_end = limbs[f"{s}_leg"].joints["end_s"]
        off = _front_offset(prof, s_end, p.ankle_front) + _front_offset(
            prof, s_end, p.ankle_medial, (-1.0 if s == "l" else 1.0, 0.0, 0.0))
        joints[f"{s}_talocrural"] = Joint(J0.position + off, J0.confidence, J0.kind, J0.source, J0.corrections)

    # ---- spine joints -----------------------------------------------------------
    _spine_joints(V, masks, spine, joints, p, warnings)
    return JointSet(joints=joints, warnings=tuple(warnings))
