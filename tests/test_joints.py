"""Tests of core.joints (paper section 4.2): geometric helpers on analytic shapes,
the integrity choice on hand-made candidate pools, and the joints of ground-truth
bodies through the REAL pipeline (prepare -> Tailor -> Plumber -> annotate -> joints).

:func:`standin_annotation` (ground-truth parts on the proxy) is kept for the
input-validation test only.
"""
import json
import os
from dataclasses import dataclass, field

import numpy as np
import pytest
from scipy.spatial import cKDTree

from conftest import BODIES

from core.parts import PART_NAMES
LIMB_JOINTS = ("l_hip", "r_hip", "l_knee", "r_knee", "l_talocrural", "r_talocrural",
               "l_shoulder", "r_shoulder", "l_elbow", "r_elbow", "l_radiocarpal", "r_radiocarpal")


@dataclass(frozen=True)
class StandinAnnotation:
    """The fields of core.annotate.Annotation that the joints stage reads."""

    parts: np.ndarray
    part_names: tuple
    axes: dict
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
    axes = {}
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
        axes[name], _ = _slice_axis(P, hint, 8 if name == "neck" else 24, direction)
    return StandinAnnotation(parts=parts.astype(np.int8), part_names=PART_NAMES, axes=axes)


def prepared_body(body_id):
    """(pV, pF, tailor result, annotation, ground truth canonical dict) from the real
    pipeline stages: ``pV`` is the surface the joints stage measures (the denoised proxy)."""
    from core import pipeline
    from core.mesh_io import load_mesh

    mesh = [f for f in os.listdir(BODIES) if f.startswith(body_id + ".") and f.endswith((".ply", ".obj"))]
    V, F = load_mesh(os.path.join(BODIES, mesh[0]))
    r = pipeline.extract(V, F)
    prep = r.prepared
    with open(os.path.join(BODIES, body_id + ".joints.json")) as fh:
        J = json.load(fh)
    names = list(J["joints"])
    gt = dict(zip(names, prep.frame.to_canonical(np.array([J["joints"][n] for n in names]))))
    pV, pF = prep.proxy_V_smooth, prep.proxy_F
    tr, ann = r.tailor, r.annotation
    return pV, pF, tr, ann, gt


# --------------------------------------------------------------------------- #
# unit tests of the joint helpers
# --------------------------------------------------------------------------- #

def test_exact_1d_kmeans_is_the_optimum_and_never_worse_than_lloyd():
    from itertools import combinations

    from sklearn.cluster import KMeans

    from core.errors import SkelexError
    from core.joints import kmeans_1d

    rng = np.random.default_rng(3)
    for trial in range(60):
        n = int(rng.integers(2, 12))
        k = int(rng.integers(1, min(4, n) + 1))
        x = np.round(rng.normal(size=n) * 3, 1)  # ties included
        labels, inertia = kmeans_1d(x, k)
        assert sorted(np.unique(labels)) == list(range(k))
        got = sum(((x[labels == c] - x[labels == c].mean()) ** 2).sum() for c in range(k))
        assert got == pytest.approx(inertia, abs=1e-9)
        # brute force over the splits of the sorted values (optimal clusters are intervals)
        xs = np.sort(x)
        best = min(sum(((g - g.mean()) ** 2).sum() for g in np.split(xs, cut))
                   for cut in combinations(range(1, n), k - 1))
        assert inertia == pytest.approx(best, abs=1e-9)
        lloyd = KMeans(n_clusters=k, random_state=trial, n_init=4).fit(x[:, None]).inertia_
        assert inertia <= lloyd + 1e-9
        # clusters are numbered by increasing value
        means = [x[labels == c].mean() for c in range(k)]
        assert means == sorted(means)
    # two well-separated groups
    labels, _ = kmeans_1d(np.array([0.0, 0.1, 0.2, 5.0, 5.1]), 2)
    assert labels.tolist() == [0, 0, 0, 1, 1]
    with pytest.raises(SkelexError):
        kmeans_1d(np.array([1.0]), 2)


def test_exact_1d_kmeans_column_by_column_for_many_values(monkeypatch):
    import core.joints.tailor_cues as J

    x = np.random.default_rng(8).normal(size=120)
    want = J.kmeans_1d(x, 3)
    monkeypatch.setattr(J, "KMEANS_MATRIX_MAX", 10)  # the path of more than 1500 values
    got = J.kmeans_1d(x, 3)
    assert got[0].tolist() == want[0].tolist()
    assert got[1] == pytest.approx(want[1], rel=1e-12)


def test_cap_tip_is_the_end_of_a_fingertip_whatever_vertex_lies_nearest_it():
    from core.joints.head_tips import cap_tip

    # a fingertip (8 mm hemisphere pointing along d) sampled as a coarse scan would,
    # by a 3 mm grid of points across it, shifted at random: the farthest point lies up
    # to half a grid step across from the end, the cap's centre on the axis
    rng = np.random.default_rng(5)
    d = np.array([0.0, 0.0, 1.0])
    R, h = 0.008, 0.003
    g = np.arange(-3, 4) * h
    worst_vertex, worst_cap = 0.0, 0.0
    for _ in range(20):
        x, y = (a.ravel() + o for a, o in zip(np.meshgrid(g, g), rng.uniform(-h / 2, h / 2, 2)))
        keep = x ** 2 + y ** 2 < R ** 2
        P = np.stack([x[keep], y[keep], 0.1 + np.sqrt(R ** 2 - x[keep] ** 2 - y[keep] ** 2)], 1)
        far = cap_tip(P, np.zeros(3), d, 0.0)
        tip = cap_tip(P, np.zeros(3), d, 0.005)
        assert any(np.array_equal(far, q) for q in P)          # depth 0: the farthest point
        assert tip[2] == pytest.approx(far[2])                 # at the farthest depth
        worst_vertex = max(worst_vertex, float(np.hypot(*far[:2])))
        worst_cap = max(worst_cap, float(np.hypot(*tip[:2])))
    assert worst_vertex > 0.001                                # up to ~h / sqrt(2) across
    assert worst_cap < 0.5 * worst_vertex


