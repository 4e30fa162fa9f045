"""Tests of core/tailor.py on analytic meshes (tests/shapes.py): exact loop lengths,
loop counts and labels of paper Table 1 (NOTES.md section 1)."""
import numpy as np
import pytest

from core import tailor as T
from core.errors import SkelexError
from core.mesh import vertex_adjacency
from core.tailor_kernel import spread_subset

import shapes


def _one(V, F, p, radii, **kw):
    """Tailor result for the vertex nearest to ``p`` only (fast)."""
    v = shapes.nearest_vertex(V, p)
    return v, T.tailor(V, F, radii=radii, vertices=[v], **kw)


def _ratio(R):
    return R.loop_lengths[0, :, 0] / (2 * np.pi * R.radii)


@pytest.mark.parametrize("n", [41, 81])
def test_plane_is_flat_blend(n):
    V, F = shapes.plane(n)
    _, R = _one(V, F, (0, 0, 0), [0.2, 0.4, 0.7])
    assert np.all(R.n_loops == 1)
    np.testing.assert_allclose(_ratio(R), 1.0, atol=0.02)
    np.testing.assert_allclose(R.convexity[0], 0.0, atol=1e-6)
    assert np.all(R.labels == T.BLEND)
    assert not R.open_loops.any()
    # centroid of the circle is the centre
    np.testing.assert_allclose(R.loop_centroids[0, :, 0], 0.0, atol=1e-3)


@pytest.mark.parametrize("subdiv,tol", [(3, 0.03), (4, 0.02)])
def test_sphere_length_and_mount(subdiv, tol):
    rho = 1.0
    V, F = shapes.icosphere(subdiv, rho)
    radii = np.array([0.4, 0.8, 1.2, 1.5])
    _, R = _one(V, F, (0, 0, rho), radii)
    expected = np.sqrt(1 - radii ** 2 / (4 * rho ** 2))
    np.testing.assert_allclose(_ratio(R), expected, rtol=tol)
    np.testing.assert_allclose(R.convexity[0], radii / (2 * rho), rtol=0.05)
    assert np.all(R.labels == T.MOUNT)


def test_sphere_becomes_tip_and_then_closed():
    V, F = shapes.icosphere(3)
    _, R = _one(V, F, (0, 0, 1), [1.9, 2.5])
    assert R.labels[0, 0] == T.TIP          # L / 2 pi r = 0.31 < sharp_ratio
    assert R.n_loops[0, 1] == 0             # the whole shell is inside the sphere
    assert R.labels[0, 1] == T.TIP
    assert R.region_size[0, 1] == len(V)


def test_bowl_inside_is_dip():
    V, F = shapes.bowl(4)
    _, R = _one(V, F, (0, 0, -1), [0.3, 0.5, 0.8])
    assert np.all(R.convexity[0] < 0)
    assert np.all(R.labels == T.DIP)


def test_cone_apex_is_tip():
    alpha = 20.0
    V, F = shapes.cone(alpha, height=3.0, n_around=64, n_along=60)
    _, R = _one(V, F, (0, 0, 0), [0.5, 1.0, 2.0])
    np.testing.assert_allclose(_ratio(R), np.sin(np.radians(alpha)), rtol=0.02)
    assert np.all(R.labels == T.TIP)
    assert np.all(R.convexity > 0)


def test_cylinder_one_then_two_loops_limb():
    rho = 1.0
    V, F = shapes.cylinder(rho, length=12.0, n_around=48)
    _, R = _one(V, F, (rho, 0, 0), [1.0, 1.8, 2.2, 3.0])
    assert list(R.n_loops[0]) == [1, 1, 2, 2]   # 2 loops once r > 2 rho
    assert list(R.labels[0, 2:]) == [T.LIMB, T.LIMB]
    L = R.loop_lengths[0, 2:, :2]
    np.testing.assert_allclose(L[:, 1] / L[:, 0], 1.0, atol=0.02)


def test_frustum_is_joint():
    V, F = shapes.frustum(0.5, 2.5, 8.0)
    _, R = _one(V, F, (1.5, 0, 0), [3.0, 3.5, 4.0])
    assert np.all(R.n_loops == 2)
    assert np.all(R.labels == T.JOINT)


