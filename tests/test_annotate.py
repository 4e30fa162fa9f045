"""Annotation: the paper's rules on a capsule body, refusals, and ground-truth dev bodies."""
import json
import os

import numpy as np
import pytest

import plumber_shapes as ps
from conftest import BODIES
from core.annotate import PART_NAMES, annotate
from core.errors import SkelexError
from core.plumber import segment
from core.tailor import tailor

MAIN = ("trunk", "head", "neck", "l_arm", "r_arm", "l_hand", "r_hand", "l_leg", "r_leg", "l_foot", "r_foot")


def _radius(P, axis):
    """Median distance of the points ``P`` (k, 3) from the polyline ``axis`` (p, 3)."""
    a, ab = axis[:-1], np.diff(axis, axis=0)
    t = np.einsum("kpj,pj->kp", P[:, None] - a[None], ab) / np.maximum(np.einsum("pj,pj->p", ab, ab), 1e-300)
    foot = a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]
    return float(np.median(np.linalg.norm(P[:, None] - foot, axis=2).min(axis=1)))


def _run(V, F, **kw):
    return annotate(V, F, segment(V, F, tailor(V, F, **kw)))


def _file_order(monkeypatch):
    """Let ``prepare`` keep the file's own vertex and face order (as it did before it
    renumbered the body in an order of its geometry): the proxies that exercise the
    annotation's fall-backs below came from the decimation in that order."""
    from core import prepare as prepare_module

    monkeypatch.setattr(prepare_module, "canonical_order",
                        lambda V, F, decimals=6, spread=False: (V, np.asarray(F, np.int64), np.arange(len(V))))


def _pipeline_annotation(prep):
    """The annotation of a prepared body as the pipeline makes it: Tailor (on its vertex
    subset) and Plumber on the smoothed proxy, the parts on the proxy's own positions."""
    from core.pipeline import TAILOR_SAMPLE_SPACING, TAILOR_SAMPLE_TIERS
    from core.tailor import TailorParams

    S, Fp = prep.proxy_V_smooth, prep.proxy_F
    T = tailor(S, Fp, params=TailorParams(sample_spacing=TAILOR_SAMPLE_SPACING, sample_tiers=TAILOR_SAMPLE_TIERS))
    return annotate(prep.proxy_V, Fp, segment(S, Fp, T))


def test_capsule_body_parts_and_sides():
    V, F, T = ps.capsule_body_tailored()
    A = annotate(V, F, segment(V, F, T))
    P = {nm: V[A.parts == i] for i, nm in enumerate(A.part_names)}
    for nm in MAIN:
        assert len(P[nm]) > 0, nm
    assert P["l_arm"][:, 0].mean() > 0.2 and P["r_arm"][:, 0].mean() < -0.2  # left = +X
    assert P["l_leg"][:, 0].mean() > 0 and P["r_leg"][:, 0].mean() < 0
    assert P["head"][:, 1].min() > 1.5  # the head is on top, the feet at the bottom
    # a capsule leg has no ankle: the foot is only required to be the lowest part of the leg
    assert P["l_foot"][:, 1].mean() < P["l_leg"][:, 1].mean()
    # arm axis runs from the trunk outwards, down the 45 deg capsule (with the hand's:
    # a capsule arm has no wrist, the hand may start anywhere along it)
    ax = np.vstack([A.axes["l_arm"], A.axes["l_hand"]])
    d = ax[-1] - ax[0]
    assert d[0] > 0 and d[1] < 0
    assert abs(np.degrees(np.arctan2(-d[1], d[0])) - 45) < 12
    # the arm's vertices lie one capsule radius (0.045) from its axis
    assert abs(_radius(P["l_arm"], A.axes["l_arm"]) - 0.045) < 0.0095


@pytest.mark.parametrize("shape", ["torus", "y_branch"])
def test_not_human_raises(shape):
    # (a 2 cm grid: 3 cells per tube radius, enough for one closed tube; the fine torus is
    # test_plumber's)
    V, F = getattr(ps, shape)(h=0.02)
    with pytest.raises(SkelexError, match="human"):
        _run(V, F, radii=np.linspace(0.04, 0.2, 5))


