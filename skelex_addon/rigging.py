"""Rig Scan: the core's result turned into Blender data (armature, weights, part colours).

The work is staged (STYLE.md, :class:`RigJob`): read the mesh arrays
(``foreach_get``), run the core, build the armature in one edit-mode session,
compute the weights (bone heat on a temporary copy of the mesh, the core solver
as fallback), and only then *commit*: retire the previous rigs (Skelex's and any
other, :func:`retire_foreign_rig`) and write vertex groups, the colour attribute,
the Armature modifier and the parent.  Anything that fails before the commit
removes what it created, so a failed run leaves the scene as it was; the user's
geometry is never changed.  :func:`rig_object` runs the stages one after the
other (scripts, headless Blender, ``execute``); :class:`RigRunner` runs the
bpy-free ones in a worker thread for the modal operator (the UI stays live).
"""
import os
import sys
import threading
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
    #: What happens to a rig that is not Skelex's (e.g. an imported Mixamo one), see
    #: :func:`retire_foreign_rig`: 'KEEP_DISABLED' or 'REMOVE'.
    old_rig: str = "KEEP_DISABLED"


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

def _is_ours(mod):
    """Whether the Armature modifier ``mod`` is a Skelex one (its name, or a Skelex armature)."""
    return mod.type == "ARMATURE" and (mod.name == MODIFIER_NAME
                                       or (mod.object is not None and bool(mod.object.get(RIG_TAG))))


def find_rig(obj):
    """The Skelex armature object currently rigging ``obj`` (or None)."""
    for m in obj.modifiers:
        if _is_ours(m) and m.object is not None:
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
        if _is_ours(m):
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


#: What Rig Scan does with a rig that is not Skelex's (``RigSettings.old_rig``).
OLD_RIG_MODES = ("KEEP_DISABLED", "REMOVE")
#: Suffix of the old rig's vertex groups renamed because a new bone has their name.
OLD_GROUP_SUFFIX = ".old"


def foreign_rig(obj):
    """The rig of ``obj`` that is not Skelex's: ``(modifiers, armatures, bone_names)``.

    ``modifiers``: its Armature modifiers that are not Skelex's; ``armatures``: the
    armature objects they use and an armature parent that is not Skelex's;
    ``bone_names``: the set of those armatures' bone names.
    """
    mods = [m for m in obj.modifiers if m.type == "ARMATURE" and not _is_ours(m)]
    arms = []
    for m in mods:
        if m.object is not None and m.object.type == "ARMATURE" and m.object not in arms:
            arms.append(m.object)
    p = obj.parent
    if p is not None and p.type == "ARMATURE" and not p.get(RIG_TAG) and p not in arms:
        arms.append(p)
    bones = set()
    for a in arms:
        bones.update(b.name for b in a.data.bones)
    return mods, arms, bones


def _unparent_keep_world(obj):
    mw = obj.matrix_world.copy()
    obj.parent = None
    obj.parent_type = "OBJECT"
    obj.matrix_world = mw


def _deforms_only(arm, obj):
    """Whether nothing but ``obj`` (and the collections and scenes holding it) uses the
    armature object ``arm``: no other object's modifier, child, constraint or driver."""
    users = bpy.data.user_map(subset=[arm]).get(arm, set())
    return all(u == obj or isinstance(u, (bpy.types.Collection, bpy.types.Scene)) for u in users)