def test_joint_by_divergence_over_radii():
    # two loops of similar length that drift apart fast over the scales
    n_loops = np.full((1, 2), 2, np.int16)
    L = np.zeros((1, 2, 3), np.float32)
    L[0, 0, :2] = [1.0, 1.0]
    L[0, 1, :2] = [1.45, 0.9]          # ratio 0.62 passes the ratio test
    lab = T.classify(n_loops, L, np.zeros((1, 2)), np.array([0.5, 0.6]))
    assert lab[0, 0] == T.LIMB and lab[0, 1] == T.JOINT


def test_y_tube_branch_is_split_arms_are_limb():
    V, F = shapes.y_tube(radius=0.5, arm=3.0, h=0.12)
    _, R = _one(V, F, (0, 0, 0.5), [1.5, 2.0])
    assert np.all(R.n_loops == 3)
    assert np.all(R.labels == T.SPLIT)
    _, R = _one(V, F, (0, 2.0, 0.5), [1.2])
    assert R.labels[0, 0] == T.LIMB


def test_saddle_is_blend():
    V, F = shapes.saddle(81, k=1.0)
    _, R = _one(V, F, (0, 0, 0), [0.2, 0.4, 0.6])
    assert np.all(R.n_loops == 1)
    assert np.all(_ratio(R) > 1.0)              # longer than a flat circle
    np.testing.assert_allclose(R.convexity[0], 0.0, atol=0.02)
    assert np.all(R.labels == T.BLEND)


def test_hole_gives_open_loop():
    V, F = shapes.plane_with_hole(61, centre=(0.6, 0.0), hole_radius=0.25)
    _, R = _one(V, F, (0, 0, 0), [0.2, 0.5, 0.7])
    assert not R.open_loops[0, 0]               # the sphere does not reach the hole
    assert R.open_loops[0, 1] and R.open_loops[0, 2]
    assert np.all(R.n_loops[0] == 1)            # the circle minus one arc
    assert _ratio(R)[1] < 0.95


def test_two_shells_only_own_shell():
    V, F = shapes.two_shells(3, gap=0.2)
    V1, F1 = shapes.icosphere(3)
    radii = [0.5, 1.5, 2.3]                     # 2.3 > gap: the sphere reaches shell 2
    _, R2 = _one(V, F, (0, 0, 1), radii)
    _, R1 = _one(V1, F1, (0, 0, 1), radii)
    np.testing.assert_array_equal(R2.n_loops, R1.n_loops)
    np.testing.assert_array_equal(R2.region_size, R1.region_size)
    np.testing.assert_allclose(R2.loop_lengths, R1.loop_lengths, rtol=1e-5)


def test_degenerate_faces_do_not_crash():
    V, F = shapes.with_degenerate_faces(*shapes.icosphere(2))
    R = T.tailor(V, F, radii=[0.3, 1.0])
    assert R.labels.shape == (len(V), 2)
    assert np.all(np.isfinite(R.convexity)) and np.all(np.isfinite(R.loop_lengths))


def test_all_vertices_shapes_dtypes_and_determinism():
    V, F = shapes.icosphere(2)
    R = T.tailor(V, F, radii=[0.3, 0.6, 0.9])
    n = len(V)
    assert R.labels.shape == (n, 3) and R.labels.dtype == np.int8
    assert R.n_loops.dtype == np.int16 and R.region_size.dtype == np.int32
    assert R.loop_lengths.shape == (n, 3, 3) and R.loop_lengths.dtype == np.float32
    assert R.loop_centroids.shape == (n, 3, 3, 3)
    assert R.open_loops.dtype == bool and R.convexity.dtype == np.float32
    assert np.all(R.labels == T.MOUNT)          # every vertex of a sphere alike
    R2 = T.tailor(V, F, radii=[0.3, 0.6, 0.9])
    for a, b in zip(R.__dict__.values(), R2.__dict__.values()):
        np.testing.assert_array_equal(a, b)
    sub = T.tailor(V, F, radii=[0.3, 0.6, 0.9], vertices=[5, 0])
    np.testing.assert_array_equal(sub.loop_lengths, R.loop_lengths[[5, 0]])


