"""Head and tips: the neck axis, the skull base, the crown, hand and foot tips,
the ball of the foot, vt1 and the sternoclavicular joints (section 4.2 sites)."""
import numpy as np

from ..errors import SkelexError
from ..geometry import Polyline, back_profile, soft_extremum, sphere_fit, unit
from ..mesh import edge_topology
from .types import Joint


def neck_axis(V, masks, annotation, p):
    """The neck's tube axis (Polyline) from the annotation, or derived from the neck
    vertices (slices from the trunk towards the head) when the annotation has none.
    Returns ``(axis, warnings)``."""
    ax = getattr(annotation, "axes", {}).get("neck") if getattr(annotation, "axes", None) else None
    if ax is not None and len(ax) >= 2:
        try:
            return Polyline(ax), []
        except SkelexError:
            pass
    warnings = ["neck: the annotation gave no tube axis; it was derived from the neck vertices"]
    Nk = V[masks["neck"]]
    start = V[masks["trunk"]]
    from scipy.spatial import cKDTree

    d, _ = cKDTree(start).query(Nk)
    a = Nk[d <= np.percentile(d, p.neck_end_percentile)].mean(0)
    dH, _ = cKDTree(V[masks["head"]]).query(Nk)
    b = Nk[dH <= np.percentile(dH, p.neck_end_percentile)].mean(0)
    if np.linalg.norm(b - a) < 1e-4:
        b = a + np.array([0.0, p.neck_fallback_length, 0.0])
    return Polyline(np.stack([a, b])), warnings


def _boundary_centroid(V, masks, a, b, percentile):
    """Mean of the vertices of part ``a`` adjacent... approximated by the vertices of
    ``a`` closest to part ``b``."""
    from scipy.spatial import cKDTree

    A, B = V[masks[a]], V[masks[b]]
    d, _ = cKDTree(B).query(A)
    thr = np.percentile(d, percentile)
    return A[d <= thr].mean(0)


def _skullbase(V, F, masks, p, step):
    """Skull base (atlanto-occipital joint) from the head/neck midline profile.

    The joint sits where the neck meets the skull, behind the underside of the jaw:
    at the height of the chin (the most anterior point of the midline front profile
    between the neck base and the head centre) and ``skullbase_depth`` of the head
    depth in front of the back of the head at that height.  Laterally: the middle of
    the head section there.
    Returns ``(3,)`` or None when no profile could be traced.
    """
    nh = masks["neck"] | masks["head"]
    body = nh | masks["trunk"]
    H = V[masks["head"]]
    hc = H.mean(0)
    # the midline strip is centred on the head (its centroid), not on the neck/head
    # boundary, whose centroid a ragged neck label moves sideways
    x0 = float(hc[0])
    y_lo = float(V[masks["neck"], 1].min())
    if hc[1] - y_lo < p.skullbase_min_span:
        return None
    # the front profile: the most anterior point of exact sagittal cuts across the strip
    # (:func:`back_profile` of the mirrored depth) at heights of a fixed grid (the most
    # anterior vertex of bins from the lowest neck vertex moved with the neck label)
    y0 = np.floor(y_lo / step) * step
    nbin = int(np.ceil((hc[1] - y0) / step))
    flip = np.array([1.0, 1.0, -1.0])
    ys, zs = back_profile(V * flip, F, nh, x0, p.skullbase_strip, y0, y0 + nbin * step, nbin)
    if len(ys) < p.skullbase_min_bins:
        return None
    mids, zf = np.asarray(ys), -np.asarray(zs)
    ic = int(np.argmax(zf))
    # the chin is a rounded front: the mean height of its run of heights within
    # skullbase_chin_tol of the most anterior one (a single bin jumped with the mesh)
    yc = soft_extremum(mids, zf, ic, 1, p.skullbase_chin_tol)
    zc = float(np.interp(yc, mids, zf))
    _, zb = back_profile(V, F, body, x0, p.skullbase_back_strip * p.skullbase_strip, yc - 0.5 * step,
                         yc + 0.5 * step, 1)
    if not zb:
        return None
    slab = body & (np.abs(V[:, 1] - yc) < p.skullbase_slab)
    S = V[slab & nh]
    x = 0.5 * (S[:, 0].min() + S[:, 0].max()) if len(S) >= p.skullbase_min_slab else x0
    return np.array([x, yc, zb[0] + p.skullbase_depth * (zc - zb[0])])


