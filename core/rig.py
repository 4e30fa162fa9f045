"""The rig of a skeleton, bpy-free: joints, bone frames, bone names and skin weights.

What the Blender layer (``skelex_addon.rigging``) builds its armature and vertex
groups from, as plain arrays:

* :class:`RigInput`: what a rig is made of (a skeleton, part labels, the body frame
  and, for the weight solve on the analysis proxy, the prepared mesh); made from an
  extraction (:meth:`RigInput.from_extraction`) or from a known skeleton;
* :func:`rig_joints` (the level of articulation) and :func:`bone_names_for` (the
  naming preset);
* :func:`bone_frames`: head, tail and roll of every bone (:func:`roll_reference`:
  rotating a bone about its local +X flexes its joint);
* the weights: :func:`choose_weights` (Blender's bone heat or the core solver, on the
  full mesh or the proxy), :func:`judge_bone_heat`, :func:`solve_core_weights`,
  :func:`fill_unweighted` and :func:`quantize` (the 1/:data:`WEIGHT_STEPS` grid
  Blender's vertex groups get).

The weight solver (:mod:`core.weights`, numba kernels) is imported only when
:func:`solve_core_weights` runs, so importing this module compiles nothing.
"""
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from .errors import SkelexError
from .skeleton import bone_name_map

__all__ = ["LOA1", "WEIGHT_STEPS", "PROXY_FALLBACK_FRACTION", "HEAT_MAX_UNWEIGHTED", "MIN_BONE_FRACTION",
           "MIN_BONE_LENGTH", "ALONG_FRONT_COS", "WEIGHT_METHODS", "RigInput", "WeightPlan", "rig_joints",
           "bone_names_for", "min_bone_length", "roll_reference", "bone_frames", "choose_weights",
           "judge_bone_heat", "fill_unweighted", "quantize", "solve_core_weights", "normalize_heat",
           "first_use_note"]

#: H-ANIM LOA-1 joints and sites (NOTES.md section 4); LOA-2 keeps everything the core found.
LOA1 = frozenset({"humanoid_root", "sacroiliac", "vl5", "skullbase", "skull_tip"} | {
    f"{s}_{n}" for s in "lr" for n in ("hip", "knee", "talocrural", "metatarsophalangeal", "forefoot_tip",
                                        "shoulder", "elbow", "radiocarpal", "hand_tip")})

#: Steps per unit weight of the written vertex groups (1/1024: exact in float32, and rows
#: sum to exactly one after :func:`quantize`).
WEIGHT_STEPS = 1024
#: When bone heat fails, the weights are solved on the analysis proxy if it has fewer than
#: this fraction of the mesh's vertices (a decimated proxy: the full-resolution solve
#: would be slow); a fraction of the vertex count.
PROXY_FALLBACK_FRACTION = 0.5
#: Bone heat failed when more than this fraction of the body's vertices is left without
#: weight (NOTES.md section 6: Blender reports success even then).
HEAT_MAX_UNWEIGHTED = 0.01
#: Shortest bone, as a fraction of the skeleton's extent along up (Blender drops
#: zero-length bones; a shorter bone extends along the body frame).
MIN_BONE_FRACTION = 0.02
#: Shortest bone in the rig's units whatever the stature (a degenerate skeleton).
MIN_BONE_LENGTH = 1e-4
#: A bone whose direction has a cosine above this with the body's front (a foot) takes
#: up as its roll reference instead of front (dimensionless; about 45 degrees).
ALONG_FRONT_COS = 0.7

#: Weight methods of :func:`choose_weights`: 'AUTO' (Blender's bone heat, the core solver
#: as fallback; the proxy for large meshes) and 'CORE' (the core solver only).
WEIGHT_METHODS = ("AUTO", "CORE")


