"""Skin weights for an extracted skeleton (bpy-free): a bone-heat-like solve.

The method follows the "bone heat" idea of Baran & Popovic (Pinocchio, 2007):
each vertex is first attached to its nearest bone that it can "see"; the
weights of bone ``j`` are then the equilibrium of heat diffusion over the
surface, ``(L + M H) w_j = M H p_j``, with ``L`` the cotangent Laplacian
(edge weights clamped at zero so that it stays a graph Laplacian on
non-Delaunay scan triangulations), ``M`` the lumped vertex areas, ``H`` the
heat each vertex receives from its nearest bone (``1 / d^2``) and ``p_j`` the
indicator of vertices whose nearest bone is ``j``.  Because ``H > 0`` at every
vertex the system is regular on any number of shells and around holes, which
is where Blender's own bone heat fails ("failed to find solution").

Scans are not clean meshes, so three changes to the textbook solve:

* body part labels, where given, limit the candidate bones of a vertex to the
  bones of its part and cut the mesh graph between parts that do not touch in
  the body (a hand resting on a thigh does not pass heat to it; fingers are
  never weighted to the thigh);
* debris (vertices outside the body, small extra shells, unreferenced
  vertices) copies the weights of the nearest body vertex, so nothing is left
  unweighted;
* weights are pruned to ``max_influences`` per vertex and renormalised.

A bone is a joint of the skeleton with a name; it covers the segments from
its joint to each child joint (a joint without children is a point bone).

The weights of a large scan are solved on its analysis proxy and carried to every
input vertex by :mod:`core.weight_transfer` (:func:`solve_weights_on_proxy`).
"""
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu
from scipy.spatial import cKDTree

from .errors import SkelexError
from .mesh import connected_components, corner_sums, vertex_normals
# the proxy-to-scan transfer and its kernels live in core/weight_transfer.py; their names stay
# here too (the kernels in this namespace let core.pipeline.first_use_note(weights) see them)
from .weight_transfer import (MIN_WEIGHT, _blend_prune, _closest_triangles, _prune, _vertex_faces,  # noqa: F401
                              transfer_weights)

__all__ = ["PART_JOINTS", "WeightParams", "ProxyWeightParams", "part_bones_from_names", "solve_weights",
           "normalize_limit", "transfer_weights", "solve_weights_on_proxy"]


#: H-ANIM joints whose bones belong to each body part (the part names of
#: ``core.annotate`` and of the ground-truth files).  A vertex of a part may be
#: weighted to the bones of its part and of the parts adjacent to it.
PART_JOINTS = {
    "trunk": ("humanoid_root", "sacroiliac", "vl5", "vl3", "vl1", "vt10", "vt6", "vt1",
              "l_sternoclavicular", "r_sternoclavicular", "l_acromioclavicular", "r_acromioclavicular"),
    "neck": ("vc4", "vc2"),
    "head": ("skullbase",),
    "l_arm": ("l_shoulder", "l_elbow"),
    "r_arm": ("r_shoulder", "r_elbow"),
    "l_hand": ("l_radiocarpal",),
    "r_hand": ("r_radiocarpal",),
    "l_leg": ("l_hip", "l_knee"),
    "r_leg": ("r_hip", "r_knee"),
    "l_foot": ("l_talocrural", "l_metatarsophalangeal"),
    "r_foot": ("r_talocrural", "r_metatarsophalangeal"),
}


#: Fraction of the body's extent; the distance to the nearest bone is at least this (bounds
#: the heat ``1 / d^2`` of a vertex on a bone).
MIN_BONE_DISTANCE = 1e-3
#: Fraction of the mean vertex area; every lumped area is at least this (keeps the system
#: regular at isolated vertices).
MIN_AREA_FRACTION = 1e-6
#: Upper bound of a half-cotangent edge weight (a sliver triangle of a scan would dominate).
MAX_COTAN_WEIGHT = 1e3
#: Vertices per block of the nearest-bone distances (bounds memory to ``chunk * segments * 3`` floats).
DISTANCE_CHUNK = 20000


