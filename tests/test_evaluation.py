"""Tests of core.evaluation: the figures every evaluation shares, the ground truth, the
scan-like defects."""
import os

import numpy as np
import pytest

from conftest import BODIES
from core import evaluation as ev
from core.errors import SkelexError
from core.parts import PART_NAMES

HAVE_BODIES = os.path.exists(os.path.join(BODIES, "manifest.json"))
needs_bodies = pytest.mark.skipif(not HAVE_BODIES, reason="ground-truth bodies not available")


def _tetra():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return V, F


def _grid(n=12):
    """A closed-ish bumpy sheet of ``n * n`` vertices, metres, +Y up."""
    x, z = np.meshgrid(np.linspace(-0.3, 0.3, n), np.linspace(-0.2, 0.2, n))
    V = np.stack([x.ravel(), 1.0 + 0.05 * np.sin(5 * x.ravel()), z.ravel()], 1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    return V, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def test_joint_errors_in_cm_by_name_and_none_when_missing():
    truth = {"l_knee": [0.0, 0.5, 0.0], "r_knee": [0.1, 0.5, 0.0]}
    found = {"l_knee": np.array([0.0, 0.53, 0.04])}
    e = ev.joint_errors_cm(found, truth)
    assert list(e) == ["l_knee", "r_knee"] and e["r_knee"] is None
    assert e["l_knee"] == pytest.approx(5.0)
    assert ev.joint_errors_cm(found, truth, scale_m=0.001)["l_knee"] == pytest.approx(0.005)


def test_limb_mean_over_the_twelve_limb_joints():
    assert len(ev.LIMB_JOINTS) == 12 and len(set(ev.LIMB_JOINTS)) == 12
    truth = {n: np.zeros(3) for n in ev.LIMB_JOINTS + ("skullbase",)}
    found = {n: np.array([0.01 * (i + 1), 0, 0]) for i, n in enumerate(ev.LIMB_JOINTS)}
    found["skullbase"] = np.array([9.0, 0, 0])  # (not a limb joint)
    assert ev.limb_error_cm(found, truth) == pytest.approx(6.5)
    mean, worst = ev.limb_summary(ev.joint_errors_cm(found, truth))
    assert mean == pytest.approx(6.5) and worst == pytest.approx(12.0)
    del found["l_elbow"]
    assert ev.limb_error_cm(found, truth) is None
    assert ev.limb_summary(ev.joint_errors_cm(found, truth)) == (None, None)


def test_joint_shifts_need_every_reference_joint():
    ref = {"a": [0.0, 0, 0], "b": [1.0, 0, 0]}
    assert ev.joint_shifts_cm({"a": [0, 0.02, 0], "b": [1.0, 0, 0]}, ref) == pytest.approx({"a": 2.0, "b": 0.0})
    with pytest.raises(SkelexError, match="b"):
        ev.joint_shifts_cm({"a": [0, 0, 0]}, ref)


def test_part_agreement_compares_by_name_and_skips_debris():
    truth_names = ["trunk", "head", "l_arm"]
    found_names = ["head", "trunk", "r_arm"]  # other ids, and no l_arm
    truth = np.array([0, 0, 0, 1, 1, 2, 2, -1])
    found = np.array([1, 1, 0, 0, 0, 2, -1, 1])
    pa = ev.part_agreement(found, found_names, truth, truth_names)
    assert pa.agreement == pytest.approx(4 / 7)  # trunk 2 of 3, head 2 of 2, l_arm never found
    assert pa.per_part == pytest.approx({"trunk": 2 / 3, "head": 1.0, "l_arm": 0.0})


def test_part_agreement_refuses_bad_labels():
    with pytest.raises(SkelexError, match="labels found"):
        ev.part_agreement(np.zeros(3, int), ["trunk"], np.zeros(4, int), ["trunk"])
    with pytest.raises(SkelexError, match="part names"):
        ev.part_agreement(np.array([0, 5]), ["trunk"], np.zeros(2, int), ["trunk"])
    with pytest.raises(SkelexError, match="integer"):
        ev.part_agreement(np.zeros(2), ["trunk"], np.zeros(2, int), ["trunk"])


def test_missing_parts_in_the_expected_order():
    parts = np.array([0, 0, 2, -1])
    assert ev.missing_parts(parts, ["trunk", "head", "neck"]) == ["head"]
    assert ev.missing_parts(parts, ["trunk", "head", "neck"], expected=["neck", "l_foot", "head"]) == \
        ["l_foot", "head"]


def test_wrong_side_limbs_find_a_swapped_arm():
    names = list(PART_NAMES)
    truth = np.repeat(np.arange(len(names)), 10)
    found = truth.copy()
    assert ev.wrong_side_limbs(found, names, truth, names) == []
    la, ra = names.index("l_arm"), names.index("r_arm")
    found[truth == la] = ra  # the left arm labelled right
    found[np.flatnonzero(truth == ra)[:3]] = la  # 3 of the 20 right arm + hand vertices labelled left
    assert ev.wrong_side_limbs(found, names, truth, names) == ["l_arm", "r_arm"]
    assert ev.wrong_side_limbs(found, names, truth, names, min_share=0.75) == ["l_arm"]
    with pytest.raises(SkelexError, match="limb part"):
        ev.wrong_side_limbs(found[:4], names[:3], truth[:4], names[:3])


def test_scan_like_is_deterministic_and_keeps_the_first_vertices():
    V, F = _grid()
    A = ev.scan_like(V, F, seed=3)
    B = ev.scan_like(V, F, seed=3)
    C = ev.scan_like(V, F, seed=4)
    assert all(np.array_equal(a, b) for a, b in zip(A, B))
    assert not np.array_equal(A[0], C[0])
    Vd, Fd = A
    assert len(Vd) > len(V) and Fd.max() < len(Vd) and Fd.shape[1] == 3
    # the first vertices keep their index: moved by the noise only (sigma 1.5 mm)
    assert np.abs(Vd[:len(V)] - V).max() < 0.015
    # a floor fragment below the lowest vertex, debris beside the body
    assert Vd[:, 1].min() == pytest.approx(Vd[:len(V), 1].min() - 0.005)


def test_defects_one_by_one():
    V, F = _tetra()
    assert ev.punch_holes(V, F, [[0.0, 0, 0]], radius=0.5)[1].shape == (1, 3)  # (centroids 0.47 and 0.58 away)
    Vf, Ff = ev.flip_faces(V, F, fraction=1.0, seed=0)
    assert np.array_equal(Ff, F[:, ::-1]) and Vf is V
    Vd, Fd = ev.duplicate_vertices(V, F, fraction=1.0, seed=0)
    assert len(Vd) == 4 + 12 and np.array_equal(Vd[Fd], V[F])
    Vb, Fb = ev.add_debris(V, F, count=2, seed=0)
    assert len(Vb) == 12 and len(Fb) == 12
    Vn, Fn = ev.add_floor(V, F, cells=2)
    assert len(Vn) == 4 + 9 and len(Fn) == 4 + 8
    with pytest.raises(SkelexError, match="triangles"):
        ev.flip_faces(V, F.astype(float))
    with pytest.raises(SkelexError, match=r"\(n, 3\)"):
        ev.normal_noise(V[:, :2], F)


def test_frame_change_maps_back():
    fc = ev.FrameChange()
    P = np.random.RandomState(0).rand(20, 3)
    Q = fc.apply(P)
    assert np.abs(Q).max() > 100  # millimetres
    np.testing.assert_allclose(fc.invert(Q), P, atol=1e-12)
    np.testing.assert_allclose(fc.invert(Q[3]), P[3], atol=1e-12)
    M = fc.matrix()
    np.testing.assert_allclose(M @ M.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(M @ [0, 1, 0], [0, 0, 1], atol=1e-12)  # +Y up -> +Z up


def test_remeshed_reaches_about_the_target():
    V, F = _grid(8)
    Vs, Fs = ev.subdivided(V, F, 500)
    assert len(Vs) >= 500 and Fs.max() < len(Vs)
    Vr, Fr = ev.remeshed(V, F, 150)  # subdivided to 225 vertices, then re-clustered
    assert 0.5 * 150 <= len(Vr) <= ev.REMESH_SLACK * 150 and Fr.max() < len(Vr)


def test_ground_truth_errors():
    with pytest.raises(SkelexError, match="manifest"):
        ev.read_manifest(os.path.join(os.path.dirname(__file__), "no_such_folder"))
    with pytest.raises(SkelexError, match="manifest entry"):
        ev.load_ground_truth(".", {"id": "x"})


@needs_bodies
def test_load_ground_truth_of_a_dev_body():
    gt = ev.load_ground_truth(BODIES, "dev15_f_avg_T_mm_zup")
    assert gt.scale_m == 0.001 and os.path.exists(gt.mesh_path)
    assert gt.parts is not None and gt.parts.dtype == np.int64 and set(ev.LIMB_JOINTS) <= set(gt.joints)
    assert list(gt.part_names[:11]) == list(PART_NAMES)
    sk = gt.skeleton()
    np.testing.assert_allclose(sk["l_knee"], gt.joints["l_knee"])
    clean = ev.clean_body_ids(BODIES)
    assert "dev15_f_avg_T_mm_zup" in clean and "dev12_m_muscular_A_scan20k" not in clean
    assert ev.clean_body_ids(BODIES, only=["dev01_m_avg_A", "dev12_m_muscular_A_scan20k"]) == ["dev01_m_avg_A"]
    with pytest.raises(SkelexError, match="no body"):
        ev.load_ground_truth(BODIES, "dev99_nobody")


@needs_bodies
def test_canonical_frames_stand_the_body_up():
    V, F, G = ev.canonical_body(BODIES, "dev15_f_avg_T_mm_zup")  # mm, Z-up in its file
    height = V[:, 1].max() - V[:, 1].min()
    assert 1.4 < height < 2.1 and G["skullbase"][1] > G["l_knee"][1]
    gt = ev.load_ground_truth(BODIES, "dev15_f_avg_T_mm_zup")
    from core.mesh_io import load_mesh

    W = ev.canonical_metres(load_mesh(gt.mesh_path)[0], gt.doc)
    assert W[:, 1].min() == pytest.approx(0.0) and W[:, 1].max() == pytest.approx(height, rel=0.01)