@dataclass
class RigInput:
    """What a rig is built from (the part of an extraction the rig reads).

    Attributes
    ----------
    skeleton : core.skeleton.Skeleton
        Joint positions in the rig's (world) coordinates.
    frame : core.prepare.BodyFrame
        The body frame in the same coordinates (``up`` and ``front`` are used).
    parts : (n,) int or None
        Part id per mesh vertex (index into ``part_names``), -1 = no part; None: no labels.
    part_names : list of str
    warnings : list of str
    timings_s : dict of str to float
        The analysis' timings (``total`` is not copied to the rig's report).
    prepared : core.prepare.PreparedMesh or None
        The analysed mesh, for the weight solve on its proxy (None: no proxy solve).
    proxy_parts : (p,) int or None
        Part id per proxy vertex (the annotation's labels).
    extraction : core.pipeline.ExtractionResult or None
        The extraction this input came from (None for a known skeleton).
    """

    skeleton: object
    frame: object
    parts: np.ndarray = None
    part_names: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    timings_s: dict = field(default_factory=dict)
    prepared: object = None
    proxy_parts: np.ndarray = None
    extraction: object = None

    @classmethod
    def from_extraction(cls, result):
        """The rig input of a :class:`core.pipeline.ExtractionResult` (world coordinates)."""
        ann = result.annotation
        return cls(skeleton=result.skeleton, frame=result.prepared.frame, parts=result.parts,
                   part_names=list(result.part_names), warnings=list(result.warnings),
                   timings_s=dict(result.timings_s), prepared=result.prepared,
                   proxy_parts=None if ann is None else np.asarray(ann.parts, np.int64), extraction=result)

    def vertex_parts(self, n):
        """Part id per vertex ``(n,) int64`` (all -1 without labels); SkelexError on a count mismatch."""
        parts = np.asarray(self.parts if self.parts is not None else -np.ones(n), np.int64)
        if parts.shape != (n,):
            raise SkelexError(f"the core returned {parts.shape[0]} part labels for {n} vertices.")
        return parts


def rig_joints(skeleton, loa="LOA2"):
    """Joints the rig uses at a level of articulation.

    Joints dropped by the level of articulation hand their children to the nearest
    kept ancestor.

    Parameters
    ----------
    skeleton : core.skeleton.Skeleton
        Parents given by name (or index).
    loa : {'LOA1', 'LOA2'}
        'LOA1' keeps :data:`LOA1`, 'LOA2' every joint.

    Returns
    -------
    names : list of str
    parents : list of (int or None)
        Index of each joint's parent in ``names``.
    P : (k, 3) float
        Positions.
    kinds : list of str
        'joint' or 'site'.
    confidence : (k,) float
    """
    names = list(skeleton.names)
    parents = [p if (p is None or isinstance(p, str)) else names[int(p)] for p in skeleton.parents]
    keep = [n for n in names if loa != "LOA1" or n in LOA1]
    parent_of = dict(zip(names, parents))
    out_par = []
    for n in keep:
        p = parent_of[n]
        while p is not None and p not in keep:
            p = parent_of[p]
        out_par.append(None if p is None else keep.index(p))
    idx = [names.index(n) for n in keep]
    P = np.asarray(skeleton.positions, np.float64)[idx]
    kinds = [skeleton.kinds[i] for i in idx]
    conf = np.asarray(skeleton.confidence, np.float64)[idx]
    return keep, out_par, P, kinds, conf


def bone_names_for(names, kinds, preset):
    """Bone name of each joint in the naming ``preset`` (None for sites: they are bone tails).

    Raises
    ------
    SkelexError
        Unknown preset, or a preset that gives two joints the same name.
    """
    mapping = bone_name_map(preset)
    out = [None if k == "site" else mapping.get(n, n) for n, k in zip(names, kinds)]
    used = [b for b in out if b]
    if len(set(used)) != len(used):
        raise SkelexError(f"the preset '{preset}' gives two joints the same bone name.")
    return out


def _unit(v):
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


def min_bone_length(P, up):
    """The shortest bone of a skeleton ``P (k, 3)``: :data:`MIN_BONE_FRACTION` of its
    extent along ``up (3,)``, at least :data:`MIN_BONE_LENGTH`."""
    stature = float(np.ptp(P @ _unit(np.asarray(up, float))))
    return max(MIN_BONE_FRACTION * stature, MIN_BONE_LENGTH)


def roll_reference(name, y, up, front):
    """The wanted local +Z of the bone of joint ``name`` running along the unit ``y (3,)``.

    The local X axis is the joint's hinge, so rotating about +X flexes it: Z points
    forward (the direction the bone's tail moves when it flexes: thigh, spine, arm)
    except for the shin (the knee flexes backwards: -front) and a bone along the front
    (the foot: up, dorsiflexion; :data:`ALONG_FRONT_COS`).  ``up`` and ``front`` are unit
    vectors ``(3,)``; the result is not yet orthogonal to ``y``.
    """
    if name.endswith("_knee"):
        return -front
    if abs(np.dot(y, front)) > ALONG_FRONT_COS:
        return up
    return front