@dataclass(frozen=True)
class WeightParams:
    """Parameters of the weight solve (tuning notes: docs/tuning/prepare_weights.md).

    Attributes
    ----------
    heat : float
        Unitless scale ``c`` of the heat ``H = c / d^2``; Baran & Popovic 2007, section 4, use 1.
    visibility_slack : float
        Cosine; a bone is visible when ``n . (x - c) > -slack * |x - c|`` (stand-in for Pinocchio's ray test).
    min_weight : float
        Weight (0-1) below which a bone's share is dropped before renormalising.
    min_body_fraction : float
        Fraction of the vertices from which a shell is solved as body without part labels (else debris).
    """

    heat: float = 1.0
    visibility_slack: float = 0.2
    min_weight: float = MIN_WEIGHT
    min_body_fraction: float = 0.02


def _segments(P, parents, bone_names):
    """Bone segments: ``(s, 2, 3)`` endpoints and the bone index of each segment."""
    k = len(P)
    bone_of_joint = -np.ones(k, np.int64)
    names = []
    for i, name in enumerate(bone_names):
        if name:
            bone_of_joint[i] = len(names)
            names.append(str(name))
    children = [[] for _ in range(k)]
    for i, p in enumerate(parents):
        if p is not None and p >= 0:
            children[p].append(i)
    segs, seg_bone = [], []
    for i in range(k):
        if bone_of_joint[i] < 0:
            continue
        ends = children[i] or [i]
        for c in ends:
            segs.append((P[i], P[c]))
            seg_bone.append(bone_of_joint[i])
    return np.asarray(segs, np.float64).reshape(-1, 2, 3), np.asarray(seg_bone, np.int64), names, bone_of_joint


def _closest_on_segments(X, S):
    """Closest points ``(n, s, 3)`` on segments ``S (s, 2, 3)`` to points ``X (n, 3)``."""
    a = S[:, 0][None]
    d = (S[:, 1] - S[:, 0])[None]
    dd = np.maximum((d * d).sum(-1), 1e-30)
    t = np.clip(((X[:, None] - a) * d).sum(-1) / dd, 0.0, 1.0)
    return a + t[..., None] * d


def _cotan_laplacian(V, F, n):
    """Clamped cotangent Laplacian ``L (n, n)`` and lumped areas ``(n,)``."""
    V = np.asarray(V, np.float64)
    rows, cols, vals = [], [], []
    tri = V[F]
    fa = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    for k in range(3):
        i, j, o = F[:, (k + 1) % 3], F[:, (k + 2) % 3], F[:, k]
        u = V[i] - V[o]
        w = V[j] - V[o]
        cr = np.linalg.norm(np.cross(u, w), axis=1)
        cot = (u * w).sum(1) / np.maximum(cr, 1e-30)
        rows.append(i)
        cols.append(j)
        vals.append(np.clip(0.5 * cot, 0.0, MAX_COTAN_WEIGHT))
    area = corner_sums(F, fa / 3.0, n)
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    v = np.concatenate(vals)
    return r, c, v, area


def part_bones_from_names(part_names, bone_joint_names):
    """Bones each body part may use.

    Parameters
    ----------
    part_names : sequence of str
        Part name per part id (``trunk``, ``l_arm``, ...).
    bone_joint_names : sequence of str
        H-ANIM joint name of each bone, in the solver's bone order.

    Returns
    -------
    dict of int to list of int
        Part id -> bone indices (parts without any bone are left out).
    """
    index = {n: i for i, n in enumerate(bone_joint_names)}
    out = {}
    for p, name in enumerate(part_names):
        bones = [index[j] for j in PART_JOINTS.get(name, ()) if j in index]
        if bones:
            out[p] = bones
    return out


