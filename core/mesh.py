"""Small topology helpers on triangle meshes (``V (n,3) float``, ``F (m,3) int``)."""
import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph


def edge_topology(F, n_vertices):
    """Unique undirected edges of a triangle mesh and their incidences.

    Parameters
    ----------
    F : (m, 3) int
        Triangles.
    n_vertices : int
        Number of vertices ``n``.

    Returns
    -------
    edges : (e, 2) int64
        Unique edges, ``edges[:, 0] < edges[:, 1]``.
    face_edges : (m, 3) int64
        Edge index of face side ``k`` (side k joins corner k and k+1).
    edge_face_count : (e,) int64
        Number of faces using each edge (1 = border, >2 = non-manifold).
    """
    F = np.asarray(F, dtype=np.int64)
    a = F.reshape(-1)
    b = np.roll(F, -1, axis=1).reshape(-1)
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    key = lo * np.int64(n_vertices) + hi
    uniq, inv, counts = np.unique(key, return_inverse=True, return_counts=True)
    edges = np.stack([uniq // n_vertices, uniq % n_vertices], axis=1)
    return edges, inv.reshape(-1, 3), counts


def vertex_adjacency(F, n_vertices):
    """Symmetric vertex adjacency matrix (CSR, ones on edges).

    Parameters
    ----------
    F : (m, 3) int
    n_vertices : int

    Returns
    -------
    A : (n, n) scipy.sparse.csr_matrix of int8
    """
    F = np.asarray(F, dtype=np.int64)
    i = np.concatenate([F[:, 0], F[:, 1], F[:, 2], F[:, 1], F[:, 2], F[:, 0]])
    j = np.concatenate([F[:, 1], F[:, 2], F[:, 0], F[:, 0], F[:, 1], F[:, 2]])
    A = sp.csr_matrix((np.ones(i.size, dtype=np.int8), (i, j)), shape=(n_vertices, n_vertices))
    A.data[:] = 1
    return A


def connected_components(F, n_vertices):
    """Label each vertex with its shell (connected component) index.

    Returns
    -------
    n_comp : int
    labels : (n,) int32
    """
    A = vertex_adjacency(F, n_vertices)
    return csgraph.connected_components(A, directed=False)


def face_areas(V, F):
    """Triangle areas, ``(m,) float``."""
    V = np.asarray(V, dtype=np.float64)
    e1 = V[F[:, 1]] - V[F[:, 0]]
    e2 = V[F[:, 2]] - V[F[:, 0]]
    return 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1)


def vertex_normals(V, F):
    """Area-weighted unit vertex normals, ``(n, 3) float``."""
    V = np.asarray(V, dtype=np.float64)
    fn = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    N = np.zeros_like(V)
    for k in range(3):
        np.add.at(N, F[:, k], fn)
    norm = np.linalg.norm(N, axis=1, keepdims=True)
    norm[norm == 0] = 1.0
    return N / norm


def signed_volume(V, F):
    """Signed enclosed volume (divergence theorem); meaningful on closed shells."""
    V = np.asarray(V, dtype=np.float64)
    return float(np.einsum("ij,ij->i", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]])).sum() / 6.0)
