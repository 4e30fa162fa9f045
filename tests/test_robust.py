"""Scan defects and frame changes must not move the rig (issue: real scans and bad input).

A clean dev body is degraded programmatically (fixed seeds: normal noise, holes
at the head top and soles, flipped faces, unwelded seams, debris, a floor
fragment) and re-expressed in mm, Z-up, yawed and off-origin.
"""
import os

import numpy as np
import pytest

from core import evaluation as ev

BODIES = ["dev01_m_avg_A", "dev08_m_old_thin_A"]


def _joints(V, F):
    from core import pipeline

    r = pipeline.extract(V, F)
    return dict(zip(r.skeleton.names, r.skeleton.positions))


@pytest.fixture(scope="module", params=BODIES)
def figures(request):
    """As ``scripts/robustness.py`` measures them: the limb-joint error of the clean body
    and of its scan-like degradation (seed 7), and the largest joint shift of the body in
    mm, Z-up, yawed and off-origin."""
    import bodies

    bodies.manifest()  # skips without the ground-truth bodies
    V, F, G = ev.canonical_body(bodies.BODIES, request.param)
    clean = _joints(V, F)
    frame = ev.FrameChange()
    back = {k: frame.invert(p) for k, p in _joints(frame.apply(V), F).items()}
    return {"clean_cm": ev.limb_error_cm(clean, G),
            "degraded_cm": ev.limb_error_cm(_joints(*ev.scan_like(V, F, seed=7)), G),
            "frame_shift_cm": max(ev.joint_shifts_cm(back, clean).values())}


def test_degraded_body_keeps_its_joints(figures):
    assert figures["degraded_cm"] <= 2.0
    assert figures["degraded_cm"] - figures["clean_cm"] <= 0.5


def test_units_up_axis_and_yaw_do_not_move_joints(figures):
    assert figures["frame_shift_cm"] <= 1.0


def test_a_scan_whose_first_proxy_fails_is_analysed_again(monkeypatch):
    """The 100K thin scan re-clustered to 60K vertices.  Its first proxy is clustered by a
    factor barely above one and then decimated four times.  With the clustering's cells
    assigned on the smoothed copy (the default for this rough scan) it is right; on the
    raw positions (``cluster_smoothing`` 0) it may put the head where no person has it,
    and the final plausibility check then has it analysed again on a proxy clustered to a
    third of its vertices.  When the check refuses the first analysis, the scan is
    analysed again: on that proxy (raw cells without smoothing), or first on the smoothed
    assignment when the roughness test did not ask for it; the limb joints are then near
    their clean error."""
    import json
    from dataclasses import replace

    import bodies
    from core import joints, pipeline
    from core.mesh_io import load_mesh
    from core.prepare import PrepareParams, cluster_decimate

    bid = "dev13_f_thin_A_scan100k"
    V, F = load_mesh(bodies.body_path(bid))
    V, F = cluster_decimate(V, F, 60000)
    gt = json.load(open(os.path.join(bodies.BODIES, bid + ".joints.json")))["joints"]
    real_check = joints.implausible
    calls = []

    def refuse_first(found, stature_m, limits=None):  # the first analysis of each extraction is refused
        calls.append(1)
        return ["refused for the test"] if len(calls) == 1 else real_check(found, stature_m, limits)

    # (change, the retry's proxy, cells smoothed at first, and on the retry)
    cases = (({"cluster_smoothing": 0}, "clustered to at most 0.33", False, False),  # raw cells, then fewer
             ({}, None, True, None),  # the default: rough enough for the smoothed cells
             ({"cluster_noise_ratio": 1.0}, "smoothed copy", False, True))  # raw cells, then the smoothed ones
    for change, retried, smoothed, smoothed_again in cases:
        params = pipeline.Params(prepare=replace(PrepareParams(), **change))
        runs = [(pipeline.extract(V, F, params), None)]
        if retried:
            calls.clear()
            monkeypatch.setattr(joints, "implausible", refuse_first)  # (the final plausibility check)
            runs.append((pipeline.extract(V, F, params), retried))
            monkeypatch.setattr(joints, "implausible", real_check)
        for r, how in runs:
            J = dict(zip(r.skeleton.names, r.skeleton.positions))
            limb = [100 * np.linalg.norm(J[n] - np.asarray(gt[n])) for n in ev.LIMB_JOINTS if n in gt]
            assert np.mean(limb) < 2.0, (change, how, np.round(limb, 1))
            again = [w for w in r.warnings if "analysed again" in w]
            if how is None and retried and again:  # (the raw cells' first proxy refused)
                assert retried in again[0], (change, r.warnings)
            elif how is None:
                assert not again, (change, r.warnings)
                assert r.prepared.cells_smoothed == smoothed, change
            else:
                assert how in again[0], (change, r.warnings)
                assert r.prepared.cells_smoothed == smoothed_again, change


