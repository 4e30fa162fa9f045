"""Limb region: the integrity check of the knee/elbow choice (section 4.2).

Both sides are chosen together (segment-length symmetry), near-ties share the joint,
and both knees (elbows) end at one segment proportion.
"""
import numpy as np

from .types import _Cand


def _mirror(c, own, other):
    """The candidate ``c`` of the other side carried over by its segment proportion:
    ``own`` and ``other`` are the (root_s, end_s) of this and the other limb."""
    (r0, e0), (r1, e1) = own, other
    f = (c.s - r1) / max(e1 - r1, 1e-6)
    return _Cand(s=float(r0 + f * (e0 - r0)), cue="mirror", strength=0.0, agree=0.0,
                 cost=float(c.ratio_term), ratio_term=float(c.ratio_term))


def _mid_pairs(pools, lens, p):
    """Every left/right knee (elbow) pair the integrity check weighs (section 4.2):
    ``[(cost, left candidate, right candidate)]``.  The cost is each side's own cost
    plus the left/right mismatch of the segment lengths (upper and lower; lengths match
    even when a pose is asymmetric).  A side may instead take the other side's
    candidate mirrored by its segment proportion (``mirror_cost`` added) when all its
    own narrowing, bend and Tailor candidates are clearly implausible
    (``mirror_min_ratio_term``).  ``pools``: side -> list of candidates; ``lens``: side
    -> (root_s, s_end)."""
    L, R = pools["l"], pools["r"]
    pairs = []
    (rl, el), (rr, er) = lens["l"], lens["r"]
    for a in L:
        for b in R:
            ul, ll, ur, lr_ = a.s - rl, el - a.s, b.s - rr, er - b.s
            mis = abs(ul - ur) / max(0.5 * (ul + ur), 1e-6) + abs(ll - lr_) / max(0.5 * (ll + lr_), 1e-6)
            pairs.append((a.cost + b.cost + p.symmetry_weight * mis / p.symmetry_tolerance, a, b))

    def needs_mirror(pool):
        # only a side all of whose own primary cues (narrowing, bend, Tailor) are clearly
        # implausible: a borderline candidate of its own is kept (real ratios vary)
        return not any(c.cue != "bulge" and c.ratio_term <= p.mirror_min_ratio_term for c in pool)

    for src, dst in (("l", "r"), ("r", "l")):  # dst takes src's candidate by proportion
        if not needs_mirror(pools[dst]):
            continue
        for a in pools[src]:
            m = _mirror(a, lens[dst], lens[src])
            c = a.cost + m.cost + p.mirror_cost
            pairs.append((c, a, m) if src == "l" else (c, m, a))
    return pairs


def _choose_mids(pools, lens, p, pairs=None):
    """Integrity check of the knee/elbow choice (section 4.2) over both sides at once:
    the pair of :func:`_mid_pairs` (given as ``pairs``, or built) of least cost.
    Returns side -> (candidate, chosen-by-symmetry flag)."""
    L, R = pools["l"], pools["r"]
    if pairs is None:
        pairs = _mid_pairs(pools, lens, p)
    if not pairs:
        return {"l": (None, False), "r": (None, False)}
    _, a, b = min(pairs, key=lambda x: x[0])
    la = min(L, key=lambda c: c.cost) if L else None
    lb = min(R, key=lambda c: c.cost) if R else None
    return {"l": (a, a is not la), "r": (b, b is not lb)}


def _cue_merged(c, pool, p):
    """Arc length of the knee/elbow candidate ``c`` merged with the candidates of its
    ``pool`` within ``cue_merge_radius``: cues that agree that closely are one
    observation of the joint, placed at their cost-weighted mean (a choice between two
    agreeing cues a centimetre or two apart flipped with the scan noise).  A mirrored
    candidate keeps its own place."""
    if c.cue == "mirror":
        return c.s
    near = [q for q in pool if abs(q.s - c.s) <= p.cue_merge_radius]
    wq = np.exp(-(np.array([q.cost for q in near]) - c.cost) / p.cue_merge_temperature)
    wq = wq * np.array([p.tailor_place_weight if q.cue == "tailor" else 1.0 for q in near])
    if not np.sum(wq) > 0:  # (Tailor clusters alone with tailor_place_weight 0)
        return c.s
    return float(np.sum(wq * np.array([q.s for q in near])) / np.sum(wq))


def _pair_mean(pairs, side, position, temperature):
    """Softmin-weighted mean, over the candidate pairs ``[(cost, left, right)]``, of the
    ``position(candidate)`` of one side (0 left, 1 right): pairs within a few
    ``temperature`` of the least cost share the joint, so that two pairs of nearly
    equal cost a few centimetres apart give a place between them rather than a choice
    that jumps from one to the other with the triangulation."""
    c = np.array([x[0] for x in pairs], dtype=np.float64)
    w = np.exp(-(c - c.min()) / temperature)
    x = np.array([position(q[1 + side]) for q in pairs], dtype=np.float64)
    return float(np.sum(w * x) / np.sum(w))


def _pool_proportions(placed, lens, p):
    """Both knees (elbows) at one segment proportion (``symmetric_pool_temperature``):
    ``placed``: side -> (s_mid, confidence, source, corrections, candidate), changed in
    place, each side weighed by its chosen candidate's cost; ``lens``: side -> (root_s,
    s_end).  Sides placed by the proportion alone or by mirroring are left as they are."""
    T = p.symmetric_pool_temperature
    if T <= 0 or any(placed[s][4] is None or placed[s][4].cue == "mirror" for s in "lr"):
        return
    f, w = {}, {}
    for s in "lr":
        s_mid, c = placed[s][0], placed[s][4]
        r0, e0 = lens[s]
        f[s] = (s_mid - r0) / max(e0 - r0, 1e-9)
        w[s] = c.cost
    lo = min(w.values())
    wt = {s: float(np.exp(-(w[s] - lo) / T)) for s in "lr"}
    fm = (wt["l"] * f["l"] + wt["r"] * f["r"]) / (wt["l"] + wt["r"])
    for s in "lr":
        r0, e0 = lens[s]
        s_mid, conf, src, corr, c = placed[s]
        s_new = float(r0 + fm * (e0 - r0))
        if abs(s_new - s_mid) > 0.01:
            corr = list(corr) + [f"integrity (symmetry): moved {100 * (s_new - s_mid):+.1f} cm along the limb to "
                                 f"the segment proportion shared with the other side"]
        placed[s] = (s_new, conf, src, corr, c)
