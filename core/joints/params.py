"""Parameters of joint location (paper section 4.2)."""
from dataclasses import dataclass, field

from .types import _BLEND, _DIP


@dataclass(frozen=True)
class TailorParams:
    """The paper's Tailor cues on the limbs (section 4.2; :mod:`core.joints.tailor_cues`)."""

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

    end_tolerance: float = 2.0
    """The wrist/ankle lies within this many limb radii of the end of the limb tube
    (where the hand/foot cap begins; reconstructed)."""

    tailor_kmax: int = 3
    """Tailor candidates: the clusters of K-means with k = 2 (the paper's number of
    joints per limb) and of finer partitions up to this k (the "other clusters" the
    integrity check chooses from, section 4.2)."""

    tailor_support: float = 1.5
    """Stable Tailor Blend/Dip candidates within this many radii of a joint raise its
    confidence (the paper's cue, used as corroboration)."""


@dataclass(frozen=True)
class LimbParams:
    """Limb profiles, end joints and knee/elbow cues (section 4.2; :mod:`core.joints.limbs`)."""

    profile_step: float = 0.005
    """Spacing (metres) of the cross-sections cut along each limb's centre line
    (reconstructed: well below the size of the narrowings, about a vertex spacing)."""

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

    wrist_min_tol: float = 0.01
    """The narrowest forearm section is the weighted mean station of the run of
    stations whose perimeter is within this fraction of the least one
    (:func:`soft_extremum`): the forearm's taper ends in a shallow minimum whose single
    lowest station jumped between triangulations (10 dev bodies, 1M vs 20K wrists up
    to 1.24 cm apart -> 0.66).  0 = that lowest station."""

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

    tailor_weight: float = 0.5
    """Weight of a Tailor cluster's stability across scales (pair displacement, number
    of scales) against the proportion term when choosing the knee/elbow."""

    agree_radius: float = 1.5
    """Two independent cues (a Tailor cluster, a narrowing, a bend) within this many
    section radii agree on the joint (reconstructed: about the size of the joint zone)."""

    agree_weight: float = 0.5
    """Weight of the agreement between independent cues."""


@dataclass(frozen=True)
class IntegrityParams:
    """The integrity check of the knee/elbow choice (section 4.2; :mod:`core.joints.limb_choice`)."""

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

    max_ratio_term: float = 1.5
    """A chosen knee/elbow candidate more than this many ratio tolerances off the
    control-skeleton proportion is rejected (integrity check): the joint is placed by
    the proportion, flagged, with a low confidence (the 408 choices on the dev bodies and
    their degraded, remeshed and 1M versions: at most 1.32, median 0.36)."""

    symmetry_tolerance: float = 0.12
    """Left and right segment lengths may differ by this fraction before the less
    plausible side is re-chosen (section 4.2: "the first resulting skeleton is not
    necessarily symmetric")."""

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

    mirror_min_ratio_term: float = 2.0
    """Mirroring is considered only when every narrowing, bend and Tailor candidate of
    the side is this many ratio tolerances off the control-skeleton proportion (the
    real lower/upper ratios of the dev bodies span 0.88-1.08 arms, 1.00-1.18 legs, so
    a candidate one tolerance off may well be right)."""

    symmetric_pool_temperature: float = 1.0
    """The two knees (elbows) are placed at one segment proportion (the bones of both
    sides have the same lengths): the cost-weighted mean, ``exp(-cost / temperature)``,
    of the two sides' chosen proportions (integrity check, section 4.2).  A side whose
    cue is weak then follows a side whose cue is strong (a Tailor cluster found on one
    knee only, depending on the triangulation).  0 = each side keeps its own."""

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


@dataclass(frozen=True)
class HipParams:
    """Hips and the crotch (section 4.2 crotch junction; :mod:`core.joints.roots`)."""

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


@dataclass(frozen=True)
class ShoulderParams:
    """Shoulders (section 4.2 armpit junction; :mod:`core.joints.roots`)."""

    upper_arm_probe: float = 0.10
    """Before the elbow is known, the upper-arm direction is taken from the arm
    junction to the centre line this far (metres) down the arm."""

    shoulder_inset: float = 0.3
    """The shoulder centre lies on the upper-arm line extended this many upper-arm
    radii beyond the armpit junction loop, into the trunk (dev bodies: the ground
    truth lies within 1.5 cm of that line, -1..+1 radii around the junction)."""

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

    shoulder_front: float = 0.08
    """Front to back, the shoulder centre of a lowered arm lies on the upper-arm centre
    line (a line fitted to the upper-arm sections, extended into the junction), this
    many upper-arm radii in front of it (14 clean dev bodies: the ground-truth joint
    lies 0.05 (sd 0.12) radii, 0.5 cm (sd 0.65), in front of the line, the muscular
    bodies 1.2-1.6 cm).  The centroid of the armpit junction loop, used before, moved
    0.4-2.7 cm front to back between triangulations of one body: the label boundary it
    follows runs 1-2 cm differently round the arm."""

    shoulder_chest_offset: float = 0.04
    """For an elevated arm, the shoulder centre lies on the upper-arm centre line this
    far (metres) lateral of the chest wall below the armpit (the humeral head sits on
    the glenoid, lateral of the ribcage; dev bodies 2.5-5.5 cm, pose invariant: the
    same body in A and T pose gives the same offset)."""

    shoulder_chest_band: tuple = (0.06, 0.10)
    """Height band (metres below the armpit) where the chest wall is measured."""

    shoulder_elevation: tuple = (55.0, 85.0)
    """Arm elevation (degrees from hanging) over which the shoulder moves from the
    armpit-loop rule (lowered / A pose: the loop top is the acromion) to the chest-wall
    rule (T pose, raised arm: the arm tube ends lateral of the joint and the loop top
    slides along the trapezius).  Blended in between (smoothstep)."""

    shoulder_pool_deg: float = 10.0
    """Upper arms held alike (directions within this many degrees, one mirrored): the
    two shoulders are mirror-averaged across the mid-plane (:func:`_pool_shoulders`);
    0 = off."""


