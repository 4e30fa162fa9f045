"""A corpus of hostile and broken scan files, generated at test time (``build(root)``).

Each case is a file (or a FIFO, a link, a directory) in ``root/scans`` and the
class of attack or damage it stands for: huge declared counts, truncation,
wrong counts, bad indices, NaN / inf / 1e300 coordinates, references leading
out of the scan's folder (``..``, absolute, percent-encoded, ``file:``,
network, devices, FIFOs, links out, link loops), directories, empty files,
instancing bombs, node cycles, degenerate faces.  Files that must read
correctly are marked ``ok`` (the sample body in another format or layout).

``root/outside`` holds files a hostile scan points at; they carry
:data:`SECRET`, which must never appear in any output.

    python tests/hostile.py DIR      # writes the corpus and prints it by class
"""
import base64
import json
import os
import struct
import sys
import uuid
from dataclasses import dataclass

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SAMPLE = os.path.join(ROOT, "samples", "sample_body.ply")

#: planted in every file outside the scans' folder; never allowed in an output
SECRET = ("SKELEX-SECRET-" + uuid.UUID(int=0x5EC12E7).hex).encode()


@dataclass
class Case:
    name: str     # file name in scans/
    cls: str      # class of the case (the issue's)
    fmt: str      # format
    expect: str   # "error" (exit 2, one line) or "ok" (a correct result)
    note: str = ""


# ----------------------------------------------------------------------------- writers

def _tetra():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return V, F


def _sample():
    if ROOT not in sys.path:  # (run as ``python tests/hostile.py DIR``)
        sys.path.insert(0, ROOT)
    from core.mesh_io import load_mesh

    return load_mesh(SAMPLE)


def ply_ascii(V, F, nv=None, nf=None, rows_v=None, rows_f=None):
    nv = len(V) if nv is None else nv
    nf = len(F) if nf is None else nf
    head = (f"ply\nformat ascii 1.0\nelement vertex {nv}\nproperty float x\nproperty float y\nproperty float z\n"
            f"element face {nf}\nproperty list uchar int vertex_indices\nend_header\n")
    vs = rows_v if rows_v is not None else [f"{x!r} {y!r} {z!r}" for x, y, z in np.asarray(V, float).tolist()]
    fs = rows_f if rows_f is not None else [f"3 {a} {b} {c}" for a, b, c in np.asarray(F).tolist()]
    return (head + "\n".join(vs + fs) + "\n").encode()


def ply_binary(V, F, nv=None, nf=None, endian="<", vdtype="f4", idtype="i4", counts=None, tail=b""):
    nv = len(V) if nv is None else nv
    nf = len(F) if nf is None else nf
    fmt = "binary_little_endian" if endian == "<" else "binary_big_endian"
    it = {"i4": "int", "u4": "uint"}[idtype]
    vt = {"f4": "float", "f8": "double"}[vdtype]
    head = (f"ply\nformat {fmt} 1.0\nelement vertex {nv}\nproperty {vt} x\nproperty {vt} y\nproperty {vt} z\n"
            f"element face {nf}\nproperty list uchar {it} vertex_indices\nend_header\n").encode()
    vb = np.asarray(V, endian + vdtype).tobytes()
    F = np.asarray(F)
    rows = np.zeros(len(F), [("n", "u1"), ("i", endian + idtype, (3,))])
    rows["n"] = 3 if counts is None else counts
    rows["i"] = F
    return head + vb + rows.tobytes() + tail


def obj(V, F, extra_head="", face_rows=None, vrows=None):
    vs = vrows if vrows is not None else [f"v {x!r} {y!r} {z!r}" for x, y, z in np.asarray(V, float).tolist()]
    fs = face_rows if face_rows is not None else [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(F).tolist()]
    return (extra_head + "\n".join(vs + fs) + "\n").encode()


