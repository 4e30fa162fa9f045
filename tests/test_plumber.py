"""Plumber on analytic shapes: tube count, shape graph, axes and sections."""
import numpy as np
import pytest

import plumber_shapes as ps
from core.errors import SkelexError
from core.plumber import closed_volume, segment, sphere_cut
from core.tailor import tailor


@pytest.fixture(scope="module")
def ybranch():
    V, F = ps.y_branch()
    T = tailor(V, F, radii=np.linspace(0.04, 0.2, 5))
    return V, F, segment(V, F, T)


@pytest.fixture(scope="module")
def ring():
    V, F = ps.torus()
    T = tailor(V, F, radii=np.linspace(0.04, 0.2, 5))
    return V, F, segment(V, F, T)


def test_every_vertex_in_one_segment(ybranch):
    V, F, S = ybranch
    assert S.segment_of_vertex.shape == (len(V),)
    counts = np.zeros(len(V), int)
    for s in S.segments:
        counts[s.vertices] += 1
        assert np.all(S.segment_of_vertex[s.vertices] == s.id)
    assert np.all(counts == 1)


def test_ybranch_three_tubes_on_one_blob(ybranch):
    V, F, S = ybranch
    tubes = S.tubes
    assert len(tubes) == 3
    centre = max(S.blobs, key=lambda b: b.volume)
    assert sorted(S.neighbours(centre.id)) == sorted(t.id for t in tubes)
    assert len(S.caps()) == 3  # each arm ends in a cap
    for t in tubes:
        assert len(S.neighbours(t.id)) == 2  # a tube has two neighbours
        # axis: radial straight line, section 2 pi 0.06
        d = t.axis / np.linalg.norm(t.axis, axis=1, keepdims=True)
        assert np.min(d @ d.mean(0) / np.linalg.norm(d.mean(0))) > 0.99
        assert abs(np.median(t.sections) - 2 * np.pi * 0.06) < 0.05 * 2 * np.pi * 0.06
        assert abs(t.axis[:, 2]).max() < 0.01
        assert 0.3 < t.length < 0.6
        assert abs(t.volume - np.pi * 0.06 ** 2 * t.length) < 0.35 * np.pi * 0.06 ** 2 * t.length


def test_torus_is_one_closed_tube(ring):
    V, F, S = ring
    assert len(S.tubes) == 1
    t = S.tubes[0]
    assert abs(t.length - 2 * np.pi * 0.4) < 0.1
    r = np.hypot(t.axis[:, 0], t.axis[:, 2])
    assert np.allclose(r, 0.4, atol=0.01)
    assert abs(np.median(t.sections) - 2 * np.pi * 0.06) < 0.03


def test_capsule_body_graph():
    V, F, T = ps.capsule_body_tailored()
    S = segment(V, F, T)
    trunk = max(S.blobs, key=lambda b: b.volume)
    nb = S.neighbours(trunk.id)
    assert len(nb) == 5 and all(S.segments[i].kind == "tube" for i in nb)
    assert len(S.caps()) == 5


