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
from dataclasses import dataclass, field

import numpy as np

from .errors import SkelexError
from .geometry import (Polyline, catmull_rom, geodesic_distance, iso_centres, plane_sections, running_mean,
                       sagittal_cut_depths, sphere_fit, unit)
from .mesh import edge_topology, face_regions, vertex_normals
from .parts import PART_NAMES

# Tailor label codes (core/tailor.py; paper Table 1), repeated here so that this
# module only depends on the TailorResult arrays.
_DIP, _BLEND = 3, 4



@dataclass(frozen=True)
class JointParams:
    """Parameters of joint location (paper section 4.2; NOTES.md sections 3 and 5)."""

    feature_labels: tuple = (_BLEND, _DIP)
    """Tailor labels whose uniform regions are joint candidates (section 4.2: "regions
    whose vertices have a uniform label of type blends or dips")."""

    distal_margin: float = 0.35
    """Fraction of the hand/foot extent (along the limb centre line) added to the limb
    for the Tailor candidates, so the wrist/ankle zone is included but not the
    fingers / toes (reconstructed)."""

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

    leg_ratio: float = 1.03
    """Expected lower/upper leg ratio, measured as the joints measure it: along the leg's
    centre line from the hip's projection to the ankle (section 4.2 integrity check).
    The paper's control skeleton uses 0.95; the ground-truth knees of the 19 dev bodies
    lie at 1.00-1.18 on that line (median 1.03, log s.d. 0.045; Drillis & Contini's
    shank/thigh is 1.0).  0.95 pulled the choice towards candidates below the knee:
    knee error 1.23 -> 1.13 cm (clean and 0.2 mm noise draws), and a near-tie on dev14
    that moved both knees 7 cm under 0.2 mm of noise is gone."""

    arm_ratio: float = 1.0
    """Expected lower/upper arm ratio, measured the same way (shoulder to wrist along the
    arm's centre line).  The paper uses 0.90; the dev bodies' ground truth lies at
    0.86-1.21 (median 1.03, log s.d. 0.094): elbow error 1.38 -> 1.21 cm (1.02: 1.18, but
    an elbow near-tie flips by 5 cm under noise)."""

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

    spine_extremum_tol: float = 0.005
    """Back-profile samples within this depth (metres) of an extremum share it (see
    :func:`_soft_extremum`)."""

    spine_extremum_gap: int = 3
    """... and that run of samples goes on across notches of at most this many samples
    (about 2 cm of back) outside the tolerance: a one-sample notch in the flat upper
    back cut the run, the kyphosis jumping 3.7 cm between a 1M and a 20K version of one
    body (vt10 shifts on 12 dev bodies 3.2 cm at most -> 1.3; vt10 error 2.63 -> 2.72
    cm; measured when the profile was the most posterior vertex per height bin -- the
    exact cuts of :func:`_back_profile` are smoother, the gap was kept)."""

    spine_windows: tuple = ((-0.15, 0.25), 0.6, 0.1)
    """Anatomical ranges of the back-profile extrema, in fractions of the hips-to-neck
    span: the basin's range, the lordosis' upper bound, the kyphosis' least height
    above the lordosis (see :func:`_spine_extrema`)."""

    spine_depth: float = 0.30
    """Spine joints lie this fraction of the trunk depth in front of the back surface
    (the control spine runs inside the torso, a few cm in front of the vertebrae;
    bodies README); used where no level-specific depth below applies."""

    sacroiliac_depth: float = 0.47
    """Sacroiliac depth as a fraction of the trunk section depth from the back surface:
    the pelvis centre lies deep behind the flat sacrum (dev bodies, measured at the
    true height: 0.39-0.54)."""

    lumbar_depth: float = 0.19
    """vl5 and vl1 depth fraction from the back surface (dev bodies: 0.11-0.27; the
    belly makes the lumbar section deep in front of the spine)."""

    thoracic_depth: float = 0.25
    """vt10 depth fraction from the back surface (dev bodies: 0.09-0.39, lower on
    male chests)."""

    cervical_depth: float = 0.35
    """vt1 depth fraction from the back surface at the neck base (dev bodies:
    0.28-0.41)."""

    profile_step: float = 0.005
    """Spacing (metres) of the cross-sections cut along each limb's centre line
    (reconstructed: well below the size of the narrowings, about a vertex spacing)."""

    foot_turn_deg: float = 40.0
    """The foot begins where the leg centre line turns below this elevation (degrees
    above horizontal): the leg axis meets the horizontal foot (section 4.2 cue)."""

    foot_turn_rel_deg: float = 35.0
    """... or where it has turned by this angle from the shank direction (a lifted or
    pointed foot; reconstructed: the foot is at 60-90 deg to the shank)."""

    shank_probe: float = 3.0
    """The shank direction is taken this many section radii above the annotated foot
    boundary."""

    end_window: float = 4.0
    """The wrist/ankle narrowing is searched up to this many section radii before the
    hand boundary / foot turn (reconstructed)."""

    end_after: float = 1.5
    """... and this many radii after the annotated hand boundary."""

    ankle_widening: float = 1.25
    """The ankle centre is where the section, past the narrowest shank section, has
    widened by this factor into the heel and instep (dev bodies: 1.12-1.39 at the
    ground-truth ankle, i.e. 1.1-2.6 radii below the narrowest section)."""

    wrist_offset: float = 0.45
    """Where the forearm section never widens by ``wrist_widening`` towards the hand:
    the wrist centre lies this many section radii distal of the narrowest forearm
    section (dev bodies: 0.2-0.85; the narrowest section is the distal end of the
    forearm, the radiocarpal joint just beyond it)."""

    wrist_widening: float = 1.08
    """The wrist centre is ``wrist_before`` section radii before the place where the
    section, past the narrowest forearm section, has widened by this factor into the
    hand (interpolated between stations).  The forearm ends in a long flat minimum
    whose middle is ill-defined (a 1M remake of dev05: perimeters within 0.5 cm of the
    least over 3.5 cm, the wrist 2.0 cm short of the ground truth, the 20K version's
    0.3 cm), while the widening into the palm is steep.  Along the arm, on the 19 dev
    bodies' 38 wrists, the wrist error was 0.40 cm on average (sd 0.45) from the
    narrowest section, 0.16 (sd 0.2) from the widening.  0 = from the narrowest
    section."""

    wrist_before: float = 0.4
    """See ``wrist_widening`` (dev bodies: the ground-truth wrist 0.41 radii, sd 0.11,
    before the widening by 1.08)."""

    knee_offset: float = 0.6
    """The knee centre lies this many section radii proximal of the narrowest section
    between thigh and calf (dev bodies: 0.1-0.8; the narrowest section is the top of
    the shin, just below the femoral condyles)."""

    elbow_offset: float = 0.25
    """The elbow centre lies this many section radii proximal of the narrowest section
    between the upper arm and the forearm bulge (dev bodies: -0.5..+0.9)."""

    knee_front: float = 0.1
    """The knee centre lies this many section radii in front of the section centre
    (towards the body's front, perpendicular to the leg): the hinge is in the femoral
    condyles, the section centre is pulled back by the calf and the hollow of the knee.
    19 dev bodies: the knees were 0.52 cm behind the ground truth on average; with 0.1
    the mean error is 1.14 -> 1.05 cm (better on 13 of the 19 bodies; 0.05-0.35 cm worse
    on the thin and the old thin ones)."""

    elbow_front: float = -0.2
    """The elbow centre lies this many section radii in front of the section centre
    (negative: behind it, towards the olecranon; the biceps pull the section centre
    forward).  Dev bodies: the elbows were 0.81 cm in front of the ground truth; with
    -0.2 the error is 1.19 -> 0.98 cm (better on 13 of the 19 bodies, the male ones by
    0.2-0.7 cm; 0.15-0.35 cm worse on the six average and obese female ones, whose elbow
    centre is nearer the section centre).  The shoulder is still found from the
    section centre."""

    ankle_front: float = -0.1
    """The ankle (talocrural) centre lies this many shank section radii in front of the
    section centre at the ankle (negative: behind it).  Dev bodies: the ground truth
    lay 0.39 cm behind and 0.40 cm medial of the section centre on all 19 (the
    tibia and the axis between the malleoli are medial and posterior of the centre of
    the shank section with the foot's tendons in front); with -0.1 / 0.1 the ankle
    error is 0.91 -> 0.73 cm."""

    ankle_medial: float = 0.1
    """The ankle centre lies this many section radii medial of the section centre
    (towards the mid-plane); see ``ankle_front``."""

    min_half_width: float = 1.2
    """A narrowing is a minimum of the section perimeter over +-this many radii."""

    mid_margin: float = 1.5
    """Knee/elbow candidates are kept this many radii away from the root and the end."""

    bend_half_width: float = 2.0
    """The bend of the axis is measured over +-this many radii."""

    bend_min_deg: float = 25.0
    """A bend of the axis above this angle marks the elbow/knee directly (bent poses);
    below it the limb is straight and only the narrowing counts."""

    prominence_weight: float = 0.5
    """Weight of a narrowing's depth against the control-skeleton ratio when choosing
    among several narrowings (integrity check, section 4.2)."""

    tailor_support: float = 1.5
    """Stable Tailor Blend/Dip candidates within this many radii of a joint raise its
    confidence (the paper's cue, used as corroboration)."""

    crotch_band: float = 0.02
    """Half-width (metres) of the mid-plane strip whose lowest trunk vertex starts the
    crotch search."""

    crotch_window: tuple = (0.08, 0.03)
    """How far below and above that vertex (metres) the mid-plane cut is searched for
    the crotch (dev bodies: the crotch is 0.3-6 cm below it, 6 cm with a crotch hole)."""

    hip_probe_m: float = 0.03
    """The thigh section measured for the hip is cut this far (metres) below the
    crotch: the first section of the thigh as a tube of its own."""

    hip_rise: float = 0.95
    """The hip centre lies this many thigh radii above the crotch (dev bodies:
    0.75-1.24; the femoral head sits in the pelvis above the thigh junction)."""

    hip_rise_fold: float = 0.62
    """The same above the lowest trunk vertex, where the crotch cannot be cut on the
    mid-plane (thighs touching there)."""

    hip_depth_back: float = 0.35
    """... and this many thigh radii behind the thigh section centre (dev bodies:
    0.15-0.75: the femoral head is behind the bulk of the thigh)."""

    hip_depth_fraction: float = 0.45
    """The hip centre lies this fraction of the body depth (back to front of the trunk
    and thigh section at the hip height, on that side) in front of the back (dev
    bodies: 0.37-0.51; the femoral head sits slightly behind the middle)."""

    hip_slab: tuple = (0.04, 0.015)
    """Half-width across and half-height (metres) of that section's slab."""

    hip_cut_offsets: tuple = (-0.02, -0.01, 0.0, 0.01, 0.02)
    """Heights (metres, relative to the probe height) of the horizontal thigh cuts whose
    median centre gives the hip's across position."""

    shoulder_inset: float = 0.3
    """The shoulder centre lies on the upper-arm line extended this many upper-arm
    radii beyond the armpit junction loop, into the trunk (dev bodies: the ground
    truth lies within 1.5 cm of that line, -1..+1 radii around the junction)."""

    narrowing_prominence: float = 0.002
    """A perimeter minimum is a narrowing when it is at least this fraction of the
    median perimeter below the lower of its two neighbouring maxima."""

    knee_narrowing_prominence: float = 0.01
    """The same for the knee: a narrowing of the leg shallower than this fraction of the
    median perimeter is no knee cue.  The thigh/shin narrowing at the knee is 10-25 %
    deep; at 0.002 the triangulation alone made new 0.5-1 % minima near the proportion
    prior, which won and moved both knees by 6-7 cm (dev14 with 0.2 mm of vertex
    noise).  19 dev bodies, clean and with three 0.2 mm noise draws: knee error 1.37
    -> 1.23 cm, worst joint shift under the noise 0.82 -> 0.60 cm, measured with the
    paper's leg ratio 0.95; with ``leg_ratio`` 1.03 the proportion term no longer
    favours those dips and 0.002 / 0.01 measure alike (knees 1.11 / 1.13 cm, shift 0.48
    / 0.47 cm).  The elbow's narrowings are often that shallow (0.01 for the arms too:
    elbows 1.38 -> 1.51 cm)."""

    narrowing_level: float = 0.0
    """A narrowing is located at the centroid of its basin up to this fraction of its
    depth (:func:`_extremum_centre`); 0 = the vertex of the parabola through its lowest
    station and its neighbours (between the stations, not on one of them).  A basin
    centroid (0.5) is biased towards the thigh on the tapering leg and moved dev08's
    knees 3 cm apart between the 20K and 1M versions of the body."""

    bulge_level: float = 0.7
    """A bulge is located at the centroid of its peak down to this fraction of its
    height.  The bony prominence is broad and flat: its highest station moved 1-1.4 cm
    along the arm between the 20K and 1M versions of a body (dev10, dev16 elbows).
    With 0.7 (and the parabola for the narrowings), 12 dev bodies at 20K vs 1M: worst
    joint shift per body 0.96 -> 0.80 cm on average, 1.41 -> 1.22 at most; 19 bodies,
    clean and with three 0.2 mm noise draws: limb error 1.067 -> 1.060 cm, knees 1.03 ->
    1.00, worst shift under the noise 0.48 / 1.40 -> 0.48 / 1.23 cm."""

    bulge_half_width: float = 0.6
    """A weak local maximum of the section perimeter over +-this many radii (the bony
    elbow/knee between the two narrowings of a thin limb) is a candidate too."""

    bulge_weight: float = 0.2
    """Weight of such a bulge's relative height (weaker evidence than a narrowing)."""

    tailor_kmax: int = 3
    """Tailor candidates: the clusters of K-means with k = 2 (the paper's number of
    joints per limb) and of finer partitions up to this k (the "other clusters" the
    integrity check chooses from, section 4.2)."""

    tailor_weight: float = 0.5
    """Weight of a Tailor cluster's stability across scales (pair displacement, number
    of scales) against the proportion term when choosing the knee/elbow."""

    agree_radius: float = 1.5
    """Two independent cues (a Tailor cluster, a narrowing, a bend) within this many
    section radii agree on the joint (reconstructed: about the size of the joint zone)."""

    agree_weight: float = 0.5
    """Weight of the agreement between independent cues."""

    cue_merge_radius: float = 0.03
    """Knee/elbow candidates of one limb within this distance (metres, along the limb)
    of the chosen one are averaged with it, weighted by ``exp(-cost / temperature)``."""

    cue_merge_temperature: float = 0.3
    """Temperature of that weighting (cost units)."""

    tailor_place_weight: float = 0.05
    """Relative weight of a Tailor cluster's place in that average: a Tailor cluster
    vouches for the place (its stability lowers the cost) but its centroid is a coarse
    measure of it (a K-means centre of labelled vertices, which moved 1-4 cm along the
    leg between triangulations of one body while the narrowing moved 0.5 cm).  On 14
    clean dev bodies remade at 20K vertices in four vertex orders, the largest knee
    move between the orders: 0.78 -> 0.56 cm on average, the knee error 1.00 -> 0.96 cm;
    elbows 0.72 -> 0.62 cm (1 -> 0.25).  0.25 -> 0.05 (with ``pair_temperature`` 0.2 ->
    0.4), same bodies: the largest joint move per body between the four orders 0.83 ->
    0.75 cm on average, between a 20K and a 1M remake 0.83 -> 0.69 (2.76 -> 1.60 at
    most: dev05's elbows, whose Tailor cluster came and went between the narrowing and
    the bony prominence 5 cm below); the 19-body evaluation unchanged (limb mean 1.00
    -> 1.01 cm, worst body 1.48 -> 1.42).  0: a Tailor cluster places a joint only
    where no other cue lies within ``cue_merge_radius``."""

    symmetry_weight: float = 1.0
    """Weight of the left/right segment-length mismatch (in ``symmetry_tolerance``
    units) when the knee/elbow pair is chosen (section 4.2: the first skeleton "is
    not necessarily symmetric")."""

    pair_temperature: float = 0.4
    """Knee/elbow pairs whose cost (ratio-tolerance units) is within a few of this of the
    least share the joint (:func:`_pair_mean`, softmin weights): when a narrowing above
    the elbow and the bony prominence at it cost nearly the same, the choice between
    them flipped with the triangulation and moved both elbows by 4 cm (dev10 remade at
    288K vertices; 1.8-2.0 cm off with the shared place, 3.8-4.1 with the choice).
    On the 19 dev bodies with three 0.2 mm noise draws each: limb error 1.054 -> 1.042
    cm, worst joint shift per draw 0.51 -> 0.47 cm on average, 4.86 -> 2.36 at most.
    0.2 -> 0.4 with ``tailor_place_weight`` 0.05 (see there; 0.4 alone: worst body of the
    evaluation 1.48 -> 1.42 cm, limb mean unchanged).  0 = the least-cost pair alone."""

    mirror_cost: float = 1.0
    """Cost (ratio-tolerance units) of placing a knee/elbow by mirroring the other
    side's segment proportion, for a limb none of whose own candidates is plausible
    (integrity check, section 4.2: the bones of both sides have the same lengths,
    whatever the pose)."""

    symmetric_pool_temperature: float = 1.0
    """The two knees (elbows) are placed at one segment proportion (the bones of both
    sides have the same lengths): the cost-weighted mean, ``exp(-cost / temperature)``,
    of the two sides' chosen proportions (integrity check, section 4.2).  A side whose
    cue is weak then follows a side whose cue is strong (a Tailor cluster found on one
    knee only, depending on the triangulation).  0 = each side keeps its own."""

    shoulder_pool_deg: float = 10.0
    """Upper arms held alike (directions within this many degrees, one mirrored): the
    two shoulders are mirror-averaged across the mid-plane (:func:`_pool_shoulders`);
    0 = off."""

    max_ratio_term: float = 1.5
    """A chosen knee/elbow candidate more than this many ratio tolerances off the
    control-skeleton proportion is rejected (integrity check): the joint is placed by
    the proportion, flagged, with a low confidence (the 408 choices on the dev bodies and
    their degraded, remeshed and 1M versions: at most 1.32, median 0.36)."""

    mirror_min_ratio_term: float = 2.0
    """Mirroring is considered only when every narrowing, bend and Tailor candidate of
    the side is this many ratio tolerances off the control-skeleton proportion (the
    real lower/upper ratios of the dev bodies span 0.88-1.08 arms, 1.00-1.18 legs, so
    a candidate one tolerance off may well be right)."""

    crown_fit_radius: float = 0.03
    """The crown is the apex of the paraboloid fitted to the head surface within this
    distance (metres; across and below) of its highest vertex, when that apex is a
    maximum within the same distance (0 = the highest vertex itself).  The highest
    vertex alone is wherever a triangulation happened to put one on the flat top of
    the head: 1M vs 20K versions of the dev bodies 2.3 cm apart at most -> 0.7; crown
    error on the dev bodies 0.76 -> 0.73 cm."""

    wrist_min_tol: float = 0.01
    """The narrowest forearm section is the weighted mean station of the run of
    stations whose perimeter is within this fraction of the least one
    (:func:`_soft_extremum`): the forearm's taper ends in a shallow minimum whose single
    lowest station jumped between triangulations (10 dev bodies, 1M vs 20K wrists up
    to 1.24 cm apart -> 0.66).  0 = that lowest station."""

    skullbase_depth: float = 0.37
    """The skull base lies this fraction of the head depth (back of the head to the
    chin, at the chin height) in front of the back of the head (dev bodies: 0.34-0.39;
    the atlanto-occipital joint is behind the jaw, in the posterior half of the head)."""

    skullbase_strip: float = 0.015
    """Half-width (metres) of the mid-sagittal strip whose front profile gives the chin."""

    skullbase_slab: float = 0.01
    """Half-height (metres) of the slab at the chin height measured for the head depth
    (wide enough to hold vertices of sparse scans)."""

    root_line: float = 0.10
    """The root joint of a limb (hip, shoulder) lies off the limb's centre line, before
    its start: its arc length is its projection on the straight line fitted to this
    length (metres) of the centre line (:func:`_root_s`), not on the curved start of
    the line (0 = the old projection on the centre line, extended straight beyond its
    first segment).  12 dev bodies at 20K vs 1M vertices: worst joint shift per body
    0.85 -> 0.74 cm on average, 1.56 -> 1.03 at most (elbows that flipped with the arm's
    upper length); limb error unchanged (1.046 / 1.048 cm on the 19 bodies)."""

    root_line_skip: float = 0.02
    """The fitted stretch starts this far (metres) from the start of the centre line."""

    upper_arm_probe: float = 0.10
    """Before the elbow is known, the upper-arm direction is taken from the arm
    junction to the centre line this far (metres) down the arm."""

    shoulder_drop: float = 1.0
    """The shoulder centre lies this many upper-arm radii below the top of the armpit
    junction loop, perpendicular to the upper-arm line (dev bodies: 0.7-1.2; the
    humeral head is about one arm radius under the deltoid surface)."""

    shoulder_along_arm: float = 0.5
    """Along the upper arm the shoulder centre lies this many upper-arm radii up the arm
    (towards the trunk) from the centroid of the armpit junction loop (whose top gives
    its height, ``shoulder_drop``).  19 dev bodies, clean and with three 0.2 mm noise
    draws: shoulder error 1.61 -> 1.54 cm, the worst joint shift under the noise 0.48 /
    1.23 -> 0.42 / 0.76 cm (mean / max; the shoulder's own 0.31 / 1.23 -> 0.28 / 0.76);
    0.35: 1.66 cm, 0.65: 1.61."""

    shoulder_chest_offset: float = 0.04
    """For an elevated arm, the shoulder centre lies on the upper-arm centre line this
    far (metres) lateral of the chest wall below the armpit (the humeral head sits on
    the glenoid, lateral of the ribcage; dev bodies 2.5-5.5 cm, pose invariant: the
    same body in A and T pose gives the same offset)."""

    shoulder_chest_band: tuple = (0.06, 0.10)
    """Height band (metres below the armpit) where the chest wall is measured."""

    shoulder_front: float = 0.08
    """Front to back, the shoulder centre of a lowered arm lies on the upper-arm centre
    line (a line fitted to the upper-arm sections, extended into the junction), this
    many upper-arm radii in front of it (14 clean dev bodies: the ground-truth joint
    lies 0.05 (sd 0.12) radii, 0.5 cm (sd 0.65), in front of the line, the muscular
    bodies 1.2-1.6 cm).  The centroid of the armpit junction loop, used before, moved
    0.4-2.7 cm front to back between triangulations of one body: the label boundary it
    follows runs 1-2 cm differently round the arm."""

    shoulder_elevation: tuple = (55.0, 85.0)
    """Arm elevation (degrees from hanging) over which the shoulder moves from the
    armpit-loop rule (lowered / A pose: the loop top is the acromion) to the chest-wall
    rule (T pose, raised arm: the arm tube ends lateral of the joint and the loop top
    slides along the trapezius).  Blended in between (smoothstep)."""

    foot_ball_range: tuple = (0.45, 0.9)
    """Part of the ankle-to-tip length searched for the ball of the foot (the widest
    section: the metatarsophalangeal joints)."""

    foot_ball_stations: int = 19
    """Number of cuts across the foot over that range."""

    foot_tip_halfwidth: float = 0.015
    """The forefoot tip is sought among the foot vertices within this distance
    (metres) of the foot's long axis (ankle -> ball of the foot)."""

    tip_cap_depth: float = 0.005
    """The hand and forefoot tips: the surface points within this depth (metres) of the
    farthest one along the hand (foot) direction form the cap whose centre, carried
    to the farthest depth, is the tip (:func:`_cap_tip`).  The farthest vertex alone
    lies anywhere across the cap within half an edge of the true end: between a 20K
    and a 1M remake of 14 dev bodies the hand tips moved 0.34 cm on average, 0.20-0.22
    with the cap (foot tips 0.26 -> 0.19-0.20), and came nearer the ground truth
    (hand 0.55 -> 0.38-0.44 cm, foot 0.28-0.32 -> 0.26-0.27).  Deeper caps take in the
    neighbouring fingers and toes (12 mm: foot tips 0.62 cm from the ground truth);
    0 = the farthest vertex."""

    skull_cap_fraction: float = 0.4
    """Top part of the head's height fitted by a sphere (the skull dome) when the crown
    is sought (section 4.2 sites; dev bodies: the cap above the ears, 0.3-0.5)."""

    foot_ball_tol: float = 0.002
    """Foot sections within this (metres) of the widest one share the ball of the foot
    (their weighted mean place along the foot)."""

    skullbase_chin_tol: float = 0.002
    """Front-profile bins within this (metres) of the chin's most anterior one share the
    chin height (their weighted mean; the single most anterior bin jumped with the
    triangulation)."""

    skull_hole_gap: float = 0.005
    """The crown is taken on the fitted dome, not on the mesh, when the dome rises more
    than this above the highest head vertex (m): scans often miss the top of the head
    (bodies README); dev scans with a hole: 1-3 cm."""

    vl5_fraction: float = 0.39
    """vl5 height between the hips' height and the dorsal maximum of the back profile
    (the curvature extremum at the shoulder blades, section 4.2).  The lumbar minimum
    (the paper's middle joint, the deepest point of the lordosis) is not vl5: the dev
    ground truth lay 1.3-4.9 cm above it on the male bodies and 4.1-5.0 cm below it on
    the female ones (3.8 cm mean height error); the fraction 0.39 has s.d. 0.057 on the
    19 dev bodies (2.2 cm)."""

    vl1_fraction: float = 0.575
    """vl1 height between the hips' height and the dorsal maximum (dev bodies: s.d.
    0.036, 1.2 cm mean height error; between the lumbar minimum and the dorsal maximum
    it was 2.3 cm)."""

    vt10_fraction: float = 0.92
    """vt10 height between the hips' height and the dorsal maximum: just below the
    dorsal maximum (dev bodies: s.d. 0.043, 1.3 cm mean height error; between the
    lumbar minimum and the dorsal maximum 1.5 cm)."""

    sternoclavicular_drop: float = 0.38
    """The sternoclavicular joint lies this far below the base of the neck axis per unit
    of lateral distance from it to the shoulder (the clavicle rises from the sternum to
    the shoulder).  Dev ground truth: 0.38, s.d. 0.056 (1.0 cm); it was 0.25 (the
    joints 2.5 cm too high on average)."""

    sternoclavicular_across: float = 0.13
    """...and this fraction of the way from the mid-plane to the shoulder (dev: 0.13,
    s.d. 0.02)."""

    sternoclavicular_front: float = 0.006
    """...and this far (metres) in front of the neck axis base (dev: 0.6 cm, s.d. 0.55).
    The three together: sternoclavicular error 1.66 -> 1.18 cm on the 19 dev bodies."""

    vc4_fraction: float = 0.7
    """vc4 (4th cervical vertebra) along the neck from vt1 to the skull base.  Measured
    on the 19 dev bodies with vt1 at the base of the neck axis: 0.5 (the middle of the
    seven cervical vertebrae) 2.2 cm error, 0.6 1.1, 0.7 0.64, 0.8 1.5 (the skull base
    sits at the chin height, and the cervical column leans forward into the skull)."""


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

