#!/usr/bin/env python
"""Time the Tailor stage (all default radii, every vertex) at several mesh sizes.

    python scripts/bench_tailor.py [--runs 5] [--mesh MESH] [--sizes 5000,10000,20000,40000]
                                   [--threads N]

Each size is made from the mesh by decimation (``fast_simplification``) or by
midpoint subdivision (``trimesh.remesh.subdivide``) followed by decimation to the
target.  After one warm-up call (JIT compilation / cache load) ``tailor()`` is run
``--runs`` times; the table gives the median and minimum wall time and the median
CPU time (``time.process_time``, all threads).  The machine may be shared: a CPU
time close to the wall time means only one core was free.  Never gates CI.
"""
import argparse
import os
import statistics
import time

import numpy as np

import _common

DEFAULT_MESH = os.path.join(_common.DEFAULT_BODIES, "dev12_m_muscular_A_scan20k.ply")
#: A remade mesh is decimated when it has more than this factor of its target vertices (ratio).
RESIZE_SLACK = 1.02


def resized(V, F, target):
    """The mesh with about ``target`` vertices (decimated, or subdivided then decimated)."""
    import fast_simplification
    import trimesh

    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    while len(V) < target:
        V, F = trimesh.remesh.subdivide(V, F)
    if len(V) > RESIZE_SLACK * target:
        V, F = fast_simplification.simplify(V, F, target_reduction=1.0 - target / len(V))
    return np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)


def time_tailor(V, F, runs):
    from core import tailor as T

    T.tailor(V, F)  # warm-up: JIT compile or cache load
    wall, cpu = [], []
    for _ in range(runs):
        t0, c0 = time.perf_counter(), time.process_time()
        T.tailor(V, F)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), min(wall), statistics.median(cpu)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--mesh", default=DEFAULT_MESH)
    ap.add_argument("--sizes", default="5000,10000,20000,40000",
                    help="vertex counts ('0' = the mesh as loaded)")
    ap.add_argument("--threads", type=int, default=0, help="numba threads (0 = all)")
    args = ap.parse_args(argv)
    import numba

    from core import mesh_io

    if args.threads:
        numba.set_num_threads(args.threads)
    V0, F0 = mesh_io.load_mesh(args.mesh)
    print(f"mesh {os.path.basename(args.mesh)}: {len(V0)} vertices; "
          f"{numba.get_num_threads()} threads, median of {args.runs} runs")
    print(f"{'vertices':>9} {'faces':>8} {'wall med s':>11} {'wall min s':>11} {'cpu med s':>10}")
    for s in [int(x) for x in args.sizes.split(",") if x]:
        V, F = (V0, F0) if s == 0 else resized(V0, F0, s)
        w, wmin, c = time_tailor(V, F, args.runs)
        print(f"{len(V):>9} {len(F):>8} {w:>11.3f} {wmin:>11.3f} {c:>10.3f}", flush=True)


if __name__ == "__main__":
    main()
