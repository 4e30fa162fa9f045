"""Reading meshes and writing outputs atomically (bpy-free)."""
import io
import json
import os
import tempfile
import warnings

import numpy as np

from . import safe_io
from .errors import SkelexError

SUPPORTED_EXTENSIONS = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")


def load_mesh(path):
    """Read a triangle mesh from OBJ, PLY, STL, OFF, glTF or GLB.

    The input vertex order is kept (no merging or re-ordering), so labels and
    weights computed on the returned arrays map one-to-one to the file.

    The file is untrusted (:mod:`.safe_io`): only a regular file in its folder
    is read (a symbolic link only when it resolves there), every count its
    header declares is checked against its size before any array is built, and
    a glTF's buffers are read only from its own folder or below (its images
    never).  The arrays are then checked: finite coordinates of sane
    magnitude, face indices in range for their own mesh.

    Parameters
    ----------
    path : str
        Mesh file.

    Returns
    -------
    V : (n, 3) float64
    F : (m, 3) int64

    Raises
    ------
    SkelexError
        Missing, empty, unreadable, truncated, inconsistent or face-less files,
        references leading outside the folder, unknown extensions.
    """
    path = os.path.abspath(os.fspath(path))
    ext = os.path.splitext(path)[1].lower()
    name = os.path.basename(path)
    if ext not in SUPPORTED_EXTENSIONS:
        raise SkelexError(
            f"'{name}': unsupported file type '{ext or '(none)'}'; "
            f"use one of {', '.join(SUPPORTED_EXTENSIONS)}."
        )
    data, header = read_scan(path, header=True)
    simple = read_simple(data, ext, header)
    if simple is not None:
        _check_arrays(*simple, name)
        return simple
    try:
        import trimesh
    except ImportError as exc:  # pragma: no cover - dependency missing
        raise SkelexError("reading mesh files needs the 'trimesh' package (pip install trimesh).") from exc
    resolver = None
    if ext in (".gltf", ".glb"):
        _, buffers = safe_io.gltf_document(data, f"'{name}'", os.path.dirname(path), binary=ext == ".glb")
        resolver = _Buffers(buffers, name)
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")  # overflow casts etc.: the arrays are checked below
            loaded = trimesh.load(io.BytesIO(data), file_type=ext[1:], resolver=resolver, process=False,
                                  maintain_order=True, skip_materials=True)
    except SkelexError:
        raise
    except RecursionError:
        raise SkelexError(f"'{name}' could not be read as {ext[1:].upper()}: its structure is nested too deeply "
                          "(corrupt).") from None
    except MemoryError:
        raise
    except Exception as exc:  # trimesh raises many types on bad bytes
        msg = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise SkelexError(
            f"'{name}' could not be read as {ext[1:].upper()}: {msg}. "
            "The file may be truncated or not a mesh; re-export it from your scanning software."
        ) from None
    V, F = _to_arrays(loaded, path)
    return V, F


def read_scan(path, header=False):
    """The bytes of a scan file, after the file and header checks of :mod:`.safe_io`.

    Parameters
    ----------
    path : str
    header : bool
        Also return the header the checks parsed.

    Returns
    -------
    data : bytes
    header : safe_io.PlyHeader or None
        With ``header=True`` only: a PLY file's parsed header, None for other formats.

    Raises
    ------
    SkelexError
    """
    path = os.path.abspath(os.fspath(path))
    data = safe_io.read_regular(path, safe_io.MAX_FILE_BYTES)
    if len(data) == 0:
        raise SkelexError(f"'{os.path.basename(path)}' is empty (0 bytes).")
    parsed = safe_io.check_scan(path, data)
    return (data, parsed) if header else data


