"""Spine: the back profile, its extrema, and the spine joints (section 4.2, torso)."""
import numpy as np

from ..errors import SkelexError
from ..geometry import back_profile, catmull_rom, soft_extremum
from .types import DIP, Joint, SpineProfile


def spine_profile(body, neck_axis, p):
    """The back profile and its three characteristic heights (section 4.2, torso),
    from the trunk up to the base of the ``neck_axis`` (Polyline).  Returns
    ``(SpineProfile, warnings)``."""
    V, F, N, labels, masks = body.V, body.F, body.N, body.labels, body.masks
    warnings = []
    trunk = masks["trunk"]
    legs = masks["l_leg"] | masks["r_leg"]
    neck = masks["neck"]
    T = V[trunk]
    # vertical range of the back: from the crotch (lowest trunk point) to the neck junction
    neck_base = neck_axis.A[0]
    y_top = float(neck_base[1])
    y_bot = float(np.percentile(T[:, 1], p.back_bottom_percentile))
    # spine main direction: the Dip features on the back
    back = trunk & (N[:, 2] < p.back_normal_z)
    dip = back & (labels == DIP).any(axis=1)
    pts = V[dip] if dip.sum() >= p.spine_min_dips else V[back]
    x0 = float(np.median(pts[:, 0]))
    half_w = float(np.percentile(np.abs(T[:, 0] - x0), p.trunk_halfwidth_percentile))
    band = p.spine_band * half_w
    body = trunk | legs | neck
    # back surface along the axis: the most posterior point of the strip near the midline
    nb = max(int((y_top - y_bot) / p.back_bin), p.back_min_bins)
    # (exact sagittal cuts: the most posterior vertex of each slab jumps with the
    # triangulation)
    ys, zs = back_profile(V, F, body & (N[:, 2] < p.back_profile_normal_z), x0, band, y_bot, y_top, nb)
    if len(ys) < p.back_min_points:
        raise SkelexError("joints: the back of the trunk could not be traced (too few points).")
    prof = np.stack([ys, zs], 1)
    prof = prof[np.argsort(prof[:, 0])]
    C = catmull_rom(prof, p.spine_samples)
    y, z = C[:, 0], C[:, 1]
    # curvature of the (y, z) curve
    dy, dz = np.gradient(y), np.gradient(z)
    ddy, ddz = np.gradient(dy), np.gradient(dz)
    kappa = (dy * ddz - dz * ddy) / np.maximum((dy ** 2 + dz ** 2) ** 1.5, 1e-12)
    # three ranges by the depth deviation: posterior (basin), anterior (lumbar), posterior (dorsal)
    dev = z - np.polyval(np.polyfit(y, z, 1), y)
    sd = float(np.std(dev)) or 1e-6
    # basin: most posterior point in the lower part; lumbar: most anterior above it;
    # dorsal: most posterior above the lumbar minimum
    n = len(y)
    lower = np.arange(n) < n // p.basin_search_split
    i_basin = int(np.argmin(np.where(lower, dev, np.inf)))
    above = np.arange(n) > i_basin
    lumbar_top = y[i_basin] + p.lumbar_fallback_top * (y_top - y[i_basin])
    i_lumbar = int(np.argmax(np.where(above & (y < lumbar_top), dev, -np.inf)))
    above2 = np.arange(n) > i_lumbar
    i_dorsal = int(np.argmin(np.where(above2, dev, np.inf)))
    # shoulder height: the curvature extremum where the dorsal curve turns into the neck
    top = np.arange(n) > i_dorsal
    i_sh = int(np.argmax(np.where(top, -kappa * np.sign(np.median(kappa[top]) if top.any() else 1), -np.inf))) \
        if top.any() else n - 1
    if dev[i_lumbar] - dev[i_basin] < p.weak_lumbar_sd * sd:
        warnings.append("spine: the lumbar curve is weak; spine heights are less certain.")
    return SpineProfile(y=y, z=z, kappa=kappa, x0=x0, half_w=half_w, basin_y=float(y[i_basin]),
                        lumbar_y=float(y[i_lumbar]), dorsal_y=float(y[i_dorsal]), shoulder_y=float(y[i_sh]),
                        top_y=y_top, bottom_y=y_bot,
                        confidence=float(np.clip((dev[i_lumbar] - dev[i_basin]) / (p.spine_confidence_sd * sd),
                                                p.spine_confidence_floor, 1.0))), warnings


def _back_z(spine, yq):
    return float(np.interp(yq, spine.y, spine.z))


def _slice(V, mask, y, half=0.01):
    m = mask & (np.abs(V[:, 1] - y) < half)
    return V[m]


def _spine_point(V, masks, spine, y, p, depth=None):
    """A spine joint at height ``y``: in front of the back surface by ``depth`` (default
    ``spine_depth``) of the trunk depth at that height (section 4.2; bodies README)."""
    body = masks["trunk"] | masks["neck"] | masks["l_leg"] | masks["r_leg"]
    S = _slice(V, body, y, p.spine_slab)
    x0 = spine.x0
    zb = _back_z(spine, y)
    if len(S):
        mid = S[np.abs(S[:, 0] - x0) < p.spine_front_strip]
        zf = float(mid[:, 2].max()) if len(mid) else float(S[:, 2].max())
    else:
        zf = zb + p.trunk_depth_fallback
    f = p.spine_depth if depth is None else depth
    return np.array([x0, y, zb + f * (zf - zb)])


