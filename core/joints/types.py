"""The data of joint location: joints, the joint set, limbs, profiles, candidates.

Small containers shared by the region modules of :mod:`core.joints`, and the part
masks of an annotation.
"""
from dataclasses import dataclass, field

import numpy as np

from ..geometry import Polyline

# Tailor label codes (core/tailor.py; paper Table 1), repeated here so that the joints
# only depend on the TailorResult arrays.
DIP, BLEND = 3, 4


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


@dataclass
class Limb:
    """One limb (arm or leg) as the Tailor cues see it: its centre line, typical tube
    radius and the stable Blend/Dip centroids on it (:mod:`core.joints.tailor_cues`)."""

    name: str            # 'l_arm', ...
    side: str            # 'l' / 'r'
    kind: str            # 'arm' / 'leg'
    axis: Polyline
    radius: float        # typical tube radius, metres
    candidates: np.ndarray   # (c, 4): t, scale index, region size, stability (track std)
    cand_pos: np.ndarray     # (c, 3) centroid positions
    profile: object = None   # its section profile (Profile)


@dataclass
class Profile:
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
        """Station ``(int)`` at arc length ``sq`` (the first at or beyond it, clipped)."""
        return int(np.clip(np.searchsorted(self.s, sq), 0, len(self.s) - 1))


@dataclass
class Cand:
    """A knee/elbow candidate: arc length ``s`` on the limb centre line, the cue that
    produced it, and its evidence (narrowing depth; Tailor stability)."""

    s: float
    cue: str            # 'narrowing' / 'bend' / 'tailor'
    strength: float     # 0..1: narrowing depth (relative), bend, Tailor stability
    agree: float = 0.0  # 0..1: support by an independent cue at the same place
    cost: float = 0.0   # plausibility cost of this candidate alone (lower is better)
    ratio_term: float = np.inf  # |log(lower/upper / expected)| in ratio_tolerance units


@dataclass(frozen=True)
class Body:
    """What every region measures: the analysis mesh and its annotation.

    ``V (n, 3)`` canonical metres, ``F (m, 3)``, ``N (n, 3)`` vertex normals,
    ``labels (n, k)`` Tailor labels per scale, ``masks``: part name -> ``(n,)`` bool,
    ``edges (e, 2)`` the unique edges of ``F``, ``fine``: ``(V_fine, F_fine,
    proxy_of_fine)`` or None (see :func:`core.joints.find_joints`).
    """

    V: np.ndarray
    F: np.ndarray
    N: np.ndarray
    labels: np.ndarray
    masks: dict
    edges: np.ndarray
    fine: tuple = None

    def points(self, part):
        """A part's points ``(k, 3)``: the full-resolution surface's when given."""
        if self.fine is None:
            return self.V[self.masks[part]]
        return self.fine[0][self.masks[part][self.fine[2]]]


@dataclass(frozen=True)
class SpineProfile:
    """The back profile (section 4.2, torso): the Catmull-Rom curve ``y, z (k,)``
    (height, depth of the back surface), its curvature ``kappa (k,)``, the mid-plane
    ``x0`` and half-width ``half_w`` of the trunk, the unconstrained extrema heights
    (basin, lumbar minimum, dorsal maximum, shoulder), the traced range
    (``bottom_y`` .. ``top_y``) and a confidence 0..1 from the lumbar curve's depth."""

    y: np.ndarray
    z: np.ndarray
    kappa: np.ndarray
    x0: float
    half_w: float
    basin_y: float
    lumbar_y: float
    dorsal_y: float
    shoulder_y: float
    top_y: float
    bottom_y: float
    confidence: float


@dataclass(frozen=True)
class LimbSide:
    """One limb after its root and end joints: the candidates of its knee/elbow.

    ``root_s``, ``s_end``: arc lengths of the root (hip, shoulder) and the end joint
    (ankle, wrist) on the limb centre line; ``pool``: its costed knee/elbow candidates
    (:class:`Cand`); ``joints``: the root and end joints found; ``warnings``."""

    name: str
    kind: str
    profile: object
    root_s: float
    s_end: float
    pool: list
    joints: dict
    warnings: tuple

    @property
    def lens(self):
        """``(root_s, s_end)``."""
        return self.root_s, self.s_end


@dataclass(frozen=True)
class Placed:
    """A knee/elbow placed on its limb: arc length ``s``, confidence, source,
    corrections (tuple of str) and the chosen candidate (None: by the proportion)."""

    s: float
    confidence: float
    source: str
    corrections: tuple
    cand: object


def part_mask(ann, name):
    """Vertex mask ``(n,) bool`` of the part ``name`` of the annotation ``ann``, None
    when the annotation has no such part."""
    try:
        i = list(ann.part_names).index(name)
    except ValueError:
        return None
    return np.asarray(ann.parts) == i
