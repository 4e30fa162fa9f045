"""Validation of a scan's arrays: degenerate faces, welding, winding, shells."""
import numpy as np

from ..errors import SkelexError
from ..mesh import connected_components, face_areas
from .params import PrepareParams

#: Fraction of the mesh's extent; a face of less area than its square is degenerate (zero area).
DEGENERATE_EXTENT = 1e-9
#: Fraction of the mesh's extent; vertices this close are one (unwelded seams, duplicates).
WELD_TOLERANCE = 1e-7
#: Vertices; a main shell with fewer is not a body scan.
MIN_BODY_VERTICES = 100
#: Fraction of the body shell's area from which another shell is of body size (a second person?).
SHELL_AREA_FRACTION = 0.25
#: Fraction of the smaller bounding box; a body-size shell overlapping the body less stands apart.
SHELL_OVERLAP = 0.2


def validate_mesh(V, F, max_vertices=PrepareParams.max_vertices):
    """Check raw arrays and drop degenerate faces.

    Parameters
    ----------
    V : (n, 3) array_like of float
    F : (m, 3) array_like of int

    Returns
    -------
    V : (n, 3) float64
    F : (m', 3) int64
        Faces with three distinct, in-range vertices and non-zero area.
    warnings : list of str

    Raises
    ------
    SkelexError
    """
    try:
        V = np.asarray(V, dtype=np.float64)
        F = np.asarray(F)
    except (TypeError, ValueError) as exc:
        raise SkelexError(f"vertices/faces are not numeric arrays: {exc}") from None
    if V.ndim != 2 or V.shape[1] != 3 or len(V) == 0:
        raise SkelexError(f"vertices must be an (n, 3) array with n > 0, got shape {V.shape}.")
    if F.size == 0:
        raise SkelexError("the mesh has no faces (a point cloud?); a triangle mesh is needed.")
    if F.ndim != 2 or F.shape[1] != 3:
        raise SkelexError(f"faces must be an (m, 3) array of triangles, got shape {F.shape}.")
    if not np.issubdtype(F.dtype, np.integer):
        if not np.all(np.isfinite(F)) or not np.all(F == np.round(F)):
            raise SkelexError("face indices must be integers.")
    F = F.astype(np.int64)
    if len(V) > max_vertices:
        raise SkelexError(
            f"the mesh has {len(V):,} vertices, more than this machine is set to handle "
            f"({max_vertices:,}); decimate it first (for example to 500K vertices)."
        )
    if not np.all(np.isfinite(V)):
        bad = int((~np.isfinite(V)).any(axis=1).sum())
        raise SkelexError(f"{bad} vertices have NaN or infinite coordinates; repair or re-export the scan.")
    if F.min() < 0 or F.max() >= len(V):
        raise SkelexError(
            f"face indices out of range (min {F.min()}, max {F.max()}, {len(V)} vertices): the file is corrupt."
        )
    warnings = []
    distinct = (F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 0] != F[:, 2])
    scale = float(np.ptp(V, axis=0).max())
    if scale <= 0:
        raise SkelexError("all vertices coincide: the mesh has no extent.")
    area = face_areas(V, F)
    keep = distinct & (area > (scale * DEGENERATE_EXTENT) ** 2)
    if not keep.all():
        warnings.append(f"dropped {int((~keep).sum())} degenerate faces (repeated vertices or zero area).")
    F = F[keep]
    if len(F) == 0:
        raise SkelexError("every face is degenerate (zero area); the mesh has no surface.")
    return V, F, warnings


def _main_shell(V, F):
    n_comp, comp = connected_components(F, len(V))
    area = face_areas(V, F)
    shell_area = np.bincount(comp[F[:, 0]], weights=area, minlength=n_comp)
    main = int(np.argmax(shell_area))
    return comp, comp == main, shell_area, main


def _check_single_body(V, shell, shell_area, main, min_fraction=SHELL_AREA_FRACTION):
    """Refuse meshes holding several people: a large shell standing apart from the main one.

    Large shells that overlap the body (clothes, hair) are allowed; they are debris.
    """
    lo = V[shell == main].min(axis=0)
    hi = V[shell == main].max(axis=0)
    vol = np.prod(hi - lo)
    for s in np.flatnonzero(shell_area > min_fraction * shell_area[main]):
        if s == main:
            continue
        lo2 = V[shell == s].min(axis=0)
        hi2 = V[shell == s].max(axis=0)
        inter = np.prod(np.clip(np.minimum(hi, hi2) - np.maximum(lo, lo2), 0, None))
        if inter < SHELL_OVERLAP * min(vol, np.prod(hi2 - lo2)):
            raise SkelexError(
                f"the mesh holds {int((shell_area > min_fraction * shell_area[main]).sum())} separate shells of "
                "body size standing apart (several people?); split it so that each file holds one body."
            )


