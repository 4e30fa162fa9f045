"""Plumber: decomposition of a surface into tubes and blobs (paper section 3).

Plumber (Mortara et al., ACM Solid Modeling 2004; NOTES.md section 2) works
fine-to-coarse over the Tailor scales.  At each scale ``r`` the Tailor *Limb*
vertices (two boundary loops of the sphere neighbourhood: a tube-like
neighbourhood) are seeds.  A seed gives a first reliable cross-section: the
sphere of radius ``r`` centred on the tube centre next to the seed (the mean of
the seed's two Tailor loop barycentres) cuts the tube in two loops.  Each loop
is then swept outwards: a new sphere is centred on the loop's barycentre, its
intersection with the surface (the connected piece inside the sphere that
continues the previous section) has a backward loop (the section just left) and
a forward loop (the next section), and so on.  The sweep stops when

* the loop count changes: 1 loop = a cap is reached, 3+ = a branching;
* the section widens into a body (the forward loop is much longer than the
  section just left, or nearly as long as the sphere's own great circle, so the
  sphere no longer cuts a tube);
* the sweep would enter a tube already built (fine-to-coarse: small tubes first).

The union of the accepted pieces is a tube; its axis is the polyline of the
loop barycentres and its cross-sections are the loop lengths.  What is left
are blobs.  The shape graph joins segments that share a mesh edge; a *cap* is
a blob adjacent to exactly one tube.

(reconstructed) End refinement: a sphere of the scale radius stops about
``sqrt(r^2 - rho^2)`` before the place where the tube meets the body (it
catches the body first), so when a sweep stops it retries the step with
smaller spheres, down to ``end_refine_factor`` times the tube radius, whose
intersections are nearly planar cuts; the tube ends where even those fail.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import SkelexError
from .sphere_cut import Cut, CutMesh, label_components, sphere_cut
from .sphere_cut import cut as _cut
from .volumes import closed_volume, segment_volumes

__all__ = ["PlumberParams", "Segment", "Segmentation", "segment", "sphere_cut", "closed_volume", "Cut", "CutMesh"]

_LIMB = 5  # core.tailor.LIMB (literal: no import of the Tailor module needed)


@dataclass(frozen=True)
class PlumberParams:
    """Thresholds of the Plumber segmentation (paper section 3; NOTES.md section 2).

    The NOTES mark the stopping thresholds and the merging of scales as reconstructed;
    the reasons and the tuning history of each value are in
    ``docs/tuning/plumber_tailor_pipeline.md``.
    """

    min_loop_ratio: float = 0.04
    """(fraction of 2 pi r) Shorter loops are not counted: scan noise grazing the sphere (as in Tailor)."""

    widen_ratio: float = 1.45
    """(loop length ratio) Stop where the forward loop exceeds the last section by this: a body (NOTES 2)."""

    body_ratio: float = 0.92
    """(fraction of 2 pi r) Stop at a forward loop this long: the sphere lies on a body, not in a tube."""

    max_taper: float = 1.0
    """(dL/ds, section length per axis length) Stop where the section grows faster (~9 deg cone)."""

    max_turn_deg: float = 75.0
    """(degrees) Stop where the axis turns more between two steps: no longer the same tube."""

    sweep_radius_factor: float = 1.6
    """(tube radii L / 2 pi) Radius of the sweeping spheres: they follow a tapering or widening tube."""

    end_refine_factor: float = 1.3
    """(tube radii) Radius of the retried spheres where a sweep stops, to reach the body; 0 = off."""

    min_seed_vertices: int = 3
    """(vertices) Smaller seed regions (connected Limb vertices of one scale) are noise."""

    min_tube_aspect: float = 0.6
    """(mean diameters, mean section / pi) Shorter sweeps are no tube."""

    max_steps: int = 400
    """(steps) Safety bound on the sweep steps in one direction."""

    min_blob_vertices: int = 4
    """(vertices) Smaller blobs merge into their neighbour: slivers between tubes are no body part."""

    blob_merge_passes: int = 3
    """(passes) Rounds of the small-blob merging (a merge may leave another blob small)."""

    seed_loop_ratio: float = 0.6
    """(min/max loop length) Tailor's Limb test (limb_length_ratio) redone at the seed's tube centre."""

    seed_tries: int = 3
    """(vertices) Seed vertices tried per seed region before giving up on it."""

    seed_free_fraction: float = 0.5
    """(fraction of the region) A seed region with fewer free vertices was swallowed by another tube."""

    seed_owned_fraction: float = 0.5
    """(fraction of the piece) A seed piece more inside finer tubes is no new tube (fine to coarse, section 3)."""

    tube_overlap_vertices: int = 2
    """(vertices) A step stops ("tube") past this many and tube_overlap_fraction of another tube's vertices."""

    tube_overlap_fraction: float = 0.02
    """(fraction of the piece) See tube_overlap_vertices: a graze of another tube is tolerated."""


