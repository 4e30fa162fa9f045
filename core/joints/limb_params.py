"""Parameters of the limb region of joint location (paper section 4.2): the Tailor cues,
the limb profiles and knee/elbow cues, and the integrity check of the choice.

Re-exported by :mod:`core.joints.params`, which the region modules import.
"""
from dataclasses import dataclass

from .types import BLEND, DIP


@dataclass(frozen=True)
class TailorCueParams:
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
    """(count, fraction of the scales): a cluster seen at max(of these) scales has full stability;
    reconstructed."""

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
    """count: least chain vertices the geodesic distance must reach, else the limb is not connected;
    reconstructed."""

    iso_step_fraction: float = 0.5
    """fraction of profile_step: spacing of the geodesic iso-lines before smoothing and resampling;
    reconstructed."""

    profile_min_iso: int = 10
    """count: least iso-line centres of a limb profile, else the limb is too short; reconstructed."""

    centre_line_smooth: int = 3
    """count: running-mean window (iso-line centres) smoothing the centre line; reconstructed."""

    tangent_smooth: int = 4
    """count: running-mean window (stations) before the centre-line tangent; reconstructed."""

    section_reach: float = 1.6
    """iso-line radii: a section loop is taken within this of its station (with the margin below);
    reconstructed."""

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