def _crown_apex(H, top, radius, min_points):
    """Apex ``(3,)`` of the paraboloid ``y = q(x, z)`` fitted (least squares) to the
    points of ``H (m, 3)`` within ``radius`` across and below the highest one ``top
    (3,)``; ``top`` itself when there are fewer than ``min_points`` such points or the fit has no
    maximum within ``radius``."""
    dxz = H[:, [0, 2]] - top[[0, 2]]
    nb = (np.linalg.norm(dxz, axis=1) < radius) & (H[:, 1] > top[1] - radius)
    if nb.sum() < min_points:
        return top
    x, z = dxz[nb, 0], dxz[nb, 1]
    c = np.linalg.lstsq(np.c_[np.ones_like(x), x, z, x * x, x * z, z * z], H[nb, 1], rcond=None)[0]
    hess = np.array([[2.0 * c[3], c[4]], [c[4], 2.0 * c[5]]])
    if not np.all(np.linalg.eigvalsh(hess) < 0):
        return top
    u = np.linalg.solve(hess, -c[1:3])
    if not np.linalg.norm(u) < radius:
        return top
    y = c[0] + c[1] * u[0] + c[2] * u[1] + c[3] * u[0] ** 2 + c[4] * u[0] * u[1] + c[5] * u[1] ** 2
    return np.array([top[0] + u[0], y, top[2] + u[1]])


def open_top(V, F, head, p):
    """True when the head part (``head (n,) bool`` on ``V (n, 3), F (m, 3)``) has a hole in
    its top ``skull_cap_fraction``: a boundary edge (used by one face) with both ends there."""
    if not head.any():
        return False
    y = V[head, 1]
    cap = head & (V[:, 1] > float(y.max() - p.skull_cap_fraction * (y.max() - y.min())))
    E, _, count = edge_topology(F, len(V))
    return bool(np.any((count == 1) & cap[E[:, 0]] & cap[E[:, 1]]))


def skull_tip(H, p):
    """The crown: the highest point of the head cap (the body stands upright in the
    canonical frame, so the scalp vertex farthest along the head bone is the top one:
    the head bone leans only a few degrees from the vertical), refined to the apex
    of the local paraboloid (``crown_fit_radius``).

    When the top of the head is missing (scans), the crown is the top of a sphere
    fitted to the upper ``skull_cap_fraction`` of the head, if that dome rises more
    than ``skull_hole_gap`` above the highest vertex (the rim of the hole).  A closed
    head whose top is flatter than that sphere takes the dome too (the crown, the scalp
    point farthest along the head bone, may lie at one end of a flat top, nearer the
    dome than the highest vertex); only a real hole (:func:`open_top`) is warned about.
    ``H`` (m, 3) head vertices. Returns ``(tip (3,), "mesh" | "dome")``.
    """
    up = np.array([0.0, 1.0, 0.0])
    top = H[np.argmax(H[:, 1])]
    if p.crown_fit_radius > 0:
        top = _crown_apex(H, top, p.crown_fit_radius, p.crown_fit_min_points)
    y0, y1 = float(H[:, 1].min()), float(top[1])
    cap = H[H[:, 1] > y1 - p.skull_cap_fraction * (y1 - y0)]
    if len(cap) < p.skull_cap_min_points:
        return top, "mesh"
    c, R = sphere_fit(cap)
    dome = c + R * up
    if np.isfinite(dome).all() and dome[1] > y1 + p.skull_hole_gap and R < (y1 - y0):
        return dome, "dome"
    return top, "mesh"


