"""core.rig: the bpy-free rig logic (joints, bone frames, roll, names, weight plan, weights)."""
import json
import os
from types import SimpleNamespace

import numpy as np
import pytest

from core.errors import SkelexError
from core.prepare import BodyFrame
from core.rig import (HEAT_MAX_UNWEIGHTED, LOA1, MIN_BONE_LENGTH, PROXY_FALLBACK_FRACTION, WEIGHT_STEPS, RigInput,
                      bone_frames, bone_names_for, choose_weights, fill_unweighted, judge_bone_heat,
                      min_bone_length, quantize, rig_joints, roll_reference, solve_core_weights)
from core.skeleton import JOINT_NAMES, KIND, PARENT, Skeleton, bone_name_map, from_ground_truth

from conftest import BODIES

UP, FRONT, LEFT = np.array([0.0, 0.0, 1.0]), np.array([0.0, -1.0, 0.0]), np.array([1.0, 0.0, 0.0])
FRAME = BodyFrame(up=UP, front=FRONT, left=LEFT, metres_per_unit=1.0, units="m", origin=np.zeros(3),
                  stature_m=1.8)


def _dev_skeleton():
    path = os.path.join(BODIES, "dev01_m_avg_A.joints.json")
    if not os.path.isfile(path):
        pytest.skip("dev bodies not available")
    doc = json.load(open(path))
    return from_ground_truth(doc), doc


def _stick_skeleton():
    """Every H-ANIM joint and site on a plausible standing figure (Z up, facing -Y), metres."""
    rng = np.random.default_rng(0)
    pos = {}
    for n in JOINT_NAMES:
        p = PARENT[n]
        base = np.zeros(3) if p is None else pos[p]
        side = 1.0 if n.startswith("l_") else -1.0 if n.startswith("r_") else 0.0
        step = {"hip": [0.1 * side, 0, -0.1], "knee": [0, 0, -0.45], "talocrural": [0, 0, -0.42],
                "metatarsophalangeal": [0, -0.15, -0.06], "forefoot_tip": [0, -0.06, 0],
                "sternoclavicular": [0.03 * side, -0.03, 0.0], "shoulder": [0.15 * side, 0.03, 0],
                "elbow": [0.05 * side, 0, -0.28], "radiocarpal": [0.02 * side, -0.02, -0.25],
                "hand_tip": [0, 0, -0.18]}
        key = n[2:] if side else n
        d = np.array(step.get(key, [0.0, 0.0, 0.12]), float) + rng.normal(0, 0.002, 3)
        if n == "sacroiliac":
            d = np.array([0.0, 0.0, -0.05])
        pos[n] = base + d
    names = tuple(JOINT_NAMES)
    return Skeleton(names=names, parents=tuple(PARENT[n] for n in names),
                    positions=np.array([pos[n] for n in names]), kinds=tuple(KIND[n] for n in names),
                    confidence=np.linspace(1.0, 0.5, len(names)))


def test_rig_joints_loa2_keeps_everything_and_loa1_reparents_to_kept_ancestors():
    sk = _stick_skeleton()
    names, parents, P, kinds, conf = rig_joints(sk, "LOA2")
    assert names == list(sk.names) and np.array_equal(P, sk.positions) and np.array_equal(conf, sk.confidence)
    assert [None if p is None else names[p] for p in parents] == list(sk.parents)
    names1, parents1, P1, kinds1, _ = rig_joints(sk, "LOA1")
    assert set(names1) <= LOA1 and "vl1" not in names1 and "l_sternoclavicular" not in names1
    par = {n: (None if p is None else names1[p]) for n, p in zip(names1, parents1)}
    # the shoulder's parents (clavicle, upper spine) are gone: it hangs from the nearest kept ancestor
    assert par["l_shoulder"] == "vl5" and par["skullbase"] == "vl5" and par["l_knee"] == "l_hip"
    for n, p in zip(names1, P1):
        assert np.array_equal(p, sk.positions[sk.names.index(n)])
    # parents come before children
    assert all(p is None or p < i for i, p in enumerate(parents1))


def test_bone_names_for_presets():
    sk = _stick_skeleton()
    names, _, _, kinds, _ = rig_joints(sk)
    hanim = bone_names_for(names, kinds, "hanim2")
    assert [b is None for b in hanim] == [k == "site" for k in kinds]
    assert hanim[names.index("l_knee")] == "l_knee"
    mix = bone_names_for(names, kinds, "mixamo")
    mapping = bone_name_map("mixamo")
    assert mix[names.index("l_knee")] == mapping["l_knee"] == "mixamorig:LeftLeg"
    for preset in ("hanim1", "unreal", "rigify"):
        out = [b for b in bone_names_for(names, kinds, preset) if b]
        assert len(out) == len(set(out)) == sum(k != "site" for k in kinds)
    with pytest.raises(SkelexError, match="unknown bone-name preset"):
        bone_names_for(names, kinds, "nonsense")


