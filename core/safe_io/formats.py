"""STL, OFF and OBJ (with its material library): counts and references."""
import re
import struct

import numpy as np

from ..errors import SkelexError
from .files import read_regular, reference_path
from .limits import MAX_FACES, MAX_MTL_BYTES, MAX_VERTICES
from .ply import _count_limit, _truncated


def check_stl(data, name):
    """Check an STL file: binary size against its triangle count, or a complete ASCII file."""
    size = len(data)
    n = struct.unpack("<I", data[80:84])[0] if size >= 84 else None
    if n is not None and 84 + 50 * n == size:
        _count_limit(name, 3 * n, "triangle corners", MAX_VERTICES)
        if n == 0:
            raise SkelexError(f"{name} holds no triangles.")
        return
    head = data[:1024].lstrip().lower()
    if head.startswith(b"solid") and re.search(rb"(?i)facet\s+normal", data[:4096]) or \
            head.startswith(b"solid") and size < 4096:
        _check_stl_ascii(data, name)
        return
    if n is None:
        raise SkelexError(f"{name} is truncated: {size} bytes, less than the 84 bytes of a binary STL header.")
    held = (size - 84) // 50
    raise SkelexError(f"{name} is truncated or inconsistent: the header declares {n:,} triangles "
                      f"({84 + 50 * n:,} bytes), the file holds {size:,} bytes ({held:,} triangles).")


def _check_stl_ascii(data, name):
    low = data.lower()
    ends = low.count(b"endfacet")
    facets = low.count(b"facet") - ends
    verts = low.count(b"vertex")
    if not (ends == facets and verts == 3 * facets):  # the words elsewhere (a solid's name): count exactly
        facets = len(re.findall(rb"(?i)(?<![a-z])facet\s+normal", data))
        ends = len(re.findall(rb"(?i)endfacet", data))
        verts = len(re.findall(rb"(?i)(?<![a-z])vertex\s", data))
    if facets == 0:
        raise SkelexError(f"{name} holds no triangles (an ASCII STL without facets).")
    _count_limit(name, 3 * facets, "triangle corners", MAX_VERTICES)
    if not (ends == facets and verts == 3 * facets):
        raise SkelexError(f"{name} is truncated or corrupt: {facets:,} facets begin, {ends:,} end, "
                          f"with {verts:,} vertices (3 per facet expected).")
    if not re.search(rb"(?i)endsolid[^\n]*\s*$", data[-4096:]):
        raise SkelexError(f"{name} is truncated: the ASCII STL does not end with 'endsolid'.")