_PLY_DTYPES = {"char": "i1", "uchar": "u1", "int8": "i1", "uint8": "u1", "short": "i2", "ushort": "u2",
               "int16": "i2", "uint16": "u2", "int": "i4", "uint": "u4", "int32": "i4", "uint32": "u4",
               "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}
#: vertex properties that make trimesh split vertices by texture coordinate (not read here)
_PLY_TEXCOORDS = {"texture_u", "texture_v", "u", "v", "s", "t", "texcoord"}
#: the PLY formats read with numpy, and their byte order
_PLY_ORDER = {"binary_little_endian": "<", "binary_big_endian": ">"}


def read_simple(data, ext, header=None):
    """``(V (n, 3) float64, F (m, 3) int64)`` of a checked scan in one of the plain layouts
    scanners write, read with numpy: a binary PLY of vertices (x, y, z and any other
    scalars but texture coordinates) then triangles (one index list), or an OBJ of
    ``v x y z`` and ``f a b c`` lines (and comments); the same arrays, to the bit, as
    trimesh gives (``tests/test_mesh_io.py``).  None for anything else: trimesh reads it
    (importing trimesh costs 0.1-0.3 s of start-up).

    Parameters
    ----------
    data : bytes
        The whole file, checked (:func:`read_scan`).
    ext : str
        Its extension (``".ply"``, ``".obj"``, ...).
    header : safe_io.PlyHeader, optional
        A PLY file's header as the checks parsed it (``read_scan(path, header=True)``);
        without it a PLY is left to trimesh.
    """
    try:
        if ext == ".ply":
            return _simple_ply(data, header) if header is not None else None
        if ext == ".obj":
            return _simple_obj(data)
    except (ValueError, TypeError, IndexError, UnicodeDecodeError):
        return None
    return None


def _simple_ply(data, header):
    """A binary PLY of the plain layout (:func:`read_simple`) read with numpy, from the
    header ``safe_io`` parsed; None for any other layout."""
    body, order = header.body, _PLY_ORDER.get(header.fmt)
    # (one header line only, one format line before the elements: as trimesh reads it)
    if order is None or not header.format_first or data.count(b"end_header", 0, body) != 1:
        return None
    elements = header.elements
    if [e[0] for e in elements] != ["vertex", "face"] or not elements[0][1] or not elements[1][1]:
        return None
    (_, n, vprops), (_, m, fprops) = elements
    names = [p[-1] for p in vprops]
    if (any(p[0] != "scalar" for p in vprops) or len(set(names)) != len(names)
            or not {"x", "y", "z"} <= set(names) or _PLY_TEXCOORDS & set(names)):
        return None
    if (len(fprops) != 1 or fprops[0][0] != "list"
            or fprops[0][3] not in ("vertex_indices", "vertex_index")):
        return None
    ctype, itype = _PLY_DTYPES[fprops[0][1]], _PLY_DTYPES[fprops[0][2]]
    if itype[0] == "f" or ctype[0] == "f":
        return None
    vdt = np.dtype([(nm, order + _PLY_DTYPES[p[1]]) for p, nm in zip(vprops, names)])
    k = int(np.frombuffer(data, order + ctype, 1, body + n * vdt.itemsize)[0])
    if k != 3:  # (safe_io checked that every face lists as many as the first)
        return None
    fdt = np.dtype([("k", order + ctype), ("i", order + itype, (3,))])
    vert = np.frombuffer(data, vdt, n, body)
    face = np.frombuffer(data, fdt, m, body + n * vdt.itemsize)
    V = np.column_stack([vert[c] for c in "xyz"]).astype(np.float64)
    return V, face["i"].astype(np.int64)


def _simple_obj(data):
    # the numbers are parsed as trimesh parses them (numpy's text reader on the joined
    # values), so the doubles are the same
    if not data.isascii() or b"\\" in data or b"+e" in data or b"-e" in data or b"/" in data:
        return None
    text = data.decode("ascii").replace("\r\n", "\n")
    if "\r" in text:
        return None
    vs, fs = [], []
    for line in text.split("\n"):
        if line.startswith("v "):
            vs.append(line[2:])
        elif line.startswith("f "):
            fs.append(line[2:])
        elif line.strip() and not line.startswith("#"):
            return None  # (vt, vn, o, g, usemtl, ...: trimesh's reading)
    if not vs or not fs or len(vs[0].split()) != 3 or not all(len(f.split()) == 3 for f in fs):
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # (numpy warns where a value does not parse: not read here)
        V = np.fromstring(" ".join(vs), sep=" ", dtype=np.float64)
        F = np.fromstring(" ".join(f.strip() for f in fs), sep=" ", dtype=np.int64)
    if V.size != 3 * len(vs) or F.size != 3 * len(fs) or F.min() < 1 or F.max() > len(vs):
        return None  # (trimesh's reading, or its message)
    return V.reshape(-1, 3), F.reshape(-1, 3) - 1


class _Buffers:
    """A trimesh resolver serving only the glTF buffers :func:`safe_io.gltf_document` checked and read."""

    def __init__(self, buffers, name):
        self.buffers, self.name = buffers, name

    def get(self, key):
        if key in self.buffers:
            return self.buffers[key]
        raise SkelexError(f"'{self.name}' refers to '{str(key)[:80]}', which was not checked; not read.")

    __getitem__ = get

    def keys(self):
        return list(self.buffers)

    def namespaced(self, namespace):
        raise SkelexError(f"'{self.name}': nested references are not read.")

    def write(self, name, data):
        raise SkelexError("a scan is never written to.")


def _check_arrays(V, F, name, n_own=None):
    """Finite coordinates of sane magnitude, integer faces in range (of their own mesh)."""
    if V.ndim != 2 or V.shape[1] != 3:
        raise SkelexError(f"'{name}' has vertices of shape {V.shape}; 3D points are needed.")
    finite = np.isfinite(V)
    if not finite.all():
        bad = int((~finite).any(axis=1).sum())
        raise SkelexError(f"'{name}': {bad:,} vertices have NaN or infinite coordinates (or beyond the float "
                          "range of the file); repair or re-export the scan.")
    big = float(np.abs(V).max()) if V.size else 0.0
    if big > safe_io.MAX_COORDINATE:
        raise SkelexError(f"'{name}' has coordinates up to {big:.3g}, beyond {safe_io.MAX_COORDINATE:.0e} in any "
                          "length unit: the file is corrupt.")
    if F.size:
        lo, hi = int(F.min()), int(F.max())
        n = len(V) if n_own is None else n_own
        if lo < 0 or hi >= n:
            raise SkelexError(f"'{name}': face indices out of range (min {lo:,}, max {hi:,}, {n:,} vertices): "
                              "the file is corrupt.")


def _to_arrays(loaded, path):
    import trimesh

    name = os.path.basename(path)
    if isinstance(loaded, trimesh.Scene):
        geoms = []
        for node in loaded.graph.nodes_geometry:
            transform, gname = loaded.graph[node]
            g = loaded.geometry[gname]
            if isinstance(g, trimesh.Trimesh) and len(g.faces):
                _check_arrays(np.asarray(g.vertices, dtype=np.float64), np.asarray(g.faces), name)
                if not np.all(np.isfinite(transform)):
                    raise SkelexError(f"'{name}': a node's transform is not finite (corrupt).")
                verts = trimesh.transformations.transform_points(np.asarray(g.vertices), transform)
                geoms.append((verts, np.asarray(g.faces)))
        if not geoms:
            raise SkelexError(f"'{name}' holds no triangle mesh (a point cloud or an empty scene); a mesh with faces is needed.")
        Vs, Fs, off = [], [], 0
        for verts, faces in geoms:
            Vs.append(verts)
            Fs.append(faces + off)
            off += len(verts)
        V, F = np.vstack(Vs).astype(np.float64), np.vstack(Fs).astype(np.int64)
        _check_arrays(V, F, name)
        return V, F
    if isinstance(loaded, trimesh.Trimesh):
        V = np.asarray(loaded.vertices, dtype=np.float64)
        F = np.asarray(loaded.faces, dtype=np.int64)
        if len(V) == 0:
            raise SkelexError(f"'{name}' has no vertices.")
        if F.size == 0:
            raise SkelexError(f"'{name}' has no faces (a point cloud?); a triangle mesh is needed.")
        F = F.reshape(-1, 3)
        _check_arrays(V, F, name)
        return V, F
    if isinstance(loaded, trimesh.PointCloud):
        raise SkelexError(f"'{name}' is a point cloud with no faces; mesh it first (e.g. Poisson reconstruction).")
    raise SkelexError(f"'{name}' holds no triangle mesh.")


def _public_mode(path):
    """Give a temporary file the permissions a plain ``open`` would (mkstemp makes 0600)."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, 0o666 & ~umask)


def _atomic_write(path, write_fn, mode):
    path = os.path.realpath(os.fspath(path))  # a symbolic link is written through to its target
    d = os.path.dirname(path)
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".skelex-", suffix=os.path.splitext(path)[1], dir=d)
    try:
        with os.fdopen(fd, mode) as fh:
            write_fn(fh)
        _public_mode(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_json(path, data):
    """Write ``data`` as indented JSON atomically (temporary file + rename).

    A path that is a symbolic link is written through to its target (the link
    stays); check outputs first with :func:`safe_io.check_outputs`.
    """
    _atomic_write(path, lambda fh: json.dump(data, fh, indent=1), "w")


def write_npy(path, array):
    """Write a numpy array atomically."""
    _atomic_write(path, lambda fh: np.save(fh, np.asarray(array)), "wb")


def atomic_path(path):
    """Context helper: a temporary path in the same folder, renamed onto ``path`` on success.

    Examples
    --------
    >>> with atomic_path("out.png") as tmp:   # doctest: +SKIP
    ...     fig.savefig(tmp)
    """
    return _AtomicPath(path)


class _AtomicPath:
    def __init__(self, path):
        self.path = os.path.realpath(os.fspath(path))  # through a symbolic link to its target

    def __enter__(self):
        d = os.path.dirname(self.path)
        os.makedirs(d, exist_ok=True)
        fd, self.tmp = tempfile.mkstemp(prefix=".skelex-", suffix=os.path.splitext(self.path)[1], dir=d)
        os.close(fd)
        return self.tmp

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            _public_mode(self.tmp)
            os.replace(self.tmp, self.path)
        elif os.path.exists(self.tmp):
            os.unlink(self.tmp)
        return False