@dataclass(frozen=True)
class Segment:
    """One node of the shape graph.

    Attributes
    ----------
    id : int
        Index in ``Segmentation.segments``.
    kind : str
        ``'tube'`` or ``'blob'``.
    vertices : (k,) int64
        Mesh vertices of the segment.
    axis : (p, 3) float or None
        Tube centre line (loop barycentres), ordered from one end to the other.
    sections : (p,) float or None
        Cross-section (loop) length at each axis point.
    length : float
        Axis length (tubes); 0 for blobs.
    volume : float
        Enclosed volume of the segment with its boundary loops closed by fans.
    scale : float
        Tailor radius the tube was found at (0 for blobs).
    """

    id: int
    kind: str
    vertices: np.ndarray
    axis: np.ndarray | None
    sections: np.ndarray | None
    length: float
    volume: float
    scale: float
    end_reasons: tuple = ()
    """Why the sweep stopped at each end of a tube ('cap', 'branch', 'widen',
    'tube', 'turn', 'lost', 'max_steps')."""

    @property
    def section_min(self):
        return float(self.sections.min()) if self.sections is not None else 0.0

    @property
    def section_max(self):
        return float(self.sections.max()) if self.sections is not None else 0.0

    @property
    def section_mean(self):
        return float(self.sections.mean()) if self.sections is not None else 0.0


@dataclass(frozen=True)
class Segmentation:
    """Tubes, blobs and their shape graph (paper section 4.1).

    Attributes
    ----------
    segment_of_vertex : (n,) int64
        Segment id of every vertex (every vertex belongs to exactly one segment).
    segments : tuple of Segment
    adjacency : tuple of (int, int)
        Pairs ``i < j`` of segments that share a mesh edge.
    warnings : tuple of str
    """

    segment_of_vertex: np.ndarray
    segments: tuple
    adjacency: tuple
    warnings: tuple = field(default_factory=tuple)

    def neighbours(self, i):
        """Ids of the segments adjacent to segment ``i`` (sorted)."""
        return sorted({b for a, b in self.adjacency if a == i} | {a for a, b in self.adjacency if b == i})

    @property
    def tubes(self):
        return [s for s in self.segments if s.kind == "tube"]

    @property
    def blobs(self):
        return [s for s in self.segments if s.kind == "blob"]

    def caps(self):
        """Blobs adjacent to exactly one tube (paper section 4.1)."""
        out = []
        for s in self.blobs:
            nb = self.neighbours(s.id)
            if sum(self.segments[j].kind == "tube" for j in nb) == 1 and len(nb) == 1:
                out.append(s)
        return out


# --------------------------------------------------------------------------- #
# the sweep
# --------------------------------------------------------------------------- #


def _turn_ok(prev_c, cur_c, next_c, cos_max):
    u = cur_c - prev_c
    w = next_c - cur_c
    nu, nw = np.linalg.norm(u), np.linalg.norm(w)
    if nu < 1e-12 or nw < 1e-12:
        return False
    return float(u @ w) / (nu * nw) >= cos_max


