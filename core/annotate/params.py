"""Parameters and result of the annotation (paper section 4.1)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["AnnotateParams", "Annotation"]


@dataclass(frozen=True)
class AnnotateParams:
    """Parameters of the annotation (paper section 4.1; boundary refinement reconstructed)."""

    min_group_fraction: float = 0.012
    """Limb groups holding less than this fraction of the body's surface vertices
    are not body limbs (small tubes on the trunk: folded into the trunk)."""

    min_group_extent: float = 0.08
    """Limb groups reaching less than this fraction of the stature from the trunk
    are folded into the trunk (bumps, not limbs)."""

    level_step: float = 1.0
    """Profile level spacing, in median edge lengths of the mesh."""

    smooth_levels: int = 3
    """Moving-average width (levels) applied to the section profile."""

    merge_ratio: float = 1.35
    """The limb ends where the section exceeds this times the smallest section of
    the preceding ``merge_window`` (the iso-line has left the limb for the trunk)."""

    merge_window: float = 0.045
    """Trailing window of the merge test, fraction of stature (8 cm on 1.8 m:
    limbs taper slowly, junctions widen within a few cm)."""

    neck_ratio: float = 1.15
    """Head/neck boundary: coming down from the head, the first level whose section
    is below this times the neck minimum (the jaw line)."""

    junction_slope: float = 2.0
    """A limb meets the trunk where its section (iso-line length) grows faster than this
    per unit of geodesic distance, measured over one limb radius (2 pi sin(alpha): a
    cone of half-angle 18.6 deg; limbs taper at 0.2-0.8, bent elbows included;
    reconstructed)."""

    shoulder_margin: float = 0.3
    """Arm/trunk boundary this many arm radii beyond the junction (the deltoid belongs
    to the arm; dev bodies: ground truth 0-0.3 radii beyond, more on scans with holes
    in the armpits; reconstructed)."""

    junction_lag: float = 1.0
    """The limb/trunk boundary lies this many profile levels (``level_step``) beyond the
    place where the section growth crosses ``junction_slope``, interpolated between the
    levels, before the margins below.  (The boundary used to be the first level over
    the threshold, rounded up to a level again after the margin: on average about one
    level beyond the crossing, as the margins were set; but it moved by whole levels,
    1-2 cm, between triangulations of one body, and the shoulder, hip and elbow placed
    from the boundary moved with it.  14 clean dev bodies remade at 20K vertices in
    four vertex orders: the largest joint move between the orders 1.12 -> 1.01 cm on
    average per body, the shoulders' 0.67 -> 0.45 cm, the elbows' 0.62 -> 0.56.)"""

    crotch_margin: float = 0.3
    """Leg/trunk boundary this many leg radii before the junction (the buttock belongs
    to the trunk; dev bodies: ground truth 0.1-0.5 radii before; reconstructed)."""

    head_ratio: float = 1.15
    """Head/neck boundary on the planar neck profile (slices perpendicular to the neck
    axis): coming down from the head, the first slice shorter than this times the
    neck's narrowest slice (the slice leaves the chin; dev bodies: 1.13-1.15x at the
    ground-truth jaw line; reconstructed)."""

    neck_base_ratio: float = 1.25
    """Neck/trunk boundary: below the narrowest neck slice, where the slices grow longer
    than this times it (the trapezius slope; reconstructed), interpolated between the two
    slices.  (1.35 before the interpolation; measured on the dev bodies with it: 1.35 vt1
    1.3 cm, 1.25 1.0 cm and parts 92.1 % at least, 1.20 elbows +0.1 cm.)"""

    neck_base_radii: float = 0.8
    """...but at most this many neck radii (``L_min / 2 pi``) below the narrowest slice
    (ground truth 0.6-0.8 radii; reconstructed)."""

    ankle_ratio: float = 1.10
    """Foot/leg boundary on the planar shin profile (slices perpendicular to the shin
    axis): below the narrowest shin slice, the first slice longer than this times it
    (the slice reaches the heel and instep below the ankle joint; reconstructed)."""

    same_limb_ratio: float = 0.75
    """Two tips belong to one limb when the geodesic path between them is shorter than
    this times the sum of their distances to the trunk (a path over the trunk would be
    longer than that sum; reconstructed)."""

    limb_tip_ratio: float = 0.5
    """A limb end nearer the trunk than another is part of that one's limb when the path
    between them is shorter than this times its distance from the trunk (the heel of a
    striding foot behind its toes; reconstructed)."""

    crown_ratio: float = 1.3
    """The head tip (farthest from the trunk along the surface) is replaced by the head
    point farthest from the neck junction in space when that is this many times farther
    (a cavity or a hole's rim of a scan held the surface tip; reconstructed)."""

    tip_cluster: float = 0.1
    """Limb-end tips closer than this fraction of the stature are one limb (fingertips
    of one hand, toes of one foot)."""

    arm_floor_clearance: float = 0.15
    """A human's arms end above the feet: arm tips lower than this fraction of the
    stature above the lowest foot tip mean the shape is not a standing human."""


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
