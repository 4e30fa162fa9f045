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


def _outcome(path):
    try:
        V, F = load_mesh(path)
    except SkelexError as exc:
        return "error", str(exc)
    return "ok", (V.dtype.str, F.dtype.str, V.tobytes(), F.tobytes())


def _variants(folder):
    """Scans in the layouts the numpy reader takes and in the ones next to them it leaves to trimesh."""
    import struct

    from hostile import obj, ply_binary
    from numpy.lib.recfunctions import repack_fields

    V, F = _mesh()
    V = V * np.array([1.0, -1.0, 1.0]) + np.array([0.0, 1e-9, -0.0])  # (signs of zeros, tiny values)
    V[0] = (-0.0, 0.0, 3e-310)
    out = {}
    for endian in "<>":
        for vd in ("f4", "f8"):
            for idt in ("i4", "u4"):
                out[f"b{endian == '<'}_{vd}_{idt}.ply"] = ply_binary(V, F, endian=endian, vdtype=vd, idtype=idt)
    head = b"ply\nformat binary_little_endian 1.0\ncomment made by a scanner\nelement vertex %d\n" % len(V)
    rows = np.zeros(len(V), [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("nx", "<f4"), ("red", "u1"), ("u", "<f4")])
    for c in "xyz":
        rows[c] = V[:, "xyz".index(c)]
    fb = b"".join(struct.pack("<B3i", 3, *f) for f in F)
    for name, drop in (("props.ply", ("u",)), ("texcoord.ply", ())):
        keep = [n for n in rows.dtype.names if n not in drop]
        h = head + b"".join(b"property %s %s\n" % ({"u1": b"uchar"}.get(rows.dtype[n].str[1:], b"float"), n.encode())
                            for n in keep)
        out[name] = (h + b"element face %d\nproperty list uchar int vertex_indices\nend_header\n" % len(F)
                     + repack_fields(rows[keep]).tobytes() + fb)
    quads = b"ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\n" \
            b"property float z\nelement face 1\nproperty list uchar int vertex_index\nend_header\n" \
            + np.eye(4, 3, dtype="<f4").tobytes() + struct.pack("<B4i", 4, 0, 1, 2, 3)
    out["quad.ply"] = quads
    txt = obj(V, F).decode()
    out["plain.obj"] = txt
    out["crlf.obj"] = txt.replace("\n", "\r\n")
    out["comments.obj"] = "# a scan\n\n" + txt.replace("\nf ", "\n# face\nf ", 5) + "\n   \n"
    out["spaces.obj"] = txt.replace("\nv ", "\nv  ").replace("\nf ", "\nf \t").replace("\n", " \n") + "  "
    out["exp.obj"] = obj(V * 1e-7, F).decode()  # (1.2e-08 and the like)
    out["negative.obj"] = txt + "f -1 -2 -3\n"
    out["slashes.obj"] = txt.replace("\nf 1 ", "\nf 1/1 ", 1) + "vt 0 0\n"
    out["vt.obj"] = txt + "vt 0.5 0.5\n"
    out["group.obj"] = "o body\n" + txt
    out["four.obj"] = txt.replace("\nv ", "\nv 0 ", 1)
    out["quad.obj"] = txt + "f 1 2 3 4\n"
    out["big.obj"] = txt + "f 1 2 %d\n" % (len(V) + 5)
    out["unused.obj"] = txt + "v 9 9 9\n"
    out["late.obj"] = txt.replace("\nv ", "\nf 1 2 3\nv ", 1)
    paths = []
    for name, data in out.items():
        p = os.path.join(folder, name)
        with open(p, "wb") as fh:
            fh.write(data.encode() if isinstance(data, str) else data)
        paths.append(p)
    return paths


def test_numpy_reader_matches_trimesh(tmp_path, monkeypatch):
    """PLY and OBJ scans in the plain layouts are read with numpy (no trimesh import at
    start-up); every file of the hostile corpus, the dev bodies and layouts close to the
    plain ones reads to the same arrays (bits, dtypes) or the same error either way."""
    import glob

    from conftest import BODIES
    from hostile import build

    from core import mesh_io

    build(str(tmp_path / "h"))
    scans = sorted(glob.glob(str(tmp_path / "h" / "scans" / "*.ply")) + glob.glob(str(tmp_path / "h" / "scans" / "*.obj")))
    (tmp_path / "v").mkdir()
    scans += _variants(str(tmp_path / "v"))
    scans += sorted(glob.glob(os.path.join(BODIES, "dev0[1-4]*.*"))[:6])
    fast = [_outcome(p) for p in scans]
    taken = set()
    for p in scans:
        try:
            data, head = mesh_io.read_scan(p, header=True)
            if mesh_io.read_simple(data, os.path.splitext(p)[1], head) is not None:
                taken.add(os.path.basename(p))
        except SkelexError:
            pass
    monkeypatch.setattr(mesh_io, "read_simple", lambda data, ext, header=None: None)  # trimesh reads all
    for p, got in zip(scans, fast):
        assert got == _outcome(p), os.path.basename(p)
    assert len(taken) >= 20, sorted(taken)  # (the numpy reader took the plain ones...)
    assert {"plain.obj", "crlf.obj", "comments.obj", "spaces.obj", "exp.obj", "unused.obj", "late.obj",
            "props.ply", "bTrue_f8_u4.ply", "bFalse_f4_i4.ply"} <= taken
    assert not taken & {"texcoord.ply", "quad.ply", "negative.obj", "slashes.obj", "vt.obj", "group.obj",
                        "four.obj", "quad.obj", "big.obj"}  # (...and left the others to trimesh)
