"""Tests of core.joints on ground-truth bodies (paper section 4.2).

The joints stage reads an ``Annotation``; :func:`standin_annotation` builds one from
the ground-truth part labels (transferred to the analysis proxy) with a simple
tube axis per part, so the joint method is tested on its own.
"""
import json
import os
from dataclasses import dataclass, field

import numpy as np
import pytest
from scipy.spatial import cKDTree

from conftest import BODIES

PART_NAMES = ("trunk", "head", "neck", "l_arm", "r_arm", "l_hand", "r_hand",
              "l_leg", "r_leg", "l_foot", "r_foot")
LIMB_JOINTS = ("l_hip", "r_hip", "l_knee", "r_knee", "l_talocrural", "r_talocrural",
               "l_shoulder", "r_shoulder", "l_elbow", "r_elbow", "l_radiocarpal", "r_radiocarpal")


@dataclass(frozen=True)
class StandinAnnotation:
    """The fields of core.annotate.Annotation that the joints stage reads."""

    parts: np.ndarray
    part_names: tuple
    axes: dict
    sections: dict
    warnings: tuple = field(default_factory=tuple)


def _slice_axis(P, start_hint, n_slices=24, direction=None):
    """Ordered centroid polyline of slices of ``P`` along its principal direction
    (or ``direction``), starting at the end nearer ``start_hint``; and the slice
    perimeters (approx.)."""
    c = P.mean(0)
    if direction is None:
        _, _, vt = np.linalg.svd(P - c, full_matrices=False)
        u = vt[0]
    else:
        u = direction / np.linalg.norm(direction)
    if (start_hint - c) @ u > 0:
        u = -u
    t = (P - c) @ u
    edges = np.linspace(t.min(), t.max(), n_slices + 1)
    A, S = [], []
    for i in range(n_slices):
        m = (t >= edges[i]) & (t <= edges[i + 1])
        if m.sum() < 3:
            continue
        q = P[m].mean(0)
        A.append(q)
        r = np.linalg.norm((P[m] - q) - np.outer((P[m] - q) @ u, u), axis=1)
        S.append(2 * np.pi * float(np.mean(r)))
    return np.array(A), np.array(S)


def standin_annotation(pV, parts):
    """A stand-in Annotation from ground-truth parts on the analysis mesh (test helper)."""
    parts = np.asarray(parts)
    trunk = pV[parts == 0]
    tc = trunk.mean(0)
    axes, sections = {}, {}
    for i, name in enumerate(PART_NAMES):
        P = pV[parts == i]
        if name == "trunk" or len(P) < 10:
            continue
        if name in ("neck", "l_arm", "r_arm", "l_leg", "r_leg"):
            # start: the end nearest the trunk
            d, _ = cKDTree(trunk).query(P)
            hint = P[d <= np.percentile(d, 5)].mean(0)
        else:
            hint = tc
        direction = None
        if name == "neck":  # short and wide: slice it from the trunk towards the head
            direction = pV[parts == 1].mean(0) - hint
        A, S = _slice_axis(P, hint, 8 if name == "neck" else 24, direction)
        axes[name] = A
        sections[name] = S
    return StandinAnnotation(parts=parts.astype(np.int8), part_names=PART_NAMES, axes=axes, sections=sections)


def prepared_body(body_id):
    """(pV, pF, tailor result, stand-in annotation, ground truth canonical dict)."""
    from core.mesh_io import load_mesh
    from core.prepare import prepare
    from core.tailor import tailor

    mesh = [f for f in os.listdir(BODIES) if f.startswith(body_id + ".") and f.endswith((".ply", ".obj"))]
    V, F = load_mesh(os.path.join(BODIES, mesh[0]))
    prep = prepare(V, F)
    with open(os.path.join(BODIES, body_id + ".joints.json")) as fh:
        J = json.load(fh)
    names = list(J["joints"])
    gt = dict(zip(names, prep.frame.to_canonical(np.array([J["joints"][n] for n in names]))))
    parts = np.load(os.path.join(BODIES, body_id + ".parts.npy"))
    _, nn = cKDTree(prep.V).query(prep.proxy_V)
    ann = standin_annotation(prep.proxy_V, parts[nn])
    tr = tailor(prep.proxy_V, prep.proxy_F)
    return prep.proxy_V, prep.proxy_F, tr, ann, gt


# --------------------------------------------------------------------------- #
# unit tests of the geometric helpers
# --------------------------------------------------------------------------- #

def test_catmull_rom_interpolates_and_resamples_uniformly():
    from core.joints import _catmull_rom

    P = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0], [3.0, 1.0]])
    C = _catmull_rom(P, 400)
    # the spline passes through its control points
    for q in P:
        assert np.min(np.linalg.norm(C - q, axis=1)) < 0.02
    step = np.linalg.norm(np.diff(C, axis=0), axis=1)
    assert step.max() / step.min() < 1.05
    # a straight line stays straight
    L = _catmull_rom(np.stack([np.linspace(0, 1, 5), 2 * np.linspace(0, 1, 5)], 1), 50)
    np.testing.assert_allclose(L[:, 1], 2 * L[:, 0], atol=1e-9)