def test_sphere_cut_on_cylinder(ybranch):
    V, F, S = ybranch
    tube = S.tubes[0]
    c = tube.axis[len(tube.axis) // 2]
    v = tube.vertices[np.argmin(np.linalg.norm(V[tube.vertices] - c, axis=1))]
    cut = sphere_cut(V, F, c, 0.1, [v])
    assert len(cut.lengths) == 2
    assert np.allclose(cut.lengths, 2 * np.pi * 0.06, rtol=0.03)
    # loops at +-sqrt(r^2 - rho^2) = 0.08 from the centre along the axis
    assert np.allclose(np.linalg.norm(cut.centroids - c, axis=1), 0.08, atol=0.005)


def test_closed_volume_of_sphere():
    from shapes import icosphere
    V, F = icosphere(4, 1.0)
    assert abs(closed_volume(V, F, np.ones(len(F), bool)) - 4 / 3 * np.pi) < 0.02
    half = V[F].mean(1)[:, 2] > 0  # a hemisphere closed by a fan: 2/3 pi
    assert abs(closed_volume(V, F, half) - 2 / 3 * np.pi) < 0.03


def test_bad_input():
    with pytest.raises(SkelexError):
        segment(np.zeros((3, 3)), np.zeros((1, 3), int), None)


def test_topology_matches_edge_topology(ybranch):
    from core.mesh import edge_topology
    from core.mesh import topology
    V, F, _ = ybranch
    E, FE, efc = edge_topology(F, len(V))
    E2, FE2, efc2, ptr, nbr, eid, vf_ptr, vf_idx, ef_ptr, ef_idx = topology(np.asarray(F, np.int64), len(V))
    assert np.array_equal(E, E2) and np.array_equal(FE, FE2) and np.array_equal(efc, efc2)
    for v in (0, len(V) // 2, len(V) - 1):
        row = set(nbr[ptr[v]:ptr[v + 1]])
        assert row == set(E[E[:, 0] == v, 1]) | set(E[E[:, 1] == v, 0])
        assert np.all(E[eid[ptr[v]:ptr[v + 1]]].min(1) == np.minimum(v, nbr[ptr[v]:ptr[v + 1]]))
        assert set(vf_idx[vf_ptr[v]:vf_ptr[v + 1]]) == set(np.flatnonzero((F == v).any(1)))
    e = len(E) // 3
    assert set(ef_idx[ef_ptr[e]:ef_ptr[e + 1]]) == set(np.flatnonzero((FE == e).any(1)))


def _reference_cut(V, F, c, r, anchors):
    """Plain scipy reference of a sphere cut: ball vertices, their components, the piece
    with most anchors, crossing edges and loops (no noise bound)."""
    import scipy.sparse as sp
    from scipy.sparse import csgraph
    from scipy.spatial import cKDTree
    from core.mesh import edge_topology
    E, FE, _ = edge_topology(F, len(V))
    inside = np.zeros(len(V), bool)
    inside[cKDTree(V).query_ball_point(c, r)] = True
    both = inside[E[:, 0]] & inside[E[:, 1]]
    G = sp.coo_matrix((np.ones(both.sum()), (E[both, 0], E[both, 1])), shape=(len(V),) * 2)
    _, comp = csgraph.connected_components(G, directed=False)
    anc = [a for a in anchors if inside[a]]
    best = np.bincount(comp[anc]).argmax()
    piece = inside & (comp == best)
    cross = piece[E[:, 0]] ^ piece[E[:, 1]]
    ce = np.flatnonzero(cross)
    pin = np.where(piece[E[ce, 0]], E[ce, 0], E[ce, 1])
    pout = np.where(piece[E[ce, 0]], E[ce, 1], E[ce, 0])
    D = V[pout] - V[pin]
    P0 = V[pin] - c
    A, B, C = (D * D).sum(1), 2 * (P0 * D).sum(1), (P0 * P0).sum(1) - r * r
    X = V[pin] + np.clip((-B + np.sqrt(np.maximum(B * B - 4 * A * C, 0))) / (2 * A), 0, 1)[:, None] * D
    loc = {e: i for i, e in enumerate(ce)}
    links = [[loc[e] for e in FE[f] if cross[e]] for f in range(len(F))]
    links = np.array([lk for lk in links if len(lk) == 2]).reshape(-1, 2)
    G = sp.coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(len(ce),) * 2)
    _, lab = csgraph.connected_components(G, directed=False)
    seg = np.linalg.norm(X[links[:, 0]] - X[links[:, 1]], axis=1)
    L = np.bincount(lab[links[:, 0]], weights=seg)
    cen = np.stack([np.bincount(lab[links[:, 0]], weights=seg * 0.5 * (X[links[:, 0], d] + X[links[:, 1], d]))
                    for d in range(3)], 1) / L[:, None]
    o = np.argsort(-L, kind="stable")
    return np.flatnonzero(piece), L[o], cen[o]


def test_sphere_cut_matches_plain_reference(ybranch):
    V, F, S = ybranch
    rng = np.random.default_rng(7)
    for _ in range(12):
        v = int(rng.integers(len(V)))
        c = V[v] + rng.normal(0, 0.03, 3)
        r = float(rng.uniform(0.05, 0.25))
        anchors = np.array([v, int(rng.integers(len(V)))])
        cut = sphere_cut(V, F, c, r, anchors)
        if np.linalg.norm(V[anchors] - c, axis=1).min() > r:
            assert cut is None
            continue
        piece, L, cen = _reference_cut(V, F, c, r, anchors)
        assert np.array_equal(np.sort(cut.piece), piece)
        assert np.allclose(cut.lengths, L, rtol=1e-9, atol=1e-12)
        assert np.allclose(cut.centroids, cen, atol=1e-9)
        assert sum(len(lv) for lv in cut.loop_vertices) == 2 * sum(
            len(np.flatnonzero(np.isin(lv, piece))) for lv in cut.loop_vertices)  # half inside, half outside