def _group_rows(key):
    """Group equal rows of an integer array, in order of first occurrence.

    Returns ``first`` (index of the first row of each group, increasing) and
    ``inv`` (group of every row), exactly as a row-wise ``np.unique`` would group
    them.  Rows are hashed to one int64 (a single 1-D sort instead of a
    lexicographic one); a hash collision is detected and falls back to the
    row-wise sort.
    """
    key = np.ascontiguousarray(key, dtype=np.int64)
    h = np.zeros(len(key), np.int64)
    with np.errstate(over="ignore"):
        for j, mult in enumerate((np.int64(-7046029254386353131), np.int64(-4658895280553007687),
                                  np.int64(1442695040888963407))[: key.shape[1]]):
            h = (h ^ key[:, j]) * mult
    _, first, inv = np.unique(h, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    if not np.array_equal(key[first][inv], key):  # a collision: group exactly
        _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
        inv = inv.reshape(-1)
    order = np.argsort(first, kind="stable")
    rank = np.empty(len(first), np.int64)
    rank[order] = np.arange(len(first))
    return first[order], rank[inv]


def weld(V, F, tol):
    """Merge vertices that coincide within ``tol`` (unwelded seams, duplicates).

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
    tol : float

    Returns
    -------
    Vw : (k, 3) float
        One vertex per cluster (the first of each), in input order; ``Vw is V``
        when nothing merges.
    Fw : (m', 3) int64
        Faces on ``Vw``, less faces that became degenerate or repeated.
    inv : (n,) int64
        Welded vertex of every input vertex.
    """
    V = np.asarray(V)
    F = np.asarray(F, dtype=np.int64)
    first, inv = _group_rows(np.round(V / tol).astype(np.int64))
    if len(first) == len(V):  # already welded (the common case): no remapping
        Vw, Fw = V, F
    else:
        Vw = V[first]
        Fw = inv[F]
        ok = (Fw[:, 0] != Fw[:, 1]) & (Fw[:, 1] != Fw[:, 2]) & (Fw[:, 0] != Fw[:, 2])
        Fw = Fw[ok]
    keep, _ = _group_rows(np.sort(Fw, axis=1))
    if len(keep) < len(Fw):
        Fw = Fw[keep]
    return Vw, Fw, inv


def orient_faces(V, F):
    """Make the winding consistent across manifold edges and outward per shell.

    Scans come with flipped triangles; Tailor's convexity reads the normals.
    A spanning tree of the face adjacency (manifold edges only) carries the
    flip parity from a root face to every face (pointer jumping, vectorised);
    each shell is then turned outward by the sign of its enclosed volume.

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int

    Returns
    -------
    F2 : (m, 3) int64
        Re-wound faces.
    n_flipped : int
    """
    import scipy.sparse as sp
    from scipy.sparse import csgraph

    F = np.asarray(F, dtype=np.int64)
    m, n = len(F), len(V)
    a = F.reshape(-1)
    b = np.roll(F, -1, axis=1).reshape(-1)
    face = np.repeat(np.arange(m), 3)
    key = np.minimum(a, b) * n + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    # manifold edges: exactly two face sides share the key
    start = np.r_[True, ks[1:] != ks[:-1]]
    grp = np.cumsum(start) - 1
    cnt = np.bincount(grp)
    first = np.flatnonzero(start)
    two = first[cnt == 2]
    s1, s2 = order[two], order[two + 1]
    f1, f2 = face[s1], face[s2]
    parity = (a[s1] == a[s2]).astype(np.int8)  # same direction: one of them must flip
    G = sp.coo_matrix((parity.astype(np.float64) + 1.0, (f1, f2)), shape=(m, m)).tocsr()
    n_comp, comp = csgraph.connected_components(G, directed=False)
    if not parity.any():  # consistently wound already (the common case): only the outward test
        return _outward(V, F.copy(), comp, n_comp, np.zeros(m, bool))
    T = csgraph.minimum_spanning_tree(G + G.T)
    T = (T + T.T).tocsr()
    # one breadth-first search over the whole forest, from a virtual face m joined to the
    # first face of every component (one search per component cost O(m) each: minutes
    # for a re-clustered 1M-vertex scan whose non-manifold edges split it into thousands)
    roots = np.unique(comp, return_index=True)[1]
    k = len(roots)
    T = sp.bmat([[T, sp.csr_matrix((np.ones(k), (roots, np.zeros(k, np.int64))), shape=(m, 1))],
                 [sp.csr_matrix((np.ones(k), (np.zeros(k, np.int64), roots)), shape=(1, m)), None]],
                format="csr")
    _, pred = csgraph.breadth_first_order(T, m, directed=False, return_predecessors=True)
    pred = pred[:m]
    pred[roots] = roots
    # the parity of each face's tree edge to its predecessor, looked up in the sorted
    # face-pair keys (a pair sharing two edges counts once, not as their summed weight)
    pair = np.minimum(f1, f2) * m + np.maximum(f1, f2)
    po = np.argsort(pair, kind="stable")
    i = np.arange(m)
    q = np.minimum(i, pred) * m + np.maximum(i, pred)
    at = np.minimum(np.searchsorted(pair[po], q), len(po) - 1)
    x = np.where(pred != i, parity[po[at]], 0).astype(np.int8)
    p = pred.copy()
    for _ in range(64):
        x = x ^ x[p]
        p2 = p[p]
        if np.array_equal(p2, p):
            break
        p = p2
    flip = x.astype(bool)
    F2 = F.copy()
    F2[flip] = F2[flip][:, ::-1]
    return _outward(V, F2, comp, n_comp, flip)


def _outward(V, F2, comp, n_comp, flip):
    """Turn each face component of ``F2`` (in place) outward by its enclosed volume."""
    m = len(F2)
    Vd = np.asarray(V, dtype=np.float64)
    vol = np.einsum("ij,ij->i", Vd[F2[:, 0]], np.cross(Vd[F2[:, 1]], Vd[F2[:, 2]]))
    shell_vol = np.bincount(comp, weights=vol, minlength=n_comp)
    inward = shell_vol[comp] < 0
    F2[inward] = F2[inward][:, ::-1]
    n_flipped = int((flip ^ inward).sum())
    return F2, min(n_flipped, m - n_flipped)
