"""Part boundaries along each limb: limb/trunk junction, wrist, ankle, jaw line, neck base."""
from __future__ import annotations

import numpy as np

from ..geometry import geodesic_profile, planar_profile
from .profiles import _extremity_level, _junction_level, _narrowing_then_widening, _smooth


def _limb_parts(V, F, dist, tubes, tmask, step, H, p, limb, warnings):
    """Profile one limb from its tip and find its boundaries.

    Parameters
    ----------
    dist : (n,) float
        Geodesic distance from the limb's tip.
    tubes : list of Segment
        The Plumber tubes of this limb.
    tmask : (n,) bool
        Trunk vertices.

    Returns
    -------
    dist, d_ext, d_end, levels, lengths, centroids
        ``d_ext`` is the extremity boundary level (wrist, ankle, jaw line), ``d_end``
        the level where the limb meets the trunk.
    """
    at_d = float(np.min(dist[tmask]))
    fin = dist[np.isfinite(dist)]
    d_max = min(at_d + 0.25 * H, float(fin.max()))
    lev, L, C = geodesic_profile(V, F, dist, step, d_max)
    Ls = _smooth(L, p.smooth_levels)
    # the main tube of the group: the longest; its vertices' median distance = mid-limb

    if tubes:
        main = max(tubes, key=lambda t: t.length)  # the limb's main tube: mid-limb
        d_mid = float(np.median(dist[main.vertices]))
        d_tube_lo = float(np.percentile(dist[main.vertices], 5))
    else:
        d_mid = 0.5 * at_d
        d_tube_lo = 0.25 * at_d
    i_mid = max(int(np.searchsorted(lev, d_mid)), 2)
    # limb end.  Limbs: the first place beyond mid-limb where the section grows faster
    # than ``junction_slope`` per unit of distance, measured over one limb radius (the
    # iso-line runs from the limb onto the trunk: armpit, crotch; :func:`_junction_level`,
    # between the levels), ``junction_lag`` levels and the margin beyond it; a bent elbow
    # or a muscle widens the section slowly.  The neck: below a narrowing, the section
    # widens by ``merge_ratio`` at or beyond the trunk (the trapezius slope widens it
    # slowly into the shoulders); its boundaries are refined by planar slices later.
    win = max(int(p.merge_window * H / step), 2)
    i_end = len(lev) - 1
    d_junction = None
    found = False
    if limb == "neck":
        # the neck ends where the section, having narrowed below the head (the neck),
        # widens again into the shoulders, on the trunk; a widening nearer the crown than
        # the trunk (the face of a noisy scan, a hole's rim, the chin) is not the neck's
        # end.  Without one the neck runs to the trunk.
        i_a = min(max(int(np.searchsorted(lev, at_d)), i_mid), len(lev) - 1)
        i_end, found, i0 = i_a, True, i_mid
        while i0 < len(lev):
            i_w = _narrowing_then_widening(Ls[i0:], p)
            if i_w is None:
                break
            if i0 + i_w >= i_a:
                i_end = i0 + i_w - 1
                break
            i0 += i_w
    else:
        j = _junction_level(lev, Ls, i_mid, step, p.junction_slope)
        if j is not None:
            lev_j, r_j = j
            margin = p.shoulder_margin if limb == "arm" else -p.crotch_margin
            # (not rounded to a level: the boundary then moved by whole levels)
            d_junction = float(np.clip(lev_j + p.junction_lag * step + margin * r_j, lev[i_mid], lev[-1]))
            found = True
    if not found:
        warnings.append(f"{limb}: the limb/trunk junction was not seen in the section profile")
    d_end = float(lev[i_end]) if d_junction is None else d_junction
    # extremity boundary
    if limb == "neck":
        # coming down from the head: the neck minimum between the head's widest section and
        # the trunk; the head ends where the section has shrunk to near that minimum
        i_top = int(np.argmax(Ls[: max(i_end, 2)]))
        seg_ = Ls[i_top: i_end + 1]
        i_min = i_top + int(np.argmin(seg_)) if seg_.size else i_end
        i_ext = i_top + int(np.argmax(Ls[i_top: i_min + 1] <= p.neck_ratio * Ls[i_min]))
    else:
        # wrist / ankle: the narrowest section after the widest section of the hand/foot,
        # before mid-limb: the level of the deepest narrowing below the widest section
        # before it (up to the main tube's start).  The widest section alone, searched up
        # to the main tube's start, was a muscular calf's as often as the heel's when the
        # main tube was the thigh, and the ankle then went to the knee.
        i_lo = max(int(np.searchsorted(lev, d_tube_lo)), 1)
        i_ext = _extremity_level(Ls, i_lo, max(i_mid, i_lo + 1))
    d_ext = float(lev[min(i_ext, len(lev) - 1)])
    if d_ext >= d_end:
        warnings.append(f"{limb}: the extremity boundary was found beyond the limb/trunk junction")
        d_ext = 0.5 * d_end
    return dist, d_ext, d_end, lev, L, C


