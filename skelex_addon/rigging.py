"""Rig Scan: the core's result turned into Blender data (armature, weights, part colours).

The work is staged (STYLE.md, :class:`RigJob`): read the mesh arrays
(``foreach_get``), run the core, build the armature in one edit-mode session,
compute the weights (bone heat on a temporary copy of the mesh, the core solver
as fallback), and only then *commit*: retire the previous rigs (Skelex's and any
other, :func:`rigs.retire_foreign_rig`) and write vertex groups, the colour attribute,
the Armature modifier and the parent.  Anything that fails before the commit
removes what it created, so a failed run leaves the scene as it was; the user's
geometry is never changed.  :func:`rig_object` runs the stages one after the
other (scripts, headless Blender, ``execute``); :class:`runner.RigRunner` runs the
bpy-free ones in a worker thread for the modal operator (the UI stays live).
The bpy-free rig logic (joints, bone frames, names, the weight plan) is
:mod:`core.rig`; this module turns its results into Blender data.
"""
import time
from dataclasses import dataclass, field

import bpy
import numpy as np
from mathutils import Vector

from ._core import SkelexError, analysis_modules, rig
from .palette import rgba_table
from .rigs import (MODIFIER_NAME, OLD_RIG_MODES, PART_ATTRIBUTE, PART_GROUP_PREFIX, RIG_TAG, remove_rig,
                   retire_foreign_rig)


@dataclass
class RigSettings:
    """What Rig Scan is asked to do (the panel's settings as plain values)."""

    preset: str = "hanim2"
    weights: str = "AUTO"           # 'AUTO' (Blender bone heat, core fallback) or 'CORE'
    max_influences: int = 4
    loa: str = "LOA2"
    n_scales: int = 0               # 0 = the core's default scale count
    #: Vertex count above which the weights are solved on the core's analysis proxy (and
    #: transferred to every vertex): Blender's bone heat is slow on large scans and fails on
    #: holes.  0 = never (full resolution, also after a bone-heat failure).
    proxy_above: int = 60_000
    #: What happens to a rig that is not Skelex's (e.g. an imported Mixamo one), see
    #: :func:`retire_foreign_rig`: 'KEEP_DISABLED' or 'REMOVE'.
    old_rig: str = "KEEP_DISABLED"


@dataclass
class RigReport:
    """What Rig Scan did (``result``: the core's ExtractionResult, None for a known skeleton)."""

    armature: object = None
    method: str = ""
    warnings: list = field(default_factory=list)
    timings_s: dict = field(default_factory=dict)
    n_vertices: int = 0
    n_bones: int = 0
    result: object = None
    old_rig: list = field(default_factory=list)   # what was done to a rig that is not Skelex's


class Progress:
    """Window-manager progress bar plus a status-bar line (both optional in background)."""

    def __init__(self, context):
        self.wm = getattr(context, "window_manager", None)
        self.workspace = getattr(context, "workspace", None)
        if self.wm is not None:
            self.wm.progress_begin(0, 100)

    def __call__(self, fraction, text):
        if self.wm is not None:
            self.wm.progress_update(int(100 * max(0.0, min(1.0, fraction))))
        if self.workspace is not None:
            try:
                self.workspace.status_text_set(f"Skelex: {text} ({int(100 * fraction)}%)")
            except (AttributeError, RuntimeError):
                pass

    def end(self):
        if self.wm is not None:
            self.wm.progress_end()
        if self.workspace is not None:
            try:
                self.workspace.status_text_set(None)
            except (AttributeError, RuntimeError):
                pass


# --------------------------------------------------------------------------- mesh arrays

def stored_coordinates(obj):
    """The mesh's vertices as Blender stores them, ``(n, 3) float64`` (its float32 local
    coordinates, exactly), and the object's ``matrix_world`` ``(4, 4) float64``.

    Blender's OBJ and PLY importers store the file's coordinates rounded to float32 and put
    any axis change in the object's transform, so these are the numbers the command line
    analyses (:func:`core.pipeline.as_stored`).
    """
    me = obj.data
    n = len(me.vertices)
    co = np.empty(n * 3, np.float32)
    me.vertices.foreach_get("co", co)
    return co.reshape(n, 3).astype(np.float64), np.array(obj.matrix_world, dtype=np.float64)


def mesh_arrays(obj):
    """World-space vertices ``(n, 3) float64`` and triangles ``(m, 3) int64`` of a mesh object."""
    me = obj.data
    V, M = stored_coordinates(obj)
    V = V @ M[:3, :3].T + M[:3, 3]
    me.calc_loop_triangles()
    m = len(me.loop_triangles)
    tri = np.empty(m * 3, np.int32)
    me.loop_triangles.foreach_get("vertices", tri)
    return V, tri.reshape(m, 3).astype(np.int64)


