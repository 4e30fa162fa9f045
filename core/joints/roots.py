"""Root joints of the limbs: hips and shoulders (section 4.2 junction loops)."""
import numpy as np

from ..geometry import face_edges, plane_sections, unit
from .types import Joint


def crotch_height(V, F, masks, x0, p):
    """Height of the crotch and how it was found.

    The crotch is the lowest point of the body surface between the legs on the
    mid-plane ``x = x0``: the mid-plane cut of every face, searched in a window around
    the lowest trunk vertex near the mid-plane (which is on the gluteal fold or the
    rim of a crotch hole, not the crotch itself: the trunk label stops above it).
    The cut is exact to below the vertex spacing and does not depend on where the
    trunk/leg boundary was drawn.  Where the cut runs down to the window's floor
    (thighs touching on the mid-plane) the lowest trunk vertex is returned instead.

    Returns
    -------
    y : float
    how : str
        'midplane' or 'fold'.
    """
    T = V[masks["trunk"]]
    y0 = None
    for w in tuple(g * p.crotch_band for g in p.crotch_band_growth):
        m = np.abs(T[:, 0] - x0) < w
        if m.sum() >= p.crotch_min_vertices:
            y0 = float(T[m, 1].min())
            break
    if y0 is None:
        return float(T[:, 1].min()), "fold"
    X = V[F]                                         # (m, 3, 3)
    d = X[:, :, 0] - x0
    d1 = np.roll(d, -1, axis=1)
    cross = d * d1 < 0
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(cross, d / np.where(cross, d - d1, 1.0), 0.0)
    Q = (X + u[..., None] * (np.roll(X, -1, axis=1) - X))[cross]   # mid-plane cut points
    lo, hi = y0 - p.crotch_window[0], y0 + p.crotch_window[1]
    y = Q[(Q[:, 1] > lo) & (Q[:, 1] < hi), 1]
    if y.size < p.crotch_min_cuts or y.min() < lo + p.crotch_floor_fraction * p.crotch_window[0]:
        return y0, "fold"
    return float(y.min()), "midplane"


def horizontal_centres(V, F, vmask, P, ys, x0, rmax):
    """Centres ``(k, 3)`` of the loops that the horizontal planes at heights ``ys (k,)``
    cut from the faces of ``vmask`` on the side of the mid-plane ``x = x0`` where ``P``
    lies, within ``rmax`` of ``P`` (moved to each height); planes that cut no loop
    are left out."""
    side = np.sign(P[0] - x0)
    fm = vmask[F].all(1) & ((V[F, 0] - x0) * side > 0).all(1)
    ys = np.asarray(ys, dtype=np.float64)
    st = np.column_stack([np.full(len(ys), P[0]), ys, np.full(len(ys), P[2])])
    T = np.tile([0.0, 1.0, 0.0], (len(ys), 1))
    cen, per, _ = plane_sections(V, F, fm, st, T, np.full(len(ys), rmax))
    return cen[(per > 0) & np.isfinite(cen).all(1)]


def hip_from_profile(V, F, masks, prof, x0, p, leg_mask, crotch):
    """Hip centre from the thigh section just below the crotch (section 4.2, the
    crotch junction loop; rules in the local thigh radius, see JointParams).
    ``crotch``: ``(height, how)`` from :func:`crotch_height`."""
    cy, how = crotch
    ok = np.isfinite(prof.c).all(1)
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return prof.P[0].copy(), p.hip_confidence_fallback, "start of the leg centre line"
    i = idx[np.argmin(np.abs(prof.c[idx, 1] - (cy - p.hip_probe_m)))]
    c, r = prof.c[i].copy(), float(prof.r[i])
    # across: the centre of the area the horizontal plane cuts from this thigh at the
    # probe height (section 4.2: "the centre of each area that is cut at this height").
    # A cut normal to the local centre-line tangent tilts with the tangent, which is
    # noisy this close to the crotch junction (the centre moves between
    # triangulations of one body); the centre of an oblique cut of a tube still lies
    # on its axis, so a flexed or walking thigh is handled too.
    # The median over a few cuts 1 cm apart (one cut so close to the junction may
    # catch a sliver of the other side or of the perineum).
    hcs = horizontal_centres(V, F, masks["trunk"] | leg_mask, prof.P[i],
                              cy - p.hip_probe_m + np.asarray(p.hip_cut_offsets), x0, p.hip_cut_reach * r)
    if len(hcs):
        c[0], c[2] = np.median(hcs[:, 0]), np.median(hcs[:, 2])
    rise = p.hip_rise if how == "midplane" else p.hip_rise_fold
    q = np.array([c[0], cy + rise * r, c[2] - p.hip_depth_back * r])
    # depth: within the body section cut at the hip height on that side (section 4.2:
    # "the centre of each area that is cut at this height"), robust to a flexed or
    # walking thigh whose section centre leans forward
    side = masks["trunk"] | leg_mask
    for grow in p.hip_slab_growth:  # a coarse mesh has few vertices in the slab: widen it
        S = V[side & (np.abs(V[:, 1] - q[1]) < grow * p.hip_slab[1])
              & (np.abs(V[:, 0] - q[0]) < grow * p.hip_slab[0])]
        if len(S) >= p.hip_slab_min_vertices:
            break
    if len(S) >= p.hip_slab_min_vertices:
        zb, zf = float(S[:, 2].min()), float(S[:, 2].max())
        q[2] = zb + p.hip_depth_fraction * (zf - zb)
    at_probe = abs(prof.c[i, 1] - (cy - p.hip_probe_m)) < p.hip_probe_match
    conf = p.hip_confidence[0] if at_probe else p.hip_confidence[1]
    return q, conf, "thigh section below the crotch, raised into the pelvis"


