"""Validation, the body frame and the proxy (core/prepare/)."""
import numpy as np
import pytest

from bodies import UNIT_M, load_body
from core.errors import SkelexError
from core.prepare import detect_frame, prepare, validate_mesh


def _rot_y(deg):
    t = np.radians(deg)
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rot_x(deg):
    t = np.radians(deg)
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


Z_UP = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # Blender: (x, y, z) -> (x, -z, y)


def _expected(J):
    up = {"+Y": [0, 1, 0], "+Z": [0, 0, 1]}[J["up"]]
    return np.array(up, float), np.array(J["front"], float), np.array(J["left"], float)


CASES = [
    # body, rotation, scale (units per metre), translation
    ("dev01_m_avg_A", Z_UP, 1000.0, [0.0, 0.0, 0.0]),            # mm, Z-up
    ("dev02_m_avg_T", _rot_y(137.0), 100.0, [30.0, -5.0, 12.0]),  # cm, yaw, off-origin
    ("dev12_m_muscular_A_scan20k", Z_UP @ _rot_y(-71.0), 1.0, [2.0, 1.0, 0.0]),  # holed scan
    ("dev17_f_thin_walk", _rot_y(233.0) @ _rot_x(4.0), 1.0, [0.0, 0.0, 0.0]),   # walk, tilt
    ("dev19_f_avg_asym_scan20k", Z_UP @ _rot_y(300.0), 1000.0, [0.0, 0.0, 500.0]),
]


@pytest.mark.parametrize("body,R,scale,t", CASES, ids=[c[0] for c in CASES])
def test_frame_recovered_under_units_up_axis_and_yaw(body, R, scale, t):
    V, F, J, _ = load_body(body)
    up, front, left = _expected(J)
    s0 = UNIT_M[J["units"]]
    V2 = (V * s0) @ R.T * scale + np.asarray(t)
    fr = detect_frame(V2, F)
    assert fr.up @ (R @ up) > 0.99
    assert fr.front @ (R @ front) > 0.98
    assert fr.left @ (R @ left) > 0.98
    assert fr.metres_per_unit == pytest.approx(1.0 / scale)
    assert abs(fr.stature_m - J["height_m"]) < 0.12 * J["height_m"]


def test_walking_body_frame_does_not_depend_on_the_vertex_order():
    """The walking body's mirror plane in five vertex and face orders, with the corners
    of each face listed from another one: the swung legs and arms are not
    mirror-symmetric, so with the median mirror error the plane of one order (seed 67930)
    turned 55 degrees and the legs swapped sides, and with the area samples drawn in the
    face order the front moved 1.8-5.2 degrees from one order to the next.  The samples
    are now drawn in an order of the faces' own geometry: every order gives the same
    frame, the true front and up within 3 degrees."""
    V, F, J, _ = load_body("dev17_f_thin_walk")
    up, front, left = _expected(J)
    frames = []
    for seed in (67930, 1, 2, 3, 4):
        rng = np.random.default_rng(seed)
        pv = rng.permutation(len(V))
        new = np.empty(len(V), np.int64)
        new[pv] = np.arange(len(V))
        fr = detect_frame(V[pv], np.roll(new[F[rng.permutation(len(F))]], seed % 3, axis=1))
        assert fr.front @ front > np.cos(np.radians(3.0)), (seed, fr.front)
        assert fr.up @ up > np.cos(np.radians(3.0)), (seed, fr.up)
        frames.append(np.concatenate([fr.up, fr.front, fr.left, fr.origin]))
    assert all(np.array_equal(f, frames[0]) for f in frames), np.ptp(frames, axis=0)


def test_canonical_order_depends_on_the_geometry_only():
    """Two vertex and face orders of one mesh, with rotated face corners, renumber to the
    same arrays, in the Morton order and in the spread (hash) one; the winding is kept and
    ``rank`` maps the old vertices to the new."""
    from core.prepare import canonical_order
    from shapes import icosphere

    V, F = icosphere(subdiv=2, rho=1.0)
    rng = np.random.default_rng(3)
    pv = rng.permutation(len(V))
    new = np.empty(len(V), np.int64)
    new[pv] = np.arange(len(V))
    V2, F2 = V[pv], np.roll(new[F[rng.permutation(len(F))]], 1, axis=1)
    gaps = {}
    for spread in (False, True):
        A, FA, rank = canonical_order(V, F, spread=spread)
        B, FB, _ = canonical_order(V2, F2, spread=spread)
        assert np.array_equal(A, B) and np.array_equal(FA, FB)
        assert np.array_equal(A[rank], V)
        # the same oriented triangles: each face of F is a rotation of one face of FA
        key = {tuple(np.roll(f, -int(np.argmin(f)))) for f in rank[F]}
        assert key == {tuple(f) for f in FA}
        gaps[spread] = np.mean(np.abs(FA[:, 1] - FA[:, 0]))
        if spread:  # spread over the mesh (a hash), not a sweep along one axis
            assert abs(np.corrcoef(np.arange(len(A)), A[:, 1])[0, 1]) < 0.2
    # the Morton order keeps the corners of a face near in memory; a random order does not
    assert gaps[False] < 0.25 * gaps[True], gaps


