"""Evaluation against ground truth: the dev bodies, their figures, scan-like defects.

The dev bodies (``<bodies>/manifest.json``, ``<id>.joints.json`` and
``<id>.parts.npy``) carry ground-truth joints and part labels.  This module reads
them (:func:`load_ground_truth`), measures an extraction against them (joint
errors and the limb-joint mean, part agreement, missing parts, limbs labelled on
the wrong side) and makes the scan-like defects the robustness figures degrade
a body with (:func:`scan_like` and its parts; fixed seeds, deterministic).  The
evaluation, robustness and stress scripts and the tests all use it, so a figure
means the same everywhere.  bpy-free; only :func:`subdivided` and
:func:`remeshed` need ``trimesh``.
"""
import json
import os
from dataclasses import dataclass, field

import numpy as np

from .errors import SkelexError

__all__ = ["LIMB_JOINTS", "UNIT_M", "MIN_SIDE_SHARE", "GroundTruth", "read_manifest", "body_entries",
           "clean_body_ids", "load_ground_truth", "recipe_canonical", "canonical_metres", "canonical_body",
           "FrameChange", "joint_errors_cm",
           "joint_shifts_cm", "limb_error_cm", "limb_summary", "PartAgreement", "part_agreement",
           "missing_parts", "wrong_side_limbs", "ScanDefects", "normal_noise", "punch_holes", "add_debris",
           "add_floor", "flip_faces", "duplicate_vertices", "scan_like", "subdivided", "remeshed"]

#: The 12 limb joints whose mean error is the "limb" figure of every evaluation.
LIMB_JOINTS = ("l_hip", "r_hip", "l_knee", "r_knee", "l_talocrural", "r_talocrural",
               "l_shoulder", "r_shoulder", "l_elbow", "r_elbow", "l_radiocarpal", "r_radiocarpal")

#: Metres per unit of a ground-truth file's ``units``.
UNIT_M = {"m": 1.0, "cm": 0.01, "mm": 0.001}

#: Share of a ground-truth limb (arm + hand, leg + foot) that must be labelled on its own
#: side rather than the other for the limb not to count as swapped (fraction; the stress
#: test's criterion: a swap labels most of the limb on the other side).
MIN_SIDE_SHARE = 0.9

#: A remade body is re-clustered when the subdivision overshoots its target by more
#: than this factor (ratio; below it the subdivided mesh is close enough).
REMESH_SLACK = 1.3


# ----------------------------------------------------------------------------- ground truth

@dataclass(frozen=True)
class GroundTruth:
    """One dev body and its ground truth.

    Attributes
    ----------
    id : str
    mesh_path : str
        The body's mesh file.
    doc : dict
        The parsed ``<id>.joints.json`` (``joints``, ``units``, ``parts``, ``recipe``, ...).
    joints : dict of str to (3,) float
        Ground-truth joint positions in the file's frame and units.
    scale_m : float
        Metres per file unit.
    parts : (n,) int64 or None
        Ground-truth part per mesh vertex (index into ``part_names``, -1 for debris).
    part_names : tuple of str
        Names of the ground-truth parts (empty without part labels).
    """

    id: str
    mesh_path: str
    doc: dict = field(repr=False)
    joints: dict = field(repr=False)
    scale_m: float = 1.0
    parts: object = field(default=None, repr=False)
    part_names: tuple = ()

    def skeleton(self):
        """The ground truth as a :class:`core.skeleton.Skeleton` (see ``from_ground_truth``)."""
        from .skeleton import from_ground_truth

        return from_ground_truth(self.doc)


def read_manifest(bodies_dir):
    """The parsed ``bodies_dir/manifest.json``.

    Raises
    ------
    SkelexError
        No readable manifest in ``bodies_dir``.
    """
    path = os.path.join(str(bodies_dir), "manifest.json")
    try:
        with open(path) as fh:
            man = json.load(fh)
    except (OSError, ValueError) as exc:
        raise SkelexError(f"no readable body manifest at {path} ({exc}).") from exc
    if not isinstance(man, dict) or not isinstance(man.get("bodies"), list):
        raise SkelexError(f"{path} is no body manifest (a 'bodies' list).")
    return man


