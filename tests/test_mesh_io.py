"""Reading meshes (core/mesh_io.py): formats, vertex order, clear errors."""
import os

import numpy as np
import pytest
import trimesh

from core.errors import SkelexError
from core.mesh_io import load_mesh, write_json


def _mesh():
    m = trimesh.creation.icosphere(subdivisions=2)
    rng = np.random.RandomState(1)
    perm = rng.permutation(len(m.vertices))
    inv = np.argsort(perm)
    return np.asarray(m.vertices)[perm], inv[np.asarray(m.faces)]


@pytest.mark.parametrize("ext", [".obj", ".ply", ".stl", ".off", ".glb"])
def test_formats_keep_vertex_order(tmp_path, ext):
    V, F = _mesh()
    path = tmp_path / ("m" + ext)
    trimesh.Trimesh(V, F, process=False).export(path)
    V2, F2 = load_mesh(path)
    if ext == ".stl":  # STL stores triangles only: compare the surface
        assert len(F2) == len(F)
        assert np.allclose(np.sort(V2[F2].reshape(-1, 3), axis=0), np.sort(V[F].reshape(-1, 3), axis=0), atol=1e-5)
    else:
        assert V2.shape == V.shape and np.allclose(V2, V, atol=1e-5)
        assert np.array_equal(F2, F)


def test_empty_garbage_unknown_and_pointcloud(tmp_path):
    (tmp_path / "e.ply").write_bytes(b"")
    with pytest.raises(SkelexError, match="empty"):
        load_mesh(tmp_path / "e.ply")
    (tmp_path / "g.obj").write_bytes(os.urandom(3000))
    with pytest.raises(SkelexError):
        load_mesh(tmp_path / "g.obj")
    (tmp_path / "m.xyz").write_text("1 2 3\n")
    with pytest.raises(SkelexError, match="unsupported"):
        load_mesh(tmp_path / "m.xyz")
    (tmp_path / "p.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    with pytest.raises(SkelexError, match="no faces|point cloud|no triangle"):
        load_mesh(tmp_path / "p.obj")
    with pytest.raises(SkelexError, match="no such file"):
        load_mesh(tmp_path / "missing.ply")


def test_atomic_json(tmp_path):
    p = tmp_path / "a" / "s.json"
    write_json(p, {"x": 1})
    assert p.read_text().strip().startswith("{")
    assert [f for f in os.listdir(p.parent) if f.startswith(".skelex-")] == []
