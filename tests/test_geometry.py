"""Tests of core.geometry and the mesh region kernel on analytic shapes: splines,
polylines, planar sections of cylinders, iso-lines, shortest paths, sphere fits."""
import numpy as np


def test_catmull_rom_interpolates_and_resamples_uniformly():
    from core.geometry import catmull_rom

    P = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0], [3.0, 1.0]])
    C = catmull_rom(P, 400)
    # the spline passes through its control points
    for q in P:
        assert np.min(np.linalg.norm(C - q, axis=1)) < 0.02
    step = np.linalg.norm(np.diff(C, axis=0), axis=1)
    assert step.max() / step.min() < 1.05
    # a straight line stays straight
    L = catmull_rom(np.stack([np.linspace(0, 1, 5), 2 * np.linspace(0, 1, 5)], 1), 50)
    np.testing.assert_allclose(L[:, 1], 2 * L[:, 0], atol=1e-9)


def test_polyline_projection_and_extension():
    from core.geometry import Polyline

    poly = Polyline([[0, 0, 0], [1, 0, 0], [1, 1, 0]])
    t, q, d = poly.project(np.array([[0.5, 0.2, 0.0], [1.2, 0.5, 0.0], [-0.5, 0.1, 0.0], [1.0, 1.5, 0.0]]))
    np.testing.assert_allclose(t, [0.5, 1.5, -0.5, 2.5])
    np.testing.assert_allclose(d, [0.2, 0.2, 0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(poly.point([2.5])[0], [1.0, 1.5, 0.0])


def test_plane_sections_of_a_cylinder_give_its_perimeter_and_axis():
    from core.geometry import plane_sections
    from shapes import cylinder

    V, F = cylinder(rho=0.05, length=0.6, n_around=64)
    V = np.asarray(V, dtype=np.float64)
    z0, z1 = V[:, 2].min(), V[:, 2].max()
    P = np.stack([np.full(5, 0.01), np.full(5, -0.01), np.linspace(z0 + 0.1, z1 - 0.1, 5)], 1)
    T = np.tile([0.0, 0.0, 1.0], (5, 1))
    c, per, r = plane_sections(V, np.asarray(F), np.ones(len(F), bool), P, T, np.full(5, 0.08))
    np.testing.assert_allclose(per, 2 * np.pi * 0.05, rtol=0.01)
    np.testing.assert_allclose(r, 0.05, rtol=0.01)
    np.testing.assert_allclose(c[:, :2], 0.0, atol=1e-3)   # the centre is on the axis, not the station
    # a plane beyond the tube cuts nothing
    c2, per2, _ = plane_sections(V, np.asarray(F), np.ones(len(F), bool), np.array([[0, 0, z1 + 0.1]]),
                                 T[:1], np.array([0.08]))
    assert per2[0] == 0 and np.isnan(c2[0]).all()


def test_plane_sections_tilted_and_beside_another_tube():
    """A plane tilted by theta cuts a cylinder in an ellipse (semi-axes rho and
    rho / cos theta); a second tube beside it, beyond rmax, adds nothing."""
    from core.geometry import plane_sections
    from shapes import cylinder

    rho = 0.05
    V, F = cylinder(rho=rho, length=0.6, n_around=96)
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F)
    V2 = V + [0.3, 0.0, 0.0]                      # a parallel tube 30 cm away
    VV, FF = np.vstack([V, V2]), np.vstack([F, F + len(V)])
    zm = 0.5 * (V[:, 2].min() + V[:, 2].max())
    th = np.radians([0.0, 20.0, 35.0])
    T = np.stack([np.sin(th), np.zeros(3), np.cos(th)], 1)
    P = np.tile([0.0, 0.0, zm], (3, 1))
    c, per, _ = plane_sections(VV, FF, np.ones(len(FF), bool), P, T, np.full(3, 0.12))
    a, b = rho / np.cos(th), rho
    h = ((a - b) / (a + b)) ** 2
    ellipse = np.pi * (a + b) * (1 + 3 * h / (10 + np.sqrt(4 - 3 * h)))   # Ramanujan
    np.testing.assert_allclose(per, ellipse, rtol=0.01)
    np.testing.assert_allclose(c, P, atol=1e-3)
    # the far tube alone is found from a station on its own axis
    c2, per2, _ = plane_sections(VV, FF, np.ones(len(FF), bool), P[:1] + [0.3, 0, 0], T[:1], [0.12])
    np.testing.assert_allclose(per2, 2 * np.pi * rho, rtol=0.01)
    np.testing.assert_allclose(c2[0], [0.3, 0.0, zm], atol=1e-3)


def test_plane_sections_of_many_close_stations_on_a_coarse_tube():
    """Stations 1 mm apart along a tube whose faces are 5 cm tall: each face is cut by
    dozens of stations (more segments than the first allocation holds); every station
    still gets the whole loop, the polygon's perimeter, centred on the axis."""
    from core.geometry import plane_sections
    from shapes import cylinder

    rho, n_around = 0.05, 32
    V, F = cylinder(rho=rho, length=0.3, n_around=n_around, n_along=7)
    V, F = np.asarray(V, dtype=np.float64), np.asarray(F)
    side = np.abs(np.hypot(V[:, 0], V[:, 1]) - rho) < 1e-9
    z = np.sort(np.unique(V[side, 2]))
    assert np.diff(z).min() > 0.04                             # coarse rings
    zs = np.arange(z[0] + 0.0105, z[-1] - 0.01, 0.001)
    zs = zs[np.min(np.abs(zs[:, None] - z[None, :]), axis=1) > 1e-4]   # off the rings
    P = np.stack([np.zeros_like(zs), np.zeros_like(zs), zs], 1)
    T = np.tile([0.0, 0.0, 1.0], (len(zs), 1))
    c, per, _ = plane_sections(V, F, np.ones(len(F), bool), P, T, np.full(len(zs), 0.1))
    assert len(zs) * 2 * n_around > 4 * len(F)                # segments beyond the first allocation
    np.testing.assert_allclose(per, 2 * n_around * rho * np.sin(np.pi / n_around), rtol=1e-9)
    np.testing.assert_allclose(c, P, atol=1e-9)


def test_iso_lines_of_height_on_a_cylinder_are_its_circles():
    """The iso-lines of the height above the base of a vertical cylinder are circles:
    length 2 pi rho, barycentre on the axis at the iso height; no line beyond the top."""
    from core.geometry import iso_centres
    from shapes import cylinder

    rho = 0.05
    V, F = cylinder(rho=rho, length=0.6, n_around=64)
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F)
    side = np.abs(np.hypot(V[:, 0], V[:, 1]) - rho) < 1e-9     # the tube's wall, not its caps
    dist = np.where(side, V[:, 2] - V[side, 2].min(), np.inf)
    step = 0.047                                               # off the rings of vertices
    C, L = iso_centres(V, F, dist, step)
    assert len(C) == int(dist[side].max() / step)
    np.testing.assert_allclose(L, 2 * np.pi * rho, rtol=0.005)
    np.testing.assert_allclose(C[:, :2], 0.0, atol=1e-9)
    np.testing.assert_allclose(C[:, 2] - V[side, 2].min(), step * np.arange(1, len(C) + 1), atol=1e-9)


