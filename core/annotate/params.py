"""Parameters and result of the annotation (paper section 4.1).

The tuning history of the parameters (earlier values, measurements on the dev bodies)
is in ``docs/tuning/annotate.md``, keyed by parameter.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["AnnotateParams", "Annotation"]


@dataclass(frozen=True)
class AnnotateParams:
    """Parameters of the annotation (paper section 4.1; the boundary refinement is
    reconstructed).  Radii are ``section length / 2 pi`` at the place named."""

    # -- the paper's rules (section 4.1) -------------------------------------------------
    min_group_extent: float = 0.08
    """Limb ends nearer the trunk than this fraction of the stature are bumps, not limbs (rule 2)."""

    tip_cluster: float = 0.1
    """Limb-end tips closer than this fraction of the stature are one limb: fingers, toes (rule 2)."""

    limb_tip_ratio: float = 0.5
    """A tip whose path to a farther tip is below this times its trunk distance is that limb's (ratio; rule 2)."""

    same_limb_ratio: float = 0.75
    """Head tips joined by a path below this times their trunk distances' sum are one head (ratio; rule 3)."""

    crown_ratio: float = 1.3
    """The crown replaces the head tip when this many times farther from the neck junction (ratio; rule 3)."""

    head_max_area: float = 0.5
    """A head carved from the trunk blob has at most this fraction of the blob's area (rule 3, reconstructed)."""

    arm_floor_clearance: float = 0.15
    """Arm tips below this fraction of the stature above the feet: not a standing human (rules 4-5)."""

    tip_side_weight: float = 0.5
    """Weight of the tip's x beside the junction's in a limb's side (fraction; rule 6, reconstructed)."""

    # -- section profiles ----------------------------------------------------------------
    level_step: float = 1.0
    """Profile level spacing, in median edge lengths of the mesh (mesh resolution; reconstructed)."""

    smooth_levels: int = 3
    """Moving-average width of the geodesic section profiles, in levels (mesh noise; reconstructed)."""

    slice_smooth: int = 3
    """Moving-average width of the planar neck and shin slice profiles, in slices (reconstructed)."""

    profile_reach: float = 0.25
    """Limb profiles run this fraction of the stature beyond the trunk's nearest point (reconstructed)."""

    tube_start_percentile: float = 5.0
    """The main tube starts at this percentile of its distances from the tip (percent; reconstructed)."""

    no_tube_mid: float = 0.5
    """Without a tube, mid-limb is at this fraction of the tip's distance to the trunk (reconstructed)."""

    no_tube_start: float = 0.25
    """Without a tube, the main tube starts at this fraction of the tip's trunk distance (reconstructed)."""

    # -- limb/trunk junctions ------------------------------------------------------------
    junction_slope: float = 2.0
    """Limb meets trunk where the section grows faster than this per unit distance (2 pi sin 18.6 deg)."""

    junction_min_window: float = 2.0
    """The junction's growth is measured over one limb radius, at least this many levels (reconstructed)."""

    junction_lag: float = 1.0
    """Limb/trunk boundary this many levels beyond the growth crossing, interpolated (reconstructed)."""

    shoulder_margin: float = 0.3
    """Arm/trunk boundary this many arm radii beyond the junction: the deltoid is arm (reconstructed)."""

    crotch_margin: float = 0.3
    """Leg/trunk boundary this many leg radii before the junction: the buttock is trunk (reconstructed)."""

    # -- head and neck -------------------------------------------------------------------
    neck_ratio: float = 1.15
    """A neck narrows below peak / this; the jaw is at this times the neck minimum (ratio; reconstructed)."""

    merge_ratio: float = 1.35
    """Below a neck, the shoulders widen the section to this times the neck's narrowest (ratio; reconstructed)."""

    neck_min_reach: float = 4.0
    """Neck slices need the head tip this many levels from the neck base (reconstructed)."""

    neck_slice_below: float = 3.0
    """Neck slices start this many neck-base radii below the geodesic junction (oblique iso-lines; reconstructed)."""

    neck_search_below: float = 2.0
    """The narrowest neck slice is looked for from this many neck-base radii below the junction (reconstructed)."""

    neck_min_slices: int = 6
    """Fewest neck slices from ``neck_search_below`` up for the planar neck (count; reconstructed)."""

    neck_narrowing: float = 1.3
    """The neck slice has a head above and shoulders below this many times longer (ratio; reconstructed)."""

    head_ratio: float = 1.15
    """Jaw line: going up, the last slice below this times the narrowest neck slice (ratio; reconstructed)."""

    neck_base_ratio: float = 1.25
    """Neck base: going down, where slices exceed this times the narrowest, interpolated (trapezius; reconstructed)."""

    neck_base_radii: float = 0.8
    """...but at most this many neck radii below the narrowest slice (reconstructed)."""

    # -- wrist and ankle -----------------------------------------------------------------
    extremity_min_drop: float = 0.05
    """Smallest narrowing taken as wrist or ankle, fraction of the widest hand/foot section (reconstructed)."""

    extremity_fallback: float = 0.5
    """An extremity boundary beyond the junction is put at this fraction of the limb length (reconstructed)."""

    ankle_shin_radii: float = 4.0
    """The shin axis runs to the section this many ankle radii up the leg (reconstructed)."""

    ankle_slice_below: float = 8.0
    """Shin slices from this many ankle radii below the ankle guess (the whole foot; reconstructed)."""

    ankle_slice_above: float = 3.0
    """...to this many ankle radii above it (reconstructed)."""

    ankle_search_below: float = 1.5
    """The narrowest shin slice is looked for from this many ankle radii below the guess (reconstructed)."""

    ankle_search_above: float = 2.0
    """...to this many ankle radii above it (reconstructed)."""

    ankle_min_slices: int = 3
    """Fewest shin slices in that search window for the planar ankle (count; reconstructed)."""

    ankle_ratio: float = 1.10
    """Ankle: below the narrowest shin slice, the first slice longer than this times it (ratio; reconstructed)."""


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
    warnings : list of str
    """

    parts: np.ndarray
    part_names: tuple
    segment_part: dict
    axes: dict
    warnings: list = field(default_factory=list)
