"""Limb region: the integrity check of the knee/elbow choice (section 4.2).

Both sides are chosen together (segment-length symmetry), near-ties share the joint,
and both knees (elbows) end at one segment proportion.
"""
from dataclasses import replace

import numpy as np

from .types import Cand, Placed


def _mirror(c, own, other):
    """The candidate ``c`` of the other side carried over by its segment proportion:
    ``own`` and ``other`` are the (root_s, end_s) of this and the other limb."""
    (r0, e0), (r1, e1) = own, other
    f = (c.s - r1) / max(e1 - r1, 1e-6)
    return Cand(s=float(r0 + f * (e0 - r0)), cue="mirror", strength=0.0, agree=0.0,
                 cost=float(c.ratio_term), ratio_term=float(c.ratio_term))


def mid_pairs(pools, lens, p):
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


def choose_mids(pools, lens, p, pairs=None):
    """Integrity check of the knee/elbow choice (section 4.2) over both sides at once:
    the pair of :func:`mid_pairs` (given as ``pairs``, or built) of least cost.
    Returns side -> (candidate, chosen-by-symmetry flag)."""
    L, R = pools["l"], pools["r"]
    if pairs is None:
        pairs = mid_pairs(pools, lens, p)
    if not pairs:
        return {"l": (None, False), "r": (None, False)}
    _, a, b = min(pairs, key=lambda x: x[0])
    la = min(L, key=lambda c: c.cost) if L else None
    lb = min(R, key=lambda c: c.cost) if R else None
    return {"l": (a, a is not la), "r": (b, b is not lb)}


def cue_merged(c, pool, p):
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


def pair_mean(pairs, side, position, temperature):
    """Softmin-weighted mean, over the candidate pairs ``[(cost, left, right)]``, of the
    ``position(candidate)`` of one side (0 left, 1 right): pairs within a few
    ``temperature`` of the least cost share the joint, so that two pairs of nearly
    equal cost a few centimetres apart give a place between them rather than a choice
    that jumps from one to the other with the triangulation."""
    c = np.array([x[0] for x in pairs], dtype=np.float64)
    w = np.exp(-(c - c.min()) / temperature)
    x = np.array([position(q[1 + side]) for q in pairs], dtype=np.float64)
    return float(np.sum(w * x) / np.sum(w))


def pool_proportions(placed, lens, p):
    """Both knees (elbows) at one segment proportion (``symmetric_pool_temperature``):
    ``placed``: side -> :class:`Placed`, each side weighed by its chosen candidate's
    cost; ``lens``: side -> (root_s, s_end).  Returns the new side -> :class:`Placed`
    (a side moved by more than a centimetre has that correction added).  Sides placed
    by the proportion alone or by mirroring are left as they are."""
    T = p.symmetric_pool_temperature
    if T <= 0 or any(placed[s].cand is None or placed[s].cand.cue == "mirror" for s in "lr"):
        return dict(placed)
    f, w = {}, {}
    for s in "lr":
        r0, e0 = lens[s]
        f[s] = (placed[s].s - r0) / max(e0 - r0, 1e-9)
        w[s] = placed[s].cand.cost
    lo = min(w.values())
    wt = {s: float(np.exp(-(w[s] - lo) / T)) for s in "lr"}
    fm = (wt["l"] * f["l"] + wt["r"] * f["r"]) / (wt["l"] + wt["r"])
    out = {}
    for s in "lr":
        r0, e0 = lens[s]
        q = placed[s]
        s_new = float(r0 + fm * (e0 - r0))
        corr = q.corrections
        if abs(s_new - q.s) > p.pool_report_move:
            corr = corr + (f"integrity (symmetry): moved {100 * (s_new - q.s):+.1f} cm along the limb to "
                           f"the segment proportion shared with the other side",)
        out[s] = replace(q, s=s_new, corrections=corr)
    return out


#: The source of a knee/elbow per cue (for the reports).
CUE_SOURCES = {"narrowing": "narrowest section between the two bulges", "bend": "bend of the limb axis",
               "tailor": "Tailor Blend/Dip cluster (K-means, stable pair)",
               "bulge": "bony prominence between the narrowings",
               "mirror": "the other side's segment proportion (symmetry)"}


def _by_proportion(side, rejected, jn, ratio, p):
    """The knee/elbow of a side without an acceptable candidate: at the control-skeleton
    proportion ``ratio`` (lower/upper), flagged.  Returns ``(Placed, message)``."""
    s_mid = side.root_s + (side.s_end - side.root_s) / (1.0 + ratio)
    msg = f"{jn}: no section narrowing, bend or stable Tailor cluster; placed by the " \
          f"control-skeleton proportion"
    if rejected is not None:
        msg = (f"{jn}: integrity: the best candidate ({rejected.cue}) is "
               f"{rejected.ratio_term:.1f} tolerances off the control-skeleton proportion; "
               f"placed by the proportion")
    return Placed(s_mid, p.proportion_confidence, "control-skeleton proportion (no cue)", (msg,), None), msg


