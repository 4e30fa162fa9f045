"""Part boundaries along each limb: limb/trunk junction, wrist, ankle, jaw line, neck base.

Each limb is profiled from its tip (iso-lines of the geodesic distance from it, see
:func:`core.geometry.geodesic_profile`); the neck and the ankle are refined on plane
slices (:func:`core.geometry.planar_profile`).  The functions return their findings and
the warnings they raised (a new list); none changes its caller's lists or dicts.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..geometry import geodesic_profile, planar_profile
from ..parts import PART_NAMES
from .profiles import extremity_level, junction_level, narrowing_then_widening, smooth

__all__ = ["LimbProfile", "limb_profile", "neck_planes", "ankle_plane", "limb_bands", "label_parts"]


class LimbProfile(NamedTuple):
    """One limb's section profile from its tip and its boundary levels.

    Attributes
    ----------
    dist : (n,) float
        Geodesic distance from the limb's tip.
    d_ext : float
        Extremity boundary level (wrist, ankle, jaw line).
    d_end : float
        Level where the limb meets the trunk.
    lev : (k,) float
        Profile levels.
    L : (k,) float
        Section (iso-line) length at each level.
    C : (k, 3) float
        Section barycentre at each level.
    """

    dist: np.ndarray
    d_ext: float
    d_end: float
    lev: np.ndarray
    L: np.ndarray
    C: np.ndarray


def limb_profile(V, F, dist, tubes, tmask, step, H, p, limb):
    """Profile one limb from its tip and find its boundaries.

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
    dist : (n,) float
        Geodesic distance from the limb's tip.
    tubes : list of Segment
        The Plumber tubes of this limb.
    tmask : (n,) bool
        Trunk vertices.
    step : float
        Profile level spacing (metres).
    H : float
        Stature (metres).
    p : AnnotateParams
    limb : str
        ``"arm"``, ``"leg"`` or ``"neck"``.

    Returns
    -------
    LimbProfile, list of str
        The profile and the warnings.
    """
    at_d = float(np.min(dist[tmask]))
    fin = dist[np.isfinite(dist)]
    d_max = min(at_d + p.profile_reach * H, float(fin.max()))
    lev, L, C = geodesic_profile(V, F, dist, step, d_max)
    Ls = smooth(L, p.smooth_levels)
    d_mid, d_tube_lo = _mid_limb(dist, tubes, at_d, p)
    i_mid = max(int(np.searchsorted(lev, d_mid)), 2)
    # limb end.  Limbs: the first place beyond mid-limb where the section grows faster
    # than ``junction_slope`` per unit of distance, measured over one limb radius (the
    # iso-line runs from the limb onto the trunk: armpit, crotch; :func:`junction_level`,
    # between the levels), ``junction_lag`` levels and the margin beyond it; a bent elbow
    # or a muscle widens the section slowly.  The neck: below a narrowing, the section
    # widens by ``merge_ratio`` at or beyond the trunk (the trapezius slope widens it
    # slowly into the shoulders); its boundaries are refined by planar slices later.
    warnings = []
    if limb == "neck":
        i_end = _neck_end_level(lev, Ls, i_mid, at_d, p)
        d_end = float(lev[i_end])
        i_ext = _jaw_level(Ls, i_end, p)
    else:
        d_junction = _trunk_junction(lev, Ls, i_mid, step, p, limb)
        if d_junction is None:
            warnings.append(f"{limb}: the limb/trunk junction was not seen in the section profile")
        d_end = float(lev[len(lev) - 1]) if d_junction is None else d_junction
        # wrist / ankle: the narrowest section after the widest section of the hand/foot,
        # before mid-limb: the level of the deepest narrowing below the widest section
        # before it (up to the main tube's start; :func:`extremity_level`)
        i_lo = max(int(np.searchsorted(lev, d_tube_lo)), 1)
        i_ext = extremity_level(Ls, i_lo, max(i_mid, i_lo + 1), p.extremity_min_drop)
    d_ext = float(lev[min(i_ext, len(lev) - 1)])
    if d_ext >= d_end:
        warnings.append(f"{limb}: the extremity boundary was found beyond the limb/trunk junction")
        d_ext = p.extremity_fallback * d_end
    return LimbProfile(dist, d_ext, d_end, lev, L, C), warnings


def _mid_limb(dist, tubes, at_d, p):
    """Mid-limb and the start of the limb's main tube (its longest), as distances from the
    tip: the main tube's median and ``tube_start_percentile`` distance, or the fractions
    ``no_tube_mid``, ``no_tube_start`` of the distance to the trunk ``at_d`` without a tube.
    Returns ``(d_mid, d_tube_lo)``."""
    if tubes:
        main = max(tubes, key=lambda t: t.length)  # the limb's main tube: mid-limb
        d = dist[main.vertices]
        return float(np.median(d)), float(np.percentile(d, p.tube_start_percentile))
    return p.no_tube_mid * at_d, p.no_tube_start * at_d


def _neck_end_level(lev, Ls, i_mid, at_d, p):
    """Level index where the neck ends: where the section, having narrowed below the head
    (the neck), widens again into the shoulders, on the trunk; a widening nearer the crown
    than the trunk (the face of a noisy scan, a hole's rim, the chin) is not the neck's
    end.  Without one the neck runs to the trunk (distance ``at_d``)."""
    i_a = min(max(int(np.searchsorted(lev, at_d)), i_mid), len(lev) - 1)
    i0 = i_mid
    while i0 < len(lev):
        i_w = narrowing_then_widening(Ls[i0:], p)
        if i_w is None:
            break
        if i0 + i_w >= i_a:
            return i0 + i_w - 1
        i0 += i_w
    return i_a


def _jaw_level(Ls, i_end, p):
    """Level index of the head/neck boundary: coming down from the head, the neck minimum
    lies between the head's widest section and the trunk (``i_end``); the head ends where
    the section has shrunk to ``neck_ratio`` times that minimum."""
    i_top = int(np.argmax(Ls[: max(i_end, 2)]))
    seg_ = Ls[i_top: i_end + 1]
    i_min = i_top + int(np.argmin(seg_)) if seg_.size else i_end
    return i_top + int(np.argmax(Ls[i_top: i_min + 1] <= p.neck_ratio * Ls[i_min]))


def _trunk_junction(lev, Ls, i_mid, step, p, limb):
    """Distance from the tip of an arm's or a leg's boundary with the trunk: the junction
    (:func:`junction_level`), ``junction_lag`` levels beyond, and the shoulder margin beyond
    or the crotch margin before it in limb radii; not rounded to a level.  None when the
    section never grows fast enough."""
    j = junction_level(lev, Ls, i_mid, step, p.junction_slope, p.junction_min_window)
    if j is None:
        return None
    lev_j, r_j = j
    margin = p.shoulder_margin if limb == "arm" else -p.crotch_margin
    return float(np.clip(lev_j + p.junction_lag * step + margin * r_j, lev[i_mid], lev[-1]))


def neck_planes(V, F, dist, d_end, lev_g, L_g, C_g, tip, step, p):
    """Head and neck by slices perpendicular to the neck axis (reconstructed).

    The neck is the narrowest slice between the head and the trunk; the head ends
    where the slice, coming down, has shrunk to near it (the jaw line); the neck
    ends where the slices widen into the shoulders.

    Returns
    -------
    cut, warnings
        ``cut`` is ``(inside, is_head, neck axis, head axis)`` (axes upwards) or None.
    """
    i_b = min(int(np.searchsorted(lev_g, d_end)), len(lev_g) - 1)
    base = C_g[i_b]
    if not np.all(np.isfinite(base)):
        return None, []
    u = tip - base
    reach = float(np.linalg.norm(u))
    if reach <= p.neck_min_reach * step:
        return None, []
    u = u / reach
    r_b = L_g[i_b] / (2 * np.pi)
    # the geodesic junction level is only a first guess (the iso-lines from the crown are
    # oblique at the chin): slice on well below it
    region = dist < d_end + p.neck_slice_below * r_b
    lev, L, C, h = planar_profile(V, F, region, base, u, -p.neck_slice_below * r_b, reach, step)
    Ls = smooth(L, p.slice_smooth)
    up = np.flatnonzero(lev >= -p.neck_search_below * r_b)
    if up.size < p.neck_min_slices:
        return None, []
    # the neck: the narrowest slice with a wider head above it and wider shoulders below
    suf = np.maximum.accumulate(Ls[::-1])[::-1]
    pre = np.maximum.accumulate(Ls)
    ok = (suf[up] >= p.neck_narrowing * Ls[up]) & (pre[up] >= p.neck_narrowing * Ls[up])
    if not ok.any():
        return None, []
    cand = up[ok]
    i_min = cand[int(np.argmin(Ls[cand]))]
    i_top = i_min + int(np.argmax(Ls[i_min:]))
    Lmin = Ls[i_min]
    if not Lmin > 0:
        return None, []
    # head/neck: going up from the narrowest slice, the last one below head_ratio * Lmin
    j = i_min
    while j + 1 <= i_top and Ls[j + 1] <= p.head_ratio * Lmin:
        j += 1
    h_head = float(lev[j])
    h_base, base_pt = _neck_base(lev, Ls, C, i_min, p)
    inside = region & (h >= h_base)
    is_head = h >= h_head
    mn = (lev >= h_base) & (lev <= h_head) & np.isfinite(C[:, 0])
    mh = (lev > h_head) & np.isfinite(C[:, 0])
    ax_n = C[mn]
    if base_pt is not None and len(ax_n):
        ax_n = np.vstack([base_pt[None], ax_n])
    warnings = []
    if len(ax_n) < 2:
        warnings.append("neck: too few neck slices; the neck axis is the straight line from the "
                        "neck base to the jaw line")
        ax_n = np.array([base + h_base * u, base + max(h_head, h_base + step) * u])
    return (inside, is_head, ax_n, C[mh]), warnings


def _neck_base(lev, Ls, C, i_min, p):
    """The neck/trunk boundary on the neck slices: going down from the narrowest slice
    ``i_min``, the first slice wider than ``neck_base_ratio`` times it, at most
    ``neck_base_radii`` neck radii below it, with the crossing interpolated between the two
    slices (the neck's base moves continuously with the shape, not by whole slices).

    Returns
    -------
    h_base : float
        Height of the boundary along the neck axis.
    base_pt : (3,) float or None
        The axis point there (None when a slice barycentre is undefined).
    """
    Lmin = Ls[i_min]
    r_n = Lmin / (2 * np.pi)
    h_cap = float(lev[i_min]) - p.neck_base_radii * r_n
    i = i_min
    thr = p.neck_base_ratio * Lmin
    while i - 1 >= 0 and Ls[i - 1] <= thr and lev[i - 1] >= h_cap:
        i -= 1
    h_base = float(lev[i])
    if not (i - 1 >= 0 and np.isfinite(C[i - 1]).all() and np.isfinite(C[i]).all()):
        return h_base, None
    # the crossing of the threshold between the two slices, interpolated (or the cap
    # itself when it lies between them)
    t_cap = float((lev[i] - h_cap) / (lev[i] - lev[i - 1]))
    t = min(float((thr - Ls[i]) / (Ls[i - 1] - Ls[i])), t_cap) if Ls[i - 1] > thr else t_cap
    t = min(max(t, 0.0), 1.0)
    return float(lev[i] - t * (lev[i] - lev[i - 1])), C[i] + t * (C[i - 1] - C[i])


def ankle_plane(V, F, dist, d_ext, d_end, lev_g, L_g, C_g, step, p):
    """Foot/leg boundary by slices perpendicular to the shin (reconstructed).

    The ankle joint lies where the slices, going down from the narrowest shin
    section, start to widen into the heel and instep (the leg axis turns into the
    horizontal foot).

    Returns
    -------
    cut, warnings
        ``cut`` is ``(inside, is_foot, leg axis, foot axis)`` or None.
    """
    i_a = min(int(np.searchsorted(lev_g, d_ext)), len(lev_g) - 1)
    c_a = C_g[i_a]
    r_a = L_g[i_a] / (2 * np.pi)
    if not (np.all(np.isfinite(c_a)) and r_a > 0):
        return None, []
    # shin direction: towards the section a few radii further up the leg
    i_u = min(int(np.searchsorted(lev_g, d_ext + p.ankle_shin_radii * r_a)), len(lev_g) - 1)
    u = C_g[i_u] - c_a
    nu = float(np.linalg.norm(u))
    if not nu > 0:
        return None, []
    u = u / nu
    region = dist < d_end
    lev, L, C, h = planar_profile(V, F, region, c_a, u, -p.ankle_slice_below * r_a, p.ankle_slice_above * r_a, step)
    Ls = smooth(L, p.slice_smooth)
    near = np.flatnonzero((lev >= -p.ankle_search_below * r_a) & (lev <= p.ankle_search_above * r_a))
    if near.size < p.ankle_min_slices:
        return None, []
    i0 = near[int(np.argmin(Ls[near]))]
    Lmin = Ls[i0]
    i = i0
    while i - 1 >= 0 and Ls[i - 1] <= p.ankle_ratio * Lmin:
        i -= 1
    if i == 0 or not Ls[i - 1] > p.ankle_ratio * Lmin:
        return None, ["leg: the slices never widen into a foot below the shin; the foot starts "
                      "at the narrowest section"]
    h_b = float(lev[i])
    hc = np.einsum("ij,j->i", C_g - c_a, u)
    ok = np.isfinite(hc)
    ml = ok & (lev_g < d_end) & (hc >= h_b)
    mf = ok & (lev_g < d_end) & (hc < h_b)
    return (region, h < h_b, C_g[ml][::-1], C_g[mf][::-1]), []


def limb_bands(V, F, pr, role, tip, step, p):
    """One limb's vertices and axes: the neck's and the leg's from plane slices
    (:func:`neck_planes`, :func:`ankle_plane`), else (and when those fail) the bands of the
    geodesic distance from the tip.

    Returns
    -------
    (inside, is_ext, limb axis, extremity axis), warnings
        ``inside`` and ``is_ext`` are ``(n,) bool`` (the limb with its extremity, the
        extremity); the axes run from the trunk outwards.
    """
    if role == "neck":
        cut, warnings = neck_planes(V, F, pr.dist, pr.d_end, pr.lev, pr.L, pr.C, tip, step, p)
    elif role == "leg":
        cut, warnings = ankle_plane(V, F, pr.dist, pr.d_ext, pr.d_end, pr.lev, pr.L, pr.C, step, p)
    else:
        cut, warnings = None, []
    if cut is None:
        m_ext = pr.lev < pr.d_ext
        m_limb = (pr.lev >= pr.d_ext) & (pr.lev < pr.d_end)
        # ordered from the trunk outwards (the profile runs from the tip inwards)
        cut = (pr.dist < pr.d_end, pr.dist < pr.d_ext, pr.C[m_limb][::-1], pr.C[m_ext][::-1])
    return cut, warnings


def label_parts(V, F, roles, names, prof, step, p):
    """The part of every vertex and the part axes.

    A vertex claimed by several limbs goes to the one it is relatively nearest (distance
    from the tip over the limb's length); the rest is trunk.

    Parameters
    ----------
    roles : list of (int, str)
        Tip vertex and role (``"arm"``, ``"leg"``, ``"neck"``) of the 5 limbs.
    names : dict of int to (str, str)
        Limb index -> (limb part, extremity part).
    prof : list of LimbProfile

    Returns
    -------
    parts : (n,) int8
    axes : dict of str to (p, 3) float
    warnings : list of str
    """
    n = V.shape[0]
    parts = np.zeros(n, np.int8)  # trunk by default
    claimed = np.full(n, np.inf)
    axes, warnings = {}, []
    name_id = {nm: i for i, nm in enumerate(PART_NAMES)}
    for k in range(5):
        limb, extremity = names[k]
        pr = prof[k]
        (inside, is_ext, ax_limb, ax_ext), w = limb_bands(V, F, pr, roles[k][1], V[roles[k][0]], step, p)
        warnings += w
        better = inside & (pr.dist / pr.d_end < claimed)
        claimed[better] = pr.dist[better] / pr.d_end
        parts[better & is_ext] = name_id[extremity]
        parts[better & ~is_ext] = name_id[limb]
        axes[limb], axes[extremity] = ax_limb, ax_ext
    return parts, axes, warnings