def ball_of_foot(V, F, foot, an, d, L, p):
    """Centre ``(3,)`` of the widest section of the foot across its length, between
    ``foot_ball_range`` of the ankle-to-tip length ``L`` along the horizontal foot
    direction ``d (3,)``: vertical cuts normal to ``d`` (exact, not vertex slabs, so the
    place moves continuously with the shape), the place the weighted mean of the cuts
    within ``foot_ball_tol`` of the widest (:func:`soft_extremum`).  None where the
    foot cannot be cut."""
    fm = foot[F].all(1)
    if not fm.any():
        return None
    X = V[F[fm]] - an                                # (f, 3, 3) corners from the ankle
    side = unit(np.cross(np.array([0.0, 1.0, 0.0]), d))
    t = X @ d                                        # (f, 3) along the foot
    w = X @ side                                     # (f, 3) across
    st = np.linspace(p.foot_ball_range[0], p.foot_ball_range[1], p.foot_ball_stations) * L
    lo, hi = np.full(len(st), np.inf), np.full(len(st), -np.inf)
    ylo, yhi = np.full(len(st), np.inf), np.full(len(st), -np.inf)
    cnt = np.zeros(len(st))
    for a, b in ((0, 1), (1, 2), (2, 0)):            # edges crossing each station's plane
        ta, tb = t[:, a:a + 1], t[:, b:b + 1]
        cr = (ta - st[None]) * (tb - st[None]) < 0   # (f, k)
        fi, ki = np.nonzero(cr)
        u = (st[ki] - ta[fi, 0]) / (tb[fi, 0] - ta[fi, 0])
        wq = w[fi, a] + u * (w[fi, b] - w[fi, a])
        yq = X[fi, a, 1] + u * (X[fi, b, 1] - X[fi, a, 1])
        np.minimum.at(lo, ki, wq)
        np.maximum.at(hi, ki, wq)
        np.minimum.at(ylo, ki, yq)
        np.maximum.at(yhi, ki, yq)
        np.add.at(cnt, ki, 1.0)
    ok = cnt >= p.foot_cut_min_points
    if ok.sum() < p.foot_min_stations:
        return None
    width = np.where(ok, hi - lo, 0.0)
    i = int(np.argmax(width))
    # the widest place is a broad, flat maximum: the weighted mean station of the run
    # within foot_ball_tol of the peak (its single widest station jumps along the foot
    # between triangulations)
    j = soft_extremum(np.arange(len(st), dtype=np.float64), width, i, 1, p.foot_ball_tol)
    k = np.flatnonzero(ok)
    # the section's centre: the middle of its extent across and in height (a mean of
    # the cut points would lean towards the densely triangulated side)
    wm = np.interp(j, k, 0.5 * (lo[ok] + hi[ok]))
    ym = np.interp(j, k, 0.5 * (ylo[ok] + yhi[ok]))
    tm = float(np.interp(j, np.arange(len(st)), st))
    cen = tm * d + wm * side + ym * np.array([0.0, 1.0, 0.0])
    return an + cen


def cap_tip(P, origin, d, depth):
    """The end ``(3,)`` of the points ``P (k, 3)`` along the unit direction ``d (3,)``
    from ``origin (3,)``: the centroid of the points within ``depth`` of the farthest
    one, moved along ``d`` to the farthest one's depth (``depth <= 0``: the farthest
    point itself).  Across the direction the cap's centre does not depend on which
    vertex of the triangulation happens to lie nearest the end."""
    h = (P - origin) @ d
    top = float(h.max())
    if depth <= 0:
        return P[int(np.argmax(h))]
    c = P[h >= top - depth].mean(0)
    return c + (top - float((c - origin) @ d)) * d


