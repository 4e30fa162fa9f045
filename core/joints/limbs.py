"""Limb region: section profiles, end joints and knee/elbow candidates (section 4.2).

The centre line of a limb chain (iso-line barycentres of the geodesic distance from
the trunk junction), its planar sections, the wrist/ankle from the profile, and the
geometric knee/elbow cues (narrowings, bony prominences, bends) with their costs.
"""
from dataclasses import replace

import numpy as np

from ..errors import SkelexError
from ..geometry import face_edges, geodesic_distance, iso_centres, plane_sections, running_mean, soft_extremum
from .types import Cand, Profile


def limb_profile(V, F, edges, masks, limb, distal, p):
    """Centre line (iso-line barycentres of the geodesic distance from the trunk
    junction) and planar cross-sections of a limb chain (limb + hand/foot); ``edges
    (e, 2)``: the unique edges of ``F`` (:func:`core.mesh.edge_topology`)."""
    from scipy.spatial import cKDTree

    chain = masks[limb] | masks[distal]
    E = face_edges(F)
    sources = np.unique(E[chain[E[:, 0]] & masks["trunk"][E[:, 1]], 0])
    if sources.size == 0:
        # no shared edge with the trunk (gap in the annotation): the chain vertices nearest the trunk
        d, _ = cKDTree(V[masks["trunk"]]).query(V[chain])
        sources = np.flatnonzero(chain)[d <= np.percentile(d, p.profile_source_percentile)]
    dist = geodesic_distance(V, edges, chain, sources)
    if not np.isfinite(dist).sum() > p.profile_min_reached:
        raise SkelexError(f"joints: the {limb.replace('_', ' ')} is not a connected surface; "
                          f"its joints cannot be located.")
    step = p.profile_step
    # iso-lines every half step: the centre line through their barycentres is then
    # smoothed and resampled every step
    C, L = iso_centres(V, F, dist, p.iso_step_fraction * step)
    if len(C) < p.profile_min_iso:
        raise SkelexError(f"joints: the {limb.replace('_', ' ')} is too short to be profiled.")
    C = running_mean(C, p.centre_line_smooth)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(C, axis=0), axis=1))]
    ss = np.arange(0.0, s[-1], step)
    P = np.stack([np.interp(ss, s, C[:, j]) for j in range(3)], 1)
    Lr = np.interp(ss, s, L)
    T = np.gradient(running_mean(P, p.tangent_smooth), axis=0)
    T /= np.maximum(np.linalg.norm(T, axis=1), 1e-12)[:, None]
    reach = p.section_reach * Lr / (2 * np.pi) + p.section_reach_margin
    c, per, r = plane_sections(V, F, chain[F].any(1), P, T, reach)
    per = _fill_zero(per)
    r = _fill_zero(r)
    k = p.perimeter_smooth
    per_s = np.convolve(np.r_[per[:1], per, per[-1:]], np.ones(k) / k, "valid")
    return Profile(s=ss, P=P, T=T, c=c, per=per_s, r=r)


def root_arc_length(prof, q, p):
    """Arc length ``(float)`` of the limb's root joint ``q (3,)`` (hip, shoulder), which
    lies off the limb, before the start of its centre line: its projection on the
    straight line fitted to the centre line ``root_line`` metres from its start (the
    start itself curves into the armpit / crotch junction and moves the projection
    between triangulations)."""
    s0 = float(prof.s[0])
    m = (prof.s >= s0 + p.root_line_skip) & (prof.s <= s0 + p.root_line_skip + p.root_line)
    if m.sum() < p.root_line_min_stations:
        m = prof.s <= s0 + p.root_line
    P, S = prof.P[m], prof.s[m]
    c = P.mean(axis=0)
    d = np.linalg.svd(P - c)[2][0]
    if (P[-1] - P[0]) @ d < 0:
        d = -d
    return float(S.mean() + (np.asarray(q, dtype=np.float64) - c) @ d)


def _fill_zero(x):
    ok = x > 0
    if not ok.any():
        return x
    i = np.arange(len(x))
    return np.interp(i, i[ok], x[ok])


def _turn_index(prof, i0, max_turn_deg):
    """First station after ``i0`` where the centre line has turned more than
    ``max_turn_deg`` from its direction at ``i0`` (the leg axis meeting the foot)."""
    t0 = prof.T[max(i0 - 4, 0):i0 + 5].mean(0)
    t0 /= np.linalg.norm(t0)
    cosang = prof.T[i0:] @ t0
    hit = np.flatnonzero(cosang < np.cos(np.radians(max_turn_deg)))
    return i0 + int(hit[0]) if hit.size else len(prof.s) - 1