def geometry_key(me):
    """A key of the mesh data's geometry (coordinates, face count): a modal run refuses a
    mesh edited between its stages."""
    co = np.empty(len(me.vertices) * 3, np.float32)
    me.vertices.foreach_get("co", co)
    return hash(co.tobytes()), len(me.polygons)


# --------------------------------------------------------------------------- core

def run_core(V, F, settings, progress, stored=None):
    """The core's analysis of the mesh, as the rig's input in world space.

    ``V (n, 3)``: world-space vertices; ``stored``: ``(V_local, matrix_world)`` of
    :func:`stored_coordinates`.  With ``stored`` and a transform that is a similarity (any
    rotation, uniform scale and offset: what Import Scan sets), the core analyses the
    stored coordinates themselves, the numbers the command line reads from the file, so
    both give the same rig to the bit; the result is then mapped to world space
    (:func:`core.pipeline.mapped_result`).  Otherwise (or without ``stored``) the world
    coordinates are analysed.  Joints that fail the core's final plausibility check are
    refused (SkelexError), as on the command line.

    Returns
    -------
    core.rig.RigInput
    """
    pipeline, _, tailor = analysis_modules()
    params = None
    if settings.n_scales:
        params = pipeline.Params(tailor=tailor.TailorParams(n_scales=int(settings.n_scales)))
    local = stored is not None and pipeline.similarity_scale(stored[1]) is not None
    result = pipeline.extract(stored[0] if local else V, F, params=params, progress=progress)
    if result.skeleton is None:
        raise SkelexError("the core returned no skeleton.")
    return rig.RigInput.from_extraction(pipeline.mapped_result(result, stored[1]) if local else result)


# --------------------------------------------------------------------------- armature

def build_armature(context, name, names, parents, P, kinds, bone_names, frame, collection):
    """A new armature object (linked to ``collection``) with one bone per joint.

    Bones are created in a single edit-mode session.
    """
    arm = bpy.data.armatures.new(name)
    arm_obj = bpy.data.objects.new(name, arm)
    collection.objects.link(arm_obj)
    frames = rig.bone_frames(names, parents, P, kinds, frame, min_length=rig.min_bone_length(P, frame.up))
    view_layer = context.view_layer
    prev_active = view_layer.objects.active
    prev_mode = context.mode
    if prev_mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    view_layer.objects.active = arm_obj
    with context.temp_override(active_object=arm_obj, object=arm_obj, edit_object=arm_obj):
        bpy.ops.object.mode_set(mode="EDIT")
        try:
            eb = arm.edit_bones
            made = {}
            for i, n in enumerate(names):
                if n not in frames:
                    continue
                head, tail, z = frames[n]
                b = eb.new(bone_names[i])
                b.head = Vector(head)
                b.tail = Vector(tail)
                b.align_roll(Vector(z))
                b.use_deform = True
                made[i] = b
            for i, b in made.items():
                p = parents[i]
                while p is not None and p not in made:
                    p = parents[p]
                if p is not None:
                    b.parent = made[p]
                    b.use_connect = False
        finally:
            bpy.ops.object.mode_set(mode="OBJECT")
    view_layer.objects.active = prev_active
    arm_obj[RIG_TAG] = True
    # the bones lie inside the body: drawn in front of the mesh, or an artist sees no rig
    arm_obj.show_in_front = True
    arm.display_type = "STICK"
    return arm_obj


# --------------------------------------------------------------------------- weights

def bone_heat(context, obj, arm_obj, bone_names):
    """Blender's automatic weights on a temporary copy of the mesh.

    Returns ``(n, b) float32`` (columns in ``bone_names`` order); the user's mesh
    is not touched.  Bone heat reports "failed to find solution" only on the
    console, so the caller judges the result from the weights themselves.
    """
    tmp_me = obj.data.copy()
    tmp = bpy.data.objects.new("skelex_heat_tmp", tmp_me)
    tmp.matrix_world = obj.matrix_world.copy()
    for vg in list(tmp.vertex_groups):
        tmp.vertex_groups.remove(vg)
    coll = arm_obj.users_collection[0]
    coll.objects.link(tmp)
    try:
        with context.temp_override(active_object=arm_obj, object=arm_obj,
                                   selected_objects=[tmp, arm_obj], selected_editable_objects=[tmp, arm_obj]):
            bpy.ops.object.parent_set(type="ARMATURE_AUTO", keep_transform=True)
        index = {vg.index: bone_names.index(vg.name) for vg in tmp.vertex_groups if vg.name in bone_names}
        n = len(tmp_me.vertices)
        W = np.zeros((n, len(bone_names)), np.float32)
        for v in tmp_me.vertices:
            for g in v.groups:
                j = index.get(g.group)
                if j is not None:
                    W[v.index, j] = g.weight
        return W
    finally:
        bpy.data.objects.remove(tmp, do_unlink=True)
        bpy.data.meshes.remove(tmp_me)