def test_symmetry_picks_the_candidate_whose_segments_match_the_other_side():
    """Integrity check (section 4.2): the left arm's best-alone candidate (a strong
    narrowing at a wrong place) is replaced by the candidate whose segment lengths
    match the right arm; the right arm keeps its own choice."""
    from core.joints import JointParams
    from core.joints.limb_choice import choose_mids
    from core.joints.types import Cand

    p = JointParams().integrity
    left = [Cand(s=0.14, cue="narrowing", strength=1.0, cost=-0.2),
            Cand(s=0.25, cue="tailor", strength=0.5, cost=0.1)]
    right = [Cand(s=0.25, cue="narrowing", strength=0.5, cost=0.0)]
    lens = {"l": (0.0, 0.48), "r": (0.0, 0.48)}
    ch = choose_mids({"l": left, "r": right}, lens, p)
    assert ch["l"][0] is left[1] and ch["l"][1]        # re-chosen by symmetry (reported)
    assert ch["r"][0] is right[0] and not ch["r"][1]
    # symmetric pools: each side keeps its best candidate, no correction
    ch = choose_mids({"l": right, "r": right}, lens, p)
    assert not ch["l"][1] and not ch["r"][1]


def test_near_tie_pairs_share_the_joint_instead_of_jumping():
    """Two knee/elbow places 4 cm apart (a narrowing above the elbow, the bony prominence
    at it) whose costs cross: the least-cost choice jumps the whole 4 cm between cost
    differences of -0.02 and +0.02; the softmin-weighted place of the pairs moves by
    under a centimetre there, sits half-way at the tie, and stays on the clear winner
    (within 1 mm) when one place costs a whole tolerance less."""
    from dataclasses import replace

    from core.joints import JointParams
    from core.joints.limb_choice import choose_mids, mid_pairs, pair_mean
    from core.joints.types import Cand

    lens = {"l": (0.0, 0.5), "r": (0.0, 0.5)}

    def place(delta, T):
        def pool():
            return [Cand(s=0.25, cue="narrowing", strength=0.5, cost=0.3, ratio_term=0.5),
                    Cand(s=0.29, cue="bulge", strength=1.0, cost=0.3 + delta, ratio_term=0.5)]
        pools = {"l": pool(), "r": pool()}
        p = replace(JointParams().integrity, pair_temperature=T)
        pairs = mid_pairs(pools, lens, p)
        if T == 0:
            return choose_mids(pools, lens, p, pairs)["l"][0].s
        return pair_mean(pairs, 0, lambda c: c.s, T)

    T = JointParams().integrity.pair_temperature
    assert T > 0
    assert abs(place(-0.02, 0) - place(0.02, 0)) > 0.039          # the choice jumps
    assert abs(place(-0.02, T) - place(0.02, T)) < 0.01           # the shared place moves
    assert abs(place(0.0, T) - 0.27) < 1e-9
    assert abs(place(-1.0, T) - 0.29) < 1e-3 and abs(place(1.0, T) - 0.25) < 1e-3


def test_missing_parts_raise_a_clear_error():
    from core.errors import SkelexError
    from core.joints import find_joints

    V = np.random.RandomState(0).rand(10, 3)
    F = np.array([[0, 1, 2]])
    tr = type("T", (), {"labels": np.zeros((10, 2), np.int8)})()
    ann = StandinAnnotation(parts=np.zeros(10, np.int8), part_names=PART_NAMES, axes={})
    with pytest.raises(SkelexError, match="not recognised"):
        find_joints(V, F, tr, ann)
    # a full-resolution surface that does not fit the analysis mesh is refused first
    for bad in ((V, F), (V, F, np.zeros(9, int)), (V, F, np.full(10, 10)), (V[:, :2], F, np.zeros(10, int))):
        with pytest.raises(SkelexError, match="full-resolution surface"):
            find_joints(V, F, tr, ann, fine=bad)


# --------------------------------------------------------------------------- #
# ground-truth bodies (real pipeline)
# --------------------------------------------------------------------------- #

# bounds reached on these bodies (scripts/evaluate.py, cm) with a small margin:
# limb mean, worst limb joint, humanoid_root, skullbase
REACHED = {
    "dev03_f_avg_A": (0.7, 1.5, 1.4, 0.4),
    "dev17_f_thin_walk": (0.9, 2.2, 1.8, 1.4),
    "dev19_f_avg_asym_scan20k": (0.9, 2.4, 1.2, 0.8),
}
MARGIN = 0.4


@pytest.fixture(scope="module", params=sorted(REACHED))
def body(request):
    if not os.path.exists(os.path.join(BODIES, request.param + ".joints.json")):
        pytest.skip("ground-truth bodies not available")
    from core.joints import find_joints
    from core.skeleton import build_skeleton

    pV, pF, tr, ann, gt = prepared_body(request.param)
    js = find_joints(pV, pF, tr, ann)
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


