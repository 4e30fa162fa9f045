"""Reading meshes and writing outputs atomically (bpy-free)."""
import json
import os
import tempfile

import numpy as np

from .errors import SkelexError

SUPPORTED_EXTENSIONS = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")


def load_mesh(path):
    """Read a triangle mesh from OBJ, PLY, STL, OFF, glTF or GLB.

    The input vertex order is kept (no merging or re-ordering), so labels and
    weights computed on the returned arrays map one-to-one to the file.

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
        Missing, empty, unreadable or face-less files, unknown extensions.
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in SUPPORTED_EXTENSIONS:
        raise SkelexError(
            f"'{os.path.basename(path)}': unsupported file type '{ext or '(none)'}'; "
            f"use one of {', '.join(SUPPORTED_EXTENSIONS)}."
        )
    if not os.path.isfile(path):
        raise SkelexError(f"'{path}': no such file.")
    if os.path.getsize(path) == 0:
        raise SkelexError(f"'{os.path.basename(path)}' is empty (0 bytes).")
    try:
        import trimesh
    except ImportError as exc:  # pragma: no cover - dependency missing
        raise SkelexError("reading mesh files needs the 'trimesh' package (pip install trimesh).") from exc
    try:
        loaded = trimesh.load(path, process=False, maintain_order=True)
    except Exception as exc:  # trimesh raises many types on bad bytes
        raise SkelexError(
            f"'{os.path.basename(path)}' could not be read as {ext[1:].upper()}: {exc}. "
            "The file may be truncated or not a mesh; re-export it from your scanning software."
        ) from None
    V, F = _to_arrays(loaded, path)
    return V, F


def _to_arrays(loaded, path):
    import trimesh

    name = os.path.basename(path)
    if isinstance(loaded, trimesh.Scene):
        geoms = []
        for node in loaded.graph.nodes_geometry:
            transform, gname = loaded.graph[node]
            g = loaded.geometry[gname]
            if isinstance(g, trimesh.Trimesh) and len(g.faces):
                verts = trimesh.transformations.transform_points(np.asarray(g.vertices), transform)
                geoms.append((verts, np.asarray(g.faces)))
        if not geoms:
            raise SkelexError(f"'{name}' holds no triangle mesh (a point cloud or an empty scene); a mesh with faces is needed.")
        Vs, Fs, off = [], [], 0
        for verts, faces in geoms:
            Vs.append(verts)
            Fs.append(faces + off)
            off += len(verts)
        return np.vstack(Vs).astype(np.float64), np.vstack(Fs).astype(np.int64)
    if isinstance(loaded, trimesh.Trimesh):
        V = np.asarray(loaded.vertices, dtype=np.float64)
        F = np.asarray(loaded.faces, dtype=np.int64)
        if len(V) == 0:
            raise SkelexError(f"'{name}' has no vertices.")
        if F.size == 0:
            raise SkelexError(f"'{name}' has no faces (a point cloud?); a triangle mesh is needed.")
        return V, F.reshape(-1, 3)
    if isinstance(loaded, trimesh.PointCloud):
        raise SkelexError(f"'{name}' is a point cloud with no faces; mesh it first (e.g. Poisson reconstruction).")
    raise SkelexError(f"'{name}' holds no triangle mesh.")


def _public_mode(path):
    """Give a temporary file the permissions a plain ``open`` would (mkstemp makes 0600)."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, 0o666 & ~umask)


def _atomic_write(path, write_fn, mode):
    path = os.fspath(path)
    d = os.path.dirname(os.path.abspath(path))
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
    """Write ``data`` as indented JSON atomically (temporary file + rename)."""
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
        self.path = os.fspath(path)

    def __enter__(self):
        d = os.path.dirname(os.path.abspath(self.path))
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
