"""Tests of core.weights: analytic bent capsules and a ground-truth dev body."""
import os
import sys

import numpy as np
import pytest
from scipy.spatial import cKDTree

from core.errors import SkelexError
from core.weights import (ProxyWeightParams, normalize_limit, part_bones_from_names, solve_weights,
                          solve_weights_on_proxy, transfer_weights)

BODIES = os.environ.get("SKELEX_BODIES", os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))), "shared", "bodies"))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "blender"))
sys.path.insert(0, os.path.dirname(__file__))
from shapes import capsule_sdf, icosphere, sdf_mesh  # noqa: E402


def bent_capsule(h=0.06):
    """Two capsules of radius 0.25 joined at a 90 deg elbow: (0,0,0)-(0,2,0)-(2,2,0)."""
    a, b, c = np.zeros(3), np.array([0.0, 2.0, 0.0]), np.array([2.0, 2.0, 0.0])
    s1, s2 = capsule_sdf(a, b, 0.25), capsule_sdf(b, c, 0.25)
    V, F = sdf_mesh(lambda X: np.minimum(s1(X), s2(X)), (-0.5, -0.5, -0.5), (2.5, 2.5, 0.5), h)
    joints = np.stack([a, b, c])
    return V, F, joints


def _dense(W):
    return W.toarray() if hasattr(W, "toarray") else np.asarray(W)


def test_bent_capsule_weights_follow_bones():
    V, F, J = bent_capsule()
    W, names = solve_weights(V, F, J, [None, 0, 1], ["upper", "lower", None], max_influences=4)
    W = _dense(W)
    assert names == ["upper", "lower"]
    assert W.shape == (len(V), 2)
    assert np.allclose(W.sum(1), 1.0, atol=1e-5)
    assert (W >= 0).all()
    # far from the elbow every vertex belongs to its own bone
    near_upper = (V[:, 1] < 1.2) & (np.abs(V[:, 0]) < 0.4)
    near_lower = (V[:, 0] > 0.8) & (np.abs(V[:, 1] - 2.0) < 0.4)
    assert near_upper.sum() > 100 and near_lower.sum() > 100
    assert W[near_upper, 0].min() > 0.9
    assert W[near_lower, 1].min() > 0.9
    # at the elbow the weights blend (heat diffusion, not a hard cut)
    elbow = np.linalg.norm(V - J[1], axis=1) < 0.3
    assert ((W[elbow] > 0.2).sum(1) == 2).any()


def test_influence_limit_and_debris_on_a_chain():
    # a four-bone chain along one capsule, one influence per vertex requested
    V, F = sdf_mesh(capsule_sdf((0, 0, 0), (0, 4, 0), 0.3), (-0.5, -0.5, -0.5), (0.5, 4.5, 0.5), 0.08)
    J = np.array([[0, y, 0] for y in range(5)], float)
    par = [None, 0, 1, 2, 3]
    bones = ["b0", "b1", "b2", "b3", None]
    # plus a debris blob floating next to the top bone
    S, SF = icosphere(2, 0.1)
    S = S + np.array([0.8, 3.6, 0.0])
    V2 = np.concatenate([V, S])
    F2 = np.concatenate([F, SF + len(V)])
    for k in (1, 2, 4):
        W = _dense(solve_weights(V2, F2, J, par, bones, max_influences=k)[0])
        assert ((W > 0).sum(1) <= k).all()
        assert np.allclose(W.sum(1), 1.0, atol=1e-5)
    W = _dense(solve_weights(V2, F2, J, par, bones, max_influences=4)[0])
    debris = slice(len(V), None)
    assert (W[debris].argmax(1) == 3).all()  # skinned to the nearest bone, never unweighted
    mid = np.abs(V[:, 1] - 1.5) < 0.2
    assert (W[:len(V)][mid].argmax(1) == 1).all()