def test_joints_reach_the_recorded_bounds(body):
    """Limb mean, worst limb joint, root and skull base within the figures reached
    (REACHED + MARGIN cm); wrists and ankles under 2 cm on every body; tips on the
    extremities."""
    bid, _, _, sk, gt = body
    err = {n: 100 * np.linalg.norm(sk[n] - gt[n]) for n in gt}
    mean_, worst, root, skb = REACHED[bid]
    e12 = [err[n] for n in LIMB_JOINTS]
    assert np.mean(e12) <= mean_ + MARGIN, (bid, np.mean(e12))
    assert np.max(e12) <= worst + MARGIN, (bid, dict(zip(LIMB_JOINTS, np.round(e12, 1))))
    assert err["humanoid_root"] <= root + MARGIN
    assert err["skullbase"] <= skb + MARGIN
    for n in ("l_talocrural", "r_talocrural", "l_radiocarpal", "r_radiocarpal"):
        assert err[n] < 2.0, (n, err[n])
    for n in ("l_forefoot_tip", "r_forefoot_tip", "l_hand_tip", "r_hand_tip"):
        assert err[n] < 3.0, (n, err[n])
    # the lumbar vertebrae between the hips' height and the dorsal maximum (at the
    # lumbar minimum vl5 was 4.5-5 cm off on these female bodies)
    for n in ("vl5", "vl1"):
        assert err[n] < 3.2, (n, err[n])
    # the sternoclavicular joints on the measured clavicle slope (at 0.25 of the lateral
    # distance they were 1.8-2.7 cm off on two of these bodies); they hang from vt1,
    # which lies 2.9-3.4 cm low on the asymmetric body (known, left alone; its right
    # one 3.01 cm off since the profile distances count a hole's border edges once)
    sc_max = 3.2 if bid == "dev19_f_avg_asym_scan20k" else 1.6
    for n in ("l_sternoclavicular", "r_sternoclavicular"):
        assert err[n] < sc_max, (n, err[n])


def test_corrections_are_reported(body):
    """Every integrity correction on a joint is also a warning of the set."""
    _, _, js, _, _ = body
    for name, j in js.joints.items():
        for c in j.corrections:
            assert any(c in w for w in js.warnings), (name, c)


# bodies of this module on which a target is known to be missed (none since the
# chest-wall shoulder rule for raised arms and the symmetry integrity check)
NOT_REACHED = {}


def test_accuracy_targets(body):
    """The issue's targets: limb mean <= 1.5 cm, no limb joint > 5 cm, root and skull
    base <= 2.5 cm (expected failure only on the bodies listed in NOT_REACHED)."""
    bid, _, _, sk, gt = body
    e12 = [100 * np.linalg.norm(sk[n] - gt[n]) for n in LIMB_JOINTS]
    ok = np.mean(e12) <= 1.5 and np.max(e12) <= 5.0 and all(
        100 * np.linalg.norm(sk[n] - gt[n]) <= 2.5 for n in ("humanoid_root", "skullbase"))
    if bid in NOT_REACHED and not ok:
        pytest.xfail("target not reached: " + NOT_REACHED[bid])
    assert ok, (bid, np.round(e12, 1))


def test_a_limb_without_plausible_candidates_takes_the_other_side_by_proportion():
    """Integrity by symmetry: the left elbow's only cue is far off the control proportion,
    the right one is plausible; the left takes the right's segment proportion (scaled to
    its own length) and is flagged; with a plausible left cue nothing is mirrored."""
    from core.joints import JointParams
    from core.joints.limb_choice import choose_mids
    from core.joints.types import Cand

    p = JointParams().integrity
    lens = {"l": (0.0, 0.50), "r": (0.0, 0.55)}

    def cand(s, side, cue="narrowing"):
        r0, e0 = lens[side]
        rt = abs(np.log(((e0 - s) / (s - r0)) / p.arm_ratio)) / p.ratio_tolerance
        return Cand(s=s, cue=cue, strength=0.5, cost=rt - 0.25, ratio_term=rt)

    right = cand(0.29, "r")
    chosen = choose_mids({"l": [cand(0.08, "l")], "r": [right]}, lens, p)
    (cl, flag_l), (cr, flag_r) = chosen["l"], chosen["r"]
    assert cr is right and not flag_r
    assert cl.cue == "mirror" and flag_l
    assert cl.s == pytest.approx(0.29 / 0.55 * 0.50)
    chosen = choose_mids({"l": [cand(0.08, "l"), cand(0.26, "l")], "r": [right]}, lens, p)
    assert chosen["l"][0].cue == "narrowing" and chosen["l"][0].s == 0.26


def test_both_knees_are_placed_at_one_proportion_led_by_the_stronger_cue():
    """The bones of both sides have the same lengths: after the choice both knees sit at
    one segment proportion (of each side's own length), the cost-weighted mean of the
    two, nearer the side with the stronger (cheaper) cue; a mirrored side or a
    temperature of 0 leaves the places alone."""
    from dataclasses import replace

    from core.joints import JointParams
    from core.joints.limb_choice import pool_proportions
    from core.joints.types import Cand, Placed

    p = JointParams().integrity
    lens = {"l": (0.0, 0.90), "r": (0.02, 0.94)}
    strong = Cand(s=0.02 + 0.50 * 0.92, cue="tailor", strength=0.8, cost=-0.2)
    weak = Cand(s=0.45 * 0.90, cue="narrowing", strength=0.2, cost=0.8)

    def placed():
        return {"l": Placed(weak.s, 0.5, "", (), weak), "r": Placed(strong.s, 0.7, "", (), strong)}

    got = pool_proportions(placed(), lens, p)
    f = {s: (got[s].s - lens[s][0]) / (lens[s][1] - lens[s][0]) for s in "lr"}
    assert f["l"] == pytest.approx(f["r"])
    w = np.exp(-1.0 / p.symmetric_pool_temperature)  # the weak side's weight (cost 1 higher)
    assert f["l"] == pytest.approx((0.50 + w * 0.45) / (1 + w))
    assert f["l"] > 0.475  # nearer the strong side's 0.50 than the weak side's 0.45
    assert pool_proportions(placed(), lens, replace(p, symmetric_pool_temperature=0.0)) == placed()
    mirrored = dict(placed(), l=Placed(0.4, 0.5, "", (), replace(weak, cue="mirror")))
    got = pool_proportions(mirrored, lens, p)
    assert got["l"].s == 0.4 and got["r"].s == strong.s


