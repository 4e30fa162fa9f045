"""Operators: Rig Scan and Import Scan (thin: they call :mod:`.rigging` and report)."""
import os
import traceback

import bpy
import numpy as np
from bpy.props import EnumProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from . import _core, rigging

IMPORTERS = {
    ".obj": lambda p: bpy.ops.wm.obj_import(filepath=p),
    ".ply": lambda p: bpy.ops.wm.ply_import(filepath=p),
    ".stl": lambda p: bpy.ops.wm.stl_import(filepath=p),
    ".glb": lambda p: bpy.ops.import_scene.gltf(filepath=p),
    ".gltf": lambda p: bpy.ops.import_scene.gltf(filepath=p),
    ".fbx": lambda p: bpy.ops.import_scene.fbx(filepath=p),
}


def settings_of(scene):
    s = scene.skelex
    return rigging.RigSettings(preset=s.preset, weights=s.weights, max_influences=s.max_influences,
                               loa=s.loa, n_scales=s.n_scales,
                               proxy_above=s.proxy_above)


class SKELEX_OT_rig_scan(bpy.types.Operator):
    """Find the skeleton of the selected body scan, build an H-ANIM armature and skin the mesh"""

    bl_idname = "skelex.rig_scan"
    bl_label = "Rig Scan"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "MESH" and context.mode == "OBJECT"

    def execute(self, context):
        obj = context.active_object
        progress = rigging.Progress(context)
        try:
            rep = rigging.rig_object(context, obj, settings_of(context.scene), progress)
        except _core.SkelexError as exc:
            self.report({"ERROR"}, f"Skelex: {exc}")
            return {"CANCELLED"}
        except Exception as exc:  # never a traceback for the user; details on the console
            traceback.print_exc()
            self.report({"ERROR"}, f"Skelex: unexpected failure ({type(exc).__name__}: {exc}).")
            return {"CANCELLED"}
        finally:
            progress.end()
        legend = context.scene.skelex_legend
        legend.clear()
        from .palette import color_of
        for i, name in enumerate(rep.armature.get("skelex_parts", [])):
            item = legend.add()
            item.label = name
            item.color = color_of(name, i)
        for w in rep.warnings:
            self.report({"WARNING"}, f"Skelex: {w}")
        self.report({"INFO"}, f"Skelex: rigged '{obj.name}' with {rep.n_bones} bones ({rep.method}) "
                              f"in {rep.timings_s.get('total', 0):.1f} s.")
        return {"FINISHED"}


def sane_units_and_up(obj):
    """Stand an imported scan upright in metres, facing -Y (object transform only).

    The body frame (up, front, units) comes from the core's frame detection on
    the world-space vertices; the mesh data is not changed.
    """
    prepare = _core.module("prepare")
    V, F = rigging.mesh_arrays(obj)
    V, F, _ = prepare.validate_mesh(V, F)
    fr = prepare.detect_frame(V, F)
    R = np.stack([fr.left, fr.up, fr.front])  # input -> canonical axes
    B = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]]).T  # canonical -> Blender: left +X, up +Z, front -Y
    A = fr.metres_per_unit * (B @ R)
    M0 = np.array(obj.matrix_world)
    M = np.eye(4)
    M[:3, :3] = A
    M[:3, 3] = -A @ fr.origin
    from mathutils import Matrix
    obj.matrix_world = Matrix((M @ M0).tolist())
    return fr


class SKELEX_OT_import_scan(bpy.types.Operator, ImportHelper):
    """Import a body scan (OBJ, PLY, STL, glTF, FBX) standing upright in metres"""

    bl_idname = "skelex.import_scan"
    bl_label = "Import Scan"
    bl_options = {"REGISTER", "UNDO"}

    filter_glob: StringProperty(default="*.obj;*.ply;*.stl;*.glb;*.gltf;*.fbx", options={"HIDDEN"})
    orient: EnumProperty(
        name="Orientation",
        items=(("AUTO", "Detect", "Stand the body upright in metres (body frame and units detected)"),
               ("KEEP", "As imported", "Keep the importer's transform")),
        default="AUTO")

    def execute(self, context):
        try:
            objs = import_scan(self.filepath, orient=self.orient)
        except _core.SkelexError as exc:
            self.report({"ERROR"}, f"Skelex: {exc}")
            return {"CANCELLED"}
        except Exception as exc:
            traceback.print_exc()
            self.report({"ERROR"}, f"Skelex: could not import '{os.path.basename(self.filepath)}' ({exc}).")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Skelex: imported {len(objs)} mesh object(s).")
        return {"FINISHED"}


def import_scan(path, orient="AUTO"):
    """Import ``path`` with Blender's importer; returns the new mesh objects (first = the largest)."""
    ext = os.path.splitext(path)[1].lower()
    if ext not in IMPORTERS:
        raise _core.SkelexError(f"'{os.path.basename(path)}': unsupported type '{ext}'; use "
                                + ", ".join(sorted(IMPORTERS)) + ".")
    if not os.path.isfile(path):
        raise _core.SkelexError(f"'{path}': no such file.")
    before = set(bpy.data.objects)
    try:
        IMPORTERS[ext](path)
    except RuntimeError as exc:  # the importer's own error report
        msg = str(exc).replace("Error: ", "").strip()
        raise _core.SkelexError(f"'{os.path.basename(path)}' could not be read by Blender's importer: {msg}. "
                                "The file may be truncated or not a mesh.") from None
    new = [o for o in bpy.data.objects if o not in before and o.type == "MESH"]
    if not new:
        raise _core.SkelexError(f"'{os.path.basename(path)}' holds no mesh.")
    new.sort(key=lambda o: -len(o.data.vertices))
    if orient == "AUTO":
        sane_units_and_up(new[0])
        for o in new[1:]:
            o.matrix_world = new[0].matrix_world.copy()
    bpy.context.view_layer.objects.active = new[0]
    return new


def menu_import(self, context):
    self.layout.operator(SKELEX_OT_import_scan.bl_idname, text="Body Scan for Skelex (.obj/.ply/.stl/.glb/.fbx)")


CLASSES = (SKELEX_OT_rig_scan, SKELEX_OT_import_scan)