def retire_foreign_rig(obj, new_groups, mode="KEEP_DISABLED"):
    """Make the rig that is not Skelex's stop deforming ``obj`` (the commit, before our groups).

    ``REMOVE``: its Armature modifiers and the vertex groups named after its bones (or
    after a new bone, ``new_groups``) are deleted, the mesh is unparented from its
    armature keeping the world transform, and an armature object that then deforms or
    parents nothing else is deleted too (its action, if any, is kept with a fake user, so
    that it survives saving and can be retargeted).  ``KEEP_DISABLED``: the modifiers
    stay, disabled in the viewport and render; vertex groups whose name a new bone or part
    group takes are renamed with :data:`OLD_GROUP_SUFFIX` (so the new groups get the exact
    bone names; an old modifier enabled again would drive the *new* groups, its own being
    renamed), the armature objects stay.  Either way the mesh is then parented to the
    Skelex rig, so an armature parent of the old rig stops deforming it.

    Returns a list of what was done (for the report), empty when there was no old rig.
    """
    if mode not in OLD_RIG_MODES:
        raise SkelexError(f"unknown old-rig mode '{mode}'; use one of {', '.join(OLD_RIG_MODES)}.")
    mods, arms, bones = foreign_rig(obj)
    new_groups = set(new_groups)
    done = []
    if mode == "REMOVE":
        for m in mods:
            obj.modifiers.remove(m)
        drop = [vg for vg in obj.vertex_groups if vg.name in bones or vg.name in new_groups]
        for vg in drop:
            obj.vertex_groups.remove(vg)
        if obj.parent is not None and obj.parent in arms:
            _unparent_keep_world(obj)
        removed = []
        for a in arms:
            if _deforms_only(a, obj):
                ad = a.animation_data
                if ad is not None and ad.action is not None:
                    ad.action.use_fake_user = True
                data, name = a.data, a.name
                bpy.data.objects.remove(a, do_unlink=True)
                if data.users == 0:
                    bpy.data.armatures.remove(data)
                removed.append(name)
        if mods:
            done.append(f"removed {len(mods)} Armature modifier(s) of the old rig")
        if drop:
            done.append(f"removed {len(drop)} vertex group(s) of the old rig")
        if removed:
            done.append("deleted the old armature " + ", ".join(f"'{n}'" for n in removed))
    else:
        for m in mods:
            m.show_viewport = False
            m.show_render = False
            m.show_in_editmode = False
            m.show_on_cage = False
        renamed = 0
        for vg in list(obj.vertex_groups):
            if vg.name in new_groups:
                vg.name = vg.name + OLD_GROUP_SUFFIX  # (Blender adds .001 if that exists too)
                renamed += 1
        if mods:
            done.append(f"disabled {len(mods)} Armature modifier(s) of the old rig")
        if renamed:
            done.append(f"renamed {renamed} vertex group(s) of the old rig to '<name>{OLD_GROUP_SUFFIX}'")
    return done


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


# --------------------------------------------------------------------------- the staged run

class _Cancelled(Exception):
    """Rig Scan was cancelled (raised by the worker's progress callback between stages).

    Not a SkelexError: the core catches only its own errors, so this one ends the
    analysis wherever it is raised."""