def test_sphere_is_not_human():
    from shapes import icosphere
    V, F = icosphere(3, 0.5)
    with pytest.raises(SkelexError, match="human"):
        _run(V, F)


DEV = ["dev01_m_avg_A", "dev11_m_avg_armslow_scan100k", "dev19_f_avg_asym_scan20k"]


@pytest.mark.skipif(not os.path.exists(os.path.join(BODIES, "manifest.json")), reason="no dev bodies")
@pytest.mark.parametrize("bid", DEV)
def test_dev_body_parts_agree_with_ground_truth(bid):
    from core.mesh_io import load_mesh
    from core.prepare import prepare
    man = {b["id"]: b for b in json.load(open(os.path.join(BODIES, "manifest.json")))["bodies"]}
    b = man[bid]
    V, F = load_mesh(os.path.join(BODIES, b["file"]))
    prep = prepare(V, F)
    A = _pipeline_annotation(prep)
    assert A.part_names[:11] == PART_NAMES
    lab = A.parts[prep.proxy_of_input].astype(int)
    gt = np.load(os.path.join(BODIES, b["parts"])).astype(int)
    m = prep.body_mask & (gt >= 0)
    for i, nm in enumerate(PART_NAMES):
        assert np.any(lab[m] == i), nm
        # each part found mostly where the ground truth has it (right side)
        assert np.mean(gt[m][lab[m] == i] == i) > 0.35, nm
    assert np.mean(lab[m] == gt[m]) >= 0.90
    # axes for the joints stage: limbs ordered outwards from the trunk, neck from trunk to head
    V_ = prep.proxy_V
    trunk_c = V_[A.parts == 0].mean(0)
    for nm in ("l_arm", "r_arm", "l_leg", "r_leg", "neck"):
        ax = A.axes[nm]
        assert len(ax) >= 2 and np.all(np.isfinite(ax)), nm
    for nm in ("l_arm", "r_arm", "l_leg", "r_leg"):
        ax = A.axes[nm]
        assert np.linalg.norm(ax[0] - trunk_c) < np.linalg.norm(ax[-1] - trunk_c), nm
    head_c = V_[A.parts == 1].mean(0)
    assert np.linalg.norm(A.axes["neck"][-1] - head_c) < np.linalg.norm(A.axes["neck"][0] - head_c)
    # the hand starts at the wrist and the foot at the ankle (ground-truth joints within 1.5 limb radii)
    J = json.load(open(os.path.join(BODIES, b["joints"])))
    to_c = prep.frame.to_canonical
    for s_, kind, joint in (("l", "foot", "talocrural"), ("r", "foot", "talocrural"),
                            ("l", "hand", "radiocarpal"), ("r", "hand", "radiocarpal")):
        limb = A.axes[f"{s_}_{'leg' if kind == 'foot' else 'arm'}"]
        r = _radius(V_[A.parts == A.part_names.index(f"{s_}_{'leg' if kind == 'foot' else 'arm'}")], limb)
        j = np.asarray(to_c(np.asarray(J["joints"][f"{s_}_{joint}"], float)[None]))[0]
        assert np.linalg.norm(limb[-1] - j) < 1.5 * r + 0.02, (s_, kind)


