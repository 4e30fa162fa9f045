"""core.mesh: topology helpers and the chord graph for shortest-path distances."""
import numpy as np
import pytest
from scipy.sparse import csgraph

from core.mesh import chord_graph, edge_topology
from shapes import icosphere


def _edge_graph(V, F):
    import scipy.sparse as sp
    E = edge_topology(F, len(V))[0]
    w = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
    G = sp.coo_matrix((w, (E[:, 0], E[:, 1])), shape=(len(V), len(V))).tocsr()
    return G + G.T


@pytest.mark.parametrize("level", [3, 4])
def test_chord_paths_follow_great_circles(level):
    """On a unit sphere the shortest paths over edges and chords are within 2.5 % of the
    great-circle distance (sd under 1.5 %), where edge paths alone are 6-10 % longer."""
    V, F = icosphere(level)
    V = V / np.linalg.norm(V, axis=1, keepdims=True)
    exact = np.arccos(np.clip(V @ V[0], -1.0, 1.0))
    far = exact > 0.5
    d_c = csgraph.dijkstra(chord_graph(V, F), indices=0)
    d_e = csgraph.dijkstra(_edge_graph(V, F), indices=0)
    rc, re = d_c[far] / exact[far], d_e[far] / exact[far]
    assert 1.0 <= rc.mean() < 1.025 and rc.std() < 0.015, (rc.mean(), rc.std())
    assert 1.06 < re.mean() < 1.10, re.mean()
    # a path over the chords is never shorter than the straight line
    assert np.all(d_c >= np.linalg.norm(V - V[0], axis=1) - 1e-12)


def test_chord_graph_is_symmetric_with_one_entry_per_pair():
    V, F = icosphere(2)
    G = chord_graph(V, F)
    assert abs(G - G.T).max() == 0
    n_e = len(edge_topology(F, len(V))[0])
    # a closed triangle mesh: every edge has one chord, none of which is an edge
    assert G.nnz == 2 * (n_e + n_e)
    i, j = G.nonzero()
    assert np.allclose(np.asarray(G[i, j]).ravel(), np.linalg.norm(V[i] - V[j], axis=1))
    assert np.all(i != j)


def test_chord_graph_of_an_open_strip():
    """Two triangles sharing one edge: the two edges' worth of border get no chord, the
    shared edge one (between the two apexes)."""
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])
    F = np.array([[0, 1, 2], [2, 1, 3]])
    G = chord_graph(V, F).toarray()
    assert G[0, 3] == pytest.approx(np.sqrt(2.0)) and G[3, 0] == G[0, 3]
    assert np.count_nonzero(G) == 2 * 6


def test_chord_graph_of_no_faces_is_empty():
    G = chord_graph(np.zeros((4, 3)), np.zeros((0, 3), dtype=np.int64))
    assert G.shape == (4, 4) and G.nnz == 0


def test_corner_sums_give_each_vertex_a_third_of_its_faces_area():
    """A third of each face's area per corner sums to the lumped areas, whose total is the
    sphere's area; the same bits as np.add.at per corner, for scalars and vectors."""
    from core.mesh import corner_sums, face_areas

    V, F = icosphere(subdiv=3, rho=1.0)
    fa = face_areas(V, F)
    A = corner_sums(F, fa / 3.0, len(V))
    assert A.sum() == pytest.approx(fa.sum(), rel=1e-12)
    assert fa.sum() == pytest.approx(4 * np.pi, rel=0.01)
    want = np.zeros(len(V))
    for k in range(3):
        np.add.at(want, F[:, k], fa / 3.0)
    assert np.array_equal(A, want)
    X = np.stack([fa, 2 * fa, -fa], 1)
    W = corner_sums(F, X, len(V))
    assert W.shape == (len(V), 3) and np.array_equal(W[:, 1], corner_sums(F, 2 * fa, len(V)))
