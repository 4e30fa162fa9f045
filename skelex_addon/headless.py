"""Rigging from a script (``scripts/rig.py``, tests): the rig's outputs written atomically
(the .blend, a glTF or FBX export, the report image), the re-import check of a glTF export,
and the rig's input from a known skeleton instead of the analysis."""
import os

import bpy
import numpy as np

from ._core import SkelexError, analysis_modules, report, rig, safe_io, skeleton
from .rigging import mesh_arrays


def known_input(doc, obj, parts=None, what="the skeleton document", parts_what="the part labels",
                label="a skeleton document"):
    """The rig's input (:class:`core.rig.RigInput`) from a known skeleton, in ``obj``'s world space.

    Parameters
    ----------
    doc : dict
        A ``skelex.skeleton/1`` document or a dev body's ``*.joints.json``, in the
        coordinates of the mesh's file (``obj``'s local coordinates).
    obj : bpy.types.Object
        The mesh object it rigs.
    parts : (n,) int, optional
        Part label per vertex (names: the document's ``parts.names``); None: no labels.
    what, parts_what : str
        How error messages name the document and the part labels (``--joints 'FILE'``).
    label : str
        How the rig's warning names the document (its file name).

    Raises
    ------
    SkelexError
        Not a skeleton document, or a part count that is not the vertex count.
    """
    prepare = analysis_modules()[1]
    try:
        if str(doc.get("schema", "")).startswith("skelex.skeleton"):
            sk = skeleton.Skeleton.from_json(doc["joints"])
        else:
            sk = skeleton.from_ground_truth(doc)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        raise SkelexError(f"{what} is not a skeleton document ({type(exc).__name__}: "
                          f"{' '.join(str(exc).split())[:120]}).") from None
    M = np.array(obj.matrix_world)
    sk = sk.transformed(lambda P: P @ M[:3, :3].T + M[:3, 3])
    V, F = mesh_arrays(obj)
    V, F, _ = prepare.validate_mesh(V, F)
    frame = prepare.detect_frame(V, F)
    labels = parts.astype(np.int64) if parts is not None else -np.ones(len(V), np.int64)
    if len(labels) != len(V):
        raise SkelexError(f"{parts_what} holds {len(labels):,} labels, the mesh has {len(V):,} vertices.")
    names = list(doc.get("parts", {}).get("names", [])) if parts is not None else []
    return rig.RigInput(skeleton=sk, frame=frame, parts=labels, part_names=names,
                        warnings=[f"skeleton read from {label}"])


def temp_name(folder, suffix):
    """A name in ``folder`` that does not exist yet (Blender's writers make the file themselves)."""
    import secrets

    while True:
        p = os.path.join(folder, f".skelex-{os.getpid()}-{secrets.token_hex(4)}{suffix}")
        if not os.path.lexists(p):
            return p


def save_blend(path):
    """Save the scene to ``path`` atomically: a temporary file in its folder, renamed into place.

    A symbolic link is written through to its target (the link stays).
    """
    target = os.path.realpath(path)
    folder = os.path.dirname(target)
    os.makedirs(folder, exist_ok=True)
    tmp = temp_name(folder, ".blend")
    try:
        bpy.ops.wm.save_as_mainfile(filepath=tmp, check_existing=False, copy=True)
        os.replace(tmp, target)
    finally:
        for p in (tmp, tmp + "1"):
            if os.path.lexists(p):
                os.unlink(p)