def body_entries(bodies_dir, only=None):
    """The manifest entries of ``bodies_dir`` (dicts with ``id``, ``file``, ``joints``, ...),
    in manifest order; ``only``: just these ids."""
    return [b for b in read_manifest(bodies_dir)["bodies"] if not only or b["id"] in only]


def clean_body_ids(bodies_dir, only=None):
    """Ids of the bodies that are not degraded scans (no ``degradations``), in manifest
    order; ``only`` restricts them."""
    return [b["id"] for b in body_entries(bodies_dir, only) if not b["degradations"]]


def load_ground_truth(bodies_dir, body):
    """The ground truth of one dev body.

    Parameters
    ----------
    bodies_dir : str
        Folder of ``manifest.json``.
    body : str or dict
        A body id or its manifest entry.

    Returns
    -------
    GroundTruth

    Raises
    ------
    SkelexError
        Unknown body, or a ground-truth file that cannot be read.
    """
    bodies_dir = str(bodies_dir)
    entry = body
    if isinstance(body, str):
        entry = next((b for b in read_manifest(bodies_dir)["bodies"] if b["id"] == body), None)
        if entry is None:
            raise SkelexError(f"no body {body!r} in {os.path.join(bodies_dir, 'manifest.json')}.")
    if not isinstance(entry, dict) or "joints" not in entry or "file" not in entry:
        raise SkelexError("load_ground_truth: expected a body id or a manifest entry with 'file' and 'joints'.")
    path = os.path.join(bodies_dir, entry["joints"])
    try:
        with open(path) as fh:
            doc = json.load(fh)
    except (OSError, ValueError) as exc:
        raise SkelexError(f"cannot read the ground-truth joints {path} ({exc}).") from exc
    units = doc.get("units", "m")
    if units not in UNIT_M:
        raise SkelexError(f"{path}: unknown units {units!r} (one of {', '.join(UNIT_M)}).")
    joints = {n: np.asarray(p, dtype=np.float64) for n, p in doc.get("joints", {}).items()}
    parts, names = None, ()
    parts_file = entry.get("parts") or doc.get("parts", {}).get("file")
    if parts_file and os.path.exists(os.path.join(bodies_dir, parts_file)):
        parts = np.load(os.path.join(bodies_dir, parts_file)).astype(np.int64)
        names = tuple(doc["parts"]["names"])
    return GroundTruth(id=entry["id"], mesh_path=os.path.join(bodies_dir, entry["file"]), doc=doc,
                       joints=joints, scale_m=UNIT_M[units], parts=parts, part_names=names)


def recipe_canonical(P, doc):
    """Points ``P (n, 3)`` of the file's frame in the generator's canonical frame ``(n, 3)``
    (metres, +Y up, facing +Z), through the inverse of the joints document ``doc``'s
    ``recipe.canonical_to_file_matrix`` (4, 4)."""
    try:
        M = np.asarray(doc["recipe"]["canonical_to_file_matrix"], float)
    except (KeyError, TypeError) as exc:
        raise SkelexError("recipe_canonical: the document has no recipe.canonical_to_file_matrix.") from exc
    if M.shape != (4, 4):
        raise SkelexError(f"recipe_canonical: canonical_to_file_matrix is {M.shape}, not (4, 4).")
    Minv = np.linalg.inv(M)
    return _points(P, "recipe_canonical") @ Minv[:3, :3].T + Minv[:3, 3]


def canonical_metres(V, doc):
    """File coordinates ``V (n, 3)`` in metres, +Y up, +Z front, +X the body's left, the
    floor at 0 and the body centred on the vertical axis ``(n, 3)`` (from the joints
    document ``doc``'s ``units``, ``up``, ``front`` and ``left``)."""
    V = _points(V, "canonical_metres")
    s = UNIT_M[doc.get("units", "m")]
    up = np.array([0, 1, 0] if doc.get("up", "+Y") == "+Y" else [0, 0, 1], float)
    front, left = np.asarray(doc["front"], float), np.asarray(doc["left"], float)
    Vc = (V @ np.stack([left, up, front], axis=1)) * s
    return Vc - [Vc[:, 0].mean(), Vc[:, 1].min(), Vc[:, 2].mean()]