def test_sub_millimetre_noise_does_not_flip_a_knee():
    """Repeatability: the old thin scan with 0.2 mm of vertex noise (three draws) keeps
    every joint within 3 cm of the clean skeleton.  With the paper's leg ratio (0.95)
    its knees, whose ground-truth proportion is 1.18, sat on a near-tie that this noise
    flipped by 7-10 cm.  (Each noisy copy is decimated in an order of its own geometry,
    as another scan would be: the elbows move up to 2.6 cm; when the copies shared the
    file's order their proxies nearly agreed and every joint stayed within 2.5 cm.)"""
    import json

    import bodies
    from core import pipeline
    from core.mesh_io import load_mesh

    bid = "dev14_m_old_thin_T_scan20k"
    V, F = load_mesh(bodies.body_path(bid))
    units = json.load(open(os.path.join(bodies.BODIES, bid + ".joints.json"))).get("units", "m")
    m = ev.UNIT_M[units]

    def joints(W):
        r = pipeline.extract(W, F)
        return dict(zip(r.skeleton.names, r.skeleton.positions))

    A = joints(V)
    for seed in (1, 2, 4):
        B = joints(V + np.random.default_rng(seed).normal(0.0, 0.0002 / m, V.shape))
        d = {n: 100 * m * float(np.linalg.norm(A[n] - B[n])) for n in A}
        assert max(d.values()) < 3.0, (seed, max(d, key=d.get), max(d.values()))


def test_a_small_body_whose_proxy_fails_is_analysed_undecimated():
    """The thin 100K scan remade at 23K vertices (as ``bench.py`` remakes bodies:
    ``core.evaluation.remeshed``): on its 12K quadric proxy the head ends below the shoulders.  A 23K body is not clustered,
    so no other proxy exists: it is analysed again on itself, and every limb joint is
    within 3 cm of the ground truth.  (At 15K, in one vertex order, the proxy lost the
    neck; the proxy no longer depends on the order.  The 22K remake had this case in
    float64; read in float32, as the analysis now reads every mesh, its undecimated
    analysis fails too and it is refused: the 22.5K remake has it.)"""
    import json

    import bodies
    from core import pipeline
    from core.mesh_io import load_mesh

    bid = "dev13_f_thin_A_scan100k"
    V, F = load_mesh(bodies.body_path(bid))
    V, F = ev.remeshed(V, F, 22500)
    gt = json.load(open(os.path.join(bodies.BODIES, bid + ".joints.json")))["joints"]
    r = pipeline.extract(V, F)
    again = [w for w in r.warnings if "analysed again" in w]
    assert again and "not decimated" in again[0], r.warnings
    assert not r.prepared.decimated and len(r.prepared.proxy_V) == len(r.prepared.body_V)
    J = dict(zip(r.skeleton.names, r.skeleton.positions))
    limb = [100 * np.linalg.norm(J[n] - np.asarray(gt[n])) for n in ev.LIMB_JOINTS if n in gt]
    assert max(limb) < 3.0, np.round(limb, 1)