class RigJob:
    """One Rig Scan in stages, shared by :func:`rig_object` (all on the calling thread) and
    the modal operator (:class:`RigRunner`: the stages marked *any* in a worker thread).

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
    """

    #: The analysis, ``run_core``'s signature; None: :func:`run_core` (the modal run sets
    #: its child-process variant).
    core = None

    def __init__(self, context, obj, settings=None, progress=None):
        self.settings = settings or RigSettings()
        self.progress = progress or (lambda f, t: None)
        if obj is None or obj.type != "MESH":
            raise SkelexError("select a mesh object (the scan) to rig.")
        if len(obj.data.vertices) == 0:
            raise SkelexError(f"the mesh '{obj.name}' has no vertices.")
        if int(self.settings.max_influences) < 1:
            raise SkelexError("max influences must be at least 1.")
        if getattr(self.settings, "old_rig", "KEEP_DISABLED") not in OLD_RIG_MODES:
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
        self.geometry = _geometry_hash(obj.data)
        self.rep.n_vertices = len(self.V)
        self.collection_name = obj.users_collection[0].name if obj.users_collection else None
        self.result = None
        self.arm_name = None
        self.W = None
        self.Q = None
        self.plan = None          # 'heat', 'core' or 'core_proxy'
        self.on_proxy = False

    # ---- main-thread helpers

    def target(self):
        """The mesh object, looked up again; SkelexError if it is gone or its geometry changed."""
        obj = bpy.data.objects.get(self.obj_name)
        if obj is None or obj.type != "MESH":
            raise SkelexError(f"the mesh '{self.obj_name}' was removed during Rig Scan.")
        if _geometry_hash(obj.data) != self.geometry:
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
            return self.plan == "heat" and self.W is None and self.Q is None
        if stage == "solve":
            return self.Q is None
        return True

    # ---- stages

    def analyse(self):
        """The core's analysis and everything bpy-free that follows from it (any thread)."""
        s, rep = self.settings, self.rep

        def core_progress(frac, stage):
            self.progress(0.05 + 0.5 * float(frac), f"analysing: {stage}")

        result = (self.core or run_core)(self.V, self.F, s, core_progress, self.stored)
        rep.timings_s["extract"] = time.perf_counter() - self.t0
        for k, v in getattr(result, "timings_s", {}).items():
            if k != "total":
                rep.timings_s["extract." + k] = float(v)
        rep.warnings.extend(str(w) for w in result.warnings)
        self.names, self.parents, self.P, self.kinds, self.conf = rig_joints(result.skeleton, s.loa)
        self.bone_names = bone_names_for(self.names, self.kinds, s.preset)
        self.deform = [b for b in self.bone_names if b]
        self.joint_of_bone = [n for n, b in zip(self.names, self.bone_names) if b]
        n = len(self.V)
        parts = np.asarray(result.parts if result.parts is not None else -np.ones(n), np.int64)
        if parts.shape != (n,):
            raise SkelexError(f"the core returned {parts.shape[0]} part labels for {n} vertices.")
        self.parts = parts
        self.frame = result.prepared.frame
        self.result = result
        prep = getattr(result, "prepared", None)
        has_proxy = bool(s.proxy_above) and getattr(prep, "proxy_V", None) is not None \
            and getattr(prep, "V", None) is not None and len(prep.V) == n
        large = has_proxy and n > int(s.proxy_above)
        # after a failed bone heat a decimated proxy (less than half the vertices) is the cheap solve
        self.fallback_on_proxy = has_proxy and len(prep.proxy_V) < PROXY_FALLBACK_FRACTION * n
        if s.weights == "AUTO" and large:
            self.plan, self.on_proxy = "core_proxy", True
            rep.method = "core solver (proxy)"
        elif s.weights == "AUTO":
            self.plan = "heat"
        else:
            self.plan, self.on_proxy = ("core_proxy", True) if large else ("core", False)
        if self.plan != "heat":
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
                                 self.bone_names, self.frame, collection)
        arm_obj["skelex_job"] = self.token
        self.arm_name = arm_obj.name
        self.rep.timings_s["armature"] = time.perf_counter() - t

    def heat(self, context):
        """Blender's bone heat, judged; on failure the core solver is planned (main thread)."""
        if self.plan != "heat" or self.W is not None:
            return
        obj, arm_obj = self.target(), self.armature()
        self.progress(0.7, "skin weights")
        t = time.perf_counter()
        body = self.parts >= 0
        if not body.any():
            body = np.ones(len(self.V), bool)
        W = bone_heat(context, obj, arm_obj, self.deform)
        why = judge_bone_heat(W, body)
        if why is None:
            filled = fill_unweighted(W, self.V)
            self.rep.method = "bone heat"
            if filled:
                self.rep.warnings.append(f"bone heat left {filled} vertices (debris) unweighted: they copy the "
                                         "weights of the nearest weighted vertex.")
            self.W = _core.module("weights").normalize_limit(W, self.settings.max_influences)
        else:
            self.rep.warnings.append(f"{why}; used the Skelex weight solver instead.")
            self.on_proxy = self.fallback_on_proxy
        self.rep.timings_s["weights"] = self.rep.timings_s.get("weights", 0.0) + time.perf_counter() - t

    def solve(self):
        """The core solver's weights when needed, then the quantized weights (any thread)."""
        if self.Q is not None:
            return
        t = time.perf_counter()
        weights_mod = _core.module("weights")
        if self.W is None:
            self.progress(0.8, "skin weights (Skelex solver)" + _core.module("pipeline").first_use_note(weights_mod))
            self.W = self._core_weights(weights_mod, self.on_proxy)
            how = "core solver (proxy)" if self.on_proxy else "core solver"
            self.rep.method = self.rep.method or (how if self.settings.weights == "CORE"
                                                  else how + " (bone heat failed)")
        fill_unweighted(self.W, self.V)
        self.Q = quantize(self.W)
        self.rep.timings_s["weights"] = self.rep.timings_s.get("weights", 0.0) + time.perf_counter() - t

    def _core_weights(self, weights_mod, on_proxy):
        result, s = self.result, self.settings
        prep, ann = getattr(result, "prepared", None), getattr(result, "annotation", None)
        par_idx = [(-1 if p is None else p) for p in self.parents]
        pb = weights_mod.part_bones_from_names(result.part_names, self.joint_of_bone)
        if on_proxy:
            pparts = None if ann is None else np.asarray(ann.parts, np.int64)
            Wc, cols = weights_mod.solve_weights_on_proxy(prep, self.P, par_idx, self.bone_names, proxy_parts=pparts,
                                                          part_bones=(pb or None) if pparts is not None else None,
                                                          max_influences=s.max_influences)
        else:
            Wc, cols = weights_mod.solve_weights(self.V, self.F, self.P, par_idx, self.bone_names,
                                                 parts=self.parts if result.parts is not None else None,
                                                 part_bones=pb or None, max_influences=s.max_influences)
        Wc = Wc.toarray() if hasattr(Wc, "toarray") else np.asarray(Wc)
        return Wc[:, [cols.index(b) for b in self.deform]]

    def commit(self, context):
        """Everything is computed: retire the old rigs and write the new one (main thread)."""
        obj, arm_obj = self.target(), self.armature()
        if arm_obj is None:
            raise SkelexError("the new armature was removed during Rig Scan; run it again.")
        rep, result = self.rep, self.result
        self.progress(0.9, "writing the rig")
        t = time.perf_counter()
        remove_rig(obj)
        part_groups = [PART_GROUP_PREFIX + nm for nm in result.part_names]
        done = retire_foreign_rig(obj, self.deform + part_groups, getattr(self.settings, "old_rig", "KEEP_DISABLED"))
        del arm_obj["skelex_job"]
        arm_obj.name = obj.name + "_rig"
        arm_obj.data.name = obj.name + "_rig"
        arm_obj["skelex_confidence"] = {n: float(c) for n, c in zip(self.names, self.conf)}
        warnings = list(dict.fromkeys(rep.warnings + [str(w) for w in getattr(result.skeleton, "warnings", ())]))
        rep.warnings = warnings
        rep.old_rig = done
        arm_obj["skelex_warnings"] = warnings
        arm_obj["skelex_method"] = rep.method
        arm_obj["skelex_parts"] = list(result.part_names)
        arm_obj["skelex_preset"] = self.settings.preset
        write_parts(obj, self.parts, result.part_names)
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
        rep.result = result
        rep.n_bones = len(self.deform)
        self.progress(1.0, "done")
        return rep


