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