def solve_weights(V, F, joint_positions, parents, bone_names, parts=None, part_bones=None,
                  max_influences=4, params=WeightParams()):
    """Skin weights of every vertex for the bones of a skeleton.

    Parameters
    ----------
    V : (n, 3) float
        Vertices (any units; the solve is scale invariant).
    F : (m, 3) int
        Triangles; holes, several shells and debris are allowed.
    joint_positions : (k, 3) float
        Joint (and site) positions, same coordinates as ``V``.
    parents : sequence of int or None, length k
        Parent joint index of each joint (``None`` or -1 for the root).
    bone_names : sequence of str or None, length k
        Bone name of each joint; ``None``/empty for joints without a bone
        (sites).  A bone spans from its joint to each of its children.
    parts : (n,) int, optional
        Body part per vertex (-1 = debris).
    part_bones : dict of int to sequence of int, optional
        Bone indices (into the returned ``bone_names``) of each part, e.g. from
        :func:`part_bones_from_names`.  With ``parts``, limits the bones a vertex
        can take and cuts heat flow between parts that share no bone chain.
    max_influences : int
        Keep at most this many bones per vertex (>= 1).
    params : WeightParams

    Returns
    -------
    W : (n, b) scipy.sparse.csr_matrix of float32
        Rows sum to 1; at most ``max_influences`` non-zeros per row.
    bone_names : list of str
        The ``b`` bone names, in column order.

    Raises
    ------
    SkelexError
        On inconsistent inputs (shapes, no bones, bad parent indices).
    """
    V, F, P, par = _checked_inputs(V, F, joint_positions, parents, bone_names, max_influences)
    n = len(V)
    S, seg_bone, names, _ = _segments(P, par, bone_names)
    b = len(names)
    if b == 0:
        raise SkelexError("weights: the skeleton has no bones.")
    if parts is not None:
        parts = np.asarray(parts, np.int64)
        if parts.shape != (n,):
            raise SkelexError(f"weights: parts must have one label per vertex ({n}), got {parts.shape}.")
    body = _body_vertices(F, n, parts, params)
    allowed = adjacent_parts = nearest_allowed = None
    if parts is not None and part_bones:
        allowed, adjacent_parts, nearest_allowed = _allowed_bones(parts, part_bones, par, bone_names, b)
    bi = np.flatnonzero(body)
    X = V[bi]
    pick, dmin = _nearest_bones(X, vertex_normals(V, F)[bi], S, seg_bone, b, params,
                                None if nearest_allowed is None else nearest_allowed[bi])
    # heat diffusion on the body graph (parts that do not touch pass no heat)
    local = -np.ones(n, np.int64)
    local[bi] = np.arange(len(bi))
    BF = local[F[body[F].all(axis=1)]]
    sol = _heat_solve(X, BF, pick, dmin, b, params,
                      None if adjacent_parts is None else (parts[bi], adjacent_parts))
    if allowed is not None:
        sol = np.where(allowed[bi], sol, 0.0)
    Wb = _prune(sol, pick, max_influences, params.min_weight)
    # debris copies the nearest body vertex
    Wfull = np.zeros((n, b), np.float32)
    Wfull[bi] = Wb
    rest = np.flatnonzero(~body)
    if len(rest):
        _, nn = cKDTree(X).query(V[rest], k=1)
        Wfull[rest] = Wb[nn]
    return sp.csr_matrix(Wfull), names


def _checked_inputs(V, F, joint_positions, parents, bone_names, max_influences):
    """``V (n, 3) float64, F (m, 3) int64, P (k, 3) float64`` and the parent index of
    every joint (-1 for the root), checked (:func:`solve_weights`)."""
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64)
    P = np.asarray(joint_positions, np.float64)
    n = len(V)
    if V.ndim != 2 or V.shape[1] != 3 or n == 0:
        raise SkelexError(f"weights: vertices must be (n, 3), got {V.shape}.")
    if F.ndim != 2 or F.shape[1] != 3 or len(F) == 0 or F.min() < 0 or F.max() >= n:
        raise SkelexError("weights: faces must be (m, 3) indices into the vertices.")
    if P.ndim != 2 or P.shape[1] != 3 or len(P) != len(parents) or len(P) != len(bone_names):
        raise SkelexError("weights: joint positions, parents and bone names must have one entry per joint.")
    par = [(-1 if p is None else int(p)) for p in parents]
    if any(p >= len(P) or p == i for i, p in enumerate(par)):
        raise SkelexError("weights: a parent index is out of range or a joint is its own parent.")
    if int(max_influences) < 1:
        raise SkelexError("weights: max_influences must be at least 1.")
    return V, F, P, par


def _body_vertices(F, n, parts, params):
    """``(n,) bool``: the vertices solved as body (the rest, debris, copies a neighbour):
    labelled ones with ``parts (n,)``, else those of the large shells."""
    used = np.zeros(n, bool)
    used[F.ravel()] = True
    if parts is not None:
        body = used & (parts >= 0)
    else:
        _, comp = connected_components(F, n)
        counts = np.bincount(comp[used], minlength=comp.max() + 1)
        big = counts >= max(params.min_body_fraction * used.sum(), 1)
        big[np.argmax(counts)] = True
        body = used & big[comp]
    if body.sum() < 3:
        body = used.copy()
    return body