def test_a_tailor_cluster_vouches_for_the_knee_but_the_narrowing_places_it():
    """A narrowing and a Tailor cluster of equal cost 1.5 cm apart: the merged place
    sits 1/(1 + tailor_place_weight) of the way to the narrowing, so a 2 cm move of
    the cluster's centroid moves the knee by tailor_place_weight/(1 + weight) of it
    (0.4 cm) and the same move of the narrowing by 1.6 cm; a mirrored candidate keeps
    its own place."""
    from core.joints import JointParams
    from core.joints.limb_choice import cue_merged
    from core.joints.types import Cand

    p = JointParams().integrity
    w = p.tailor_place_weight
    assert 0 < w < 1

    def place(s_n, s_t):
        n = Cand(s=s_n, cue="narrowing", strength=0.5, cost=0.2, ratio_term=0.3)
        t = Cand(s=s_t, cue="tailor", strength=0.5, cost=0.2, ratio_term=0.3)
        return cue_merged(n, [n, t], p), cue_merged(t, [n, t], p)

    a, b = place(0.400, 0.415)
    assert abs(a - (0.400 + 0.015 * w / (1 + w))) < 1e-12 and abs(a - b) < 1e-12
    moved_t = place(0.400, 0.425)[0] - place(0.400, 0.405)[0]
    moved_n = place(0.420, 0.405)[0] - place(0.400, 0.405)[0]
    assert abs(moved_t - 0.02 * w / (1 + w)) < 1e-12 and abs(moved_n - 0.02 / (1 + w)) < 1e-12
    m = Cand(s=0.43, cue="mirror", strength=0.0, cost=0.0, ratio_term=0.3)
    assert cue_merged(m, [m, Cand(s=0.41, cue="narrowing", strength=1.0, cost=-1.0)], p) == 0.43


def test_upper_arm_line_is_fitted_to_the_first_sections_towards_the_elbow():
    """Section centres on a straight upper arm (with a curved start into the armpit
    beyond the fitted stretch): the fitted line is the arm's line, pointing along +x
    for the left side, with at least three sections, else None."""
    from core.joints import JointParams
    from core.joints.roots import upper_arm_line

    class Prof:
        pass

    d = np.array([0.8, -0.6, 0.0])
    s = np.linspace(0.0, 0.30, 31)
    prof = Prof()
    prof.s = s
    prof.P = np.array([0.2, 1.4, 0.0]) + s[:, None] * d
    prof.c = prof.P + np.array([0.0, 0.0, 0.01])
    prof.c[:2] = np.nan  # no sections at the junction
    elbow = prof.P[-1]
    m, e = upper_arm_line(prof, 2, elbow, 1.0, JointParams().shoulder)
    assert np.allclose(e, d) and np.allclose(np.cross(m - prof.c[2], d), 0.0, atol=1e-12)
    m2, e2 = upper_arm_line(prof, 2, elbow, -1.0, JointParams().shoulder)
    assert np.allclose(e2, -d)
    prof.c[4:] = np.nan
    assert upper_arm_line(prof, 2, elbow, 1.0, JointParams().shoulder) is None


def test_shoulders_of_arms_held_alike_are_mirror_images_and_others_stay():
    """Arms held alike (directions within shoulder_pool_deg, one mirrored): the two
    shoulders become mirror images across the mid-plane x = x0, each the mean of itself
    and the other mirrored; with one arm raised 30 degrees they stay where they were."""
    from core.joints import Joint, JointParams
    from core.joints.roots import pool_shoulders

    x0 = 0.01

    def body(raise_deg):
        a = np.radians(45 + raise_deg)
        J = {"l_shoulder": Joint(np.array([x0 + 0.18, 1.50, -0.03]), 0.6),
             "r_shoulder": Joint(np.array([x0 - 0.17, 1.51, -0.02]), 0.6)}
        b = np.radians(45)
        J["l_elbow"] = Joint(J["l_shoulder"].position + 0.3 * np.array([np.sin(b), -np.cos(b), 0]), 0.6)
        J["r_elbow"] = Joint(J["r_shoulder"].position + 0.3 * np.array([-np.sin(a), -np.cos(a), 0]), 0.6)
        return J

    J = body(3.0)
    moved = pool_shoulders(J, x0, JointParams().shoulder)
    assert sorted(moved) == ["l_shoulder", "r_shoulder"]
    J.update(moved)
    L, R = J["l_shoulder"].position, J["r_shoulder"].position
    assert np.allclose(L, [x0 + 0.175, 1.505, -0.025])
    assert np.allclose(R, [2 * x0 - L[0], L[1], L[2]])
    J0, J = body(30.0), body(30.0)
    assert pool_shoulders(J, x0, JointParams().shoulder) == {}
    for k in ("l_shoulder", "r_shoulder"):
        assert np.array_equal(J[k].position, J0[k].position)


def test_narrowings_found_on_a_tapering_profile_and_not_on_a_plain_taper():
    """A perimeter profile falling linearly with a 4% dip: the dip is a narrowing even
    though the profile goes lower further on; the plain taper has none."""
    from core.joints import JointParams
    from core.joints.limbs import narrowings

    s = np.linspace(0.0, 0.4, 81)
    taper = 0.30 - 0.2 * s
    dip = taper - 0.012 * np.exp(-((s - 0.2) / 0.02) ** 2)
    found = narrowings(dip, 5, 76, 6, JointParams().limb)
    assert len(found) == 1 and abs(s[found[0]] - 0.2) <= 0.01
    assert narrowings(taper, 5, 76, 6, JointParams().limb) == []


