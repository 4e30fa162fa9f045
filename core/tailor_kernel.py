"""Tailor's numba kernels: the sphere regions' boundary loops of many vertices at many
radii at once, and the Poisson-disc subset of the analysed vertices (paper section 3;
:mod:`core.tailor` turns the loops into labels).

One best-first search per vertex runs over the vertex graph with the *bottleneck*
priority ``max(parent priority, |u - v|)``: the vertices popped with priority ``< r``
are exactly the connected component of ``{u : |u - v| < r}`` that contains ``v``, for
every ``r`` at once, so a single search up to ``r_max`` serves all radii.  For each
radius, faces with one or two inside corners give one curve segment between the exact
sphere/edge intersection points of their two crossing edges; union-find over the
crossing edges gives the loops, their lengths and length-weighted centroids.  The
geometry (counts, lengths, centroids, convexity) is computed here; the labels are a
cheap vectorised rule on top, so thresholds can be changed without recompiling
(:func:`core.tailor.classify`).
"""
from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["MAX_LOOPS", "NORMAL_CANCEL_RATIO", "region_loops", "spread_subset"]

#: (loops) Loops kept per (vertex, scale), the longest: enough to tell Table 1's 1, 2 and 3+ loops apart.
MAX_LOOPS = 3

#: (fraction of the region's area) A shorter summed normal cancels out: convexity along the vertex normal.
NORMAL_CANCEL_RATIO = 0.05


