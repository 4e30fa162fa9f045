"""glTF and GLB: container, buffers, views, accessors, images, the node tree and instancing."""
import base64
import binascii
import json
import struct

from ..errors import SkelexError
from .files import read_regular, reference_path
from .limits import MAX_FACES, MAX_REFERENCE_BYTES, MAX_VERTICES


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
    doc, binc = _gltf_json(data, name, binary)
    buffers, views, accessors = (_gltf_list(doc, k, name) for k in ("buffers", "bufferViews", "accessors"))
    meshes, nodes, scenes, images = (_gltf_list(doc, k, name) for k in ("meshes", "nodes", "scenes", "images"))
    resolved, sizes = _gltf_buffers(buffers, name, folder, binary, binc)
    _gltf_views(views, len(buffers), sizes, name)
    _gltf_accessors(accessors, views, name)
    _gltf_images(images, len(views), folder, name)
    mesh_counts = _gltf_mesh_counts(meshes, accessors, name)
    parent = _gltf_parents(nodes, len(meshes), name)
    if doc.get("scene") is not None:
        _idx(doc.get("scene"), len(scenes), f"{name}: the default scene")
    _gltf_scene_counts(scenes, nodes, parent, mesh_counts, name)
    return doc, resolved


def _gltf_json(data, name, binary):
    """The parsed JSON object of a glTF (or GLB) document, and the GLB's binary chunk
    ``(offset, length)`` or None."""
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
    return doc, binc


def _gltf_list(doc, key, name):
    """The list of objects ``doc[key]`` (empty when absent)."""
    v = doc.get(key, [])
    if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
        raise SkelexError(f"{name}: glTF '{key}' is not a list of objects.")
    return v


def _gltf_buffers(buffers, name, folder, binary, binc):
    """Each buffer checked against its ``byteLength``: ``({uri: bytes}`` of the external
    and data-URI buffers, ``[byteLength, ...])``."""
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
    return resolved, sizes


def _gltf_views(views, n_buffers, sizes, name):
    """Every buffer view inside its buffer."""
    for i, v in enumerate(views):
        what = f"{name}: bufferView {i}"
        b = _idx(v.get("buffer"), n_buffers, f"{what}'s buffer")
        off = _uint(v.get("byteOffset"), f"{what}'s byteOffset", 0)
        n = _uint(v.get("byteLength"), f"{what}'s byteLength")
        if off + n > sizes[b]:
            raise SkelexError(f"{what} runs past its buffer ({off:,} + {n:,} > {sizes[b]:,} bytes).")


def _gltf_accessors(accessors, views, name):
    """Every accessor of a known type, not sparse, inside its buffer view."""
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


def _gltf_images(images, n_views, folder, name):
    """Every image's reference (buffer view, data URI or file in the folder; never read)."""
    for i, img in enumerate(images):
        what = f"{name}: image {i}"
        uri = img.get("uri")
        if uri is None:
            if "bufferView" in img:
                _idx(img["bufferView"], n_views, f"{what}'s bufferView")
            continue
        if not isinstance(uri, str):
            raise SkelexError(f"{what}'s URI is not a string.")
        if uri.startswith("data:"):
            if "," not in uri:
                raise SkelexError(f"{what}: a data URI without data.")
            continue
        reference_path(uri, folder, what)  # never read here; Blender's importer may


def _gltf_mesh_counts(meshes, accessors, name):
    """``[(vertices, faces), ...]`` of every mesh, its accessor references checked."""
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
    return mesh_counts


def _gltf_parents(nodes, n_meshes, name):
    """``{child: parent}`` of the node tree: no node its own child or with two parents,
    no cycle, no GPU instancing."""
    parent = {}
    for i, nd in enumerate(nodes):
        what = f"{name}: node {i}"
        if "mesh" in nd:
            _idx(nd["mesh"], n_meshes, f"{what}'s mesh")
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
    return parent


def _gltf_scene_counts(scenes, nodes, parent, mesh_counts, name):
    """The vertices and faces every scene builds through node instancing, within the limits."""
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
