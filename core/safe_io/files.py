"""Regular files and references: no FIFO, device or link leading out of the scan's folder."""
import errno
import os
import re
import stat
import urllib.parse

from ..errors import SkelexError
from .limits import READ_CHUNK_BYTES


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
            b = os.read(fd, min(left, READ_CHUNK_BYTES))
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