def _bone_tail(i, names, parents, children, P, up, min_length):
    """The tail of joint ``i``'s bone (see :func:`bone_frames`)."""
    ch = children[i]
    central = [c for c in ch if names[c][:2] not in ("l_", "r_")]
    if central:
        c = max(central, key=lambda c: np.linalg.norm(P[c] - P[i]))
        tail = P[c].copy()
    elif ch:
        tail = P[ch].mean(axis=0)
    else:
        tail = None
    head = P[i]
    if tail is None or np.linalg.norm(tail - head) < min_length:
        if tail is not None and ch:
            d = np.sign(np.dot(tail - head, up)) or -1.0
            direction = d * up
        elif parents[i] is not None and np.linalg.norm(head - P[parents[i]]) > 0:
            direction = _unit(head - P[parents[i]])
        else:
            direction = up
        length = max(min_length, np.linalg.norm(tail - head) if tail is not None else 0.0)
        tail = head + length * direction
    return tail


def bone_frames(names, parents, P, kinds, frame, min_length):
    """Head, tail and roll reference (the wanted local +Z) of every non-site joint.

    A bone runs from its joint to its child: the one central child (spine, neck) when
    there is one, else the mean of its children (the pelvis to the hips); a bone
    shorter than ``min_length``, or without children, extends along the body frame
    (up, or on from its parent).  The roll follows :func:`roll_reference`.

    Parameters
    ----------
    names, parents, P, kinds
        As returned by :func:`rig_joints`; ``P (k, 3)``.
    frame : core.prepare.BodyFrame
        ``up`` and ``front`` in the coordinates of ``P``.
    min_length : float
        Shortest bone (:func:`min_bone_length`).

    Returns
    -------
    dict of str to tuple
        Joint name -> ``(head (3,), tail (3,), z (3,))``, ``z`` a unit vector orthogonal
        to the bone.
    """
    up = _unit(np.asarray(frame.up, float))
    front = _unit(np.asarray(frame.front, float))
    children = [[] for _ in names]
    for i, p in enumerate(parents):
        if p is not None:
            children[p].append(i)
    out = {}
    for i, n in enumerate(names):
        if kinds[i] == "site":
            continue
        head = P[i]
        tail = _bone_tail(i, names, parents, children, P, up, min_length)
        y = _unit(tail - head)
        ref = roll_reference(n, y, up, front)
        z = ref - np.dot(ref, y) * y
        if np.linalg.norm(z) < 1e-6:
            z = up - np.dot(up, y) * y
        out[n] = (head, tail, _unit(z))
    return out


@dataclass(frozen=True)
class WeightPlan:
    """How the weights of a rig are made (:func:`choose_weights`).

    Attributes
    ----------
    plan : str
        'heat' (Blender's bone heat first), 'core' or 'core_proxy' (the core solver on
        the full mesh or on the analysis proxy).
    on_proxy : bool
        Whether the core solver runs on the proxy.
    fallback_on_proxy : bool
        Whether the solve after a failed bone heat runs on the proxy.
    method : str
        The report's method name when it is known now ('' otherwise).
    """

    plan: str
    on_proxy: bool
    fallback_on_proxy: bool
    method: str = ""


def choose_weights(method, n_vertices, proxy_above, prepared=None):
    """The weight plan of a mesh.

    Parameters
    ----------
    method : {'AUTO', 'CORE'}
        :data:`WEIGHT_METHODS`.
    n_vertices : int
        Vertices of the mesh being rigged.
    proxy_above : int
        Meshes with more vertices are solved on the proxy (0 = never).
    prepared : core.prepare.PreparedMesh or None
        The analysed mesh; its proxy is used only if it covers these very vertices.

    Returns
    -------
    WeightPlan
    """
    has_proxy = (bool(proxy_above) and prepared is not None and prepared.proxy_V is not None
                 and prepared.V is not None and len(prepared.V) == n_vertices)
    large = has_proxy and n_vertices > int(proxy_above)
    fallback = has_proxy and len(prepared.proxy_V) < PROXY_FALLBACK_FRACTION * n_vertices
    if method == "AUTO" and large:
        return WeightPlan("core_proxy", True, fallback, "core solver (proxy)")
    if method == "AUTO":
        return WeightPlan("heat", False, fallback)
    return WeightPlan("core_proxy", True, fallback) if large else WeightPlan("core", False, fallback)


def judge_bone_heat(W, body):
    """Why bone heat failed (a message), or None when its weights are usable.

    Failure: a bone with an empty group, or more than :data:`HEAT_MAX_UNWEIGHTED` of
    the body vertices left without any weight.

    Parameters
    ----------
    W : (n, b) float
        Bone heat's weights.
    body : (n,) bool
        The body's vertices (all vertices when none is marked).
    """
    empty = np.flatnonzero(W.max(axis=0) <= 0)
    unweighted = W.sum(axis=1) <= 0
    frac = unweighted[body].mean() if body.any() else unweighted.mean()
    if len(empty):
        return f"bone heat left {len(empty)} bone group(s) empty"
    if frac > HEAT_MAX_UNWEIGHTED:
        return f"bone heat left {100 * frac:.1f}% of the body vertices unweighted"
    return None


