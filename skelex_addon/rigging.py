"""Rig Scan: the core's result turned into Blender data (armature, weights, part colours).

The work is staged (STYLE.md): read the mesh arrays (``foreach_get``), run the
core, build the armature in one edit-mode session, compute the weights (bone
heat on a temporary copy of the mesh, the core solver as fallback), and only
then *commit*: remove the previous rig and write vertex groups, the colour
attribute, the Armature modifier and the parent.  Anything that fails before
the commit removes what it created, so a failed run leaves the scene as it
was; the user's geometry is never changed.
"""
import time
from dataclasses import dataclass, field

import bpy
import numpy as np
from mathutils import Vector

from . import _core
from .palette import NO_PART_COLOR, color_of

SkelexError = _core.SkelexError

RIG_TAG = "skelex_rig"          # custom property on the armature object
MODIFIER_NAME = "Skelex"
PART_ATTRIBUTE = "skelex_part"
PART_GROUP_PREFIX = "skelex_part."
WEIGHT_STEPS = 1024             # vertex-group weights are written on a 1/1024 grid
#: When bone heat fails, the weights are solved on the analysis proxy if it has fewer than this
#: fraction of the mesh's vertices (a decimated proxy: the full-resolution solve would be slow).
PROXY_FALLBACK_FRACTION = 0.5

#: H-ANIM LOA-1 joints and sites (NOTES.md section 4); LOA-2 keeps everything the core found.
LOA1 = {"humanoid_root", "sacroiliac", "vl5", "skullbase", "skull_tip"} | {
    f"{s}_{n}" for s in "lr" for n in ("hip", "knee", "talocrural", "metatarsophalangeal", "forefoot_tip",
                                        "shoulder", "elbow", "radiocarpal", "hand_tip")}

#: Optional replacement of the core extraction: ``fn(V, F, progress) -> result`` (scripts, tests).
EXTRACTOR = None


@dataclass
class RigSettings:
    """What Rig Scan is asked to do (the panel's settings as plain values)."""

    preset: str = "hanim2"
    weights: str = "AUTO"           # 'AUTO' (Blender bone heat, core fallback) or 'CORE'
    max_influences: int = 4
    loa: str = "LOA2"
    n_scales: int = 0               # 0 = the core's default scale count
    #: Meshes with more vertices than this are weighted on the core's analysis proxy
    #: (solve there, barycentric transfer to every vertex): Blender's bone heat is slow on
    #: them and fails on holes.  0 = never (full resolution, also after a bone-heat failure).
    proxy_above: int = 60_000


@dataclass
class RigReport:
    """What Rig Scan did."""

    armature: object = None
    method: str = ""
    warnings: list = field(default_factory=list)
    timings_s: dict = field(default_factory=dict)
    n_vertices: int = 0
    n_bones: int = 0
    result: object = None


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


def _geometry_hash(me):
    co = np.empty(len(me.vertices) * 3, np.float32)
    me.vertices.foreach_get("co", co)
    return hash(co.tobytes()), len(me.polygons)


# --------------------------------------------------------------------------- core

def run_core(V, F, settings, progress, stored=None):
    """The core's result for the mesh (or :data:`EXTRACTOR`'s), in world space.

    ``V (n, 3)``: world-space vertices; ``stored``: ``(V_local, matrix_world)`` of
    :func:`stored_coordinates`.  With ``stored`` and a transform that is a similarity (any
    rotation, uniform scale and offset: what Import Scan sets), the core analyses the
    stored coordinates themselves, the numbers the command line reads from the file, so
    both give the same rig to the bit; the result is then mapped to world space
    (:func:`core.pipeline.mapped_result`).  Otherwise (or without ``stored``) the world
    coordinates are analysed.  Joints that fail the core's final plausibility check are
    refused (SkelexError), as on the command line.
    """
    if EXTRACTOR is not None:
        return EXTRACTOR(V, F, progress)
    pipeline = _core.module("pipeline")
    params = None
    if settings.n_scales:
        try:
            tailor = _core.module("tailor")
            params = pipeline.Params(tailor=tailor.TailorParams(n_scales=int(settings.n_scales)))
        except (ImportError, AttributeError, TypeError):
            params = None  # this core version has no scale-count parameter
    local = stored is not None and pipeline.similarity_scale(stored[1]) is not None
    result = pipeline.extract(stored[0] if local else V, F, params=params, progress=progress)
    pipeline.require_complete(result)
    if result.skeleton is None:
        raise SkelexError("the core returned no skeleton.")
    return pipeline.mapped_result(result, stored[1]) if local else result


