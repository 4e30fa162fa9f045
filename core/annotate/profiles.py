"""One-dimensional section profiles: smoothing and the narrowings and widenings on them."""
from __future__ import annotations

import numpy as np

from .params import AnnotateParams

__all__ = ["smooth", "narrowing_then_widening", "extremity_level", "junction_level"]


def smooth(x, w):
    """Moving average ``(k,) float`` of ``x`` over ``w`` levels, the ends padded with the end
    values (a copy of ``x`` when ``w <= 1`` or ``x`` is shorter than ``w``)."""
    if w <= 1 or x.size < w:
        return x.copy()
    k = np.ones(w) / w
    pad = w // 2
    xp = np.concatenate([np.full(pad, x[0]), x, np.full(w - 1 - pad, x[-1])])
    return np.convolve(xp, k, mode="valid")


def narrowing_then_widening(Ls, p):
    """Index of the first level, coming down from a crown, where the section has narrowed
    by ``neck_ratio`` below its peak (the neck) and then widened by ``merge_ratio`` over
    that valley (the shoulders); None when the profile shows no such neck."""
    i_peak = 0
    for i in range(1, len(Ls)):
        valley = Ls[i_peak: i].min()
        if valley >= Ls[i_peak] / p.neck_ratio:
            if Ls[i] > Ls[i_peak]:
                i_peak = i  # still on the head, from the crown (no narrowing below it yet)
            continue
        if Ls[i] > p.merge_ratio * valley:
            return i
    return None


def extremity_level(Ls, i_lo, i_hi, min_drop=AnnotateParams.extremity_min_drop):
    """Level index of the wrist or ankle on a limb's section profile from its tip: the
    deepest narrowing ``max(Ls[:j+1]) - Ls[i]`` (``j = min(i, i_lo)``) up to ``i_hi``,
    the narrowest section after the widest section of the hand or foot.  Without a
    narrowing of ``min_drop`` of the widest section, the narrowest section after the
    widest one.

    Parameters
    ----------
    Ls : (K,) float
        Smoothed section lengths, from the tip.
    i_lo : int
        Last level where the hand/foot's widest section may lie (the main tube's start).
    i_hi : int
        Last level of the search (mid-limb).
    min_drop : float
        Smallest narrowing, as a fraction of the widest section, taken as the wrist or
        ankle.

    Returns
    -------
    int
    """
    i_hi = min(int(i_hi), len(Ls) - 1)
    i_lo = min(int(i_lo), i_hi)
    if i_hi < 0:
        return int(i_lo)
    upto = np.where(np.arange(i_hi + 1) <= i_lo, Ls[: i_hi + 1], -np.inf)
    drop = np.maximum.accumulate(upto) - Ls[: i_hi + 1]
    i = int(np.argmax(drop))
    if drop[i] >= min_drop * float(np.max(Ls[: i_lo + 1])):
        return i
    # no narrowing (a capsule limb): the narrowest section after the widest one
    i_top = int(np.argmax(Ls[: i_lo + 1]))
    return i_top + int(np.argmin(Ls[i_top: i_hi + 1]))


def junction_level(lev, Ls, i_mid, step, slope_max, min_window=AnnotateParams.junction_min_window):
    """Where a limb meets the trunk on its section profile: the first place beyond
    mid-limb where the section grows faster than ``slope_max`` per unit of distance,
    measured over one limb radius, interpolated between the levels.

    Parameters
    ----------
    lev : (k,) float
        Profile levels (geodesic distance from the tip), increasing, ``step`` apart.
    Ls : (k,) float
        Smoothed section length at each level.
    i_mid : int
        Level index of mid-limb (the search starts there).
    step : float
        Level spacing.
    slope_max : float
        Section growth per unit of distance taken as the junction (``junction_slope``).
    min_window : float
        Shortest growth window, in levels (``junction_min_window``).

    Returns
    -------
    (level, radius) or None
        The crossing's distance and the limb radius just before it; None if the
        section never grows that fast.
    """
    prev = None
    for i in range(i_mid, len(lev)):
        # the window: one limb radius (at least ``min_window`` levels), back from this level
        W = max(float(Ls[i]) / (2 * np.pi), min_window * step)
        if lev[i] - W < lev[i_mid]:
            continue
        L0 = float(np.interp(lev[i] - W, lev, Ls))
        slope = (Ls[i] - L0) / W
        if slope > slope_max:
            lev_j = float(lev[i])
            if prev is not None and prev < slope_max:  # the crossing between the levels
                lev_j = float(lev[i - 1] + (slope_max - prev) / (slope - prev) * (lev[i] - lev[i - 1]))
            return lev_j, L0 / (2 * np.pi)
        prev = slope
    return None
