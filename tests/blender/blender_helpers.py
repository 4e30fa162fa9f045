"""Helpers of the bpy tests: the ``scene`` fixture (a fresh factory scene per test, the
add-on registered once), mesh objects from arrays, weights and scene summaries.

Test modules import the fixture by name (``from blender_helpers import scene``); there
is no conftest here so that ``tests/conftest.py`` stays the only ``conftest`` module.
"""
import os
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)

bpy = pytest.importorskip("bpy")

ROOT = os.path.dirname(os.path.dirname(HERE))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)
BODIES = os.environ.get("SKELEX_BODIES", os.path.join(os.path.dirname(ROOT), "shared", "bodies"))

from gt_fixture import gt_result  # noqa: E402

_registered = []


def _register():
    if not _registered:
        import skelex_addon

        skelex_addon.register()
        _registered.append(skelex_addon)
    return _registered[0]


@pytest.fixture
def scene():
    """An empty factory scene with the add-on registered."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    _register()
    return bpy.context.scene


def new_mesh_object(name, V, F, matrix=None):
    """A mesh object from arrays (bulk ``foreach_set``), linked to the scene and active."""
    me = bpy.data.meshes.new(name)
    me.vertices.add(len(V))
    me.vertices.foreach_set("co", np.asarray(V, np.float32).ravel())
    F = np.asarray(F, np.int32)
    me.loops.add(F.size)
    me.loops.foreach_set("vertex_index", F.ravel())
    me.polygons.add(len(F))
    me.polygons.foreach_set("loop_start", np.arange(0, F.size, 3, dtype=np.int32))
    me.update()
    obj = bpy.data.objects.new(name, me)
    if matrix is not None:
        from mathutils import Matrix

        obj.matrix_world = Matrix(matrix)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    return obj


def ground_truth(body_id, obj, n_vertices=None):
    """The body's ground truth as the rig's input (:class:`core.rig.RigInput`, joints in the
    object's world coordinates); ``n_vertices``: the mesh's count (added debris: no part)."""
    M = np.array(obj.matrix_world)
    return gt_result(body_id, BODIES, V=np.zeros((n_vertices or len(obj.data.vertices), 3)),
                     transform=lambda P: P @ M[:3, :3].T + M[:3, 3])


def known(source):
    """An extractor that gives ``source`` (a RigInput) instead of the core's analysis."""
    return lambda V, F, progress: source


def rig_scan(extractor=None):
    """Rig Scan of the active object as its button does headlessly (the operator's
    ``execute``: the scene's settings, the legend), with ``extractor``; returns the
    RigReport.  A failure raises (SkelexError: the user's; anything else: a bug)."""
    from skelex_addon import operators

    return operators.rig_scan_now(bpy.context, bpy.context.active_object, extractor)


def vertex_weights(obj, names):
    """Dense ``(n, b)`` weights of the named groups (test helper, per-vertex loop)."""
    idx = {obj.vertex_groups[n].index: j for j, n in enumerate(names) if n in obj.vertex_groups}
    W = np.zeros((len(obj.data.vertices), len(names)))
    for v in obj.data.vertices:
        for g in v.groups:
            j = idx.get(g.group)
            if j is not None:
                W[v.index, j] = g.weight
    return W


def evaluated_coords(obj):
    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    ev = obj.evaluated_get(dg)
    me = ev.to_mesh()
    co = np.empty(len(me.vertices) * 3, np.float32)
    me.vertices.foreach_get("co", co)
    ev.to_mesh_clear()
    M = np.array(obj.matrix_world)
    co = co.reshape(-1, 3) @ M[:3, :3].T + M[:3, 3]
    return co


def scene_state():
    """A comparable summary of the scene and the data blocks."""
    objs = {}
    for o in bpy.data.objects:
        d = {"type": o.type, "parent": o.parent.name if o.parent else None,
             "modifiers": [m.name for m in o.modifiers], "matrix": [list(r) for r in o.matrix_world]}
        if o.type == "MESH":
            me = o.data
            co = np.empty(len(me.vertices) * 3, np.float32)
            me.vertices.foreach_get("co", co)
            d.update(groups=[g.name for g in o.vertex_groups], colors=[a.name for a in me.color_attributes],
                     co=hash(co.tobytes()), polys=len(me.polygons))
        objs[o.name] = d
    return {"objects": objs, "meshes": sorted(m.name for m in bpy.data.meshes),
            "armatures": sorted(a.name for a in bpy.data.armatures),
            "collection": sorted(o.name for o in bpy.context.scene.objects)}


def in_blender_binary():
    """True inside a real Blender executable (its ``sys.executable`` is its bare Python)."""
    binary = bpy.app.binary_path or ""
    return (os.path.basename(binary).lower().startswith("blender")
            and os.path.realpath(binary) != os.path.realpath(sys.executable))


def script_command(script, args=()):
    """The command that runs ``script`` with ``bpy`` as this process does: this Python with the
    bpy module, or, inside a real Blender, that Blender in background mode with this ``sys.path``
    (the script gets ``args`` after ``--`` either way)."""
    args = list(args)
    if not in_blender_binary():
        return [sys.executable, script] + args
    if args[:1] == ["--"]:
        args = args[1:]
    expr = f"import sys; sys.path[:0] = [p for p in {sys.path!r} if p not in sys.path]"
    return [bpy.app.binary_path, "-b", "--factory-startup", "--python-expr", expr, "--python", script, "--"] + args


def blender_ext_tool():
    """The extension build tool of this Blender (or bpy module)."""
    return os.path.join(bpy.utils.system_resource("SCRIPTS"), "addons_core", "bl_pkg", "cli", "blender_ext.py")
