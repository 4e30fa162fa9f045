"""Parameters of joint location (paper section 4.2), one frozen dataclass per body region.

The limb region's groups (:class:`TailorCueParams`, :class:`LimbParams`,
:class:`IntegrityParams`) are defined in :mod:`core.joints.limb_params`.
"""
from dataclasses import dataclass, field

from .limb_params import IntegrityParams, LimbParams, TailorCueParams

__all__ = ["JointParams", "TailorCueParams", "LimbParams", "IntegrityParams", "HipParams", "ShoulderParams",
           "SpineParams", "HeadParams", "TipParams", "PlausibilityParams"]


@dataclass(frozen=True)
class HipParams:
    """Hips and the crotch (section 4.2 crotch junction; :mod:`core.joints.roots`)."""

    crotch_band: float = 0.02
    """m: half-width of the mid-plane strip whose lowest trunk vertex starts the crotch search (x2, x4)."""

    crotch_window: tuple = (0.08, 0.03)
    """m (below, above) that vertex where the mid-plane cut is searched for the crotch; dev-body range."""

    hip_probe_m: float = 0.03
    """m below the crotch where the thigh section for the hip is cut (first tube section); reconstructed."""

    hip_rise: float = 0.95
    """thigh radii above the mid-plane crotch: femoral head in the pelvis; dev-body ground truth."""

    hip_rise_fold: float = 0.62
    """thigh radii above the lowest trunk vertex, where the crotch cannot be cut (thighs touching)."""

    hip_depth_back: float = 0.35
    """thigh radii behind the thigh section centre; fallback when the depth slab is too sparse; dev GT."""

    hip_depth_fraction: float = 0.45
    """fraction of the trunk+thigh depth at hip height (that side) in front of the back; paper 4.2."""

    hip_slab: tuple = (0.04, 0.015)
    """m: (half-width across, half-height) of the hip-depth slab, widened x1.5, x2 if sparse."""

    hip_cut_offsets: tuple = (-0.02, -0.01, 0.0, 0.01, 0.02)
    """m, relative to the probe height: horizontal thigh cuts whose median centre gives the hip across."""

    crotch_band_growth: tuple = (1, 2, 4)
    """factors of crotch_band tried in turn until the strip holds crotch_min_vertices; reconstructed."""

    crotch_min_vertices: int = 3
    """count: least trunk vertices in the mid-plane strip to start the crotch search; reconstructed."""

    crotch_min_cuts: int = 3
    """count: least mid-plane cut points in the window for the mid-plane rule; reconstructed."""

    crotch_floor_fraction: float = 0.1
    """fraction of the window below: a cut reaching this near its floor means touching thighs (fold rule);
    reconstructed."""

    hip_confidence_fallback: float = 0.2
    """confidence 0..1 of a hip at the start of the leg centre line (no thigh section); reconstructed."""

    hip_cut_reach: float = 1.6
    """thigh radii: the horizontal thigh cut loops are taken within this of the section centre; reconstructed."""

    hip_slab_growth: tuple = (1.0, 1.5, 2.0)
    """factors of hip_slab tried in turn until the slab holds hip_slab_min_vertices; reconstructed."""

    hip_slab_min_vertices: int = 10
    """count: least vertices of the hip-height slab measured for the depth; reconstructed."""

    hip_probe_match: float = 0.02
    """m: the thigh section used lies within this of the probe height for the full hip confidence;
    reconstructed."""

    hip_confidence: tuple = (0.7, 0.35)
    """confidence 0..1 of a hip whose section is / is not at the probe height; reconstructed."""


