"""Rig Scan on a mesh that already has a rig that is not Skelex's (an imported Mixamo character):
one active rig afterwards, ours, driving our own groups (both ``old_rig`` modes), and re-runs."""
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_helpers import (BODIES, evaluated_coords, ground_truth, known, rig_scan, scene,  # noqa: E402,F401
                             vertex_weights)

pytestmark = pytest.mark.skipif(not os.path.isdir(BODIES), reason="dev bodies not available")

BODY = "dev01_m_avg_A"
#: The old rig's bones: Mixamo names, the ones our mixamo preset also makes and one it does not.
OLD_BONES = ["mixamorig:Hips", "mixamorig:Spine", "mixamorig:LeftUpLeg", "mixamorig:LeftLeg",
             "mixamorig:RightUpLeg", "mixamorig:RightLeg", "mixamorig:LeftHandIndex1"]


def _import():
    bpy.ops.wm.ply_import(filepath=os.path.join(BODIES, BODY + ".ply"))
    return bpy.context.active_object


def _old_rig(obj, how="modifier"):
    """What a glTF importer leaves: an armature 'Armature' parenting the mesh, an Armature modifier
    on it (or, ``how='parent'``, armature-deform parenting without modifier) and one vertex group
    per bone.  The old 'mixamorig:LeftLeg' group holds every vertex, and that bone is posed, so
    the old rig visibly deforms the whole body while it is active."""
    arm = bpy.data.objects.new("Armature", bpy.data.armatures.new("Armature"))
    bpy.context.scene.collection.objects.link(arm)
    arm.location = (0.3, 0.2, 0.0)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    for i, name in enumerate(OLD_BONES):
        b = arm.data.edit_bones.new(name)
        b.head = (0.0, 0.0, 0.2 * i)
        b.tail = (0.0, 0.0, 0.2 * i + 0.15)
    bpy.ops.object.mode_set(mode="OBJECT")
    n = len(obj.data.vertices)
    for j, name in enumerate(OLD_BONES):
        vg = obj.vertex_groups.new(name=name)
        vg.add(list(range(n)) if name == "mixamorig:LeftLeg" else list(range(j, n, 7)), 1.0, "REPLACE")
    obj.vertex_groups.new(name="pin").add(list(range(0, n, 3)), 0.5, "REPLACE")
    bpy.context.view_layer.update()
    mw = obj.matrix_world.copy()
    obj.parent = arm
    if how == "modifier":
        obj.modifiers.new("Armature", "ARMATURE").object = arm
    else:
        obj.parent_type = "ARMATURE"
    obj.matrix_parent_inverse = arm.matrix_world.inverted()
    obj.matrix_world = mw
    pb = arm.pose.bones["mixamorig:LeftLeg"]
    pb.rotation_mode = "XYZ"
    pb.rotation_euler = (0.8, 0.0, 0.0)
    pb.keyframe_insert("rotation_euler", frame=1)  # an action: kept if the armature is deleted
    bpy.context.view_layer.objects.active = obj
    bpy.context.view_layer.update()
    return arm


def _rest_world(obj):
    co = np.empty(len(obj.data.vertices) * 3, np.float32)
    obj.data.vertices.foreach_get("co", co)
    M = np.array(obj.matrix_world)
    return co.reshape(-1, 3) @ M[:3, :3].T + M[:3, 3]


def _group_weights(obj, name):
    return vertex_weights(obj, [name])[:, 0]