def shoulder_from_profile(V, F, masks, arm, prof, elbow, p):
    """Shoulder centre from the armpit junction of the arm with the trunk (section 4.2).

    Two geometric rules, blended by the arm elevation (``shoulder_elevation``):

    * **Armpit loop** (lowered and A poses).  The loop of arm vertices on an edge with
      the trunk runs from the armpit up over the shoulder; its top (farthest along the
      upward direction perpendicular to the upper-arm line elbow -> loop centre) is
      where the top of the upper arm meets the shoulder.  The gleno-humeral joint lies
      ``shoulder_drop`` upper-arm radii under it, ``shoulder_along_arm`` radii up the
      arm from the loop's centroid, and front to back ``shoulder_front`` radii in front
      of the upper-arm centre line (a line fitted to the upper-arm sections).
    * **Chest wall** (T pose, raised arm).  With the arm elevated the arm tube ends
      lateral of the joint and the loop top slides onto the trapezius; the joint is the
      point of the upper-arm centre line (a line fitted to the upper-arm sections)
      ``shoulder_chest_offset`` lateral of the chest wall measured below the armpit.

    Returns ``(position (3,), confidence, source)``.
    """
    ok = np.isfinite(prof.c).all(1)
    k = min(int(np.flatnonzero(ok)[0]) if ok.any() else 0, len(prof.s) - 1)
    j0 = prof.c[k] if ok.any() else prof.P[0]
    u = j0 - elbow
    L = np.linalg.norm(u)
    if L < 1e-6:
        return j0, p.shoulder_confidence_fallback, "arm junction"
    u /= L
    r = float(np.median(prof.r[k:prof.index(prof.s[k] + p.upper_arm_radius_length)]))
    # the upper-arm centre line, fitted once: the loop point's depth and the chest rule
    line = upper_arm_line(prof, k, elbow, 1.0 if arm.startswith("l") else -1.0, p)
    E = face_edges(F)
    A = masks[arm]
    loop = np.unique(E[A[E[:, 0]] & masks["trunk"][E[:, 1]], 0])
    up = np.array([0.0, 1.0, 0.0])
    up = up - (up @ u) * u
    if loop.size < p.armpit_loop_min_vertices:
        return j0 + p.shoulder_inset * r * u, p.shoulder_confidence_inset, \
            "upper-arm line extended into the armpit junction"
    if np.linalg.norm(up) >= p.arm_min_tilt:
        up /= np.linalg.norm(up)
        # the loop's top (its highest vertex above the upper-arm line) gives the
        # height only; along the arm the joint is placed from the whole loop (its
        # centroid, shoulder_along_arm radii up the arm): the top of a loop that runs
        # flat over the shoulder slides along the arm and front to back between
        # triangulations
        h = (V[loop] - j0) @ up
        lc = V[loop].mean(0)
        q_loop = (lc + (h.max() - (lc - j0) @ up - p.shoulder_drop * r) * up
                  + p.shoulder_along_arm * r * u)
        if line is not None:
            # front to back: onto the upper-arm line (the loop centroid's depth follows
            # the label boundary), shoulder_front radii forward
            m, d = line
            w = np.cross(u, up)
            w /= max(float(np.linalg.norm(w)), 1e-12)
            front = np.array([0.0, 0.0, 1.0]) - d[2] * d
            pt = m + ((q_loop - m) @ d) * d + p.shoulder_front * r * front
            q_loop = q_loop + ((pt - q_loop) @ w) * w
    else:
        q_loop = j0 + p.shoulder_inset * r * u
    # arm elevation: 0 hanging, 90 horizontal, > 90 raised
    elev = float(np.degrees(np.arccos(np.clip(u[1], -1.0, 1.0))))
    e0, e1 = p.shoulder_elevation
    t = float(np.clip((elev - e0) / max(e1 - e0, 1e-6), 0.0, 1.0))
    w = t * t * (3.0 - 2.0 * t)
    # the chest rule needs a line that runs out sideways (_shoulder_from_chest: |x| >= 0.2);
    # a line fitted to sections still cut through the armpit junction can stand up steeper
    # than the arm: then the arm's own chord (the centre line's start -> ``elbow``) is used
    # (else a raised arm's provisional shoulder can jump to the loop rule under noise).
    lat = p.chest_line_min_lateral
    steep = line is not None and abs(line[1][0]) < lat and abs(u[0]) >= lat
    q_chest = _shoulder_from_chest(V, masks, arm, (j0, -u) if steep else line, loop, p) if w > 0 else None
    if q_chest is None:
        return q_loop, p.shoulder_confidence, "under the top of the armpit junction loop"
    q = (1.0 - w) * q_loop + w * q_chest
    src = "upper-arm line lateral of the chest wall" if w > 0.5 else "under the top of the armpit junction loop"
    return q, p.shoulder_confidence, src + (f" (blend {w:.2f}, arm elevation {elev:.0f} deg)" if 0 < w < 1 else "")