def canonical_body(bodies_dir, body):
    """A dev body and its ground-truth joints in the generator's canonical frame (metres,
    +Y up, facing +Z; :func:`recipe_canonical`), where :func:`scan_like`'s defects (holes
    at the crown and soles, a floor) are defined.

    Parameters
    ----------
    bodies_dir : str
    body : str or dict
        A body id or its manifest entry.

    Returns
    -------
    V : (n, 3) float
    F : (m, 3) int
    joints : dict of str to (3,) float
    """
    from .mesh_io import load_mesh

    gt = load_ground_truth(bodies_dir, body)
    V, F = load_mesh(gt.mesh_path)
    joints = {k: recipe_canonical(np.asarray(v)[None], gt.doc)[0] for k, v in gt.doc["joints"].items()}
    return recipe_canonical(V, gt.doc), F, joints


@dataclass(frozen=True)
class FrameChange:
    """Another frame for a body of the canonical frame: yawed, Z-up, off-origin, in
    other units (:meth:`apply`; :meth:`invert` maps points back)."""

    #: Yaw about the vertical (degrees).
    yaw_deg: float = 211.0
    #: Offset after the rotation (m).
    offset_m: tuple = (0.3, -1.2, 2.0)
    #: File units per metre (1000: millimetres).
    units_per_m: float = 1000.0

    def matrix(self):
        """The rotation ``(3, 3)``: the yaw, then +Y up to +Z up."""
        t = np.radians(self.yaw_deg)
        yaw = np.array([[np.cos(t), 0, np.sin(t)], [0, 1, 0], [-np.sin(t), 0, np.cos(t)]])
        return np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]) @ yaw

    def apply(self, P):
        """Canonical points ``(n, 3)`` in the changed frame ``(n, 3)``."""
        return (_points(P, "FrameChange.apply") @ self.matrix().T + np.array(self.offset_m)) * self.units_per_m

    def invert(self, P):
        """Points ``(n, 3)`` (or one ``(3,)``) of the changed frame in the canonical one."""
        return (np.asarray(P, float) / self.units_per_m - np.array(self.offset_m)) @ self.matrix()


def _points(P, who):
    P = np.asarray(P, float)
    if P.ndim != 2 or P.shape[1] != 3:
        raise SkelexError(f"{who}: expected points of shape (n, 3), got {P.shape}.")
    return P


# ----------------------------------------------------------------------------- joints

def joint_errors_cm(found, truth, scale_m=1.0):
    """Distance in cm of each ground-truth joint to the joint found of that name.

    Parameters
    ----------
    found : dict of str to (3,) float
        Joints found, in the ground truth's frame and units.
    truth : dict of str to (3,) float
        Ground-truth joints.
    scale_m : float
        Metres per unit.

    Returns
    -------
    dict of str to float or None
        In the order of ``truth``; None for a joint not found.
    """
    out = {}
    for name, p in truth.items():
        if name in found:
            out[name] = float(np.linalg.norm(np.subtract(found[name], p)) * scale_m * 100.0)
        else:
            out[name] = None
    return out


def joint_shifts_cm(moved, ref, scale_m=1.0):
    """Distance in cm of each joint of ``ref`` to the joint of that name in ``moved``.

    Parameters
    ----------
    moved, ref : dict of str to (3,) float
        Two skeletons in one frame; ``moved`` has every joint of ``ref``.
    scale_m : float
        Metres per unit.

    Returns
    -------
    dict of str to float
        In the order of ``ref``.
    """
    missing = [k for k in ref if k not in moved]
    if missing:
        raise SkelexError(f"joint_shifts_cm: joints missing from the moved skeleton: {', '.join(missing)}.")
    return {k: float(np.linalg.norm(np.subtract(moved[k], ref[k])) * scale_m * 100.0) for k in ref}