def rig_joints(skeleton, loa="LOA2"):
    """Joints the rig uses: names, parent indices, positions ``(k, 3)``, kinds, confidence.

    Joints dropped by the level of articulation hand their children to the
    nearest kept ancestor.
    """
    names = list(skeleton.names)
    parents = []
    for p in skeleton.parents:
        parents.append(p if (p is None or isinstance(p, str)) else names[int(p)])
    keep = [n for n in names if loa != "LOA1" or n in LOA1]
    parent_of = dict(zip(names, parents))
    out_par = []
    for n in keep:
        p = parent_of[n]
        while p is not None and p not in keep:
            p = parent_of[p]
        out_par.append(None if p is None else keep.index(p))
    idx = [names.index(n) for n in keep]
    P = np.asarray(skeleton.positions, np.float64)[idx]
    kinds = [skeleton.kinds[i] for i in idx]
    conf = np.asarray(skeleton.confidence, np.float64)[idx]
    return keep, out_par, P, kinds, conf


def bone_names_for(names, kinds, preset):
    """Bone name of each joint in ``preset`` (``None`` for sites: they are bone tails)."""
    try:
        mapping = _core.module("skeleton").bone_name_map(preset)
    except (ImportError, AttributeError):
        if preset != "hanim2":
            raise SkelexError(f"the naming preset '{preset}' needs core.skeleton, which is missing.") from None
        mapping = {}
    out = [None if k == "site" else mapping.get(n, n) for n, k in zip(names, kinds)]
    used = [b for b in out if b]
    if len(set(used)) != len(used):
        raise SkelexError(f"the preset '{preset}' gives two joints the same bone name.")
    return out


# --------------------------------------------------------------------------- armature

def _unit(v):
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


def bone_frames(names, parents, P, kinds, frame, min_length):
    """Head, tail and roll reference (the wanted local +Z) of every non-site joint.

    A bone runs from its joint to its child: the one central child (spine,
    neck) when there is one, else the mean of its children (the pelvis to the
    hips); a bone too short for Blender, or without children, extends along
    the body frame.  The local X axis is the joint's hinge, so rotating about
    +X flexes it: Z points forward (the direction the bone's tail moves when it
    flexes: thigh, spine, arm) except for the shin (the knee flexes backwards)
    and the foot (Z up: dorsiflexion).
    """
    up = _unit(np.asarray(frame.up, float))
    front = _unit(np.asarray(frame.front, float))
    children = [[] for _ in names]
    for i, p in enumerate(parents):
        if p is not None:
            children[p].append(i)
    out = {}
    for i, n in enumerate(names):
        if kinds[i] == "site":
            continue
        ch = children[i]
        central = [c for c in ch if not names[c][:2] in ("l_", "r_")]
        if central:
            c = max(central, key=lambda c: np.linalg.norm(P[c] - P[i]))
            tail = P[c].copy()
        elif ch:
            tail = P[ch].mean(axis=0)
        else:
            tail = None
        head = P[i]
        if tail is None or np.linalg.norm(tail - head) < min_length:
            if tail is not None and ch:
                d = np.sign(np.dot(tail - head, up)) or -1.0
                direction = d * up
            elif parents[i] is not None and np.linalg.norm(head - P[parents[i]]) > 0:
                direction = _unit(head - P[parents[i]])
            else:
                direction = up
            length = max(min_length, np.linalg.norm(tail - head) if tail is not None else 0.0)
            tail = head + length * direction
        y = _unit(tail - head)
        if n.endswith("_knee"):
            ref = -front
        elif abs(np.dot(y, front)) > 0.7:
            ref = up
        else:
            ref = front
        z = ref - np.dot(ref, y) * y
        if np.linalg.norm(z) < 1e-6:
            z = up - np.dot(up, y) * y
        out[n] = (head, tail, _unit(z))
    return out