def _neck_planes(V, F, dist, d_end, lev_g, L_g, C_g, tip, step, p, warnings):
    """Head and neck by slices perpendicular to the neck axis (reconstructed).

    The neck is the narrowest slice between the head and the trunk; the head ends
    where the slice, coming down, has shrunk to near it (the jaw line); the neck
    ends where the slices widen into the shoulders.  Returns ``inside, is_head,
    neck axis, neck sections, head axis, head sections`` (axes upwards), or None.
    """
    i_b = min(int(np.searchsorted(lev_g, d_end)), len(lev_g) - 1)
    base = C_g[i_b]
    if not np.all(np.isfinite(base)):
        return None
    u = tip - base
    reach = float(np.linalg.norm(u))
    if reach <= 4 * step:
        return None
    u = u / reach
    r_b = L_g[i_b] / (2 * np.pi)
    # the geodesic junction level is only a first guess (the iso-lines from the crown are
    # oblique at the chin): slice on well below it
    region = dist < d_end + 3 * r_b
    lev, L, C, h = planar_profile(V, F, region, base, u, -3 * r_b, reach, step)
    Ls = _smooth(L, 3)
    up = np.flatnonzero(lev >= -2 * r_b)
    if up.size < 6:
        return None
    # the neck: the narrowest slice with a wider head above it and wider shoulders below
    suf = np.maximum.accumulate(Ls[::-1])[::-1]
    pre = np.maximum.accumulate(Ls)
    ok = (suf[up] >= 1.3 * Ls[up]) & (pre[up] >= 1.3 * Ls[up])
    if not ok.any():
        return None
    cand = up[ok]
    i_min = cand[int(np.argmin(Ls[cand]))]
    i_top = i_min + int(np.argmax(Ls[i_min:]))
    Lmin = Ls[i_min]
    if not Lmin > 0:
        return None
    # head/neck: going up from the narrowest slice, the last one below head_ratio * Lmin
    j = i_min
    while j + 1 <= i_top and Ls[j + 1] <= p.head_ratio * Lmin:
        j += 1
    h_head = float(lev[j])
    # neck/trunk: going down, the first slice wider than neck_base_ratio * Lmin, within
    # neck_base_radii neck radii
    r_n = Lmin / (2 * np.pi)
    h_cap = float(lev[i_min]) - p.neck_base_radii * r_n
    i = i_min
    thr = p.neck_base_ratio * Lmin
    while i - 1 >= 0 and Ls[i - 1] <= thr and lev[i - 1] >= h_cap:
        i -= 1
    h_base = float(lev[i])
    base_pt = None
    if i - 1 >= 0 and np.isfinite(C[i - 1]).all() and np.isfinite(C[i]).all():
        # the crossing of the threshold between the two slices, interpolated (or the cap
        # itself when it lies between them): the neck's base moves continuously with the
        # shape, not by whole slices
        t_cap = float((lev[i] - h_cap) / (lev[i] - lev[i - 1]))
        t = min(float((thr - Ls[i]) / (Ls[i - 1] - Ls[i])), t_cap) if Ls[i - 1] > thr else t_cap
        t = min(max(t, 0.0), 1.0)
        h_base = float(lev[i] - t * (lev[i] - lev[i - 1]))
        base_pt = (C[i] + t * (C[i - 1] - C[i]), float(L[i] + t * (L[i - 1] - L[i])))
    inside = region & (h >= h_base)
    is_head = h >= h_head
    mn = (lev >= h_base) & (lev <= h_head) & np.isfinite(C[:, 0])
    mh = (lev > h_head) & np.isfinite(C[:, 0])
    ax_n, sec_n = C[mn], L[mn]
    if base_pt is not None and len(ax_n):
        ax_n, sec_n = np.vstack([base_pt[0][None], ax_n]), np.concatenate([[base_pt[1]], sec_n])
    if len(ax_n) < 2:
        warnings.append("neck: too few neck slices; the neck axis is the straight line from the "
                        "neck base to the jaw line")
        ax_n = np.array([base + h_base * u, base + max(h_head, h_base + step) * u])
        sec_n = np.full(2, Lmin)
    return inside, is_head, ax_n, sec_n, C[mh], L[mh]


def _ankle_plane(V, F, dist, d_ext, d_end, lev_g, L_g, C_g, step, p, warnings):
    """Foot/leg boundary by slices perpendicular to the shin (reconstructed).

    The ankle joint lies where the slices, going down from the narrowest shin
    section, start to widen into the heel and instep (the leg axis turns into the
    horizontal foot).  Returns ``inside, is_foot, leg axis, leg sections, foot axis,
    foot sections`` or None.
    """
    i_a = min(int(np.searchsorted(lev_g, d_ext)), len(lev_g) - 1)
    c_a = C_g[i_a]
    r_a = L_g[i_a] / (2 * np.pi)
    if not (np.all(np.isfinite(c_a)) and r_a > 0):
        return None
    # shin direction: towards the section a few radii further up the leg
    i_u = min(int(np.searchsorted(lev_g, d_ext + 4 * r_a)), len(lev_g) - 1)
    u = C_g[i_u] - c_a
    nu = float(np.linalg.norm(u))
    if not nu > 0:
        return None
    u = u / nu
    region = dist < d_end
    lev, L, C, h = planar_profile(V, F, region, c_a, u, -8 * r_a, 3 * r_a, step)
    Ls = _smooth(L, 3)
    near = np.flatnonzero((lev >= -1.5 * r_a) & (lev <= 2 * r_a))
    if near.size < 3:
        return None
    i0 = near[int(np.argmin(Ls[near]))]
    Lmin = Ls[i0]
    i = i0
    while i - 1 >= 0 and Ls[i - 1] <= p.ankle_ratio * Lmin:
        i -= 1
    if i == 0 or not Ls[i - 1] > p.ankle_ratio * Lmin:
        warnings.append("leg: the slices never widen into a foot below the shin; the foot starts "
                        "at the narrowest section")
        return None
    h_b = float(lev[i])
    inside = region
    is_foot = h < h_b
    hc = np.einsum("ij,j->i", C_g - c_a, u)
    ok = np.isfinite(hc)
    ml = ok & (lev_g < d_end) & (hc >= h_b)
    mf = ok & (lev_g < d_end) & (hc < h_b)
    return inside, is_foot, C_g[ml][::-1], L_g[ml][::-1], C_g[mf][::-1], L_g[mf][::-1]