def limb_summary(errors_cm):
    """``(mean, max)`` in cm over :data:`LIMB_JOINTS` of per-joint errors; ``(None, None)``
    when one of them is missing or None."""
    limb = [errors_cm.get(c) for c in LIMB_JOINTS]
    if any(x is None for x in limb):
        return None, None
    return float(np.mean(limb)), float(np.max(limb))


def limb_error_cm(found, truth, scale_m=1.0):
    """Mean distance in cm of the 12 limb joints (:data:`LIMB_JOINTS`) to the ground truth,
    or None when one of them was not found (see :func:`joint_errors_cm`)."""
    return limb_summary(joint_errors_cm(found, {k: truth[k] for k in LIMB_JOINTS if k in truth}, scale_m))[0]


# ----------------------------------------------------------------------------- parts

@dataclass(frozen=True)
class PartAgreement:
    """Part labels found against the ground truth.

    Attributes
    ----------
    agreement : float
        Share of the ground-truth body vertices (label >= 0) that carry the part of the
        same name.
    per_part : dict of str to float
        Per ground-truth part present: the share of its vertices labelled with it.
    """

    agreement: float
    per_part: dict


def _labels(parts, names, who):
    parts = np.asarray(parts)
    if parts.ndim != 1 or (parts.size and not np.issubdtype(parts.dtype, np.integer)):
        raise SkelexError(f"{who}: part labels must be a 1-D integer array, got {parts.dtype} {parts.shape}.")
    parts = parts.astype(np.int64)
    if parts.size and parts.max() >= len(names):
        raise SkelexError(f"{who}: part label {int(parts.max())} but only {len(names)} part names.")
    return parts


def part_agreement(found, found_names, truth, truth_names):
    """Vertex agreement of parts found with ground-truth parts, compared by name.

    Parameters
    ----------
    found : (n,) int
        Part found per vertex (index into ``found_names``, -1 for none).
    found_names : sequence of str
    truth : (n,) int
        Ground-truth part per vertex (index into ``truth_names``; < 0: debris, skipped).
    truth_names : sequence of str

    Returns
    -------
    PartAgreement
    """
    found = _labels(found, found_names, "part_agreement")
    truth = _labels(truth, truth_names, "part_agreement")
    if found.shape != truth.shape:
        raise SkelexError(f"part_agreement: {len(found)} labels found for {len(truth)} ground-truth vertices.")
    found_names = list(found_names)
    # compare by name (ids may differ); a ground-truth part never found matches no vertex
    mapping = np.array([found_names.index(n) if n in found_names else -99 for n in truth_names])
    body = truth >= 0
    agreement = float((mapping[truth[body]] == found[body]).mean())
    per = {}
    for k, n in enumerate(truth_names):
        m = truth == k
        if m.any():
            per[n] = float((found[m] == mapping[k]).mean())
    return PartAgreement(agreement=agreement, per_part=per)


def missing_parts(parts, names, expected=None):
    """The names of ``expected`` (default ``names``) that label no vertex of ``parts (n,)``
    (index into ``names`` per vertex, -1 for none)."""
    parts = _labels(parts, names, "missing_parts")
    found = set(names[i] for i in np.unique(parts[parts >= 0]))
    return [n for n in (names if expected is None else expected) if n not in found]


def wrong_side_limbs(found, found_names, truth, truth_names, min_share=MIN_SIDE_SHARE):
    """Ground-truth limbs labelled on the other side: of the vertices of the ground-truth
    ``l_arm`` + ``l_hand`` (and right arm, legs + feet), fewer than ``min_share`` of those
    labelled with an arm (leg) part carry the own side's.

    Parameters
    ----------
    found : (n,) int
        Part found per vertex (index into ``found_names``).
    found_names : sequence of str
        With the ``l_``/``r_`` arm, hand, leg and foot parts.
    truth : (n,) int
        Ground-truth part per vertex (index into ``truth_names``).
    truth_names : sequence of str
    min_share : float

    Returns
    -------
    list of str
        ``"l_arm"``, ``"l_leg"``, ... for each swapped limb.
    """
    found = _labels(found, found_names, "wrong_side_limbs")
    truth = _labels(truth, truth_names, "wrong_side_limbs")
    found_names, truth_names = list(found_names), list(truth_names)
    try:
        swapped = []
        for side, other in (("l_", "r_"), ("r_", "l_")):
            for limb, ext in (("arm", "hand"), ("leg", "foot")):
                m = np.isin(truth, [truth_names.index(side + limb), truth_names.index(side + ext)])
                own = np.isin(found[m], [found_names.index(side + limb), found_names.index(side + ext)]).sum()
                opp = np.isin(found[m], [found_names.index(other + limb), found_names.index(other + ext)]).sum()
                if m.any() and own < min_share * (own + opp):
                    swapped.append(side + limb)
    except ValueError as exc:
        raise SkelexError(f"wrong_side_limbs: a limb part is not named ({exc}).") from exc
    return swapped


