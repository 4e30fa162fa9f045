"""Analytic triangle meshes for tests: ``V (n, 3) float64``, ``F (m, 3) int64``.

Every function returns ``(V, F)`` with faces oriented so that their normals
(right-hand rule) point "outwards" as documented (out of a solid, +z for
height fields).  All shapes are deterministic.  ``nearest_vertex`` picks the
test vertex closest to a point.
"""
import numpy as np


def nearest_vertex(V, p):
    """Index of the vertex of ``V (n, 3)`` closest to point ``p (3,)``."""
    return int(np.argmin(np.linalg.norm(np.asarray(V) - np.asarray(p, float), axis=1)))


def grid(nx, ny, x0=-1.0, x1=1.0, y0=-1.0, y1=1.0):
    """Triangulated rectangle in the z = 0 plane, normals +z.

    ``nx * ny`` vertices; each cell is split along alternating diagonals so the
    mesh has no preferred direction.
    """
    x = np.linspace(x0, x1, nx)
    y = np.linspace(y0, y1, ny)
    X, Y = np.meshgrid(x, y, indexing="ij")
    V = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), indexing="ij")
    i, j = i.ravel(), j.ravel()
    a, b, c, d = i * ny + j, (i + 1) * ny + j, (i + 1) * ny + j + 1, i * ny + j + 1
    flip = (i + j) % 2 == 1
    F1 = np.where(flip[:, None], np.stack([a, b, d], 1), np.stack([a, b, c], 1))
    F2 = np.where(flip[:, None], np.stack([b, c, d], 1), np.stack([a, c, d], 1))
    return V, np.concatenate([F1, F2]).astype(np.int64)


def plane(n=61, half=1.0):
    """Flat square ``[-half, half]^2`` at z = 0 with ``n x n`` vertices, normals +z."""
    return grid(n, n, -half, half, -half, half)


def height_field(fn, n=61, half=1.0):
    """Surface ``z = fn(x, y)`` over ``[-half, half]^2``, normals towards +z."""
    V, F = grid(n, n, -half, half, -half, half)
    V[:, 2] = fn(V[:, 0], V[:, 1])
    return V, F


def saddle(n=81, half=1.0, k=1.0):
    """Saddle ``z = k (x^2 - y^2) / 2`` (principal curvatures +k, -k at the origin)."""
    return height_field(lambda x, y: 0.5 * k * (x * x - y * y), n, half)


def icosphere(subdiv=4, rho=1.0):
    """Sphere of radius ``rho`` from a subdivided icosahedron, normals outwards.

    ``10 * 4**subdiv + 2`` vertices; a vertex sits at the north pole (0, 0, rho).
    """
    t = (1.0 + 5 ** 0.5) / 2.0
    V = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
                  [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], float)
    F = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9],
                  [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2],
                  [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10],
                  [8, 6, 7], [9, 8, 1]], np.int64)
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    for _ in range(subdiv):
        e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
        uniq, inv = np.unique(e, axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        mid = V[uniq[:, 0]] + V[uniq[:, 1]]
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        m = len(F)
        ab, bc, ca = (inv[:m] + len(V), inv[m:2 * m] + len(V), inv[2 * m:] + len(V))
        V = np.concatenate([V, mid])
        F = np.concatenate([np.stack([F[:, 0], ab, ca], 1), np.stack([ab, F[:, 1], bc], 1),
                            np.stack([ca, bc, F[:, 2]], 1), np.stack([ab, bc, ca], 1)])
    # rotate so that vertex 0 (on the icosahedron) is the north pole
    R = _rotation_to_z(V[0])
    return rho * V @ R.T, F


def _rotation_to_z(a):
    """Rotation matrix taking unit vector ``a`` to +z (Rodrigues)."""
    a = a / np.linalg.norm(a)
    z = np.array([0.0, 0.0, 1.0])
    v, c = np.cross(a, z), float(a @ z)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + K + K @ K / (1.0 + c)


def bowl(subdiv=4, rho=1.0, max_polar_deg=80.0):
    """Inside of a spherical bowl: the cap of a sphere of radius ``rho`` around its
    south pole, normals pointing into the bowl (towards the sphere's centre).

    The bottom vertex is (0, 0, -rho); the surface is concave there.
    """
    V, F = icosphere(subdiv, rho)
    V = -V  # north pole vertex -> south pole
    keep = np.all(V[F][:, :, 2] < -rho * np.cos(np.radians(max_polar_deg)), axis=1)
    F = F[keep]  # a point reflection keeps the winding, so normals now point inwards
    used = np.unique(F)
    remap = np.full(len(V), -1)
    remap[used] = np.arange(used.size)
    return V[used], remap[F]


def _tube(radius_fn, z0, z1, n_around, n_along, apex=False):
    """Surface of revolution about +z with radius ``radius_fn(z)``, normals outwards,
    open at both ends (or closed with a single apex vertex at ``z0`` if ``apex``)."""
    zs = np.linspace(z0, z1, n_along)
    th = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    rings = []
    for i, z in enumerate(zs):
        rr = radius_fn(z)
        off = 0.5 * (2 * np.pi / n_around) * (i % 2)  # staggered rings: near-equilateral
        rings.append(np.stack([rr * np.cos(th + off), rr * np.sin(th + off), np.full(n_around, z)], 1))
    V = np.concatenate(rings)
    F = []
    j = np.arange(n_around)
    jn = (j + 1) % n_around
    for i in range(n_along - 1):
        a, b = i * n_around + j, (i + 1) * n_around + j
        if i % 2 == 0:  # ring i+1 is rotated forwards
            F += [np.stack([a, a - j + jn, b], 1), np.stack([a - j + jn, b - j + jn, b], 1)]
        else:
            F += [np.stack([a, b - j + jn, b], 1), np.stack([a, a - j + jn, b - j + jn], 1)]
    F = np.concatenate(F)
    if apex:
        # replace ring 0 by one apex vertex
        F = F - n_around
        V = np.concatenate([[[0.0, 0.0, z0]], V[n_around:]])
        F = F + 1
        F[F < 1] = 0
        F = F[~((F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0]))]
    return V, F.astype(np.int64)