@dataclass(frozen=True)
class ShoulderParams:
    """Shoulders (section 4.2 armpit junction; :mod:`core.joints.roots`)."""

    upper_arm_probe: float = 0.10
    """m down the arm from its first section: point setting the provisional upper-arm direction."""

    shoulder_inset: float = 0.3
    """upper-arm radii past the first arm section into the trunk: fallback (no loop, vertical arm); dev."""

    shoulder_drop: float = 1.0
    """upper-arm radii below the top of the armpit junction loop (humeral head); dev-body ground truth."""

    shoulder_along_arm: float = 0.5
    """upper-arm radii up the arm (towards the trunk) from the armpit loop's centroid; dev-body GT."""

    shoulder_front: float = 0.08
    """upper-arm radii in front of the fitted upper-arm line (lowered arm); dev-body ground truth."""

    shoulder_chest_offset: float = 0.04
    """m lateral of the chest wall, on the upper-arm line (raised arm): glenoid; dev-body ground truth."""

    shoulder_chest_band: tuple = (0.06, 0.10)
    """m below the armpit loop's lowest vertex: (top, bottom) of the band where the chest wall is taken."""

    shoulder_elevation: tuple = (55.0, 85.0)
    """degrees from hanging: smoothstep blend from the armpit-loop rule to the chest-wall rule."""

    shoulder_pool_deg: float = 10.0
    """degrees: upper arms this alike (one mirrored) mirror-average the two shoulders; 0 = off; symmetry."""

    elbow_confidence_exponent: float = 0.5
    """the shoulder's confidence is its own times the elbow's to this power (placed from the elbow);
    reconstructed."""

    shoulder_confidence_fallback: float = 0.2
    """confidence 0..1 of a shoulder at the arm junction (degenerate upper arm); reconstructed."""

    upper_arm_radius_length: float = 0.1
    """m: the upper-arm radius is the median section radius over this length from the junction; reconstructed."""

    armpit_loop_min_vertices: int = 3
    """count: least armpit junction loop vertices for the loop rule; reconstructed."""

    shoulder_confidence_inset: float = 0.4
    """confidence 0..1 of a shoulder on the upper-arm line extended into the junction; reconstructed."""

    arm_min_tilt: float = 0.2
    """sine: the loop rule needs the upper arm this far off vertical (an up direction across it); reconstructed."""

    chest_line_min_lateral: float = 0.2
    """unit x: the chest rule needs an upper-arm line running out sideways at least this much; reconstructed."""

    shoulder_confidence: float = 0.6
    """confidence 0..1 of a shoulder from the loop or chest rule (before the elbow factor); reconstructed."""

    upper_arm_fit_fraction: float = 0.6
    """fraction of the sections towards the elbow fitted by the upper-arm line; reconstructed."""

    upper_arm_fit_min: int = 3
    """count: least sections of that fit, else no line; reconstructed."""

    chest_band_min_vertices: int = 5
    """count: least trunk vertices in the chest band to measure the chest wall; reconstructed."""