# ----------------------------------------------------------------------------- scan-like defects

@dataclass(frozen=True)
class ScanDefects:
    """Strengths of the defects of :func:`scan_like` (moderate: what a real scan has)."""

    #: Standard deviation of the displacement along the normals (m; scanner noise is 1-3 mm).
    noise_m: float = 0.0015
    #: Radius of the holes at the crown and under each sole (m; unseen regions).
    hole_radius_m: float = 0.03
    #: Height above the lowest vertex of the band the soles' holes are centred in (m).
    sole_band_m: float = 0.01
    #: Fraction of the faces whose winding is reversed.
    flip_fraction: float = 0.03
    #: Fraction of the faces split off onto duplicated vertices (unwelded seams).
    duplicate_fraction: float = 0.02
    #: Number of small floating tetrahedra (dust, stray points).
    debris_count: int = 6


def _mesh(V, F, who):
    V = _points(V, who)
    F = np.asarray(F)
    if F.ndim != 2 or F.shape[1] != 3 or not np.issubdtype(F.dtype, np.integer):
        raise SkelexError(f"{who}: expected integer triangles of shape (m, 3), got {F.dtype} {F.shape}.")
    return V, F


def normal_noise(V, F, sigma=0.002, seed=0):
    """Gaussian displacement of standard deviation ``sigma`` (m) along the vertex normals
    (scanner noise) of ``V (n, 3)`` in metres, ``F (m, 3)``; returns ``V (n, 3), F``."""
    from .mesh import vertex_normals  # (numba: imported when needed)

    V, F = _mesh(V, F, "normal_noise")
    rng = np.random.RandomState(seed)
    N = vertex_normals(V, F)
    return V + N * rng.normal(scale=sigma, size=(len(V), 1)), F


def punch_holes(V, F, centres, radius=0.03):
    """Delete the faces whose centroid lies within ``radius`` (m) of a centre ``(k, 3)``
    (unseen regions); returns ``V (n, 3), F (m', 3)``."""
    V, F = _mesh(V, F, "punch_holes")
    C = V[F].mean(axis=1)
    keep = np.ones(len(F), bool)
    for c in centres:
        keep &= np.linalg.norm(C - np.asarray(c), axis=1) > radius
    return V, F[keep]


def add_debris(V, F, count=5, seed=0, size=0.02):
    """Add ``count`` floating tetrahedra of edge ``size`` (m) beside the body (dust, stray
    points); returns ``V (n + 4 count, 3), F (m + 4 count, 3)``."""
    V, F = _mesh(V, F, "add_debris")
    rng = np.random.RandomState(seed)
    lo, hi = V.min(axis=0), V.max(axis=0)
    Vs, Fs = [V], [F]
    n = len(V)
    tet = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float) * size
    tf = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    for _ in range(count):
        # (shifted along +X by 0.4 of the width: mostly beside the body, not in it)
        c = lo + rng.rand(3) * (hi - lo) + [0.4 * (hi - lo)[0], 0, 0]
        Vs.append(tet + c)
        Fs.append(tf + n)
        n += 4
    return np.vstack(Vs), np.vstack(Fs)


