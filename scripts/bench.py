#!/usr/bin/env python
"""Time each stage of the extraction (median of several runs); never gates CI.

    python scripts/bench.py [--runs N] [--mesh MESH ...] [--sizes 20000,100000,300000,1000000]

Default: the bundled sample body and the 100K-vertex dev scan.  ``--sizes``
adds bodies made by subdividing the sample (for the growth table).
"""
import argparse
import os
import statistics
import sys
import time

import numpy as np

import _common


def _time_extract(V, F, runs):
    from core import pipeline

    pipeline.extract(V, F)  # warm-up (JIT compilation, caches)
    per = {}
    for _ in range(runs):
        r = pipeline.extract(V, F)
        for k, v in r.timings_s.items():
            per.setdefault(k, []).append(v)
    return {k: statistics.median(v) for k, v in per.items()}


def subdivided(V, F, target):
    """Loop-free midpoint subdivision of the sample body until about ``target`` vertices."""
    import trimesh

    m = trimesh.Trimesh(V, F, process=False)
    while len(m.vertices) < target:
        v, f = trimesh.remesh.subdivide(m.vertices, m.faces)
        m = trimesh.Trimesh(v, f, process=False)
    return np.asarray(m.vertices), np.asarray(m.faces)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--mesh", nargs="*")
    ap.add_argument("--sizes", default="")
    args = ap.parse_args(argv)
    from core import mesh_io

    meshes = args.mesh or [_common.SAMPLE,
                           os.path.join(_common.DEFAULT_BODIES, "dev11_m_avg_armslow_scan100k.ply")]
    cases = []
    for m in meshes:
        if os.path.exists(m):
            V, F = mesh_io.load_mesh(m)
            cases.append((os.path.basename(m), V, F))
    if args.sizes:
        V0, F0 = mesh_io.load_mesh(_common.SAMPLE)
        for s in [int(x) for x in args.sizes.split(",") if x]:
            V, F = subdivided(V0, F0, s)
            cases.append((f"sample x{len(V) // 1000}K", V, F))
    rows = []
    for name, V, F in cases:
        t = time.perf_counter()
        med = _time_extract(V, F, args.runs)
        rows.append((name, len(V), med))
        print(f"... {name}: {time.perf_counter() - t:.1f} s", file=sys.stderr)
    stages = []
    for _, _, med in rows:
        for k in med:
            if k not in stages:
                stages.append(k)
    print(f"median of {args.runs} runs (s), after a warm-up run")
    print(f"{'mesh':34s} {'verts':>8s} " + " ".join(f"{s:>9s}" for s in stages))
    for name, n, med in rows:
        print(f"{name:34s} {n:8d} " + " ".join(f"{med.get(s, float('nan')):9.3f}" for s in stages))
    return 0


if __name__ == "__main__":
    sys.exit(main())
