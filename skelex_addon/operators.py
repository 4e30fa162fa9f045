"""Operators: Rig Scan and Import Scan (thin: they call :mod:`.rigging` and report)."""
import os
import traceback

import bpy
import numpy as np
from bpy.props import EnumProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from . import rigging, runner, warmup
from ._core import SkelexError, analysis_modules, mesh_io
from .palette import part_rgba

IMPORTERS = {
    ".obj": lambda p: bpy.ops.wm.obj_import(filepath=p),
    ".ply": lambda p: bpy.ops.wm.ply_import(filepath=p),
    ".stl": lambda p: bpy.ops.wm.stl_import(filepath=p),
    # images are referenced, never packed into the .blend (their paths are checked first)
    ".glb": lambda p: bpy.ops.import_scene.gltf(filepath=p, import_pack_images=False),
    ".gltf": lambda p: bpy.ops.import_scene.gltf(filepath=p, import_pack_images=False),
    ".fbx": lambda p: bpy.ops.import_scene.fbx(filepath=p, use_image_search=False),
}


def settings_of(scene):
    s = scene.skelex
    return rigging.RigSettings(preset=s.preset, weights=s.weights, max_influences=s.max_influences,
                               loa=s.loa, n_scales=s.n_scales,
                               proxy_above=s.proxy_above, old_rig=s.old_rig)


#: Seconds between the modal Rig Scan's timer events (progress refresh, stage hand-over).
TIMER_S = 0.05
#: The running modal Rig Scan's :class:`runner.RigRunner` (at most one), for the panel.
RUNNING = []


def reported(operator, fn, unexpected=runner.failure_text):
    """``fn()``, or None after its failure was reported on ``operator`` as an ERROR.

    A SkelexError is reported with its message; anything else (a bug) with
    ``unexpected(exc)`` (default: an unexpected failure, :func:`runner.failure_text`, with
    the traceback on the console, never shown to the user).  ``fn`` returns a value that
    is not None.
    """
    try:
        return fn()
    except SkelexError as exc:
        operator.report({"ERROR"}, f"Skelex: {exc}")
    except Exception as exc:
        operator.report({"ERROR"}, unexpected(exc))
    return None


def rig_scan_now(context, obj, extractor=None):
    """The synchronous Rig Scan of ``obj`` with the scene's settings, the progress shown
    (:func:`rigging.rig_object`; ``extractor`` as there), then the legend; returns the
    RigReport."""
    warmup.wait()  # a warm-up under way ends first: nothing compiles twice
    progress = rigging.Progress(context)
    try:
        rep = rigging.rig_object(context, obj, settings_of(context.scene), progress, extractor)
    finally:
        progress.end()
    show_legend(context.scene, rep)
    return rep


def show_legend(scene, rep):
    """The panel's legend: the rig's parts and their colours."""
    legend = scene.skelex_legend
    legend.clear()
    for i, name in enumerate(rep.armature.get("skelex_parts", [])):
        item = legend.add()
        item.label = name
        item.color = part_rgba(name, i)


def redraw_sidebars(context=None):
    """Redraw the 3D Views (their sidebar shows Rig Scan's progress)."""
    wm = (context or bpy.context).window_manager
    for win in wm.windows:
        for area in win.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