def test_extrema_are_located_between_stations_and_a_flat_bulge_by_its_centroid():
    """A narrowing centred between two profile stations is found there (the parabola
    through the lowest station and its neighbours), not on a station; a flat-topped
    bulge with 0.1 mm perimeter noise is located at its centre to 3 mm in every noise
    draw, where its highest station wanders over the plateau."""
    from core.joints.limbs import extremum_centre

    s = np.arange(0.0, 0.4, 0.005)
    c = 0.2025  # half-way between two stations
    dip = 0.30 - 0.012 * np.exp(-((s - c) / 0.02) ** 2)
    i = int(np.argmin(dip))
    assert abs(s[i] - c) > 0.002
    assert abs(extremum_centre(s, dip, i, i - 12, i + 13, dip[i]) - c) < 5e-4
    rng = np.random.default_rng(3)
    bump = 0.30 + 0.01 * np.clip(1.0 - np.abs((s - c) / 0.03) ** 4, 0.0, None)  # 5 cm plateau
    found, tops = [], []
    for _ in range(20):
        x = bump + rng.normal(0.0, 1e-4, len(s))
        i = int(np.argmax(x))
        a, b = i - 12, i + 13
        base = max(x[a:i + 1].min(), x[i:b].min())
        tops.append(s[i])
        found.append(extremum_centre(s, -x, i, a, b, -x[i] + 0.7 * (x[i] - base)))
    assert np.abs(np.array(found) - c).max() < 0.003
    assert np.ptp(tops) > 0.01  # (what the highest station alone would give)


def test_root_joint_is_projected_on_the_straight_limb_line_not_its_curved_start():
    """A centre line straight along +x except its first 2 cm, which curve up into the
    junction: a hip/shoulder point 5 cm before the line and 3 cm above it gets the arc
    length of its projection on the straight limb (-5 cm), whatever the curl."""
    from core.joints import JointParams
    from core.joints.limbs import root_arc_length
    from core.joints.types import Profile

    s = np.arange(0.0, 0.30, 0.005)
    P = np.stack([s, np.zeros_like(s), np.zeros_like(s)], 1)
    r = np.full(len(s), 0.04)
    q = np.array([-0.05, 0.03, 0.0])
    for curl in (0.01, 0.02):
        Pc = P.copy()
        first = s < 0.02
        Pc[first, 1] = curl * (1.0 - s[first] / 0.02) ** 2
        prof = Profile(s=s, P=Pc, T=np.tile([1.0, 0.0, 0.0], (len(s), 1)), c=Pc.copy(),
                        per=2 * np.pi * r, r=r)
        assert abs(root_arc_length(prof, q, JointParams().limb) - (-0.05)) < 2e-3


def test_crotch_height_is_the_lowest_point_between_the_legs_on_the_mid_plane():
    """Two capsule legs under a capsule trunk, the trunk label stopping 3 cm above the
    fork: the crotch is found on the mid-plane cut at the fork, not at the label."""
    from plumber_shapes import _union
    from shapes import capsule_sdf, sdf_mesh

    from core.joints import JointParams
    from core.joints.roots import crotch_height

    sdf = _union(capsule_sdf((0, 0.95, 0), (0, 1.4, 0), 0.16),
                 capsule_sdf((0.09, 0.95, 0), (0.09, 0.3, 0), 0.07),
                 capsule_sdf((-0.09, 0.95, 0), (-0.09, 0.3, 0), 0.07))
    V, F = sdf_mesh(sdf, (-0.3, 0.15, -0.25), (0.3, 1.65, 0.25), 0.012)
    # the fork of two capsules of radius 0.07 at x = +-0.09 under the trunk
    fork = V[(np.abs(V[:, 0]) < 0.01) & (np.abs(V[:, 2]) < 0.02)]
    fork_y = fork[:, 1][fork[:, 1] < 1.0].min() if len(fork) else None
    masks = {"trunk": V[:, 1] > (fork_y if fork_y is not None else 0.9) + 0.03}
    y, how = crotch_height(V, F, masks, 0.0, JointParams().hip)
    assert how == "midplane"
    assert fork_y is not None and abs(y - fork_y) < 0.006


def test_spine_extrema_are_found_in_their_anatomical_ranges():
    """A synthetic back profile (hips at 1.0 m, neck at 1.5 m): buttocks bulge at
    0.95, lordosis at 1.12, a flat kyphosis plateau 1.30-1.40 and a neck leaning far
    forward above it.  The extrema come out where they are built; the plateau's
    height is its middle."""
    from core.joints import JointParams
    from core.joints.spine import spine_extrema
    from core.joints.types import SpineProfile

    y = np.linspace(0.85, 1.6, 301)
    z = (-0.02 * np.exp(-((y - 0.95) / 0.04) ** 2)          # buttocks (posterior)
         + 0.015 * np.exp(-((y - 1.12) / 0.05) ** 2)        # lordosis (anterior)
         - 0.02 * ((y > 1.30) & (y < 1.40))                 # flat upper back
         - 0.02 * np.clip(1 - np.minimum(np.abs(y - 1.30), np.abs(y - 1.40)) / 0.03, 0, 1) * ((y <= 1.30) | (y >= 1.40))
         + 0.3 * np.clip(y - 1.45, 0, None))                # neck leaning forward
    spine = SpineProfile(y=y, z=z, kappa=np.zeros_like(y), x0=0.0, half_w=0.15, basin_y=0.0, lumbar_y=0.0,
                         dorsal_y=0.0, shoulder_y=1.5, top_y=1.5, bottom_y=0.85, confidence=1.0)
    yb, yl, yd = spine_extrema(spine, 1.0, 1.5, JointParams().spine)
    assert abs(yb - 0.95) < 0.01
    assert abs(yl - 1.12) < 0.01
    assert abs(yd - 1.35) < 0.015


def test_horizontal_cut_of_a_tilted_tube_is_centred_on_its_axis():
    """A thigh-like cylinder tilted 25 degrees (a walking leg): the horizontal cut's
    centre lies on the cylinder axis at that height, to a few millimetres, and the
    faces on the other side of the mid-plane are left out."""
    from shapes import cylinder

    from core.joints.roots import horizontal_centres

    V, F = cylinder(rho=0.08, length=0.6, n_around=48)
    V = V - V.mean(0)
    t = np.radians(25.0)
    R = np.array([[1, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]])
    V = (V[:, [0, 2, 1]]) @ R.T + np.array([0.12, 0.6, 0.0])   # axis along y, tilted in y-z
    axis_dir = R @ np.array([0.0, 1.0, 0.0])
    mirror = V * np.array([-1.0, 1.0, 1.0])                     # the other leg
    VV = np.vstack([V, mirror])
    FF = np.vstack([F, F[:, ::-1] + len(V)])
    ys = np.array([0.55, 0.6, 0.65])
    C = horizontal_centres(VV, FF, np.ones(len(VV), bool), np.array([0.12, 0.6, 0.0]), ys, 0.0, 0.2)
    assert len(C) == 3
    for c, y in zip(C, ys):
        s = (y - 0.6) / axis_dir[1]
        on_axis = np.array([0.12, 0.6, 0.0]) + s * axis_dir
        assert np.linalg.norm(c - on_axis) < 0.004