def test_default_radii_body_scale():
    V, F = shapes.grid(81, 361, -0.2, 0.2, 0.0, 1.8)   # 1.8 m tall sheet, 5 mm edges
    r = T.default_radii(V, F, n=8)
    assert r.shape == (8,) and np.all(np.diff(r) > 0)
    assert 0.012 < r[0] < 0.02 and 0.12 < r[-1] < 0.16
    Vc, Fc = shapes.grid(9, 37, -0.2, 0.2, 0.0, 1.8)   # 5 cm edges: r_min >= 2 edges
    rc = T.default_radii(Vc, Fc)
    assert rc[0] >= 0.099
    rr = T.default_radii(V, F, params=T.TailorParams(r_min=0.01, r_max=0.2, n_scales=5))
    np.testing.assert_allclose(rr, np.linspace(0.01, 0.2, 5))


def test_label_tables():
    assert (T.TIP, T.PIT, T.MOUNT, T.DIP, T.BLEND, T.LIMB, T.JOINT, T.SPLIT) == tuple(range(8))
    assert T.LABEL_NAMES[T.LIMB] == "Limb" and len(T.LABEL_COLOURS) == 8


@pytest.mark.parametrize("bad", [
    dict(V=np.zeros((3, 2)), F=[[0, 1, 2]]),
    dict(V=[[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]], F=[[0, 1, 2]]),
    dict(V=np.eye(3), F=[[0, 1, 3]]),
    dict(V=np.eye(3), F=[[0, 1]]),
    dict(V=np.eye(3), F=[[0, 1, 2]], radii=[0.5, 0.2]),
    dict(V=np.eye(3), F=[[0, 1, 2]], radii=[-1.0]),
    dict(V=np.eye(3), F=[[0, 1, 2]], vertices=[7]),
])
def test_bad_input_raises(bad):
    with pytest.raises(SkelexError):
        T.tailor(**bad)


def _reference(V, F, radii, verts, min_loop_ratio=T.TailorParams().min_loop_ratio):
    """Slow plain-Python Tailor geometry: region = connected component of
    ``{u : |u - v| < r}`` (vertex graph) containing ``v``; loops = components of the
    crossing edges linked by the crossed faces.  Returns n_loops, the three longest
    counted loop lengths, open flags and region sizes."""
    import scipy.sparse as sps
    from scipy.sparse.csgraph import connected_components
    from core.mesh import edge_topology

    n, K, p = len(V), len(radii), len(verts)
    edges, FE, efc = edge_topology(F, n)
    nl = np.zeros((p, K), int)
    lens = np.zeros((p, K, 3))
    opn = np.zeros((p, K), bool)
    size = np.zeros((p, K), int)
    E = edges[edges[:, 0] != edges[:, 1]]
    for row, v in enumerate(verts):
        d = np.linalg.norm(V - V[v], axis=1)
        for k, r in enumerate(radii):
            near = d < r
            keep = near[E[:, 0]] & near[E[:, 1]]
            G = sps.coo_matrix((np.ones(keep.sum()), (E[keep, 0], E[keep, 1])), shape=(n, n))
            _, comp = connected_components(G, directed=False)
            inside = near & (comp == comp[v])
            size[row, k] = inside.sum()
            parent, length, point = {}, {}, {}

            def find(x):
                while parent[x] != x:
                    x = parent[x]
                return x

            segs = []
            for f in range(len(F)):
                ids = []
                for j in range(3):
                    a, b = F[f, j], F[f, (j + 1) % 3]
                    if inside[a] == inside[b]:
                        continue
                    if not inside[a]:
                        a, b = b, a
                    e = FE[f, j]
                    if e not in parent:
                        parent[e] = e
                        w, dd = V[a] - V[v], V[b] - V[a]
                        A, B, C = dd @ dd, w @ dd, w @ w - r * r
                        t = np.clip((-B + np.sqrt(max(B * B - A * C, 0.0))) / A, 0, 1) if A > 0 else 0.0
                        point[e] = V[a] + t * dd
                        opn[row, k] |= efc[e] == 1
                    ids.append(e)
                if len(ids) == 2:
                    segs.append((ids[0], np.linalg.norm(point[ids[0]] - point[ids[1]])))
                    ra, rb = find(ids[0]), find(ids[1])
                    parent[rb] = ra
            for e0, L in segs:
                rt = find(e0)
                length[rt] = length.get(rt, 0.0) + L
            Ls = sorted((L for L in length.values() if L >= min_loop_ratio * 2 * np.pi * r and L > 0),
                        reverse=True)
            nl[row, k] = len(Ls)
            lens[row, k, :min(3, len(Ls))] = Ls[:3]
    return nl, lens, opn, size