def write_groups(obj, group_names, Q):
    """Vertex groups from quantized weights ``Q (n, b) int`` on the 1/:data:`core.rig.WEIGHT_STEPS` grid.

    One ``VertexGroup.add`` per group and distinct weight (at most WEIGHT_STEPS calls per
    group, each with an index list; timings in docs/tuning/rig.md).
    """
    for j, name in enumerate(group_names):
        vg = obj.vertex_groups.new(name=name)
        col = Q[:, j]
        nz = np.flatnonzero(col)
        if not len(nz):
            continue
        vals = col[nz]
        order = np.argsort(vals, kind="stable")
        vals, nz = vals[order], nz[order]
        cuts = np.flatnonzero(np.diff(vals)) + 1
        for idx, v in zip(np.split(nz, cuts), vals[np.r_[0, cuts]]):
            vg.add(idx.tolist(), float(v) / rig.WEIGHT_STEPS, "REPLACE")


# --------------------------------------------------------------------------- the rig

def write_parts(obj, parts, part_names):
    """Colour attribute ``skelex_part`` (fixed palette) and one vertex group per part."""
    me = obj.data
    n = len(me.vertices)
    palette = rgba_table(part_names)
    lab = np.where((parts >= 0) & (parts < len(part_names)), parts, len(part_names))
    attr = me.color_attributes.new(PART_ATTRIBUTE, "FLOAT_COLOR", "POINT")
    attr.data.foreach_set("color", palette[lab].reshape(-1))
    me.color_attributes.active_color = attr
    for p, nm in enumerate(part_names):
        idx = np.flatnonzero(parts == p)
        vg = obj.vertex_groups.new(name=PART_GROUP_PREFIX + nm)
        if len(idx):
            vg.add(idx.tolist(), 1.0, "REPLACE")
    assert len(lab) == n


# --------------------------------------------------------------------------- the staged run