def build_armature(context, name, names, parents, P, kinds, bone_names, frame, collection):
    """A new armature object (linked to ``collection``) with one bone per joint.

    Bones are created in a single edit-mode session.
    """
    arm = bpy.data.armatures.new(name)
    arm_obj = bpy.data.objects.new(name, arm)
    collection.objects.link(arm_obj)
    stature = float(np.ptp(P @ _unit(np.asarray(frame.up, float))))
    frames = bone_frames(names, parents, P, kinds, frame, min_length=max(0.02 * stature, 1e-4))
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


def judge_bone_heat(W, body):
    """Why bone heat failed (a message), or ``None`` when its weights are usable.

    Failure: a bone with an empty group, or more than 1% of the body vertices
    left without any weight (NOTES.md section 6: Blender still reports success).
    """
    empty = np.flatnonzero(W.max(axis=0) <= 0)
    unweighted = W.sum(axis=1) <= 0
    frac = unweighted[body].mean() if body.any() else unweighted.mean()
    if len(empty):
        return f"bone heat left {len(empty)} bone group(s) empty"
    if frac > 0.01:
        return f"bone heat left {100 * frac:.1f}% of the body vertices unweighted"
    return None


def fill_unweighted(W, V):
    """Vertices without weight copy the weights of the nearest weighted vertex."""
    from scipy.spatial import cKDTree

    empty = W.sum(axis=1) <= 0
    if empty.any() and (~empty).any():
        _, nn = cKDTree(V[~empty]).query(V[empty], k=1)
        W[empty] = W[~empty][nn]
    return int(empty.sum())


def quantize(W):
    """Weights on the 1/WEIGHT_STEPS grid with rows summing to exactly one (largest remainder).

    ``W (n, b)``; works on the non-zero entries only (a few per row), so a
    million-vertex scan takes a fraction of a second.  Returns ``(n, b) int32``.
    """
    W = np.asarray(W.toarray() if hasattr(W, "toarray") else W, np.float64)
    n, b = W.shape
    r, c = np.nonzero(W > 0)
    Q = np.zeros((n, b), np.int32)
    if not len(r):
        return Q
    s = W.sum(axis=1)
    x = W[r, c] / s[r] * WEIGHT_STEPS
    q = np.floor(x)
    rem = x - q
    short = WEIGHT_STEPS - np.bincount(r, weights=q, minlength=n)
    order = np.argsort(r + 0.999 * (1.0 - rem), kind="stable")  # by row, largest remainder first
    ro = r[order]
    start = np.searchsorted(ro, np.arange(n))
    rank = np.arange(len(ro)) - start[ro]
    q[order] += (rank < np.round(short[ro])).astype(np.float64)
    Q[r, c] = q.astype(np.int32)
    return Q