def cylinder(rho=1.0, length=12.0, n_around=64, n_along=None):
    """Open cylinder of radius ``rho`` about the z axis, z in [-length/2, length/2],
    normals outwards.  Ring spacing ~ edge length around by default."""
    if n_along is None:
        n_along = int(round(length / (2 * np.pi * rho / n_around) * 1.15)) + 1
    return _tube(lambda z: rho, -length / 2, length / 2, n_around, n_along)


def frustum(r0=0.5, r1=2.5, length=8.0, n_around=96, n_along=None):
    """Open cone frustum about z: radius ``r0`` at z = -length/2 to ``r1`` at +length/2."""
    if n_along is None:
        n_along = int(round(length / (2 * np.pi * max(r0, r1) / n_around) * 0.7)) + 1
    return _tube(lambda z: r0 + (r1 - r0) * (z / length + 0.5), -length / 2, length / 2,
                 n_around, n_along)


def cone(alpha_deg=20.0, height=3.0, n_around=96, n_along=120):
    """Cone with apex at the origin (one vertex, index 0), axis +z, half-angle
    ``alpha_deg``, slant rings up to ``z = height``; open base, normals outwards."""
    ta = np.tan(np.radians(alpha_deg))
    return _tube(lambda z: z * ta, 0.0, height, n_around, n_along, apex=True)