def _check_one_rig_ours(obj, res, rest0):
    """Exactly one enabled armature deformer, ours, with exactly named groups; rest pose = the
    mesh; our knee moves the left shin and nothing outside the left leg."""
    from skelex_addon import rigs

    arm = rigs.find_rig(obj)
    assert arm is not None and arm.get(rigs.RIG_TAG)
    enabled = [m for m in obj.modifiers if m.type == "ARMATURE" and (m.show_viewport or m.show_render)]
    assert [(m.name, m.object) for m in enabled] == [(rigs.MODIFIER_NAME, arm)]
    assert obj.parent == arm and obj.parent_type == "OBJECT"
    bones = [b.name for b in arm.data.bones]
    groups = {vg.name for vg in obj.vertex_groups}
    assert set(bones) <= groups
    assert not any(g.endswith(".001") for g in groups), sorted(groups)
    assert "mixamorig:LeftLeg" in bones
    # the rest pose leaves the mesh where it was: the old (posed) rig deforms nothing any more
    rest = evaluated_coords(obj)
    assert np.abs(rest - rest0).max() < 1e-4
    # our knee weights: the left shin, not the whole body the old group held
    w = _group_weights(obj, "mixamorig:LeftLeg")
    parts = res.parts
    leg = np.isin(parts, [res.part_names.index(p) for p in ("l_leg", "l_foot") if p in res.part_names])
    assert (w[~leg] == 0).mean() > 0.99 and w[leg].max() > 0.9
    pb = arm.pose.bones["mixamorig:LeftLeg"]
    pb.rotation_mode = "XYZ"
    pb.rotation_euler = (np.radians(60), 0.0, 0.0)
    bpy.context.view_layer.update()
    moved = np.linalg.norm(evaluated_coords(obj) - rest, axis=1)
    pb.rotation_euler = (0.0, 0.0, 0.0)
    bpy.context.view_layer.update()
    knee = res.skeleton["l_knee"]
    up = np.asarray(res.frame.up)
    shin = leg & ((rest - knee) @ up < -0.1)
    assert shin.sum() > 50 and np.median(moved[shin]) > 0.1
    assert moved[~leg].max() < 1e-3, f"{(moved[~leg] >= 1e-3).sum()} vertices outside the left leg moved"
    return arm


@pytest.mark.parametrize("how", ["modifier", "parent"])
def test_remove_mode_deletes_the_old_rig(scene, how):
    obj = _import()
    rest0 = _rest_world(obj)
    old = _old_rig(obj, how)
    assert np.abs(_rest_world(obj) - rest0).max() < 1e-5
    assert np.abs(evaluated_coords(obj) - rest0).max() > 0.05  # the old rig deforms the body
    pin0 = _group_weights(obj, "pin")
    res = ground_truth(BODY, obj)
    s = bpy.context.scene.skelex
    s.preset, s.old_rig = "mixamo", "REMOVE"
    action = old.animation_data.action
    rig_scan(known(res))
    _check_one_rig_ours(obj, res, rest0)
    assert [m.type for m in obj.modifiers] == ["ARMATURE"]
    groups = {vg.name for vg in obj.vertex_groups}
    # the old bones' groups are gone (also the one our preset has no bone for), 'pin' stays as it was
    assert "mixamorig:LeftHandIndex1" not in groups and not any(g.endswith(".old") for g in groups)
    assert np.array_equal(_group_weights(obj, "pin"), pin0)
    # the old armature deformed nothing else: deleted, its action kept for retargeting
    assert "Armature" not in bpy.data.objects and "Armature" not in bpy.data.armatures
    assert action.name in bpy.data.actions and action.use_fake_user
    assert len([o for o in bpy.data.objects if o.type == "ARMATURE"]) == 1


def test_remove_mode_keeps_an_old_armature_that_deforms_another_mesh(scene):
    obj = _import()
    rest0 = _rest_world(obj)
    old = _old_rig(obj)
    bpy.ops.mesh.primitive_cube_add(size=0.1)
    eyes = bpy.context.active_object
    eyes.modifiers.new("Armature", "ARMATURE").object = old
    bpy.context.view_layer.objects.active = obj
    res = ground_truth(BODY, obj)
    s = bpy.context.scene.skelex
    s.preset, s.old_rig = "mixamo", "REMOVE"
    rig_scan(known(res))
    _check_one_rig_ours(obj, res, rest0)
    assert "Armature" in bpy.data.objects and eyes.modifiers["Armature"].object == old
    assert eyes.modifiers["Armature"].show_viewport


