"""A vertex and face order of a mesh that depends on its geometry only (:func:`canonical_order`)."""
import numpy as np


def _mix64(x):
    """splitmix64's finaliser on ``(k,) uint64`` (wrapping arithmetic): a well-spread hash."""
    x = x.astype(np.uint64)
    with np.errstate(over="ignore"):
        x ^= x >> np.uint64(30)
        x *= np.uint64(0xBF58476D1CE4E5B9)
        x ^= x >> np.uint64(27)
        x *= np.uint64(0x94D049BB133111EB)
        x ^= x >> np.uint64(31)
    return x


def _part1by2(x):
    """The bits of ``(k,) uint64`` values below 2**21 spread to every third bit."""
    x = x.astype(np.uint64) & np.uint64(0x1FFFFF)
    for shift, mask in ((32, 0x1F00000000FFFF), (16, 0x1F0000FF0000FF), (8, 0x100F00F00F00F00F),
                        (4, 0x10C30C30C30C30C3), (2, 0x1249249249249249)):
        x = (x | (x << np.uint64(shift))) & np.uint64(mask)
    return x


def canonical_order(V, F, decimals=6, spread=False):
    """The mesh ``V (n, 3), F (m, 3)`` renumbered in an order that depends on its
    geometry only (coordinates rounded to ``decimals``), each face starting at its
    lowest-numbered corner (winding kept), faces in lexicographic order of their corners.

    Applied in the canonical frame, it makes the analysis the same for the same mesh in
    any vertex and face order (the decimation collapses edges in face order; Tailor's
    subset is taken in vertex order).  Vertices follow a Morton (Z-order) curve through
    the body, so that neighbours on the mesh stay near in memory; with ``spread`` they
    follow a hash of their coordinates instead, as spread over the body as a random
    order, for the decimation (which swept in a coordinate order was biased: the thin
    100K scan's 7,000-vertex proxy lost its parts).

    Returns
    -------
    V2 : (n, 3) float
    F2 : (m, 3) int64
    rank : (n,) int64
        New index of every old vertex (``V2[rank] == V``).
    """
    V = np.asarray(V, dtype=np.float64)
    Q = np.round(V * 10.0 ** decimals).astype(np.int64)
    if spread:
        u = Q.view(np.uint64)
        key = _mix64(_mix64(_mix64(u[:, 0]) ^ u[:, 1]) ^ u[:, 2])
    else:  # (cells of a rounding step while the body spans under 2**21 of them)
        lo = Q.min(axis=0)
        g = ((Q - lo) // ((int((Q.max(axis=0) - lo).max()) >> 21) + 1)).astype(np.uint64)
        key = _part1by2(g[:, 0]) | (_part1by2(g[:, 1]) << np.uint64(1)) | (_part1by2(g[:, 2]) << np.uint64(2))
    # (distinct vertices have distinct keys: a Morton cell is a rounding step, and 64-bit
    # hashes do not collide; equal keys, welded duplicates, keep the input's order)
    perm = np.argsort(key, kind="stable")
    n = len(V)
    rank = np.empty(n, np.int64)
    rank[perm] = np.arange(n)
    G = rank[np.asarray(F, dtype=np.int64)]
    k = np.argmin(G, axis=1)
    rows = np.arange(len(G))
    G = np.stack([G[rows, (k + j) % 3] for j in range(3)], axis=1)
    if spread:  # faces as spread as the vertices
        kv = key[perm]
        G = G[np.argsort(_mix64(_mix64(_mix64(kv[G[:, 0]]) ^ kv[G[:, 1]]) ^ kv[G[:, 2]]), kind="stable")]
    elif n < 2_000_000:  # (one integer key: n**3 fits in 64 bits)
        G = G[np.argsort((G[:, 0] * n + G[:, 1]) * n + G[:, 2], kind="stable")]
    else:
        G = G[np.lexsort((G[:, 2], G[:, 1], G[:, 0]))]
    return V[perm], G, rank
