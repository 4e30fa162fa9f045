"""A corpus of bad inputs: each gets one clear error (or a correct rig with warnings).

Through the command line (``scripts/extract.py``'s ``core.cli.extract_main``, in-process): exit code 2, one
message on stderr naming the failed check, no traceback, no half-written output.
"""
import os

import numpy as np
import pytest
import trimesh

from bodies import body_path, load_body
from core.cli import extract_main


def _run(tmp_path, mesh_path, capsys):
    out = tmp_path / "out.json"
    labels = tmp_path / "labels.npy"
    rc = extract_main([str(mesh_path), "-o", str(out), "--labels", str(labels), "-q"])
    err = capsys.readouterr().err
    return rc, err, out, labels


def _write(tmp_path, name, V, F):
    p = tmp_path / name
    trimesh.Trimesh(np.asarray(V, float), np.asarray(F, int), process=False).export(p)
    return p


def _capsule(p0, p1, r, sections=16, rings=24):
    """Closed capsule mesh between two points (tests' helper)."""
    m = trimesh.creation.capsule(height=float(np.linalg.norm(np.subtract(p1, p0))), radius=r,
                                 count=[sections, rings])
    # trimesh's capsule runs along z centred at the origin
    d = np.subtract(p1, p0) / np.linalg.norm(np.subtract(p1, p0))
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, d)
    c = z @ d
    if np.linalg.norm(v) < 1e-9:
        R = np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    else:
        vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
        R = np.eye(3) + vx + vx @ vx / (1 + c)
    V = np.asarray(m.vertices) @ R.T + (np.asarray(p0) + np.asarray(p1)) / 2
    return V, np.asarray(m.faces)


def _union(parts):
    Vs, Fs, off = [], [], 0
    for V, F in parts:
        Vs.append(V)
        Fs.append(F + off)
        off += len(V)
    return np.vstack(Vs), np.vstack(Fs)


def _sdf_union(*fs):
    return lambda X: np.min(np.stack([f(X) for f in fs]), axis=0)


def _box_sdf(centre, half):
    c, h = np.asarray(centre, float), np.asarray(half, float)

    def f(X):
        q = np.abs(X - c) - h
        return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)
    return f


def _quadruped():
    """One connected four-legged animal, 1.5 m long, 1.3 m tall."""
    from shapes import capsule_sdf, sdf_mesh

    parts = [capsule_sdf((-0.5, 0.8, 0), (0.5, 0.8, 0), 0.2)]
    parts += [capsule_sdf((x, 0.8, z), (x, 0.05, z), 0.06) for x in (-0.42, 0.42) for z in (-0.12, 0.12)]
    parts += [capsule_sdf((0.5, 0.8, 0), (0.75, 1.1, 0), 0.08), capsule_sdf((0.75, 1.12, 0), (0.98, 1.12, 0), 0.1),
              capsule_sdf((-0.55, 0.8, 0), (-0.85, 0.65, 0), 0.035)]
    return sdf_mesh(_sdf_union(*parts), (-0.95, -0.05, -0.3), (1.15, 1.3, 0.3), 0.025)


def _chair():
    """One connected chair, 1.0 m tall."""
    from shapes import capsule_sdf, sdf_mesh

    parts = [_box_sdf((0, 0.45, 0), (0.22, 0.03, 0.22)), _box_sdf((0, 0.74, -0.2), (0.22, 0.28, 0.03))]
    parts += [capsule_sdf((x, 0.45, z), (x, 0.02, z), 0.02) for x in (-0.19, 0.19) for z in (-0.19, 0.19)]
    return sdf_mesh(_sdf_union(*parts), (-0.3, -0.05, -0.3), (0.3, 1.05, 0.3), 0.015)


def _two_people():
    V, F, J, _ = load_body("dev03_f_avg_A")
    V2 = V + [1.2, 0, 0]
    return _union([(V, F), (V2, F)])