# --------------------------------------------------------------------------- #
# limbs
# --------------------------------------------------------------------------- #

@dataclass
class _Limb:
    name: str            # 'l_arm', ...
    side: str            # 'l' / 'r'
    kind: str            # 'arm' / 'leg'
    axis: Polyline
    radius: float        # typical tube radius, metres
    candidates: np.ndarray   # (c, 4): t, scale index, region size, stability (track std)
    cand_pos: np.ndarray     # (c, 3) centroid positions
    joints: dict = field(default_factory=dict)   # 'mid'/'end' -> (t, confidence, source)


def _limb_candidates(V, F, tr_labels, feature_labels, region_mask, poly, radius, p):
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
_KMEANS_MATRIX_MAX = 1500


def kmeans_1d(x, k):
    """Exact K-means of scalars: the partition of ``x (n,)`` into ``k`` clusters of least
    within-cluster sum of squares.

    In one dimension the clusters of an optimal partition are intervals of the sorted
    values, so dynamic programming over the split points finds the global optimum
    (``O(k n^2)``; the limbs have 8-65 candidates).  Lloyd's iterations
    (scikit-learn's ``KMeans``, 4 seeded starts) stopped at a local optimum in 7 of the
    152 fits of the 19 dev bodies and cost 8-15 ms per fit, against well under 1 ms.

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
    C = cost(idx[:, None], idx[None, :]) if n <= _KMEANS_MATRIX_MAX else None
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


# --------------------------------------------------------------------------- #
# limb cross-section profile (geometric cues of section 4.2's joint zones)
# --------------------------------------------------------------------------- #

@dataclass
class _Profile:
    """Cross-section profile of a limb chain (limb + hand/foot), root to tip.

    ``s (k,)`` arc length from the trunk junction, ``P (k, 3)`` centre-line points,
    ``T (k, 3)`` unit tangents, ``c (k, 3)`` planar section centres, ``per (k,)``
    section perimeters (0 where no section was cut), ``r (k,)`` mean section radii.
    """

    s: np.ndarray
    P: np.ndarray
    T: np.ndarray
    c: np.ndarray
    per: np.ndarray
    r: np.ndarray

    def at(self, sq):
        """Section centre at arc length ``sq`` (interpolated; the centre line where no section)."""
        i = int(np.clip(np.searchsorted(self.s, sq), 1, len(self.s) - 1))
        w = float(np.clip((sq - self.s[i - 1]) / max(self.s[i] - self.s[i - 1], 1e-12), 0.0, 1.0))
        q = []
        for j in (i - 1, i):
            q.append(self.c[j] if np.isfinite(self.c[j]).all() else self.P[j])
        return (1 - w) * q[0] + w * q[1]

    def index(self, sq):
        return int(np.clip(np.searchsorted(self.s, sq), 0, len(self.s) - 1))


def _edges(F):
    return np.vstack([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])


def _limb_profile(V, F, edges, masks, limb, distal, p):
    """Centre line (iso-line barycentres of the geodesic distance from the trunk
    junction) and planar cross-sections of a limb chain (limb + hand/foot); ``edges
    (e, 2)``: the unique edges of ``F`` (:func:`core.mesh.edge_topology`)."""
    from scipy.spatial import cKDTree

    chain = masks[limb] | masks[distal]
    E = _edges(F)
    sources = np.unique(E[chain[E[:, 0]] & masks["trunk"][E[:, 1]], 0])
    if sources.size == 0:
        # no shared edge with the trunk (gap in the annotation): the chain vertices nearest the trunk
        d, _ = cKDTree(V[masks["trunk"]]).query(V[chain])
        sources = np.flatnonzero(chain)[d <= np.percentile(d, 2)]
    dist = geodesic_distance(V, edges, chain, sources)
    if not np.isfinite(dist).sum() > 20:
        raise SkelexError(f"joints: the {limb.replace('_', ' ')} is not a connected surface; "
                          f"its joints cannot be located.")
    step = p.profile_step
    # iso-lines every half step: the centre line through their barycentres is then
    # smoothed and resampled every step
    C, L = iso_centres(V, F, dist, 0.5 * step)
    if len(C) < 10:
        raise SkelexError(f"joints: the {limb.replace('_', ' ')} is too short to be profiled.")
    C = running_mean(C, 3)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(C, axis=0), axis=1))]
    ss = np.arange(0.0, s[-1], step)
    P = np.stack([np.interp(ss, s, C[:, j]) for j in range(3)], 1)
    Lr = np.interp(ss, s, L)
    T = np.gradient(running_mean(P, 4), axis=0)
    T /= np.maximum(np.linalg.norm(T, axis=1), 1e-12)[:, None]
    c, per, r = plane_sections(V, F, chain[F].any(1), P, T, 1.6 * Lr / (2 * np.pi) + 0.01)
    per = _fill_zero(per)
    r = _fill_zero(r)
    per_s = np.convolve(np.r_[per[:1], per, per[-1:]], np.ones(3) / 3, "valid")
    return _Profile(s=ss, P=P, T=T, c=c, per=per_s, r=r)


def _root_s(prof, q, p):
    """Arc length ``(float)`` of the limb's root joint ``q (3,)`` (hip, shoulder), which
    lies off the limb, before the start of its centre line: its projection on the
    straight line fitted to the centre line ``root_line`` metres from its start (the
    start itself curves into the armpit / crotch junction and moved the projection
    by 2-3 cm between triangulations)."""
    s0 = float(prof.s[0])
    m = (prof.s >= s0 + p.root_line_skip) & (prof.s <= s0 + p.root_line_skip + p.root_line)
    if m.sum() < 3:
        m = prof.s <= s0 + p.root_line
    P, S = prof.P[m], prof.s[m]
    c = P.mean(axis=0)
    d = np.linalg.svd(P - c)[2][0]
    if (P[-1] - P[0]) @ d < 0:
        d = -d
    return float(S.mean() + (np.asarray(q, dtype=np.float64) - c) @ d)


def _fill_zero(x):
    ok = x > 0
    if not ok.any():
        return x
    i = np.arange(len(x))
    return np.interp(i, i[ok], x[ok])


def _turn_index(prof, i0, max_turn_deg):
    """First station after ``i0`` where the centre line has turned more than
    ``max_turn_deg`` from its direction at ``i0`` (the leg axis meeting the foot)."""
    t0 = prof.T[max(i0 - 4, 0):i0 + 5].mean(0)
    t0 /= np.linalg.norm(t0)
    cosang = prof.T[i0:] @ t0
    hit = np.flatnonzero(cosang < np.cos(np.radians(max_turn_deg)))
    return i0 + int(hit[0]) if hit.size else len(prof.s) - 1


def _local_minima(x, lo, hi, half):
    """Indices of local minima of ``x`` in ``[lo, hi)`` (minimum over +-half stations)."""
    out = []
    for i in range(max(lo, 0), min(hi, len(x))):
        a, b = max(0, i - half), min(len(x), i + half + 1)
        if x[i] <= x[a:b].min() and x[i] > 0:
            out.append(i)
    # merge plateaus: keep the first of adjacent minima
    merged = []
    for i in out:
        if merged and i - merged[-1] <= 2:
            continue
        merged.append(i)
    return merged


def _bends(prof, idx, half):
    """Turn angles ``(k,)`` (degrees) of the centre line over +-``half`` stations
    around each station of ``idx (k,)`` (0 where a side is degenerate)."""
    idx = np.asarray(idx, dtype=np.int64)
    a = np.maximum(0, idx - half)
    b = np.minimum(len(prof.s) - 1, idx + half)
    ta = prof.P[idx] - prof.P[a]
    tb = prof.P[b] - prof.P[idx]
    na, nb = np.sqrt((ta * ta).sum(1)), np.sqrt((tb * tb).sum(1))
    ok = (na >= 1e-9) & (nb >= 1e-9)
    c = (ta * tb).sum(1) / np.where(ok, na * nb, 1.0)
    return np.where(ok, np.degrees(np.arccos(np.clip(c, -1, 1))), 0.0)


def _boundary_s(V, masks, prof, limb, distal):
    """Arc length of the annotated limb/hand (limb/foot) boundary on the profile."""
    from scipy.spatial import cKDTree

    A, B = V[masks[distal]], V[masks[limb]]
    if len(A) == 0 or len(B) == 0:
        return None
    d, _ = cKDTree(B).query(A)
    q = A[d <= np.percentile(d, 5)].mean(0)
    return float(prof.s[np.argmin(np.linalg.norm(prof.P - q, axis=1))])


def _end_joint(prof, kind, s_bound, p):
    """End joint (wrist/ankle) of one limb from its section profile (section 4.2 cues:
    the narrowing before the hand; the leg axis turning into the foot).

    Returns ``(s_end, confidence, source, i_min, notes)``: arc length of the joint, and
    the station of the narrowest section before the hand / foot.
    """
    s, per, r = prof.s, prof.per, prof.r
    n = len(s)
    S = float(s[-1])
    notes = []
    if kind == "leg":
        steep = np.flatnonzero(np.abs(prof.T[:, 1]) > np.sin(np.radians(p.foot_turn_deg)))
        i_turn = int(steep[-1]) if steep.size else n - 1
        # a lifted or pointed foot never becomes horizontal: the turn relative to the
        # shank direction (measured above the annotated foot boundary) counts too
        if s_bound is not None and 0.3 * S < s_bound < S:
            rb0 = float(r[prof.index(s_bound)])
            i0 = prof.index(s_bound - p.shank_probe * rb0)
            i_rel = _turn_index(prof, i0, p.foot_turn_rel_deg)
            if i_rel < i_turn:
                i_turn = i_rel
        hi = i_turn + 1
        rb = float(r[min(i_turn, n - 1)])
        lo = prof.index(s[min(i_turn, n - 1)] - p.end_window * rb)
        if s_bound is not None and not (s[lo] <= s_bound <= s[i_turn] + rb):
            notes.append("ankle: the annotated foot boundary is far from the foot turn; the turn was used")
    else:
        if s_bound is not None and 0.3 * S < s_bound < S:
            ib = prof.index(s_bound)
            rb = float(r[ib])
            lo, hi = prof.index(s_bound - p.end_window * rb), prof.index(s_bound + p.end_after * rb) + 1
        else:
            lo, hi = prof.index(0.5 * S), prof.index(0.9 * S)
            notes.append("wrist: no usable hand boundary; searched the distal half of the arm")
    lo = max(lo, 1)
    hi = max(hi, lo + 2)
    i_min = lo + int(np.argmin(per[lo:hi]))
    r_min = float(r[i_min])
    if kind == "leg":
        # the ankle: the axis leaves the narrowest shank section and the section
        # widens into the heel and instep
        k = _first_widened(per, i_min, p.ankle_widening)
        i_end = i_min if k is None else k
        i_end = min(i_end, max(i_turn, i_min))
        return float(s[i_end]), 0.7, "narrowest shank section, then where it widens into the foot", i_min, notes
    if p.wrist_widening > 0:
        s_w = _widening(s, per, i_min, p.wrist_widening)
        if s_w is not None:
            return s_w - p.wrist_before * r_min, 0.8, \
                "narrowest forearm section, then where it widens into the hand", i_min, notes
    s_min = float(s[i_min])
    if p.wrist_min_tol > 0:
        s_min = _soft_extremum(s, per / per[i_min], i_min, -1, p.wrist_min_tol)
    return s_min + p.wrist_offset * r_min, 0.8, "narrowest forearm section before the hand", \
        i_min, notes


def _first_widened(per, i_min, factor):
    """First station past ``i_min`` where the perimeter profile ``per (k,)`` reaches
    ``factor`` times its value at ``i_min``, or None when it never does."""
    k = np.flatnonzero((np.arange(len(per)) > i_min) & (per >= factor * per[i_min]))
    return int(k[0]) if k.size else None


def _widening(s, per, i_min, factor):
    """Arc length where the perimeter profile ``per (k,)`` at stations ``s (k,)`` first
    reaches ``factor`` times its value at station ``i_min``, past it (linear between
    the two stations around the crossing, :func:`_first_widened`), or None when it
    never does."""
    k = _first_widened(per, i_min, factor)
    if k is None:
        return None
    level = factor * per[i_min]
    f = (level - per[k - 1]) / max(float(per[k] - per[k - 1]), 1e-12)
    return float(s[k - 1] + np.clip(f, 0.0, 1.0) * (s[k] - s[k - 1]))


@dataclass
class _Cand:
    """A knee/elbow candidate: arc length ``s`` on the limb centre line, the cue that
    produced it, and its evidence (narrowing depth; Tailor stability)."""

    s: float
    cue: str            # 'narrowing' / 'bend' / 'tailor'
    strength: float     # 0..1: narrowing depth (relative), bend, Tailor stability
    agree: float = 0.0  # 0..1: support by an independent cue at the same place
    cost: float = 0.0   # plausibility cost of this candidate alone (lower is better)
    ratio_term: float = np.inf  # |log(lower/upper / expected)| in ratio_tolerance units


def _tailor_mid_candidates(limb, prof, root_s, s_end, n_scales, p):
    """The paper's candidates (section 4.2): K-means with the known number of joints
    (k = 2: elbow + wrist, knee + ankle) on the stable Blend/Dip centroids of the
    limb, the most stable pair of centroids of each cluster re-projected on the limb
    centre line.  Finer partitions (k = 3, 4) add the "other clusters" the integrity
    check may choose from.  Returns knee/elbow candidates and end candidates."""
    mids, ends = [], []
    r_typ = float(np.median(prof.r))
    for k in range(2, p.tailor_kmax + 1):
        for t, disp, nsc, idx in _cluster_limb(limb, p, k):
            stab = float(np.exp(-min(disp, 10 * r_typ) / max(r_typ, 1e-6))
                         * min(1.0, nsc / max(2.0, 0.5 * n_scales)))
            c = _Cand(s=float(t), cue="tailor", strength=stab)
            if root_s + p.mid_margin * r_typ < t < s_end - p.mid_margin * r_typ:
                if not any(abs(q.s - t) < 0.5 * r_typ for q in mids):
                    mids.append(c)
            elif abs(t - s_end) < p.end_tolerance * r_typ:
                ends.append(c)
    return mids, ends


def _narrowings(per, lo, hi, half, p, prominence=None):
    """Indices in ``[lo, hi)`` of the narrowings of the perimeter profile ``per (k,)``:
    its minima whose prominence within ``3 * half`` stations on each side is at least
    ``prominence`` (default ``narrowing_prominence``) of the median perimeter
    (as ``scipy.signal.find_peaks``: :func:`_prominent_peaks`).  A
    narrowing on a tapering limb (the forearm below the elbow is thinner than the
    elbow) is not the minimum of its whole window, but it is prominent."""
    x = np.asarray(per, dtype=np.float64)
    ok = x > 0
    if ok.sum() < 3:
        return []
    med = float(np.median(x[ok]))
    y = np.where(ok, x, x[ok].max())
    prom = p.narrowing_prominence if prominence is None else prominence
    pk = _prominent_peaks(-y, prom * med, 6 * half + 1, 2)
    return [int(i) for i in pk if lo <= i < hi]


def _prominent_peaks(x, min_prominence, wlen, distance):
    """Indices of the peaks of ``x (k,)`` whose prominence within a window of ``wlen``
    stations is at least ``min_prominence``, none closer than ``distance`` stations to a
    higher one: ``scipy.signal.find_peaks(x, prominence=min_prominence, wlen=wlen,
    distance=distance)[0]``, the same indices to the bit (its definitions of a peak, a
    plateau's middle, the window and the prominence), without importing scipy.signal
    (with scipy.stats, 0.2 s of every run's start-up).

    Parameters
    ----------
    x : (k,) float64
    min_prominence : float
    wlen : int
        At least 2 (the window is ``peak +- wlen // 2``).
    distance : int
        At least 1.

    Returns
    -------
    peaks : list of int
        Increasing.
    """
    v = np.asarray(x, dtype=np.float64).tolist()  # (Python floats: the same doubles, compared faster)
    n = len(v)
    peaks = []
    i = 1
    while i < n - 1:  # local maxima; a flat top counts once, at its middle (left one of two)
        if v[i - 1] < v[i]:
            j = i + 1
            while j < n - 1 and v[j] == v[i]:
                j += 1
            if v[j] < v[i]:
                peaks.append((i + j - 1) // 2)
                i = j
        i += 1
    keep = [True] * len(peaks)
    # the higher first (two peaks are at least 2 stations apart: ``distance <= 2`` keeps
    # all; beyond, peaks of equal height closer than it keep the later one, where scipy's
    # order among ties is unspecified)
    for j in sorted(range(len(peaks)), key=lambda q: v[peaks[q]])[::-1]:
        if not keep[j]:
            continue
        k = j - 1
        while k >= 0 and peaks[j] - peaks[k] < distance:
            keep[k] = False
            k -= 1
        k = j + 1
        while k < len(peaks) and peaks[k] - peaks[j] < distance:
            keep[k] = False
            k += 1
    half = int(wlen) // 2
    out = []
    for pk, ok in zip(peaks, keep):
        if not ok:
            continue
        top = v[pk]
        left = right = top
        i = pk
        while i >= max(pk - half, 0) and v[i] <= top:  # down the left side until a higher station
            left = min(left, v[i])
            i -= 1
        i = pk
        while i <= min(pk + half, n - 1) and v[i] <= top:
            right = min(right, v[i])
            i += 1
        if min_prominence <= top - max(left, right):
            out.append(pk)
    return out


def _geometric_mid_candidates(prof, root_s, s_end, i_min, p, prominence=None):
    """Knee/elbow candidates from the section profile: perimeter narrowings between
    the two bulges (joint centre shifted by a rule in section radii; ``prominence``:
    see :func:`_narrowings`) and the bend of the limb centre line (bent poses)."""
    s, per, r = prof.s, prof.per, prof.r
    n = len(s)
    step = p.profile_step
    r_typ = float(np.median(r[prof.index(root_s):i_min + 1])) if i_min > prof.index(root_s) else float(r[i_min])
    half = max(int(round(p.min_half_width * r_typ / step)), 2)
    lo_m = prof.index(root_s + p.mid_margin * r_typ)
    hi_m = prof.index(s_end - p.mid_margin * r_typ)
    out = []
    for i in _narrowings(per, lo_m, hi_m, half, p, prominence):
        a, b = max(0, i - 3 * half), min(n, i + 3 * half + 1)
        rim = min(per[a:i + 1].max(), per[i:b].max())
        prom = rim / per[i] - 1.0
        sc = _extremum_centre(s, per, i, a, b, per[i] + p.narrowing_level * (rim - per[i]))
        out.append((i, sc, "narrowing", float(min(prom, 0.5) / 0.5)))
    # weak local maxima of the section (the bony elbow / knee prominence between the
    # two narrowings of a thin limb, where the muscles leave no narrowing)
    hb = max(int(round(p.bulge_half_width * r_typ / step)), 2)
    for i in _local_minima(-per + per.max() + 1.0, lo_m, hi_m, hb):
        a, b = max(0, i - 3 * hb), min(n, i + 3 * hb + 1)
        rise = per[i] / max(min(per[a:i + 1].min(), per[i:b].min()), 1e-9) - 1.0
        base = max(per[a:i + 1].min(), per[i:b].min())  # the higher side bounds the peak
        if rise > 0.005:
            sc = _extremum_centre(s, -per, i, a, b, -per[i] + p.bulge_level * (per[i] - base))
            out.append((i, sc, "bulge", float(min(rise, 0.1) / 0.1)))
    bh = max(int(round(p.bend_half_width * r_typ / step)), 2)
    # the bend is measured only where its whole window lies on the limb tube (the
    # centre line is noisy inside the armpit / crotch junction), and must be a peak
    lo_b = prof.index(root_s + (p.bend_half_width + 0.3) * r_typ)
    hi_b = prof.index(s_end - (p.bend_half_width + 1.0) * r_typ)
    if hi_b > lo_b + 2:
        bends = _bends(prof, np.arange(lo_b, hi_b), bh)
        j = int(np.argmax(bends))
        if bends[j] >= p.bend_min_deg and 0 < j < len(bends) - 1:
            out.append((lo_b + j, float(s[lo_b + j]), "bend", 1.0))
    return out, r_typ


def _extremum_centre(s, x, i, a, b, level):
    """Arc length ``(float)`` of the local minimum at station ``i`` of the profile
    ``x (k,)`` (stations at arc lengths ``s (k,)``), between the stations.

    With ``level > x[i]``: the centroid of its basin below ``level``, i.e. of the
    stations around ``i``, within ``[a, b)``, where ``x <= level``, weighted by
    ``level - x``.  A broad, shallow minimum moves its lowest station by centimetres
    under sub-millimetre changes of the mesh; the centroid of its basin moves
    continuously.  With ``level == x[i]``: the vertex of the parabola through the
    station and its two neighbours (within half a station of ``s[i]``)."""
    lo = i
    while lo > a and x[lo - 1] <= level:
        lo -= 1
    hi = i
    while hi < b - 1 and x[hi + 1] <= level:
        hi += 1
    w = level - np.asarray(x[lo:hi + 1], dtype=np.float64)
    if not w.sum() > 0:
        if 0 < i < len(x) - 1:  # parabola through the lowest station and its neighbours
            d2 = x[i - 1] - 2 * x[i] + x[i + 1]
            if d2 > 0:
                u = float(np.clip(0.5 * (x[i - 1] - x[i + 1]) / d2, -0.5, 0.5))
                return float(s[i] + u * (s[i + 1] - s[i]))
        return float(s[i])
    return float(np.dot(w, s[lo:hi + 1]) / w.sum())


def _mid_pool(prof, kind, root_s, s_end, i_min, limb, n_scales, p):
    """All knee/elbow candidates of one limb (geometric cues and the Tailor clusters),
    each with its plausibility cost: the lower/upper ratio (``leg_ratio``,
    ``arm_ratio``), the strength of its own cue, and the agreement of an independent cue
    at the same place (a Tailor cluster on a narrowing is strong evidence)."""
    prom = p.knee_narrowing_prominence if kind == "leg" else p.narrowing_prominence
    geo, r_typ = _geometric_mid_candidates(prof, root_s, s_end, i_min, p, prom)
    off = p.knee_offset if kind == "leg" else p.elbow_offset
    pool = []
    for i, sc, cue, strength in geo:
        sq = sc if cue in ("bend", "bulge") else float(sc - off * prof.r[i])
        pool.append(_Cand(s=sq, cue=cue, strength=strength))
    tmid, tend = _tailor_mid_candidates(limb, prof, root_s, s_end, n_scales, p)
    pool += tmid
    ratio = p.leg_ratio if kind == "leg" else p.arm_ratio
    R = p.agree_radius * r_typ
    weight = {"narrowing": p.prominence_weight, "bend": p.prominence_weight, "tailor": p.tailor_weight,
              "bulge": p.bulge_weight}
    for c in pool:
        # evidence of the place: the candidate's own cue plus, per other independent
        # cue, the strongest candidate of that cue within agree_radius section radii
        others = {}
        for q in pool:
            if q.cue != c.cue and abs(q.s - c.s) < R:
                others[q.cue] = max(others.get(q.cue, 0.0), weight[q.cue] * q.strength * (1 - abs(q.s - c.s) / R))
        c.agree = float(sum(others.values()))
        up, low = c.s - root_s, s_end - c.s
        if up <= 0 or low <= 0:
            c.cost = np.inf
            continue
        c.ratio_term = abs(np.log((low / up) / ratio)) / p.ratio_tolerance
        c.cost = c.ratio_term - weight[c.cue] * c.strength - p.agree_weight * c.agree
    # the bony prominences compete like the other cues, with their lower weight (they
    # used to enter only when no other cue had plausible proportions: that gate flipped
    # the choice by 2-6 cm when a weak narrowing crossed it on another triangulation)
    return [c for c in pool if np.isfinite(c.cost)], tend


def _front_offset(prof, sq, k, direction=(0.0, 0.0, 1.0)):
    """Offset ``(3,)`` of ``k`` section radii towards ``direction`` (unit, canonical
    frame; default the body's front, +z), perpendicular to the limb at arc length
    ``sq``: the hinge of the knee and the elbow, the ankle between the malleoli, is not
    the centre of the limb's section.  Fades with the limb's own component along
    ``direction`` (a limb pointing forwards has no front side to offset to)."""
    if k == 0.0:
        return np.zeros(3)
    i = prof.index(sq)
    t = prof.T[i] / max(float(np.linalg.norm(prof.T[i])), 1e-12)
    d = np.asarray(direction, dtype=np.float64)
    f = d - (d @ t) * t
    r = prof.r[i] if prof.r[i] > 0 else float(np.median(prof.r[prof.r > 0])) if np.any(prof.r > 0) else 0.0
    return k * r * f


def _mirror(c, own, other):
    """The candidate ``c`` of the other side carried over by its segment proportion:
    ``own`` and ``other`` are the (root_s, end_s) of this and the other limb."""
    (r0, e0), (r1, e1) = own, other
    f = (c.s - r1) / max(e1 - r1, 1e-6)
    return _Cand(s=float(r0 + f * (e0 - r0)), cue="mirror", strength=0.0, agree=0.0,
                 cost=float(c.ratio_term), ratio_term=float(c.ratio_term))


def _mid_pairs(pools, lens, p):
    """Every left/right knee (elbow) pair the integrity check weighs (section 4.2):
    ``[(cost, left candidate, right candidate)]``.  The cost is each side's own cost
    plus the left/right mismatch of the segment lengths (upper and lower; lengths match
    even when a pose is asymmetric).  A side may instead take the other side's
    candidate mirrored by its segment proportion (``mirror_cost`` added) when all its
    own narrowing, bend and Tailor candidates are clearly implausible
    (``mirror_min_ratio_term``).  ``pools``: side -> list of candidates; ``lens``: side
    -> (root_s, s_end)."""
    L, R = pools["l"], pools["r"]
    pairs = []
    (rl, el), (rr, er) = lens["l"], lens["r"]
    for a in L:
        for b in R:
            ul, ll, ur, lr_ = a.s - rl, el - a.s, b.s - rr, er - b.s
            mis = abs(ul - ur) / max(0.5 * (ul + ur), 1e-6) + abs(ll - lr_) / max(0.5 * (ll + lr_), 1e-6)
            pairs.append((a.cost + b.cost + p.symmetry_weight * mis / p.symmetry_tolerance, a, b))

    def needs_mirror(pool):
        # only a side all of whose own primary cues (narrowing, bend, Tailor) are clearly
        # implausible: a borderline candidate of its own is kept (real ratios vary)
        return not any(c.cue != "bulge" and c.ratio_term <= p.mirror_min_ratio_term for c in pool)

    for src, dst in (("l", "r"), ("r", "l")):  # dst takes src's candidate by proportion
        if not needs_mirror(pools[dst]):
            continue
        for a in pools[src]:
            m = _mirror(a, lens[dst], lens[src])
            c = a.cost + m.cost + p.mirror_cost
            pairs.append((c, a, m) if src == "l" else (c, m, a))
    return pairs


def _choose_mids(pools, lens, p, pairs=None):
    """Integrity check of the knee/elbow choice (section 4.2) over both sides at once:
    the pair of :func:`_mid_pairs` (given as ``pairs``, or built) of least cost.
    Returns side -> (candidate, chosen-by-symmetry flag)."""
    L, R = pools["l"], pools["r"]
    if pairs is None:
        pairs = _mid_pairs(pools, lens, p)
    if not pairs:
        return {"l": (None, False), "r": (None, False)}
    _, a, b = min(pairs, key=lambda x: x[0])
    la = min(L, key=lambda c: c.cost) if L else None
    lb = min(R, key=lambda c: c.cost) if R else None
    return {"l": (a, a is not la), "r": (b, b is not lb)}


def _cue_merged(c, pool, p):
    """Arc length of the knee/elbow candidate ``c`` merged with the candidates of its
    ``pool`` within ``cue_merge_radius``: cues that agree that closely are one
    observation of the joint, placed at their cost-weighted mean (a choice between two
    agreeing cues a centimetre or two apart flipped with the scan noise).  A mirrored
    candidate keeps its own place."""
    if c.cue == "mirror":
        return c.s
    near = [q for q in pool if abs(q.s - c.s) <= p.cue_merge_radius]
    wq = np.exp(-(np.array([q.cost for q in near]) - c.cost) / p.cue_merge_temperature)
    wq = wq * np.array([p.tailor_place_weight if q.cue == "tailor" else 1.0 for q in near])
    if not np.sum(wq) > 0:  # (Tailor clusters alone with tailor_place_weight 0)
        return c.s
    return float(np.sum(wq * np.array([q.s for q in near])) / np.sum(wq))


def _pair_mean(pairs, side, position, temperature):
    """Softmin-weighted mean, over the candidate pairs ``[(cost, left, right)]``, of the
    ``position(candidate)`` of one side (0 left, 1 right): pairs within a few
    ``temperature`` of the least cost share the joint, so that two pairs of nearly
    equal cost a few centimetres apart give a place between them rather than a choice
    that jumps from one to the other with the triangulation."""
    c = np.array([x[0] for x in pairs], dtype=np.float64)
    w = np.exp(-(c - c.min()) / temperature)
    x = np.array([position(q[1 + side]) for q in pairs], dtype=np.float64)
    return float(np.sum(w * x) / np.sum(w))


def _pool_proportions(placed, lens, p):
    """Both knees (elbows) at one segment proportion (``symmetric_pool_temperature``):
    ``placed``: side -> (s_mid, confidence, source, corrections, candidate), changed in
    place, each side weighed by its chosen candidate's cost; ``lens``: side -> (root_s,
    s_end).  Sides placed by the proportion alone or by mirroring are left as they are."""
    T = p.symmetric_pool_temperature
    if T <= 0 or any(placed[s][4] is None or placed[s][4].cue == "mirror" for s in "lr"):
        return
    f, w = {}, {}
    for s in "lr":
        s_mid, c = placed[s][0], placed[s][4]
        r0, e0 = lens[s]
        f[s] = (s_mid - r0) / max(e0 - r0, 1e-9)
        w[s] = c.cost
    lo = min(w.values())
    wt = {s: float(np.exp(-(w[s] - lo) / T)) for s in "lr"}
    fm = (wt["l"] * f["l"] + wt["r"] * f["r"]) / (wt["l"] + wt["r"])
    for s in "lr":
        r0, e0 = lens[s]
        s_mid, conf, src, corr, c = placed[s]
        s_new = float(r0 + fm * (e0 - r0))
        if abs(s_new - s_mid) > 0.01:
            corr = list(corr) + [f"integrity (symmetry): moved {100 * (s_new - s_mid):+.1f} cm along the limb to "
                                 f"the segment proportion shared with the other side"]
        placed[s] = (s_new, conf, src, corr, c)


def _pool_shoulders(joints, x0, p):
    """Shoulders of a body whose upper arms are held alike (their directions, one
    mirrored, within ``shoulder_pool_deg``) are mirror images across the mid-plane
    ``x = x0``: each is moved to the mean of itself and the other mirrored (each side's
    place rests on the top of its arm/trunk label loop, which moves by an edge of the
    proxy from one triangulation to the next).  ``joints`` is changed in place."""
    if p.shoulder_pool_deg <= 0:
        return
    L, R = joints["l_shoulder"], joints["r_shoulder"]
    ul = unit(joints["l_elbow"].position - L.position)
    ur = unit(joints["r_elbow"].position - R.position) * np.array([-1.0, 1.0, 1.0])
    if np.degrees(np.arccos(np.clip(ul @ ur, -1.0, 1.0))) > p.shoulder_pool_deg:
        return
    mir = np.array([-1.0, 1.0, 1.0])
    ql = 0.5 * (L.position + (R.position - [x0, 0, 0]) * mir + [x0, 0, 0])
    qr = (ql - [x0, 0, 0]) * mir + [x0, 0, 0]
    for key, q, J0 in (("l_shoulder", ql, L), ("r_shoulder", qr, R)):
        joints[key] = Joint(q, J0.confidence, J0.kind, J0.source + " (mirror-averaged with the other side)",
                            J0.corrections)


def _neck_axis(V, masks, annotation, warnings):
    """The neck's tube axis from the annotation, or derived from the neck vertices
    (slices from the trunk towards the head) when the annotation has none."""
    ax = getattr(annotation, "axes", {}).get("neck") if getattr(annotation, "axes", None) else None
    if ax is not None and len(ax) >= 2:
        try:
            return Polyline(ax)
        except SkelexError:
            pass
    warnings.append("neck: the annotation gave no tube axis; it was derived from the neck vertices")
    Nk = V[masks["neck"]]
    start = V[masks["trunk"]]
    from scipy.spatial import cKDTree

    d, _ = cKDTree(start).query(Nk)
    a = Nk[d <= np.percentile(d, 10)].mean(0)
    dH, _ = cKDTree(V[masks["head"]]).query(Nk)
    b = Nk[dH <= np.percentile(dH, 10)].mean(0)
    if np.linalg.norm(b - a) < 1e-4:
        b = a + np.array([0.0, 0.05, 0.0])
    return Polyline(np.stack([a, b]))


def _crotch_height(V, F, masks, x0, p):
    """Height of the crotch and how it was found.

    The crotch is the lowest point of the body surface between the legs on the
    mid-plane ``x = x0``: the mid-plane cut of every face, searched in a window around
    the lowest trunk vertex near the mid-plane (which is on the gluteal fold or the
    rim of a crotch hole, not the crotch itself: the trunk label stops above it).
    The cut is exact to below the vertex spacing and does not depend on where the
    trunk/leg boundary was drawn.  Where the cut runs down to the window's floor
    (thighs touching on the mid-plane) the lowest trunk vertex is returned instead.

    Returns
    -------
    y : float
    how : str
        'midplane' or 'fold'.
    """
    T = V[masks["trunk"]]
    y0 = None
    for w in (p.crotch_band, 2 * p.crotch_band, 4 * p.crotch_band):
        m = np.abs(T[:, 0] - x0) < w
        if m.sum() >= 3:
            y0 = float(T[m, 1].min())
            break
    if y0 is None:
        return float(T[:, 1].min()), "fold"
    X = V[F]                                         # (m, 3, 3)
    d = X[:, :, 0] - x0
    d1 = np.roll(d, -1, axis=1)
    cross = d * d1 < 0
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(cross, d / np.where(cross, d - d1, 1.0), 0.0)
    Q = (X + u[..., None] * (np.roll(X, -1, axis=1) - X))[cross]   # mid-plane cut points
    lo, hi = y0 - p.crotch_window[0], y0 + p.crotch_window[1]
    y = Q[(Q[:, 1] > lo) & (Q[:, 1] < hi), 1]
    if y.size < 3 or y.min() < lo + 0.1 * p.crotch_window[0]:
        return y0, "fold"
    return float(y.min()), "midplane"


def _horizontal_centres(V, F, vmask, P, ys, x0, rmax):
    """Centres ``(k, 3)`` of the loops that the horizontal planes at heights ``ys (k,)``
    cut from the faces of ``vmask`` on the side of the mid-plane ``x = x0`` where ``P``
    lies, within ``rmax`` of ``P`` (moved to each height); planes that cut no loop
    are left out."""
    side = np.sign(P[0] - x0)
    fm = vmask[F].all(1) & ((V[F, 0] - x0) * side > 0).all(1)
    ys = np.asarray(ys, dtype=np.float64)
    st = np.column_stack([np.full(len(ys), P[0]), ys, np.full(len(ys), P[2])])
    T = np.tile([0.0, 1.0, 0.0], (len(ys), 1))
    cen, per, _ = plane_sections(V, F, fm, st, T, np.full(len(ys), rmax))
    return cen[(per > 0) & np.isfinite(cen).all(1)]


def _hip_from_profile(V, F, masks, prof, x0, p, leg_mask, crotch):
    """Hip centre from the thigh section just below the crotch (section 4.2, the
    crotch junction loop; rules in the local thigh radius, see JointParams).
    ``crotch``: ``(height, how)`` from :func:`_crotch_height`."""
    cy, how = crotch
    ok = np.isfinite(prof.c).all(1)
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return prof.P[0].copy(), 0.2, "start of the leg centre line"
    i = idx[np.argmin(np.abs(prof.c[idx, 1] - (cy - p.hip_probe_m)))]
    c, r = prof.c[i].copy(), float(prof.r[i])
    # across: the centre of the area the horizontal plane cuts from this thigh at the
    # probe height (section 4.2: "the centre of each area that is cut at this height").
    # A cut normal to the local centre-line tangent tilts with the tangent, which is
    # noisy this close to the crotch junction (the centre moved 1.5 cm between two
    # triangulations of one body); the centre of an oblique cut of a tube still lies
    # on its axis, so a flexed or walking thigh is handled too.
    # The median over a few cuts 1 cm apart (one cut so close to the junction may
    # catch a sliver of the other side or of the perineum).
    hcs = _horizontal_centres(V, F, masks["trunk"] | leg_mask, prof.P[i],
                              cy - p.hip_probe_m + np.asarray(p.hip_cut_offsets), x0, 1.6 * r)
    if len(hcs):
        c[0], c[2] = np.median(hcs[:, 0]), np.median(hcs[:, 2])
    rise = p.hip_rise if how == "midplane" else p.hip_rise_fold
    q = np.array([c[0], cy + rise * r, c[2] - p.hip_depth_back * r])
    # depth: within the body section cut at the hip height on that side (section 4.2:
    # "the centre of each area that is cut at this height"), robust to a flexed or
    # walking thigh whose section centre leans forward
    side = masks["trunk"] | leg_mask
    for grow in (1.0, 1.5, 2.0):  # a coarse mesh has few vertices in the slab: widen it
        S = V[side & (np.abs(V[:, 1] - q[1]) < grow * p.hip_slab[1])
              & (np.abs(V[:, 0] - q[0]) < grow * p.hip_slab[0])]
        if len(S) >= 10:
            break
    if len(S) >= 10:
        zb, zf = float(S[:, 2].min()), float(S[:, 2].max())
        q[2] = zb + p.hip_depth_fraction * (zf - zb)
    conf = 0.7 if abs(prof.c[i, 1] - (cy - p.hip_probe_m)) < 0.02 else 0.35
    return q, conf, "thigh section below the crotch, raised into the pelvis"


def _shoulder_from_profile(V, F, masks, arm, prof, elbow, p):
    """Shoulder centre from the armpit junction of the arm with the trunk (section 4.2).

    Two geometric rules, blended by the arm elevation (``shoulder_elevation``):

    * **Armpit loop** (lowered and A poses).  The loop of arm vertices on an edge with
      the trunk runs from the armpit up over the shoulder; its top (farthest along the
      upward direction perpendicular to the upper-arm line elbow -> loop centre) is
      where the top of the upper arm meets the shoulder.  The gleno-humeral joint lies
      ``shoulder_drop`` upper-arm radii under it, ``shoulder_along_arm`` radii up the
      arm from the loop's centroid, and front to back ``shoulder_front`` radii in front
      of the upper-arm centre line (a line fitted to the upper-arm sections).
    * **Chest wall** (T pose, raised arm).  With the arm elevated the arm tube ends
      lateral of the joint and the loop top slides onto the trapezius; the joint is the
      point of the upper-arm centre line (a line fitted to the upper-arm sections)
      ``shoulder_chest_offset`` lateral of the chest wall measured below the armpit.

    Returns ``(position (3,), confidence, source)``.
    """
    ok = np.isfinite(prof.c).all(1)
    k = min(int(np.flatnonzero(ok)[0]) if ok.any() else 0, len(prof.s) - 1)
    j0 = prof.c[k] if ok.any() else prof.P[0]
    u = j0 - elbow
    L = np.linalg.norm(u)
    if L < 1e-6:
        return j0, 0.2, "arm junction"
    u /= L
    r = float(np.median(prof.r[k:prof.index(prof.s[k] + 0.1)]))
    # the upper-arm centre line, fitted once: the loop point's depth and the chest rule
    line = _upper_arm_line(prof, k, elbow, 1.0 if arm.startswith("l") else -1.0)
    E = _edges(F)
    A = masks[arm]
    loop = np.unique(E[A[E[:, 0]] & masks["trunk"][E[:, 1]], 0])
    up = np.array([0.0, 1.0, 0.0])
    up = up - (up @ u) * u
    if loop.size < 3:
        return j0 + p.shoulder_inset * r * u, 0.4, "upper-arm line extended into the armpit junction"
    if np.linalg.norm(up) >= 0.2:
        up /= np.linalg.norm(up)
        # the loop's top (its highest vertex above the upper-arm line) gives the
        # height only; along the arm the joint is placed from the whole loop (its
        # centroid, shoulder_along_arm radii up the arm): the top of a loop that runs
        # flat over the shoulder slid 1-3 cm along the arm and front to back between
        # triangulations
        h = (V[loop] - j0) @ up
        lc = V[loop].mean(0)
        q_loop = (lc + (h.max() - (lc - j0) @ up - p.shoulder_drop * r) * up
                  + p.shoulder_along_arm * r * u)
        if line is not None:
            # front to back: onto the upper-arm line (the loop centroid's depth follows
            # the label boundary), shoulder_front radii forward
            m, d = line
            w = np.cross(u, up)
            w /= max(float(np.linalg.norm(w)), 1e-12)
            front = np.array([0.0, 0.0, 1.0]) - d[2] * d
            pt = m + ((q_loop - m) @ d) * d + p.shoulder_front * r * front
            q_loop = q_loop + ((pt - q_loop) @ w) * w
    else:
        q_loop = j0 + p.shoulder_inset * r * u
    # arm elevation: 0 hanging, 90 horizontal, > 90 raised
    elev = float(np.degrees(np.arccos(np.clip(u[1], -1.0, 1.0))))
    e0, e1 = p.shoulder_elevation
    t = float(np.clip((elev - e0) / max(e1 - e0, 1e-6), 0.0, 1.0))
    w = t * t * (3.0 - 2.0 * t)
    # the chest rule needs a line that runs out sideways (_shoulder_from_chest: |x| >= 0.2);
    # a line fitted to sections still cut through the armpit junction can stand up steeper
    # than the arm: then the arm's own chord (the centre line's start -> ``elbow``) is used.
    # (The provisional shoulder of dev22's raised arm jumped 12 cm to the loop rule under
    # 1 um of vertex noise, its elbow 4.4 cm with it: now 0.4; no dev body changes.)
    steep = line is not None and abs(line[1][0]) < 0.2 and abs(u[0]) >= 0.2
    q_chest = _shoulder_from_chest(V, masks, arm, (j0, -u) if steep else line, loop, p) if w > 0 else None
    if q_chest is None:
        return q_loop, 0.6, "under the top of the armpit junction loop"
    q = (1.0 - w) * q_loop + w * q_chest
    src = "upper-arm line lateral of the chest wall" if w > 0.5 else "under the top of the armpit junction loop"
    return q, 0.6, src + (f" (blend {w:.2f}, arm elevation {elev:.0f} deg)" if 0 < w < 1 else "")


def _upper_arm_line(prof, k, elbow, sg):
    """Straight line ``(point (3,), unit direction (3,))`` fitted to the upper arm's
    section centres (from the first measured station ``k`` over 60 % of the way to the
    ``elbow``), the direction's x of sign ``sg``; None with under three sections."""
    s_el = prof.s[int(np.argmin(np.linalg.norm(prof.P - elbow, axis=1)))]
    ok = np.isfinite(prof.c).all(1) & (prof.s >= prof.s[k]) & (prof.s <= s_el)
    C = prof.c[ok]
    C = C[: max(3, int(0.6 * len(C)))]
    if len(C) < 3:
        return None
    m = C.mean(0)
    d = np.linalg.svd(C - m)[2][0]
    if d[0] * sg < 0:
        d = -d
    return m, d


def _shoulder_from_chest(V, masks, arm, line, loop, p):
    """Point of the upper-arm centre ``line`` (:func:`_upper_arm_line`)
    ``shoulder_chest_offset`` lateral of the chest wall below the armpit, or None where
    the line or the wall is not measurable."""
    sg = 1.0 if arm.startswith("l") else -1.0
    if line is None:
        return None
    m, d = line
    if abs(d[0]) < 0.2:
        return None
    yb = float(V[loop, 1].min())
    a, b = p.shoulder_chest_band
    T = V[masks["trunk"]]
    band = T[(T[:, 1] < yb - a) & (T[:, 1] > yb - b) & (sg * T[:, 0] > 0)]
    if len(band) < 5:
        return None
    x = sg * (float((sg * band[:, 0]).max()) + p.shoulder_chest_offset)
    return m + ((x - m[0]) / d[0]) * d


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
            pool, tend = _mid_pool(prof, kind, root_s, s_end, i_min, limb, n_scales, p)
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


# --------------------------------------------------------------------------- #
# spine
# --------------------------------------------------------------------------- #

def _spine(V, F, N, labels, masks, axes, p, warnings):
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
    # back surface along the axis: the most posterior point of the strip near the midline
    nb = max(int((y_top - y_bot) / 0.01), 12)
    # (exact sagittal cuts: the most posterior vertex of each 1 cm slab jumped with the
    # triangulation; sacroiliac 1M-vs-20K shift 0.53 -> 0.26 cm on average)
    ys, zs = _back_profile(V, F, body & (N[:, 2] < 0.2), x0, band, y_bot, y_top, nb)
    if len(ys) < 8:
        raise SkelexError("joints: the back of the trunk could not be traced (too few points).")
    prof = np.stack([ys, zs], 1)
    prof = prof[np.argsort(prof[:, 0])]
    C = catmull_rom(prof, p.spine_samples)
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


def _back_profile(V, F, vmask, x0, band, y_bot, y_top, nb, n_planes=9):
    """The back's depth profile: at ``nb`` heights from ``y_bot`` to ``y_top`` (bin
    centres) the most posterior point of ``n_planes`` sagittal cuts ``x = const`` across
    the strip ``|x - x0| <= band`` of the faces whose corners are all in ``vmask``.  The
    cuts are exact (edge intersections interpolated at each height), so the profile
    follows the surface, not where its vertices happen to lie.  Returns ``ys, zs``
    (lists of the heights with a cut and their depths); the cuts run in a compiled
    kernel (:func:`sagittal_cut_depths`)."""
    fm = vmask[F].all(1)
    xs = V[F, 0]
    fm &= (xs.max(1) >= x0 - band) & (xs.min(1) <= x0 + band)  # faces the strip can cut
    T = V[F[fm]]                                               # (f, 3, 3)
    yq = y_bot + (np.arange(nb) + 0.5) * (y_top - y_bot) / nb
    zbest = np.full(nb, np.inf)
    if not len(T):
        return [], []
    xc = x0 + band * np.linspace(-1.0, 1.0, n_planes)
    sagittal_cut_depths(np.ascontiguousarray(T), xc, float(y_bot), float(y_top), yq, zbest)
    ok = np.isfinite(zbest)
    return list(yq[ok]), list(zbest[ok])


def _back_z(spine, yq):
    return float(np.interp(yq, spine["y"], spine["z"]))


def _slice(V, mask, y, half=0.01):
    m = mask & (np.abs(V[:, 1] - y) < half)
    return V[m]


def _spine_point(V, masks, spine, y, p, depth=None):
    """A spine joint at height ``y``: in front of the back surface by ``depth`` (default
    ``spine_depth``) of the trunk depth at that height (section 4.2; bodies README)."""
    body = masks["trunk"] | masks["neck"] | masks["l_leg"] | masks["r_leg"]
    S = _slice(V, body, y, 0.012)
    x0 = spine["x0"]
    zb = _back_z(spine, y)
    if len(S):
        mid = S[np.abs(S[:, 0] - x0) < 0.05]
        zf = float(mid[:, 2].max()) if len(mid) else float(S[:, 2].max())
    else:
        zf = zb + 0.2
    f = p.spine_depth if depth is None else depth
    return np.array([x0, y, zb + f * (zf - zb)])


def _spine_extrema(spine, yh, yt, p):
    """Basin, lumbar and dorsal heights of the back profile between the hips (height
    ``yh``) and the neck junction (``yt``; section 4.2's three ranges), each searched
    in its anatomical range of that span ``L = yt - yh`` (``spine_windows``): the
    basin (buttocks) from 15% below to 25% above the hips, the lordosis (most
    anterior) between the basin and 60% of the span, the kyphosis (most posterior)
    from 10% above the lordosis up to the neck.  The depth deviation is taken from the
    line fitted over that span only: the neck leaning forward, or the buttocks of a
    bent pose, tilted a fit over the whole back and the extrema with it (a bent body
    had its basin at 44% of the span).  Falls back to the unconstrained extrema of
    :func:`_spine` when the span is not measurable."""
    y, z = spine["y"], spine["z"]
    L = yt - yh
    (b0, b1), l1, gap = p.spine_windows
    span = (y >= yh + b0 * L) & (y <= yt)
    if L <= 0.05 or span.sum() < 10:
        return spine["basin_y"], spine["lumbar_y"], spine["dorsal_y"]
    dev = z - np.polyval(np.polyfit(y[span], z[span], 1), y)
    idx = np.arange(len(y))

    def pick(mask, sign):
        if not mask.any():
            return None
        return int(idx[mask][np.argmax(sign * dev[mask])])

    ib = pick(span & (y <= yh + b1 * L), -1)
    il = pick(span & (idx > ib) & (y <= yh + l1 * L), 1) if ib is not None else None
    idr = pick(span & (y >= y[il] + gap * L), -1) if il is not None else None
    if idr is None:
        return spine["basin_y"], spine["lumbar_y"], spine["dorsal_y"]
    tol, g = p.spine_extremum_tol, int(p.spine_extremum_gap)
    return (_soft_extremum(y, dev, ib, -1, tol, g), _soft_extremum(y, dev, il, 1, tol, g),
            _soft_extremum(y, dev, idr, -1, tol, g))


def _soft_extremum(y, dev, i, sign, tol, gap=0):
    """Height of the extremum at sample ``i`` of the depth deviation ``dev`` (``sign``
    -1 for a minimum, +1 for a maximum): the mean height of the run of samples
    around ``i`` within ``tol`` (metres) of the extreme value, weighted by their
    closeness to it.  The buttocks and the upper back are broad, flat curves whose
    single extreme sample jumped along the plateau with the triangulation.  (Used the
    same way on relative section perimeters: the forearm's narrowest section.)  The run
    goes on across at most ``gap`` consecutive samples outside ``tol`` (weight 0): a
    one-sample notch in a plateau cut it in two, and the mean jumped to one half."""
    v = sign * np.asarray(dev)
    ok = v >= v[i] - tol

    def reach(k, step):
        last, miss = k, 0
        while 0 <= k + step < len(v):
            k += step
            if ok[k]:
                last, miss = k, 0
            else:
                miss += 1
                if miss > gap:
                    break
        return last

    a, b = reach(i, -1), reach(i, 1)
    w = np.clip(v[a:b + 1] - (v[i] - tol), 0.0, None)
    return float(np.sum(w * y[a:b + 1]) / max(float(np.sum(w)), 1e-12))


def _spine_joints(V, masks, spine, joints, p, warnings):
    c = spine["confidence"]
    hip_mid = 0.5 * (joints["l_hip"].position + joints["r_hip"].position)
    joints["humanoid_root"] = Joint(hip_mid, min(joints["l_hip"].confidence, joints["r_hip"].confidence),
                                    "joint", "midpoint of the hips")
    vt1 = joints["vt1"].position
    yb, yl, yd = _spine_extrema(spine, float(hip_mid[1]), float(vt1[1]), p)
    sac = _spine_point(V, masks, spine, max(hip_mid[1], yb), p, p.sacroiliac_depth)
    joints["sacroiliac"] = Joint(sac, c, "joint", "spine: basin height")
    # vl5, vl1 and vt10 between the hips' height and the dorsal maximum (section 4.2:
    # the spine's curvature extrema; the lumbar minimum, the deepest point of the
    # lordosis, lies high on some bodies and low on others, see vl5_fraction)
    yd = min(max(yd, yl + 0.04), vt1[1] - 0.02)
    yh = float(hip_mid[1])
    y5 = yh + p.vl5_fraction * (yd - yh)
    joints["vl5"] = Joint(_spine_point(V, masks, spine, y5, p, p.lumbar_depth), c, "joint",
                          "spine: between the hips' height and the dorsal maximum")
    y1 = yh + p.vl1_fraction * (yd - yh)
    joints["vl1"] = Joint(_spine_point(V, masks, spine, y1, p, p.lumbar_depth), c, "joint",
                          "spine: between the hips' height and the dorsal maximum")
    y10 = yh + p.vt10_fraction * (yd - yh)
    joints["vt10"] = Joint(_spine_point(V, masks, spine, y10, p, p.thoracic_depth), c, "joint",
                           "spine: just below the dorsal maximum")
    # vt1: in depth, like the other vertebrae, a fraction of the body's depth in front of
    # the back at its height (the neck axis it was found on is the neck's centre; the
    # vertebrae lie behind it); vc4 then on the cervical line to the skull base
    j1 = joints["vt1"]
    q1 = _spine_point(V, masks, spine, float(j1.position[1]), p, p.cervical_depth)
    joints["vt1"] = Joint(q1, j1.confidence, j1.kind, j1.source + ", at the spine depth", j1.corrections)
    sb = joints["skullbase"].position
    joints["vc4"] = Joint(q1 + p.vc4_fraction * (sb - q1), 0.6, "joint",
                          "cervical middle between vt1 and the skull base")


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


def _skullbase(V, F, masks, p):
    """Skull base (atlanto-occipital joint) from the head/neck midline profile.

    The joint sits where the neck meets the skull, behind the underside of the jaw:
    on the dev bodies at the height of the chin (the most anterior point of the
    midline front profile between the neck base and the head centre; -1.2..+1.7 cm)
    and ``skullbase_depth`` of the head depth in front of the back of the head at
    that height (0.34-0.39).  Laterally: the middle of the head section there.
    Returns ``(3,)`` or None when no profile could be traced.
    """
    nh = masks["neck"] | masks["head"]
    body = nh | masks["trunk"]
    H = V[masks["head"]]
    hc = H.mean(0)
    # the midline strip is centred on the head (its centroid), not on the neck/head
    # boundary, whose centroid a ragged neck label moved 2 cm sideways
    x0 = float(hc[0])
    y_lo = float(V[masks["neck"], 1].min())
    if hc[1] - y_lo < 0.04:
        return None
    # the front profile: the most anterior point of exact sagittal cuts across the strip
    # (:func:`_back_profile` of the mirrored depth) at heights of a fixed grid (the most
    # anterior vertex of bins from the lowest neck vertex moved with the neck label)
    step = p.profile_step
    y0 = np.floor(y_lo / step) * step
    nbin = int(np.ceil((hc[1] - y0) / step))
    flip = np.array([1.0, 1.0, -1.0])
    ys, zs = _back_profile(V * flip, F, nh, x0, p.skullbase_strip, y0, y0 + nbin * step, nbin)
    if len(ys) < 3:
        return None
    mids, zf = np.asarray(ys), -np.asarray(zs)
    ic = int(np.argmax(zf))
    # the chin is a rounded front: the mean height of its run of heights within
    # skullbase_chin_tol of the most anterior one (a single bin jumped with the mesh)
    yc = _soft_extremum(mids, zf, ic, 1, p.skullbase_chin_tol)
    zc = float(np.interp(yc, mids, zf))
    _, zb = _back_profile(V, F, body, x0, 2 * p.skullbase_strip, yc - 0.5 * step, yc + 0.5 * step, 1)
    if not zb:
        return None
    slab = body & (np.abs(V[:, 1] - yc) < p.skullbase_slab)
    S = V[slab & nh]
    x = 0.5 * (S[:, 0].min() + S[:, 0].max()) if len(S) >= 3 else x0
    return np.array([x, yc, zb[0] + p.skullbase_depth * (zc - zb[0])])


def _crown_apex(H, top, radius):
    """Apex ``(3,)`` of the paraboloid ``y = q(x, z)`` fitted (least squares) to the
    points of ``H (m, 3)`` within ``radius`` across and below the highest one ``top
    (3,)``; ``top`` itself when there are fewer than 12 such points or the fit has no
    maximum within ``radius``."""
    dxz = H[:, [0, 2]] - top[[0, 2]]
    nb = (np.linalg.norm(dxz, axis=1) < radius) & (H[:, 1] > top[1] - radius)
    if nb.sum() < 12:
        return top
    x, z = dxz[nb, 0], dxz[nb, 1]
    c = np.linalg.lstsq(np.c_[np.ones_like(x), x, z, x * x, x * z, z * z], H[nb, 1], rcond=None)[0]
    hess = np.array([[2.0 * c[3], c[4]], [c[4], 2.0 * c[5]]])
    if not np.all(np.linalg.eigvalsh(hess) < 0):
        return top
    u = np.linalg.solve(hess, -c[1:3])
    if not np.linalg.norm(u) < radius:
        return top
    y = c[0] + c[1] * u[0] + c[2] * u[1] + c[3] * u[0] ** 2 + c[4] * u[0] * u[1] + c[5] * u[1] ** 2
    return np.array([top[0] + u[0], y, top[2] + u[1]])


def _open_top(V, F, head, p):
    """True when the head part (``head (n,) bool`` on ``V (n, 3), F (m, 3)``) has a hole in
    its top ``skull_cap_fraction``: a boundary edge (used by one face) with both ends there."""
    if not head.any():
        return False
    y = V[head, 1]
    cap = head & (V[:, 1] > float(y.max() - p.skull_cap_fraction * (y.max() - y.min())))
    E, _, count = edge_topology(F, len(V))
    return bool(np.any((count == 1) & cap[E[:, 0]] & cap[E[:, 1]]))


def _skull_tip(H, p):
    """The crown: the highest point of the head cap (the body stands upright in the
    canonical frame, so the scalp vertex farthest along the head bone is the top one;
    dev bodies: the head bone leans 0-8 degrees from the vertical), refined to the apex
    of the local paraboloid (``crown_fit_radius``).

    When the top of the head is missing (scans), the crown is the top of a sphere
    fitted to the upper ``skull_cap_fraction`` of the head, if that dome rises more
    than ``skull_hole_gap`` above the highest vertex (the rim of the hole).  A closed
    head whose top is flatter than that sphere takes the dome too (three dev bodies: the
    ground-truth crown, the scalp point farthest along the MakeHuman head bone, lies at
    one end of the flat top, and the dome is nearer it than the highest vertex: 0.7-1.0
    cm, against 0.2-3.4); only a real hole (:func:`_open_top`) is warned about.
    ``H`` (m, 3) head vertices. Returns ``(tip (3,), "mesh" | "dome")``.
    """
    up = np.array([0.0, 1.0, 0.0])
    top = H[np.argmax(H[:, 1])]
    if p.crown_fit_radius > 0:
        top = _crown_apex(H, top, p.crown_fit_radius)
    y0, y1 = float(H[:, 1].min()), float(top[1])
    cap = H[H[:, 1] > y1 - p.skull_cap_fraction * (y1 - y0)]
    if len(cap) < 10:
        return top, "mesh"
    c, R = sphere_fit(cap)
    dome = c + R * up
    if np.isfinite(dome).all() and dome[1] > y1 + p.skull_hole_gap and R < (y1 - y0):
        return dome, "dome"
    return top, "mesh"


def _ball_of_foot(V, F, foot, an, d, L, p):
    """Centre ``(3,)`` of the widest section of the foot across its length, between
    ``foot_ball_range`` of the ankle-to-tip length ``L`` along the horizontal foot
    direction ``d (3,)``: vertical cuts normal to ``d`` (exact, not vertex slabs, so the
    place moves continuously with the shape), the place the weighted mean of the cuts
    within ``foot_ball_tol`` of the widest (:func:`_soft_extremum`).  None where the
    foot cannot be cut."""
    fm = foot[F].all(1)
    if not fm.any():
        return None
    X = V[F[fm]] - an                                # (f, 3, 3) corners from the ankle
    side = unit(np.cross(np.array([0.0, 1.0, 0.0]), d))
    t = X @ d                                        # (f, 3) along the foot
    w = X @ side                                     # (f, 3) across
    st = np.linspace(p.foot_ball_range[0], p.foot_ball_range[1], p.foot_ball_stations) * L
    lo, hi = np.full(len(st), np.inf), np.full(len(st), -np.inf)
    ylo, yhi = np.full(len(st), np.inf), np.full(len(st), -np.inf)
    cnt = np.zeros(len(st))
    for a, b in ((0, 1), (1, 2), (2, 0)):            # edges crossing each station's plane
        ta, tb = t[:, a:a + 1], t[:, b:b + 1]
        cr = (ta - st[None]) * (tb - st[None]) < 0   # (f, k)
        fi, ki = np.nonzero(cr)
        u = (st[ki] - ta[fi, 0]) / (tb[fi, 0] - ta[fi, 0])
        wq = w[fi, a] + u * (w[fi, b] - w[fi, a])
        yq = X[fi, a, 1] + u * (X[fi, b, 1] - X[fi, a, 1])
        np.minimum.at(lo, ki, wq)
        np.maximum.at(hi, ki, wq)
        np.minimum.at(ylo, ki, yq)
        np.maximum.at(yhi, ki, yq)
        np.add.at(cnt, ki, 1.0)
    ok = cnt >= 6
    if ok.sum() < 3:
        return None
    width = np.where(ok, hi - lo, 0.0)
    i = int(np.argmax(width))
    # the widest place is a broad, flat maximum: the weighted mean station of the run
    # within foot_ball_tol of the peak (its single widest station jumped 1 cm along
    # the foot between triangulations)
    j = _soft_extremum(np.arange(len(st), dtype=np.float64), width, i, 1, p.foot_ball_tol)
    k = np.flatnonzero(ok)
    # the section's centre: the middle of its extent across and in height (a mean of
    # the cut points would lean towards the densely triangulated side)
    wm = np.interp(j, k, 0.5 * (lo[ok] + hi[ok]))
    ym = np.interp(j, k, 0.5 * (ylo[ok] + yhi[ok]))
    tm = float(np.interp(j, np.arange(len(st)), st))
    cen = tm * d + wm * side + ym * np.array([0.0, 1.0, 0.0])
    return an + cen


def _cap_tip(P, origin, d, depth):
    """The end ``(3,)`` of the points ``P (k, 3)`` along the unit direction ``d (3,)``
    from ``origin (3,)``: the centroid of the points within ``depth`` of the farthest
    one, moved along ``d`` to the farthest one's depth (``depth <= 0``: the farthest
    point itself).  Across the direction the cap's centre does not depend on which
    vertex of the triangulation happens to lie nearest the end."""
    h = (P - origin) @ d
    top = float(h.max())
    if depth <= 0:
        return P[int(np.argmax(h))]
    c = P[h >= top - depth].mean(0)
    return c + (top - float((c - origin) @ d)) * d


def _tips_and_neck(V, F, masks, axes, joints, limbs, p, warnings, x0, fine=None):
    def points(part):
        # a part's points: the full-resolution surface's when given (see find_joints)
        if fine is None:
            return V[masks[part]]
        return fine[0][masks[part][fine[2]]]

    # hand and foot tips: the ends of the caps along the limb direction
    for s in "lr":
        wr = joints[f"{s}_radiocarpal"].position
        H = points(f"{s}_hand")
        # the hand's direction: the bisector of the forearm (elbow -> wrist) and of the
        # wrist -> hand centroid line (the centroid alone follows the extent of the hand
        # label; on a coarse hand the farthest finger along it changed, 1M vs 20K 3.8 cm)
        d = unit(unit(wr - joints[f"{s}_elbow"].position) + unit(H.mean(0) - wr))
        tip = _cap_tip(H, wr, d, p.tip_cap_depth)
        joints[f"{s}_hand_tip"] = Joint(tip, 0.8, "site", "hand cap: centre of its end")
        an = joints[f"{s}_talocrural"].position
        Ft = points(f"{s}_foot")
        d = Ft.mean(0) - an
        d[1] = 0.0
        d = unit(d)
        # ball of the foot: the widest foot section between the ankle and the tip
        if fine is None:
            mtp = _ball_of_foot(V, F, masks[f"{s}_foot"], an, d, float(((Ft - an) @ d).max()), p)
        else:
            mtp = _ball_of_foot(fine[0], fine[1], masks[f"{s}_foot"][fine[2]], an, d,
                                float(((Ft - an) @ d).max()), p)
        if mtp is not None:
            # the foot's long axis runs from the ankle through the ball of the foot
            # (the second ray); the tip is the toe that ends farthest along it, among
            # those near it (the big toe and the second toe end a few mm apart)
            a = mtp - an
            a[1] = 0.0
            if np.linalg.norm(a) > 1e-6:
                d = unit(a)
            side = unit(np.cross(np.array([0.0, 1.0, 0.0]), d))
            near = np.abs((Ft - mtp) @ side) < p.foot_tip_halfwidth
            cand = Ft[near] if near.sum() >= 3 else Ft
        else:
            cand = Ft
        tip = _cap_tip(cand, an, d, p.tip_cap_depth)
        joints[f"{s}_forefoot_tip"] = Joint(tip, 0.8, "site", "foot cap: centre of its end along the foot axis")
        if mtp is None:
            mtp = an + 0.7 * (tip - an)
        joints[f"{s}_metatarsophalangeal"] = Joint(mtp, 0.5, "joint", "widest foot section")
    # head
    neck = axes["neck"]
    Hd = points("head")
    tip, how = _skull_tip(Hd, p)
    joints["skull_tip"] = Joint(tip, 0.8 if how == "mesh" else 0.5, "site", f"head cap: crown ({how})")
    if how == "dome" and _open_top(V, F, masks["head"], p):
        warnings.append("skull_tip: the top of the head is open; the crown was placed on the fitted skull dome")
    jb = _boundary_centroid(V, masks, "neck", "head")
    sb = _skullbase(V, F, masks, p)
    if sb is None:
        _, q, _ = neck.project(jb[None])
        warnings.append("skullbase: no chin found on the head profile; the neck/head junction was used")
        joints["skullbase"] = Joint(q[0], 0.3, "joint", "neck/head junction on the neck axis")
    else:
        q = sb[None]
        joints["skullbase"] = Joint(sb, 0.7, "joint", "head section at the chin height")
    # vt1 at the base of the neck axis: the centre of the section where the neck's
    # sections widen into the shoulders (the annotation's neck/trunk cut).  (The centroid
    # of the neck/trunk label boundary was used: it moves by a proxy edge between
    # triangulations; the section centre does not: vt1 1.44 -> 1.11 cm on the dev
    # bodies, its 1M-vs-20K shift 0.76 -> 0.58 cm on average.)  The spine lies in the
    # body's mid-plane: across, vt1 is at the mid-plane of the back (a neck label
    # spilling over one shoulder moved the neck axis 4-10 cm sideways on the raised-arm
    # body).
    q1 = neck.A[:1].copy()
    q1[0, 0] = x0
    # (its depth and vc4 are set with the other vertebrae, :func:`_spine_joints`)
    joints["vt1"] = Joint(q1[0], 0.7, "joint", "base of the neck axis, in the mid-plane")
    # sternoclavicular: top front of the trunk, between the neck and the shoulder
    for s in "lr":
        sh = joints[f"{s}_shoulder"].position
        v1 = q1[0]
        y = v1[1] - p.sternoclavicular_drop * abs(sh[0] - v1[0])
        x = v1[0] + p.sternoclavicular_across * (sh[0] - v1[0])
        z = v1[2] + p.sternoclavicular_front
        joints[f"{s}_sternoclavicular"] = Joint(np.array([x, min(y, sh[1] + 0.03), z]), 0.4, "joint",
                                                "between the neck base and the shoulder")


def implausible(joints, stature):
    """The final plausibility check of a standing body's joints (the paper's last
    step: symmetry and proportions, here as hard limits that no standing person
    breaks): the reasons the joints cannot be a standing body, empty if none.

    Parameters
    ----------
    joints : dict
        Joint name -> ``(3,)`` position in the canonical frame (metres, +Y up).
    stature : float
        Body height (metres).

    Returns
    -------
    list of str
    """
    P = {n: np.asarray(getattr(j, "position", j), dtype=np.float64) for n, j in joints.items()}
    out = []
    y = {n: float(q[1]) for n, q in P.items()}
    sho = max(y["l_shoulder"], y["r_shoulder"])
    if y["skull_tip"] < sho or y["skullbase"] < y["humanoid_root"]:
        out.append("the head is not above the shoulders")
    elif not (0.08 * stature <= y["skull_tip"] - sho <= 0.30 * stature and y["skullbase"] - sho >= 0.03 * stature):
        # (dev bodies and their variants: crown 0.16-0.22, skull base 0.08-0.14 statures
        # above the higher shoulder)
        out.append(f"the head and the shoulders are not where a person has them (crown "
                   f"{(y['skull_tip'] - sho) / stature:.2f}, skull base {(y['skullbase'] - sho) / stature:.2f} "
                   f"statures above the shoulders)")
    for s in "lr":
        if not (y[f"{s}_hip"] > y[f"{s}_knee"] > y[f"{s}_talocrural"]):
            out.append(f"the {s} leg's joints are not one above the other (hip, knee, ankle)")
        if y[f"{s}_shoulder"] < y[f"{s}_hip"]:
            out.append(f"the {s} shoulder is below the hip")

    def seg(a, b):
        return float(np.linalg.norm(P[a] - P[b]))

    for a, b, what in (("shoulder", "elbow", "upper arms"), ("elbow", "radiocarpal", "forearms"),
                       ("hip", "knee", "thighs"), ("knee", "talocrural", "shanks")):
        la, lb = seg(f"l_{a}", f"l_{b}"), seg(f"r_{a}", f"r_{b}")
        if min(la, lb) < 0.02 * stature or max(la, lb) > 1.5 * min(la, lb):
            out.append(f"the {what} differ in length ({100 * la:.0f} / {100 * lb:.0f} cm)")
    return out