@pytest.mark.parametrize("make,radii", [
    (lambda: shapes.icosphere(2), [0.3, 0.7, 1.2, 1.9, 2.5]),
    (lambda: shapes.y_tube(radius=0.5, arm=1.5, h=0.3), [0.4, 0.9, 1.6]),
    (lambda: shapes.plane_with_hole(15, centre=(0.3, 0.0), hole_radius=0.25), [0.2, 0.5]),
])
def test_kernel_matches_slow_reference(make, radii):
    V, F = make()
    verts = np.arange(0, len(V), max(1, len(V) // 25))   # a spread subset: the reference is slow
    R = T.tailor(V, F, radii=radii, vertices=verts)
    nl, lens, opn, size = _reference(np.asarray(V, float), np.asarray(F), np.asarray(radii, float),
                                     verts)
    np.testing.assert_array_equal(R.region_size, size)
    np.testing.assert_array_equal(R.n_loops, nl)
    np.testing.assert_array_equal(R.open_loops, opn)
    np.testing.assert_allclose(R.loop_lengths, lens, rtol=1e-5, atol=1e-6)


def test_sample_spacing_subset_covers_and_copies_nearest():
    # Poisson-disc subset: every vertex within spacing * r0 of an analysed one,
    # analysed ones at least that far apart; copied rows = the owner's full rows
    V, F = shapes.cylinder(1.0, length=6.0, n_around=48)
    radii = np.array([1.0, 2.2])
    full = T.tailor(V, F, radii=radii)
    R = T.tailor(V, F, radii=radii, params=T.TailorParams(sample_spacing=0.5))
    A = vertex_adjacency(F, len(V))
    A.setdiag(0)
    A.eliminate_zeros()
    A.sort_indices()
    taken, owner = spread_subset(V, A.indptr.astype(np.int64), A.indices.astype(np.int32), 0.5)
    assert 0.05 * len(V) < len(taken) < 0.5 * len(V)
    assert np.all(np.linalg.norm(V - V[owner], axis=1) < 0.5)
    d = np.linalg.norm(V[taken][:, None] - V[taken][None], axis=2)
    assert d[np.triu_indices(len(taken), 1)].min() >= 0.5 - 1e-9
    np.testing.assert_array_equal(R.labels, full.labels[owner])
    np.testing.assert_array_equal(R.loop_lengths, full.loop_lengths[owner])
    # a cylinder is a Limb at r > 2 rho everywhere away from its rims, subset or not
    mid = np.abs(V[:, 2] - V[:, 2].mean()) < 0.5
    assert np.all(R.labels[mid, 1] == T.LIMB)
    with pytest.raises(SkelexError):
        T.tailor(V, F, radii=radii, params=T.TailorParams(sample_spacing=-1.0))


def test_sample_tiers_each_tier_is_its_own_subset_and_exact():
    # a region depends only on its own radius: a tier of radii analysed apart
    # gives the full analysis' rows of that tier's owners
    V, F = shapes.cylinder(1.0, length=6.0, n_around=48)
    radii = np.array([0.5, 1.0, 1.6, 2.2])
    full = T.tailor(V, F, radii=radii)
    R = T.tailor(V, F, radii=radii, params=T.TailorParams(sample_spacing=0.5, sample_tiers=2))
    A = vertex_adjacency(F, len(V))
    A.setdiag(0)
    A.eliminate_zeros()
    A.sort_indices()
    ptr, idx = A.indptr.astype(np.int64), A.indices.astype(np.int32)
    for cols in ([0, 1], [2, 3]):
        _, owner = spread_subset(V, ptr, idx, 0.5 * np.sqrt(radii[0] * radii[cols[0]]))
        np.testing.assert_array_equal(R.loop_lengths[:, cols], full.loop_lengths[owner][:, cols])
        np.testing.assert_array_equal(R.n_loops[:, cols], full.n_loops[owner][:, cols])