def _sweep(M, owner, tid, prev_c, loop_c, loop_len, loop_verts, prev_piece, r, p):
    """Sweep one direction from a loop; returns (centres, lengths, pieces, reason).

    A step is refused when its piece reaches vertices already owned by a tube
    (another one, or this tube's other half on a closed ring) other than those
    of the piece just left.
    """
    cos_max = np.cos(np.radians(p.max_turn_deg))
    centres, lengths, pieces = [], [], []
    reason = "max_steps"
    refined = False
    for _ in range(p.max_steps):
        rho = loop_len / (2.0 * np.pi)
        # the sphere follows the tube: a fixed multiple of the section's radius
        r_cur = (p.end_refine_factor if refined else p.sweep_radius_factor) * rho
        cut = _cut(M, loop_c, r_cur, loop_verts, p.min_loop_ratio * 2.0 * np.pi * r_cur)
        why = None
        if cut is None:
            why = "lost"
        else:
            o = owner[cut.piece]
            pm = M.vertex_mark
            pm[prev_piece] = True
            taken = (o >= 0) & ~pm[cut.piece]
            pm[prev_piece] = False
            if taken.sum() > max(p.tube_overlap_vertices, p.tube_overlap_fraction * cut.piece.size):
                why = "tube"
            elif len(cut.lengths) == 1 or len(cut.lengths) == 0:
                why = "cap"
            elif len(cut.lengths) >= 3:
                why = "branch"
            else:
                d = np.linalg.norm(cut.centroids - prev_c, axis=1)
                back = int(np.argmin(d))
                fwd = 1 - back
                Lf, cf = cut.lengths[fwd], cut.centroids[fwd]
                step = np.linalg.norm(cf - loop_c)
                if (Lf > p.widen_ratio * loop_len or Lf > p.body_ratio * 2.0 * np.pi * r_cur
                        or (Lf - loop_len) > p.max_taper * step):
                    why = "widen"
                elif not _turn_ok(prev_c, loop_c, cf, cos_max):
                    why = "turn"
        if why is not None:
            if not refined and 0 < p.end_refine_factor < p.sweep_radius_factor:
                refined = True  # (reconstructed) end refinement with nearly planar cuts
                continue
            reason = why
            break
        centres.append(loop_c)
        lengths.append(loop_len)
        pieces.append(cut.piece)
        prev_c = loop_c
        loop_c, loop_len, loop_verts = cf, Lf, cut.loop_vertices[fwd]
        prev_piece = cut.piece
        owner[prev_piece[owner[prev_piece] < 0]] = tid
    # the last loop reached is the tube's end section
    centres.append(loop_c)
    lengths.append(loop_len)
    return centres, lengths, pieces, reason


def _polyline_length(P):
    return float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum()) if len(P) > 1 else 0.0


def _try_seed(M, owner, tid, v, c0, r, p):
    """Build a tube from the sphere S(c0, r) around seed vertex ``v``; None if it fails."""
    cut = _cut(M, c0, r, np.array([v]), p.min_loop_ratio * 2.0 * np.pi * r)
    if cut is None or len(cut.lengths) != 2:
        return None
    if cut.lengths[1] < p.seed_loop_ratio * cut.lengths[0]:
        return None  # a cone (a junction), not a cylinder: not a reliable first section
    if np.mean(owner[cut.piece] >= 0) > p.seed_owned_fraction:
        return None  # mostly inside a tube built at a finer scale
    if cut.lengths.max() > p.body_ratio * 2.0 * np.pi * r:
        return None
    free = cut.piece[owner[cut.piece] < 0]
    owner[free] = tid
    halves = []
    for i in (0, 1):
        cen, ln, pcs, why = _sweep(M, owner, tid, c0, cut.centroids[i], cut.lengths[i],
                                   cut.loop_vertices[i], cut.piece, r, p)
        halves.append((cen, ln, pcs, why))
    axis = np.array(halves[0][0][::-1] + halves[1][0])
    sec = np.array(halves[0][1][::-1] + halves[1][1])
    length = _polyline_length(axis)
    diam = sec.mean() / np.pi
    if length < p.min_tube_aspect * diam:
        owner[owner == tid] = -1
        return None
    return axis, sec, length, (halves[0][3], halves[1][3])


def _validate(V, F, tailor_result):
    try:
        V = np.asarray(V, dtype=np.float64)
        F = np.asarray(F)
    except (TypeError, ValueError) as exc:
        raise SkelexError(f"plumber: the mesh arrays are not numeric ({exc})") from None
    if V.ndim != 2 or V.shape[1] != 3 or V.shape[0] < 4:
        raise SkelexError(f"plumber: vertices must have shape (n, 3) with n >= 4, got {V.shape}")
    if F.ndim != 2 or F.shape[1] != 3 or F.shape[0] < 4 or not np.issubdtype(F.dtype, np.integer):
        raise SkelexError(f"plumber: faces must be an (m, 3) integer array of triangles, got {F.shape}")
    F = F.astype(np.int64)
    if F.min() < 0 or F.max() >= V.shape[0]:
        raise SkelexError("plumber: face indices out of range")
    if not np.all(np.isfinite(V)):
        raise SkelexError("plumber: vertices contain NaN or infinite coordinates")
    if tailor_result is None or not hasattr(tailor_result, "labels"):
        raise SkelexError("plumber: the Tailor result is missing (run tailor() first)")
    lab = np.asarray(tailor_result.labels)
    if lab.ndim != 2 or lab.shape[0] != V.shape[0]:
        raise SkelexError(
            f"plumber: the Tailor labels have shape {lab.shape}; expected one row per vertex ({V.shape[0]})")
    return V, F