def _integrity_notes(c, by_sym, pool, jn, other, ratio_now, rt, p):
    """The corrections (messages) of a knee/elbow placed from candidate ``c``."""
    out = []
    if c.cue == "bulge" and not any(q.cue not in ("bulge", "mirror") and q.ratio_term <= p.plausible_ratio_term
                                    for q in pool):
        out.append(f"{jn}: integrity: no narrowing, bend or Tailor cluster with plausible "
                   f"proportions; the bony prominence between the narrowings was used")
    if c.cue == "mirror":
        out.append(f"{jn}: integrity (symmetry): no candidate of this side has plausible proportions; "
                   f"placed by the segment proportion of the {other} side")
    elif by_sym:
        out.append(f"{jn}: integrity (symmetry): the most plausible candidate alone was replaced by "
                   f"the {c.cue} candidate whose segment lengths match the {other} side")
    if rt > p.plausible_ratio_term:
        out.append(f"{jn}: lower/upper ratio {ratio_now:.2f} outside the control-skeleton range")
    return out


def _place_mid(s, side, c, by_sym, pairs, jn, p, agree_radius):
    """The knee/elbow of side ``s`` (``'l'``/``'r'``, a :class:`LimbSide`) from its
    chosen candidate ``c`` (None: none) and the candidate ``pairs`` of both sides.
    Returns ``(Placed, messages)``."""
    ratio = p.leg_ratio if side.kind == "leg" else p.arm_ratio
    rejected = None
    if c is not None and c.ratio_term > p.max_ratio_term:
        # integrity: a candidate this far off the control-skeleton proportion is
        # no knee/elbow (e.g. a bulge of the shin well below the knee)
        rejected, c = c, None
    if c is None:
        placed, msg = _by_proportion(side, rejected, jn, ratio, p)
        return placed, [msg]
    pool, prof, root_s, s_end = side.pool, side.profile, side.root_s, side.s_end
    if p.pair_temperature > 0:
        # near-ties between pairs (the narrowing above the elbow against the
        # bony prominence at it, centimetres apart) share the joint
        s_mid = pair_mean(pairs, 0 if s == "l" else 1, lambda q: cue_merged(q, pool, p), p.pair_temperature)
    else:
        s_mid = cue_merged(c, pool, p)
    cues = {c.cue} | {q.cue for q in pool if q.cue != c.cue
                      and abs(q.s - c.s) < agree_radius * prof.r[prof.index(c.s)]}
    src = CUE_SOURCES[c.cue]
    if len(cues) > 1:
        src += " + " + ", ".join(sorted(cues - {c.cue}))
    ratio_now = (s_end - s_mid) / max(s_mid - root_s, 1e-6)
    rt = abs(np.log(ratio_now / ratio)) / p.ratio_tolerance
    w0, w1, w2 = p.mid_confidence_weights
    conf = float(np.clip(np.exp(-rt) * (w0 + w1 * c.strength + w2 * c.agree), p.mid_confidence_floor, 1.0))
    msgs = _integrity_notes(c, by_sym, pool, jn, "right" if s == "l" else "left", ratio_now, rt, p)
    return Placed(s_mid, conf, src, tuple(msgs), c), msgs


def place_mids(sides, jn, seen, p, agree_radius):
    """Integrity check of one pair of limbs (section 4.2): the knees (elbows) of
    ``sides`` (side -> :class:`LimbSide`), chosen together, placed, then pooled to one
    segment proportion.  ``jn``: the joint's name ('knee', 'elbow'); ``seen``: the
    warnings so far (a correction already reported is not repeated); ``p``:
    IntegrityParams; ``agree_radius``: LimbParams.agree_radius.  Returns
    ``(side -> Placed, warnings)``."""
    pools = {s: sides[s].pool for s in "lr"}
    lens = {s: sides[s].lens for s in "lr"}
    pairs = mid_pairs(pools, lens, p)
    chosen = choose_mids(pools, lens, p, pairs)
    placed, warnings = {}, []
    for s in "lr":
        c, by_sym = chosen[s]
        placed[s], msgs = _place_mid(s, sides[s], c, by_sym, pairs, jn, p, agree_radius)
        warnings += [f"{sides[s].name}: {m}" for m in msgs]
    placed = pool_proportions(placed, lens, p)
    for s in "lr":
        for msg in placed[s].corrections:  # (the shared proportion's move is reported here)
            if not any(msg in w for w in tuple(seen) + tuple(warnings)):
                warnings.append(f"{sides[s].name}: {jn}: {msg}")
    return placed, warnings
