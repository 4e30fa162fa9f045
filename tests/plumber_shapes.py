"""Analytic fixtures for the Plumber and annotation tests (closed, outward-oriented meshes)."""
import functools

import numpy as np

from shapes import capsule_sdf, sdf_mesh


def _union(*sdfs):
    return lambda X: np.min(np.stack([f(X) for f in sdfs]), axis=0)


def capsule_body(h=0.02):
    """A stick "human" 1.8 m tall in the canonical frame (+Y up, +X its left):
    trunk capsule, neck + head, two arms hanging at 45 deg, two legs."""
    trunk = capsule_sdf((0, 0.95, 0), (0, 1.35, 0), 0.16)
    neck = capsule_sdf((0, 1.45, 0), (0, 1.58, 0), 0.05)
    head = capsule_sdf((0, 1.66, 0), (0, 1.70, 0), 0.10)
    arms = [capsule_sdf((s * 0.20, 1.42, 0), (s * 0.62, 1.00, 0), 0.045) for s in (1, -1)]
    legs = [capsule_sdf((s * 0.09, 0.85, 0), (s * 0.12, 0.08, 0), 0.065) for s in (1, -1)]
    V, F = sdf_mesh(_union(trunk, neck, head, *arms, *legs), (-0.75, -0.02, -0.2), (0.75, 1.84, 0.2), h)
    return V, F


@functools.lru_cache(maxsize=1)
def capsule_body_tailored():
    """``capsule_body()`` and its Tailor result at the default radii, computed once per
    test session (shared by the Plumber and annotation tests; do not modify)."""
    from core.tailor import tailor
    V, F = capsule_body()
    return V, F, tailor(V, F)


def y_branch(h=0.02):
    """Three capsules of radius 0.06 and length 0.6 m from a common blob of radius 0.14."""
    dirs = [(np.cos(a), np.sin(a), 0.0) for a in np.radians([90.0, 210.0, 330.0])]
    caps = [capsule_sdf((0, 0, 0), 0.6 * np.array(d), 0.06) for d in dirs]
    ball = lambda X: np.linalg.norm(X, axis=1) - 0.14
    return sdf_mesh(_union(ball, *caps), (-0.7, -0.7, -0.2), (0.7, 0.7, 0.2), h)


def torus(R=0.4, rho=0.06, h=0.015):
    """Torus in the xz plane (a closed tube, no blob)."""
    def sdf(X):
        q = np.sqrt(X[:, 0] ** 2 + X[:, 2] ** 2) - R
        return np.sqrt(q ** 2 + X[:, 1] ** 2) - rho
    m = R + rho + 2 * h
    return sdf_mesh(sdf, (-m, -rho - 2 * h, -m), (m, rho + 2 * h, m), h)