@dataclass(frozen=True)
class SpineParams:
    """The back profile and the spine joints (section 4.2, torso; :mod:`core.joints.spine`)."""

    spine_band: float = 0.25
    """fraction of the trunk half-width: half-width of the back strip profiled; paper 4.2 spine axis."""

    spine_samples: int = 120
    """count: Catmull-Rom resampling of the back profile; paper 4.2."""

    spine_extremum_tol: float = 0.005
    """m of depth: back-profile samples this near an extremum share it (_soft_extremum); mesh stability."""

    spine_extremum_gap: int = 3
    """count of samples (~2 cm) outside the tolerance a shared extremum run may cross; mesh stability."""

    spine_windows: tuple = ((-0.15, 0.25), 0.6, 0.1)
    """fractions of the hips-to-vt1 span: basin range, lordosis top, kyphosis gap; paper 4.2 three ranges."""

    spine_depth: float = 0.30
    """fraction of trunk depth in front of the back: default spine-joint depth (every call overrides it)."""

    sacroiliac_depth: float = 0.47
    """fraction of the trunk section depth from the back at the basin height; dev-body ground truth."""

    lumbar_depth: float = 0.19
    """fraction of the trunk depth from the back for vl5 and vl1; dev-body ground truth."""

    thoracic_depth: float = 0.25
    """fraction of the trunk depth from the back for vt10; dev-body ground truth."""

    cervical_depth: float = 0.35
    """fraction of the trunk depth from the back for vt1 at the neck base; dev-body ground truth."""

    vl5_fraction: float = 0.39
    """fraction from the hips' height to the dorsal maximum: vl5 height; dev-body GT (not the lordosis)."""

    vl1_fraction: float = 0.575
    """fraction from the hips' height to the dorsal maximum: vl1 height; dev-body ground truth."""

    vt10_fraction: float = 0.92
    """fraction from the hips' height to the dorsal maximum: vt10 height; dev-body ground truth."""

    vc4_fraction: float = 0.7
    """fraction of the way from vt1 to the skull base: vc4; dev-body ground truth."""

    back_bottom_percentile: float = 0.5
    """percent: the back profile starts at this height percentile of the trunk; reconstructed."""

    back_normal_z: float = -0.3
    """unit z: trunk vertices whose normal points back more than this are the back (Dip search); reconstructed."""

    spine_min_dips: int = 10
    """count: least Dip vertices on the back to place the mid-plane on them (else the whole back); paper 4.2."""

    trunk_halfwidth_percentile: float = 95
    """percent: the trunk half-width is this percentile of the distance from the mid-plane; reconstructed."""

    back_bin: float = 0.01
    """m: height spacing of the back profile cuts; reconstructed."""

    back_min_bins: int = 12
    """count: least heights of the back profile; reconstructed."""

    back_profile_normal_z: float = 0.2
    """unit z: faces of vertices with normals below this (not facing front) are cut for the back profile;
    reconstructed."""

    back_min_points: int = 8
    """count: least traced back heights, else the back cannot be traced; reconstructed."""

    basin_search_split: int = 2
    """the unconstrained basin is sought in the lower 1/this of the back profile samples; paper 4.2 ranges."""

    lumbar_fallback_top: float = 0.6
    """fraction of the basin-to-neck span: upper bound of the unconstrained lumbar search; paper 4.2 ranges."""

    weak_lumbar_sd: float = 0.5
    """depth s.d.: a lumbar curve shallower than this is reported as weak; reconstructed."""

    spine_confidence_sd: float = 2
    """depth s.d.: a lumbar curve this deep gives the spine joints confidence 1; reconstructed."""

    spine_confidence_floor: float = 0.2
    """least confidence of the spine joints; reconstructed."""

    spine_slab: float = 0.012
    """m: half-height of the body slab measured for the trunk depth at a spine joint; reconstructed."""

    spine_front_strip: float = 0.05
    """m: half-width of the mid-plane strip whose front gives the trunk depth; reconstructed."""

    trunk_depth_fallback: float = 0.2
    """m: trunk depth assumed where the slab is empty; reconstructed."""

    spine_min_span: float = 0.05
    """m: least hips-to-neck span for the anatomical ranges (else the unconstrained extrema); reconstructed."""

    spine_min_span_samples: int = 10
    """count: least profile samples in that span; reconstructed."""

    dorsal_min_above_lumbar: float = 0.04
    """m: the dorsal maximum used lies at least this far above the lumbar minimum; reconstructed."""

    dorsal_min_below_vt1: float = 0.02
    """m: ... and at least this far below vt1; reconstructed."""

    vc4_confidence: float = 0.6
    """confidence 0..1 of vc4 (interpolated on the cervical line); reconstructed."""


@dataclass(frozen=True)
class HeadParams:
    """The skull base and the neck base (section 4.2; :mod:`core.joints.head_tips`)."""

    skullbase_depth: float = 0.37
    """fraction of head depth (back of head to chin, at chin height) in front of the back; dev GT."""

    skullbase_strip: float = 0.015
    """m: half-width of the mid-sagittal strip of the chin front profile (x2 for the back cut)."""

    skullbase_slab: float = 0.01
    """m: half-height of the chin-height slab whose head/neck x-extent centres the skull base across."""

    skullbase_chin_tol: float = 0.002
    """m: front-profile bins this near the most anterior share the chin height; mesh stability."""

    sternoclavicular_drop: float = 0.38
    """m per m: drop below the neck-axis base per lateral distance to the shoulder (clavicle); dev GT."""

    sternoclavicular_across: float = 0.13
    """fraction of the way from the mid-plane (neck base) to the shoulder, across; dev-body GT."""

    sternoclavicular_front: float = 0.006
    """m in front of the neck-axis base; dev-body ground truth."""

    neck_end_percentile: float = 10
    """percent: neck vertices nearest the trunk / head (this percentile) give a derived neck axis's ends;
    reconstructed."""

    neck_fallback_length: float = 0.05
    """m: length of a vertical neck axis where both derived ends coincide; reconstructed."""

    junction_percentile: float = 10
    """percent: neck vertices nearest the head (this percentile) give the neck/head junction; reconstructed."""

    skullbase_min_span: float = 0.04
    """m: least height from the neck bottom to the head centre for a head profile; reconstructed."""

    skullbase_min_bins: int = 3
    """count: least heights of the head front profile; reconstructed."""

    skullbase_back_strip: float = 2
    """factor of skullbase_strip: half-width of the strip whose back gives the head depth; reconstructed."""

    skullbase_min_slab: int = 3
    """count: least slab vertices for the head section's middle (else the head centroid's x); reconstructed."""

    skullbase_confidence: tuple = (0.7, 0.3)
    """confidence 0..1 of a skull base from the chin profile / at the neck/head junction; reconstructed."""

    vt1_confidence: float = 0.7
    """confidence 0..1 of vt1 at the base of the neck axis; reconstructed."""

    sternoclavicular_max_rise: float = 0.03
    """m: the sternoclavicular joint lies at most this far above the shoulder; reconstructed."""

    sternoclavicular_confidence: float = 0.4
    """confidence 0..1 of the sternoclavicular joints; reconstructed."""