def test_ball_of_foot_is_the_widest_place_of_an_ellipsoid_foot_on_any_triangulation():
    """An ellipsoid foot (ankle at the origin, pointing +Z): the ball of the foot is the
    centre of its widest section, at the ellipsoid's centre, to a few millimetres on an
    icosphere mesh and on a marching-tetrahedra mesh of the same shape (the widest
    section is a flat maximum: its place is the weighted mean of the near-widest run)."""
    from shapes import icosphere, sdf_mesh

    from core.joints import JointParams
    from core.joints.head_tips import ball_of_foot

    axes, centre = np.array([0.045, 0.025, 0.09]), np.array([0.0, 0.03, 0.13])
    Vi, Fi = icosphere(4)
    meshes = [(Vi * axes + centre, Fi)]
    meshes.append(sdf_mesh(lambda X: np.linalg.norm((X - centre) / axes, axis=1) - 1.0,
                           centre - axes - 0.01, centre + axes + 0.01, 0.005))
    an, d, L = np.zeros(3), np.array([0.0, 0.0, 1.0]), 0.22
    got = []
    for V, F in meshes:
        q = ball_of_foot(V, F, np.ones(len(V), bool), an, d, L, JointParams().tips)
        assert q is not None
        assert abs(q[2] - centre[2]) < 0.004, q
        assert np.abs(q[:2] - centre[:2]).max() < 0.0015, q
        got.append(q)
    assert np.linalg.norm(got[0] - got[1]) < 0.004


def test_crown_is_the_top_of_a_flat_dome_on_any_triangulation():
    """A flattened head dome (an ellipsoid, 9 cm across, 11 cm high, its top 1.2 cm off
    the vertical axis of the vertices' centroid): on an icosphere mesh and on a
    marching-tetrahedra mesh of the same shape the crown lies within 2 mm of the true
    top, though the highest vertices of the two meshes are farther apart."""
    from shapes import icosphere, sdf_mesh

    from core.joints import JointParams
    from core.joints.head_tips import skull_tip

    axes, centre = np.array([0.09, 0.11, 0.10]), np.array([0.012, 1.60, -0.004])
    top = centre + np.array([0.0, axes[1], 0.0])
    Vi, _ = icosphere(3)
    Vs, _ = sdf_mesh(lambda X: np.linalg.norm((X - centre) / axes, axis=1) - 1.0,
                     centre - axes - 0.01, centre + axes + 0.01, 0.012)
    raw, got = [], []
    for V in (Vi * axes + centre, Vs):
        H = V[V[:, 1] > centre[1] - 0.05]
        raw.append(H[np.argmax(H[:, 1])])
        q, how = skull_tip(H, JointParams().tips)
        assert how == "mesh"
        assert np.linalg.norm(q - top) < 0.002, (q, top)
        got.append(q)
    assert np.linalg.norm(got[0] - got[1]) < 0.003
    assert np.linalg.norm(raw[0] - raw[1]) > np.linalg.norm(got[0] - got[1])


def test_open_top_of_the_head_is_a_hole_in_its_cap_only():
    """The "top of the head is open" warning needs a hole: a closed head sphere has
    none, one with the faces around its top removed has one, one missing its bottom
    (the neck cut) has none in the cap."""
    from shapes import icosphere

    from core.joints import JointParams
    from core.joints.head_tips import open_top

    p = JointParams().tips
    V, F = icosphere(3, 0.1)
    V = V[:, [0, 2, 1]] + [0.0, 1.6, 0.0]           # the icosphere's pole up (+Y)
    head = np.ones(len(V), bool)
    cy = V[F].mean(1)[:, 1]
    assert not open_top(V, F, head, p)
    assert open_top(V, F[cy < 1.69], head, p)
    assert not open_top(V, F[cy > 1.52], head, p)


def test_wrist_follows_the_widening_into_the_hand_continuously():
    """A forearm whose perimeter tapers into a shallow minimum, then widens steeply into
    the hand: as the minimum slides by 1 mm steps across one 5 mm station, the wrist
    follows it in steps of less than 2.5 mm (the lowest station alone jumps by a whole
    station), at ``wrist_before`` radii before the place where the section has widened
    by ``wrist_widening`` (to 2 mm)."""
    from core.joints import JointParams
    from core.joints.limbs import end_joint
    from core.joints.types import Profile

    p = JointParams().limb
    s = np.arange(0.0, 0.6, p.profile_step)
    r = np.full(len(s), 0.025)
    P = np.c_[np.zeros(len(s)), -s, np.zeros(len(s))]
    T = np.tile([0.0, -1.0, 0.0], (len(s), 1))
    got = []
    for m in np.arange(0.450, 0.4561, 0.001):
        per = 0.13 + np.where(s < m, 1.5, 30.0) * (s - m) ** 2
        prof = Profile(s=s, P=P, T=T, c=P.copy(), per=per, r=r)
        s_end, _, _, _, _ = end_joint(prof, "arm", 0.5, p)
        cross = m + np.sqrt((p.wrist_widening - 1.0) * 0.13 / 30.0)
        assert abs(s_end - (cross - p.wrist_before * 0.025)) < 0.002, (m, s_end)
        got.append(s_end)
    assert np.all(np.diff(got) >= -1e-9) and np.max(np.diff(got)) < 0.0025, np.diff(got)