def _local_minima(x, lo, hi, half):
    """Indices of local minima of ``x`` in ``[lo, hi)`` (minimum over +-half stations)."""
    out = []
    for i in range(max(lo, 0), min(hi, len(x))):
        a, b = max(0, i - half), min(len(x), i + half + 1)
        if x[i] <= x[a:b].min() and x[i] > 0:
            out.append(i)
    # merge plateaus: keep the first of adjacent minima
    merged = []
    for i in out:
        if merged and i - merged[-1] <= 2:
            continue
        merged.append(i)
    return merged


def _bends(prof, idx, half):
    """Turn angles ``(k,)`` (degrees) of the centre line over +-``half`` stations
    around each station of ``idx (k,)`` (0 where a side is degenerate)."""
    idx = np.asarray(idx, dtype=np.int64)
    a = np.maximum(0, idx - half)
    b = np.minimum(len(prof.s) - 1, idx + half)
    ta = prof.P[idx] - prof.P[a]
    tb = prof.P[b] - prof.P[idx]
    na, nb = np.sqrt((ta * ta).sum(1)), np.sqrt((tb * tb).sum(1))
    ok = (na >= 1e-9) & (nb >= 1e-9)
    c = (ta * tb).sum(1) / np.where(ok, na * nb, 1.0)
    return np.where(ok, np.degrees(np.arccos(np.clip(c, -1, 1))), 0.0)


def boundary_arc_length(V, masks, prof, limb, distal, p):
    """Arc length of the annotated limb/hand (limb/foot) boundary on the profile."""
    from scipy.spatial import cKDTree

    A, B = V[masks[distal]], V[masks[limb]]
    if len(A) == 0 or len(B) == 0:
        return None
    d, _ = cKDTree(B).query(A)
    q = A[d <= np.percentile(d, p.boundary_percentile)].mean(0)
    return float(prof.s[np.argmin(np.linalg.norm(prof.P - q, axis=1))])


def end_joint(prof, kind, s_bound, p):
    """End joint (wrist/ankle) of one limb from its section profile (section 4.2 cues:
    the narrowing before the hand; the leg axis turning into the foot).

    Returns ``(s_end, confidence, source, i_min, notes)``: arc length of the joint, and
    the station of the narrowest section before the hand / foot.
    """
    s, per, r = prof.s, prof.per, prof.r
    n = len(s)
    S = float(s[-1])
    notes = []
    if kind == "leg":
        steep = np.flatnonzero(np.abs(prof.T[:, 1]) > np.sin(np.radians(p.foot_turn_deg)))
        i_turn = int(steep[-1]) if steep.size else n - 1
        # a lifted or pointed foot never becomes horizontal: the turn relative to the
        # shank direction (measured above the annotated foot boundary) counts too
        if s_bound is not None and p.boundary_min_fraction * S < s_bound < S:
            rb0 = float(r[prof.index(s_bound)])
            i0 = prof.index(s_bound - p.shank_probe * rb0)
            i_rel = _turn_index(prof, i0, p.foot_turn_rel_deg)
            if i_rel < i_turn:
                i_turn = i_rel
        hi = i_turn + 1
        rb = float(r[min(i_turn, n - 1)])
        lo = prof.index(s[min(i_turn, n - 1)] - p.end_window * rb)
        if s_bound is not None and not (s[lo] <= s_bound <= s[i_turn] + rb):
            notes.append("ankle: the annotated foot boundary is far from the foot turn; the turn was used")
    else:
        if s_bound is not None and p.boundary_min_fraction * S < s_bound < S:
            ib = prof.index(s_bound)
            rb = float(r[ib])
            lo, hi = prof.index(s_bound - p.end_window * rb), prof.index(s_bound + p.end_after * rb) + 1
        else:
            lo, hi = prof.index(p.wrist_fallback_window[0] * S), prof.index(p.wrist_fallback_window[1] * S)
            notes.append("wrist: no usable hand boundary; searched the distal half of the arm")
    lo = max(lo, 1)
    hi = max(hi, lo + 2)
    i_min = lo + int(np.argmin(per[lo:hi]))
    r_min = float(r[i_min])
    if kind == "leg":
        # the ankle: the axis leaves the narrowest shank section and the section
        # widens into the heel and instep
        k = _first_widened(per, i_min, p.ankle_widening)
        i_end = i_min if k is None else k
        i_end = min(i_end, max(i_turn, i_min))
        src = "narrowest shank section, then where it widens into the foot"
        return float(s[i_end]), p.ankle_confidence, src, i_min, notes
    if p.wrist_widening > 0:
        s_w = _widening(s, per, i_min, p.wrist_widening)
        if s_w is not None:
            return s_w - p.wrist_before * r_min, p.wrist_confidence, \
                "narrowest forearm section, then where it widens into the hand", i_min, notes
    s_min = float(s[i_min])
    if p.wrist_min_tol > 0:
        s_min = soft_extremum(s, per / per[i_min], i_min, -1, p.wrist_min_tol)
    return s_min + p.wrist_offset * r_min, p.wrist_confidence, "narrowest forearm section before the hand", \
        i_min, notes