def _allowed_bones(parts, part_bones, par, bone_names, b):
    """The bones each vertex may take from its part label ``parts (n,)``: ``allowed (n, b)``
    (its part's and the touching parts'), ``adjacent_parts (p, p)`` (parts that touch:
    a bone of one is the parent of a bone of the other, or they share one) and
    ``nearest_allowed (n, b)`` (its own part's, for the nearest bone)."""
    n = len(parts)
    n_parts = int(max(max(part_bones), parts.max())) + 1
    own = np.zeros((n_parts, b), bool)
    for p, bl in part_bones.items():
        own[int(p), list(bl)] = True
    joint_of_bone = [i for i, nm in enumerate(bone_names) if nm]
    bone_parent = -np.ones(b, np.int64)
    bidx = {j: k for k, j in enumerate(joint_of_bone)}
    for k, j in enumerate(joint_of_bone):
        q = par[j]
        while q >= 0 and q not in bidx:
            q = par[q]
        if q >= 0:
            bone_parent[k] = bidx[q]
    link = np.eye(b, dtype=bool)
    for k in range(b):
        if bone_parent[k] >= 0:
            link[k, bone_parent[k]] = link[bone_parent[k], k] = True
    ownf = own.astype(np.int64)
    adjacent_parts = (ownf @ link.astype(np.int64) @ ownf.T) > 0
    np.fill_diagonal(adjacent_parts, True)
    allowed_part = (adjacent_parts.astype(np.int64) @ ownf) > 0  # (parts, b)
    has_bones = own.any(axis=1)
    allowed = np.ones((n, b), bool)
    lab = np.where(parts >= 0, parts, 0)
    valid = (parts >= 0) & has_bones[lab]
    allowed[valid] = allowed_part[lab[valid]]
    nearest_allowed = np.ones((n, b), bool)
    nearest_allowed[valid] = own[lab[valid]]
    return allowed, adjacent_parts, nearest_allowed


def _nearest_bones(X, N, S, seg_bone, b, params, allowed=None):
    """The nearest visible bone ``pick (k,)`` of each vertex ``X (k, 3)`` (normals
    ``N (k, 3)``; the nearest bone when none is visible) and its squared distance
    ``dmin (k,)``, bounded below (:data:`MIN_BONE_DISTANCE`); segments ``S (s, 2, 3)``
    of the bones ``seg_bone (s,)``, only the bones ``allowed (k, b)`` when given."""
    d2 = np.empty((len(X), b))
    d2_vis = np.empty((len(X), b))
    chunk = DISTANCE_CHUNK
    for s in range(0, len(X), chunk):
        Xc = X[s:s + chunk]
        C = _closest_on_segments(Xc, S)
        D = Xc[:, None] - C
        dist = np.linalg.norm(D, axis=-1)
        vis = (D * N[s:s + chunk, None]).sum(-1) > -params.visibility_slack * dist
        seg_d = dist ** 2
        seg_v = np.where(vis, seg_d, np.inf)
        bd = np.full((len(Xc), b), np.inf)
        bv = np.full((len(Xc), b), np.inf)
        for j in range(b):
            m = seg_bone == j
            bd[:, j] = seg_d[:, m].min(axis=1)
            bv[:, j] = seg_v[:, m].min(axis=1)
        d2[s:s + chunk] = bd
        d2_vis[s:s + chunk] = bv
    if allowed is not None:
        d2 = np.where(allowed, d2, np.inf)
        d2_vis = np.where(allowed, d2_vis, np.inf)
    pick = np.where(np.isfinite(d2_vis.min(axis=1)), d2_vis.argmin(axis=1), d2.argmin(axis=1))
    dmin = d2[np.arange(len(X)), pick]
    scale = float(np.ptp(X, axis=0).max()) or 1.0
    return pick, np.maximum(dmin, (MIN_BONE_DISTANCE * scale) ** 2)


