"""Binary FBX: node records, arrays (decompressed sizes) and texture paths."""
import os
import stat
import struct

from ..errors import SkelexError
from .files import _kind
from .limits import MAX_FBX_DEPTH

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
    reader = _FbxRecords(data, name, folder or ".")
    pos = 27
    while True:
        nxt = reader.element(pos, 0)
        if nxt is None:
            return
        pos = nxt


class _FbxRecords:
    """The record walk of :func:`check_fbx` over one file's bytes (the total array size
    it has met so far bounds the next ones)."""

    def __init__(self, data, name, folder):
        version = struct.unpack_from("<I", data, 23)[0]
        self.head = struct.Struct("<QQQB" if version >= 7500 else "<IIIB")
        self.sentinel = 25 if version >= 7500 else 13
        self.data, self.name, self.folder, self.total = data, name, folder, 0

    def corrupt(self, what, pos):
        return SkelexError(f"{self.name} is truncated or corrupt: {what} at byte {pos:,} of {len(self.data):,}.")

    def element(self, pos, depth):
        """The end of the record at ``pos`` (its properties and nested records checked),
        or None at a null record."""
        data, head, corrupt = self.data, self.head, self.corrupt
        if depth > MAX_FBX_DEPTH:
            raise corrupt(f"records nested more than {MAX_FBX_DEPTH} deep", pos)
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
            p = self._property(p, end, key)
            if p > end:
                raise corrupt("a property runs past its record", p)
        if p < end:  # nested records, then a sentinel of zeros
            sub_end = end - self.sentinel
            while p < sub_end:
                nxt = self.element(p, depth + 1)
                if nxt is None:
                    raise corrupt("an empty record inside a record", p)
                p = nxt
            if p != sub_end or data[sub_end:end] != b"\0" * self.sentinel:
                raise corrupt("a nested block does not end with its sentinel", p)
        return end

    def _property(self, p, end, key):
        """The end of the property at ``p`` of a record ending at ``end`` named ``key``."""
        data = self.data
        t = data[p]
        p += 1
        if t in _FBX_SCALARS:
            p += _FBX_SCALARS[t]
        elif t in (ord("S"), ord("R")):
            if p + 4 > end:
                raise self.corrupt("a string runs past its record", p)
            n = struct.unpack_from("<I", data, p)[0]
            val = data[p + 4:p + 4 + n]
            p += 4 + n
            if t == ord("S") and key in _FBX_PATHS and val:
                _fbx_texture(val, self.folder, self.name)
        elif t in _FBX_ARRAYS:
            p = self._array(t, p, end)
        else:
            raise self.corrupt(f"unknown property type {t!r}", p - 1)
        return p

    def _array(self, t, p, end):
        """The end of the array property of type ``t`` whose header is at ``p``: its data
        (decompressed) must hold exactly the elements it declares."""
        if p + 12 > end:
            raise self.corrupt("an array runs past its record", p)
        length, encoding, clen = struct.unpack_from("<III", self.data, p)
        p += 12
        blob = self.data[p:p + clen]
        p += clen
        need = length * _FBX_ARRAYS[t]
        self.total += need
        if self.total > MAX_FBX_ARRAY_BYTES:
            raise SkelexError(f"{self.name}: its arrays declare more than {MAX_FBX_ARRAY_BYTES >> 20:,} MB; "
                              "decimate the scan first.")
        if len(blob) != clen:
            raise self.corrupt("an array runs past the end", p)
        if encoding == 0:
            ok = clen == need
        elif encoding == 1:
            import zlib

            z = zlib.decompressobj()
            try:
                out = z.decompress(blob, need + 1)
            except zlib.error:
                raise self.corrupt("a compressed array does not decompress", p) from None
            ok = len(out) == need and not z.unconsumed_tail
        else:
            ok = False
        if not ok:
            raise self.corrupt(f"an array of {length:,} elements holds another amount of data "
                               "(or a compression bomb)", p)
        return p


def _fbx_texture(raw, folder, name):
    path = raw.decode("utf-8", "replace")
    cand = path if os.path.isabs(path) else os.path.join(folder, path)
    try:
        st = os.stat(cand)
    except (OSError, ValueError):
        return  # a texture on another machine: Blender keeps the path, reads nothing
    if not stat.S_ISREG(st.st_mode):
        raise SkelexError(f"{name}: a texture refers to '{path[:80]}', which is {_kind(st.st_mode)}.")
