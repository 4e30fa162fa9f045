"""Rig Scan on dev bodies (ground-truth skeleton path) with the real bpy module."""
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_helpers import (BODIES, evaluated_coords, ground_truth, known, new_mesh_object,  # noqa: E402
                             rig_scan, scene, scene_state, vertex_weights)  # noqa: F401 (scene: fixture)

pytestmark = pytest.mark.skipif(not os.path.isdir(BODIES), reason="dev bodies not available")


def _import(body_id):
    bpy.ops.wm.ply_import(filepath=os.path.join(BODIES, body_id + ".ply"))
    return bpy.context.active_object


def _ground_truth_joints(body_id, obj):
    """Ground-truth joint positions (name -> world position) of a dev body under the object's transform."""
    import json

    from core.skeleton import from_ground_truth

    sk = from_ground_truth(json.load(open(os.path.join(BODIES, body_id + ".joints.json"))))
    M = np.array(obj.matrix_world)
    P = np.asarray(sk.positions) @ M[:3, :3].T + M[:3, 3]
    return dict(zip(sk.names, P))


def test_rig_scan_dev_body(scene):
    """The real path: the core extraction on a dev body, through the operator."""
    from gt_fixture import expected_parents
    from skelex_addon import rigs

    obj = _import("dev01_m_avg_A")
    # a non-trivial object transform: the rig must follow the world-space body
    obj.rotation_euler = (np.pi / 2, 0.0, 0.3)
    obj.location = (1.0, -2.0, 0.5)
    bpy.context.view_layer.update()
    co0 = np.empty(len(obj.data.vertices) * 3, np.float32)
    obj.data.vertices.foreach_get("co", co0)
    n_poly = len(obj.data.polygons)
    assert bpy.ops.skelex.rig_scan() == {"FINISHED"}
    arm = bpy.data.objects["dev01_m_avg_A_rig"]
    assert arm.type == "ARMATURE"
    assert arm["skelex_method"] == "bone heat"
    bones = {b.name: (b.parent.name if b.parent else None) for b in arm.data.bones}
    # the H-ANIM hierarchy, every limb joint present
    assert bones == expected_parents(list(bones))
    for s in "lr":
        assert {f"{s}_hip", f"{s}_knee", f"{s}_talocrural", f"{s}_shoulder", f"{s}_elbow",
                f"{s}_radiocarpal"} <= set(bones)
    assert {"humanoid_root", "sacroiliac", "skullbase"} <= set(bones)
    # bone heads where the body's joints are (world space, through the object transform)
    gt = _ground_truth_joints("dev01_m_avg_A", obj)
    Mw = np.array(arm.matrix_world)
    err = {b.name: np.linalg.norm(np.array(b.head_local) @ Mw[:3, :3].T + Mw[:3, 3] - gt[b.name])
           for b in arm.data.bones if b.name in gt}
    limbs = [e for n, e in err.items() if n[2:] in ("knee", "elbow", "hip", "shoulder", "talocrural", "radiocarpal")]
    assert len(limbs) == 12 and np.mean(limbs) < 0.04 and max(err.values()) < 0.15, err
    # geometry untouched: same coordinates and faces; only groups, colours and a modifier added
    co1 = np.empty_like(co0)
    obj.data.vertices.foreach_get("co", co1)
    assert np.array_equal(co0, co1) and len(obj.data.polygons) == n_poly
    assert "skelex_part" in obj.data.color_attributes
    assert [m.type for m in obj.modifiers] == ["ARMATURE"] and obj.modifiers[0].object == arm
    assert obj.parent == arm
    W = vertex_weights(obj, list(bones))
    assert (W.sum(1) > 0).all(), "every vertex weighted"
    assert np.allclose(W.sum(1), 1.0, atol=2e-3)
    assert ((W > 0).sum(1) <= 4).all()
    assert (W.max(axis=0) > 0.5).all(), "every bone drives some vertex"
    # part groups and colours follow the core's labels
    names = list(arm["skelex_parts"])
    assert {"trunk", "head", "l_arm", "r_arm", "l_leg", "r_leg", "l_hand", "r_hand"} <= set(names)
    labels = -np.ones(len(obj.data.vertices), int)
    for p, name in enumerate(names):
        vg = obj.vertex_groups[rigs.PART_GROUP_PREFIX + name]
        for v in obj.data.vertices:
            if any(g.group == vg.index for g in v.groups):
                labels[v.index] = p
    col = np.empty(len(obj.data.vertices) * 4, np.float32)
    obj.data.color_attributes["skelex_part"].data.foreach_get("color", col)
    col = col.reshape(-1, 4)
    from core.parts import part_colour
    hand = labels == names.index("l_hand")
    assert hand.sum() > 100 and np.array_equal(col[hand], np.tile(np.float32(part_colour("l_hand") + (1.0,)),
                                                                  (hand.sum(), 1)))
    legend = [(it.label, tuple(it.color)) for it in bpy.context.scene.skelex_legend]
    assert [n for n, _ in legend] == names
    assert np.allclose(dict(legend)["l_hand"], part_colour("l_hand") + (1.0,))
    # the l_hand vertices are weighted to the left forearm/hand bones
    lh = [list(bones).index(n) for n in ("l_radiocarpal", "l_elbow")]
    assert W[hand][:, lh].sum(1).mean() > 0.9
    # the rest pose leaves the mesh where it was
    assert np.allclose(evaluated_coords(obj), np.array(co0).reshape(-1, 3) @ np.array(obj.matrix_world)[:3, :3].T
                       + np.array(obj.matrix_world)[:3, 3], atol=1e-4)
    # per-joint confidence and the core's per-step timings are kept
    assert set(bones) <= set(arm["skelex_confidence"].keys())