@dataclass(frozen=True)
class TipParams:
    """The crown, the hand and foot tips, the ball of the foot (section 4.2 sites;
    :mod:`core.joints.head_tips`)."""

    crown_fit_radius: float = 0.03
    """m: crown = apex of a paraboloid fitted within this of the top vertex; 0 = top vertex; stability."""

    skull_cap_fraction: float = 0.4
    """fraction of head height: top part sphere-fitted for the crown and tested for a hole; paper 4.2."""

    skull_hole_gap: float = 0.005
    """m: crown on the fitted dome's top when it rises more than this above the mesh crown (holes)."""

    tip_cap_depth: float = 0.005
    """m: hand/forefoot tip = centre of the points this near the farthest; 0 = farthest; mesh stability."""

    foot_ball_range: tuple = (0.45, 0.9)
    """fractions of the ankle-to-tip length searched for the widest foot section (MTP); reconstructed."""

    foot_ball_stations: int = 19
    """count: cuts across the foot over foot_ball_range; reconstructed."""

    foot_ball_tol: float = 0.002
    """m of width: foot sections this near the widest share the ball of the foot; mesh stability."""

    foot_tip_halfwidth: float = 0.015
    """m: forefoot tip sought among foot points this near the ankle->ball axis (big/second toe)."""

    crown_fit_min_points: int = 12
    """count: least head points for the crown paraboloid fit (6 coefficients); reconstructed."""

    skull_cap_min_points: int = 10
    """count: least skull-cap points for the dome sphere fit; reconstructed."""

    foot_cut_min_points: int = 6
    """count: least edge crossings of a foot cut to measure its width; reconstructed."""

    foot_min_stations: int = 3
    """count: least measured foot cuts for the ball of the foot; reconstructed."""

    tip_confidence: float = 0.8
    """confidence 0..1 of the hand and forefoot tips; reconstructed."""

    foot_tip_min_points: int = 3
    """count: least foot points near the long axis for the tip (else the whole foot); reconstructed."""

    ball_fallback_fraction: float = 0.7
    """fraction of the ankle-to-tip line where the ball of the foot lies when no cut measures it; reconstructed."""

    ball_confidence: float = 0.5
    """confidence 0..1 of the ball of the foot; reconstructed."""

    skull_tip_confidence: tuple = (0.8, 0.5)
    """confidence 0..1 of a crown on the mesh / on the fitted dome; reconstructed."""


@dataclass(frozen=True)
class PlausibilityParams:
    """Hard limits of the final plausibility check of a standing body (:func:`core.joints.implausible`)."""

    crown_above_shoulder: tuple = (0.08, 0.30)
    """statures: the crown lies within this range above the higher shoulder (dev bodies 0.16-0.22); hard limit."""

    skullbase_above_shoulder: float = 0.03
    """statures: the skull base lies at least this far above the higher shoulder (dev 0.08-0.14); hard limit."""

    min_segment: float = 0.02
    """statures: shortest limb segment (upper arm, forearm, thigh, shank) of a standing body; hard limit."""

    max_lr_segment_ratio: float = 1.5
    """longest left/right ratio of a limb segment of a standing body; hard limit."""


@dataclass(frozen=True)
class JointParams:
    """Parameters of joint location (paper section 4.2), one group per body region."""

    tailor: TailorCueParams = field(default_factory=TailorCueParams)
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

    plausibility: PlausibilityParams = field(default_factory=PlausibilityParams)
    """The hard limits of the final check of a standing body (:func:`core.joints.implausible`)."""