def hand_and_foot_tips(body, joints, p):
    """Hand and foot tips (the ends of the caps along the limb direction) and the ball
    of the foot, from the wrists, elbows and ankles in ``joints``.  Returns name -> Joint
    (per side: hand tip, forefoot tip, metatarsophalangeal)."""
    V, F, masks, fine = body.V, body.F, body.masks, body.fine
    out = {}
    for s in "lr":
        wr = joints[f"{s}_radiocarpal"].position
        H = body.points(f"{s}_hand")
        # the hand's direction: the bisector of the forearm (elbow -> wrist) and of the
        # wrist -> hand centroid line (the centroid alone follows the extent of the hand
        # label; on a coarse hand the farthest finger along it changed with the mesh)
        d = unit(unit(wr - joints[f"{s}_elbow"].position) + unit(H.mean(0) - wr))
        tip = cap_tip(H, wr, d, p.tip_cap_depth)
        out[f"{s}_hand_tip"] = Joint(tip, p.tip_confidence, "site", "hand cap: centre of its end")
        an = joints[f"{s}_talocrural"].position
        Ft = body.points(f"{s}_foot")
        d = Ft.mean(0) - an
        d[1] = 0.0
        d = unit(d)
        # ball of the foot: the widest foot section between the ankle and the tip
        if fine is None:
            mtp = ball_of_foot(V, F, masks[f"{s}_foot"], an, d, float(((Ft - an) @ d).max()), p)
        else:
            mtp = ball_of_foot(fine[0], fine[1], masks[f"{s}_foot"][fine[2]], an, d,
                                float(((Ft - an) @ d).max()), p)
        if mtp is not None:
            # the foot's long axis runs from the ankle through the ball of the foot
            # (the second ray); the tip is the toe that ends farthest along it, among
            # those near it (the big toe and the second toe end a few mm apart)
            a = mtp - an
            a[1] = 0.0
            if np.linalg.norm(a) > 1e-6:
                d = unit(a)
            side = unit(np.cross(np.array([0.0, 1.0, 0.0]), d))
            near = np.abs((Ft - mtp) @ side) < p.foot_tip_halfwidth
            cand = Ft[near] if near.sum() >= p.foot_tip_min_points else Ft
        else:
            cand = Ft
        tip = cap_tip(cand, an, d, p.tip_cap_depth)
        out[f"{s}_forefoot_tip"] = Joint(tip, p.tip_confidence, "site",
                                         "foot cap: centre of its end along the foot axis")
        if mtp is None:
            mtp = an + p.ball_fallback_fraction * (tip - an)
        out[f"{s}_metatarsophalangeal"] = Joint(mtp, p.ball_confidence, "joint", "widest foot section")
    return out


def head_joints(body, neck, p, tp, step):
    """The crown (skull_tip) and the skull base, ``neck`` the neck axis (Polyline);
    ``p``: HeadParams, ``tp``: TipParams, ``step``: the profile spacing (metres).
    Returns ``(name -> Joint, warnings)``."""
    V, F, masks = body.V, body.F, body.masks
    out, warnings = {}, []
    tip, how = skull_tip(body.points("head"), tp)
    out["skull_tip"] = Joint(tip, tp.skull_tip_confidence[0 if how == "mesh" else 1], "site",
                             f"head cap: crown ({how})")
    if how == "dome" and open_top(V, F, masks["head"], tp):
        warnings.append("skull_tip: the top of the head is open; the crown was placed on the fitted skull dome")
    jb = _boundary_centroid(V, masks, "neck", "head", p.junction_percentile)
    sb = _skullbase(V, F, masks, p, step)
    if sb is None:
        _, q, _ = neck.project(jb[None])
        warnings.append("skullbase: no chin found on the head profile; the neck/head junction was used")
        out["skullbase"] = Joint(q[0], p.skullbase_confidence[1], "joint", "neck/head junction on the neck axis")
    else:
        out["skullbase"] = Joint(sb, p.skullbase_confidence[0], "joint", "head section at the chin height")
    return out, warnings


def neck_base_joints(neck, joints, x0, p):
    """vt1 at the base of the ``neck`` axis in the mid-plane ``x = x0`` and the
    sternoclavicular joints between it and the shoulders of ``joints``.  Returns name
    -> Joint."""
    out = {}
    # vt1 at the base of the neck axis: the centre of the section where the neck's
    # sections widen into the shoulders (the annotation's neck/trunk cut; the centroid
    # of the neck/trunk label boundary moves by a proxy edge between triangulations,
    # the section centre does not).  The spine lies in the body's mid-plane: across,
    # vt1 is at the mid-plane of the back (a neck label spilling over one shoulder
    # moves the neck axis sideways).
    q1 = neck.A[:1].copy()
    q1[0, 0] = x0
    # (its depth and vc4 are set with the other vertebrae, :func:`spine_joints`)
    out["vt1"] = Joint(q1[0], p.vt1_confidence, "joint", "base of the neck axis, in the mid-plane")
    # sternoclavicular: top front of the trunk, between the neck and the shoulder
    for s in "lr":
        sh = joints[f"{s}_shoulder"].position
        v1 = q1[0]
        y = v1[1] - p.sternoclavicular_drop * abs(sh[0] - v1[0])
        x = v1[0] + p.sternoclavicular_across * (sh[0] - v1[0])
        z = v1[2] + p.sternoclavicular_front
        out[f"{s}_sternoclavicular"] = Joint(np.array([x, min(y, sh[1] + p.sternoclavicular_max_rise), z]),
                                             p.sternoclavicular_confidence, "joint",
                                             "between the neck base and the shoulder")
    return out