def stl_binary(V, F, count=None, cut=None):
    T = np.asarray(V, "<f4")[np.asarray(F)]
    rec = np.zeros(len(F), [("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = T
    data = b"binary STL by tests/hostile.py".ljust(80, b" ") + struct.pack("<I", len(F) if count is None else count)
    data += rec.tobytes()
    return data[:cut] if cut else data


def stl_ascii(V, F, values=None, cut=None):
    out = ["solid hostile"]
    for k, (a, b, c) in enumerate(np.asarray(F).tolist()):
        out.append("  facet normal 0 0 0\n    outer loop")
        for i in (a, b, c):
            x, y, z = np.asarray(V, float)[i].tolist()
            s = (values(k, i) if values else None) or f"{x!r} {y!r} {z!r}"
            out.append(f"      vertex {s}")
        out.append("    endloop\n  endfacet")
    out.append("endsolid hostile")
    text = "\n".join(out) + "\n"
    return (text[:cut] if cut else text).encode()


def off(V, F, nv=None, nf=None, vrows=None, frows=None, extra=""):
    nv = len(V) if nv is None else nv
    nf = len(F) if nf is None else nf
    vs = vrows if vrows is not None else [f"{x!r} {y!r} {z!r}" for x, y, z in np.asarray(V, float).tolist()]
    fs = frows if frows is not None else [f"3 {a} {b} {c}" for a, b, c in np.asarray(F).tolist()]
    return (f"OFF\n{nv} {nf} 0\n" + "\n".join(vs + fs) + "\n" + extra).encode()


def gltf_parts(V, F, n_nodes=1, children=None, roots=None, matrix=None, images=None, index_shift=0,
               accessor_count=None, view_len=None, buffer_len=None):
    """A glTF document (dict) and its binary buffer for one mesh placed by ``n_nodes`` nodes."""
    pos = np.asarray(V, "<f4")
    idx = np.asarray(F, "<u4").ravel() + index_shift
    ib, pb = idx.tobytes(), pos.tobytes()
    pad = (-len(ib)) % 4
    blob = ib + b"\0" * pad + pb
    doc = {
        "asset": {"version": "2.0", "generator": "tests/hostile.py"},
        "scene": 0,
        "buffers": [{"byteLength": len(blob) if buffer_len is None else buffer_len}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(ib)},
                        {"buffer": 0, "byteOffset": len(ib) + pad,
                         "byteLength": len(pb) if view_len is None else view_len}],
        "accessors": [
            {"bufferView": 0, "componentType": 5125, "type": "SCALAR", "count": len(idx)},
            {"bufferView": 1, "componentType": 5126, "type": "VEC3",
             "count": len(pos) if accessor_count is None else accessor_count,
             "min": pos.min(axis=0).tolist(), "max": pos.max(axis=0).tolist()},
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 1}, "indices": 0, "mode": 4}]}],
        "nodes": [{"mesh": 0} for _ in range(n_nodes)],
        "scenes": [{"nodes": list(range(n_nodes)) if roots is None else roots}],
    }
    if children:
        for i, ch in children.items():
            doc["nodes"][i]["children"] = ch
    if matrix is not None:
        doc["nodes"][0]["matrix"] = matrix
    if images:
        doc["images"] = [{"uri": u} for u in images]
        doc["textures"] = [{"source": i} for i in range(len(images))]
        doc["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]
        doc["meshes"][0]["primitives"][0]["material"] = 0
    return doc, blob


def gltf_file(doc, blob, folder, name, uri=None):
    """Write ``name`` (.gltf) with its buffer as ``uri`` (written inside ``folder`` when relative)."""
    doc = json.loads(json.dumps(doc))
    if uri is None:
        doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
    else:
        doc["buffers"][0]["uri"] = uri
    with open(os.path.join(folder, name), "w") as fh:
        json.dump(doc, fh)


def glb(doc, blob, external=None):
    doc = json.loads(json.dumps(doc))
    if external is not None:
        doc["buffers"][0]["uri"] = external
        blob = b""
    js = json.dumps(doc).encode()
    js += b" " * ((-len(js)) % 4)
    blob += b"\0" * ((-len(blob)) % 4)
    chunks = struct.pack("<II", len(js), 0x4E4F534A) + js
    if blob:
        chunks += struct.pack("<II", len(blob), 0x004E4942) + blob
    return b"glTF" + struct.pack("<II", 2, 12 + len(chunks)) + chunks


def fbx(records, version=7400):
    """A binary FBX file of ``records``: ``(name, [(type, payload bytes)], [children])``."""
    head = struct.Struct("<QQQB" if version >= 7500 else "<IIIB")
    sentinel = b"\0" * (25 if version >= 7500 else 13)

    def rec(r, start):
        name, props, children = r
        body = b"".join(bytes([ord(t)]) + payload for t, payload in props)
        pos = start + head.size + len(name) + len(body)
        kids = b""
        for c in children:
            b = rec(c, pos)
            kids += b
            pos += len(b)
        if children:
            kids += sentinel
        end = start + head.size + len(name) + len(body) + len(kids)
        return head.pack(end, len(props), len(body), len(name)) + name.encode() + body + kids

    out = b"Kaydara FBX Binary  \x00\x1a\x00" + struct.pack("<I", version)
    for r in records:
        out += rec(r, len(out))
    return out + sentinel + b"\0" * 16


def fbx_string(text):
    b = text.encode()
    return struct.pack("<I", len(b)) + b


def fbx_array(kind, values=None, length=None, compressed=None):
    import zlib

    arr = np.asarray(values if values is not None else [], {"d": "<f8", "i": "<i4"}[kind])
    raw = arr.tobytes()
    if compressed is not None:
        raw = compressed
        enc = 1
    else:
        enc = 0
    n = len(arr) if length is None else length
    return struct.pack("<III", n, enc, len(raw)) + raw if compressed is None else \
        struct.pack("<III", n, 1, len(zlib.compress(raw))) + zlib.compress(raw)


# ----------------------------------------------------------------------------- the corpus

class _Corpus:
    """The folders, meshes and cases of a corpus being written (see :func:`build`)."""

    def __init__(self, root):
        self.scans, self.outside = os.path.join(root, "scans"), os.path.join(root, "outside")
        os.makedirs(self.scans)
        os.makedirs(self.outside)
        self.cases = []
        self.sec = os.path.join(self.outside, "secret.bin")
        self.tV, self.tF = _tetra()
        self.V, self.F = _sample()

    def put(self, name, data, cls, fmt, expect="error", note=""):
        """Write ``data`` as ``scans/name`` and note its case."""
        with open(os.path.join(self.scans, name), "wb") as fh:
            fh.write(data)
        self.add(name, cls, fmt, expect, note)

    def add(self, name, cls, fmt, expect="error", note=""):
        """Note the case of ``scans/name`` (written already)."""
        self.cases.append(Case(name, cls, fmt, expect, note))


def _secrets(c):
    """The secret: a valid-looking float buffer, an "image", a material, a body."""
    secret_bin = (SECRET * 64)[: (len(SECRET) * 64) // 12 * 12]
    for n, data in {"secret.bin": secret_bin, "secret.png": b"\x89PNG\r\n\x1a\n" + SECRET * 8,
                    "secret.mtl": b"newmtl m\nKd 1 1 1\n# " + SECRET + b"\n",
                    "secret.txt": SECRET + b"\n"}.items():
        with open(os.path.join(c.outside, n), "wb") as fh:
            fh.write(data)


def _ply_ascii_cases(c):
    """The PLY, ASCII cases."""
    tV, tF, V, F = c.tV, c.tF, c.V, c.F
    c.put("ply_a_body.ply", ply_ascii(V, F), "correct file", "ply ascii", "ok")
    c.put("ply_a_truncated.ply", ply_ascii(V, F, nf=len(F), rows_f=[f"3 {a} {b} {c}" for a, b, c in F[:len(F) * 5 // 6].tolist()]),
        "truncation", "ply ascii", note="5/6 of the declared faces")
    c.put("ply_a_1e12_vertices.ply", ply_ascii(tV, tF, nv=10**12), "huge declared counts", "ply ascii")
    c.put("ply_a_1e8_faces.ply", ply_ascii(tV, tF, nf=10**8), "huge declared counts", "ply ascii")
    c.put("ply_a_fewer_declared.ply", ply_ascii(tV, tF, nf=2), "wrong counts", "ply ascii")
    c.put("ply_a_index_2p31.ply", ply_ascii(tV, tF, rows_f=["3 0 1 2147483647", "3 0 1 3", "3 0 3 2", "3 1 2 3"]),
        "bad indices", "ply ascii")
    c.put("ply_a_index_neg.ply", ply_ascii(tV, tF, rows_f=["3 0 1 -1", "3 0 1 3", "3 0 3 2", "3 1 2 3"]),
        "bad indices", "ply ascii")
    c.put("ply_a_nan.ply", ply_ascii(tV, tF, rows_v=["0 0 0", "1 0 nan", "0 1 0", "0 0 1"]), "NaN/inf/1e300", "ply ascii")
    c.put("ply_a_inf.ply", ply_ascii(tV, tF, rows_v=["0 0 0", "1 0 inf", "0 1 0", "0 0 1"]), "NaN/inf/1e300", "ply ascii")
    c.put("ply_a_1e300.ply", ply_ascii(tV, tF, rows_v=["0 0 0", "1e300 0 0", "0 1 0", "0 0 1"]), "NaN/inf/1e300",
        "ply ascii", note="float32 property: inf")
    c.put("ply_a_letters.ply", ply_ascii(tV, tF, rows_v=["0 0 0", "a b c", "0 1 0", "0 0 1"]), "inconsistent",
        "ply ascii")
    c.put("ply_a_short_rows.ply", ply_ascii(tV, tF, rows_v=["0 0", "1 0 0", "0 1 0", "0 0 1"]), "inconsistent",
        "ply ascii")
    c.put("ply_a_list_mismatch.ply", ply_ascii(tV, tF, rows_f=["3 0 1", "3 0 1 3", "3 0 3 2", "3 1 2 3"]),
        "truncation", "ply ascii")
    c.put("ply_no_end_header.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n" + b"0\n" * 100,
        "inconsistent", "ply ascii")
    c.put("ply_header_only.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        b"property float z\nend_header\n", "truncation", "ply ascii")


def _ply_binary_cases(c):
    """The PLY, binary cases."""
    tV, tF, V, F = c.tV, c.tF, c.V, c.F
    c.put("ply_b_1e12_vertices.ply", ply_binary(tV, tF, nv=10**12), "huge declared counts", "ply binary",
        note="Blender's importer: SIGABRT (stoi)")
    big = ply_binary(V, F)
    c.put("ply_b_1e8_faces.ply", ply_binary(V, F[:30000], nf=10**8), "huge declared counts", "ply binary",
        note="Blender's importer: 4.9 GB, SIGSEGV")
    c.put("ply_b_2e9_faces.ply", ply_binary(tV, tF, nf=2**31 + 5), "huge declared counts", "ply binary")
    c.put("ply_b_truncated.ply", big[: len(big) // 3], "truncation", "ply binary")
    c.put("ply_b_trailing_bytes.ply", big + b"\0" * 13, "wrong counts", "ply binary")
    c.put("ply_b_index_2p31m1.ply", ply_binary(tV, [[0, 1, 2**31 - 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]),
        "bad indices", "ply binary", note="Blender drops the face")
    c.put("ply_b_index_neg1.ply", ply_binary(tV, [[0, 1, -1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]), "bad indices",
        "ply binary")
    c.put("ply_b_index_uint_huge.ply", ply_binary(tV, [[0, 1, 4000000000], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
                                                idtype="u4"), "bad indices", "ply binary")
    Vn = tV.copy()
    Vn[1, 0] = np.nan
    c.put("ply_b_nan.ply", ply_binary(Vn, tF), "NaN/inf/1e300", "ply binary")
    Vi = tV.copy()
    Vi[2, 1] = np.inf
    c.put("ply_b_inf.ply", ply_binary(Vi, tF), "NaN/inf/1e300", "ply binary")
    Vh = tV.copy()
    Vh[3, 2] = 1e300
    c.put("ply_b_1e300_double.ply", ply_binary(Vh, tF, vdtype="f8"), "NaN/inf/1e300", "ply binary")
    c.put("ply_b_mixed_lists.ply", ply_binary(tV, tF, counts=[3, 4, 3, 3]), "inconsistent", "ply binary")
    c.put("ply_b_big_endian_body.ply", ply_binary(V, F, endian=">"), "correct file", "ply binary", "ok")
    c.put("ply_garbage.ply", np.random.RandomState(0).bytes(20000), "inconsistent", "ply")
    c.put("ply_b_zero_faces.ply", ply_binary(tV, np.zeros((0, 3), int)), "empty", "ply binary")


def _obj_cases(c):
    """The OBJ cases."""
    scans, outside, tV, tF, V, F = c.scans, c.outside, c.tV, c.tF, c.V, c.F
    c.put("obj_index_0.obj", obj(tV, tF, face_rows=["f 0 1 2", "f 1 2 4", "f 1 4 3", "f 2 3 4"]), "bad indices", "obj",
        note="Blender accepts it")
    c.put("obj_index_0_slashes.obj", obj(tV, tF, face_rows=["f 1/1 2/0 3/1", "f 1 2 4", "f 1 4 3", "f 2 3 4"]),
        "bad indices", "obj")
    c.put("obj_index_99.obj", obj(tV, tF, face_rows=["f 1 2 99", "f 1 2 4", "f 1 4 3", "f 2 3 4"]), "bad indices", "obj")
    c.put("obj_index_neg_beyond.obj", obj(tV, tF, face_rows=["f -1 -2 -99", "f 1 2 4", "f 1 4 3", "f 2 3 4"]),
        "bad indices", "obj")
    c.put("obj_1e300.obj", obj(tV, tF, vrows=["v 0 0 0", "v 1e300 0 0", "v 0 1 0", "v 0 0 1"]), "NaN/inf/1e300", "obj",
        note="was an OverflowError traceback")
    c.put("obj_1e400.obj", obj(tV, tF, vrows=["v 0 0 0", "v 1e400 0 0", "v 0 1 0", "v 0 0 1"]), "NaN/inf/1e300", "obj")
    c.put("obj_nan.obj", obj(tV, tF, vrows=["v 0 0 0", "v nan 0 0", "v 0 1 0", "v 0 0 1"]), "NaN/inf/1e300", "obj")
    c.put("obj_mtllib_dev_zero.obj", obj(tV, tF, extra_head="mtllib /dev/zero\n"), "external references", "obj",
        note="read until memory ran out")
    c.put("obj_mtllib_dotdot.obj", obj(tV, tF, extra_head="mtllib ../outside/secret.mtl\n"), "external references", "obj")
    c.put("obj_mtllib_absolute.obj", obj(tV, tF, extra_head=f"mtllib {outside}/secret.mtl\n"), "external references",
        "obj")
    os.mkfifo(os.path.join(scans, "pipe.mtl"))
    c.put("obj_mtllib_fifo.obj", obj(tV, tF, extra_head="mtllib pipe.mtl\n"), "FIFO", "obj")
    with open(os.path.join(scans, "tex_out.mtl"), "w") as fh:
        fh.write("newmtl skin\nKd 1 1 1\nmap_Kd ../outside/secret.png\n")
    c.put("obj_texture_outside.obj", obj(tV, tF, extra_head="mtllib tex_out.mtl\nusemtl skin\n"),
        "external references", "obj")
    with open(os.path.join(scans, "tex_dev.mtl"), "w") as fh:
        fh.write("newmtl skin\nmap_Kd -s 1 1 1 /dev/urandom\n")
    c.put("obj_texture_urandom.obj", obj(tV, tF, extra_head="mtllib tex_dev.mtl\nusemtl skin\n"), "devices", "obj")
    c.put("obj_mtllib_missing_body.obj", obj(V, F, extra_head="mtllib not_here.mtl\n"), "correct file", "obj", "ok",
        note="a missing material is no error")
    Fd = np.vstack([F, [[0, 0, 1], [5, 5, 5], [1, 2, 1]]])  # degenerate faces: dropped with a warning
    c.put("obj_degenerate_body.obj", obj(V, Fd), "zero-area/degenerate", "obj", "ok")
    c.put("obj_all_degenerate.obj", obj(tV, [[0, 0, 1], [1, 1, 2], [2, 3, 3]]), "zero-area/degenerate", "obj")
    c.put("obj_points_only.obj", obj(tV, np.zeros((0, 3), int)), "empty", "obj")
    c.put("obj_garbage.obj", bytes(range(256)) * 40, "inconsistent", "obj")


def _stl_cases(c):
    """The STL cases."""
    tV, tF, V, F = c.tV, c.tF, c.V, c.F
    stlb = stl_binary(V, F)
    c.put("stl_b_body.stl", stlb, "correct file", "stl binary", "ok")
    c.put("stl_b_truncated.stl", stlb[: len(stlb) // 2], "truncation", "stl binary", note="was '(0, 3) array'")
    c.put("stl_b_1e8_triangles.stl", stl_binary(tV, tF, count=10**8), "huge declared counts", "stl binary")
    c.put("stl_b_count_plus1.stl", stl_binary(tV, tF, count=5), "wrong counts", "stl binary")
    Vs = tV.copy()
    Vs[1] = np.nan
    c.put("stl_b_nan.stl", stl_binary(Vs, tF), "NaN/inf/1e300", "stl binary", note="Blender accepts NaN")
    Vs = tV.copy()
    Vs[2, 2] = np.inf
    c.put("stl_b_inf.stl", stl_binary(Vs, tF), "NaN/inf/1e300", "stl binary")
    c.put("stl_b_zero.stl", stl_binary(tV, tF[:0]), "empty", "stl binary")
    c.put("stl_short.stl", b"\0" * 50, "truncation", "stl binary")
    c.put("stl_a_truncated.stl", stl_ascii(tV, tF, cut=300), "truncation", "stl ascii")
    c.put("stl_a_nan.stl", stl_ascii(tV, tF, values=lambda k, i: "nan 0 0" if i == 1 else None),
        "NaN/inf/1e300", "stl ascii")
    c.put("stl_a_1e300.stl", stl_ascii(tV, tF, values=lambda k, i: "1e300 0 0" if i == 1 else None),
        "NaN/inf/1e300", "stl ascii")
    c.put("stl_a_no_endsolid.stl", stl_ascii(tV, tF).replace(b"endsolid hostile\n", b""), "truncation", "stl ascii")


def _off_cases(c):
    """The OFF cases."""
    tV, tF, V, F = c.tV, c.tF, c.V, c.F
    c.put("off_truncated.off", off(V, F, frows=[f"3 {a} {b} {c}" for a, b, c in F[:100].tolist()]), "truncation", "off")
    c.put("off_1e12.off", off(tV, tF, nv=10**12, nf=10**12), "huge declared counts", "off")
    c.put("off_index_99.off", off(tV, tF, frows=["3 0 1 99", "3 0 1 3", "3 0 3 2", "3 1 2 3"]), "bad indices", "off")
    c.put("off_index_neg.off", off(tV, tF, frows=["3 0 1 -1", "3 0 1 3", "3 0 3 2", "3 1 2 3"]), "bad indices", "off")
    c.put("off_nan.off", off(tV, tF, vrows=["0 0 0", "nan 0 0", "0 1 0", "0 0 1"]), "NaN/inf/1e300", "off")
    c.put("off_1e300.off", off(tV, tF, vrows=["0 0 0", "1e300 0 0", "0 1 0", "0 0 1"]), "NaN/inf/1e300", "off")
    c.put("off_extra_lines.off", off(tV, tF, extra="3 0 1 2\n3 0 1 2\n"), "wrong counts", "off")
    c.put("off_bad_face.off", off(tV, tF, frows=["3 0 1", "3 0 1 3", "3 0 3 2", "3 1 2 3"]), "inconsistent", "off")


def _gltf_reference_cases(c):
    """The glTF: references cases."""
    scans, outside, sec, V, F = c.scans, c.outside, c.sec, c.V, c.F
    doc, blob = gltf_parts(V, F)
    with open(sec.replace("secret.bin", "secret_body.bin"), "wb") as fh:
        fh.write(blob + SECRET)
    refs = {
        "gltf_buf_dotdot.gltf": "../outside/secret_body.bin",
        "gltf_buf_absolute.gltf": os.path.join(outside, "secret_body.bin"),
        "gltf_buf_pct_dotdot.gltf": "..%2Foutside%2Fsecret_body.bin",
        "gltf_buf_pct_dots.gltf": "%2E%2E/outside/secret_body.bin",
        "gltf_buf_file_uri.gltf": "file://" + os.path.join(outside, "secret_body.bin"),
        "gltf_buf_http.gltf": "http://127.0.0.1:9/body.bin",
        "gltf_buf_dev_zero.gltf": "/dev/zero",
        "gltf_buf_sub_dotdot.gltf": "sub/../../outside/secret_body.bin",
        "gltf_buf_backslash.gltf": "..\\outside\\secret_body.bin",
    }
    for n, u in refs.items():
        gltf_file(doc, blob, scans, n, uri=u)
        c.add(n, "external references" if "dev" not in n else "devices", "gltf")
    os.mkfifo(os.path.join(scans, "fifo.bin"))
    gltf_file(doc, blob, scans, "gltf_buf_fifo.gltf", uri="fifo.bin")
    c.add("gltf_buf_fifo.gltf", "FIFO", "gltf", note="hung forever")
    os.symlink(os.path.join(outside, "secret_body.bin"), os.path.join(scans, "link_out.bin"))
    gltf_file(doc, blob, scans, "gltf_buf_link_out.gltf", uri="link_out.bin")
    c.add("gltf_buf_link_out.gltf", "symlink out", "gltf")
    os.symlink("loop_b.bin", os.path.join(scans, "loop_a.bin"))
    os.symlink("loop_a.bin", os.path.join(scans, "loop_b.bin"))
    gltf_file(doc, blob, scans, "gltf_buf_link_loop.gltf", uri="loop_a.bin")
    c.add("gltf_buf_link_loop.gltf", "symlink loop", "gltf")
    os.mkdir(os.path.join(scans, "adir.bin"))
    gltf_file(doc, blob, scans, "gltf_buf_directory.gltf", uri="adir.bin")
    c.add("gltf_buf_directory.gltf", "directories", "gltf")
    gltf_file(doc, blob, scans, "gltf_buf_missing.gltf", uri="not_here.bin")
    c.add("gltf_buf_missing.gltf", "external references", "gltf")
    with open(os.path.join(scans, "short.bin"), "wb") as fh:
        fh.write(blob[: len(blob) // 2])
    gltf_file(doc, blob, scans, "gltf_buf_short.gltf", uri="short.bin")
    c.add("gltf_buf_short.gltf", "truncation", "gltf")
    # images: the rig does not need them; one out of the folder refuses the scan
    for n, u in {"gltf_img_dotdot.gltf": "../outside/secret.png",
                 "gltf_img_absolute.gltf": os.path.join(outside, "secret.png"),
                 "gltf_img_pct.gltf": "..%2Foutside%2Fsecret.png",
                 "gltf_img_etc_shadow.gltf": "/etc/shadow",
                 "gltf_img_urandom.gltf": "/dev/urandom",
                 "gltf_img_file_uri.gltf": "file:///etc/passwd"}.items():
        d2, b2 = gltf_parts(V, F, images=[u])
        gltf_file(d2, b2, scans, n)
        c.add(n, "external references" if "random" not in n else "devices", "gltf",
            note="packed into the .blend before" if "dotdot" in n or "absolute" in n else "")
    # inside the folder: correct
    os.makedirs(os.path.join(scans, "sub dir"))
    with open(os.path.join(scans, "sub dir", "body.bin"), "wb") as fh:
        fh.write(blob)
    with open(os.path.join(scans, "sub dir", "skin.png"), "wb") as fh:
        fh.write(b"\x89PNG\r\n\x1a\n")
    d2, b2 = gltf_parts(V, F, images=["sub%20dir/skin.png"])
    gltf_file(d2, b2, scans, "gltf_ok_subfolder.gltf", uri="sub%20dir/body.bin")
    c.add("gltf_ok_subfolder.gltf", "correct file", "gltf", "ok", note="percent-encoded names inside the folder")
    c.doc, c.blob = doc, blob  # (the structure cases and the GLB body use them)


def _gltf_structure_cases(c):
    """The glTF: structure cases."""
    scans, outside, tV, tF, V, F, doc, blob = c.scans, c.outside, c.tV, c.tF, c.V, c.F, c.doc, c.blob
    d2, b2 = gltf_parts(V, F, n_nodes=2000)
    c.put("glb_instancing_2000.glb", glb(d2, b2), "instancing bombs", "glb", note="5.2 GB before")
    # a DAG of shared children: 2^30 instances of one node through 31 nodes
    dag, b3 = gltf_parts(tV, tF, n_nodes=1)
    dag["nodes"] = [{"children": [i + 1, i + 1]} for i in range(30)] + [{"mesh": 0}]
    dag["scenes"] = [{"nodes": [0]}]
    c.put("gltf_dag_bomb.glb", glb(dag, b3), "instancing bombs", "glb", note="2^30 instances through shared children")
    cyc, b3 = gltf_parts(tV, tF, n_nodes=2, children={0: [1], 1: [0]}, roots=[0])
    c.put("gltf_node_cycle.glb", glb(cyc, b3), "node cycles", "glb", note="was a trimesh ValueError")
    cyc2, b3 = gltf_parts(tV, tF, n_nodes=3, children={1: [2], 2: [1]}, roots=[0])
    c.put("gltf_node_cycle_unrooted.glb", glb(cyc2, b3), "node cycles", "glb")
    slf, b3 = gltf_parts(tV, tF, n_nodes=1, children={0: [0]})
    c.put("gltf_self_child.glb", glb(slf, b3), "node cycles", "glb")
    d2, b3 = gltf_parts(tV, tF, accessor_count=10**9)
    c.put("gltf_accessor_1e9.glb", glb(d2, b3), "huge declared counts", "glb")
    d2, b3 = gltf_parts(tV, tF, view_len=10**9)
    c.put("gltf_view_past_buffer.glb", glb(d2, b3), "wrong counts", "glb")
    d2, b3 = gltf_parts(tV, tF, buffer_len=10**9)
    c.put("gltf_buffer_len_1e9.glb", glb(d2, b3), "wrong counts", "glb")
    d2, b3 = gltf_parts(tV, tF, index_shift=100)
    c.put("gltf_index_out_of_range.glb", glb(d2, b3), "bad indices", "glb")
    d2, b3 = gltf_parts(tV, tF, matrix=[1e300, 0, 0, 0, 0, 1e300, 0, 0, 0, 0, 1e300, 0, 0, 0, 0, 1])
    c.put("gltf_matrix_1e300.glb", glb(d2, b3), "NaN/inf/1e300", "glb")
    d2, b3 = gltf_parts(tV, tF)
    gltf_file(d2, b3, scans, "gltf_bad_base64.gltf")
    with open(os.path.join(scans, "gltf_bad_base64.gltf")) as fh:
        t = fh.read().replace("base64,", "base64,!!!!")
    with open(os.path.join(scans, "gltf_bad_base64.gltf"), "w") as fh:
        fh.write(t)
    c.add("gltf_bad_base64.gltf", "inconsistent", "gltf")
    c.put("gltf_json_garbage.gltf", b'{"asset": {"version": "2.0"}, "buffers": [', "inconsistent", "gltf")
    c.put("gltf_deep_json.gltf", b"[" * 200000 + b"]" * 200000, "inconsistent", "gltf")
    c.put("gltf_not_object.gltf", b"[1, 2, 3]", "inconsistent", "gltf")
    g = glb(doc, blob)
    c.put("glb_body.glb", g, "correct file", "glb", "ok")
    c.put("glb_truncated.glb", g[: len(g) // 2], "truncation", "glb")
    c.put("glb_length_lies.glb", g[:8] + struct.pack("<I", 10**9) + g[12:], "wrong counts", "glb")
    bad_chunk = bytearray(g)
    bad_chunk[12:16] = struct.pack("<I", 10**9)
    c.put("glb_chunk_overflow.glb", bytes(bad_chunk), "wrong counts", "glb")
    c.put("glb_buf_dotdot.glb", glb(doc, blob, external="../outside/secret_body.bin"), "external references", "glb")
    c.put("glb_buf_pct.glb", glb(doc, blob, external="%2e%2e%2foutside%2fsecret_body.bin"), "external references",
        "glb")
    d2, b2 = gltf_parts(V, F, images=[os.path.join(outside, "secret.png")])
    c.put("glb_img_absolute.glb", glb(d2, b2), "external references", "glb")
    c.put("glb_garbage.glb", b"glTF" + np.random.RandomState(1).bytes(3000), "inconsistent", "glb")


def _fbx_cases(c):
    """The FBX (rig.py and Import Scan only) cases."""
    scans, tV = c.scans, c.tV
    geo = [("Vertices", [("d", fbx_array("d", tV.ravel()))], []),
           ("PolygonVertexIndex", [("i", fbx_array("i", [0, 2, -2, 0, 1, -4, 0, 3, -3, 1, 2, -4]))], [])]
    c.put("fbx_no_mesh.fbx", fbx([("FBXHeaderExtension", [("I", struct.pack("<i", 1003))], []),
                                ("Objects", [], [("Geometry", [("L", struct.pack("<q", 1)),
                                                               ("S", fbx_string("Mesh")), ("S", fbx_string("Mesh"))],
                                                  geo)])]), "inconsistent", "fbx",
        note="a structurally sound FBX without a model: Blender's importer makes nothing")
    bomb = ("Vertices", [("d", fbx_array("d", length=1000, compressed=b"\0" * (64 << 20)))], [])
    c.put("fbx_zlib_bomb.fbx", fbx([("Objects", [], [("Geometry", [], [bomb])])]), "huge declared counts", "fbx",
        note="64 MB of zeros in a 64 KB array declared as 1,000 doubles")
    c.put("fbx_array_1e9.fbx", fbx([("Objects", [], [("Geometry", [], [
        ("Vertices", [("d", struct.pack("<III", 10**9, 0, 24) + b"\0" * 24)], [])])])]), "huge declared counts",
        "fbx")
    good = fbx([("Objects", [], [("Geometry", [], geo)])])
    c.put("fbx_truncated.fbx", good[: len(good) - 40], "truncation", "fbx")
    c.put("fbx_ascii.fbx", b"; FBX 7.4.0 project file\nFBXHeaderExtension:  {\n}\n", "inconsistent", "fbx")
    c.put("fbx_garbage.fbx", b"Kaydara FBX Binary  \x00\x1a\x00" + np.random.RandomState(2).bytes(4000),
        "inconsistent", "fbx")
    os.mkfifo(os.path.join(scans, "tex_pipe.png"))
    c.put("fbx_texture_fifo.fbx", fbx([("Objects", [], [("Video", [("S", fbx_string("Video"))], [
        ("FileName", [("S", fbx_string("tex_pipe.png"))], []),
        ("RelativeFilename", [("S", fbx_string("tex_pipe.png"))], [])])])]), "FIFO", "fbx",
        note="Blender's importer opens texture files")


def _path_cases(c):
    """The what the path names cases."""
    scans, outside, tV, tF, V, F = c.scans, c.outside, c.tV, c.tF, c.V, c.F
    os.mkdir(os.path.join(scans, "a_directory.ply"))
    c.add("a_directory.ply", "directories", "ply", note="was 'no such file'")
    os.mkfifo(os.path.join(scans, "a_fifo.obj"))
    c.add("a_fifo.obj", "FIFO", "obj", note="hung forever")
    os.symlink("/dev/zero", os.path.join(scans, "dev_zero.stl"))
    c.add("dev_zero.stl", "devices", "stl")
    os.symlink("/dev/null", os.path.join(scans, "dev_null.obj"))
    c.add("dev_null.obj", "devices", "obj")
    os.symlink("loop2.ply", os.path.join(scans, "loop1.ply"))
    os.symlink("loop1.ply", os.path.join(scans, "loop2.ply"))
    c.add("loop1.ply", "symlink loop", "ply")
    with open(os.path.join(outside, "body.ply"), "wb") as fh:
        fh.write(ply_binary(V, F) + b"")
    with open(os.path.join(outside, "secret.ply"), "wb") as fh:
        fh.write(ply_ascii(tV, tF).replace(b"end_header", b"comment " + SECRET + b"\nend_header"))
    os.symlink(os.path.join(outside, "secret.ply"), os.path.join(scans, "link_out.ply"))
    c.add("link_out.ply", "symlink out", "ply")
    os.symlink("ply_a_body.ply", os.path.join(scans, "link_in.ply"))
    c.add("link_in.ply", "correct file", "ply", "ok", note="a link inside the folder")
    os.symlink("nothing_there.ply", os.path.join(scans, "link_broken.ply"))
    c.add("link_broken.ply", "symlink loop", "ply", note="a broken link")
    c.put("empty.ply", b"", "empty", "ply")
    c.put("empty.glb", b"", "empty", "glb")
    c.put("empty.stl", b"", "empty", "stl")
    c.put("unreadable.off", off(tV, tF), "permission denied", "off",
        note="chmod 000 (as root still readable: then a tetrahedron, not a body)")
    os.chmod(os.path.join(scans, "unreadable.off"), 0)
    c.put("renamed_png.ply", b"\x89PNG\r\n\x1a\n" + b"\0" * 300, "inconsistent", "ply")


def build(root):
    """Write the corpus under ``root``; return the cases (a list of :class:`Case`).

    ``root/scans`` is the scans' folder, ``root/outside`` the files beside it
    that hold :data:`SECRET`.
    """
    c = _Corpus(root)
    _secrets(c)
    for cases in (_ply_ascii_cases, _ply_binary_cases, _obj_cases, _stl_cases, _off_cases, _gltf_reference_cases,
                  _gltf_structure_cases, _fbx_cases, _path_cases):
        cases(c)
    return c.cases


def main():
    import collections

    root = sys.argv[1]
    cases = build(root)
    by = collections.Counter(c.cls for c in cases)
    print(f"{len(cases)} cases in {root}/scans")
    for k, n in sorted(by.items()):
        print(f"  {n:3d}  {k}")


if __name__ == "__main__":
    main()