def sdf_mesh(sdf, lo, hi, h):
    """Zero level set of a signed-distance-like function (negative inside) by
    marching tetrahedra on a regular grid of step ``h`` over the box [lo, hi].

    Returns a watertight, consistently oriented mesh (normals outwards) when the
    surface stays inside the box.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    ns = np.ceil((hi - lo) / h).astype(int) + 1
    ax = [lo[d] + h * np.arange(ns[d]) + 1e-4 * h * (d + 1) for d in range(3)]
    G = np.stack(np.meshgrid(*ax, indexing="ij"), -1)
    S = sdf(G.reshape(-1, 3)).reshape(ns)
    idx = np.arange(S.size).reshape(ns)
    cube = [idx[:-1, :-1, :-1], idx[1:, :-1, :-1], idx[1:, 1:, :-1], idx[:-1, 1:, :-1],
            idx[:-1, :-1, 1:], idx[1:, :-1, 1:], idx[1:, 1:, 1:], idx[:-1, 1:, 1:]]
    cube = [c.ravel() for c in cube]
    tets = [(0, 5, 1, 6), (0, 1, 2, 6), (0, 2, 3, 6), (0, 3, 7, 6), (0, 7, 4, 6), (0, 4, 5, 6)]
    P, s = G.reshape(-1, 3), S.ravel()
    tris = []
    for t in tets:
        T = np.stack([cube[k] for k in t], 1)
        inside = s[T] < 0
        cnt = inside.sum(1)
        for case in (1, 2, 3):
            sel = T[cnt == case]
            ins = inside[cnt == case]
            if not len(sel):
                continue
            order = np.argsort(~ins, axis=1, kind="stable")  # inside corners first
            Q = np.take_along_axis(sel, order, 1)
            if case == 1:
                tris.append(np.stack([_ekey(Q[:, 0], Q[:, 1]), _ekey(Q[:, 0], Q[:, 2]),
                                      _ekey(Q[:, 0], Q[:, 3])], 1))
            elif case == 3:
                tris.append(np.stack([_ekey(Q[:, 3], Q[:, 0]), _ekey(Q[:, 3], Q[:, 1]),
                                      _ekey(Q[:, 3], Q[:, 2])], 1))
            else:
                a, b, c, d = (_ekey(Q[:, 0], Q[:, 2]), _ekey(Q[:, 0], Q[:, 3]),
                              _ekey(Q[:, 1], Q[:, 3]), _ekey(Q[:, 1], Q[:, 2]))
                tris += [np.stack([a, b, c], 1), np.stack([a, c, d], 1)]
    K = np.concatenate(tris)
    keys, F = np.unique(K.reshape(-1, 2), axis=0, return_inverse=True)
    F = F.reshape(-1, 3)
    sa, sb = s[keys[:, 0]], s[keys[:, 1]]
    w = sa / (sa - sb)
    V = P[keys[:, 0]] + w[:, None] * (P[keys[:, 1]] - P[keys[:, 0]])
    # orient every face along the sdf gradient (outwards)
    fn = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    c = V[F].mean(1)
    e = 1e-3 * h
    grad = np.stack([sdf(c + e * np.eye(3)[d]) - sdf(c - e * np.eye(3)[d]) for d in range(3)], 1)
    flip = np.einsum("ij,ij->i", fn, grad) < 0
    F[flip] = F[flip][:, ::-1]
    return V, F.astype(np.int64)


def _ekey(a, b):
    """Grid edge (a, b) as a sorted pair, shape (k, 2)."""
    return np.stack([np.minimum(a, b), np.maximum(a, b)], 1)


def capsule_sdf(p0, p1, radius):
    """Signed distance to a capsule (segment p0-p1 thickened by ``radius``)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    d = p1 - p0

    def f(X):
        t = np.clip((X - p0) @ d / (d @ d), 0.0, 1.0)
        return np.linalg.norm(X - (p0 + t[:, None] * d), axis=1) - radius
    return f


def y_tube(radius=0.5, arm=3.0, h=0.1):
    """Y-shaped branching tube: three capsules of ``radius`` from the origin along
    three directions 120 deg apart in the xy plane (union), closed, normals outwards."""
    dirs = [(np.cos(a), np.sin(a), 0.0) for a in np.radians([90.0, 210.0, 330.0])]
    caps = [capsule_sdf((0, 0, 0), arm * np.array(d), radius) for d in dirs]

    def sdf(X):
        return np.min(np.stack([c(X) for c in caps]), axis=0)
    m = arm + radius + 2 * h
    return sdf_mesh(sdf, (-m, -m, -radius - 2 * h), (m, m, radius + 2 * h), h)


def plane_with_hole(n=61, half=1.0, centre=(0.6, 0.0), hole_radius=0.25):
    """Flat square (normals +z) with the faces inside a disc removed (a hole whose
    border edges are used by one face only)."""
    V, F = plane(n, half)
    c = V[F].mean(1)[:, :2]
    F = F[np.linalg.norm(c - np.asarray(centre), axis=1) > hole_radius]
    return V, F


def two_shells(subdiv=3, rho=1.0, gap=0.2):
    """Two unit-ish spheres ``gap`` apart along x (two connected components)."""
    V, F = icosphere(subdiv, rho)
    V2 = V + np.array([2 * rho + gap, 0.0, 0.0])
    return np.concatenate([V, V2]), np.concatenate([F, F + len(V)])


def with_degenerate_faces(V, F):
    """Copy of the mesh with degenerate faces appended: repeated corners
    (a, a, b), (a, a, a), a zero-area face over coincident positions, and one
    non-manifold fin (a third face on an existing edge)."""
    V = np.asarray(V, float)
    F = np.asarray(F, np.int64)
    a, b, c = F[0]
    extra_v = np.array([V[a], V[a] + 0.5 * (V[b] - V[a])])  # duplicate of a, midpoint of ab
    k = len(V)
    V2 = np.concatenate([V, extra_v])
    extra_f = np.array([[a, a, b], [c, c, c], [a, k, b], [a, k + 1, b], [b, a, k]], np.int64)
    return V2, np.concatenate([F, extra_f])
