"""Checks for untrusted scan files and for output paths (bpy-free).

A scan sent by a customer or a vendor is data, never a program: reading it must
not read anything outside the scan's own folder, block on a pipe or a device,
or allocate more than its size can justify.  The functions here check a file
*before* any parser (trimesh, Blender's importers) touches it:

- only regular files are read (no directories, FIFOs, devices, sockets); a
  symbolic link only when it resolves inside the scan's folder;
- every count a header declares is checked against the bytes the file holds
  (PLY element counts, the STL triangle count, the OFF counts, glTF accessors,
  buffer views and buffers), and a truncated or inconsistent file is refused
  with what the header declares and what the file holds;
- references to other files (glTF buffers and images, OBJ ``mtllib`` and the
  material's texture maps) are read only when, after percent-decoding, they
  name a regular file in the scan's folder or below it: absolute paths, ``..``,
  URLs (``file:``, ``http:``, ...) and links leading out are refused, and
  nothing is ever fetched from a network;
- the vertices a glTF scene builds through node instancing are counted from
  its JSON before any array exists, and node cycles or shared children are
  refused.

Output paths are checked before any work (:func:`check_outputs`): an output is
never an input (by path, link or hard link) nor another output of the run; an
existing output must be a regular file (a link is written through to its
target); its folder must be a writable folder.

Every refusal is a :class:`~core.errors.SkelexError` whose message says what is
wrong.
"""
import base64
import binascii
import errno
import json
import os
import re
import stat
import struct
import urllib.parse

import numpy as np

from .errors import SkelexError

#: vertices a scan may have (as ``prepare.PrepareParams.max_vertices``)
MAX_VERTICES = 3_000_000
#: faces a scan may have (a closed surface has about twice its vertices)
MAX_FACES = 4 * MAX_VERTICES
#: largest scan file read (a 3M-vertex ASCII OBJ is well below)
MAX_FILE_BYTES = 2 << 30
#: largest referenced file (glTF buffer or image, OBJ material)
MAX_REFERENCE_BYTES = 1 << 30
#: largest material library read to check its texture paths
MAX_MTL_BYTES = 16 << 20
#: coordinates beyond this magnitude are corrupt in any length unit
MAX_COORDINATE = 1e12


# ----------------------------------------------------------------------------- files

def _kind(mode):
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _inside(path, folder):
    """True if ``path`` (resolved) lies in ``folder`` (resolved) or below it."""
    try:
        return os.path.commonpath([path, folder]) == folder
    except ValueError:  # different drives
        return False


def check_regular(path, base=None, what=None):
    """Check that ``path`` is a readable regular file; return its resolved path and size.

    Parameters
    ----------
    path : str
        File to check.
    base : str, optional
        Folder the file must resolve into (symbolic links leading out are
        refused).  Default: the file's own folder.
    what : str, optional
        How the message names the file (default its base name in quotes).

    Returns
    -------
    real : str
        The resolved path.
    size : int
        Its size in bytes.

    Raises
    ------
    SkelexError
        Missing, a directory, a FIFO, a device, a socket, a broken link, a link
        loop, a link leading outside ``base``, or permission denied.
    """
    path = os.path.abspath(os.fspath(path))
    name = what or f"'{os.path.basename(path) or path}'"
    try:
        lst = os.lstat(path)
    except FileNotFoundError:
        raise SkelexError(f"{name}: no such file.") from None
    except PermissionError:
        raise SkelexError(f"{name}: permission denied (its folder cannot be read).") from None
    except NotADirectoryError:
        raise SkelexError(f"{name}: no such file (a part of its path is a file, not a folder).") from None
    except OSError as exc:
        raise SkelexError(f"{name}: cannot be read ({exc.strerror}).") from None
    if stat.S_ISLNK(lst.st_mode):
        try:
            st = os.stat(path)
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise SkelexError(f"{name} is a symbolic link loop.") from None
            if exc.errno == errno.ENOENT:
                raise SkelexError(f"{name} is a broken symbolic link (to '{os.readlink(path)}').") from None
            raise SkelexError(f"{name}: cannot be read ({exc.strerror}).") from None
    else:
        st = lst
    if not stat.S_ISREG(st.st_mode):
        raise SkelexError(f"{name} is {_kind(st.st_mode)}, not a mesh file.")
    real = os.path.realpath(path)
    folder = os.path.realpath(base if base is not None else os.path.dirname(path))
    if not _inside(real, folder):
        raise SkelexError(f"{name} is a symbolic link leading outside its folder (to '{real}'); "
                          "only files in the scan's folder or below it are read.")
    if not os.access(real, os.R_OK):
        raise SkelexError(f"{name}: permission denied.")
    return real, st.st_size