def upper_arm_line(prof, k, elbow, sg, p):
    """Straight line ``(point (3,), unit direction (3,))`` fitted to the upper arm's
    section centres (from the first measured station ``k`` over 60 % of the way to the
    ``elbow``), the direction's x of sign ``sg``; None with under three sections."""
    s_el = prof.s[int(np.argmin(np.linalg.norm(prof.P - elbow, axis=1)))]
    ok = np.isfinite(prof.c).all(1) & (prof.s >= prof.s[k]) & (prof.s <= s_el)
    C = prof.c[ok]
    C = C[: max(p.upper_arm_fit_min, int(p.upper_arm_fit_fraction * len(C)))]
    if len(C) < p.upper_arm_fit_min:
        return None
    m = C.mean(0)
    d = np.linalg.svd(C - m)[2][0]
    if d[0] * sg < 0:
        d = -d
    return m, d


def _shoulder_from_chest(V, masks, arm, line, loop, p):
    """Point of the upper-arm centre ``line`` (:func:`upper_arm_line`)
    ``shoulder_chest_offset`` lateral of the chest wall below the armpit, or None where
    the line or the wall is not measurable."""
    sg = 1.0 if arm.startswith("l") else -1.0
    if line is None:
        return None
    m, d = line
    if abs(d[0]) < p.chest_line_min_lateral:
        return None
    yb = float(V[loop, 1].min())
    a, b = p.shoulder_chest_band
    T = V[masks["trunk"]]
    band = T[(T[:, 1] < yb - a) & (T[:, 1] > yb - b) & (sg * T[:, 0] > 0)]
    if len(band) < p.chest_band_min_vertices:
        return None
    x = sg * (float((sg * band[:, 0]).max()) + p.shoulder_chest_offset)
    return m + ((x - m[0]) / d[0]) * d


def pool_shoulders(joints, x0, p):
    """Shoulders of a body whose upper arms are held alike (their directions, one
    mirrored, within ``shoulder_pool_deg``) are mirror images across the mid-plane
    ``x = x0``: each is moved to the mean of itself and the other mirrored (each side's
    place rests on the top of its arm/trunk label loop, which moves by an edge of the
    proxy from one triangulation to the next).  Returns the moved shoulders (name ->
    Joint; empty when they stay)."""
    if p.shoulder_pool_deg <= 0:
        return {}
    L, R = joints["l_shoulder"], joints["r_shoulder"]
    ul = unit(joints["l_elbow"].position - L.position)
    ur = unit(joints["r_elbow"].position - R.position) * np.array([-1.0, 1.0, 1.0])
    if np.degrees(np.arccos(np.clip(ul @ ur, -1.0, 1.0))) > p.shoulder_pool_deg:
        return {}
    mir = np.array([-1.0, 1.0, 1.0])
    ql = 0.5 * (L.position + (R.position - [x0, 0, 0]) * mir + [x0, 0, 0])
    qr = (ql - [x0, 0, 0]) * mir + [x0, 0, 0]
    return {key: Joint(q, J0.confidence, J0.kind, J0.source + " (mirror-averaged with the other side)",
                       J0.corrections) for key, q, J0 in (("l_shoulder", ql, L), ("r_shoulder", qr, R))}


def provisional_roots(body, profs, x0, hp, p):
    """The hips and provisional shoulders (upper-arm direction from the centre line, so
    that the upper segment of the proportion check starts at the joint, not at the
    loop): limb name -> ``(position (3,), confidence, source)``.  ``profs``: limb name
    -> its section profile; ``x0``: the mid-plane; ``hp``: HipParams, ``p``:
    ShoulderParams."""
    V, F, masks = body.V, body.F, body.masks
    roots = {}
    crotch = crotch_height(V, F, masks, x0, hp)
    for s in "lr":
        roots[f"{s}_leg"] = hip_from_profile(V, F, masks, profs[f"{s}_leg"], x0, hp, masks[f"{s}_leg"], crotch)
        pa = profs[f"{s}_arm"]
        ok = np.isfinite(pa.c).all(1)
        k0 = int(np.flatnonzero(ok)[0]) if ok.any() else 0
        below = pa.at(pa.s[k0] + p.upper_arm_probe)
        roots[f"{s}_arm"] = shoulder_from_profile(V, F, masks, f"{s}_arm", pa, below, p)
    return roots