def _first_widened(per, i_min, factor):
    """First station past ``i_min`` where the perimeter profile ``per (k,)`` reaches
    ``factor`` times its value at ``i_min``, or None when it never does."""
    k = np.flatnonzero((np.arange(len(per)) > i_min) & (per >= factor * per[i_min]))
    return int(k[0]) if k.size else None


def _widening(s, per, i_min, factor):
    """Arc length where the perimeter profile ``per (k,)`` at stations ``s (k,)`` first
    reaches ``factor`` times its value at station ``i_min``, past it (linear between
    the two stations around the crossing, :func:`_first_widened`), or None when it
    never does."""
    k = _first_widened(per, i_min, factor)
    if k is None:
        return None
    level = factor * per[i_min]
    f = (level - per[k - 1]) / max(float(per[k] - per[k - 1]), 1e-12)
    return float(s[k - 1] + np.clip(f, 0.0, 1.0) * (s[k] - s[k - 1]))


def narrowings(per, lo, hi, half, p, prominence=None):
    """Indices in ``[lo, hi)`` of the narrowings of the perimeter profile ``per (k,)``:
    its minima whose prominence within ``3 * half`` stations on each side is at least
    ``prominence`` (default ``narrowing_prominence``) of the median perimeter
    (as ``scipy.signal.find_peaks``: :func:`prominent_peaks`).  A
    narrowing on a tapering limb (the forearm below the elbow is thinner than the
    elbow) is not the minimum of its whole window, but it is prominent."""
    x = np.asarray(per, dtype=np.float64)
    ok = x > 0
    if ok.sum() < p.narrowing_min_stations:
        return []
    med = float(np.median(x[ok]))
    y = np.where(ok, x, x[ok].max())
    prom = p.narrowing_prominence if prominence is None else prominence
    pk = prominent_peaks(-y, prom * med, 2 * p.rim_window * half + 1, p.narrowing_min_separation)
    return [int(i) for i in pk if lo <= i < hi]


