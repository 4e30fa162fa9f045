"""Output paths (checked before any work) and the files a scan reads."""
import errno
import json
import os
import stat
import struct
import urllib.parse

from ..errors import SkelexError
from .files import _kind, check_regular, read_regular
from .limits import MAX_GLTF_JSON_BYTES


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
        if ext == ".gltf" and size < MAX_GLTF_JSON_BYTES:
            doc = json.loads(read_regular(path, MAX_GLTF_JSON_BYTES))
        elif ext == ".glb" and size >= 20:
            with open(real, "rb") as fh:
                head = fh.read(20)
                n = struct.unpack("<I", head[12:16])[0]
                doc = json.loads(fh.read(min(n, MAX_GLTF_JSON_BYTES)))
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
