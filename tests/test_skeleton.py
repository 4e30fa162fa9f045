"""Tests of core.skeleton: H-ANIM hierarchy, name presets, JSON round trip."""
import json
import os

import numpy as np
import pytest

from conftest import BODIES
from core.errors import SkelexError
from core.joints import Joint, JointSet
from core.skeleton import (HIERARCHY, JOINT_NAMES, PARENT, PRESETS, Skeleton, bone_name_map,
                           build_skeleton, from_ground_truth)


def _gt(body="dev01_m_avg_A"):
    path = os.path.join(BODIES, body + ".joints.json")
    if not os.path.exists(path):
        pytest.skip("ground-truth bodies not available")
    with open(path) as fh:
        return json.load(fh)


def test_hierarchy_is_hanim_tree():
    roots = [n for n, p, _ in HIERARCHY if p is None]
    assert roots == ["humanoid_root"]
    assert len(set(JOINT_NAMES)) == len(JOINT_NAMES) == 29
    # H-ANIM 2.0 chains (NOTES.md section 4)
    chain = ["skull_tip", "skullbase", "vc4", "vt1", "vt10", "vl1", "vl5", "humanoid_root"]
    for child, parent in zip(chain, chain[1:]):
        assert PARENT[child] == parent
    for s in "lr":
        arm = [f"{s}_hand_tip", f"{s}_radiocarpal", f"{s}_elbow", f"{s}_shoulder", f"{s}_sternoclavicular", "vt1"]
        leg = [f"{s}_forefoot_tip", f"{s}_metatarsophalangeal", f"{s}_talocrural", f"{s}_knee", f"{s}_hip",
               "sacroiliac", "humanoid_root"]
        for chain in (arm, leg):
            for child, parent in zip(chain, chain[1:]):
                assert PARENT[child] == parent
    sites = {n for n, _, k in HIERARCHY if k == "site"}
    assert sites == {"skull_tip", "l_hand_tip", "r_hand_tip", "l_forefoot_tip", "r_forefoot_tip"}
    # sites are leaves
    assert not any(PARENT[n] in sites for n in JOINT_NAMES if PARENT[n])


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_presets_name_every_joint_uniquely(preset):
    m = bone_name_map(preset)
    assert set(m) == set(JOINT_NAMES)
    assert len(set(m.values())) == len(JOINT_NAMES)


def test_preset_names_from_the_tables():
    assert bone_name_map("hanim1")["humanoid_root"] == "HumanoidRoot"
    assert bone_name_map("hanim1")["l_talocrural"] == "l_ankle"
    assert bone_name_map("hanim1")["r_radiocarpal"] == "r_wrist"
    assert bone_name_map("hanim1")["l_metatarsophalangeal"] == "l_midtarsal"
    assert bone_name_map("mixamo")["humanoid_root"] == "mixamorig:Hips"
    assert bone_name_map("mixamo")["l_hip"] == "mixamorig:LeftUpLeg"
    assert bone_name_map("mixamo")["r_radiocarpal"] == "mixamorig:RightHand"
    assert bone_name_map("unreal")["l_hip"] == "thigh_l"
    assert bone_name_map("unreal")["r_sternoclavicular"] == "clavicle_r"
    assert bone_name_map("rigify")["l_knee"] == "shin.L"
    assert bone_name_map("rigify")["skullbase"] == "spine.006"
    assert bone_name_map() == {n: n for n in JOINT_NAMES}
    with pytest.raises(SkelexError):
        bone_name_map("maya")


def test_from_ground_truth_and_json_round_trip():
    doc = _gt()
    sk = from_ground_truth(doc)
    assert sk.names == JOINT_NAMES
    for n, p in doc["joints"].items():
        np.testing.assert_allclose(sk[n], p)
    # the derived ball of the foot lies between the ankle and the toe tip, near the floor
    for s in "lr":
        a, m, t = sk[f"{s}_talocrural"], sk[f"{s}_metatarsophalangeal"], sk[f"{s}_forefoot_tip"]
        assert np.linalg.norm(a - m) + np.linalg.norm(m - t) == pytest.approx(np.linalg.norm(a - t), rel=1e-6)
        assert m[1] < a[1]
    js = sk.to_json()
    assert js["humanoid_root"]["parent"] is None and js["l_knee"]["parent"] == "l_hip"
    assert js["l_hand_tip"]["kind"] == "site"
    back = Skeleton.from_json(json.loads(json.dumps(js)))
    assert back.names == sk.names and back.parents == sk.parents and back.kinds == sk.kinds
    np.testing.assert_allclose(back.positions, sk.positions)
    # shuffled documents are re-ordered parents first
    shuffled = dict(reversed(list(js.items())))
    back2 = Skeleton.from_json(shuffled)
    for n in JOINT_NAMES:
        np.testing.assert_allclose(back2[n], sk[n])
        p = back2.parents[back2.index(n)]
        assert p is None or back2.index(p) < back2.index(n)


def test_transformed_maps_positions():
    sk = from_ground_truth(_gt())
    moved = sk.transformed(lambda P: P * 100.0 + np.array([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(moved.positions, sk.positions * 100 + [1, 2, 3])
    assert moved.names == sk.names and moved.parents == sk.parents


def test_build_skeleton_derives_root_and_rejects_missing():
    sk = from_ground_truth(_gt())
    joints = {n: Joint(sk[n], 0.9, "site" if sk.kinds[i] == "site" else "joint", "test")
              for i, n in enumerate(sk.names) if n != "humanoid_root"}
    out = build_skeleton(JointSet(joints=joints))
    np.testing.assert_allclose(out["humanoid_root"], 0.5 * (sk["l_hip"] + sk["r_hip"]))
    assert any("humanoid_root" in w for w in out.warnings)
    del joints["l_elbow"]
    with pytest.raises(SkelexError, match="l_elbow"):
        build_skeleton(JointSet(joints=joints))


def test_from_json_rejects_bad_documents():
    with pytest.raises(SkelexError):
        Skeleton.from_json({"a": {"position": [0, 0, 0], "parent": "b"}})
    with pytest.raises(SkelexError):
        Skeleton.from_json({"a": {"parent": None}})
    with pytest.raises(SkelexError):
        Skeleton.from_json({"a": {"position": [0, 0, 0], "parent": "b"},
                            "b": {"position": [0, 0, 0], "parent": "a"}})


def test_rename_json_maps_names_and_parents():
    from core.skeleton import bone_name_map, rename_json
    doc = {"humanoid_root": {"position": [0, 1, 0], "parent": None},
           "l_hip": {"position": [0.1, 0.9, 0], "parent": "humanoid_root"},
           "l_talocrural": {"position": [0.1, 0.08, 0], "parent": "l_knee"}}
    out = rename_json(doc, "hanim1")
    m = bone_name_map("hanim1")
    assert set(out) == {"HumanoidRoot", "l_hip", "l_ankle"}
    assert out["l_hip"]["parent"] == "HumanoidRoot" and out["l_ankle"]["parent"] == m["l_knee"]
    assert out["HumanoidRoot"]["parent"] is None and doc["l_hip"]["parent"] == "humanoid_root"