def write_groups(obj, group_names, Q):
    """Vertex groups from quantized weights ``Q (n, b) int`` on the 1/WEIGHT_STEPS grid.

    One ``VertexGroup.add`` per group and distinct weight (at most
    WEIGHT_STEPS calls per group, each with an index list): a million
    vertices with four influences are written in ~2 s.  (Converting float
    point attributes with ``geometry.attribute_convert`` was measured as no
    faster once the mesh holds several groups.)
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
            vg.add(idx.tolist(), float(v) / WEIGHT_STEPS, "REPLACE")


# --------------------------------------------------------------------------- the rig

def find_rig(obj):
    """The Skelex armature object currently rigging ``obj`` (or None)."""
    for m in obj.modifiers:
        if m.type == "ARMATURE" and m.name == MODIFIER_NAME and m.object is not None:
            return m.object
    if obj.parent is not None and obj.parent.type == "ARMATURE" and obj.parent.get(RIG_TAG):
        return obj.parent
    return None


def remove_rig(obj):
    """Remove the previous Skelex rig of ``obj``: armature, its groups, part data, modifier."""
    arm_obj = find_rig(obj)
    bone_names = set()
    if arm_obj is not None:
        bone_names = {b.name for b in arm_obj.data.bones}
    for m in list(obj.modifiers):
        if m.type == "ARMATURE" and m.name == MODIFIER_NAME:
            obj.modifiers.remove(m)
    for vg in list(obj.vertex_groups):
        if vg.name in bone_names or vg.name.startswith(PART_GROUP_PREFIX):
            obj.vertex_groups.remove(vg)
    attr = obj.data.color_attributes.get(PART_ATTRIBUTE)
    if attr is not None:
        obj.data.color_attributes.remove(attr)
    if arm_obj is not None:
        mw = obj.matrix_world.copy()
        if obj.parent == arm_obj:
            obj.parent = None
            obj.matrix_world = mw
        data = arm_obj.data
        bpy.data.objects.remove(arm_obj, do_unlink=True)
        if data.users == 0:
            bpy.data.armatures.remove(data)


def write_parts(obj, parts, part_names):
    """Colour attribute ``skelex_part`` (fixed palette) and one vertex group per part."""
    me = obj.data
    n = len(me.vertices)
    palette = np.array([color_of(nm, i) for i, nm in enumerate(part_names)] + [NO_PART_COLOR], np.float32)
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


def rig_object(context, obj, settings=None, progress=None):
    """Rig the mesh object ``obj``: armature, skin weights, part labels.

    Parameters
    ----------
    context : bpy.types.Context
    obj : bpy.types.Object
        A mesh object.
    settings : RigSettings, optional
    progress : callable(fraction, text), optional

    Returns
    -------
    RigReport

    Raises
    ------
    SkelexError
        Any problem, with a message for the user; the scene is then unchanged.
    """
    settings = settings or RigSettings()
    progress = progress or (lambda f, t: None)
    if obj is None or obj.type != "MESH":
        raise SkelexError("select a mesh object (the scan) to rig.")
    if len(obj.data.vertices) == 0:
        raise SkelexError(f"the mesh '{obj.name}' has no vertices.")
    if int(settings.max_influences) < 1:
        raise SkelexError("max influences must be at least 1.")
    rep = RigReport()
    t0 = time.perf_counter()
    progress(0.0, "reading the mesh")
    V, F = mesh_arrays(obj)
    stored = stored_coordinates(obj)  # (what the core analyses: run_core)
    if len(F) == 0:
        raise SkelexError(f"the mesh '{obj.name}' has no faces; a triangle mesh is needed.")
    rep.n_vertices = len(V)

    def core_progress(frac, stage):
        progress(0.05 + 0.5 * float(frac), f"analysing: {stage}")

    result = run_core(V, F, settings, core_progress, stored)
    rep.timings_s["extract"] = time.perf_counter() - t0
    for k, v in getattr(result, "timings_s", {}).items():
        if k != "total":
            rep.timings_s["extract." + k] = float(v)
    rep.warnings.extend(str(w) for w in result.warnings)
    names, parents, P, kinds, conf = rig_joints(result.skeleton, settings.loa)
    bone_names = bone_names_for(names, kinds, settings.preset)
    deform = [b for b in bone_names if b]
    joint_of_bone = [n for n, b in zip(names, bone_names) if b]
    parts = np.asarray(result.parts if result.parts is not None else -np.ones(len(V)), np.int64)
    if parts.shape != (len(V),):
        raise SkelexError(f"the core returned {parts.shape[0]} part labels for {len(V)} vertices.")
    frame = result.prepared.frame

    created = []
    collection = obj.users_collection[0] if obj.users_collection else context.scene.collection
    try:
        progress(0.6, "building the armature")
        t = time.perf_counter()
        arm_obj = build_armature(context, "skelex_rig_tmp", names, parents, P, kinds, bone_names,
                                 frame, collection)
        created.append(arm_obj)
        rep.timings_s["armature"] = time.perf_counter() - t

        progress(0.7, "skin weights")
        t = time.perf_counter()
        weights_mod = _core.module("weights")
        par_idx = [(-1 if p is None else p) for p in parents]
        W = None
        body = parts >= 0
        if not body.any():
            body = np.ones(len(V), bool)

        prep = getattr(result, "prepared", None)
        ann = getattr(result, "annotation", None)
        has_proxy = bool(settings.proxy_above) and getattr(prep, "proxy_V", None) is not None \
            and getattr(prep, "V", None) is not None and len(prep.V) == len(V)
        large = has_proxy and len(V) > int(settings.proxy_above)
        # after a failed bone heat a decimated proxy (less than half the vertices) is the cheap solve
        fallback_on_proxy = has_proxy and len(prep.proxy_V) < PROXY_FALLBACK_FRACTION * len(V)

        def core_weights(on_proxy):
            pb = weights_mod.part_bones_from_names(result.part_names, joint_of_bone)
            if on_proxy:
                pparts = None if ann is None else np.asarray(ann.parts, np.int64)
                Wc, cols = weights_mod.solve_weights_on_proxy(prep, P, par_idx, bone_names, proxy_parts=pparts,
                                                              part_bones=(pb or None) if pparts is not None else None,
                                                              max_influences=settings.max_influences)
            else:
                Wc, cols = weights_mod.solve_weights(V, F, P, par_idx, bone_names,
                                                     parts=parts if result.parts is not None else None,
                                                     part_bones=pb or None,
                                                     max_influences=settings.max_influences)
            Wc = Wc.toarray() if hasattr(Wc, "toarray") else np.asarray(Wc)
            return Wc[:, [cols.index(b) for b in deform]]

        if settings.weights == "AUTO" and large:
            rep.method = "core solver (proxy)"
        elif settings.weights == "AUTO":
            W = bone_heat(context, obj, arm_obj, deform)
            why = judge_bone_heat(W, body)
            if why is None:
                filled = fill_unweighted(W, V)
                rep.method = "bone heat"
                if filled:
                    rep.warnings.append(f"bone heat left {filled} vertices (debris) unweighted: they copy the "
                                        "weights of the nearest weighted vertex.")
                W = weights_mod.normalize_limit(W, settings.max_influences)
            else:
                rep.warnings.append(f"{why}; used the Skelex weight solver instead.")
                W = None
        if W is None:
            progress(0.8, "skin weights (Skelex solver)" + _core.module("pipeline").first_use_note(weights_mod))
            on_proxy = large or (settings.weights == "AUTO" and fallback_on_proxy)
            W = core_weights(on_proxy)
            how = "core solver (proxy)" if on_proxy else "core solver"
            rep.method = rep.method or (how if settings.weights == "CORE" else how + " (bone heat failed)")
        fill_unweighted(W, V)
        Q = quantize(W)
        rep.timings_s["weights"] = time.perf_counter() - t
    except Exception:
        for o in created:
            data = o.data
            bpy.data.objects.remove(o, do_unlink=True)
            if data is not None and data.users == 0:
                bpy.data.armatures.remove(data)
        raise

    # ---- commit: everything is computed; replace the old rig ----
    progress(0.9, "writing the rig")
    t = time.perf_counter()
    remove_rig(obj)
    arm_obj.name = obj.name + "_rig"
    arm_obj.data.name = obj.name + "_rig"
    arm_obj["skelex_confidence"] = {n: float(c) for n, c in zip(names, conf)}
    warnings = list(dict.fromkeys(rep.warnings + [str(w) for w in getattr(result.skeleton, "warnings", ())]))
    rep.warnings = warnings
    arm_obj["skelex_warnings"] = warnings
    arm_obj["skelex_method"] = rep.method
    arm_obj["skelex_parts"] = list(result.part_names)
    arm_obj["skelex_preset"] = settings.preset
    write_parts(obj, parts, result.part_names)
    write_groups(obj, deform, Q)
    mod = obj.modifiers.new(MODIFIER_NAME, "ARMATURE")
    mod.object = arm_obj
    mw = obj.matrix_world.copy()
    obj.parent = arm_obj
    obj.matrix_parent_inverse = arm_obj.matrix_world.inverted()
    obj.matrix_world = mw
    rep.timings_s["write"] = time.perf_counter() - t
    rep.timings_s["total"] = time.perf_counter() - t0
    rep.armature = arm_obj
    rep.result = result
    rep.n_bones = len(deform)
    progress(1.0, "done")
    return rep