@nb.njit(cache=True, inline="always")
def _find(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@nb.njit(cache=True, inline="always")
def _crossing_slot(V, vx, vy, vz, r, a, b, ina, e, edge_slot, slot_edge, parent, spt, clen,
                   ccen, nslot):
    """Slot of crossing edge ``e`` = (a, b) at this radius, created on first use.

    Returns ``(slot, nslot)``; a new slot gets the exact sphere/edge intersection
    point ``|a + t (b - a) - v| = r`` with ``|a - v| < r <= |b - v|``.
    """
    s = edge_slot[e]
    if s >= 0:
        return s, nslot
    s = nslot
    edge_slot[e] = s
    slot_edge[s] = e
    parent[s] = s
    clen[s] = 0.0
    ccen[s, 0] = 0.0
    ccen[s, 1] = 0.0
    ccen[s, 2] = 0.0
    if not ina:
        a, b = b, a
    wx = V[a, 0] - vx
    wy = V[a, 1] - vy
    wz = V[a, 2] - vz
    ddx = V[b, 0] - V[a, 0]
    ddy = V[b, 1] - V[a, 1]
    ddz = V[b, 2] - V[a, 2]
    dd = ddx * ddx + ddy * ddy + ddz * ddz
    t = 0.0
    if dd > 0.0:
        wd = wx * ddx + wy * ddy + wz * ddz
        ww = wx * wx + wy * wy + wz * wz
        disc = wd * wd - dd * (ww - r * r)
        if disc < 0.0:
            disc = 0.0
        t = (-wd + np.sqrt(disc)) / dd
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
    spt[s, 0] = V[a, 0] + t * ddx
    spt[s, 1] = V[a, 1] + t * ddy
    spt[s, 2] = V[a, 2] + t * ddz
    return s, nslot + 1


@nb.njit(cache=True, nogil=True, parallel=True, error_model="numpy", boundscheck=False)
def region_loops(V, verts, adj_ptr, adj_idx, vf_ptr, inc_F, inc_E, border, vnraw, varea,
                   vnorm, radii, min_loop_ratio, m, n_chunks, block,
                   out_nloops, out_len, out_cen, out_conv, out_open, out_size):
    """Tailor's descriptors of the vertices ``verts`` at every radius (see the module).

    The mesh is given as CSR incidences: ``adj_ptr``/``adj_idx`` the vertex graph,
    ``vf_ptr`` the faces of each vertex as incidences, ``inc_F[j]``/``inc_E[j]`` the
    corners and side edges of the face of incidence ``j`` (stored contiguously so
    that the face scan of a vertex reads memory in order), ``border`` the edges with
    one face; ``vnraw``/``varea`` the area-weighted normal and area carried by each
    vertex, ``vnorm`` the unit vertex normals.  ``m`` faces; ``n_chunks`` parallel
    chunks take blocks of ``block`` consecutive rows round-robin.  Writes row ``i``
    (vertex ``verts[i]``), column ``k`` (radius ``radii[k]``) of ``out_nloops``
    (counted loops, not shorter than ``min_loop_ratio * 2 pi r``), ``out_len`` /
    ``out_cen`` (the :data:`MAX_LOOPS` longest loops' lengths and centroids),
    ``out_conv`` (convexity), ``out_open`` (a loop ends on a border) and
    ``out_size`` (region vertices).
    """
    n = V.shape[0]
    ne = border.shape[0]
    K = radii.shape[0]
    p = verts.shape[0]
    r2 = radii * radii
    n_blocks = (p + block - 1) // block
    for c in nb.prange(n_chunks):
        # per-thread scratch, allocated once per chunk and reset after each
        # vertex (only what was touched): no allocation in the vertex loop
        lev = np.full(n, K, np.int8)      # scale level: first k with u in region(k); K = outside
        head = np.empty(K, np.int32)      # per-level stacks (Dial's bucket queue)
        nxt = np.empty(n, np.int32)
        order = np.empty(n, np.int32)
        lcount = np.zeros(K + 1, np.int64)
        nacc = np.zeros((K, 3))
        aacc = np.zeros(K)
        # boundary faces of the region (corners on different levels)
        bf_c = np.empty((m, 3), np.int32)
        bf_e = np.empty((m, 3), np.int32)
        bf_l = np.empty((m, 3), np.int8)
        bcount = np.zeros(K + 1, np.int64)
        dcount = np.zeros(K + 1, np.int64)
        bfill = np.zeros(K + 1, np.int64)
        bface = np.empty(m * K, np.int32)
        # crossing edges of one radius (slots) and their union-find
        edge_slot = np.full(ne, -1, np.int32)
        slot_edge = np.empty(ne, np.int32)
        parent = np.empty(ne, np.int32)
        spt = np.empty((ne, 3))
        clen = np.empty(ne)
        ccen = np.empty((ne, 3))
        seg_slot = np.empty(m, np.int32)
        seg_len = np.empty(m)
        seg_mid = np.empty((m, 3))
        # blocks of consecutive rows (mesh-local vertices share cache lines),
        # dealt round-robin to the chunks for balance
        for blk in range(c, n_blocks, n_chunks):
            for row in range(blk * block, min(p, (blk + 1) * block)):
                v = verts[row]
                vx = V[v, 0]
                vy = V[v, 1]
                vz = V[v, 2]
                # ---- bottleneck search, pruned at r_max ----
                # The bottleneck priority max(parent, |u - v|) is only ever compared
                # with the radii, so it is quantised to the scale level and a bucket
                # queue replaces the heap: a vertex's first discovery is final because
                # levels are processed in increasing order and the priority is a max.
                # Hence once u is popped and its neighbours scanned, the levels of
                # all corners of u's faces are final and its faces can be listed.
                for k in range(K + 1):
                    lcount[k] = 0
                    dcount[k] = 0
                for k in range(K):
                    head[k] = -1
                    nacc[k, 0] = 0.0
                    nacc[k, 1] = 0.0
                    nacc[k, 2] = 0.0
                    aacc[k] = 0.0
                lev[v] = 0
                head[0] = v
                nxt[v] = -1
                nord = 0
                nbf = 0
                for L in range(K):
                    while head[L] >= 0:
                        u = head[L]
                        head[L] = nxt[u]
                        order[nord] = u
                        nord += 1
                        lcount[L] += 1
                        nacc[L, 0] += vnraw[u, 0]
                        nacc[L, 1] += vnraw[u, 1]
                        nacc[L, 2] += vnraw[u, 2]
                        aacc[L] += varea[u]
                        mixed = False  # u has a neighbour on a higher level (or outside)
                        for jj in range(adj_ptr[u], adj_ptr[u + 1]):
                            w = adj_idx[jj]
                            if lev[w] < K:
                                if lev[w] > L:
                                    mixed = True
                                continue
                            dx = V[w, 0] - vx
                            dy = V[w, 1] - vy
                            dz = V[w, 2] - vz
                            d2 = dx * dx + dy * dy + dz * dz
                            if d2 >= r2[K - 1]:
                                mixed = True
                                continue
                            lw = L
                            while r2[lw] <= d2:
                                lw += 1
                            if lw > L:
                                mixed = True
                            lev[w] = lw
                            nxt[w] = head[lw]
                            head[lw] = w
                        if not mixed:
                            continue
                        # faces crossed by some sphere (lo <= k < hi), listed once:
                        # from their first corner of the lowest level (branch-free:
                        # every face is written, only the accepted ones are kept)
                        for jj in range(vf_ptr[u], vf_ptr[u + 1]):
                            a0 = inc_F[jj, 0]
                            a1 = inc_F[jj, 1]
                            a2 = inc_F[jj, 2]
                            l0 = lev[a0]
                            l1 = lev[a1]
                            l2 = lev[a2]
                            lo = min(l0, min(l1, l2))
                            hi = max(l0, max(l1, l2))
                            first = a0 if l0 == lo else (a1 if l1 == lo else a2)
                            bf_c[nbf, 0] = a0
                            bf_c[nbf, 1] = a1
                            bf_c[nbf, 2] = a2
                            bf_l[nbf, 0] = l0
                            bf_l[nbf, 1] = l1
                            bf_l[nbf, 2] = l2
                            bf_e[nbf, 0] = inc_E[jj, 0]
                            bf_e[nbf, 1] = inc_E[jj, 1]
                            bf_e[nbf, 2] = inc_E[jj, 2]
                            ok = (lo == L) & (hi > L) & (first == u)
                            dcount[L] += ok   # difference array of the crossing counts
                            dcount[hi] -= ok
                            nbf += ok
                acc = 0
                for k in range(K):
                    acc += lcount[k]
                    out_size[row, k] = acc
                for k in range(1, K):
                    nacc[k, 0] += nacc[k - 1, 0]
                    nacc[k, 1] += nacc[k - 1, 1]
                    nacc[k, 2] += nacc[k - 1, 2]
                    aacc[k] += aacc[k - 1]
                # bucket the boundary faces by the radii that cross them
                # (bcount[k + 1] - bcount[k] = faces crossed at radius k)
                run = 0
                bcount[0] = 0
                for k in range(K):
                    run += dcount[k]
                    bcount[k + 1] = bcount[k] + run
                for k in range(K + 1):
                    bfill[k] = bcount[k]
                for i in range(nbf):
                    lo = min(bf_l[i, 0], min(bf_l[i, 1], bf_l[i, 2]))
                    hi = max(bf_l[i, 0], max(bf_l[i, 1], bf_l[i, 2]))
                    for k in range(lo, hi):
                        bface[bfill[k]] = i
                        bfill[k] += 1
                # ---- per radius: crossing edges, segments, loops ----
                for k in range(K):
                    r = radii[k]
                    nslot = 0
                    nseg = 0
                    any_open = False
                    for b in range(bcount[k], bcount[k + 1]):
                        i = bface[b]
                        a0 = bf_c[i, 0]
                        a1 = bf_c[i, 1]
                        a2 = bf_c[i, 2]
                        in0 = bf_l[i, 0] <= k
                        in1 = bf_l[i, 1] <= k
                        in2 = bf_l[i, 2] <= k
                        # exactly two sides cross: the ones whose ends differ
                        if in0 != in1:
                            e = bf_e[i, 0]
                            any_open |= border[e]
                            s0, nslot = _crossing_slot(V, vx, vy, vz, r, a0, a1, in0, e, edge_slot,
                                                       slot_edge, parent, spt, clen, ccen, nslot)
                            if in1 != in2:
                                e = bf_e[i, 1]
                                any_open |= border[e]
                                s1, nslot = _crossing_slot(V, vx, vy, vz, r, a1, a2, in1, e,
                                                           edge_slot, slot_edge, parent, spt,
                                                           clen, ccen, nslot)
                            else:
                                e = bf_e[i, 2]
                                any_open |= border[e]
                                s1, nslot = _crossing_slot(V, vx, vy, vz, r, a2, a0, in2, e,
                                                           edge_slot, slot_edge, parent, spt,
                                                           clen, ccen, nslot)
                        else:
                            e = bf_e[i, 1]
                            any_open |= border[e]
                            s0, nslot = _crossing_slot(V, vx, vy, vz, r, a1, a2, in1, e, edge_slot,
                                                       slot_edge, parent, spt, clen, ccen, nslot)
                            e = bf_e[i, 2]
                            any_open |= border[e]
                            s1, nslot = _crossing_slot(V, vx, vy, vz, r, a2, a0, in2, e, edge_slot,
                                                       slot_edge, parent, spt, clen, ccen, nslot)
                        ex = spt[s0, 0] - spt[s1, 0]
                        ey = spt[s0, 1] - spt[s1, 1]
                        ez = spt[s0, 2] - spt[s1, 2]
                        seg_slot[nseg] = s0
                        seg_len[nseg] = np.sqrt(ex * ex + ey * ey + ez * ez)
                        seg_mid[nseg, 0] = 0.5 * (spt[s0, 0] + spt[s1, 0])
                        seg_mid[nseg, 1] = 0.5 * (spt[s0, 1] + spt[s1, 1])
                        seg_mid[nseg, 2] = 0.5 * (spt[s0, 2] + spt[s1, 2])
                        nseg += 1
                        ra = _find(parent, s0)
                        rb = _find(parent, s1)
                        if ra != rb:
                            parent[rb] = ra
                    for g in range(nseg):
                        rt = _find(parent, seg_slot[g])
                        Lg = seg_len[g]
                        clen[rt] += Lg
                        ccen[rt, 0] += Lg * seg_mid[g, 0]
                        ccen[rt, 1] += Lg * seg_mid[g, 1]
                        ccen[rt, 2] += Lg * seg_mid[g, 2]
                    # the three longest loops; count the significant ones
                    lmin = min_loop_ratio * 2.0 * np.pi * r
                    t0 = -1
                    t1 = -1
                    t2 = -1
                    nl = 0
                    for s in range(nslot):
                        edge_slot[slot_edge[s]] = -1
                        if parent[s] != s:
                            continue
                        Ls = clen[s]
                        if Ls >= lmin and Ls > 0.0:
                            nl += 1
                        if t0 < 0 or Ls > clen[t0]:
                            t2 = t1
                            t1 = t0
                            t0 = s
                        elif t1 < 0 or Ls > clen[t1]:
                            t2 = t1
                            t1 = s
                        elif t2 < 0 or Ls > clen[t2]:
                            t2 = s
                    out_nloops[row, k] = nl
                    out_open[row, k] = any_open
                    for q in range(MAX_LOOPS):
                        s = t0 if q == 0 else (t1 if q == 1 else t2)
                        if s >= 0 and clen[s] >= lmin and clen[s] > 0.0:
                            Ls = clen[s]
                            out_len[row, k, q] = Ls
                            out_cen[row, k, q, 0] = ccen[s, 0] / Ls
                            out_cen[row, k, q, 1] = ccen[s, 1] / Ls
                            out_cen[row, k, q, 2] = ccen[s, 2] / Ls
                        else:
                            out_len[row, k, q] = 0.0
                            out_cen[row, k, q, 0] = 0.0
                            out_cen[row, k, q, 1] = 0.0
                            out_cen[row, k, q, 2] = 0.0
                    # convexity against the main (longest) loop
                    if t0 >= 0 and clen[t0] > 0.0:
                        cx = ccen[t0, 0] / clen[t0]
                        cy = ccen[t0, 1] / clen[t0]
                        cz = ccen[t0, 2] / clen[t0]
                        nx = nacc[k, 0]
                        ny = nacc[k, 1]
                        nz = nacc[k, 2]
                        nn = np.sqrt(nx * nx + ny * ny + nz * nz)
                        if nn <= NORMAL_CANCEL_RATIO * aacc[k] or nn == 0.0:
                            # region normals cancel (nearly closed region): vertex normal
                            nx = vnorm[v, 0]
                            ny = vnorm[v, 1]
                            nz = vnorm[v, 2]
                            nn = 1.0
                        out_conv[row, k] = ((vx - cx) * nx + (vy - cy) * ny + (vz - cz) * nz) / (nn * r)
                    elif nslot == 0:
                        out_conv[row, k] = 1.0  # whole closed shell inside the sphere
                    else:
                        out_conv[row, k] = 0.0
                # ---- reset per-vertex state ----
                for i in range(nord):
                    lev[order[i]] = K


@nb.njit(cache=True, nogil=True)
def spread_subset(V, adj_ptr, adj_idx, spacing):
    """Greedy Poisson-disc subset over the mesh graph, in vertex order.

    A vertex is taken when no taken vertex reaches it; a taken vertex ``v``
    reaches the vertices of its graph component of ``{u : |u - v| < spacing}``
    (searched through the mesh, so that thin parts lying side by side, like
    fingers, do not share samples).  Returns the taken vertices (increasing)
    and, per vertex, the nearest taken vertex that reaches it (itself if taken;
    ties go to the earlier one).
    """
    n = V.shape[0]
    s2 = spacing * spacing
    owner = np.full(n, -1, np.int32)
    best = np.full(n, np.inf)
    mark = np.full(n, -1, np.int32)
    stack = np.empty(n, np.int32)
    taken = np.empty(n, np.int32)
    nt = 0
    for v in range(n):
        if owner[v] >= 0:
            continue
        taken[nt] = v
        nt += 1
        owner[v] = v
        best[v] = 0.0
        mark[v] = v
        stack[0] = v
        top = 1
        while top > 0:
            top -= 1
            u = stack[top]
            for jj in range(adj_ptr[u], adj_ptr[u + 1]):
                w = adj_idx[jj]
                if mark[w] == v:
                    continue
                dx = V[w, 0] - V[v, 0]
                dy = V[w, 1] - V[v, 1]
                dz = V[w, 2] - V[v, 2]
                d2 = dx * dx + dy * dy + dz * dz
                if d2 >= s2:
                    continue
                mark[w] = v
                if d2 < best[w]:
                    best[w] = d2
                    owner[w] = v
                stack[top] = w
                top += 1
    return taken[:nt].copy(), owner