def test_uniform_label_regions_are_the_face_components_sharing_a_vertex():
    """The union-find regions equal the connected components of the good faces under
    vertex sharing, numbered combination by combination in order of first face."""
    import scipy.sparse as sp
    from scipy.sparse import csgraph
    from core.mesh import face_regions
    from shapes import cylinder

    V, F = cylinder(rho=0.05, length=0.4, n_around=24)
    F = np.asarray(F, dtype=np.int64)
    rng = np.random.RandomState(3)
    good = rng.rand(4, len(F)) < np.array([0.2, 0.5, 0.8, 0.0])[:, None]
    got = face_regions(F, good, len(V))
    inc = sp.csr_matrix((np.ones(F.size), (np.repeat(np.arange(len(F)), 3), F.ravel())), shape=(len(F), len(V)))
    adj = (inc @ inc.T).tocoo()
    want, base = [], 0
    for g in good:
        idx = np.flatnonzero(g)
        ok = g[adj.row] & g[adj.col]
        G = sp.coo_matrix((np.ones(ok.sum()), (adj.row[ok], adj.col[ok])), shape=(len(F), len(F)))
        _, comp = csgraph.connected_components(G, directed=False)
        _, first = np.unique(comp[idx], return_index=True)
        rank = {c: k for k, c in enumerate(comp[idx][np.sort(first)])}
        want += [base + rank[c] for c in comp[idx]]
        base += len(rank)
    np.testing.assert_array_equal(got, want)
    assert got.max() + 1 == base and base > 4


def test_dijkstra_on_a_path_and_from_two_sources():
    from core.geometry import dijkstra

    # path 0 - 1 - 2 - 3 with weights 1, 0.5, 1 (CSR, both directions)
    ptr = np.array([0, 1, 3, 5, 6])
    nbr = np.array([1, 0, 2, 1, 3, 2])
    wt = np.array([1.0, 1.0, 0.5, 0.5, 1.0, 1.0])
    assert dijkstra(ptr, nbr, wt, np.array([0])).tolist() == [0.0, 1.0, 1.5, 2.5]
    assert dijkstra(ptr, nbr, wt, np.array([0, 3])).tolist() == [0.0, 1.0, 1.0, 0.0]


def test_geodesic_distance_up_a_staggered_cylinder_counts_its_diagonals():
    """The cylinder's rings are staggered by half a step, so an edge path from the bottom
    ring climbs one diagonal per ring: ring k is k * hypot(dz, 2 rho sin(pi / 2n)) away.
    Vertices outside the allowed set are never reached."""
    from core.geometry import geodesic_distance
    from core.mesh import edge_topology
    from shapes import cylinder

    rho, n = 0.05, 32
    V, F = cylinder(rho=rho, length=0.6, n_around=n)
    V, F = np.asarray(V, dtype=np.float64), np.asarray(F)
    z = np.unique(np.round(V[:, 2], 12))
    dz = np.diff(z).mean()
    k = np.round((V[:, 2] - z[0]) / dz)
    E = edge_topology(F, len(V))[0]
    d = geodesic_distance(V, E, np.ones(len(V), bool), np.flatnonzero(k == 0))
    np.testing.assert_allclose(d, k * np.hypot(dz, 2 * rho * np.sin(np.pi / (2 * n))), atol=1e-12)
    lower = k < 20
    d2 = geodesic_distance(V, E, lower, np.flatnonzero(k == 0))
    assert np.all(np.isinf(d2[~lower])) and np.allclose(d2[lower], d[lower])


def test_sphere_fit_recovers_centre_and_radius():
    from core.geometry import sphere_fit

    rng = np.random.default_rng(5)
    u = rng.normal(size=(200, 3))
    P = np.array([0.1, 1.6, -0.05]) + 0.09 * u / np.linalg.norm(u, axis=1, keepdims=True)
    c, r = sphere_fit(P)
    np.testing.assert_allclose(c, [0.1, 1.6, -0.05], atol=1e-9)
    assert abs(r - 0.09) < 1e-9


def test_unit_keeps_zero_vectors():
    from core.geometry import unit

    np.testing.assert_allclose(unit(np.array([3.0, 4.0, 0.0])), [0.6, 0.8, 0.0])
    assert np.all(unit(np.zeros(3)) == 0)