def test_geodesic_distances_match_scipy():
    from scipy.sparse import csgraph
    from core.annotate import MeshGraph
    from core.mesh import chord_graph
    V, F = ps.y_branch(h=0.03)
    g = MeshGraph(V, F)
    # the numba Dijkstra over the edges and chords (core.mesh.chord_graph) is scipy's
    W = chord_graph(V, F)
    for src in ([0], [len(V) // 2, len(V) - 1]):
        ref = csgraph.dijkstra(W, directed=False, indices=src, min_only=True)
        assert np.allclose(g.dijkstra(src), ref, rtol=1e-12, atol=1e-12)


def test_iso_line_profile_of_a_sphere():
    # the field z + 1.013 on the unit sphere: the level t is the circle at height t - 1.013
    # (levels off the icosphere's vertex rings)
    from shapes import icosphere
    from core.annotate import geodesic_profile
    V, F = icosphere(4, 1.0)
    lev, L, C = geodesic_profile(V, F, V[:, 2] + 1.013, 0.1, 1.95)
    assert np.allclose(lev, 0.1 * np.arange(1, 20))
    z = lev - 1.013
    assert np.allclose(L, 2 * np.pi * np.sqrt(1 - z ** 2), rtol=0.01)
    assert np.allclose(C[:, 2], z, atol=0.01 * np.sqrt(1 - z ** 2) + 1e-3)
    assert np.abs(C[:, :2]).max() < 0.01


def _gt_agreement(bid, transform=None, proxy=12000, swap=False):
    """Prepare (a variant of) a dev body, annotate it, and return the annotation with the
    vertex agreement on the ground truth (first ``n`` vertices: degraded meshes append)."""
    from core.prepare import PrepareParams, prepare
    man = {b["id"]: b for b in json.load(open(os.path.join(BODIES, "manifest.json")))["bodies"]}
    b = man[bid]
    from core.mesh_io import load_mesh
    V, F = load_mesh(os.path.join(BODIES, b["file"]))
    gt = np.load(os.path.join(BODIES, b["parts"])).astype(int)
    if transform is not None:
        V, F = transform(V, F)
    prep = prepare(V, F, PrepareParams(proxy_vertices=proxy))
    A = _run(prep.proxy_V, prep.proxy_F)
    names = list(PART_NAMES)
    if swap:
        names = [{"l": "r_", "r": "l_"}[n[0]] + n[2:] if n[:2] in ("l_", "r_") else n for n in names]
    mapping = np.array([A.part_names.index(n) for n in names])
    n = len(gt)
    lab = A.parts[prep.proxy_of_input[:n]].astype(int)
    lab[~prep.body_mask[:n]] = -1
    m = gt >= 0
    for i, nm in enumerate(A.part_names):
        assert np.any(A.parts == i), nm
    return A, float(np.mean(mapping[gt[m]] == lab[m]))


@pytest.mark.skipif(not os.path.exists(os.path.join(BODIES, "manifest.json")), reason="no dev bodies")
def test_mirrored_body_swaps_sides():
    # x -> -x with the winding reversed: the body's left becomes its right
    _, agree = _gt_agreement("dev01_m_avg_A", lambda V, F: (V * [-1.0, 1, 1], F[:, ::-1].copy()), swap=True)
    assert agree >= 0.90


@pytest.mark.skipif(not os.path.exists(os.path.join(BODIES, "manifest.json")), reason="no dev bodies")
def test_degraded_striding_body():
    # noise, holes, flipped faces, unwelded seams, debris, a floor: the heel of the rear foot
    # is a limb end of its own, part of the foot's limb (not a fifth limb reaching the floor)
    from core.evaluation import scan_like
    _, agree = _gt_agreement("dev17_f_thin_walk", lambda V, F: scan_like(V, F, seed=1))
    assert agree >= 0.90


@pytest.mark.skipif(not os.path.exists(os.path.join(BODIES, "manifest.json")), reason="no dev bodies")
def test_head_without_neck_tube_is_carved_from_the_trunk(monkeypatch):
    # on a 7000-vertex proxy of the bent body decimated in its file's own vertex and face
    # order (the decimation follows the order; prepare now renumbers the body in an order
    # of its geometry, whose proxy keeps the tubes) Plumber sees no neck or head tube
    _file_order(monkeypatch)
    A, agree = _gt_agreement("dev18_m_muscular_bent", proxy=7000)
    assert any("not a segment of its own" in w for w in A.warnings)
    assert agree >= 0.90


@pytest.mark.skipif(not os.path.exists(os.path.join(BODIES, "manifest.json")), reason="no dev bodies")
def test_scan_with_crown_hole_and_noisy_face_finds_the_head():
    # noise on a finely meshed face, a hole at the crown, seams, debris, a floor: Plumber sees
    # no neck or head tube, and the surface-distance iso-lines from the crown run obliquely
    # over the face (they widen under the chin, above the neck).  The head must still be
    # carved from the trunk with its neck, on the right sides, as in the ground truth.
    from core.evaluation import scan_like
    from core import pipeline
    from core.mesh_io import load_mesh
    bid = "dev16_m_muscular_armslow_cm_yaw"
    J = json.load(open(os.path.join(BODIES, bid + ".joints.json")))
    Mi = np.linalg.inv(np.asarray(J["recipe"]["canonical_to_file_matrix"], float))
    V, F = load_mesh(os.path.join(BODIES, bid + ".ply"))
    V, F = scan_like(V @ Mi[:3, :3].T + Mi[:3, 3], F, seed=7)
    r = pipeline.extract(V, F)
    gt = np.load(os.path.join(BODIES, bid + ".parts.npy")).astype(int)
    lab = np.asarray(r.parts[:len(gt)])
    m = gt >= 0
    assert list(r.part_names[:11]) == list(PART_NAMES)
    for i, nm in enumerate(PART_NAMES):
        assert np.any(lab == i), nm
    for i, nm in enumerate(PART_NAMES):
        if nm[:2] in ("l_", "r_"):
            other = PART_NAMES.index({"l_": "r_", "r_": "l_"}[nm[:2]] + nm[2:])
            assert np.mean(lab[gt == i] == i) > 0.7 and np.mean(lab[gt == i] == other) < 0.05, nm
    # the head and the neck found where the ground truth has them
    # (before: the head cut on the face, head 31 %, neck 1 %)
    assert np.mean(lab[gt == 1] == 1) > 0.85 and np.mean(lab[gt == 2] == 2) > 0.3
    assert np.mean(lab[m] == gt[m]) >= 0.90


@pytest.mark.skipif(not os.path.exists(os.path.join(BODIES, "manifest.json")), reason="no dev bodies")
def test_touching_thighs_and_a_foot_without_terminal_segment_still_give_two_feet():
    # dev01 remade at ~14K vertices (subdivided, uniformly re-clustered: not decimated by
    # prepare): Plumber's thigh tubes touch, so both legs are one piece of the shape graph,
    # and the right foot's tube and blob form a cycle with the shin (no terminal segment).
    # The segments' extremities still give the second foot; the parts agree with the
    # ground truth carried over from the original vertices.
    import trimesh
    from scipy.spatial import cKDTree

    from core.mesh_io import load_mesh
    from core.prepare import cluster_decimate, prepare
    V0, F0 = load_mesh(os.path.join(BODIES, "dev01_m_avg_A.ply"))
    gt0 = np.load(os.path.join(BODIES, "dev01_m_avg_A.parts.npy")).astype(int)
    V, F = trimesh.remesh.subdivide(V0, F0)
    V, F = cluster_decimate(np.asarray(V), np.asarray(F), 14500)
    prep = prepare(V, F)
    assert not prep.decimated
    A = _run(prep.proxy_V_smooth, prep.proxy_F)
    assert any("no terminal segment" in w for w in A.warnings)
    for nm in MAIN:
        assert np.any(A.parts == A.part_names.index(nm)), nm
    gt = gt0[cKDTree(V0).query(prep.V, k=1)[1]]
    lab = A.parts[prep.proxy_of_input]
    m = gt >= 0
    mapping = np.array([A.part_names.index(n) for n in PART_NAMES])
    assert np.mean(mapping[gt[m]] == lab[m]) >= 0.9


def test_limb_trunk_junction_moves_with_the_shape_not_by_whole_levels():
    """A limb of radius 4 cm whose section starts to grow (slope 4 per unit of
    distance, a cone into the trunk) at d0: as d0 slides by a tenth of a level at a
    time, the junction level found slides with it, never jumping by a whole level, and
    sits a fixed distance beyond d0 (the slope is measured over one limb radius); no
    growth, no junction."""
    from core.annotate import junction_level

    step = 0.01
    lev = np.arange(0.0, 0.6, step)
    found = []
    d0s = 0.30 + step * np.arange(0, 21) / 10.0
    for d0 in d0s:
        L = 2 * np.pi * 0.04 + 4.0 * np.clip(lev - d0, 0.0, None)
        lev_j, r_j = junction_level(lev, L, 10, step, 2.0)
        assert abs(r_j - 0.04) < 0.02
        found.append(lev_j)
    found = np.array(found)
    assert np.all(np.diff(found) > 0) and np.all(np.diff(found) < 0.5 * step)
    lag = found - d0s
    assert np.ptp(lag) < 0.3 * step, lag
    assert junction_level(lev, np.full(len(lev), 0.25), 10, step, 2.0) is None


def test_ankle_is_the_narrowing_after_the_foot_not_after_a_wider_calf():
    """A leg profile from the toe tip: the foot widens to the heel (42 cm), narrows at
    the ankle (28 cm), widens through a muscular calf to a knee a little wider than the
    heel (43 cm), then the thigh.  With the main tube the thigh, the search for the
    foot's widest section runs up to the knee; the ankle is still the narrowing after
    the heel.  A hand (fingers 25, palm 21, wrist 16, forearm 22) gives the wrist."""
    from core.annotate import extremity_level

    d = np.arange(0.0, 1.0, 0.01)
    bumps = [(0.0, 0.08), (0.25, 0.42), (0.33, 0.28), (0.50, 0.39), (0.70, 0.43), (0.75, 0.41), (0.95, 0.57)]
    L = np.interp(d, [b[0] for b in bumps], [b[1] for b in bumps])
    i = extremity_level(L, i_lo=72, i_hi=85)
    assert abs(d[i] - 0.33) < 0.015
    # the widest section alone (the knee, 43 cm) would have put the ankle above the knee
    assert int(np.argmin(L[int(np.argmax(L[:73])):86])) + int(np.argmax(L[:73])) > 70
    h = np.interp(d, [0.0, 0.06, 0.12, 0.18, 0.40], [0.06, 0.25, 0.21, 0.16, 0.22])
    assert abs(d[extremity_level(h, i_lo=20, i_hi=30)] - 0.18) < 0.015


@pytest.mark.skipif(not os.path.exists(os.path.join(BODIES, "manifest.json")), reason="no dev bodies")
def test_head_with_two_tips_is_measured_from_the_crown_tip(monkeypatch):
    """The 20K scan on a 10,000-vertex proxy decimated in its file's own order (analysed
    as the pipeline does): its head has two tips (a bump of the face, farther along the
    surface, and the top).  The head is then measured from the farther tip.  Its
    distances used to stay the first tip's, and on the thin 100K scan's first proxy,
    whose head had a bump at 1.46 m, the crown search put the head on the left shoulder
    (parts agreement 73 %)."""
    from core.mesh_io import load_mesh
    from core.prepare import PrepareParams, prepare

    _file_order(monkeypatch)

    man = {b["id"]: b for b in json.load(open(os.path.join(BODIES, "manifest.json")))["bodies"]}
    b = man["dev12_m_muscular_A_scan20k"]
    V, F = load_mesh(os.path.join(BODIES, b["file"]))
    gt = np.load(os.path.join(BODIES, b["parts"])).astype(int)
    P = prepare(V, F, PrepareParams(proxy_vertices=10000))
    A = _pipeline_annotation(P)
    assert any("several tips" in w for w in A.warnings), A.warnings
    lab = A.parts[P.proxy_of_input[:len(gt)]].astype(int)
    mapping = np.array([A.part_names.index(n) for n in PART_NAMES])
    m = gt >= 0
    assert np.mean(mapping[gt[m]] == lab[m]) > 0.9
    head = gt == PART_NAMES.index("head")
    assert np.mean(lab[head] == A.part_names.index("head")) > 0.85
    assert np.mean(P.proxy_V[A.parts == A.part_names.index("head"), 1]) > 1.5


def test_every_annotate_parameter_has_a_one_line_doc():
    """Each AnnotateParams field is documented right below it, on one line (unit and reason;
    the tuning history is in docs/tuning/annotate.md)."""
    import ast
    import dataclasses
    import inspect

    from core.annotate import AnnotateParams, params

    cls = next(n for n in ast.parse(inspect.getsource(params)).body
               if isinstance(n, ast.ClassDef) and n.name == "AnnotateParams")
    docs = {}
    for a, b in zip(cls.body, cls.body[1:]):
        if isinstance(a, ast.AnnAssign) and isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant):
            docs[a.target.id] = b.value.value
    for f in dataclasses.fields(AnnotateParams):
        assert f.name in docs, f.name
        assert "\n" not in docs[f.name].strip(), f.name
