#!/usr/bin/env python
"""Time each stage of the extraction (median of several runs); never gates CI.

    python scripts/bench.py [--runs N] [--mesh MESH ...] [--sizes 20000,100000,300000,1000000]
    python scripts/bench.py --scale 20000,100000,300000,1000000 [--runs 3]
    python scripts/bench.py --scale-bodies [ID ...] [--scale 20000,1000000] [--jobs 2] [--no-shuffle]

Default: the bundled sample body (13.4K vertices, analysed without a proxy), the
20K-vertex dev scan (on its 12K proxy) and the 100K-vertex dev scan.  ``--sizes``
adds bodies made by subdividing the sample (for the growth table).
``--scale-bodies`` remakes dev bodies (default: the clean ones) at each size of
``--scale`` (default 20000,1000000) by subdivision and uniform re-clustering, and
prints, per body, the joint shifts against the first size and the limb-joint error
against the body's ground truth at each size.  The remakes of one body come out of
the same clustering of the same subdivided mesh, so they would share their vertex and
face order, which flatters the shift (the decimation collapses edges in face order);
each gets a seeded random order of its own, as two scans of one person would have
(``--no-shuffle``: the shared order; the analysis renumbers the body in an order of its
geometry, so either gives the same figures).  The first size is also remade at 1.2 times
that size: another triangulation at about the same resolution, whose joint shift is the
method's repeatability floor, against which the shifts across sizes read.
"""
import argparse
import os
import statistics
import sys
import time

import numpy as np

import _common
from core import evaluation as ev  # noqa: E402
from core.evaluation import LIMB_JOINTS  # noqa: E402  (the 12 limb joints of the evaluation's limb mean)


#: Issue 8's targets on this machine type (the bench prints whether they are met).
TARGET_20K_S = 1.0
TARGET_1M_S = 60.0
TARGET_1M_GB = 6.0
TARGET_SHIFT_CM = 0.5

#: The scale-bodies floor: the first size remade at this factor of it (another
#: triangulation at about the same resolution).
FLOOR_FACTOR = 1.2
FLOOR = "floor"


#: The host check: seconds of a 10M-step pure-Python loop on this machine type at full
#: speed (s; the printed ratio says how far the timings stand from a full-speed run, the
#: targets are judged on the raw timings; measurements: docs/tuning/evaluation.md).
HOST_LOOP_REFERENCE_S = 0.70


_HOST_LOOP = compile("s = 0\nfor i in range(10000000): s += i\n", "<host loop>", "exec")


def host_loop_s():
    """Seconds of a 10M-step pure-Python loop at module level (as ``python -c "s=0; for
    i in range(10000000): s+=i"`` runs it), best of 3: the host's current speed."""
    best = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        exec(_HOST_LOOP, {})
        best = min(best, time.perf_counter() - t)
    return best


def _host_line(when):
    h = host_loop_s()
    return (f"host ({when}): a 10M-step Python loop took {h:.2f} s, {h / HOST_LOOP_REFERENCE_S:.1f}x the "
            f"{HOST_LOOP_REFERENCE_S:.2f} s of this machine type at full speed")


def _time_extract(V, F, runs):
    from core import pipeline

    pipeline.extract(V, F)  # warm-up (JIT compilation, caches)
    per = {}
    for _ in range(runs):
        r = pipeline.extract(V, F)
        for k, v in r.timings_s.items():
            per.setdefault(k, []).append(v)
    return {k: statistics.median(v) for k, v in per.items()}