def test_parts_stop_bleeding_between_touching_parts():
    # two parallel capsules fused by a bridge: heat must not cross between parts
    s1 = capsule_sdf((0, 0, 0), (0, 3, 0), 0.25)
    s2 = capsule_sdf((0.55, 0, 0), (0.55, 3, 0), 0.25)
    bridge = capsule_sdf((0, 1.5, 0), (0.55, 1.5, 0), 0.12)
    V, F = sdf_mesh(lambda X: np.minimum(np.minimum(s1(X), s2(X)), bridge(X)),
                    (-0.4, -0.4, -0.4), (1.0, 3.4, 0.4), 0.06)
    J = np.array([[0, 0, 0], [0, 3, 0], [0.55, 0, 0], [0.55, 3, 0]], float)
    par = [None, 0, None, 2]
    bones = ["a", None, "b", None]
    parts = (V[:, 0] > 0.275).astype(int)
    W = _dense(solve_weights(V, F, J, par, bones, parts=parts, part_bones={0: [0], 1: [1]})[0])
    assert (W[parts == 0, 1] == 0).all() and (W[parts == 1, 0] == 0).all()


def test_bad_inputs_raise_clear_errors():
    V, F, J = bent_capsule(h=0.15)
    with pytest.raises(SkelexError, match="one entry per joint"):
        solve_weights(V, F, J, [None, 0], ["a", "b", None])
    with pytest.raises(SkelexError, match="no bones"):
        solve_weights(V, F, J, [None, 0, 1], [None, None, None])
    with pytest.raises(SkelexError, match="max_influences"):
        solve_weights(V, F, J, [None, 0, 1], ["a", "b", None], max_influences=0)


def test_normalize_limit():
    W = np.array([[0.5, 0.3, 0.1, 0.1, 0.0], [0, 0, 0, 0, 0], [2, 2, 0, 0, 0]], float)
    out = normalize_limit(W, max_influences=2)
    assert np.allclose(out[0], [0.625, 0.375, 0, 0, 0])
    assert (out[1] == 0).all()
    assert np.allclose(out[2], [0.5, 0.5, 0, 0, 0])


@pytest.mark.skipif(not os.path.isdir(BODIES), reason="dev bodies not available")
def test_dev_body_weights_respect_parts():
    from core.mesh_io import load_mesh
    from gt_fixture import gt_result

    bid = "dev12_m_muscular_A_scan20k"
    V, F = load_mesh(os.path.join(BODIES, bid + ".ply"))
    r = gt_result(bid, BODIES)
    sk = r.skeleton
    bone_names = [None if k == "site" else n for n, k in zip(sk.names, sk.kinds)]
    par = [None if p is None else sk.names.index(p) for p in sk.parents]
    W, names = solve_weights(V, F, sk.positions, par, bone_names)
    pb = part_bones_from_names(r.part_names, names)
    Wp, _ = solve_weights(V, F, sk.positions, par, bone_names, parts=r.parts, part_bones=pb)
    for M in (_dense(W), _dense(Wp)):
        assert np.allclose(M.sum(1), 1.0, atol=1e-5)
        assert ((M > 0).sum(1) <= 4).all()
    Wp = _dense(Wp)
    dom = Wp.argmax(1)
    # each limb part is dominated by its own bones; hands never weighted to a thigh
    for part, joints in (("l_hand", ["l_radiocarpal"]), ("r_foot", ["r_talocrural", "r_metatarsophalangeal"]),
                         ("l_leg", ["l_hip", "l_knee"]), ("head", ["skullbase"])):
        m = r.parts == r.part_names.index(part)
        own = np.isin(dom[m], [names.index(j) for j in joints])
        assert own.mean() > 0.9, (part, own.mean())
    hands = np.isin(r.parts, [r.part_names.index("l_hand"), r.part_names.index("r_hand")])
    legs = [names.index(j) for j in ("l_hip", "r_hip", "l_knee", "r_knee")]
    assert Wp[hands][:, legs].max() == 0.0