def _heat_solve(X, BF, pick, dmin, b, params, cut=None):
    """The bone heat equilibrium ``(k, b)`` (clipped at 0) on the body ``X (k, 3)``,
    ``BF (f, 3)``: ``(L + M H) w_j = M H p_j`` with ``H = heat / dmin`` and ``p_j`` the
    vertices whose nearest bone ``pick`` is ``j``; with ``cut = (parts (k,),
    adjacent_parts (p, p))`` no heat passes between parts that do not touch."""
    nb = len(X)
    if len(BF):
        r, c, w, area = _cotan_laplacian(X, BF, nb)
        if cut is not None:
            parts, adjacent_parts = cut
            w = np.where(adjacent_parts[parts[r], parts[c]], w, 0.0)
        Wm = sp.coo_matrix((w, (r, c)), shape=(nb, nb)).tocsr()
        Wm = Wm + Wm.T
    else:
        Wm = sp.csr_matrix((nb, nb))
        area = np.zeros(nb)
    area = np.maximum(area, MIN_AREA_FRACTION * (area.mean() if area.any() else 1.0) + 1e-30)
    deg = np.asarray(Wm.sum(axis=1)).ravel()
    h = params.heat * area / dmin
    A = (sp.diags(deg + h) - Wm).tocsc()
    rhs = np.zeros((nb, b))
    rhs[np.arange(nb), pick] = h
    try:
        sol = splu(A).solve(rhs)
    except RuntimeError as exc:  # pragma: no cover - singular despite H > 0
        raise SkelexError(f"weights: the heat solve failed ({exc}).") from None
    return np.clip(sol, 0.0, None)


def normalize_limit(W, max_influences=4, min_weight=MIN_WEIGHT):
    """Prune and renormalise an arbitrary weight matrix (e.g. read back from Blender).

    Parameters
    ----------
    W : (n, b) float array or sparse
    max_influences : int
    min_weight : float

    Returns
    -------
    W : (n, b) float32 ndarray
        Rows sum to 1 where the input row had any weight; all-zero rows stay zero.
    """
    W = W.toarray() if sp.issparse(W) else np.asarray(W, np.float64)
    zero = W.max(axis=1) <= 0 if W.shape[1] else np.ones(len(W), bool)
    out = _prune(W, np.argmax(W, axis=1), max_influences, min_weight)
    out[zero] = 0.0
    return out


@dataclass(frozen=True)
class ProxyWeightParams:
    """Parameters of the weight solve on the analysis proxy (tuning notes: docs/tuning/prepare_weights.md).

    Attributes
    ----------
    transfer : str
        ``"barycentric"`` (on the closest proxy triangle: no staircase at the proxy's resolution) or ``"nearest"``.
    chunk : int
        Input vertices per block of the transfer (bounds its memory to ``chunk * b`` floats).
    weights : WeightParams
        The solve on the proxy.
    """

    transfer: str = "barycentric"
    chunk: int = 100_000
    weights: WeightParams = WeightParams()


def solve_weights_on_proxy(prepared, joint_positions, parents, bone_names, proxy_parts=None, part_bones=None,
                           max_influences=4, params=ProxyWeightParams()):
    """Skin weights of every input vertex, solved on the analysis proxy (large scans).

    The heat solve (:func:`solve_weights`) runs on ``prepared.proxy_V/proxy_F``
    (canonical frame), whose size the proxy bounds; the weights then reach
    every input vertex by :func:`transfer_weights` from its nearest proxy
    vertex ``prepared.proxy_of_input``.  Debris vertices take the weights of
    their nearest proxy vertex's region like every other vertex.

    Parameters
    ----------
    prepared : core.prepare.PreparedMesh
    joint_positions : (k, 3) float
        Joint positions in the *input* coordinates (mapped by ``prepared.frame``).
    parents, bone_names : as in :func:`solve_weights`
    proxy_parts : (p,) int, optional
        Part label per proxy vertex (``annotation.parts``).
    part_bones : dict, optional
        As in :func:`solve_weights`.
    max_influences : int
    params : ProxyWeightParams

    Returns
    -------
    W : (n, b) scipy.sparse.csr_matrix of float32
        One row per input vertex; rows sum to 1.
    bone_names : list of str
    """
    P = prepared.frame.to_canonical(np.asarray(joint_positions, np.float64))
    Wp, names = solve_weights(prepared.proxy_V, prepared.proxy_F, P, parents, bone_names, parts=proxy_parts,
                              part_bones=part_bones, max_influences=max_influences, params=params.weights)
    W = transfer_weights(Wp, prepared.proxy_V, prepared.proxy_F, prepared.V, prepared.proxy_of_input,
                            max_influences=max_influences, method=params.transfer, chunk=params.chunk,
                            min_weight=params.weights.min_weight)
    return W, names