def test_canonical_round_trip_and_frame_axes():
    V, F, J, _ = load_body("dev15_f_avg_T_mm_zup")
    prep = prepare(V, F)
    assert prep.frame.units == "mm"
    back = prep.frame.to_input(prep.V)
    assert np.abs(back - V).max() < 1e-6 * np.abs(V).max()
    # canonical: metres, feet on the floor, head up
    assert prep.V[:, 1].min() == pytest.approx(0.0, abs=1e-9)
    assert 1.5 < prep.V[:, 1].max() < 1.9
    # the humanoid's left (+X canonical) is the ground truth left
    lsh = prep.frame.to_canonical(np.array([J["joints"]["l_shoulder"]]))[0]
    assert lsh[0] > 0.1


def test_proxy_for_large_scan_maps_every_vertex():
    V, F, J, _ = load_body("dev11_m_avg_armslow_scan100k")
    prep = prepare(V, F)
    assert len(prep.proxy_V) <= 1.1 * 12000
    assert prep.proxy_of_input.shape == (len(V),)
    d = np.linalg.norm(prep.proxy_V[prep.proxy_of_input] - prep.V, axis=1)
    assert np.percentile(d, 99) < 0.03


def test_debris_shells_are_not_body():
    V, F, J, _ = load_body("dev03_f_avg_A")
    rng = np.random.RandomState(3)
    # a floating triangle fan of debris and a floor fragment
    deb = rng.normal(size=(10, 3)) * 0.01 + [0.5, 1.0, 0.5]
    floor = np.array([[-0.5, -0.01, -0.5], [0.5, -0.01, -0.5], [0.5, -0.01, 0.5], [-0.5, -0.01, 0.5]])
    n = len(V)
    V2 = np.vstack([V, deb, floor])
    F2 = np.vstack([F, [[n, n + 1, n + 2], [n + 3, n + 4, n + 5]], [[n + 10, n + 11, n + 12], [n + 10, n + 12, n + 13]]])
    prep = prepare(V2, F2)
    assert prep.body_mask[:n].all()
    assert not prep.body_mask[n:].any()
    assert any("extra shell" in w for w in prep.warnings)


@pytest.mark.parametrize(
    "V,F,msg",
    [
        (np.zeros((0, 3)), np.zeros((0, 3), int), "vertices"),
        (np.random.RandomState(0).rand(10, 3), np.zeros((0, 3), int), "no faces"),
        (np.array([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]]), np.array([[0, 1, 2]]), "NaN"),
        (np.eye(3), np.array([[0, 1, 5]]), "out of range"),
        (np.eye(3), np.array([[0, 1, 1]]), "degenerate"),
        (np.eye(3), np.array([[0, 1]]), "triangles"),
    ],
)
def test_bad_arrays_raise_clear_errors(V, F, msg):
    with pytest.raises(SkelexError, match=msg):
        validate_mesh(V, F)


def test_implausible_size_is_rejected():
    V, F, J, _ = load_body("dev01_m_avg_A")
    with pytest.raises(SkelexError, match="standing person"):
        prepare(V * 400.0, F)  # 755 units: no unit makes it a person


def test_cluster_decimate_uniform_density_and_sheets_kept_apart():
    import trimesh

    from core.mesh import connected_components
    from core.prepare import cluster_decimate

    # a sphere whose upper half is 16x denser than its lower half
    m = trimesh.creation.icosphere(subdivisions=4)
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    up = V[F].mean(axis=1)[:, 2] > 0
    for _ in range(2):
        V, F2 = trimesh.remesh.subdivide(V, F, face_index=np.flatnonzero(up))
        up = V[F2].mean(axis=1)[:, 2] > 0
        F = F2
    V2, Fc = cluster_decimate(V, F, 1500)
    assert 1000 < len(V2) < 2200
    hi, lo = (V2[:, 2] > 0.1).sum(), (V2[:, 2] < -0.1).sum()
    assert 0.7 < hi / lo < 1.4                       # was 16:1 before
    np.testing.assert_allclose(np.linalg.norm(V2, axis=1), 1.0, atol=0.02)
    # two parallel sheets closer than a cell stay two shells
    P, T = [], []
    for z in (0.0, 0.01):
        g = trimesh.creation.box(extents=[1, 1, 0.001]).subdivide().subdivide().subdivide().subdivide()
        T.append(np.asarray(g.faces) + sum(len(p) for p in P))
        P.append(np.asarray(g.vertices) + [0, 0, z])
    V3, F3 = cluster_decimate(np.concatenate(P), np.concatenate(T), 400)
    assert connected_components(F3, len(V3))[0] == 2