def end_to_end(path, out_dir):
    """Load, analyse, skeleton, core weights (solved on the proxy, carried to every
    vertex), save: the bpy-free scan job.  Returns per-step seconds and peak RSS."""
    import resource

    import scipy.sparse as sp

    from core import mesh_io, pipeline, weights

    t0 = time.perf_counter()
    steps = {}
    t = time.perf_counter()
    V, F = mesh_io.load_mesh(path)
    steps["load"] = time.perf_counter() - t
    t, c = time.perf_counter(), time.process_time()
    r = pipeline.extract(V, F)
    steps["analyse"] = time.perf_counter() - t
    steps["analyse_cpu"] = time.process_time() - c
    t = time.perf_counter()
    prep = r.prepared
    sk = r.skeleton
    P = prep.frame.to_canonical(sk.positions)
    names = list(sk.names)
    par = [(-1 if p is None else names.index(p)) for p in sk.parents]
    bones = [None if k == "site" else n for n, k in zip(names, sk.kinds)]
    W, cols = weights.solve_weights(prep.proxy_V, prep.proxy_F, P, par, bones,
                                    parts=np.asarray(r.annotation.parts), max_influences=4)
    W = sp.csr_matrix(W)[prep.proxy_of_input]
    steps["weights"] = time.perf_counter() - t
    t = time.perf_counter()
    os.makedirs(out_dir, exist_ok=True)
    mesh_io.write_json(os.path.join(out_dir, "skeleton.json"), r.to_json())
    mesh_io.write_npy(os.path.join(out_dir, "labels.npy"), r.parts.astype(np.int16))
    sp.save_npz(os.path.join(out_dir, "weights.npz"), W.astype(np.float32))
    steps["save"] = time.perf_counter() - t
    steps["total"] = time.perf_counter() - t0
    steps["peak_rss_gb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 ** 2
    steps["joints"] = {n: [float(x) for x in p] for n, p in zip(names, sk.positions)}
    return steps


def scale_table(sizes, runs=1):
    """Bodies of growing size made by subdividing the sample; each run in a fresh process."""
    import json
    import subprocess
    import tempfile

    from core import mesh_io

    V0, F0 = mesh_io.load_mesh(_common.SAMPLE)
    tmp = tempfile.mkdtemp(prefix="skelex-bench-")
    rows = []
    ref = None
    host_before = _host_line("before")
    for s in sizes:
        import trimesh

        V, F = ev.remeshed(V0, F0, s)
        p = os.path.join(tmp, f"body_{s}.ply")
        trimesh.Trimesh(V, F, process=False).export(p)
        res = []
        for _ in range(runs):
            out = subprocess.run([sys.executable, os.path.abspath(__file__), "--worker", p,
                                  os.path.join(tmp, f"out_{s}")], capture_output=True, text=True)
            if out.returncode != 0:
                print(out.stderr[-2000:], file=sys.stderr)
                break
            res.append(json.loads(out.stdout.strip().splitlines()[-1]))
        if not res:
            continue
        med = {k: statistics.median(r[k] for r in res) for k in res[0] if k != "joints"}
        J = {k: np.array(v) for k, v in res[0]["joints"].items()}
        if ref is None:
            ref = J
        d = {k: float(np.linalg.norm(J[k] - ref[k]) * 100) for k in J}
        worst = max(d, key=d.get)
        limb = [d[k] for k in LIMB_JOINTS if k in d]
        rows.append((len(V), med, (float(np.mean(limb)), max(limb), float(np.mean(list(d.values()))), d[worst], worst)))
        print(f"... {len(V)} vertices done", file=sys.stderr)
    print(f"end to end, bpy-free (load, analyse, skeleton, weights, save), median of {runs} run(s):")
    print(f"{'vertices':>9s} {'load':>6s} {'analyse':>8s} {'weights':>8s} {'save':>6s} {'total':>7s} "
          f"{'s/100K':>7s} {'peak GB':>8s} {'an. CPU':>8s}  shift vs first (cm): limb mean, limb max, "
          f"all mean, all max (joint)")
    for n, m, (limb_mean, limb, all_mean, worst, name) in rows:
        print(f"{n:9d} {m['load']:6.2f} {m['analyse']:8.2f} {m['weights']:8.2f} {m['save']:6.2f} {m['total']:7.2f} "
              f"{100000 * m['total'] / n:7.2f} {m['peak_rss_gb']:8.2f} {m['analyse_cpu']:8.2f}  "
              f"{limb_mean:6.2f} {limb:6.2f} {all_mean:6.2f} {worst:6.2f} ({name})")
    big = [r for r in rows if r[0] >= 900_000]
    if big:
        n, m, _ = big[-1]
        print(f"target: {n:,} vertices end to end <= {TARGET_1M_S:.0f} s and <= {TARGET_1M_GB:.0f} GB: "
              f"{m['total']:.1f} s, {m['peak_rss_gb']:.2f} GB "
              f"({'met' if m['total'] <= TARGET_1M_S and m['peak_rss_gb'] <= TARGET_1M_GB else 'NOT met'})")
    if len(rows) > 1:
        (n0, m0, _), (n1, m1, _) = rows[0], rows[-1]
        print(f"growth: {n1 / n0:.0f}x the vertices cost {m1['total'] / m0['total']:.1f}x the time")
    print(host_before)
    print(_host_line("after"))


def _shuffled(V, F, seed):
    """The same mesh with its vertices and faces in a seeded random order."""
    rng = np.random.default_rng(seed)
    pv = rng.permutation(len(V))
    new = np.empty(len(V), np.int64)
    new[pv] = np.arange(len(V))
    return V[pv], new[F[rng.permutation(len(F))]]


def _body_scale_row(args):
    """Joints of one dev body remade at each size: ``(id, {size: (n, joints)}, truth)``."""
    import json

    from core import mesh_io, pipeline

    path, sizes, shuffle = args
    V0, F0 = mesh_io.load_mesh(path)
    gt = os.path.splitext(path)[0] + ".joints.json"
    truth = json.load(open(gt)) if os.path.exists(gt) else None
    from core.errors import SkelexError

    out = {}
    # the first size is also remade a little larger: the repeatability floor
    for key, s in [(s, s) for s in sizes] + [(FLOOR, int(round(FLOOR_FACTOR * sizes[0])))]:
        V, F = ev.remeshed(V0, F0, s)
        if shuffle:  # (the remakes of one body otherwise share their vertex and face order)
            V, F = _shuffled(V, F, s)
        try:
            r = pipeline.extract(V, F)
        except SkelexError as exc:  # (one body refused at one size: its row says so)
            return os.path.basename(os.path.splitext(path)[0]), f"{s} vertices: {exc}", truth
        out[key] = (len(V), {n: np.asarray(p, float) for n, p in zip(r.skeleton.names, r.skeleton.positions)})
    return os.path.basename(os.path.splitext(path)[0]), out, truth


def scale_bodies_table(ids, sizes, jobs=1, shuffle=True):
    """Per dev body: worst and mean joint shift of each size against the first size, and
    the limb-joint error against ground truth at each size; ``shuffle``: each remake's
    vertices and faces in a random order of its own (seeded by the size)."""
    import glob
    from concurrent.futures import ProcessPoolExecutor

    paths = []
    for i in ids:
        hits = [p for p in glob.glob(os.path.join(_common.DEFAULT_BODIES, i + "*"))
                if p.endswith((".ply", ".obj"))] if not os.path.exists(i) else [i]
        paths += hits[:1]
    tasks = [(p, sizes, shuffle) for p in paths]
    if jobs > 1:
        with ProcessPoolExecutor(jobs) as ex:
            rows = list(ex.map(_body_scale_row, tasks))
    else:
        rows = [_body_scale_row(t) for t in tasks]
    first = f"{sizes[0] // 1000}K"
    # the comparisons: the remake at FLOOR_FACTOR of the first size (the floor), then each size
    fl = f"{int(round(FLOOR_FACTOR * sizes[0])) // 1000}K remake"
    comps = [(FLOOR, fl)] + [(s, f"{s // 1000}K") for s in sizes[1:]]
    print(f"joint shift (cm) of each size against {sizes[0]} vertices; limb = limb-joint error against "
          f"ground truth (cm); '{fl}': the body remade at {FLOOR_FACTOR:g} times {sizes[0]} vertices, another "
          f"triangulation at about the same resolution (the repeatability floor)")
    head = f"{'body':34s} " + " ".join(f"limb@{s // 1000}K" for s in sizes)
    for _, label in comps:
        head += f"  {label}: mean  limb max  all max (joint)"
    print(head)
    worst, means = {c: [] for c, _ in comps}, {c: [] for c, _ in comps}
    failed = 0
    for name, out, truth in rows:
        line = f"{name:34s} "
        if isinstance(out, str):
            failed += 1
            print(line + "FAILED at " + out[:140])
            continue
        for s in sizes:
            if truth is None:
                line += f"{'-':>8s} "
                continue
            u = ev.UNIT_M.get(truth.get("units", "m"), 1.0)
            line += f"{ev.limb_error_cm(out[s][1], truth['joints'], u):8.2f} "
        J0 = out[sizes[0]][1]
        u = ev.UNIT_M.get(truth.get("units", "m"), 1.0) if truth else 1.0
        for c, _ in comps:
            d = ev.joint_shifts_cm(out[c][1], J0, u)
            k = max(d, key=d.get)
            limb = max(d[j] for j in LIMB_JOINTS)
            worst[c].append(d[k])
            means[c].append(float(np.mean(list(d.values()))))
            line += f"  {np.mean(list(d.values())):9.2f} {limb:9.2f} {d[k]:8.2f} ({k})"
        print(line)
    for c, label in comps:
        if not means[c]:
            continue
        n_ok = sum(m <= TARGET_SHIFT_CM for m in means[c])
        n_all = sum(w <= TARGET_SHIFT_CM for w in worst[c])
        print(f"{label} vs {first} over {len(rows) - failed} bodies ({failed} failed): mean joint shift "
              f"{np.mean(means[c]):.2f} cm, worst joint per body {np.mean(worst[c]):.2f} cm on average, "
              f"{max(worst[c]):.2f} cm at most; worst joint <= {TARGET_SHIFT_CM} cm on {n_all} of {len(worst[c])} "
              f"bodies")
        if c == FLOOR:
            continue
        print(f"target: the {label} skeleton within {TARGET_SHIFT_CM} cm of the {first} one, as the mean joint "
              f"distance: on {n_ok} of {len(means[c])} bodies ({'met' if n_ok == len(means[c]) else 'NOT met'}, "
              f"at most {max(means[c]):.2f} cm)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--mesh", nargs="*")
    ap.add_argument("--sizes", default="")
    ap.add_argument("--scale", default="", help="end-to-end table for these sizes, e.g. 20000,100000,300000,1000000")
    ap.add_argument("--scale-bodies", nargs="*", default=None, metavar="ID",
                    help="per-body joint shifts across sizes (default: the clean dev bodies)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--no-shuffle", dest="shuffle", action="store_false",
                    help="with --scale-bodies: keep the remakes' own vertex and face order (the subdivided and "
                         "re-clustered remakes of one body then share their order, which flatters the shift; by "
                         "default each remake gets a seeded random order of its own, as two scans would)")
    ap.add_argument("--worker", nargs=2, metavar=("MESH", "OUT_DIR"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    from core import mesh_io

    if args.worker:
        import json

        print(json.dumps(end_to_end(*args.worker)))
        return 0
    if args.scale_bodies is not None:
        ids = args.scale_bodies or _common.clean_body_ids()
        sizes = [int(x) for x in (args.scale or "20000,1000000").split(",") if x]
        scale_bodies_table(ids, sizes, jobs=args.jobs, shuffle=args.shuffle)
        return 0
    if args.scale:
        scale_table([int(x) for x in args.scale.split(",") if x], runs=max(1, min(args.runs, 3)))
        return 0

    meshes = args.mesh or [_common.SAMPLE,
                           os.path.join(_common.DEFAULT_BODIES, "dev12_m_muscular_A_scan20k.ply"),
                           os.path.join(_common.DEFAULT_BODIES, "dev11_m_avg_armslow_scan100k.ply")]
    cases = []
    for m in meshes:
        if os.path.exists(m):
            V, F = mesh_io.load_mesh(m)
            cases.append((os.path.basename(m), V, F))
    if args.sizes:
        V0, F0 = mesh_io.load_mesh(_common.SAMPLE)
        for s in [int(x) for x in args.sizes.split(",") if x]:
            V, F = ev.subdivided(V0, F0, s)
            cases.append((f"sample x{len(V) // 1000}K", V, F))
    rows = []
    host_before = _host_line("before")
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
    for name, n, med in rows:
        if n <= 25_000 and "total" in med:
            print(f"target: {name} ({n:,} vertices) extraction <= {TARGET_20K_S:.0f} s: {med['total']:.3f} s "
                  f"({'met' if med['total'] <= TARGET_20K_S else 'NOT met'})")
    print(host_before)
    print(_host_line("after"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