def rig_object(context, obj, settings=None, progress=None):
    """Rig the mesh object ``obj``: armature, skin weights, part labels (synchronously).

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
    job = RigJob(context, obj, settings, progress)
    try:
        job.analyse()
        job.build(context)
        job.heat(context)
        job.solve()
        return job.commit(context)
    except BaseException:
        job.discard()
        raise


# --------------------------------------------------------------------------- the modal run

#: The interpreter's thread switch interval while a worker runs (Python's default is 5 ms).
#: Blender's main thread takes the GIL for every Python callback (each panel and header
#: draw, each event through a modal handler, each timer) and, while a worker runs Python
#: code, waits up to one switch interval for it each time.  Measured in Blender 4.3's
#: window with a pure-Python worker: 5 ms -> 4 main-loop timer ticks in 5 s (gaps of 2 s),
#: 1 ms -> 52, 0.2 ms -> 204 of the 250 an idle loop gives (largest gap 0.05 s).
WORKER_SWITCH_INTERVAL_S = 0.0002
_switch = {"users": 0, "saved": None}
_switch_lock = threading.Lock()


class worker_priority:
    """Context manager for a worker thread (the analysis, the kernels' warm-up): a short
    thread switch interval (:data:`WORKER_SWITCH_INTERVAL_S`) while any worker runs.  (The
    worker's CPU priority is left alone: a lowered one, holding the GIL on a busy machine,
    kept the UI thread waiting for seconds.)"""

    def __enter__(self):
        with _switch_lock:
            if _switch["users"] == 0:
                _switch["saved"] = sys.getswitchinterval()
                sys.setswitchinterval(min(WORKER_SWITCH_INTERVAL_S, _switch["saved"]))
            _switch["users"] += 1
        return self

    def __exit__(self, *exc):
        with _switch_lock:
            _switch["users"] -= 1
            if _switch["users"] == 0 and _switch["saved"] is not None:
                sys.setswitchinterval(_switch["saved"])
        return False


#: :meth:`RigRunner.stats` of the last modal run that ended (measurements, tests).
LAST_RUN = {}
#: Whether the modal run's analysis runs in a child process (:mod:`core.child`) rather
#: than in its worker thread.  Measured in Blender 4.3's window, 20K scan, busy 2-core
#: host: in a thread the main loop's median gap was 0.46-0.61 s (the Python/numpy parts
#: of the core hold the GIL), with the (lower-priority) child 0.02 s; the child's
#: start-up adds about 2 s to the run.  ``SKELEX_ANALYSIS_IN_THREAD=1`` in the
#: environment selects the thread (measurements).
ANALYSE_IN_CHILD = not os.environ.get("SKELEX_ANALYSIS_IN_THREAD")
#: Worker threads of cancelled runs that have not yet reached their next stage (a new
#: run waits for them rather than competing for the CPU).
_ABANDONED = []


class RigRunner:
    """Runs a :class:`RigJob` from a main-thread loop (the modal operator's timer events).

    Each :meth:`step` does a little and returns ``'RUNNING'``, ``'FINISHED'``,
    ``'CANCELLED'`` or ``'FAILED'`` (then :attr:`error` is the message for the user).  The
    bpy-free stages run in a worker thread, the core's analysis in a child process that the
    worker waits on (:data:`ANALYSE_IN_CHILD`); their progress is recorded in
    :attr:`status` (``(fraction, text)``) for the caller to show, and :meth:`cancel` kills
    the child, makes the worker's next progress call raise, and the run end at once with
    nothing created.

    Parameters
    ----------
    context, obj, settings
        As for :func:`rig_object`.
    wait : callable() -> str or None, optional
        While it returns a text (e.g. the kernels' first-use preparation), the run waits
        and shows it.
    """

    MAIN_STAGES = ("build", "heat", "commit")

    def __init__(self, context, obj, settings=None, wait=None):
        self.status = (0.0, "starting")
        self.error = None
        self.report = None
        self._cancel = False
        self._wait = wait
        self._thread = None
        self._exc = None
        self._child = None        # the analysis' ChildExtraction while it runs
        self.in_child = False     # whether the analysis ran in a child process
        self.waited_s = 0.0
        self._t_wait = None
        self.t_start = time.perf_counter()
        self.state = "RUNNING"
        self.steps = 0
        self.max_gap_s = 0.0      # longest time between two steps while the worker ran
        self.long_gaps = []       # (gap over 0.1 s, the status then)
        self._last_step = None
        self.job = RigJob(context, obj, settings, self._progress)
        if ANALYSE_IN_CHILD:
            self.job.core = self._core_in_child
        self._stages = ["analyse", "build", "heat", "solve", "commit"]

    def _core_in_child(self, V, F, settings, progress, stored=None):
        """:func:`run_core` with the extraction in a child process (worker thread); in this
        thread when no child can be started (or :data:`EXTRACTOR` is set)."""
        child = _core.module("child")
        if EXTRACTOR is not None or child.command() is None:
            return run_core(V, F, settings, progress, stored)
        pipeline = _core.module("pipeline")
        local = stored is not None and pipeline.similarity_scale(stored[1]) is not None
        try:
            ch = child.ChildExtraction(stored[0] if local else V, F, n_scales=settings.n_scales)
        except SkelexError:
            return run_core(V, F, settings, progress, stored)
        self._child, self.in_child = ch, True
        try:
            if self._cancel:
                raise _Cancelled()
            result = ch.run(progress)
        except SkelexError:
            if self._cancel:
                raise _Cancelled() from None
            raise
        finally:
            ch.terminate()
            self._child = None
        return pipeline.mapped_result(result, stored[1]) if local else result

    def _progress(self, fraction, text):
        # only the worker is stopped here: the main-thread stages are short and end cleanly
        # (their cancel is the next step), and commit's last call must not undo a commit
        if self._cancel and threading.current_thread() is not threading.main_thread():
            raise _Cancelled()
        self.status = (float(fraction), text)

    def cancel(self):
        """Stop the run: the analysis' child is killed, the worker stops at its next
        stage, the new armature is removed."""
        self._cancel = True
        ch = self._child
        if ch is not None:
            ch.terminate()

    def _start_thread(self, stage):
        def work():
            try:
                with worker_priority():
                    getattr(self.job, stage)()
            except BaseException as exc:  # (handed to the main thread)
                self._exc = exc
        self._exc = None
        self._thread = threading.Thread(target=work, name=f"skelex-{stage}", daemon=True)
        self._thread.start()

    def stats(self):
        """The run's figures: state, seconds, steps taken, ``max_gap_s`` (the longest the
        main loop went without a step while the worker ran: how long the UI was starved)."""
        return {"state": self.state, "seconds": time.perf_counter() - self.t_start, "steps": self.steps,
                "max_gap_s": self.max_gap_s, "waited_s": self.waited_s, "long_gaps": list(self.long_gaps[:20]),
                "in_child": self.in_child}

    def _end(self, state, error=None):
        self.state = state
        ch = self._child
        if ch is not None:
            ch.terminate()
        LAST_RUN.clear()
        LAST_RUN.update(self.stats())
        if self._thread is not None and self._thread.is_alive():
            _ABANDONED.append(self._thread)
        self._thread = None
        if state != "FINISHED":
            self.job.discard()
        self.error = error
        return state

    def step(self, context):
        """Advance the run; see the class docstring for the return values."""
        t = time.perf_counter()
        if self._last_step is not None and self._thread is not None:
            gap = t - self._last_step
            self.max_gap_s = max(self.max_gap_s, gap)
            if gap > 0.1:
                self.long_gaps.append((round(gap, 3), self.status[1]))
        self._last_step = t
        self.steps += 1
        if self.state != "RUNNING":
            return self.state
        if self._cancel:
            return self._end("CANCELLED")
        if self._thread is not None:
            if self._thread.is_alive():
                return "RUNNING"
            self._thread = None
            exc, self._exc = self._exc, None
            if exc is not None:
                return self._failed(exc)
            self._stages.pop(0)
        elif self._stages and self._stages[0] == "analyse":
            # before the analysis: wait for the kernels' preparation and cancelled runs
            while _ABANDONED and not _ABANDONED[0].is_alive():
                _ABANDONED.pop(0)
            text = self._wait() if self._wait is not None else None
            if text is None and _ABANDONED:
                text = "waiting for the cancelled run to stop"
            if text is not None:
                if self._t_wait is None:
                    self._t_wait = time.perf_counter()
                self.status = (0.0, text)
                return "RUNNING"
            if self._t_wait is not None:
                self.waited_s = time.perf_counter() - self._t_wait
                self.job.rep.timings_s["wait"] = self.waited_s
        while self._stages and not self.job.needs(self._stages[0]):
            self._stages.pop(0)
        if not self._stages:
            return self._end("FINISHED")
        stage = self._stages[0]
        if stage not in self.MAIN_STAGES:
            self.status = STAGE_PROGRESS[stage]
            self._start_thread(stage)
            return "RUNNING"
        if context.mode != "OBJECT":
            self.status = (self.status[0], "waiting for Object Mode to write the rig")
            return "RUNNING"
        try:
            out = getattr(self.job, stage)(context)
        except BaseException as exc:
            return self._failed(exc)
        self._stages.pop(0)
        if stage == "commit":
            self.report = out
            return self._end("FINISHED")
        while self._stages and not self.job.needs(self._stages[0]):
            self._stages.pop(0)
        if self._stages:
            self.status = STAGE_PROGRESS[self._stages[0]]
        return "RUNNING"

    def _failed(self, exc):
        if isinstance(exc, _Cancelled):
            return self._end("CANCELLED")
        if isinstance(exc, SkelexError):
            return self._end("FAILED", f"Skelex: {exc}")
        import traceback

        traceback.print_exception(type(exc), exc, exc.__traceback__)  # details on the console
        return self._end("FAILED", f"Skelex: unexpected failure ({type(exc).__name__}: {exc}).")


#: The progress shown while a stage is about to run (what the stage itself reports first).
STAGE_PROGRESS = {"analyse": (0.05, "analysing"), "build": (0.6, "building the armature"),
                  "heat": (0.7, "skin weights"), "solve": (0.8, "skin weights"),
                  "commit": (0.9, "writing the rig")}