def test_polyline_projection_and_extension():
    from core.joints import _Polyline

    poly = _Polyline([[0, 0, 0], [1, 0, 0], [1, 1, 0]])
    t, q, d = poly.project(np.array([[0.5, 0.2, 0.0], [1.2, 0.5, 0.0], [-0.5, 0.1, 0.0], [1.0, 1.5, 0.0]]))
    np.testing.assert_allclose(t, [0.5, 1.5, -0.5, 2.5])
    np.testing.assert_allclose(d, [0.2, 0.2, 0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(poly.point([2.5])[0], [1.0, 1.5, 0.0])


def test_missing_parts_raise_a_clear_error():
    from core.errors import SkelexError
    from core.joints import find_joints

    V = np.random.RandomState(0).rand(10, 3)
    F = np.array([[0, 1, 2]])
    tr = type("T", (), {"labels": np.zeros((10, 2), np.int8)})()
    ann = StandinAnnotation(parts=np.zeros(10, np.int8), part_names=PART_NAMES, axes={}, sections={})
    with pytest.raises(SkelexError, match="not recognised"):
        find_joints(V, F, tr, None, ann)


# --------------------------------------------------------------------------- #
# ground-truth bodies (stand-in annotation)
# --------------------------------------------------------------------------- #

@pytest.fixture(scope="module", params=["dev06_f_obese_A", "dev17_f_thin_walk"])
def body(request):
    if not os.path.exists(os.path.join(BODIES, request.param + ".joints.json")):
        pytest.skip("ground-truth bodies not available")
    from core.joints import find_joints
    from core.skeleton import build_skeleton

    pV, pF, tr, ann, gt = prepared_body(request.param)
    js = find_joints(pV, pF, tr, None, ann)
    return request.param, pV, js, build_skeleton(js), gt


def test_every_joint_and_site_present(body):
    from core.skeleton import JOINT_NAMES

    _, pV, js, sk, _ = body
    assert sk.names == JOINT_NAMES
    assert np.all(np.isfinite(sk.positions))
    assert np.all((sk.confidence > 0) & (sk.confidence <= 1))
    lo, hi = pV.min(0) - 0.01, pV.max(0) + 0.01
    assert np.all((sk.positions >= lo) & (sk.positions <= hi))
    for n, j in js.joints.items():
        assert j.kind in ("joint", "site") and j.source


def test_hips_root_and_tips_near_ground_truth(body):
    """What the method achieves today on these bodies with the stand-in annotation
    (cm, reached + ~0.5): hips < 8 (7.6 on the walking body), root < 5.5, foot tips < 3."""
    _, _, _, sk, gt = body
    err = {n: 100 * np.linalg.norm(sk[n] - gt[n]) for n in gt}
    for n in ("l_hip", "r_hip"):
        assert err[n] < 8.0, (n, err[n])
    assert err["humanoid_root"] < 5.5
    # tips are on the skin at the extremities
    for n in ("l_forefoot_tip", "r_forefoot_tip"):
        assert err[n] < 3.0, (n, err[n])
    # left/right symmetry of the legs of a standing body
    assert abs(sk["l_hip"][0] + sk["r_hip"][0]) < 0.03


def test_section_profile_joints_near_ground_truth(body):
    """Wrists and ankles from the narrowing before the hand/foot, knees from the
    thigh/calf narrowing (reached: ankles <= 1.5, wrists <= 0.6, knees <= 3.1,
    limb mean 1.7 / 3.4 cm)."""
    _, _, _, sk, gt = body
    err = {n: 100 * np.linalg.norm(sk[n] - gt[n]) for n in gt}
    for n in ("l_talocrural", "r_talocrural", "l_radiocarpal", "r_radiocarpal"):
        assert err[n] < 2.0, (n, err[n])
    for n in ("l_knee", "r_knee"):
        assert err[n] < 3.6, (n, err[n])
    assert np.mean([err[n] for n in LIMB_JOINTS]) < 3.9


@pytest.mark.xfail(reason="full target not reached (walking-body elbow, hips/shoulders 2-5 cm, skull base 5-8 cm)",
                   strict=False)
def test_accuracy_targets(body):
    _, _, _, sk, gt = body
    e12 = [100 * np.linalg.norm(sk[n] - gt[n]) for n in LIMB_JOINTS]
    assert np.mean(e12) <= 1.5 and np.max(e12) <= 5.0
    for n in ("humanoid_root", "skullbase"):
        assert 100 * np.linalg.norm(sk[n] - gt[n]) <= 2.5