def spine_extrema(spine, yh, yt, p):
    """Basin, lumbar and dorsal heights of the back profile between the hips (height
    ``yh``) and the neck junction (``yt``; section 4.2's three ranges), each searched
    in its anatomical range of that span ``L = yt - yh`` (``spine_windows``): the
    basin (buttocks) from 15% below to 25% above the hips, the lordosis (most
    anterior) between the basin and 60% of the span, the kyphosis (most posterior)
    from 10% above the lordosis up to the neck.  The depth deviation is taken from the
    line fitted over that span only: the neck leaning forward, or the buttocks of a
    bent pose, tilted a fit over the whole back and the extrema with it (a bent body
    had its basin at 44% of the span).  Falls back to the unconstrained extrema of
    :func:`spine_profile` when the span is not measurable."""
    y, z = spine.y, spine.z
    L = yt - yh
    (b0, b1), l1, gap = p.spine_windows
    span = (y >= yh + b0 * L) & (y <= yt)
    if L <= p.spine_min_span or span.sum() < p.spine_min_span_samples:
        return spine.basin_y, spine.lumbar_y, spine.dorsal_y
    dev = z - np.polyval(np.polyfit(y[span], z[span], 1), y)
    idx = np.arange(len(y))

    def pick(mask, sign):
        if not mask.any():
            return None
        return int(idx[mask][np.argmax(sign * dev[mask])])

    ib = pick(span & (y <= yh + b1 * L), -1)
    il = pick(span & (idx > ib) & (y <= yh + l1 * L), 1) if ib is not None else None
    idr = pick(span & (y >= y[il] + gap * L), -1) if il is not None else None
    if idr is None:
        return spine.basin_y, spine.lumbar_y, spine.dorsal_y
    tol, g = p.spine_extremum_tol, int(p.spine_extremum_gap)
    return (soft_extremum(y, dev, ib, -1, tol, g), soft_extremum(y, dev, il, 1, tol, g),
            soft_extremum(y, dev, idr, -1, tol, g))


def spine_joints(body, spine, joints, p):
    """The spine joints (section 4.2) from the back profile ``spine`` and the joints
    found so far (read: the hips, vt1 at the neck base, the skull base).  Returns name
    -> Joint: humanoid_root, sacroiliac, vl5, vl1, vt10, vt1 (moved to the spine's
    depth) and vc4."""
    V, masks = body.V, body.masks
    out = {}
    c = spine.confidence
    hip_mid = 0.5 * (joints["l_hip"].position + joints["r_hip"].position)
    out["humanoid_root"] = Joint(hip_mid, min(joints["l_hip"].confidence, joints["r_hip"].confidence),
                                 "joint", "midpoint of the hips")
    vt1 = joints["vt1"].position
    yb, yl, yd = spine_extrema(spine, float(hip_mid[1]), float(vt1[1]), p)
    sac = _spine_point(V, masks, spine, max(hip_mid[1], yb), p, p.sacroiliac_depth)
    out["sacroiliac"] = Joint(sac, c, "joint", "spine: basin height")
    # vl5, vl1 and vt10 between the hips' height and the dorsal maximum (section 4.2:
    # the spine's curvature extrema; the lumbar minimum, the deepest point of the
    # lordosis, lies high on some bodies and low on others, see vl5_fraction)
    yd = min(max(yd, yl + p.dorsal_min_above_lumbar), vt1[1] - p.dorsal_min_below_vt1)
    yh = float(hip_mid[1])
    y5 = yh + p.vl5_fraction * (yd - yh)
    out["vl5"] = Joint(_spine_point(V, masks, spine, y5, p, p.lumbar_depth), c, "joint",
                       "spine: between the hips' height and the dorsal maximum")
    y1 = yh + p.vl1_fraction * (yd - yh)
    out["vl1"] = Joint(_spine_point(V, masks, spine, y1, p, p.lumbar_depth), c, "joint",
                       "spine: between the hips' height and the dorsal maximum")
    y10 = yh + p.vt10_fraction * (yd - yh)
    out["vt10"] = Joint(_spine_point(V, masks, spine, y10, p, p.thoracic_depth), c, "joint",
                        "spine: just below the dorsal maximum")
    # vt1: in depth, like the other vertebrae, a fraction of the body's depth in front of
    # the back at its height (the neck axis it was found on is the neck's centre; the
    # vertebrae lie behind it); vc4 then on the cervical line to the skull base
    j1 = joints["vt1"]
    q1 = _spine_point(V, masks, spine, float(j1.position[1]), p, p.cervical_depth)
    out["vt1"] = Joint(q1, j1.confidence, j1.kind, j1.source + ", at the spine depth", j1.corrections)
    sb = joints["skullbase"].position
    out["vc4"] = Joint(q1 + p.vc4_fraction * (sb - q1), p.vc4_confidence, "joint",
                       "cervical middle between vt1 and the skull base")
    return out