def test_rig_scan_large_mesh_path_on_the_proxy(scene):
    """Above the proxy threshold the weights are solved on the core's proxy (real extraction)."""
    obj = _import("dev12_m_muscular_A_scan20k")
    bpy.context.scene.skelex.proxy_above = 10_000
    assert bpy.ops.skelex.rig_scan() == {"FINISHED"}
    arm = bpy.data.objects["dev12_m_muscular_A_scan20k_rig"]
    assert arm["skelex_method"] == "core solver (proxy)"
    bones = [b.name for b in arm.data.bones]
    W = vertex_weights(obj, bones)
    assert (W.sum(1) > 0).all() and np.allclose(W.sum(1), 1.0, atol=2e-3) and ((W > 0).sum(1) <= 4).all()
    assert (W.max(axis=0) > 0).all(), "no empty bone group"
    # the shin follows the knee bone: vertices between knee and ankle are mostly l_knee
    gt = _ground_truth_joints("dev12_m_muscular_A_scan20k", obj)
    V = np.array([v.co for v in obj.data.vertices])
    knee, ankle = gt["l_knee"], gt["l_talocrural"]
    axis = (ankle - knee) / np.linalg.norm(ankle - knee)
    t = (V - knee) @ axis
    radial = np.linalg.norm(V - knee - t[:, None] * axis, axis=1)
    shin = (t > 0.1) & (t < np.linalg.norm(ankle - knee) - 0.08) & (radial < 0.08)
    assert shin.sum() > 50
    assert np.median(W[shin, bones.index("l_knee")]) > 0.9


def _bend(arm, bone, angle):
    pb = arm.pose.bones[bone]
    pb.rotation_mode = "XYZ"
    pb.rotation_euler = (angle, 0.0, 0.0)
    bpy.context.view_layer.update()


def test_knee_and_elbow_bend_the_right_way(scene):
    obj = _import("dev01_m_avg_A")
    res = ground_truth("dev01_m_avg_A", obj)
    rig_scan(known(res))
    arm = bpy.data.objects["dev01_m_avg_A_rig"]
    rest = evaluated_coords(obj)
    front = np.asarray(res.frame.front)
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
    up = np.asarray(res.frame.up)
    d0 = np.linalg.norm(rest[hand] - sk["l_shoulder"], axis=1)
    d1 = np.linalg.norm(rest[hand] + moved[hand] - sk["l_shoulder"], axis=1)
    assert np.median(d0 - d1) > 0.1                         # flexion: the hand comes to the shoulder
    assert np.median(moved[hand] @ up) > 0.1 and np.median(moved[hand] @ front) > 0.0


def test_rig_twice_replaces_the_rig(scene):
    obj = _import("dev01_m_avg_A")
    res = ground_truth("dev01_m_avg_A", obj)
    rig_scan(known(res))
    first = scene_state()
    bpy.context.scene.skelex.preset = "mixamo"
    rig_scan(known(res))
    assert len(bpy.data.armatures) == 1 and len([o for o in bpy.data.objects if o.type == "ARMATURE"]) == 1
    names = {g.name for g in obj.vertex_groups}
    assert "mixamorig:LeftLeg" in names and "l_knee" not in names
    assert len(obj.modifiers) == 1
    assert len(obj.data.color_attributes) == 1
    assert set(first["objects"]) == set(scene_state()["objects"])


def test_quantize_and_bulk_group_write_round_trip(scene):
    """Weights reach the vertex groups exactly on the 1/1024 grid, rows summing to one."""
    from core.rig import WEIGHT_STEPS, quantize
    from skelex_addon import rigging

    n, b = 60_000, 12
    rng = np.random.default_rng(3)
    V = rng.random((n, 3))
    obj = new_mesh_object("pts", V, np.array([[0, 1, 2]]))
    W = np.zeros((n, b))
    cols = (np.arange(n)[:, None] // 5000 + np.arange(4)[None]) % b
    W[np.arange(n)[:, None], cols] = rng.random((n, 4)) ** 3
    rows = np.arange(0, n, 7)
    W[rows, cols[rows, 0]] += 5.0               # some rows dominated by one bone
    Q = quantize(W)
    assert (Q.sum(1) == WEIGHT_STEPS).all() and (Q >= 0).all()
    # largest remainder: every quantized weight within one step of the exact one
    exact = W / W.sum(1, keepdims=True) * WEIGHT_STEPS
    assert np.abs(Q - exact).max() < 1.0 and ((Q > 0) <= (W > 0)).all()
    names = [f"b{j}" for j in range(b)]
    rigging.write_groups(obj, names, Q)
    got = vertex_weights(obj, names)
    assert np.array_equal(got * WEIGHT_STEPS, Q.astype(float))
    assert max(len(v.groups) for v in obj.data.vertices) <= 4