def add_floor(V, F, size=0.6, cells=6):
    """Add a square floor fragment of side ``size`` (m) in ``cells`` x ``cells`` quads,
    5 mm below the lowest vertex (+Y up); returns the mesh with it appended."""
    V, F = _mesh(V, F, "add_floor")
    y = V[:, 1].min() - 0.005
    cx, cz = V[:, 0].mean(), V[:, 2].mean()
    g = np.linspace(-size / 2, size / 2, cells + 1)
    X, Z = np.meshgrid(g + cx, g + cz)
    P = np.stack([X.ravel(), np.full(X.size, y), Z.ravel()], axis=1)
    idx = np.arange(P.shape[0]).reshape(cells + 1, cells + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    Ff = np.concatenate([np.stack([a, c, b], 1), np.stack([a, d, c], 1)]) + len(V)
    return np.vstack([V, P]), np.vstack([F, Ff])


def flip_faces(V, F, fraction=0.05, seed=0):
    """Reverse the winding of a random ``fraction`` of the faces; returns ``V, F (m, 3)``."""
    V, F = _mesh(V, F, "flip_faces")
    rng = np.random.RandomState(seed)
    F = F.copy()
    sel = rng.rand(len(F)) < fraction
    F[sel] = F[sel][:, ::-1]
    return V, F


def duplicate_vertices(V, F, fraction=0.05, seed=0):
    """Split a random ``fraction`` of the faces off onto duplicated vertices (unwelded
    seams); the first ``n`` vertices stay.  Returns ``V (n + 3 k, 3), F (m, 3)``."""
    V, F = _mesh(V, F, "duplicate_vertices")
    rng = np.random.RandomState(seed)
    sel = np.flatnonzero(rng.rand(len(F)) < fraction)
    n = len(V)
    F = F.copy()
    newV = V[F[sel].ravel()]
    F[sel] = n + np.arange(len(sel) * 3).reshape(-1, 3)
    return np.vstack([V, newV]), F


def scan_like(V, F, seed=0, defects=ScanDefects()):
    """Every defect at once: noise, holes at the crown and soles, flipped faces, unwelded
    seams, debris and a floor fragment.

    The first ``n`` vertices keep their index (moved by the noise), so ground-truth parts
    still apply to them.

    Parameters
    ----------
    V : (n, 3) float
        Vertices in metres, +Y up (the canonical frame).
    F : (m, 3) int
    seed : int
    defects : ScanDefects

    Returns
    -------
    V : (n', 3) float
    F : (m', 3) int
    """
    d = defects
    V, F = normal_noise(V, F, d.noise_m, seed)
    top = V[np.argmax(V[:, 1])]
    soles = V[V[:, 1] < V[:, 1].min() + d.sole_band_m]
    V, F = punch_holes(V, F, [top, soles[np.argmax(soles[:, 0])], soles[np.argmin(soles[:, 0])]], d.hole_radius_m)
    V, F = flip_faces(V, F, d.flip_fraction, seed)
    V, F = duplicate_vertices(V, F, d.duplicate_fraction, seed)
    V, F = add_debris(V, F, d.debris_count, seed)
    V, F = add_floor(V, F)
    return V, F


# ----------------------------------------------------------------------------- remade bodies

def subdivided(V, F, target):
    """``V (n', 3), F (m', 3)``: ``V (n, 3), F (m, 3)`` subdivided at the edge midpoints
    (``trimesh.remesh.subdivide``) until it has at least ``target`` vertices."""
    import trimesh

    V, F = _mesh(V, F, "subdivided")
    m = trimesh.Trimesh(V, F, process=False)
    while len(m.vertices) < target:
        v, f = trimesh.remesh.subdivide(m.vertices, m.faces)
        m = trimesh.Trimesh(v, f, process=False)
    return np.asarray(m.vertices), np.asarray(m.faces)


def remeshed(V, F, target):
    """``V (n', 3), F (m', 3)``: the body ``V (n, 3), F (m, 3)`` subdivided, then uniformly
    re-clustered to about ``target`` vertices (another triangulation of the same surface, of
    uniform density like a scan's; quadric decimation would make it adaptive)."""
    V, F = subdivided(V, F, target)
    if len(V) > REMESH_SLACK * target:
        from .prepare import cluster_decimate

        V, F = cluster_decimate(V, F, target)
    return V, F