def export(path, inputs=()):
    """Export the rig to ``path`` (.glb, .gltf with its .bin, .fbx) atomically.

    The exporter writes into a temporary folder beside the target; its files
    are renamed into place only if none of them is an input of the run.
    """
    import shutil
    import tempfile

    target = os.path.realpath(path)
    folder, base = os.path.split(target)
    ext = os.path.splitext(target)[1].lower()
    os.makedirs(folder, exist_ok=True)
    tmpdir = tempfile.mkdtemp(prefix=f".skelex-{os.getpid()}-", dir=folder)  # (pid: a batch clears a dead worker's)
    try:
        tmp = os.path.join(tmpdir, base)
        if ext in (".glb", ".gltf"):
            bpy.ops.export_scene.gltf(filepath=tmp, export_format="GLB" if ext == ".glb" else "GLTF_SEPARATE",
                                      export_skins=True, export_yup=True)
        elif ext == ".fbx":
            bpy.ops.export_scene.fbx(filepath=tmp, add_leaf_bones=False, use_armature_deform_only=True)
        else:
            raise SkelexError(f"--export '{path}': unknown export type (use .glb, .gltf or .fbx)")
        made = sorted(os.listdir(tmpdir))
        if base not in made:
            raise SkelexError(f"--export '{path}': Blender's exporter wrote no file.")
        for f in made:
            dest = os.path.join(folder, f)
            safe_io.check_outputs({"--export": dest}, inputs)
        for f in [f for f in made if f != base] + [base]:  # the main file last: complete when it appears
            os.replace(os.path.join(tmpdir, f), os.path.join(folder, f))
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)


def write_report(path, obj, rep):
    """PNG of the parts and the skeleton (``core.report``); never fails the rig."""
    try:
        report.write_report(path, rep.result)
        print("  report:", path)
    except Exception as exc:
        print(f"  report not written: {exc}")


def check_gltf(path, bone_names, preset):
    """Re-import ``path``: same joint names; rotating the knee moves the shin, not the thigh."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)  # (see rig_one)
    bpy.ops.import_scene.gltf(filepath=os.path.abspath(path))
    arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    meshes = [o for o in bpy.data.objects if o.type == "MESH"]
    if len(arms) != 1 or not meshes:
        raise RuntimeError(f"glTF check: expected one armature and a mesh, got {len(arms)} / {len(meshes)}")
    arm, mesh = arms[0], max(meshes, key=lambda o: len(o.data.vertices))
    got = sorted(b.name for b in arm.data.bones)
    if got != sorted(bone_names):
        raise RuntimeError(f"glTF check: joint names differ: {sorted(set(got) ^ set(bone_names))}")
    names = skeleton.bone_name_map(preset)
    knee, hip = names["l_knee"], names["l_hip"]

    def group_weight(name):
        vg = mesh.vertex_groups[name]
        w = np.zeros(len(mesh.data.vertices))
        for v in mesh.data.vertices:
            for g in v.groups:
                if g.group == vg.index:
                    w[v.index] = g.weight
        return w

    def coords():
        dg = bpy.context.evaluated_depsgraph_get()
        dg.update()
        ev = mesh.evaluated_get(dg)
        me = ev.to_mesh()
        co = np.empty(len(me.vertices) * 3, np.float32)
        me.vertices.foreach_get("co", co)
        ev.to_mesh_clear()
        return co.reshape(-1, 3)

    shin, thigh = group_weight(knee) > 0.95, group_weight(hip) > 0.95
    rest = coords()
    pb = arm.pose.bones[knee]
    pb.rotation_mode = "XYZ"
    pb.rotation_euler = (np.radians(60), 0, 0)
    bpy.context.view_layer.update()
    moved = np.linalg.norm(coords() - rest, axis=1)
    res = {"shin_vertices": int(shin.sum()), "thigh_vertices": int(thigh.sum()),
           "shin_move_median": float(np.median(moved[shin])) if shin.any() else 0.0,
           "thigh_move_p95": float(np.percentile(moved[thigh], 95)) if thigh.any() else 0.0}
    if not (shin.sum() > 20 and thigh.sum() > 20 and res["shin_move_median"] > 0.02
            and res["thigh_move_p95"] < 0.05 * res["shin_move_median"]):
        raise RuntimeError(f"glTF check: the knee does not bend the shin alone: {res}")
    return res