def test_wrist_on_a_long_flat_forearm_minimum_stays_at_the_hand():
    """A forearm that stays within 0.5 % of its narrowest perimeter over 2 to 6 cm
    before the hand: the middle of that plateau moves by 2 cm as it lengthens, the
    wrist (from the widening into the hand) by under 2 mm; without the widening rule
    (``wrist_widening`` 0) it follows the plateau."""
    from dataclasses import replace

    from core.joints import JointParams
    from core.joints.limbs import end_joint
    from core.joints.types import Profile

    p = JointParams().limb
    s = np.arange(0.0, 0.6, p.profile_step)
    r = np.full(len(s), 0.025)
    P = np.c_[np.zeros(len(s)), -s, np.zeros(len(s))]
    T = np.tile([0.0, -1.0, 0.0], (len(s), 1))
    hand = 0.50
    out = {}
    for q in (p, replace(p, wrist_widening=0.0)):
        got = []
        for length in (0.02, 0.04, 0.06):
            a = hand - length
            per = np.where(s < a, 0.15 + 0.2 * (a - s), 0.15 + 0.0004 * np.sin(40 * s))
            per = np.where(s > hand, 0.15 + 1.5 * (s - hand), per)
            prof = Profile(s=s, P=P, T=T, c=P.copy(), per=per, r=r)
            got.append(end_joint(prof, "arm", hand, q)[0])
        out[q.wrist_widening] = np.ptp(got)
    assert out[p.wrist_widening] < 0.002 and out[0.0] > 0.01, out


def test_the_plausibility_check_passes_ground_truth_and_catches_broken_skeletons():
    """Ground-truth joints of every dev body pass the final check; a crown put on a
    hip, shoulders halfway down the trunk, a knee above its hip, or a thigh twice the
    other's length do not."""
    import glob

    from core.joints import implausible

    files = sorted(glob.glob(os.path.join(BODIES, "dev*.joints.json")))
    if not files:
        pytest.skip("ground-truth bodies not available")
    for f in files:
        J = json.load(open(f))
        if J.get("up", "+Y") != "+Y":
            continue
        s = {"m": 1.0, "cm": 0.01, "mm": 0.001}[J.get("units", "m")]
        P = {n: np.asarray(v, float) * s for n, v in J["joints"].items()}
        assert implausible(P, J["height_m"]) == [], f
        bad = dict(P, skull_tip=P["l_hip"])
        assert any("head" in m for m in implausible(bad, J["height_m"]))
        bad = dict(P, l_shoulder=P["l_hip"] + 0.4 * (P["l_shoulder"] - P["l_hip"]),
                   r_shoulder=P["r_hip"] + 0.4 * (P["r_shoulder"] - P["r_hip"]))
        assert any("shoulders" in m for m in implausible(bad, J["height_m"]))
        bad = dict(P, l_knee=P["l_hip"] + np.array([0.0, 0.05, 0.0]))
        assert any("l leg" in m for m in implausible(bad, J["height_m"]))
        bad = dict(P, r_knee=P["r_hip"] + 2.0 * (P["r_knee"] - P["r_hip"]))
        assert any("thighs" in m for m in implausible(bad, J["height_m"]))


@pytest.mark.skipif(not os.path.exists(os.path.join(BODIES, "manifest.json")), reason="no dev bodies")
def test_neck_base_moves_continuously_when_the_scan_is_saved_in_single_precision():
    """dev07 remade at 20K vertices, and the same mesh rounded to float32 (a scan saved
    in single precision): the proxies differ, but vt1 -- at the base of the neck axis,
    where the neck slices widen into the shoulders, interpolated between slices -- and
    the skull base stay within 5 mm (vt1 moved 1.2 cm by a whole slice), and within
    2 cm of the ground truth."""
    import trimesh

    from core import pipeline
    from core.mesh_io import load_mesh
    from core.prepare import cluster_decimate
    bid = "dev07_f_obese_armslow"
    V, F = load_mesh(os.path.join(BODIES, bid + ".ply"))
    V, F = trimesh.remesh.subdivide(V, F)
    V, F = cluster_decimate(np.asarray(V), np.asarray(F), 20000)
    truth = json.load(open(os.path.join(BODIES, bid + ".joints.json")))["joints"]
    got = []
    for W in (V, V.astype(np.float32).astype(np.float64)):
        r = pipeline.extract(W, F)
        got.append(dict(zip(r.skeleton.names, r.skeleton.positions)))
    for n in ("vt1", "skullbase"):
        assert np.linalg.norm(got[0][n] - got[1][n]) < 0.005, n
        assert np.linalg.norm(got[0][n] - np.asarray(truth[n])) < 0.02, n


def test_a_noise_level_dip_is_no_knee_candidate_but_still_an_elbow_candidate():
    """A straight limb profile with a 10 % narrowing at the true joint and a 0.5 % dip
    (what a triangulation makes) at the proportion prior: on a leg only the real
    narrowing is a candidate (the dip would win by its proportion); on an arm the
    shallow dip stays a candidate (elbow narrowings can be that shallow)."""
    from core.geometry import Polyline
    from core.joints import JointParams
    from core.joints.limbs import mid_pool
    from core.joints.tailor_cues import tailor_mid_candidates
    from core.joints.types import Limb, Profile

    p = JointParams()
    s = np.arange(0.0, 0.8, p.limb.profile_step)
    r = np.full(len(s), 0.05)
    P = np.c_[np.zeros(len(s)), -s, np.zeros(len(s))]
    T = np.tile([0.0, -1.0, 0.0], (len(s), 1))
    per = 0.32 - 0.05 * s - 0.032 * np.exp(-((s - 0.33) / 0.03) ** 2) - 0.0016 * np.exp(-((s - 0.41) / 0.01) ** 2)
    prof = Profile(s=s, P=P, T=T, c=P.copy(), per=per, r=r)
    limb = Limb(name="l_leg", side="l", kind="leg", axis=Polyline(P), radius=0.05,
                 candidates=np.zeros((0, 4)), cand_pos=np.zeros((0, 3)))
    i_end = len(s) - 4
    narrow = {}
    for kind in ("leg", "arm"):
        tmid, _ = tailor_mid_candidates(limb, prof, 0.0, float(s[i_end]), 8, p.tailor, p.limb.mid_margin)
        pool = mid_pool(prof, kind, 0.0, float(s[i_end]), i_end, tmid, p.limb, p.integrity)
        narrow[kind] = sorted(c.s for c in pool if c.cue == "narrowing")
    off = p.limb.knee_offset * 0.05
    assert len(narrow["leg"]) == 1 and abs(narrow["leg"][0] - (0.33 - off)) < 0.011, narrow
    assert any(abs(x - (0.41 - p.limb.elbow_offset * 0.05)) < 0.011 for x in narrow["arm"]), narrow


