"""Parameters of joint location (paper section 4.2)."""
from dataclasses import dataclass, field

from .types import BLEND, DIP


@dataclass(frozen=True)
class TailorParams:
    """The paper's Tailor cues on the limbs (section 4.2; :mod:`core.joints.tailor_cues`)."""

    feature_labels: tuple = (BLEND, DIP)
    """Tailor label codes (Blend, Dip) whose uniform regions give joint candidates; paper 4.2."""

    distal_margin: float = 0.35
    """fraction of the hand/foot extent along the limb axis added to the Tailor region; reconstructed."""

    min_region_faces: int = 2
    """count: uniform-label regions with fewer faces are noise; reconstructed."""

    track_radius: float = 1.5
    """limb radii: nearest centroid at another scale joins a track within this; paper 4.2 invariance."""

    track_std: float = 0.8
    """limb radii: centroids whose track s.d. exceeds this are dropped; paper 4.2 std filter."""

    max_region_spread: float = 1.0
    """limb radii: regions whose faces spread (s.d. along the axis) more are no joint zone; reconstructed."""

    min_track_scales: int = 2
    """count: least number of scales (own included) in a centroid's track; reconstructed."""

    end_tolerance: float = 2.0
    """limb radii: Tailor clusters this near the wrist/ankle are end candidates (confidence); reconstructed."""

    tailor_kmax: int = 3
    """count: K-means k runs 2..tailor_kmax; finer partitions give paper 4.2's 'other clusters'."""

    tailor_support: float = 1.5
    """section radii: an end Tailor cluster this near the wrist/ankle adds 0.2 confidence; paper 4.2 cue."""

    tailor_disp_cap: float = 10
    """limb radii: a cluster's pair displacement is capped at this in its stability; reconstructed."""

    tailor_full_scales: tuple = (2.0, 0.5)
    """(count, fraction of the scales): a cluster seen at max(of these) scales has full stability; reconstructed.
    (count, fraction of the scales): a cluster seen at max(of these) scales has full stability; reconstructed."""

    tailor_dedupe_radius: float = 0.5
    """limb radii: a cluster this near an earlier one (finer k) is the same candidate; reconstructed."""

    limb_radius_fallback: float = 0.03
    """m: limb tube radius for the Tailor candidates where no section was measured; reconstructed."""

    end_support_bonus: float = 0.2
    """confidence added to a wrist/ankle that a Tailor end cluster supports (tailor_support); paper 4.2 cue."""