def test_taubin_smoothing_removes_normal_noise_without_shrinking():
    """A noisy sphere (2% of the radius along the normals) comes back round and the
    same size: the radial spread drops by more than half, the mean radius stays
    within 0.5%."""
    from shapes import icosphere

    from core.prepare import taubin_smooth

    V, F = icosphere(subdiv=4, rho=1.0)
    rng = np.random.default_rng(3)
    Vn = V * (1.0 + 0.02 * rng.standard_normal(len(V)))[:, None]
    Vs = taubin_smooth(Vn, F, 5)
    r0, r1 = np.linalg.norm(Vn, axis=1), np.linalg.norm(Vs, axis=1)
    assert np.std(r1) < 0.5 * np.std(r0)
    assert abs(np.mean(r1) - 1.0) < 0.005
    assert np.array_equal(taubin_smooth(Vn, F, 0), Vn)


def test_the_shape_analysis_surface_is_a_denoised_copy_of_the_proxy():
    V, F, _, _ = load_body("dev03_f_avg_A")
    prep = prepare(V, F)
    S = prep.proxy_V_smooth
    assert S.shape == prep.proxy_V.shape
    d = np.linalg.norm(S - prep.proxy_V, axis=1)
    assert 0 < np.median(d) < 0.002  # moves by under 2 mm on a clean body


def test_clustering_a_noisy_dense_sphere_keeps_its_surface_closed():
    """A unit sphere of 41K vertices with vertex noise of 0.7 of its edge length,
    clustered to 3000 vertices: with the cells assigned on the raw positions the
    scattered vertices near cell borders become clusters of their own and tear the
    surface (over 1000 boundary edges); assigned on the smoothed copy the result is
    nearly closed and nearer the sphere (the positions are still the raw means)."""
    import trimesh

    from core.prepare import cluster_decimate

    m = trimesh.creation.icosphere(subdivisions=6)
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    edge = float(np.linalg.norm(V[F[:, 0]] - V[F[:, 1]], axis=1).mean())
    W = V + np.random.default_rng(0).normal(0.0, 0.7 * edge, V.shape)
    out = {}
    for smoothing in (0, 2):
        v, f = cluster_decimate(W, F, 3000, smoothing)
        E = np.sort(np.vstack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        _, count = np.unique(E, axis=0, return_counts=True)
        out[smoothing] = (int((count == 1).sum()), float(np.std(np.linalg.norm(v, axis=1))), len(v))
    assert out[0][0] > 1000 and out[2][0] < 0.05 * len(F) / 10, out
    assert out[2][0] < out[0][0] / 5 and out[2][1] < out[0][1], out
    assert abs(out[2][2] - 3000) < 300, out


def test_surface_roughness_separates_a_smooth_dense_mesh_from_a_noisy_one():
    """A finely tessellated sphere is smooth at its vertex spacing (the offset from the
    neighbours' mean is only the curvature sag); with vertex noise of half an edge it is
    rough, above the threshold at which the clustering assigns its cells on a smoothed
    copy.  Measured on every 20th vertex the figure is the same to 0.01."""
    import trimesh

    from core.prepare import PrepareParams, surface_roughness

    m = trimesh.creation.icosphere(subdivisions=6)
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    edge = float(np.linalg.norm(V[F[:, 0]] - V[F[:, 1]], axis=1).mean())
    clean = surface_roughness(V, F)
    W = V + np.random.default_rng(1).normal(0.0, 0.5 * edge, V.shape)
    noisy = surface_roughness(W, F)
    assert clean < 0.02 < PrepareParams().cluster_noise_ratio < noisy, (clean, noisy)
    assert abs(surface_roughness(W, F, sample=len(V) // 20) - noisy) < 0.01


def test_orient_faces_rewinds_flipped_triangles_outward_on_a_large_mesh():
    """Randomly flipped triangles of a 1.3M-face sphere and of a second, inside-out
    sphere: every face ends outward (normal along the position), in seconds (the tree
    parity lookup once took minutes at this size)."""
    import time

    from core.prepare import orient_faces
    from shapes import icosphere

    V, F = icosphere(subdiv=8)
    V2, F2 = icosphere(subdiv=3)
    V = np.vstack([V, V2 * 0.3 + 3.0])
    F = np.vstack([F, F2[:, ::-1] + len(V) - len(V2)])  # second shell inside out
    rng = np.random.default_rng(0)
    flip = rng.random(len(F)) < 0.1
    Fb = F.copy()
    Fb[flip] = Fb[flip][:, ::-1]
    t = time.perf_counter()
    Fo, n_flipped = orient_faces(V, Fb)
    dt = time.perf_counter() - t
    n = np.cross(V[Fo[:, 1]] - V[Fo[:, 0]], V[Fo[:, 2]] - V[Fo[:, 0]])
    c = V[Fo].mean(1) - np.where(np.arange(len(Fo))[:, None] < len(F) - len(F2), 0.0, 3.0)
    assert (np.einsum("ij,ij->i", n, c) > 0).all()
    m1 = len(F) - len(F2)
    expected = int(flip[:m1].sum()) + len(F2) - int(flip[m1:].sum())
    assert n_flipped == min(expected, len(F) - expected)
    assert ((Fo != Fb).any(1)).sum() == expected
    assert dt < 20.0, dt
