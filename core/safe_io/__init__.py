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

The checks by concern: :mod:`.files` (regular files, references), :mod:`.ply`,
:mod:`.formats` (STL, OFF, OBJ), :mod:`.fbx`, :mod:`.gltf`, :mod:`.outputs`; the limits
in :mod:`.limits`.
"""
import os

from .files import check_regular, read_regular, reference_path
from .fbx import MAX_FBX_ARRAY_BYTES, check_fbx
from .formats import check_obj, check_off, check_stl
from .gltf import gltf_document
from .limits import (MAX_COORDINATE, MAX_FACES, MAX_FILE_BYTES, MAX_MTL_BYTES, MAX_REFERENCE_BYTES,
                     MAX_VERTICES)
from .outputs import check_outputs, scan_inputs
from .ply import PlyHeader, check_ply, parse_ply_header, read_ply_header

__all__ = ["check_regular", "read_regular", "reference_path", "check_scan", "parse_ply_header", "read_ply_header",
           "PlyHeader", "check_ply",
           "check_stl", "check_off", "check_obj", "check_fbx", "gltf_document", "check_outputs", "scan_inputs",
           "MAX_VERTICES", "MAX_FACES", "MAX_FILE_BYTES", "MAX_REFERENCE_BYTES", "MAX_MTL_BYTES",
           "MAX_COORDINATE", "MAX_FBX_ARRAY_BYTES"]


def check_scan(path, data):
    """Check the bytes of a scan against what its header declares.

    Parameters
    ----------
    path : str
        The scan's path (its extension selects the format, its folder the
        references allowed).
    data : bytes
        The whole file.

    Returns
    -------
    PlyHeader or None
        The parsed header of a PLY file (:func:`read_ply_header`), None for the others.

    Raises
    ------
    SkelexError
    """
    ext = os.path.splitext(path)[1].lower()
    name = f"'{os.path.basename(path)}'"
    folder = os.path.dirname(os.path.abspath(path))
    if ext == ".ply":
        return check_ply(data, name)
    if ext == ".stl":
        check_stl(data, name)
    elif ext == ".off":
        check_off(data, name)
    elif ext == ".obj":
        check_obj(data, name, folder)
    elif ext in (".gltf", ".glb"):
        gltf_document(data, name, folder, binary=ext == ".glb")
    elif ext == ".fbx":
        check_fbx(data, name, folder)
    return None
