"""PLY: the header and the data it declares (binary and ASCII)."""
import re
from typing import NamedTuple

import numpy as np

from ..errors import SkelexError
from .limits import MAX_FACES, MAX_PLY_HEADER_BYTES, MAX_PLY_LIST, MAX_VERTICES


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


def _element_word(name):
    return {"vertex": "vertices", "face": "faces"}.get(name, f"'{name}' elements")


class PlyHeader(NamedTuple):
    """A PLY header as :func:`read_ply_header` parsed it.

    Attributes
    ----------
    fmt : str
        'ascii', 'binary_little_endian' or 'binary_big_endian'.
    elements : list of (name, count, props)
        ``props`` is a list of ('scalar', type, name) or ('list', count_type, item_type, name).
    body : int
        Offset of the first data byte.
    format_first : bool
        Whether the header has exactly one format line, before every element (the plain
        layout ``core.mesh_io`` reads with numpy; anything else is left to trimesh).
    """

    fmt: str
    elements: list
    body: int
    format_first: bool


def parse_ply_header(data, name):
    """``(fmt, elements, body)``: the first three fields of :func:`read_ply_header`
    (see :class:`PlyHeader`)."""
    return read_ply_header(data, name)[:3]


def read_ply_header(data, name):
    """The PLY header of ``data`` (bytes), checked: :class:`PlyHeader`.

    Raises
    ------
    SkelexError
        Not a PLY file, bad header lines, counts beyond the limits.
    """
    if not data.startswith(b"ply"):
        raise SkelexError(f"{name} is not a PLY file (it does not start with 'ply').")
    end = re.search(rb"end_header[ \t]*\r?\n", data[:MAX_PLY_HEADER_BYTES])
    if end is None:
        raise SkelexError(f"{name}: the PLY header has no 'end_header' line (truncated or not a PLY file).")
    try:
        header = data[:end.start()].decode("ascii")
    except UnicodeDecodeError:
        raise SkelexError(f"{name}: the PLY header holds non-text bytes (not a PLY file).") from None
    fmt, elements, n_formats, format_first = _header_lines(header, name)
    counts = {e[0]: e[1] for e in elements}
    if "vertex" not in counts:
        raise SkelexError(f"{name}: the PLY header declares no vertices.")
    _count_limit(name, counts["vertex"], "vertices", MAX_VERTICES)
    _count_limit(name, counts.get("face", 0), "faces", MAX_FACES)
    for e, n, _ in elements:
        if e not in ("vertex", "face"):
            _count_limit(name, n, _element_word(e), MAX_FACES)
    return PlyHeader(fmt, elements, end.end(), n_formats == 1 and format_first)


def _header_lines(header, name):
    """The format, the elements, the number of format lines and whether the first came
    before every element, of the header text ``header`` (str, up to ``end_header``)."""
    n_formats, format_first = 0, False
    fmt, elements = None, []
    for line in header.splitlines()[1:]:
        tok = line.split()
        if not tok or tok[0] in ("comment", "obj_info"):
            continue
        if tok[0] == "format":
            if len(tok) < 2 or tok[1] not in ("ascii", "binary_little_endian", "binary_big_endian"):
                raise SkelexError(f"{name}: unknown PLY format line '{line.strip()}'.")
            fmt = tok[1]
            n_formats += 1
            format_first = format_first or (n_formats == 1 and not elements)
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
                elements[-1][2].append(("list", tok[2], tok[3], tok[4]))
            elif len(tok) == 3 and tok[1] in _PLY_TYPES:
                elements[-1][2].append(("scalar", tok[1], tok[2]))
            else:
                raise SkelexError(f"{name}: bad PLY property line '{line.strip()[:80]}'.")
        else:
            raise SkelexError(f"{name}: unknown PLY header line '{line.strip()[:80]}'.")
    if fmt is None:
        raise SkelexError(f"{name}: the PLY header has no format line.")
    return fmt, elements, n_formats, format_first


def _truncated(name, element, declared, held):
    return SkelexError(f"{name} is truncated: the header declares {declared:,} {_element_word(element)}, "
                       f"the file holds {held:,}.")


def check_ply(data, name):
    """Check a PLY file's data against its header (counts, sizes, list lengths).

    Returns
    -------
    PlyHeader
        The header (:func:`read_ply_header`).

    Raises
    ------
    SkelexError
        Counts beyond the limits or the file's size, truncated or extra data,
        binary faces of mixed sizes.
    """
    head = read_ply_header(data, name)
    fmt, elements, pos = head.fmt, head.elements, head.body
    if fmt == "ascii":
        _check_ply_ascii(data, pos, elements, name)
    else:
        _check_ply_binary(data, pos, elements, name, "<" if fmt == "binary_little_endian" else ">")
    return head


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
            if k < 0 or k > MAX_PLY_LIST:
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