def read_regular(path, max_bytes, base=None, what=None):
    """Read a whole regular file, never blocking on a FIFO or a device.

    The file is opened non-blocking and checked again on the open descriptor
    (a file swapped for a FIFO between the check and the open is refused).

    Returns
    -------
    data : bytes
    """
    real, size = check_regular(path, base=base, what=what)
    name = what or f"'{os.path.basename(os.fspath(path))}'"
    if size > max_bytes:
        raise SkelexError(f"{name} is {size / 2**20:,.0f} MB, more than the {max_bytes / 2**20:,.0f} MB "
                          "a scan file may have; decimate it first.")
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(real, flags)
    except PermissionError:
        raise SkelexError(f"{name}: permission denied.") from None
    except OSError as exc:
        raise SkelexError(f"{name}: cannot be read ({exc.strerror}).") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise SkelexError(f"{name} is {_kind(st.st_mode)}, not a mesh file.")
        if st.st_size > max_bytes:
            raise SkelexError(f"{name} is too large ({st.st_size:,} bytes).")
        chunks, left = [], st.st_size
        while left > 0:
            b = os.read(fd, min(left, 1 << 26))
            if not b:
                break
            chunks.append(b)
            left -= len(b)
        data = b"".join(chunks)
        if len(data) != st.st_size:
            raise SkelexError(f"{name} changed while it was read ({len(data):,} of {st.st_size:,} bytes).")
        return data
    except OSError as exc:
        raise SkelexError(f"{name}: cannot be read ({exc.strerror}).") from None
    finally:
        os.close(fd)


_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.\-]*:")


def reference_path(uri, folder, what, missing_ok=False):
    """Resolve a reference (glTF URI, OBJ material or texture path) inside ``folder``.

    Parameters
    ----------
    uri : str
        The reference as written in the file (percent-encoded for glTF).
    folder : str
        The referring file's folder.
    what : str
        How the message names the reference ("buffer 0", "image 2", ...).
    missing_ok : bool
        Return None for a missing file (OBJ materials are optional) instead of
        refusing.

    Returns
    -------
    path : str or None
        The checked path.

    Raises
    ------
    SkelexError
        Absolute paths, ``..``, URLs (``file:``, ``http:``, ...), links leading
        out, anything but a regular file.
    """
    decoded = urllib.parse.unquote(uri)
    shown = uri if len(uri) <= 80 else uri[:77] + "..."
    if "\x00" in decoded:
        raise SkelexError(f"{what} refers to '{shown}', a name with a NUL byte.")
    if _SCHEME.match(decoded):
        raise SkelexError(f"{what} refers to '{shown}', a URL or a drive path; only files in the scan's "
                          "folder or below it are read, and nothing is fetched from a network.")
    if decoded.startswith(("/", "\\")) or os.path.isabs(decoded):
        raise SkelexError(f"{what} refers to '{shown}', an absolute path; only files in the scan's "
                          "folder or below it are read.")
    if ".." in re.split(r"[\\/]", decoded):
        raise SkelexError(f"{what} refers to '{shown}', which leads out of the scan's folder ('..'); "
                          "only files in the scan's folder or below it are read.")
    if not decoded.strip():
        raise SkelexError(f"{what} has an empty file name.")
    path = os.path.join(folder, decoded)
    if missing_ok and not os.path.lexists(path):
        return None
    check_regular(path, base=folder, what=f"{what} ('{shown}')")
    return path


# ----------------------------------------------------------------------------- scans

def check_scan(path, data):
    """Check the bytes of a scan against what its header declares.

    Parameters
    ----------
    path : str
        The scan's path (its extension selects the format, its folder the
        references allowed).
    data : bytes
        The whole file.

    Raises
    ------
    SkelexError
    """
    ext = os.path.splitext(path)[1].lower()
    name = f"'{os.path.basename(path)}'"
    folder = os.path.dirname(os.path.abspath(path))
    if ext == ".ply":
        check_ply(data, name)
    elif ext == ".stl":
        check_stl(data, name)
    elif ext == ".off":
        check_off(data, name)
    elif ext == ".obj":
        check_obj(data, name, folder)
    elif ext in (".gltf", ".glb"):
        gltf_document(data, name, folder, binary=ext == ".glb")
    elif ext == ".fbx":
        check_fbx(data, name, folder)


def _count_limit(name, n, what, limit):
    if n > limit:
        advice = "decimate it first (for example to 500K vertices)" if what in ("vertices", "faces", "triangles") \
            else "the file is corrupt"
        raise SkelexError(f"{name}: the header declares {n:,} {what}, more than the {limit:,} a scan may have; "
                          f"{advice}.")


_PLY_TYPES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2, "uint16": 2,
              "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4,
              "double": 8, "float64": 8}
_PLY_NP = {"char": "i1", "uchar": "u1", "int8": "i1", "uint8": "u1", "short": "i2", "ushort": "u2",
           "int16": "i2", "uint16": "u2", "int": "i4", "uint": "u4", "int32": "i4", "uint32": "u4"}


def _plural(n, word):
    return f"{n:,} {word if n == 1 else word + ('s' if not word.endswith('x') else 'es')}"


