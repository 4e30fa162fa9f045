"""Programmatic scan defects for robustness tests (fixed seeds, deterministic).

Each function takes ``V (n,3), F (m,3)`` in metres and returns a new ``(V, F)``.
The first ``n`` vertices keep their positions' identity (same index, perhaps
moved by noise) so ground-truth parts still apply to them.
"""
import numpy as np

from core.mesh import vertex_normals


def normal_noise(V, F, sigma=0.002, seed=0):
    """Gaussian displacement along the normals (scanner noise)."""
    rng = np.random.RandomState(seed)
    N = vertex_normals(V, F)
    return V + N * rng.normal(scale=sigma, size=(len(V), 1)), F


def punch_holes(V, F, centres, radius=0.03):
    """Delete the faces within ``radius`` of each centre (unseen regions)."""
    C = V[F].mean(axis=1)
    keep = np.ones(len(F), bool)
    for c in centres:
        keep &= np.linalg.norm(C - np.asarray(c), axis=1) > radius
    return V, F[keep]


def add_debris(V, F, count=5, seed=0, size=0.02):
    """Small floating tetrahedra around the body (dust, a scanner's stray points)."""
    rng = np.random.RandomState(seed)
    lo, hi = V.min(axis=0), V.max(axis=0)
    Vs, Fs = [V], [F]
    n = len(V)
    tet = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float) * size
    tf = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    for _ in range(count):
        c = lo + rng.rand(3) * (hi - lo) + [0.4 * (hi - lo)[0], 0, 0]
        Vs.append(tet + c)
        Fs.append(tf + n)
        n += 4
    return np.vstack(Vs), np.vstack(Fs)


def add_floor(V, F, size=0.6, cells=6):
    """A square floor fragment just below the soles."""
    y = V[:, 1].min() - 0.005
    cx, cz = V[:, 0].mean(), V[:, 2].mean()
    g = np.linspace(-size / 2, size / 2, cells + 1)
    X, Z = np.meshgrid(g + cx, g + cz)
    P = np.stack([X.ravel(), np.full(X.size, y), Z.ravel()], axis=1)
    idx = np.arange(P.shape[0]).reshape(cells + 1, cells + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    Ff = np.concatenate([np.stack([a, c, b], 1), np.stack([a, d, c], 1)]) + len(V)
    return np.vstack([V, P]), np.vstack([F, Ff])


def flip_faces(V, F, fraction=0.05, seed=0):
    """Reverse the winding of a fraction of the faces."""
    rng = np.random.RandomState(seed)
    F = F.copy()
    sel = rng.rand(len(F)) < fraction
    F[sel] = F[sel][:, ::-1]
    return V, F


def duplicate_vertices(V, F, fraction=0.05, seed=0):
    """Split a fraction of the faces off onto duplicated vertices (unwelded seams)."""
    rng = np.random.RandomState(seed)
    sel = np.flatnonzero(rng.rand(len(F)) < fraction)
    n = len(V)
    F = F.copy()
    newV = V[F[sel].ravel()]
    F[sel] = n + np.arange(len(sel) * 3).reshape(-1, 3)
    return np.vstack([V, newV]), F


def scan_like(V, F, seed=0):
    """All of the above at moderate strength."""
    V, F = normal_noise(V, F, 0.0015, seed)
    top = V[np.argmax(V[:, 1])]
    soles = V[V[:, 1] < V[:, 1].min() + 0.01]
    V, F = punch_holes(V, F, [top, soles[np.argmax(soles[:, 0])], soles[np.argmin(soles[:, 0])]], 0.03)
    V, F = flip_faces(V, F, 0.03, seed)
    V, F = duplicate_vertices(V, F, 0.02, seed)
    V, F = add_debris(V, F, 6, seed)
    V, F = add_floor(V, F)
    return V, F
