"""core/safe_io/: file kinds, references inside the folder, header checks, output paths."""
import json
import os

import numpy as np
import pytest

from core import safe_io
from core.errors import SkelexError
from core.mesh_io import load_mesh, write_json


def _tetra_ply(path):
    path.write_bytes(b"ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
                     b"property float z\nelement face 4\nproperty list uchar int vertex_indices\nend_header\n"
                     b"0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n")
    return path


def test_file_kinds_are_named(tmp_path):
    (tmp_path / "d.ply").mkdir()
    os.mkfifo(tmp_path / "f.ply")
    os.symlink("/dev/zero", tmp_path / "z.ply")
    os.symlink("b.ply", tmp_path / "a.ply")
    os.symlink("a.ply", tmp_path / "b.ply")
    os.symlink("gone.ply", tmp_path / "broken.ply")
    for name, text in {"d.ply": "is a directory", "f.ply": "is a FIFO", "z.ply": "is a device",
                       "a.ply": "symbolic link loop", "broken.ply": "broken symbolic link",
                       "missing.ply": "no such file"}.items():
        with pytest.raises(SkelexError, match=text):
            load_mesh(tmp_path / name)


def test_permission_denied_is_said(tmp_path, monkeypatch):
    p = _tetra_ply(tmp_path / "t.ply")
    monkeypatch.setattr(os, "access", lambda path, mode: False)
    with pytest.raises(SkelexError, match="permission denied"):
        load_mesh(p)


def test_links_only_inside_the_folder(tmp_path):
    inner, outer = tmp_path / "scans", tmp_path / "elsewhere"
    inner.mkdir()
    outer.mkdir()
    _tetra_ply(outer / "t.ply")
    (inner / "sub").mkdir()
    _tetra_ply(inner / "sub" / "t.ply")
    os.symlink(outer / "t.ply", inner / "out.ply")
    os.symlink("sub/t.ply", inner / "in.ply")
    with pytest.raises(SkelexError, match="leading outside its folder"):
        load_mesh(inner / "out.ply")
    V, F = load_mesh(inner / "in.ply")
    assert V.shape == (4, 3) and F.shape == (4, 3)


@pytest.mark.parametrize("uri, text", [
    ("../x.bin", r"\.\."), ("a/../../x.bin", r"\.\."), ("..%2Fx.bin", r"\.\."), ("%2e%2e/x.bin", r"\.\."),
    ("/etc/passwd", "absolute"), ("%2Fetc%2Fpasswd", "absolute"), ("file:///etc/passwd", "URL"),
    ("http://example.com/x.bin", "nothing is fetched"), ("C:/x.bin", "URL or a drive"),
    ("..\\x.bin", r"\.\."), ("x%00.bin", "NUL"),
])
def test_references_leading_out_are_refused(tmp_path, uri, text):
    with pytest.raises(SkelexError, match=text):
        safe_io.reference_path(uri, str(tmp_path), "buffer 0")


def test_references_inside_are_decoded(tmp_path):
    (tmp_path / "a b").mkdir()
    (tmp_path / "a b" / "x.bin").write_bytes(b"1234")
    assert safe_io.reference_path("a%20b/x.bin", str(tmp_path), "buffer 0") == str(tmp_path / "a b" / "x.bin")
    assert safe_io.reference_path("nothing.mtl", str(tmp_path), "mtl", missing_ok=True) is None
    with pytest.raises(SkelexError, match="no such file"):
        safe_io.reference_path("nothing.bin", str(tmp_path), "buffer 0")


def test_ascii_ply_with_fewer_faces_than_declared(tmp_path):
    p = _tetra_ply(tmp_path / "t.ply")
    data = p.read_bytes()
    p.write_bytes(data[: data.rindex(b"3 0 1 3")])
    with pytest.raises(SkelexError, match="truncated: the header declares 4 faces, the file holds 1"):
        load_mesh(p)