class RigJob:
    """One Rig Scan in stages, shared by :func:`rig_object` (all on the calling thread) and
    the modal operator (:class:`runner.RigRunner`: the stages marked *any* in a worker thread).

    =======  ======  ==================================================================
    stage    thread  what
    =======  ======  ==================================================================
    gather   main    checks and the mesh arrays (the constructor)
    analyse  any     the core's extraction, joints and bone names; the core solver's
                     weights too when bone heat is not to be tried (bpy-free)
    build    main    the armature (a new object; removed again on failure or cancel)
    heat     main    Blender's bone heat (``bpy.ops``), when it is tried
    solve    any     the core solver when bone heat was not used or failed, the
                     quantized weights (bpy-free)
    commit   main    the old rigs retired, groups, colours, modifier, parent
    =======  ======  ==================================================================

    Nothing in the scene changes before ``build``; ``discard`` removes what ``build``
    made, so a failed or cancelled run leaves the scene as it was.  Between main-thread
    stages the mesh object is looked up again by name and its geometry compared with the
    analysed one (a modal run lets the user act in between).

    Parameters
    ----------
    context, obj, settings, progress
        As for :func:`rig_object`.
    extractor : callable(V, F, progress) -> core.rig.RigInput, optional
        The rig's input (e.g. a known skeleton) instead of the core's analysis; ``V (n, 3)``
        are the world-space vertices, ``F (m, 3)`` the triangles.
    """

    def __init__(self, context, obj, settings=None, progress=None, extractor=None):
        self.settings = settings or RigSettings()
        self.progress = progress or (lambda f, t: None)
        self.extractor = extractor
        #: The core's analysis (:func:`run_core`'s signature), when there is no extractor;
        #: the modal run sets its child-process variant.
        self.analysis = run_core
        if obj is None or obj.type != "MESH":
            raise SkelexError("select a mesh object (the scan) to rig.")
        if len(obj.data.vertices) == 0:
            raise SkelexError(f"the mesh '{obj.name}' has no vertices.")
        if int(self.settings.max_influences) < 1:
            raise SkelexError("max influences must be at least 1.")
        if self.settings.old_rig not in OLD_RIG_MODES:
            raise SkelexError(f"unknown old-rig mode '{self.settings.old_rig}'.")
        self.rep = RigReport()
        self.token = f"{time.time_ns()}-{id(self)}"  # marks the armature this run made
        self.t0 = time.perf_counter()
        self.progress(0.0, "reading the mesh")
        self.obj_name = obj.name
        self.V, self.F = mesh_arrays(obj)
        self.stored = stored_coordinates(obj)  # (what the core analyses: run_core)
        if len(self.F) == 0:
            raise SkelexError(f"the mesh '{obj.name}' has no faces; a triangle mesh is needed.")
        self.geometry = geometry_key(obj.data)
        self.rep.n_vertices = len(self.V)
        self.collection_name = obj.users_collection[0].name if obj.users_collection else None
        self.source = None        # the core.rig.RigInput (analyse)
        self.arm_name = None
        self.W = None
        self.Q = None
        self.plan = None          # the core.rig.WeightPlan (analyse)
        self.on_proxy = False

    # ---- main-thread helpers

    def target(self):
        """The mesh object, looked up again; SkelexError if it is gone or its geometry changed."""
        obj = bpy.data.objects.get(self.obj_name)
        if obj is None or obj.type != "MESH":
            raise SkelexError(f"the mesh '{self.obj_name}' was removed during Rig Scan.")
        if geometry_key(obj.data) != self.geometry:
            raise SkelexError(f"the mesh '{self.obj_name}' was edited during Rig Scan; run it again.")
        return obj

    def armature(self):
        return None if self.arm_name is None else bpy.data.objects.get(self.arm_name)

    def discard(self):
        """Remove what the run created (the new armature), if anything."""
        arm = self.armature()
        self.arm_name = None
        if arm is not None and arm.get("skelex_job") == self.token:
            data = arm.data
            bpy.data.objects.remove(arm, do_unlink=True)
            if data is not None and data.users == 0:
                bpy.data.armatures.remove(data)

    def needs(self, stage):
        """Whether ``stage`` has anything left to do (heat and solve may have none)."""
        if stage == "heat":
            return self.plan is not None and self.plan.plan == "heat" and self.W is None and self.Q is None
        if stage == "solve":
            return self.Q is None
        return True

    # ---- stages

    def analyse(self):
        """The core's analysis and everything bpy-free that follows from it (any thread)."""
        s, rep = self.settings, self.rep

        def core_progress(frac, stage):
            self.progress(0.05 + 0.5 * float(frac), f"analysing: {stage}")

        if self.extractor is not None:
            source = self.extractor(self.V, self.F, core_progress)
        else:
            source = self.analysis(self.V, self.F, s, core_progress, self.stored)
        rep.timings_s["extract"] = time.perf_counter() - self.t0
        for k, v in source.timings_s.items():
            if k != "total":
                rep.timings_s["extract." + k] = float(v)
        rep.warnings.extend(str(w) for w in source.warnings)
        self.names, self.parents, self.P, self.kinds, self.conf = rig.rig_joints(source.skeleton, s.loa)
        self.bone_names = rig.bone_names_for(self.names, self.kinds, s.preset)
        self.deform = [b for b in self.bone_names if b]
        self.parts = source.vertex_parts(len(self.V))
        self.source = source
        self.plan = rig.choose_weights(s.weights, len(self.V), s.proxy_above, source.prepared)
        self.on_proxy = self.plan.on_proxy
        rep.method = self.plan.method
        if self.plan.plan != "heat":
            self.solve()

    def build(self, context):
        """The armature, linked next to the mesh (main thread)."""
        obj = self.target()
        self.progress(0.6, "building the armature")
        t = time.perf_counter()
        collection = bpy.data.collections.get(self.collection_name) if self.collection_name else None
        if collection is None or obj.name not in collection.objects:
            collection = obj.users_collection[0] if obj.users_collection else context.scene.collection
        arm_obj = build_armature(context, "skelex_rig_tmp", self.names, self.parents, self.P, self.kinds,
                                 self.bone_names, self.source.frame, collection)
        arm_obj["skelex_job"] = self.token
        self.arm_name = arm_obj.name
        self.rep.timings_s["armature"] = time.perf_counter() - t

    def heat(self, context):
        """Blender's bone heat, judged; on failure the core solver is planned (main thread)."""
        if self.plan.plan != "heat" or self.W is not None:
            return
        obj, arm_obj = self.target(), self.armature()
        self.progress(0.7, "skin weights")
        t = time.perf_counter()
        body = self.parts >= 0
        if not body.any():
            body = np.ones(len(self.V), bool)
        W = bone_heat(context, obj, arm_obj, self.deform)
        why = rig.judge_bone_heat(W, body)
        if why is None:
            filled = rig.fill_unweighted(W, self.V)
            self.rep.method = "bone heat"
            if filled:
                self.rep.warnings.append(f"bone heat left {filled} vertices (debris) unweighted: they copy the "
                                         "weights of the nearest weighted vertex.")
            self.W = rig.normalize_heat(W, self.settings.max_influences)
        else:
            self.rep.warnings.append(f"{why}; used the Skelex weight solver instead.")
            self.on_proxy = self.plan.fallback_on_proxy
        self.rep.timings_s["weights"] = self.rep.timings_s.get("weights", 0.0) + time.perf_counter() - t

    def solve(self):
        """The core solver's weights when needed, then the quantized weights (any thread)."""
        if self.Q is not None:
            return
        t = time.perf_counter()
        if self.W is None:
            self.progress(0.8, "skin weights (Skelex solver)" + rig.first_use_note())
            self.W = rig.solve_core_weights(self.source, self.V, self.F, self.names, self.P, self.parents,
                                            self.bone_names, self.parts, self.settings.max_influences,
                                            self.on_proxy)
            how = "core solver (proxy)" if self.on_proxy else "core solver"
            self.rep.method = self.rep.method or (how if self.settings.weights == "CORE"
                                                  else how + " (bone heat failed)")
        rig.fill_unweighted(self.W, self.V)
        self.Q = rig.quantize(self.W)
        self.rep.timings_s["weights"] = self.rep.timings_s.get("weights", 0.0) + time.perf_counter() - t

    def commit(self, context):
        """Everything is computed: retire the old rigs and write the new one (main thread)."""
        obj, arm_obj = self.target(), self.armature()
        if arm_obj is None:
            raise SkelexError("the new armature was removed during Rig Scan; run it again.")
        rep, source = self.rep, self.source
        self.progress(0.9, "writing the rig")
        t = time.perf_counter()
        remove_rig(obj)
        part_groups = [PART_GROUP_PREFIX + nm for nm in source.part_names]
        done = retire_foreign_rig(obj, self.deform + part_groups, self.settings.old_rig)
        del arm_obj["skelex_job"]
        arm_obj.name = obj.name + "_rig"
        arm_obj.data.name = obj.name + "_rig"
        arm_obj["skelex_confidence"] = {n: float(c) for n, c in zip(self.names, self.conf)}
        warnings = list(dict.fromkeys(rep.warnings + [str(w) for w in source.skeleton.warnings]))
        rep.warnings = warnings
        rep.old_rig = done
        arm_obj["skelex_warnings"] = warnings
        arm_obj["skelex_method"] = rep.method
        arm_obj["skelex_parts"] = list(source.part_names)
        arm_obj["skelex_preset"] = self.settings.preset
        write_parts(obj, self.parts, source.part_names)
        write_groups(obj, self.deform, self.Q)
        mod = obj.modifiers.new(MODIFIER_NAME, "ARMATURE")
        mod.object = arm_obj
        mw = obj.matrix_world.copy()
        obj.parent = arm_obj
        obj.parent_type = "OBJECT"  # (an ARMATURE parent type would deform it a second time)
        obj.matrix_parent_inverse = arm_obj.matrix_world.inverted()
        obj.matrix_world = mw
        rep.timings_s["write"] = time.perf_counter() - t
        rep.timings_s["total"] = time.perf_counter() - self.t0
        rep.armature = arm_obj
        rep.result = source.extraction
        rep.n_bones = len(self.deform)
        self.progress(1.0, "done")
        return rep


def rig_object(context, obj, settings=None, progress=None, extractor=None):
    """Rig the mesh object ``obj``: armature, skin weights, part labels (synchronously).

    Parameters
    ----------
    context : bpy.types.Context
    obj : bpy.types.Object
        A mesh object.
    settings : RigSettings, optional
    progress : callable(fraction, text), optional
    extractor : callable(V, F, progress) -> core.rig.RigInput, optional
        The rig's input instead of the core's analysis (:class:`RigJob`).

    Returns
    -------
    RigReport

    Raises
    ------
    SkelexError
        Any problem, with a message for the user; the scene is then unchanged.
    """
    job = RigJob(context, obj, settings, progress, extractor)
    try:
        job.analyse()
        job.build(context)
        job.heat(context)
        job.solve()
        return job.commit(context)
    except BaseException:
        job.discard()
        raise