@dataclass(frozen=True)
class SpineParams:
    """The back profile and the spine joints (section 4.2, torso; :mod:`core.joints.spine`)."""

    spine_band: float = 0.25
    """Half-width of the back strip searched for the spine, as a fraction of the trunk
    half-width (section 4.2: the nearest mesh points to the spine's main axis)."""

    spine_samples: int = 120
    """Catmull-Rom resampling density of the back profile (section 4.2)."""

    spine_extremum_tol: float = 0.005
    """Back-profile samples within this depth (metres) of an extremum share it (see
    :func:`soft_extremum`)."""

    spine_extremum_gap: int = 3
    """... and that run of samples goes on across notches of at most this many samples
    (about 2 cm of back) outside the tolerance: a one-sample notch in the flat upper
    back cut the run, the kyphosis jumping 3.7 cm between a 1M and a 20K version of one
    body (vt10 shifts on 12 dev bodies 3.2 cm at most -> 1.3; vt10 error 2.63 -> 2.72
    cm; measured when the profile was the most posterior vertex per height bin -- the
    exact cuts of :func:`back_profile` are smoother, the gap was kept)."""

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

    vc4_fraction: float = 0.7
    """vc4 (4th cervical vertebra) along the neck from vt1 to the skull base.  Measured
    on the 19 dev bodies with vt1 at the base of the neck axis: 0.5 (the middle of the
    seven cervical vertebrae) 2.2 cm error, 0.6 1.1, 0.7 0.64, 0.8 1.5 (the skull base
    sits at the chin height, and the cervical column leans forward into the skull)."""


@dataclass(frozen=True)
class HeadParams:
    """The skull base and the neck base (section 4.2; :mod:`core.joints.head_tips`)."""

    skullbase_depth: float = 0.37
    """The skull base lies this fraction of the head depth (back of the head to the
    chin, at the chin height) in front of the back of the head (dev bodies: 0.34-0.39;
    the atlanto-occipital joint is behind the jaw, in the posterior half of the head)."""

    skullbase_strip: float = 0.015
    """Half-width (metres) of the mid-sagittal strip whose front profile gives the chin."""

    skullbase_slab: float = 0.01
    """Half-height (metres) of the slab at the chin height measured for the head depth
    (wide enough to hold vertices of sparse scans)."""

    skullbase_chin_tol: float = 0.002
    """Front-profile bins within this (metres) of the chin's most anterior one share the
    chin height (their weighted mean; the single most anterior bin jumped with the
    triangulation)."""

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


@dataclass(frozen=True)
class TipParams:
    """The crown, the hand and foot tips, the ball of the foot (section 4.2 sites; :mod:`core.joints.head_tips`)."""

    crown_fit_radius: float = 0.03
    """The crown is the apex of the paraboloid fitted to the head surface within this
    distance (metres; across and below) of its highest vertex, when that apex is a
    maximum within the same distance (0 = the highest vertex itself).  The highest
    vertex alone is wherever a triangulation happened to put one on the flat top of
    the head: 1M vs 20K versions of the dev bodies 2.3 cm apart at most -> 0.7; crown
    error on the dev bodies 0.76 -> 0.73 cm."""

    skull_cap_fraction: float = 0.4
    """Top part of the head's height fitted by a sphere (the skull dome) when the crown
    is sought (section 4.2 sites; dev bodies: the cap above the ears, 0.3-0.5)."""

    skull_hole_gap: float = 0.005
    """The crown is taken on the fitted dome, not on the mesh, when the dome rises more
    than this above the highest head vertex (m): scans often miss the top of the head
    (bodies README); dev scans with a hole: 1-3 cm."""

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

    foot_ball_range: tuple = (0.45, 0.9)
    """Part of the ankle-to-tip length searched for the ball of the foot (the widest
    section: the metatarsophalangeal joints)."""

    foot_ball_stations: int = 19
    """Number of cuts across the foot over that range."""

    foot_ball_tol: float = 0.002
    """Foot sections within this (metres) of the widest one share the ball of the foot
    (their weighted mean place along the foot)."""

    foot_tip_halfwidth: float = 0.015
    """The forefoot tip is sought among the foot vertices within this distance
    (metres) of the foot's long axis (ankle -> ball of the foot)."""


@dataclass(frozen=True)
class JointParams:
    """Parameters of joint location (paper section 4.2), one group per body region."""

    tailor: TailorParams = field(default_factory=TailorParams)
    """The paper's Tailor cues on the limbs."""

    limb: LimbParams = field(default_factory=LimbParams)
    """Limb profiles, end joints and knee/elbow cues."""

    integrity: IntegrityParams = field(default_factory=IntegrityParams)
    """The integrity check of the knee/elbow choice."""

    hip: HipParams = field(default_factory=HipParams)
    """Hips and the crotch."""

    shoulder: ShoulderParams = field(default_factory=ShoulderParams)
    """Shoulders."""

    spine: SpineParams = field(default_factory=SpineParams)
    """The back profile and the spine joints."""

    head: HeadParams = field(default_factory=HeadParams)
    """The skull base and the neck base."""

    tips: TipParams = field(default_factory=TipParams)
    """The crown, the hand and foot tips, the ball of the foot."""