@dataclass(frozen=True)
class LimbParams:
    """Limb profiles, end joints and knee/elbow cues (section 4.2; :mod:`core.joints.limbs`)."""

    profile_step: float = 0.005
    """m: station spacing along limb centre lines (and skull-base front-profile bins); reconstructed."""

    root_line: float = 0.10
    """m: root (hip/shoulder) projected on a line fitted to this much centre line; 0 = on the line; recon."""

    root_line_skip: float = 0.02
    """m: the root_line fit starts this far from the centre line's start (curved junction); reconstructed."""

    foot_turn_deg: float = 40.0
    """degrees above horizontal: foot begins where the leg centre line turns flatter; paper 4.2 cue."""

    foot_turn_rel_deg: float = 35.0
    """degrees: or where it turns this far from the shank direction (lifted foot); reconstructed."""

    shank_probe: float = 3.0
    """section radii above the annotated foot boundary where the shank direction is taken; reconstructed."""

    end_window: float = 4.0
    """section radii before the hand boundary / foot turn searched for the narrowest section; recon."""

    end_after: float = 1.5
    """section radii after the annotated hand boundary searched for the narrowest section; reconstructed."""

    ankle_widening: float = 1.25
    """factor: ankle where the perimeter past the narrowest shank section reaches this; dev-body GT."""

    wrist_offset: float = 0.45
    """section radii distal of the narrowest forearm section, when no widening is found; dev-body GT."""

    wrist_widening: float = 1.08
    """factor: wrist placed before where the perimeter past the narrowest reaches this; 0 = off; dev GT."""

    wrist_before: float = 0.4
    """section radii (at the narrowest) before the wrist_widening place; dev-body ground truth."""

    wrist_min_tol: float = 0.01
    """fraction of the least perimeter: stations this close share the narrowest forearm section; recon."""

    knee_offset: float = 0.6
    """section radii proximal of the knee narrowing (top of the shin below the condyles); dev-body GT."""

    elbow_offset: float = 0.25
    """section radii proximal of the elbow narrowing (narrowing candidates only); dev-body ground truth."""

    knee_front: float = 0.1
    """section radii in front (+z, normal to the leg) of the section centre: condyle hinge; dev-body GT."""

    elbow_front: float = -0.2
    """section radii in front of the section centre (<0: behind, olecranon); dev-body ground truth."""

    ankle_front: float = -0.1
    """shank section radii in front of the section centre at the ankle (<0: behind); dev-body GT."""

    ankle_medial: float = 0.1
    """shank section radii medial (towards the mid-plane) of the section centre at the ankle; dev-body GT."""

    min_half_width: float = 1.2
    """section radii: narrowing window half-width; prominence and rim taken within 3x this; reconstructed."""

    mid_margin: float = 1.5
    """section radii: knee/elbow candidates are kept this far from the root and the end joint; recon."""

    bend_half_width: float = 2.0
    """section radii: the centre-line bend is measured over +-this (window kept on the tube); recon."""

    bend_min_deg: float = 25.0
    """degrees: a centre-line bend above this is a knee/elbow candidate (bent poses); reconstructed."""

    prominence_weight: float = 0.5
    """cost units: weight of a narrowing's depth (and of a bend) vs the ratio term; paper 4.2 integrity."""

    narrowing_prominence: float = 0.002
    """fraction of the median perimeter: least prominence of an arm narrowing (default); reconstructed."""

    knee_narrowing_prominence: float = 0.01
    """fraction of the median perimeter: least prominence of a leg (knee) narrowing; noise robustness."""

    narrowing_level: float = 0.0
    """fraction of depth: narrowing at its basin centroid up to this; 0 = parabola vertex; mesh stability."""

    bulge_level: float = 0.7
    """fraction of height: a bulge is at the centroid of its peak down to this; mesh stability."""

    bulge_half_width: float = 0.6
    """section radii: a perimeter maximum over +-this (bony elbow/knee of a thin limb) is a candidate."""

    bulge_weight: float = 0.2
    """cost units: weight of a bulge's relative height (weaker than a narrowing); reconstructed."""

    tailor_weight: float = 0.5
    """cost units: weight of a Tailor cluster's stability vs the ratio term in knee/elbow cost; paper 4.2."""

    agree_radius: float = 1.5
    """section radii: independent cues within this agree on a joint (cost and source); reconstructed."""

    agree_weight: float = 0.5
    """cost units: weight of the agreement of independent cues in the knee/elbow cost; reconstructed."""

    profile_source_percentile: float = 2
    """percent: without a shared trunk edge, the chain vertices within this percentile of trunk distance seed the
    geodesics; reconstructed."""

    profile_min_reached: int = 20
    """count: least chain vertices the geodesic distance must reach, else the limb is not connected; reconstructed.
    count: least chain vertices the geodesic distance must reach, else the limb is not connected; reconstructed."""

    iso_step_fraction: float = 0.5
    """fraction of profile_step: spacing of the geodesic iso-lines before smoothing and resampling; reconstructed.
    fraction of profile_step: spacing of the geodesic iso-lines before smoothing and resampling; reconstructed."""

    profile_min_iso: int = 10
    """count: least iso-line centres of a limb profile, else the limb is too short; reconstructed."""

    centre_line_smooth: int = 3
    """count: running-mean window (iso-line centres) smoothing the centre line; reconstructed."""

    tangent_smooth: int = 4
    """count: running-mean window (stations) before the centre-line tangent; reconstructed."""

    section_reach: float = 1.6
    """iso-line radii: a section loop is taken within this of its station (with the margin below); reconstructed.
    iso-line radii: a section loop is taken within this of its station (with the margin below); reconstructed."""

    section_reach_margin: float = 0.01
    """m: added to that reach (thin limbs, coarse meshes); reconstructed."""

    perimeter_smooth: int = 3
    """stations: running-mean window of the section perimeters (odd, its ends padded by one); reconstructed."""

    root_line_min_stations: int = 3
    """count: least stations of the fitted root stretch, else the first root_line of the line is fitted;
    reconstructed."""

    boundary_percentile: float = 5
    """percent: the distal-part vertices nearest the limb (this percentile) give the annotated boundary;
    reconstructed."""

    boundary_min_fraction: float = 0.3
    """fraction of the chain length: an annotated hand/foot boundary nearer the root is not used; reconstructed."""

    wrist_fallback_window: tuple = (0.5, 0.9)
    """fractions of the chain length searched for the wrist without a usable hand boundary; reconstructed."""

    ankle_confidence: float = 0.7
    """confidence 0..1 of an ankle from the profile (before Tailor support); reconstructed."""

    wrist_confidence: float = 0.8
    """confidence 0..1 of a wrist from the profile (before Tailor support); reconstructed."""

    narrowing_min_stations: int = 3
    """count: least measured sections of a profile searched for narrowings; reconstructed."""

    narrowing_min_separation: int = 2
    """stations: narrowings closer than this to a deeper one are dropped (find_peaks distance); reconstructed."""

    min_window_stations: int = 2
    """stations: least half-width of the narrowing, bulge and bend windows; reconstructed."""

    rim_window: int = 3
    """narrowing half-widths: a narrowing's rim (and prominence) is sought within +-this many; reconstructed."""

    narrowing_full_depth: float = 0.5
    """relative depth (rim / narrowing - 1) of a narrowing of full strength 1; reconstructed."""

    bulge_rim_window: int = 3
    """bulge half-widths: the base of a bulge is sought within +-this many; reconstructed."""

    bulge_min_rise: float = 0.005
    """relative rise: a bulge rising less than this over its base is no candidate; reconstructed."""

    bulge_full_rise: float = 0.1
    """relative rise of a bulge of full strength 1; reconstructed."""

    bend_root_margin: float = 0.3
    """section radii: the bend window stays this far past the root (noisy junction line); reconstructed."""

    bend_end_margin: float = 1.0
    """section radii: the bend window stays this far before the end joint; reconstructed."""


