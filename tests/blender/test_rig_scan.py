"""Rig Scan on dev bodies (ground-truth skeleton path) with the real bpy module."""
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_helpers import (BODIES, evaluated_coords, scene, new_mesh_object, scene_state,  # noqa: E402
                             use_ground_truth, vertex_weights)  # noqa: F401 (scene: fixture)

pytestmark = pytest.mark.skipif(not os.path.isdir(BODIES), reason="dev bodies not available")


def _import(body_id):
    bpy.ops.wm.ply_import(filepath=os.path.join(BODIES, body_id + ".ply"))
    return bpy.context.active_object


def test_rig_scan_dev_body(scene):
    from core.skeleton import PARENT
    from skelex_addon import rigging

    obj = _import("dev01_m_avg_A")
    # a non-trivial object transform: the rig must follow the world-space body
    obj.rotation_euler = (np.pi / 2, 0.0, 0.3)
    obj.location = (1.0, -2.0, 0.5)
    bpy.context.view_layer.update()
    res = use_ground_truth("dev01_m_avg_A", obj)
    co0 = np.empty(len(obj.data.vertices) * 3, np.float32)
    obj.data.vertices.foreach_get("co", co0)
    n_poly = len(obj.data.polygons)
    assert bpy.ops.skelex.rig_scan() == {"FINISHED"}
    arm = bpy.data.objects["dev01_m_avg_A_rig"]
    assert arm.type == "ARMATURE"
    bones = {b.name: (b.parent.name if b.parent else None) for b in arm.data.bones}
    expected = {n: PARENT[n] for n, k in zip(res.skeleton.names, res.skeleton.kinds) if k == "joint"}
    assert bones == expected
    # geometry untouched: same coordinates and faces; only groups, colours and a modifier added
    co1 = np.empty_like(co0)
    obj.data.vertices.foreach_get("co", co1)
    assert np.array_equal(co0, co1) and len(obj.data.polygons) == n_poly
    assert "skelex_part" in obj.data.color_attributes
    assert [m.type for m in obj.modifiers] == ["ARMATURE"] and obj.modifiers[0].object == arm
    assert obj.parent == arm
    W = vertex_weights(obj, list(bones))
    assert (W.sum(1) > 0).all()
    assert np.allclose(W.sum(1), 1.0, atol=2e-3)
    assert ((W > 0).sum(1) <= 4).all()
    # part groups and colours follow the labels
    for p, name in enumerate(res.part_names):
        vg = obj.vertex_groups[rigging.PART_GROUP_PREFIX + name]
        assert vg is not None
    col = np.empty(len(obj.data.vertices) * 4, np.float32)
    obj.data.color_attributes["skelex_part"].data.foreach_get("color", col)
    col = col.reshape(-1, 4)
    from skelex_addon.palette import color_of
    hand = res.parts == res.part_names.index("l_hand")
    assert np.allclose(col[hand, :3], color_of("l_hand")[:3])
    # the rest pose leaves the mesh where it was
    assert np.allclose(evaluated_coords(obj), np.array(co0).reshape(-1, 3) @ np.array(obj.matrix_world)[:3, :3].T
                       + np.array(obj.matrix_world)[:3, 3], atol=1e-4)
    # per-joint confidence and warnings are kept for the panel
    assert set(arm["skelex_confidence"].keys()) == set(res.skeleton.names)
    assert any("ground-truth" in w for w in arm["skelex_warnings"])


def _bend(arm, bone, angle):
    pb = arm.pose.bones[bone]
    pb.rotation_mode = "XYZ"
    pb.rotation_euler = (angle, 0.0, 0.0)
    bpy.context.view_layer.update()


def test_knee_and_elbow_bend_the_right_way(scene):
    obj = _import("dev01_m_avg_A")
    res = use_ground_truth("dev01_m_avg_A", obj)
    assert bpy.ops.skelex.rig_scan() == {"FINISHED"}
    arm = bpy.data.objects["dev01_m_avg_A_rig"]
    rest = evaluated_coords(obj)
    front = np.asarray(res.prepared.frame.front)
    sk = res.skeleton
    knee, ankle = sk["l_knee"], sk["l_talocrural"]
    _bend(arm, "l_knee", np.radians(60))
    moved = evaluated_coords(obj) - rest
    parts = res.parts
    shin = (parts == res.part_names.index("l_leg")) & (rest[:, 1] < knee[1] - 0.1) & (rest[:, 1] > ankle[1] + 0.05)
    thigh = (parts == res.part_names.index("l_leg")) & (rest[:, 1] > knee[1] + 0.15)
    assert shin.sum() > 50 and thigh.sum() > 50
    assert np.median(np.linalg.norm(moved[shin], axis=1)) > 0.1
    assert np.median(moved[shin] @ front) < -0.05          # the shin swings backwards
    assert np.percentile(np.linalg.norm(moved[thigh], axis=1), 95) < 0.01
    _bend(arm, "l_knee", 0.0)
    _bend(arm, "l_elbow", np.radians(60))
    moved = evaluated_coords(obj) - rest
    hand = parts == res.part_names.index("l_hand")
    up = np.asarray(res.prepared.frame.up)
    d0 = np.linalg.norm(rest[hand] - sk["l_shoulder"], axis=1)
    d1 = np.linalg.norm(rest[hand] + moved[hand] - sk["l_shoulder"], axis=1)
    assert np.median(d0 - d1) > 0.1                         # flexion: the hand comes to the shoulder
    assert np.median(moved[hand] @ up) > 0.1 and np.median(moved[hand] @ front) > 0.0


def test_rig_twice_replaces_the_rig(scene):
    obj = _import("dev01_m_avg_A")
    use_ground_truth("dev01_m_avg_A", obj)
    assert bpy.ops.skelex.rig_scan() == {"FINISHED"}
    first = scene_state()
    bpy.context.scene.skelex.preset = "mixamo"
    assert bpy.ops.skelex.rig_scan() == {"FINISHED"}
    assert len(bpy.data.armatures) == 1 and len([o for o in bpy.data.objects if o.type == "ARMATURE"]) == 1
    names = {g.name for g in obj.vertex_groups}
    assert "mixamorig:LeftLeg" in names and "l_knee" not in names
    assert len(obj.modifiers) == 1
    assert len(obj.data.color_attributes) == 1
    assert set(first["objects"]) == set(scene_state()["objects"])