def test_binary_ply_counts_against_the_size(tmp_path):
    head = (b"ply\nformat binary_little_endian 1.0\nelement vertex %d\nproperty float x\nproperty float y\n"
            b"property float z\nelement face %d\nproperty list uchar int vertex_indices\nend_header\n")
    V = np.eye(3, dtype="<f4").tobytes() + np.zeros(3, "<f4").tobytes()
    F = b"".join(b"\x03" + np.array(f, "<i4").tobytes() for f in ([0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]))
    p = tmp_path / "b.ply"
    p.write_bytes(head % (4, 4) + V + F)
    assert load_mesh(p)[1].shape == (4, 3)
    p.write_bytes(head % (4, 10**8) + V + F)
    with pytest.raises(SkelexError, match="more than the"):
        load_mesh(p)
    p.write_bytes(head % (4, 6) + V + F)
    with pytest.raises(SkelexError, match="truncated"):
        load_mesh(p)


def test_gltf_instancing_is_counted_before_arrays():
    doc = {"asset": {"version": "2.0"}, "buffers": [{"byteLength": 48, "uri": "data:;base64," + "A" * 64}],
           "bufferViews": [{"buffer": 0, "byteLength": 48}],
           "accessors": [{"bufferView": 0, "componentType": 5126, "type": "VEC3", "count": 4}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
           "nodes": [{"mesh": 0}] * 800_000, "scenes": [{"nodes": list(range(800_000))}]}
    with pytest.raises(SkelexError, match="instancing"):
        safe_io.gltf_document(json.dumps(doc).encode(), "'x.gltf'", "/nonexistent", binary=False)
    doc["nodes"] = [{"mesh": 0, "children": [1]}, {"mesh": 0, "children": [0]}]
    doc["scenes"] = [{"nodes": [0]}]
    with pytest.raises(SkelexError, match="two parents|cycle|root"):
        safe_io.gltf_document(json.dumps(doc).encode(), "'x.gltf'", "/nonexistent", binary=False)


def test_outputs_never_inputs_nor_special_files(tmp_path):
    scan = _tetra_ply(tmp_path / "scan.ply")
    os.symlink(scan, tmp_path / "link.json")
    os.link(scan, tmp_path / "hard.json")
    (tmp_path / "dir.json").mkdir()
    cases = {"scan.ply": "is an input", "link.json": "is an input", "hard.json": "is an input",
             "dir.json": "is a directory", "scan.ply/x.json": "is a file, not a folder"}
    for name, text in cases.items():
        with pytest.raises(SkelexError, match=text):
            safe_io.check_outputs({"-o": str(tmp_path / name)}, [str(scan)])
    with pytest.raises(SkelexError, match="is a device"):
        safe_io.check_outputs({"-o": "/dev/null"})
    with pytest.raises(SkelexError, match="also the -o output"):
        safe_io.check_outputs({"-o": str(tmp_path / "a.json"), "--labels": str(tmp_path / "a.json")})
    os.symlink("a.json", tmp_path / "alias.json")
    with pytest.raises(SkelexError, match="also the -o output"):
        safe_io.check_outputs({"-o": str(tmp_path / "a.json"), "--labels": str(tmp_path / "alias.json")})
    assert scan.read_bytes().startswith(b"ply")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_folder_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(SkelexError, match="read-only"):
            safe_io.check_outputs({"-o": str(ro / "x.json")})
    finally:
        ro.chmod(0o755)


def test_a_link_is_written_through_to_its_target(tmp_path):
    target = tmp_path / "real.json"
    target.write_text("{}")
    os.symlink("real.json", tmp_path / "link.json")
    safe_io.check_outputs({"-o": str(tmp_path / "link.json")})
    write_json(tmp_path / "link.json", {"x": 1})
    assert os.path.islink(tmp_path / "link.json")
    assert json.load(open(target)) == {"x": 1}
    assert [f for f in os.listdir(tmp_path) if f.startswith(".skelex-")] == []