@dataclass(frozen=True)
class IntegrityParams:
    """The integrity check of the knee/elbow choice (section 4.2; :mod:`core.joints.limb_choice`)."""

    leg_ratio: float = 1.03
    """expected lower/upper leg ratio along the centre line, hip to ankle; paper 4.2 (0.95), dev GT 1.03."""

    arm_ratio: float = 1.0
    """expected lower/upper arm ratio, shoulder to wrist along the centre line; paper 4.2 (0.90), dev GT."""

    ratio_tolerance: float = 0.22
    """log units: |log(ratio/expected)| worth 1 cost unit (>1 warned); paper 4.2 indices, reconstructed."""

    max_ratio_term: float = 1.5
    """ratio tolerances: a chosen knee/elbow further off is rejected, placed by proportion; paper 4.2."""

    symmetry_tolerance: float = 0.12
    """fraction: relative L/R segment-length mismatch worth one cost unit in pair choice; paper 4.2."""

    symmetry_weight: float = 1.0
    """cost units per symmetry_tolerance of L/R length mismatch in the knee/elbow pair cost; paper 4.2."""

    pair_temperature: float = 0.4
    """cost units: softmin temperature sharing near-tie L/R pairs (pair_mean); 0 = least-cost pair."""

    mirror_cost: float = 1.0
    """cost units added for placing a knee/elbow by the other side's mirrored proportion; paper 4.2."""

    mirror_min_ratio_term: float = 2.0
    """ratio tolerances: mirroring only when every own non-bulge candidate is this far off; paper 4.2."""

    symmetric_pool_temperature: float = 1.0
    """cost units: both knees (elbows) at one exp(-cost/T)-weighted proportion; 0 = off; paper 4.2."""

    cue_merge_radius: float = 0.03
    """m along the limb: candidates this near the chosen one are cost-weighted into it; mesh stability."""

    cue_merge_temperature: float = 0.3
    """cost units: temperature of the exp(-cost/T) weights of that merge; reconstructed."""

    tailor_place_weight: float = 0.05
    """fraction: relative weight of a Tailor cluster's place in the merge (coarse centroid); 0 = none."""

    pool_report_move: float = 0.01
    """m: a move to the shared proportion longer than this is reported as a correction; reconstructed."""

    proportion_confidence: float = 0.2
    """confidence 0..1 of a knee/elbow placed by the control-skeleton proportion alone; reconstructed."""

    plausible_ratio_term: float = 1.0
    """ratio tolerances: a candidate or placed joint within this of the control proportion is plausible (else
    reported)."""

    mid_confidence_weights: tuple = (0.4, 0.3, 0.3)
    """knee/elbow confidence: exp(-ratio term) times (base + this * cue strength + this * agreement);
    reconstructed."""

    mid_confidence_floor: float = 0.05
    """least confidence of a knee/elbow placed from a candidate; reconstructed."""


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
    """m: the thigh section used lies within this of the probe height for the full hip confidence; reconstructed.
    m: the thigh section used lies within this of the probe height for the full hip confidence; reconstructed."""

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
    """the shoulder's confidence is its own times the elbow's to this power (placed from the elbow); reconstructed.
    the shoulder's confidence is its own times the elbow's to this power (placed from the elbow); reconstructed."""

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
    """The crown, the hand and foot tips, the ball of the foot (section 4.2 sites; :mod:`core.joints.head_tips`).
    The crown, the hand and foot tips, the ball of the foot (section 4.2 sites; :mod:`core.joints.head_tips`)."""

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