class SKELEX_OT_rig_scan(bpy.types.Operator):
    """Find the skeleton of the selected body scan, build an H-ANIM armature and skin the mesh"""

    bl_idname = "skelex.rig_scan"
    bl_label = "Rig Scan"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if RUNNING:
            cls.poll_message_set("Rig Scan is running (Esc cancels it)")
            return False
        obj = context.active_object
        return obj is not None and obj.type == "MESH" and context.mode == "OBJECT"

    def execute(self, context):
        """Synchronous Rig Scan (scripts, ``blender -b``, the bpy module, redo)."""
        obj = context.active_object
        rep = reported(self, lambda: rig_scan_now(context, obj))
        if rep is None:
            return {"CANCELLED"}
        self._done(context, obj, rep)
        return {"FINISHED"}

    def invoke(self, context, event):
        """The button: the analysis in a worker thread, a modal loop on a timer (UI live)."""
        if bpy.app.background or context.window is None:
            return self.execute(context)
        self._runner = reported(self, lambda: runner.RigRunner(context, context.active_object,
                                                               settings_of(context.scene), wait=warmup.waiting_text))
        if self._runner is None:
            return {"CANCELLED"}
        self._obj_name = context.active_object.name
        wm = context.window_manager
        self._timer = wm.event_timer_add(TIMER_S, window=context.window)
        wm.modal_handler_add(self)
        RUNNING.append(self._runner)
        self._shown = None
        self._show(context)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        r = self._runner
        if event.type in {"ESC", "RIGHTMOUSE"} and event.value == "PRESS":
            r.cancel()
        elif event.type != "TIMER":
            return {"PASS_THROUGH"}
        state = r.step(context)
        if state == "RUNNING":
            self._show(context)
            return {"RUNNING_MODAL"} if event.type != "TIMER" else {"PASS_THROUGH"}
        self._finish(context)
        if state == "FINISHED":
            show_legend(context.scene, r.report)
            self._done(context, bpy.data.objects.get(self._obj_name), r.report)
            return {"FINISHED"}
        if state == "CANCELLED":
            self.report({"INFO"}, "Skelex: Rig Scan cancelled; nothing was changed.")
        else:
            self.report({"ERROR"}, r.error)
        return {"CANCELLED"}

    def cancel(self, context):
        """Blender ends the operator (window closed, file loaded): stop the run."""
        self._runner.cancel()
        self._runner.step(context)
        self._finish(context)

    def _show(self, context):
        fraction, text = self._runner.status
        if (fraction, text) == self._shown:
            return
        self._shown = (fraction, text)

        def draw(header, _context):
            row = header.layout.row()
            if hasattr(row, "progress"):  # (Blender 4.0+) a bar, then the stage in full
                bar = row.row()
                bar.ui_units_x = 6
                bar.progress(factor=fraction, type="BAR", text=f"{int(100 * fraction)}%")
                row.label(text=f"Skelex: {text}")
            else:
                row.label(text=f"Skelex: {text} ({int(100 * fraction)}%)")
            row.label(text="Esc: cancel")
        try:
            context.workspace.status_text_set(draw)
        except (AttributeError, RuntimeError):
            pass
        redraw_sidebars(context)

    def _finish(self, context):
        if self._runner in RUNNING:
            RUNNING.remove(self._runner)
        if getattr(self, "_timer", None) is not None:
            context.window_manager.event_timer_remove(self._timer)
            self._timer = None
        try:
            context.workspace.status_text_set(None)
        except (AttributeError, RuntimeError):
            pass
        redraw_sidebars(context)
        stats = self._runner.stats()
        print(f"Skelex: Rig Scan {stats['state']} after {stats['seconds']:.1f} s; main loop: "
              f"{stats['steps']} timer steps, largest gap {stats['max_gap_s']:.3f} s while the worker ran")

    def _done(self, context, obj, rep):
        for w in rep.warnings:
            self.report({"WARNING"}, f"Skelex: {w}")
        for line in rep.old_rig:
            self.report({"INFO"}, f"Skelex: {line}.")
        name = obj.name if obj is not None else rep.armature.name
        self.report({"INFO"}, f"Skelex: rigged '{name}' with {rep.n_bones} bones ({rep.method}) "
                              f"in {rep.timings_s.get('total', 0):.1f} s.")


class SKELEX_OT_rig_cancel(bpy.types.Operator):
    """Stop the running Rig Scan (nothing is changed)"""

    bl_idname = "skelex.rig_cancel"
    bl_label = "Cancel Rig Scan"

    @classmethod
    def poll(cls, context):
        return bool(RUNNING)

    def execute(self, context):
        for r in RUNNING:
            r.cancel()
        return {"FINISHED"}


def sane_units_and_up(obj):
    """Stand an imported scan upright in metres, facing -Y (object transform only).

    The body frame (up, front, units) comes from the core's frame detection on
    the world-space vertices; the mesh data is not changed.
    """
    prepare = analysis_modules()[1]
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
        def unexpected(exc):
            traceback.print_exception(type(exc), exc, exc.__traceback__)
            return f"Skelex: could not import '{os.path.basename(self.filepath)}' ({exc})."
        objs = reported(self, lambda: import_scan(self.filepath, orient=self.orient), unexpected)
        if objs is None:
            return {"CANCELLED"}
        self.report({"INFO"}, f"Skelex: imported {len(objs)} mesh object(s).")
        return {"FINISHED"}


def precheck_scan(path):
    """The bpy-free reader's checks on ``path`` before any Blender importer sees it.

    OBJ, PLY, STL, glTF and GLB are read in full by the core's reader
    (:func:`core.mesh_io.load_mesh`: a regular file in its folder, header
    counts against the file size, references inside the folder, finite
    coordinates, face indices in range, no OBJ index 0, no node cycle or
    instancing bomb); FBX gets the file and signature checks.  A file the
    core refuses never reaches Blender's importers, which crash on some
    (PLY counts of 10^12), hang on others (FIFOs, /dev/zero) or silently
    drop or accept bad data (PLY index 2^31-1 or -1, OBJ index 0, STL NaN).

    Raises
    ------
    SkelexError
    """
    if os.path.splitext(path)[1].lower() == ".fbx":
        mesh_io.read_scan(path)
    else:
        mesh_io.load_mesh(path)