def check_off(data, name):
    """Check an OFF file's counts against its lines."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise SkelexError(f"{name}: an OFF file must be text; it holds binary bytes.") from None
    lines = [ln.split("#", 1)[0].strip() for ln in text.splitlines()]
    lines = [ln for ln in lines if ln]
    if not lines or not re.match(r"^C?OFF", lines[0]):
        raise SkelexError(f"{name} is not an OFF file (no 'OFF' header).")
    first = lines[0].split()
    rest = first[1:]
    i = 1
    if not rest:
        if len(lines) < 2:
            raise SkelexError(f"{name} is truncated: no counts after 'OFF'.")
        rest, i = lines[1].split(), 2
    try:
        nv, nf = int(rest[0]), int(rest[1])
    except (ValueError, IndexError):
        raise SkelexError(f"{name}: bad OFF counts line '{' '.join(rest)[:60]}'.") from None
    if nv < 0 or nf < 0:
        raise SkelexError(f"{name}: negative OFF counts ({nv}, {nf}).")
    _count_limit(name, nv, "vertices", MAX_VERTICES)
    _count_limit(name, nf, "faces", MAX_FACES)
    if 6 * nv + 8 * nf > len(data):
        raise SkelexError(f"{name} is truncated: the header declares {nv:,} vertices and {nf:,} faces, "
                          f"more than {len(data):,} bytes can hold.")
    vl = lines[i:i + nv]
    if len(vl) < nv:
        raise _truncated(name, "vertex", nv, len(vl))
    bad = next((j for j, ln in enumerate(vl) if len(ln.split()) < 3), None)
    if bad is not None:
        raise SkelexError(f"{name}: vertex {bad:,} has fewer than 3 coordinates ('{vl[bad][:60]}').")
    fl = lines[i + nv:i + nv + nf]
    if len(fl) < nf:
        raise _truncated(name, "face", nf, len(fl))
    for j, ln in enumerate(fl):
        tok = ln.split()
        try:
            k = int(tok[0])
            ok = k >= 3 and len(tok) >= k + 1 and all(t.lstrip("-").isdigit() for t in tok[1:k + 1])
        except (ValueError, IndexError):
            ok = False
        if not ok:
            raise SkelexError(f"{name}: face {j:,} is not a polygon of vertex indices ('{ln[:60]}').")
    extra = len(lines) - (i + nv + nf)
    if extra > 0:
        raise SkelexError(f"{name}: the file holds {extra:,} more lines than its header declares "
                          f"({nv:,} vertices, {nf:,} faces): the header and the data disagree.")


_OBJ_ZERO = re.compile(rb"(?:^|[\s/])[+-]?0+(?=[\s/]|$)")  # a token (or a/b/c part) that is zero
_DELIM = np.zeros(256, bool)
_DELIM[[9, 10, 11, 12, 13, 32, ord("/")]] = True


def _obj_zero_face(data):
    """The first face line of an OBJ holding an index 0 (any of v/vt/vn), or None.

    Vectorised: the zero digits between delimiters are found with numpy, and
    only the lines they lie on are looked at (a 100 MB scan in well under a
    second).
    """
    a = np.frombuffer(data, np.uint8)
    if a.size == 0:
        return None
    d = _DELIM[a]
    z = a == ord("0")
    nxt = np.append(d[1:], True)
    prv = np.insert(d[:-1], 0, True) | np.insert(np.isin(a[:-1], (ord("+"), ord("-"), ord("0"))), 0, False)
    cand = np.flatnonzero(z & nxt & prv)
    if cand.size == 0:
        return None
    nl = np.flatnonzero(a == 10)
    starts = np.concatenate([[0], nl + 1])[np.searchsorted(nl, cand)]
    first = a[np.minimum(starts, a.size - 1)]
    maybe = (first == ord("f")) | (first == 32) | (first == 9)
    for st in np.unique(starts[maybe]):
        end = data.find(b"\n", int(st))
        text = data[int(st):end if end >= 0 else len(data)].split(b"#", 1)[0].strip()
        if text[:1] == b"f" and text[1:2] in (b" ", b"\t") and _OBJ_ZERO.search(text[2:]):
            return text.decode("utf-8", "replace")[2:]
    return None
_MTL_MAPS = re.compile(rb"(?im)^[ \t]*(map_\w+|bump|disp|decal|refl|norm)[ \t]+([^\r\n]*)$")


def check_obj(data, name, folder):
    """Check an OBJ file: no face index 0 (OBJ counts from 1), material references in the folder."""
    line = _obj_zero_face(data)
    if line is not None:
        raise SkelexError(f"{name}: a face refers to vertex 0 ('f {line[:60]}'); OBJ indices start at 1: "
                          "the file is corrupt.")
    for raw in re.findall(rb"(?m)^[ \t]*mtllib[ \t]+([^\r\n]*)", data) if b"mtllib" in data else ():
        ref = raw.decode("utf-8", "replace").strip()
        if not ref:
            continue
        # one name with spaces, or several names (both readings are checked)
        for cand in dict.fromkeys([ref] + ref.split()):
            p = reference_path(cand, folder, f"{name}: the material library", missing_ok=True)
            if p is not None:
                _check_mtl(p, folder, name)


def _check_mtl(path, folder, name):
    data = read_regular(path, MAX_MTL_BYTES, base=folder, what=f"{name}: the material library")
    for _, raw in _MTL_MAPS.findall(data):
        tok = raw.decode("utf-8", "replace").split()
        if not tok:
            continue
        for cand in dict.fromkeys([tok[-1], " ".join(tok)]):
            reference_path(cand, folder, f"{name}: a texture of its material", missing_ok=True)