def test_bone_frames_are_orthonormal_and_follow_the_roll_rule():
    sk = _stick_skeleton()
    names, parents, P, kinds, _ = rig_joints(sk)
    min_len = min_bone_length(P, UP)
    assert min_len == pytest.approx(0.02 * np.ptp(P @ UP))
    frames = bone_frames(names, parents, P, kinds, FRAME, min_len)
    assert set(frames) == {n for n, k in zip(names, kinds) if k != "site"}
    for n, (head, tail, z) in frames.items():
        assert np.array_equal(head, P[names.index(n)])
        y = tail - head
        assert np.linalg.norm(y) >= min_len * (1 - 1e-12)
        y = y / np.linalg.norm(y)
        x = np.cross(y, z)
        R = np.stack([x, y, z])
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-9), n          # orthonormal frame
        assert np.linalg.det(R) == pytest.approx(1.0)
    # the knee's Z points backwards (the shin swings back), the thigh's and the arm's forwards
    assert frames["l_knee"][2] @ FRONT < -0.9 and frames["l_hip"][2] @ FRONT > 0.9
    assert frames["l_shoulder"][2] @ FRONT > 0.9 and frames["vl5"][2] @ FRONT > 0.9
    # the foot runs forwards: its Z is up (dorsiflexion)
    foot = frames["l_talocrural"]
    assert abs((foot[1] - foot[0]) @ FRONT) / np.linalg.norm(foot[1] - foot[0]) > 0.7
    assert foot[2] @ UP > 0.9
    # the spine runs to its central child, the pelvis (root) to the mean of its children
    assert np.array_equal(frames["vl5"][1], P[names.index("vl1")])
    root_children = [i for i, p in enumerate(parents) if p == names.index("humanoid_root")]
    central = [i for i in root_children if names[i][:2] not in ("l_", "r_")]
    far = max(central, key=lambda i: np.linalg.norm(P[i] - P[0]))
    assert np.array_equal(frames["humanoid_root"][1], P[far])


def test_roll_reference_rule():
    y_down = -UP
    assert np.array_equal(roll_reference("l_knee", y_down, UP, FRONT), -FRONT)
    assert np.array_equal(roll_reference("l_hip", y_down, UP, FRONT), FRONT)
    along = FRONT * 0.8 + UP * 0.6
    assert np.array_equal(roll_reference("l_talocrural", along, UP, FRONT), UP)
    assert np.array_equal(roll_reference("l_knee", along, UP, FRONT), -FRONT)  # the knee rule first


def test_short_and_childless_bones_extend_along_the_body_frame():
    sk = Skeleton(names=("humanoid_root", "sacroiliac", "l_hip"), parents=(None, "humanoid_root", "sacroiliac"),
                  positions=np.array([[0, 0, 1.0], [0, 0, 1.0 - 1e-6], [0.1, 0, 0.9]]),
                  kinds=("joint", "joint", "joint"), confidence=np.ones(3))
    names, parents, P, kinds, _ = rig_joints(sk)
    frames = bone_frames(names, parents, P, kinds, FRAME, min_length=0.05)
    head, tail, _ = frames["humanoid_root"]                 # its child 1 um away: a bone down along -up
    assert np.allclose(tail - head, -0.05 * UP)
    head, tail, _ = frames["l_hip"]                          # no child: on from its parent
    d = P[2] - P[1]
    assert np.allclose(tail - head, 0.05 * d / np.linalg.norm(d))
    assert min_bone_length(np.zeros((3, 3)), UP) == MIN_BONE_LENGTH


def test_quantize_rows_sum_to_the_step_count_within_one_step():
    rng = np.random.default_rng(1)
    W = rng.random((500, 9)) ** 4
    W[W < 0.2] = 0.0
    W[3] = 0.0                                               # an unweighted row stays zero
    W[7] = [1e-9] + [0] * 8
    Q = quantize(W)
    assert Q.dtype == np.int32 and (Q >= 0).all()
    rows = W.sum(1) > 0
    assert (Q[rows].sum(1) == WEIGHT_STEPS).all() and (Q[~rows] == 0).all()
    exact = W[rows] / W[rows].sum(1, keepdims=True) * WEIGHT_STEPS
    assert np.abs(Q[rows] - exact).max() < 1.0
    assert ((Q > 0) <= (W > 0)).all()
    assert Q[7, 0] == WEIGHT_STEPS
    import scipy.sparse as sp
    assert np.array_equal(quantize(sp.csr_matrix(W)), Q)


