"""The mesh's edge graph with cached shortest-path distances (the annotation's geodesics)."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..geometry import dijkstra
from ..mesh import chord_graph, topology

__all__ = ["MeshGraph", "vertex_graph"]


class MeshGraph:
    """The mesh's edge graph (built once per call) and its shortest-path distances.

    Attributes
    ----------
    E : (e, 2) int64
    w : (e,) float
        Edge lengths.
    ptr, nbr : CSR rows of the edge neighbours (vertex -> neighbours)
    gptr, gnbr, gwt : CSR rows of :func:`core.mesh.chord_graph` (the edges and, across
        each edge, the chord of its two opposite vertices), on which distances run
    """

    def __init__(self, V, F):
        n = V.shape[0]
        topo = topology(np.ascontiguousarray(F, dtype=np.int64), n)
        self.E = E = topo[0]
        self.w = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
        self.ptr, self.nbr = topo[3], topo[4]
        G = chord_graph(V, F)
        self.gptr = G.indptr.astype(np.int64)
        self.gnbr = G.indices.astype(np.int64)
        self.gwt = G.data
        self._from_vertex = {}

    def dijkstra(self, sources):
        """Shortest-path distance over edges and chords from the nearest of ``sources``
        to every vertex ``(n,) float`` (inf if unreached): within 1.5 % of the geodesic,
        where edge paths alone are 8 % longer by an amount that varies with the
        triangulation.
        Distances from one vertex are kept (the tips are asked for several times)."""
        src = np.atleast_1d(np.asarray(sources, np.int64))
        if src.size != 1:
            return dijkstra(self.gptr, self.gnbr, self.gwt, src)
        key = int(src[0])
        if key not in self._from_vertex:
            self._from_vertex[key] = dijkstra(self.gptr, self.gnbr, self.gwt, src)
        return self._from_vertex[key].copy()


def vertex_graph(graph, mask):
    """The mesh edges between vertices of ``mask`` as a sparse adjacency (n, n)."""
    E = graph.E[mask[graph.E].all(1)]
    n = mask.shape[0]
    return sp.coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n))