def fill_unweighted(W, V):
    """Vertices without weight copy the weights of the nearest weighted vertex (in place).

    Parameters
    ----------
    W : (n, b) float
        Weights, changed in place.
    V : (n, 3) float
        Vertex positions.

    Returns
    -------
    int
        How many vertices were filled.
    """
    empty = W.sum(axis=1) <= 0
    if empty.any() and (~empty).any():
        _, nn = cKDTree(V[~empty]).query(V[empty], k=1)
        W[empty] = W[~empty][nn]
    return int(empty.sum())


def quantize(W):
    """Weights on the 1/:data:`WEIGHT_STEPS` grid with rows summing to exactly one
    (largest remainder).

    Works on the non-zero entries only (a few per row), so a million-vertex scan takes a
    fraction of a second.

    Parameters
    ----------
    W : (n, b) float array or sparse matrix

    Returns
    -------
    (n, b) int32
        Steps per entry; a row with any weight sums to :data:`WEIGHT_STEPS`, an all-zero
        row stays zero.
    """
    W = np.asarray(W.toarray() if hasattr(W, "toarray") else W, np.float64)
    n, b = W.shape
    r, c = np.nonzero(W > 0)
    Q = np.zeros((n, b), np.int32)
    if not len(r):
        return Q
    s = W.sum(axis=1)
    x = W[r, c] / s[r] * WEIGHT_STEPS
    q = np.floor(x)
    rem = x - q
    short = WEIGHT_STEPS - np.bincount(r, weights=q, minlength=n)
    order = np.argsort(r + 0.999 * (1.0 - rem), kind="stable")  # by row, largest remainder first
    ro = r[order]
    start = np.searchsorted(ro, np.arange(n))
    rank = np.arange(len(ro)) - start[ro]
    q[order] += (rank < np.round(short[ro])).astype(np.float64)
    Q[r, c] = q.astype(np.int32)
    return Q


def solve_core_weights(source, V, F, names, P, parents, bone_names, parts, max_influences, on_proxy):
    """The core solver's weights of the deforming bones (:mod:`core.weights`).

    Parameters
    ----------
    source : RigInput
    V : (n, 3) float
    F : (m, 3) int
        The mesh being rigged.
    names : list of str
        Joint names (:func:`rig_joints`).
    P : (k, 3) float
        Joint positions.
    parents : list of (int or None)
    bone_names : list of (str or None)
        Per joint (:func:`bone_names_for`); None for sites.
    parts : (n,) int
        Part id per vertex (:meth:`RigInput.vertex_parts`).
    max_influences : int
    on_proxy : bool
        Solve on ``source.prepared``'s proxy and transfer to every vertex.

    Returns
    -------
    (n, d) float
        Columns: the bones of ``bone_names`` that are not None, in order.
    """
    from . import weights

    par_idx = [(-1 if p is None else p) for p in parents]
    deform = [b for b in bone_names if b]
    joint_of_bone = [n for n, b in zip(names, bone_names) if b]
    pb = weights.part_bones_from_names(source.part_names, joint_of_bone)
    if on_proxy:
        pparts = source.proxy_parts
        Wc, cols = weights.solve_weights_on_proxy(source.prepared, P, par_idx, bone_names, proxy_parts=pparts,
                                                  part_bones=(pb or None) if pparts is not None else None,
                                                  max_influences=max_influences)
    else:
        Wc, cols = weights.solve_weights(V, F, P, par_idx, bone_names,
                                         parts=parts if source.parts is not None else None,
                                         part_bones=pb or None, max_influences=max_influences)
    Wc = Wc.toarray() if hasattr(Wc, "toarray") else np.asarray(Wc)
    return Wc[:, [cols.index(b) for b in deform]]


def normalize_heat(W, max_influences):
    """Bone heat's weights pruned to ``max_influences`` per vertex and renormalised
    (:func:`core.weights.normalize_limit`); ``(n, b) float32``."""
    from . import weights

    return weights.normalize_limit(W, max_influences)


def first_use_note():
    """What the progress line adds while the weight solver's kernels compile ('' when cached)."""
    from . import pipeline, weights

    return pipeline.first_use_note(weights)