def _element_word(name):
    return {"vertex": "vertices", "face": "faces"}.get(name, f"'{name}' elements")


def parse_ply_header(data, name):
    """The format and elements a PLY header declares.

    Returns
    -------
    fmt : str
        'ascii', 'binary_little_endian' or 'binary_big_endian'.
    elements : list of (name, count, props)
        ``props`` is a list of ('scalar', type) or ('list', count_type, item_type).
    body : int
        Offset of the first data byte.
    """
    if not data.startswith(b"ply"):
        raise SkelexError(f"{name} is not a PLY file (it does not start with 'ply').")
    end = re.search(rb"end_header[ \t]*\r?\n", data[:1 << 20])
    if end is None:
        raise SkelexError(f"{name}: the PLY header has no 'end_header' line (truncated or not a PLY file).")
    try:
        header = data[:end.start()].decode("ascii")
    except UnicodeDecodeError:
        raise SkelexError(f"{name}: the PLY header holds non-text bytes (not a PLY file).") from None
    fmt, elements = None, []
    for line in header.splitlines()[1:]:
        tok = line.split()
        if not tok or tok[0] in ("comment", "obj_info"):
            continue
        if tok[0] == "format":
            if len(tok) < 2 or tok[1] not in ("ascii", "binary_little_endian", "binary_big_endian"):
                raise SkelexError(f"{name}: unknown PLY format line '{line.strip()}'.")
            fmt = tok[1]
        elif tok[0] == "element":
            if len(tok) != 3 or not tok[2].isdigit():
                raise SkelexError(f"{name}: bad PLY element line '{line.strip()[:80]}'.")
            elements.append((tok[1], int(tok[2]), []))
        elif tok[0] == "property":
            if not elements:
                raise SkelexError(f"{name}: a PLY property comes before any element.")
            if len(tok) == 5 and tok[1] == "list":
                if tok[2] not in _PLY_NP or tok[3] not in _PLY_TYPES:
                    raise SkelexError(f"{name}: bad PLY list property '{line.strip()[:80]}'.")
                elements[-1][2].append(("list", tok[2], tok[3]))
            elif len(tok) == 3 and tok[1] in _PLY_TYPES:
                elements[-1][2].append(("scalar", tok[1]))
            else:
                raise SkelexError(f"{name}: bad PLY property line '{line.strip()[:80]}'.")
        else:
            raise SkelexError(f"{name}: unknown PLY header line '{line.strip()[:80]}'.")
    if fmt is None:
        raise SkelexError(f"{name}: the PLY header has no format line.")
    counts = {e[0]: e[1] for e in elements}
    if "vertex" not in counts:
        raise SkelexError(f"{name}: the PLY header declares no vertices.")
    _count_limit(name, counts["vertex"], "vertices", MAX_VERTICES)
    _count_limit(name, counts.get("face", 0), "faces", MAX_FACES)
    for e, n, _ in elements:
        if e not in ("vertex", "face"):
            _count_limit(name, n, _element_word(e), MAX_FACES)
    return fmt, elements, end.end()


def _truncated(name, element, declared, held):
    return SkelexError(f"{name} is truncated: the header declares {declared:,} {_element_word(element)}, "
                       f"the file holds {held:,}.")


def check_ply(data, name):
    """Check a PLY file's data against its header (counts, sizes, list lengths).

    Raises
    ------
    SkelexError
        Counts beyond the limits or the file's size, truncated or extra data,
        binary faces of mixed sizes.
    """
    fmt, elements, pos = parse_ply_header(data, name)
    if fmt == "ascii":
        _check_ply_ascii(data, pos, elements, name)
    else:
        _check_ply_binary(data, pos, elements, name, "<" if fmt == "binary_little_endian" else ">")