def _importer_message(exc):
    """One line from an importer's failure (Python importers report their whole traceback)."""
    import re

    lines = [re.sub(r"^(Error: )?(Python: )?", "", ln.strip()) for ln in str(exc).splitlines() if ln.strip()]
    errors = [ln for ln in lines if re.match(r"^[A-Za-z_.]*(Error|Exception)\b.*:", ln)]
    plain = [ln for ln in lines if not ln.startswith(("Traceback", "File \"", "^", "~", "Location:"))]
    msg = (errors or plain or ["unknown error"])[-1]
    return msg if len(msg) <= 200 else msg[:197] + "..."


class _ImporterOutput:
    """Headless: keep what an importer prints (a failed Python importer's traceback) off the terminal.

    Blender prints a failed operator's report, traceback included, on stdout
    and stderr.  While the importer runs, both go to a temporary file: copied
    to stdout when the import succeeds, dropped when it fails (the error is
    then reported as one line).  In the UI nothing changes.
    """

    def __enter__(self):
        import sys
        import tempfile

        self.saved = []
        if not bpy.app.background:
            return self
        try:
            sys.stdout.flush()
            sys.stderr.flush()
            self.tmp = tempfile.TemporaryFile()
            for fd in (1, 2):
                self.saved.append((fd, os.dup(fd)))
                os.dup2(self.tmp.fileno(), fd)
        except (OSError, ValueError, AttributeError):
            self._restore()
        return self

    def _restore(self):
        for fd, copy in self.saved:
            os.dup2(copy, fd)
            os.close(copy)
        self.saved = []

    def __exit__(self, exc_type, exc, tb):
        if not self.saved:
            return False
        import sys

        for f in (sys.stdout, sys.stderr):
            try:
                f.flush()
            except (OSError, ValueError):
                pass
        self._restore()
        if exc_type is None:
            self.tmp.seek(0)
            text = self.tmp.read()
            if text:
                sys.stdout.write(text.decode("utf-8", "replace"))
                sys.stdout.flush()
        self.tmp.close()
        return False


def import_scan(path, orient="AUTO"):
    """Import ``path`` with Blender's importer; returns the new mesh objects (first = the largest).

    The file passes :func:`precheck_scan` first; on any failure the objects the
    importer made are removed again and a one-line ``SkelexError`` is raised.
    """
    path = os.path.abspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in IMPORTERS:
        raise SkelexError(f"'{os.path.basename(path)}': unsupported type '{ext}'; use "
                                + ", ".join(sorted(IMPORTERS)) + ".")
    precheck_scan(path)
    before = set(bpy.data.objects)
    try:
        with _ImporterOutput():
            IMPORTERS[ext](path)
    except Exception as exc:  # the importer's own error report (RuntimeError, with a traceback for Python ones)
        _remove_new_objects(before)
        raise SkelexError(f"'{os.path.basename(path)}' could not be read by Blender's importer: "
                                f"{_importer_message(exc)}. The file may be truncated or not a mesh.") from None
    new = [o for o in bpy.data.objects if o not in before and o.type == "MESH"]
    if not new:
        _remove_new_objects(before)
        raise SkelexError(f"'{os.path.basename(path)}' holds no mesh.")
    new.sort(key=lambda o: -len(o.data.vertices))
    if orient == "AUTO":
        try:
            sane_units_and_up(new[0])
        except SkelexError:
            _remove_new_objects(before)
            raise
        for o in new[1:]:
            o.matrix_world = new[0].matrix_world.copy()
    bpy.context.view_layer.objects.active = new[0]
    return new


def _remove_new_objects(before):
    """Remove what a failed import added (the scene as it was)."""
    for o in [o for o in bpy.data.objects if o not in before]:
        data = o.data
        bpy.data.objects.remove(o, do_unlink=True)
        if data is not None and data.users == 0 and isinstance(data, bpy.types.Mesh):
            bpy.data.meshes.remove(data)


def menu_import(self, context):
    self.layout.operator(SKELEX_OT_import_scan.bl_idname, text="Body Scan for Skelex (.obj/.ply/.stl/.glb/.fbx)")


CLASSES = (SKELEX_OT_rig_scan, SKELEX_OT_rig_cancel, SKELEX_OT_import_scan)