def test_transfer_weights_interpolates_on_the_proxy_triangle():
    # a coarse proxy of the bent capsule carries its weights to a fine mesh of the same shape
    V, F, J = bent_capsule(h=0.05)
    pV, pF, _ = bent_capsule(h=0.12)
    Wp, names = solve_weights(pV, pF, J, [None, 0, 1], ["upper", "lower", None])
    _, nearest = cKDTree(pV).query(V, k=1)
    Wf = _dense(solve_weights(V, F, J, [None, 0, 1], ["upper", "lower", None])[0])
    err = {}
    for m in ("nearest", "barycentric"):
        W = _dense(transfer_weights(Wp, pV, pF, V, nearest, method=m))
        assert W.shape == (len(V), 2) and np.allclose(W.sum(1), 1.0, atol=1e-5) and (W >= 0).all()
        err[m] = np.abs(W - Wf).sum(1).mean()
    # interpolation is closer to the fine solve than the nearest proxy vertex's staircase
    assert err["barycentric"] < err["nearest"] < 0.2
    # a linear function on the proxy is reproduced exactly at points on its triangles
    lin = np.c_[pV[:, 1] - pV[:, 1].min() + 0.1, np.full(len(pV), 0.5)]
    tri = pV[pF[::7]]
    X = tri.mean(axis=1)
    _, nn = cKDTree(pV).query(X, k=1)
    Wl = _dense(transfer_weights(lin, pV, pF, X, nn, max_influences=2, min_weight=0))
    expect = np.c_[X[:, 1] - pV[:, 1].min() + 0.1, np.full(len(X), 0.5)]
    expect /= expect.sum(1, keepdims=True)
    corner = (pF[::7] == nn[:, None]).any(axis=1)  # the triangle is among the candidates searched
    assert corner.mean() > 0.9
    assert np.abs(Wl - expect)[corner].max() < 1e-5 and np.abs(Wl - expect).max() < 0.01


def test_transfer_weights_rejects_bad_inputs():
    pV, pF, _ = bent_capsule(h=0.15)
    Wp = np.ones((len(pV), 2))
    with pytest.raises(SkelexError, match="disagree"):
        transfer_weights(Wp[:-1], pV, pF, pV, np.arange(len(pV)))
    with pytest.raises(SkelexError, match="out of range"):
        transfer_weights(Wp, pV, pF, pV[:2], np.array([0, len(pV)]))
    with pytest.raises(SkelexError, match="unknown transfer"):
        transfer_weights(Wp, pV, pF, pV, np.arange(len(pV)), method="cubic")


@pytest.mark.skipif(not os.path.isdir(BODIES), reason="dev bodies not available")
def test_proxy_weights_match_the_full_solve_on_a_dev_body():
    from core.mesh_io import load_mesh
    from core.prepare import PrepareParams, prepare
    from gt_fixture import gt_result

    bid = "dev12_m_muscular_A_scan20k"
    V, F = load_mesh(os.path.join(BODIES, bid + ".ply"))
    prep = prepare(V, F, PrepareParams(proxy_vertices=5000))
    assert len(prep.proxy_V) < len(V) / 2
    r = gt_result(bid, BODIES)
    sk = r.skeleton
    bone_names = [None if k == "site" else n for n, k in zip(sk.names, sk.kinds)]
    par = [None if p is None else sk.names.index(p) for p in sk.parents]
    pb = part_bones_from_names(r.part_names, [b for b in bone_names if b])
    # proxy part labels: the label of the input vertex nearest to each proxy vertex
    _, near_in = cKDTree(prep.V).query(prep.proxy_V, k=1)
    proxy_parts = r.parts[near_in]
    Wf = _dense(solve_weights(V, F, sk.positions, par, bone_names, parts=r.parts, part_bones=pb)[0])
    Wp, names = solve_weights_on_proxy(prep, sk.positions, par, bone_names, proxy_parts=proxy_parts, part_bones=pb)
    Wp = _dense(Wp)
    assert Wp.shape == Wf.shape and np.allclose(Wp.sum(1), 1.0, atol=1e-5) and ((Wp > 0).sum(1) <= 4).all()
    diff = 0.5 * np.abs(Wp - Wf).sum(1)
    assert diff.mean() < 0.06 and (Wp.argmax(1) == Wf.argmax(1)).mean() > 0.93
    Wn = _dense(solve_weights_on_proxy(prep, sk.positions, par, bone_names, proxy_parts=proxy_parts,
                                       part_bones=pb, params=ProxyWeightParams(transfer="nearest"))[0])
    assert diff.mean() < 0.5 * np.abs(Wn - Wf).sum(1).mean()
    hands = np.isin(r.parts, [r.part_names.index("l_hand"), r.part_names.index("r_hand")])
    legs = [names.index(j) for j in ("l_hip", "r_hip", "l_knee", "r_knee")]
    assert Wp[hands][:, legs].max() == 0.0