def prominent_peaks(x, min_prominence, wlen, distance):
    """Indices of the peaks of ``x (k,)`` whose prominence within a window of ``wlen``
    stations is at least ``min_prominence``, none closer than ``distance`` stations to a
    higher one: ``scipy.signal.find_peaks(x, prominence=min_prominence, wlen=wlen,
    distance=distance)[0]``, the same indices to the bit (its definitions of a peak, a
    plateau's middle, the window and the prominence), without importing scipy.signal
    (with scipy.stats, 0.2 s of every run's start-up).

    Parameters
    ----------
    x : (k,) float64
    min_prominence : float
    wlen : int
        At least 2 (the window is ``peak +- wlen // 2``).
    distance : int
        At least 1.

    Returns
    -------
    peaks : list of int
        Increasing.
    """
    v = np.asarray(x, dtype=np.float64).tolist()  # (Python floats: the same doubles, compared faster)
    n = len(v)
    peaks = []
    i = 1
    while i < n - 1:  # local maxima; a flat top counts once, at its middle (left one of two)
        if v[i - 1] < v[i]:
            j = i + 1
            while j < n - 1 and v[j] == v[i]:
                j += 1
            if v[j] < v[i]:
                peaks.append((i + j - 1) // 2)
                i = j
        i += 1
    keep = [True] * len(peaks)
    # the higher first (two peaks are at least 2 stations apart: ``distance <= 2`` keeps
    # all; beyond, peaks of equal height closer than it keep the later one, where scipy's
    # order among ties is unspecified)
    for j in sorted(range(len(peaks)), key=lambda q: v[peaks[q]])[::-1]:
        if not keep[j]:
            continue
        k = j - 1
        while k >= 0 and peaks[j] - peaks[k] < distance:
            keep[k] = False
            k -= 1
        k = j + 1
        while k < len(peaks) and peaks[k] - peaks[j] < distance:
            keep[k] = False
            k += 1
    half = int(wlen) // 2
    out = []
    for pk, ok in zip(peaks, keep):
        if not ok:
            continue
        top = v[pk]
        left = right = top
        i = pk
        while i >= max(pk - half, 0) and v[i] <= top:  # down the left side until a higher station
            left = min(left, v[i])
            i -= 1
        i = pk
        while i <= min(pk + half, n - 1) and v[i] <= top:
            right = min(right, v[i])
            i += 1
        if min_prominence <= top - max(left, right):
            out.append(pk)
    return out


def _geometric_mid_candidates(prof, root_s, s_end, i_min, p, prominence=None):
    """Knee/elbow candidates from the section profile: perimeter narrowings between
    the two bulges (joint centre shifted by a rule in section radii; ``prominence``:
    see :func:`narrowings`) and the bend of the limb centre line (bent poses)."""
    s, per, r = prof.s, prof.per, prof.r
    n = len(s)
    step = p.profile_step
    r_typ = float(np.median(r[prof.index(root_s):i_min + 1])) if i_min > prof.index(root_s) else float(r[i_min])
    half = max(int(round(p.min_half_width * r_typ / step)), p.min_window_stations)
    lo_m = prof.index(root_s + p.mid_margin * r_typ)
    hi_m = prof.index(s_end - p.mid_margin * r_typ)
    out = []
    for i in narrowings(per, lo_m, hi_m, half, p, prominence):
        a, b = max(0, i - p.rim_window * half), min(n, i + p.rim_window * half + 1)
        rim = min(per[a:i + 1].max(), per[i:b].max())
        prom = rim / per[i] - 1.0
        sc = extremum_centre(s, per, i, a, b, per[i] + p.narrowing_level * (rim - per[i]))
        out.append((i, sc, "narrowing", float(min(prom, p.narrowing_full_depth) / p.narrowing_full_depth)))
    # weak local maxima of the section (the bony elbow / knee prominence between the
    # two narrowings of a thin limb, where the muscles leave no narrowing)
    hb = max(int(round(p.bulge_half_width * r_typ / step)), p.min_window_stations)
    for i in _local_minima(-per + per.max() + 1.0, lo_m, hi_m, hb):
        a, b = max(0, i - p.bulge_rim_window * hb), min(n, i + p.bulge_rim_window * hb + 1)
        rise = per[i] / max(min(per[a:i + 1].min(), per[i:b].min()), 1e-9) - 1.0
        base = max(per[a:i + 1].min(), per[i:b].min())  # the higher side bounds the peak
        if rise > p.bulge_min_rise:
            sc = extremum_centre(s, -per, i, a, b, -per[i] + p.bulge_level * (per[i] - base))
            out.append((i, sc, "bulge", float(min(rise, p.bulge_full_rise) / p.bulge_full_rise)))
    bh = max(int(round(p.bend_half_width * r_typ / step)), p.min_window_stations)
    # the bend is measured only where its whole window lies on the limb tube (the
    # centre line is noisy inside the armpit / crotch junction), and must be a peak
    lo_b = prof.index(root_s + (p.bend_half_width + p.bend_root_margin) * r_typ)
    hi_b = prof.index(s_end - (p.bend_half_width + p.bend_end_margin) * r_typ)
    if hi_b > lo_b + 2:
        bends = _bends(prof, np.arange(lo_b, hi_b), bh)
        j = int(np.argmax(bends))
        if bends[j] >= p.bend_min_deg and 0 < j < len(bends) - 1:
            out.append((lo_b + j, float(s[lo_b + j]), "bend", 1.0))
    return out, r_typ


def extremum_centre(s, x, i, a, b, level):
    """Arc length ``(float)`` of the local minimum at station ``i`` of the profile
    ``x (k,)`` (stations at arc lengths ``s (k,)``), between the stations.

    With ``level > x[i]``: the centroid of its basin below ``level``, i.e. of the
    stations around ``i``, within ``[a, b)``, where ``x <= level``, weighted by
    ``level - x``.  A broad, shallow minimum moves its lowest station by centimetres
    under sub-millimetre changes of the mesh; the centroid of its basin moves
    continuously.  With ``level == x[i]``: the vertex of the parabola through the
    station and its two neighbours (within half a station of ``s[i]``)."""
    lo = i
    while lo > a and x[lo - 1] <= level:
        lo -= 1
    hi = i
    while hi < b - 1 and x[hi + 1] <= level:
        hi += 1
    w = level - np.asarray(x[lo:hi + 1], dtype=np.float64)
    if not w.sum() > 0:
        if 0 < i < len(x) - 1:  # parabola through the lowest station and its neighbours
            d2 = x[i - 1] - 2 * x[i] + x[i + 1]
            if d2 > 0:
                u = float(np.clip(0.5 * (x[i - 1] - x[i + 1]) / d2, -0.5, 0.5))
                return float(s[i] + u * (s[i + 1] - s[i]))
        return float(s[i])
    return float(np.dot(w, s[lo:hi + 1]) / w.sum())


def mid_pool(prof, kind, root_s, s_end, i_min, tailor_mids, p, ip):
    """All knee/elbow candidates of one limb (geometric cues and the Tailor clusters),
    each with its plausibility cost: the lower/upper ratio (``leg_ratio``,
    ``arm_ratio``), the strength of its own cue, and the agreement of an independent cue
    at the same place (a Tailor cluster on a narrowing is strong evidence).
    ``tailor_mids``: the limb's Tailor knee/elbow candidates
    (:func:`core.joints.tailor_cues.tailor_mid_candidates`), costed as copies.
    ``p``: LimbParams, ``ip``: IntegrityParams (the control-skeleton ratios)."""
    prom = p.knee_narrowing_prominence if kind == "leg" else p.narrowing_prominence
    geo, r_typ = _geometric_mid_candidates(prof, root_s, s_end, i_min, p, prom)
    off = p.knee_offset if kind == "leg" else p.elbow_offset
    pool = []
    for i, sc, cue, strength in geo:
        sq = sc if cue in ("bend", "bulge") else float(sc - off * prof.r[i])
        pool.append(Cand(s=sq, cue=cue, strength=strength))
    pool += [replace(c) for c in tailor_mids]  # (copies: costed here, the caller's left alone)
    ratio = ip.leg_ratio if kind == "leg" else ip.arm_ratio
    R = p.agree_radius * r_typ
    weight = {"narrowing": p.prominence_weight, "bend": p.prominence_weight, "tailor": p.tailor_weight,
              "bulge": p.bulge_weight}
    for c in pool:
        # evidence of the place: the candidate's own cue plus, per other independent
        # cue, the strongest candidate of that cue within agree_radius section radii
        others = {}
        for q in pool:
            if q.cue != c.cue and abs(q.s - c.s) < R:
                others[q.cue] = max(others.get(q.cue, 0.0), weight[q.cue] * q.strength * (1 - abs(q.s - c.s) / R))
        c.agree = float(sum(others.values()))
        up, low = c.s - root_s, s_end - c.s
        if up <= 0 or low <= 0:
            c.cost = np.inf
            continue
        c.ratio_term = abs(np.log((low / up) / ratio)) / ip.ratio_tolerance
        c.cost = c.ratio_term - weight[c.cue] * c.strength - p.agree_weight * c.agree
    # the bony prominences compete like the other cues, with their lower weight (a gate
    # letting them in only without other plausible cues flips with the triangulation)
    return [c for c in pool if np.isfinite(c.cost)]


def front_offset(prof, sq, k, direction=(0.0, 0.0, 1.0)):
    """Offset ``(3,)`` of ``k`` section radii towards ``direction`` (unit, canonical
    frame; default the body's front, +z), perpendicular to the limb at arc length
    ``sq``: the hinge of the knee and the elbow, the ankle between the malleoli, is not
    the centre of the limb's section.  Fades with the limb's own component along
    ``direction`` (a limb pointing forwards has no front side to offset to)."""
    if k == 0.0:
        return np.zeros(3)
    i = prof.index(sq)
    t = prof.T[i] / max(float(np.linalg.norm(prof.T[i])), 1e-12)
    d = np.asarray(direction, dtype=np.float64)
    f = d - (d @ t) * t
    r = prof.r[i] if prof.r[i] > 0 else float(np.median(prof.r[prof.r > 0])) if np.any(prof.r > 0) else 0.0
    return k * r * f


def ankle_offset(prof, s_end, side, p):
    """Offset ``(3,)`` of the ankle (talocrural) centre from the shank section centre at
    arc length ``s_end``: behind it (``ankle_front``) and medial of it (``ankle_medial``,
    towards the mid-plane; ``side`` 'l' or 'r')."""
    return front_offset(prof, s_end, p.ankle_front) + front_offset(
        prof, s_end, p.ankle_medial, (-1.0 if side == "l" else 1.0, 0.0, 0.0))