def test_front_offset_is_perpendicular_to_the_limb_and_fades_when_it_points_forwards():
    """The knee/elbow hinge offset: k section radii towards +z, perpendicular to the limb
    tangent; none for k = 0; a limb pointing straight forwards has no front side."""
    from core.joints.limbs import front_offset
    from core.joints.types import Profile

    s = np.linspace(0.0, 0.4, 41)
    r = np.full(len(s), 0.05)
    P = np.c_[np.zeros(len(s)), -s, np.zeros(len(s))]
    down = Profile(s=s, P=P, T=np.tile([0.0, -1.0, 0.0], (len(s), 1)), c=P.copy(), per=2 * np.pi * r, r=r)
    assert np.allclose(front_offset(down, 0.2, 0.1), [0.0, 0.0, 0.005])
    assert np.allclose(front_offset(down, 0.2, -0.2), [0.0, 0.0, -0.01])
    assert np.allclose(front_offset(down, 0.2, 0.0), 0.0)
    d = np.array([0.0, -1.0, 1.0]) / np.sqrt(2.0)       # 45 deg forwards
    tilted = Profile(s=s, P=P, T=np.tile(d, (len(s), 1)), c=P.copy(), per=2 * np.pi * r, r=r)
    off = front_offset(tilted, 0.2, 0.1)
    assert abs(off @ d) < 1e-12 and np.linalg.norm(off) == pytest.approx(0.005 / np.sqrt(2.0))
    fwd = Profile(s=s, P=P, T=np.tile([0.0, 0.0, 1.0], (len(s), 1)), c=P.copy(), per=2 * np.pi * r, r=r)
    assert np.allclose(front_offset(fwd, 0.2, 0.1), 0.0)
    # the ankle's medial offset: towards the mid-plane (-x for the left leg)
    assert np.allclose(front_offset(down, 0.2, 0.1, (-1.0, 0.0, 0.0)), [-0.005, 0.0, 0.0])


def test_prominent_peaks_match_scipy_find_peaks():
    """The narrowings' peak finder (written out to keep scipy.signal out of start-up) gives
    scipy.signal.find_peaks's indices on profiles with noise, plateaus, ties and edges."""
    import warnings

    from scipy.signal import find_peaks

    from core.joints.limbs import prominent_peaks

    rng = np.random.default_rng(7)
    n_peaks = 0
    for t in range(3000):
        n = int(rng.integers(1, 200))
        if t % 3 == 0:
            x = rng.integers(0, 5, n).astype(np.float64)  # plateaus and ties everywhere
        elif t % 3 == 1:
            x = np.round(np.cumsum(rng.normal(size=n)), 1)
        else:
            x = -np.abs(np.sin(np.linspace(0, rng.uniform(1, 20), n))) + rng.normal(0, 0.01, n)
        wlen, prom = int(rng.integers(2, 50)), float(rng.uniform(0, 2))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # (scipy warns of peaks of prominence 0)
            want = find_peaks(x, prominence=prom, wlen=wlen, distance=2)[0].tolist()
        got = prominent_peaks(x, prom, wlen, 2)
        assert got == want, (t, x.tolist(), wlen, prom)
        n_peaks += len(got)
    assert n_peaks > 3000  # (the cases hold peaks)


def test_region_functions_leave_their_callers_dicts_and_lists_unchanged(monkeypatch):
    """Issue 25's invariant 3, checked on a real extraction: every function of the joint
    regions is wrapped so that each dict or list it is given is pickled before and after
    the call; none may differ (the regions return what they found instead)."""
    import inspect
    import pickle
    import sys

    from core import mesh_io, pipeline
    import core.joints as J

    regions = [m for name, m in sorted(sys.modules.items())
               if name.startswith("core.joints.") and name.split(".")[-1] not in ("types", "params", "limb_params")]
    assert len(regions) >= 7
    calls, changed = {}, []

    def wrap(fn, name):
        def wrapper(*args, **kwargs):
            given = [a for a in list(args) + list(kwargs.values()) if isinstance(a, (dict, list))]
            before = [pickle.dumps(a, protocol=4) for a in given]
            out = fn(*args, **kwargs)
            calls[name] = calls.get(name, 0) + 1
            if [pickle.dumps(a, protocol=4) for a in given] != before:
                changed.append(name)
            return out
        return wrapper

    for mod in regions:
        for name, fn in list(vars(mod).items()):
            if inspect.isfunction(fn) and fn.__module__ == mod.__name__:
                w = wrap(fn, f"{mod.__name__}.{name}")
                for holder in regions + [J]:
                    if vars(holder).get(name) is fn:
                        monkeypatch.setattr(holder, name, w)
    V, F = mesh_io.load_mesh(os.path.join(os.path.dirname(os.path.dirname(__file__)), "samples", "sample_body.ply"))
    r = pipeline.extract(V, F)
    assert r.skeleton is not None
    assert len(calls) >= 20, sorted(calls)      # (the wrappers are where the regions call them)
    assert not changed, f"region functions that changed a dict or list they were given: {sorted(set(changed))}"