def segment(V, F, tailor_result, params=None):
    """Decompose the mesh into tubes and blobs (Plumber, paper section 3).

    Parameters
    ----------
    V : (n, 3) float
        Analysis mesh (canonical frame, metres).
    F : (m, 3) int
        Consistently oriented triangles.
    tailor_result : core.tailor.TailorResult
        Tailor labels and loops of every vertex at every scale (``n`` rows).
    params : PlumberParams, optional

    Returns
    -------
    Segmentation

    Raises
    ------
    SkelexError
        Bad arrays or a Tailor result that does not match the mesh.
    """
    p = params or PlumberParams()
    V, F = _validate(V, F, tailor_result)
    n = V.shape[0]
    M = CutMesh(V, F)
    radii = np.asarray(tailor_result.radii, np.float64)
    labels = np.asarray(tailor_result.labels)
    lens = np.asarray(tailor_result.loop_lengths, np.float64)
    cents = np.asarray(tailor_result.loop_centroids, np.float64)
    owner = np.full(n, -1, np.int64)
    tubes = []  # (axis, sections, length, scale, reasons)
    for k in np.argsort(radii):  # fine to coarse (paper section 3)
        r = float(radii[k])
        limb = (labels[:, k] == _LIMB) & (owner < 0)
        if limb.sum() < p.min_seed_vertices:
            continue
        comp = label_components(M.adj_ptr, M.adj_nbr, limb)
        sizes = np.bincount(comp[limb])
        for cid in np.argsort(-sizes, kind="stable"):
            if sizes[cid] < p.min_seed_vertices:
                break
            members = np.flatnonzero((comp == cid) & (owner < 0))
            if members.size < max(p.min_seed_vertices, int(sizes[cid] * p.seed_free_fraction)):
                continue  # mostly swallowed by a tube built from another seed
            # most cylindrical seeds first: two loops of most similar length
            q = lens[members, k, 1] / np.maximum(lens[members, k, 0], 1e-12)
            order = members[np.argsort(-q, kind="stable")]
            for v in order[: p.seed_tries]:
                c0 = 0.5 * (cents[v, k, 0] + cents[v, k, 1])
                tid = len(tubes)
                res = _try_seed(M, owner, tid, v, c0, r, p)
                if res is not None:
                    tubes.append(res + (r,))
                    break
    return _assemble(M, owner, tubes, p)


def _assemble(M, owner, tubes, p):
    """Blobs from the leftover vertices, small-blob merging, volumes and the graph."""
    F, E = M.F, M.E
    seg = owner.copy()
    nt = len(tubes)
    free = seg < 0
    seg[free] = nt + label_components(M.adj_ptr, M.adj_nbr, free)[free]
    # merge tiny blobs into the neighbour sharing most edges with them
    warnings = []
    for _ in range(p.blob_merge_passes):
        ids, counts = np.unique(seg, return_counts=True)
        small = ids[(counts < p.min_blob_vertices) & (ids >= nt)]
        if small.size == 0:
            break
        for s in small:
            vs = np.flatnonzero(seg == s)
            m = np.isin(E[:, 0], vs) ^ np.isin(E[:, 1], vs)
            other = np.where(np.isin(E[m, 0], vs), seg[E[m, 1]], seg[E[m, 0]])
            if other.size:
                seg[vs] = np.bincount(other).argmax()
    # renumber: tubes first (kept order), then blobs
    used = np.unique(seg)
    remap = np.full(seg.max() + 1, -1, np.int64)
    remap[used] = np.arange(used.size)
    seg = remap[seg]
    # face -> segment by majority of corners (ties: first corner)
    fs = seg[F]
    fseg = np.where(fs[:, 1] == fs[:, 2], fs[:, 1], fs[:, 0])
    vols = segment_volumes(M, fseg, used.size)
    order = np.argsort(seg, kind="stable")
    bounds = np.searchsorted(seg[order], np.arange(used.size + 1))
    segments = []
    for new_id, old in enumerate(used):
        verts = order[bounds[new_id]:bounds[new_id + 1]]
        vol = float(vols[new_id])
        if old < nt:
            axis, sec, length, reasons, scale = tubes[old]
            segments.append(Segment(new_id, "tube", verts, axis, sec, length, vol, scale, reasons))
        else:
            segments.append(Segment(new_id, "blob", verts, None, None, 0.0, vol, 0.0))
    a, b = seg[E[:, 0]], seg[E[:, 1]]
    d = a != b
    pairs = np.unique(np.stack([np.minimum(a[d], b[d]), np.maximum(a[d], b[d])], 1), axis=0)
    adjacency = tuple((int(i), int(j)) for i, j in pairs)
    return Segmentation(seg, tuple(segments), adjacency, tuple(warnings))