def _check_ply_binary(data, pos, elements, name, endian):
    total = len(data)
    left = total - pos
    # the least each element can take: its scalars and its list counts
    need = 0
    for e, n, props in elements:
        row_min = sum(_PLY_TYPES[p[1]] for p in props)
        need += n * row_min
    if need > left:
        e, n, props = next((e, n, p) for e, n, p in reversed(elements) if n)
        raise SkelexError(f"{name} is truncated: the header declares "
                          + ", ".join(f"{n:,} {_element_word(e)}" for e, n, _ in elements)
                          + f" (at least {need:,} bytes), the file holds {left:,} bytes of data.")
    for e, n, props in elements:
        if n == 0:
            continue
        if all(p[0] == "scalar" for p in props):
            size = n * sum(_PLY_TYPES[p[1]] for p in props)
            if pos + size > total:
                row = sum(_PLY_TYPES[p[1]] for p in props)
                raise _truncated(name, e, n, (total - pos) // max(row, 1))
            pos += size
            continue
        # lists: the first row's list lengths give the row size; every row must match
        # (trimesh reads binary lists of one length only)
        row, layout, off = 0, [], pos
        for p in props:
            if p[0] == "scalar":
                row += _PLY_TYPES[p[1]]
                continue
            csize = _PLY_TYPES[p[1]]
            if off + row + csize > total:
                raise _truncated(name, e, n, 0)
            k = int(np.frombuffer(data, endian + _PLY_NP[p[1]], 1, off + row)[0])
            if k < 0 or k > 64:
                raise SkelexError(f"{name}: a {e} lists {k} items (corrupt data).")
            layout.append((row, endian + _PLY_NP[p[1]], k))
            row += csize + k * _PLY_TYPES[p[2]]
        held = (total - pos) // row
        if held < n:
            raise _truncated(name, e, n, held)
        block = np.frombuffer(data, np.uint8, n * row, pos).reshape(n, row)
        for col, dt, k in layout:
            c = np.ascontiguousarray(block[:, col:col + np.dtype(dt).itemsize]).view(dt).ravel()
            if not np.all(c == k):
                bad = np.flatnonzero(c != k)
                raise SkelexError(f"{name}: the binary {_element_word(e)} have lists of different lengths "
                                  f"({k} and {int(c[bad[0]])}, {len(bad):,} rows differ from the first): "
                                  "mixed polygons or corrupt data; triangulate and re-export the mesh.")
        pos += n * row
    if pos != total:
        raise SkelexError(f"{name}: the file holds {total - pos:,} bytes beyond the data its header declares "
                          "(the header and the data disagree; the file is corrupt).")


def _check_ply_ascii(data, pos, elements, name):
    body = data[pos:]
    n_rows = sum(n for _, n, _ in elements)
    if 2 * n_rows > len(body) + 1:  # a row is at least one digit and a line end
        e, n, _ = [x for x in elements if x[1]][-1]
        raise SkelexError(f"{name} is truncated: the header declares {n_rows:,} rows of data "
                          f"({n:,} {_element_word(e)} last), the file holds {len(body):,} bytes of data.")
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError:
        raise SkelexError(f"{name}: the ASCII PLY data holds non-text bytes (corrupt or binary data).") from None
    lines = text.splitlines()
    row = 0
    for e, n, props in elements:
        rows = lines[row:row + n]
        if len(rows) < n:
            raise _truncated(name, e, n, len(rows))
        if all(p[0] == "scalar" for p in props):
            k = len(props)
            bad = next((i for i, r in enumerate(rows) if len(r.split()) != k), None)
            if bad is not None:
                raise SkelexError(f"{name}: {e} {bad:,} (line {row + bad + 1:,} of the data) has "
                                  f"{len(rows[bad].split())} values, the header declares {k}: "
                                  "the file is truncated or corrupt.")
        else:
            for i, r in enumerate(rows):
                tok = r.split()
                j = 0
                try:
                    for p in props:
                        if p[0] == "scalar":
                            j += 1
                        else:
                            k = int(tok[j])
                            if k < 0:
                                raise ValueError
                            j += 1 + k
                except (ValueError, IndexError):
                    j = -1
                if j != len(tok):
                    raise SkelexError(f"{name}: {e} {i:,} (line {row + i + 1:,} of the data) does not match "
                                      f"the header ('{r.strip()[:60]}'): the file is truncated or corrupt.")
        row += n
    extra = sum(1 for r in lines[row:] if r.strip())
    if extra:
        last = [x for x in elements if x[1]]
        e, n = (last[-1][0], last[-1][1]) if last else ("vertex", 0)
        raise SkelexError(f"{name}: the file holds {extra:,} more lines of data than its header declares "
                          f"({n:,} {_element_word(e)}): the header and the data disagree.")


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


_FBX_MAGIC = b"Kaydara FBX Binary  \x00\x1a\x00"
_FBX_SCALARS = {ord("Y"): 2, ord("C"): 1, ord("B"): 1, ord("Z"): 1, ord("I"): 4, ord("F"): 4, ord("D"): 8,
                ord("L"): 8}
_FBX_ARRAYS = {ord("b"): 1, ord("c"): 1, ord("i"): 4, ord("l"): 8, ord("f"): 4, ord("d"): 8}
_FBX_PATHS = (b"FileName", b"RelativeFilename", b"Filename")
#: the arrays of one FBX file, decompressed (a 3M-vertex scan's are well below)
MAX_FBX_ARRAY_BYTES = 1 << 30


def check_fbx(data, name, folder=None):
    """Check a binary FBX file: its node records, arrays and texture paths.

    Every record and property must lie in the file; every array must hold
    exactly the elements it declares, decompressed included (with a bound on
    the total, so a zlib bomb is refused before Blender's importer inflates
    it); a texture path that names a FIFO, a device or a directory is refused
    (the importer would open it).  ASCII FBX is refused (Blender's importer
    does not read it).

    Raises
    ------
    SkelexError
    """
    if not data.startswith(_FBX_MAGIC):
        head = data[:4096].lstrip()
        if head.startswith(b";") or b"FBXHeaderExtension" in head:
            raise SkelexError(f"{name} is an ASCII FBX file; Blender reads binary FBX only: export it as binary.")
        raise SkelexError(f"{name} is not an FBX file (no FBX signature).")
    if len(data) < 27 + 13:
        raise SkelexError(f"{name} is truncated ({len(data)} bytes).")
    version = struct.unpack_from("<I", data, 23)[0]
    head = struct.Struct("<QQQB" if version >= 7500 else "<IIIB")
    sentinel = 25 if version >= 7500 else 13
    total = [0]
    folder = folder or "."

    def corrupt(what, pos):
        return SkelexError(f"{name} is truncated or corrupt: {what} at byte {pos:,} of {len(data):,}.")

    def element(pos, depth):
        if depth > 64:
            raise corrupt("records nested more than 64 deep", pos)
        if pos + head.size > len(data):
            raise corrupt("a record runs past the end", pos)
        end, nprops, _, nlen = head.unpack_from(data, pos)
        if end == 0:
            return None
        key = data[pos + head.size:pos + head.size + nlen]
        p = pos + head.size + nlen
        if end > len(data) or end < p:
            shown = key[:40].decode("ascii", "replace") if key.isascii() and key.isalnum() else "?"
            raise corrupt(f"record '{shown}' ends outside the file", pos)
        for _ in range(nprops):
            if p >= end:
                raise corrupt("a property runs past its record", p)
            t = data[p]
            p += 1
            if t in _FBX_SCALARS:
                p += _FBX_SCALARS[t]
            elif t in (ord("S"), ord("R")):
                if p + 4 > end:
                    raise corrupt("a string runs past its record", p)
                n = struct.unpack_from("<I", data, p)[0]
                val = data[p + 4:p + 4 + n]
                p += 4 + n
                if t == ord("S") and key in _FBX_PATHS and val:
                    _fbx_texture(val, folder, name)
            elif t in _FBX_ARRAYS:
                if p + 12 > end:
                    raise corrupt("an array runs past its record", p)
                length, encoding, clen = struct.unpack_from("<III", data, p)
                p += 12
                blob = data[p:p + clen]
                p += clen
                need = length * _FBX_ARRAYS[t]
                total[0] += need
                if total[0] > MAX_FBX_ARRAY_BYTES:
                    raise SkelexError(f"{name}: its arrays declare more than {MAX_FBX_ARRAY_BYTES >> 20:,} MB; "
                                      "decimate the scan first.")
                if len(blob) != clen:
                    raise corrupt("an array runs past the end", p)
                if encoding == 0:
                    ok = clen == need
                elif encoding == 1:
                    import zlib

                    z = zlib.decompressobj()
                    try:
                        out = z.decompress(blob, need + 1)
                    except zlib.error:
                        raise corrupt("a compressed array does not decompress", p) from None
                    ok = len(out) == need and not z.unconsumed_tail
                else:
                    ok = False
                if not ok:
                    raise corrupt(f"an array of {length:,} elements holds another amount of data "
                                  "(or a compression bomb)", p)
            else:
                raise corrupt(f"unknown property type {t!r}", p - 1)
            if p > end:
                raise corrupt("a property runs past its record", p)
        if p < end:  # nested records, then a sentinel of zeros
            sub_end = end - sentinel
            while p < sub_end:
                nxt = element(p, depth + 1)
                if nxt is None:
                    raise corrupt("an empty record inside a record", p)
                p = nxt
            if p != sub_end or data[sub_end:end] != b"\0" * sentinel:
                raise corrupt("a nested block does not end with its sentinel", p)
        return end

    pos = 27
    while True:
        nxt = element(pos, 0)
        if nxt is None:
            return
        pos = nxt


def _fbx_texture(raw, folder, name):
    path = raw.decode("utf-8", "replace")
    cand = path if os.path.isabs(path) else os.path.join(folder, path)
    try:
        st = os.stat(cand)
    except (OSError, ValueError):
        return  # a texture on another machine: Blender keeps the path, reads nothing
    if not stat.S_ISREG(st.st_mode):
        raise SkelexError(f"{name}: a texture refers to '{path[:80]}', which is {_kind(st.st_mode)}.")


# ----------------------------------------------------------------------------- glTF

_COMPONENT = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
_TYPE = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def _glb_chunks(data, name):
    if len(data) < 20 or data[:4] != b"glTF":
        raise SkelexError(f"{name} is not a GLB file (no 'glTF' signature).")
    version, length = struct.unpack("<II", data[4:12])
    if version != 2:
        raise SkelexError(f"{name}: GLB version {version}; only glTF 2.0 is read.")
    if length != len(data):
        raise SkelexError(f"{name} is truncated or inconsistent: the header declares {length:,} bytes, "
                          f"the file holds {len(data):,}.")
    pos, chunks = 12, []
    while pos + 8 <= len(data):
        clen, ctype = struct.unpack("<II", data[pos:pos + 8])
        if pos + 8 + clen > len(data):
            raise SkelexError(f"{name} is truncated: a chunk declares {clen:,} bytes, the file holds "
                              f"{len(data) - pos - 8:,} after its header.")
        chunks.append((ctype, pos + 8, clen))
        pos += 8 + clen
    if pos != len(data):
        raise SkelexError(f"{name}: {len(data) - pos} stray bytes after the last chunk (corrupt).")
    if not chunks or chunks[0][0] != 0x4E4F534A:
        raise SkelexError(f"{name}: the first GLB chunk is not JSON (corrupt).")
    js = data[chunks[0][1]:chunks[0][1] + chunks[0][2]]
    binc = next(((o, n) for t, o, n in chunks[1:] if t == 0x004E4942), None)
    return js, binc


def _data_uri_bytes(uri, what):
    head, sep, payload = uri.partition(",")
    if not sep or ";base64" not in head:
        raise SkelexError(f"{what}: a data URI that is not base64 ('{uri[:40]}...').")
    try:
        return base64.b64decode(payload, validate=True)
    except (binascii.Error, ValueError):
        raise SkelexError(f"{what}: a data URI whose base64 is corrupt.") from None


def _idx(v, n, what):
    if not isinstance(v, int) or isinstance(v, bool) or not 0 <= v < n:
        raise SkelexError(f"{what} refers to {v!r}, not one of the {n} defined.")
    return v


def _uint(v, what, default=None):
    if v is None and default is not None:
        return default
    if not isinstance(v, int) or isinstance(v, bool) or v < 0:
        raise SkelexError(f"{what} is {v!r}, not a count.")
    return v


def gltf_document(data, name, folder, binary):
    """Check a glTF/GLB document and its references; return what a loader needs.

    Checks the container, every buffer (embedded, data URI or file in the
    folder, each at least its declared ``byteLength``), buffer view and
    accessor bounds, image references (same rule as buffers, never read), the
    node tree (no cycle, no node with two parents) and the vertices and faces
    the scenes build through instancing.

    Returns
    -------
    doc : dict
        The parsed JSON.
    buffers : dict
        ``uri -> bytes`` for the external and data-URI buffers.
    """
    if binary:
        js, binc = _glb_chunks(data, name)
    else:
        js, binc = data, None
    try:
        doc = json.loads(js.decode("utf-8"))
    except RecursionError:
        raise SkelexError(f"{name}: the glTF JSON is nested too deeply (corrupt).") from None
    except (UnicodeDecodeError, ValueError) as exc:
        raise SkelexError(f"{name}: the glTF JSON is corrupt ({str(exc).splitlines()[0][:80]}).") from None
    if not isinstance(doc, dict):
        raise SkelexError(f"{name}: the glTF JSON is not an object.")

    def arr(key):
        v = doc.get(key, [])
        if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
            raise SkelexError(f"{name}: glTF '{key}' is not a list of objects.")
        return v

    buffers, views, accessors = arr("buffers"), arr("bufferViews"), arr("accessors")
    meshes, nodes, scenes, images = arr("meshes"), arr("nodes"), arr("scenes"), arr("images")
    resolved, sizes = {}, []
    for i, b in enumerate(buffers):
        what = f"{name}: buffer {i}"
        length = _uint(b.get("byteLength"), f"{what}'s byteLength")
        uri = b.get("uri")
        if uri is None:
            if not (binary and i == 0 and binc is not None):
                raise SkelexError(f"{what} has no URI and no embedded data.")
            held = binc[1]
        elif not isinstance(uri, str):
            raise SkelexError(f"{what}'s URI is not a string.")
        elif uri.startswith("data:"):
            blob = _data_uri_bytes(uri, what)
            resolved[uri] = blob
            held = len(blob)
        else:
            p = reference_path(uri, folder, what)
            blob = read_regular(p, MAX_REFERENCE_BYTES, base=folder, what=f"{what} ('{uri[:60]}')")
            resolved[uri] = blob
            held = len(blob)
        if held < length:
            raise SkelexError(f"{what} is truncated: it declares {length:,} bytes, holds {held:,}.")
        sizes.append(length)
    for i, v in enumerate(views):
        what = f"{name}: bufferView {i}"
        b = _idx(v.get("buffer"), len(buffers), f"{what}'s buffer")
        off = _uint(v.get("byteOffset"), f"{what}'s byteOffset", 0)
        n = _uint(v.get("byteLength"), f"{what}'s byteLength")
        if off + n > sizes[b]:
            raise SkelexError(f"{what} runs past its buffer ({off:,} + {n:,} > {sizes[b]:,} bytes).")
    for i, a in enumerate(accessors):
        what = f"{name}: accessor {i}"
        n = _uint(a.get("count"), f"{what}'s count")
        ct, ty = a.get("componentType"), a.get("type")
        if ct not in _COMPONENT or ty not in _TYPE:
            raise SkelexError(f"{what} has an unknown type ({ct!r}, {ty!r}).")
        if n > MAX_FACES * 3:
            raise SkelexError(f"{what} declares {n:,} elements, more than a scan may have.")
        elem = _COMPONENT[ct] * _TYPE[ty]
        if "sparse" in a:
            raise SkelexError(f"{what} is sparse; sparse accessors are not read (re-export the scan).")
        if "bufferView" in a:
            vw = views[_idx(a["bufferView"], len(views), f"{what}'s bufferView")]
            off = _uint(a.get("byteOffset"), f"{what}'s byteOffset", 0)
            stride = _uint(vw.get("byteStride"), f"{what}'s byteStride", 0) or elem
            need = off + (stride * (n - 1) + elem if n else 0)
            if need > vw["byteLength"]:
                raise SkelexError(f"{what} runs past its bufferView: {n:,} elements need {need:,} bytes, "
                                  f"the view holds {vw['byteLength']:,} (truncated or corrupt).")
        elif n:
            raise SkelexError(f"{what} has no data (no bufferView).")
    for i, img in enumerate(images):
        what = f"{name}: image {i}"
        uri = img.get("uri")
        if uri is None:
            if "bufferView" in img:
                _idx(img["bufferView"], len(views), f"{what}'s bufferView")
            continue
        if not isinstance(uri, str):
            raise SkelexError(f"{what}'s URI is not a string.")
        if uri.startswith("data:"):
            if "," not in uri:
                raise SkelexError(f"{what}: a data URI without data.")
            continue
        reference_path(uri, folder, what)  # never read here; Blender's importer may
    mesh_counts = []
    for i, m in enumerate(meshes):
        prims = m.get("primitives", [])
        if not isinstance(prims, list):
            raise SkelexError(f"{name}: mesh {i}'s primitives are not a list.")
        nv = nf = 0
        for j, p in enumerate(prims):
            what = f"{name}: mesh {i} primitive {j}"
            if not isinstance(p, dict) or not isinstance(p.get("attributes", {}), dict):
                raise SkelexError(f"{what} is not an object with attributes.")
            for key, acc in p.get("attributes", {}).items():
                _idx(acc, len(accessors), f"{what}'s {key}")
            pa = p.get("attributes", {}).get("POSITION")
            cnt = accessors[pa]["count"] if pa is not None else 0
            nv += cnt
            if "indices" in p:
                nf += accessors[_idx(p["indices"], len(accessors), f"{what}'s indices")]["count"] // 3
            else:
                nf += cnt // 3
            for t, target in enumerate(p.get("targets", []) or []):
                if isinstance(target, dict):
                    for key, acc in target.items():
                        _idx(acc, len(accessors), f"{what}'s morph target {t} {key}")
        mesh_counts.append((nv, nf))
    parent = {}
    for i, nd in enumerate(nodes):
        what = f"{name}: node {i}"
        if "mesh" in nd:
            _idx(nd["mesh"], len(meshes), f"{what}'s mesh")
        ch = nd.get("children", [])
        if not isinstance(ch, list):
            raise SkelexError(f"{what}'s children are not a list.")
        for c in ch:
            _idx(c, len(nodes), f"{what}'s child")
            if c == i:
                raise SkelexError(f"{name}: node {i} is its own child (a node cycle); the scene graph is corrupt.")
            if c in parent:
                raise SkelexError(f"{name}: node {c} has two parents (nodes {parent[c]} and {i}); a glTF scene "
                                  "graph must be a tree (the file is corrupt or an instancing bomb).")
            parent[c] = i
        inst = nd.get("extensions", {}).get("EXT_mesh_gpu_instancing") if isinstance(nd.get("extensions"), dict) \
            else None
        if inst is not None:
            raise SkelexError(f"{what} uses GPU instancing (EXT_mesh_gpu_instancing); a scan is one mesh, "
                              "re-export it without instancing.")
    for i in range(len(nodes)):  # a chain of parents that comes back: a cycle without a root
        seen, j = set(), i
        while j in parent:
            if j in seen:
                raise SkelexError(f"{name}: the nodes {sorted(seen)[:6]} form a cycle; the scene graph is corrupt.")
            seen.add(j)
            j = parent[j]
    if doc.get("scene") is not None:
        _idx(doc.get("scene"), len(scenes), f"{name}: the default scene")
    total_v = total_f = 0
    for s, sc in enumerate(scenes):
        roots = sc.get("nodes", [])
        if not isinstance(roots, list):
            raise SkelexError(f"{name}: scene {s}'s nodes are not a list.")
        stack = []
        for r in roots:
            _idx(r, len(nodes), f"{name}: scene {s}'s node")
            if r in parent:
                raise SkelexError(f"{name}: scene {s} lists node {r} as a root, but it is a child of node "
                                  f"{parent[r]}; the scene graph is corrupt.")
            stack.append(r)
        while stack:
            j = stack.pop()
            if "mesh" in nodes[j]:
                nv, nf = mesh_counts[nodes[j]["mesh"]]
                total_v += nv
                total_f += nf
            stack.extend(nodes[j].get("children", []))
        if total_v > MAX_VERTICES or total_f > MAX_FACES:
            raise SkelexError(f"{name}: its scenes would build {total_v:,} vertices and {total_f:,} faces "
                              f"through node instancing, more than the {MAX_VERTICES:,} vertices a scan may "
                              "have; decimate it or export one mesh.")
    return doc, resolved


# ----------------------------------------------------------------------------- outputs

def _describe_output_problem(path):
    """A reason ``path`` cannot be written as a file, or None."""
    if path.endswith(("/", os.sep)):
        return "is a folder path, not a file"
    if os.path.islink(path):
        try:
            os.stat(path)
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                return "is a symbolic link loop"
            # a dangling link: written through to its target
    real = os.path.realpath(path)
    if os.path.lexists(real):
        try:
            st = os.stat(real)
        except OSError as exc:
            return f"cannot be checked ({exc.strerror})"
        if stat.S_ISDIR(st.st_mode):
            return "is a directory"
        if not stat.S_ISREG(st.st_mode):
            return f"is {_kind(st.st_mode)}; an output replaces regular files only"
    folder = os.path.dirname(real)
    probe = folder
    while not os.path.lexists(probe):
        parent = os.path.dirname(probe)
        if parent == probe:
            break
        probe = parent
    if not os.path.isdir(probe):
        return f"cannot be written: '{probe}' is a file, not a folder"
    if not os.access(probe, os.W_OK | os.X_OK):
        return f"cannot be written: the folder '{probe}' is read-only or not yours"
    if probe == folder:
        try:
            import tempfile

            fd, tmp = tempfile.mkstemp(prefix=".skelex-probe-", dir=folder)
            os.close(fd)
            os.unlink(tmp)
        except OSError as exc:
            return f"cannot be written: the folder '{folder}' refuses new files ({exc.strerror})"
    return None


def _same(a, b):
    try:
        if os.path.exists(a) and os.path.exists(b) and os.path.samefile(a, b):
            return True
    except OSError:
        pass
    return os.path.normcase(os.path.realpath(a)) == os.path.normcase(os.path.realpath(b))


def check_outputs(outputs, inputs=()):
    """Check output paths before any work.

    An output is refused when it is one of the inputs (the same path, the same
    file through a symbolic or a hard link), another output of the same run, a
    directory, a device, a FIFO or a socket, under a file, or in a read-only
    folder.  An output that is a symbolic link is written through to its
    target (the link stays).

    Parameters
    ----------
    outputs : dict
        ``option -> path`` (e.g. ``{"-o": "out.json", "--labels": ...}``);
        None values are skipped.
    inputs : iterable of str
        Files the run reads (the scan, its referenced files, side inputs).

    Returns
    -------
    targets : dict
        ``option -> resolved path`` written to.

    Raises
    ------
    SkelexError
    """
    targets = {}
    for opt, path in outputs.items():
        if path is None:
            continue
        path = os.fspath(path)
        why = _describe_output_problem(os.path.abspath(path) + (os.sep if path.endswith(("/", os.sep)) else ""))
        if why:
            raise SkelexError(f"{opt} '{path}' {why}.")
        for inp in inputs:
            if inp and _same(path, inp):
                raise SkelexError(f"{opt} '{path}' is an input of this run ('{inp}'); "
                                  "refusing to overwrite it.")
        for o2, t2 in targets.items():
            if _same(path, t2):
                raise SkelexError(f"{opt} '{path}' is also the {o2} output; give each output its own file.")
        targets[opt] = os.path.realpath(path)
    return targets


def scan_inputs(path):
    """The files a scan reads: itself and (glTF) its external buffers and images, resolved.

    Best effort for the overwrite check; an unreadable file gives just itself.
    """
    path = os.path.abspath(os.fspath(path))
    files = [path]
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".gltf", ".glb"):
        return files
    try:
        folder = os.path.dirname(path)
        real, size = check_regular(path)
        if ext == ".gltf" and size < 64 << 20:
            doc = json.loads(read_regular(path, 64 << 20))
        elif ext == ".glb" and size >= 20:
            with open(real, "rb") as fh:
                head = fh.read(20)
                n = struct.unpack("<I", head[12:16])[0]
                doc = json.loads(fh.read(min(n, 64 << 20)))
        else:
            return files
        for key in ("buffers", "images"):
            for item in doc.get(key, []) or []:
                uri = item.get("uri") if isinstance(item, dict) else None
                if isinstance(uri, str) and not uri.startswith("data:"):
                    files.append(os.path.join(folder, urllib.parse.unquote(uri)))
    except (SkelexError, OSError, ValueError, RecursionError, struct.error, AttributeError, TypeError):
        pass
    return files