def test_fill_unweighted_gives_every_vertex_the_nearest_weights():
    rng = np.random.default_rng(2)
    V = rng.random((300, 3))
    W = np.zeros((300, 4))
    W[:200, 0] = 1.0
    W[100:200, 1] = 0.5
    filled = fill_unweighted(W, V)
    assert filled == 100 and (W.sum(1) > 0).all()
    from scipy.spatial import cKDTree
    _, nn = cKDTree(V[:200]).query(V[200:], k=1)
    assert np.array_equal(W[200:], W[:200][nn])
    assert fill_unweighted(np.zeros((3, 2)), V[:3]) == 3     # nothing to copy from: left as is


def test_judge_bone_heat():
    W = np.eye(4)[np.arange(200) % 4].astype(np.float32)
    body = np.ones(200, bool)
    assert judge_bone_heat(W, body) is None
    W2 = W.copy()
    W2[:, 2] = 0
    assert "1 bone group(s) empty" in judge_bone_heat(W2, body)
    W3 = W.copy()
    k = int(200 * HEAT_MAX_UNWEIGHTED) + 2
    W3[:k] = 0
    W3[k:k + 4] = np.eye(4)                                  # every group still used
    assert "% of the body vertices unweighted" in judge_bone_heat(W3, body)
    # unweighted debris (outside the body) does not count
    debris = np.ones(200, bool)
    debris[:k] = False
    assert judge_bone_heat(W3, debris) is None


def test_choose_weights():
    prep = SimpleNamespace(V=np.zeros((100, 3)), proxy_V=np.zeros((30, 3)))
    p = choose_weights("AUTO", 100, 50, prep)
    assert (p.plan, p.on_proxy, p.fallback_on_proxy, p.method) == ("core_proxy", True, True, "core solver (proxy)")
    p = choose_weights("AUTO", 100, 500, prep)
    assert (p.plan, p.on_proxy, p.fallback_on_proxy) == ("heat", False, True)
    assert choose_weights("CORE", 100, 50, prep).plan == "core_proxy"
    assert choose_weights("CORE", 100, 500, prep).plan == "core"
    assert choose_weights("AUTO", 100, 0, prep).plan == "heat"              # 0 = never the proxy
    assert not choose_weights("AUTO", 100, 0, prep).fallback_on_proxy
    big = SimpleNamespace(V=np.zeros((100, 3)), proxy_V=np.zeros((int(PROXY_FALLBACK_FRACTION * 100), 3)))
    assert not choose_weights("AUTO", 100, 500, big).fallback_on_proxy       # not decimated: full solve
    other = SimpleNamespace(V=np.zeros((90, 3)), proxy_V=np.zeros((30, 3)))  # another mesh's analysis
    assert choose_weights("AUTO", 100, 50, other).plan == "heat"
    assert choose_weights("AUTO", 100, 50, None).plan == "heat"


def test_rig_input_vertex_parts_and_core_weights_on_a_dev_body():
    sk, doc = _dev_skeleton()
    from core.mesh_io import load_mesh

    V, F = load_mesh(os.path.join(BODIES, "dev01_m_avg_A.ply"))
    parts = np.load(os.path.join(BODIES, "dev01_m_avg_A.parts.npy"))
    src = RigInput(skeleton=sk, frame=FRAME, parts=parts, part_names=list(doc["parts"]["names"]))
    assert np.array_equal(src.vertex_parts(len(V)), parts)
    assert (RigInput(skeleton=sk, frame=FRAME).vertex_parts(5) == -1).all()
    with pytest.raises(SkelexError, match="part labels"):
        src.vertex_parts(len(V) + 1)
    names, parents, P, kinds, _ = rig_joints(sk)
    bones = bone_names_for(names, kinds, "mixamo")
    W = solve_core_weights(src, V, F, names, P, parents, bones, src.vertex_parts(len(V)), 4, on_proxy=False)
    assert W.shape == (len(V), sum(b is not None for b in bones))
    assert np.allclose(W.sum(1), 1.0, atol=1e-5) and ((W > 0).sum(1) <= 4).all()
    Q = quantize(W)
    assert (Q.sum(1) == WEIGHT_STEPS).all()
    deform = [n for n, b in zip(names, bones) if b]
    hand = parts == doc["parts"]["names"].index("l_hand")
    assert W[hand][:, [deform.index("l_radiocarpal"), deform.index("l_elbow")]].sum(1).mean() > 0.9