FILE_CASES = {
    "empty file": lambda d: (d / "empty.ply").write_bytes(b"") or d / "empty.ply",
    "garbage ply": lambda d: (d / "g.ply").write_bytes(os.urandom(5000)) or d / "g.ply",
    "garbage obj": lambda d: (d / "g.obj").write_bytes(bytes(range(256)) * 20) or d / "g.obj",
    "png renamed stl": lambda d: (d / "x.stl").write_bytes(b"\x89PNG\r\n\x1a\n" + os.urandom(300)) or d / "x.stl",
    "unknown extension": lambda d: (d / "body.xyz").write_text("0 0 0\n") or d / "body.xyz",
    "missing file": lambda d: d / "nothing_here.obj",
    "point cloud obj": lambda d: (d / "pc.obj").write_text(
        "".join(f"v {x} {y} {z}\n" for x, y, z in np.random.RandomState(0).rand(100, 3))) or d / "pc.obj",
    "face index out of range": lambda d: (d / "oor.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 99\n") or d / "oor.obj",
}


def _truncated(d):
    src = open(body_path("dev01_m_avg_A"), "rb").read()
    p = d / "trunc.ply"
    p.write_bytes(src[: len(src) // 3])
    return p


FILE_CASES["truncated ply"] = _truncated

ARRAY_CASES = {
    "one triangle": lambda: (np.eye(3), np.array([[0, 1, 2]])),
    "nan coordinates": lambda: (np.array([[0, 0, 0], [1, 0, 0], [0, np.nan, 0]]), np.array([[0, 1, 2]])),
    "infinite coordinates": lambda: (np.array([[0, 0, 0], [1, 0, 0], [0, np.inf, 0]]), np.array([[0, 1, 2]])),
    "coordinates of 1e9": lambda: (load_body("dev01_m_avg_A")[0] * 1e9, load_body("dev01_m_avg_A")[1]),
    "all faces degenerate": lambda: (np.random.RandomState(1).rand(30, 3), np.array([[i, i, i + 1] for i in range(28)])),
    "cube": lambda: (lambda m: (np.asarray(m.vertices) * 1.8, np.asarray(m.faces)))(
        trimesh.creation.box(extents=[1, 1, 1]).subdivide().subdivide().subdivide()),
    "sphere": lambda: (lambda m: (np.asarray(m.vertices) * 0.9, np.asarray(m.faces)))(
        trimesh.creation.icosphere(subdivisions=4)),
    "chair": _chair,
    "four-legged animal": _quadruped,
    "two people": _two_people,
}


@pytest.mark.parametrize("case", sorted(FILE_CASES))
def test_bad_files_give_one_clear_error(tmp_path, capsys, case):
    path = FILE_CASES[case](tmp_path)
    rc, err, out, labels = _run(tmp_path, path, capsys)
    assert rc == 2, err
    assert err.startswith("skelex: error: ") and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists() and not labels.exists()
    assert [f for f in os.listdir(tmp_path) if f.startswith(".skelex-")] == []


@pytest.mark.parametrize("case", sorted(ARRAY_CASES))
def test_bad_shapes_give_one_clear_error(tmp_path, capsys, case):
    V, F = ARRAY_CASES[case]()
    ext = ".obj" if case in ("nan coordinates", "infinite coordinates") else ".ply"
    p = tmp_path / ("m" + ext)
    if ext == ".obj":
        with open(p, "w") as fh:
            for v in V:
                fh.write("v %r %r %r\n" % tuple(float(x) for x in v))
            for f in F:
                fh.write("f %d %d %d\n" % tuple(int(i) + 1 for i in f))
    else:
        _write(tmp_path, "m" + ext, V, F)
    rc, err, out, labels = _run(tmp_path, p, capsys)
    assert rc == 2, f"{case}: expected a clear error, got rc={rc}"
    assert "not yet" not in err, err
    assert err.startswith("skelex: error: ") and "Traceback" not in err
    assert not out.exists()


def test_too_many_vertices_is_refused_before_work():
    from core.errors import SkelexError
    from core.prepare import validate_mesh

    V = np.zeros((5_000_001, 3), np.float32)
    F = np.zeros((1, 3), np.int64)
    with pytest.raises(SkelexError, match="decimate"):
        validate_mesh(V, F)