def test_keep_disabled_mode_then_re_runs_with_other_presets(scene):
    from skelex_addon import rigs

    obj = _import()
    rest0 = _rest_world(obj)
    old = _old_rig(obj)
    leg0 = _group_weights(obj, "mixamorig:LeftLeg")
    index0 = _group_weights(obj, "mixamorig:LeftHandIndex1")
    res = ground_truth(BODY, obj)
    s = bpy.context.scene.skelex
    s.preset, s.old_rig = "mixamo", "KEEP_DISABLED"
    rig_scan(known(res))
    _check_one_rig_ours(obj, res, rest0)
    m = obj.modifiers["Armature"]
    assert m.object == old and not m.show_viewport and not m.show_render
    assert "Armature" in bpy.data.objects
    # clashing old groups renamed with their weights; the others untouched
    assert np.array_equal(_group_weights(obj, "mixamorig:LeftLeg.old"), leg0)
    assert np.array_equal(_group_weights(obj, "mixamorig:LeftHandIndex1"), index0)
    assert "mixamorig:Hips.old" in obj.vertex_groups and "pin" in obj.vertex_groups

    # another preset: our mixamo rig is replaced, the old rig stays as it was
    groups_before = {vg.name for vg in obj.vertex_groups if vg.name.endswith(".old")}
    s.preset = "hanim2"
    rig_scan(known(res))
    arm = rigs.find_rig(obj)
    bones = {b.name for b in arm.data.bones}
    assert "l_knee" in bones
    groups = {vg.name for vg in obj.vertex_groups}
    assert bones <= groups and "mixamorig:LeftLeg" not in groups and "mixamorig:Spine" not in groups
    assert {g for g in groups if g.endswith(".old")} == groups_before
    enabled = [m for m in obj.modifiers if m.type == "ARMATURE" and m.show_viewport]
    assert [m.object for m in enabled] == [arm]
    assert len([o for o in bpy.data.objects if o.get(rigs.RIG_TAG)]) == 1
    assert np.abs(evaluated_coords(obj) - rest0).max() < 1e-4

    # and mixamo again: exact names once more, no second '.old'
    s.preset = "mixamo"
    rig_scan(known(res))
    _check_one_rig_ours(obj, res, rest0)
    groups = {vg.name for vg in obj.vertex_groups}
    assert {g for g in groups if ".old" in g} == groups_before


def test_failed_run_on_a_rigged_mesh_leaves_everything_as_it_was(scene, monkeypatch):
    from skelex_addon import rigging

    obj = _import()
    _old_rig(obj)
    res = ground_truth(BODY, obj)
    bpy.context.scene.skelex.preset = "mixamo"
    before = _state()

    def boom(*a, **k):
        raise RuntimeError("simulated failure in bone heat")
    monkeypatch.setattr(rigging, "bone_heat", boom)
    for mode in ("REMOVE", "KEEP_DISABLED"):
        bpy.context.scene.skelex.old_rig = mode
        with pytest.raises(RuntimeError, match="simulated failure"):
            rig_scan(known(res))
        assert _state() == before


def _state():
    """Objects, their parents, modifiers (with their switches), vertex groups (with weights),
    mesh attributes and data blocks."""
    out = {"data": {k: sorted(x.name for x in getattr(bpy.data, k))
                    for k in ("objects", "meshes", "armatures", "actions")}}
    for o in bpy.data.objects:
        d = {"parent": (o.parent.name if o.parent else None, o.parent_type),
             "matrix": np.round(np.array(o.matrix_world), 6).tolist(),
             "modifiers": [(m.name, m.type, getattr(m, "object", None) and m.object.name, m.show_viewport,
                            m.show_render) for m in o.modifiers]}
        if o.type == "MESH":
            names = [vg.name for vg in o.vertex_groups]
            d["groups"] = names
            d["weights"] = hash(vertex_weights(o, names).tobytes())
            d["attributes"] = sorted(a.name for a in o.data.attributes)
        out[o.name] = d
    return out
