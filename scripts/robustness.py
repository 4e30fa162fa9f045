#!/usr/bin/env python
"""Robustness figures: degraded bodies against their clean version, and frame invariance.

    python scripts/robustness.py [--only ID ...] [--seeds 7 1 2 3] [--noise MM] [--remesh] [--jobs N]

For each clean dev body: (1) a scan-like degradation (normal noise, holes at the
head top and soles, flipped faces, unwelded seams, debris, a floor fragment;
fixed seeds) and (2) the same body in mm, Z-up, yawed and off-origin.  Prints
the limb-joint error against ground truth for clean and degraded, and the
largest joint displacement caused by the change of frame.  ``--seeds`` adds a
degraded column per seed, ``--noise`` a column with only normal noise of that
many millimetres, ``--remesh`` a column for the body subdivided and uniformly
re-clustered to 20K vertices (another triangulation of the same surface).
``--repeat MM`` measures repeatability: three copies of each clean body whose
vertices are moved by isotropic normal noise of MM millimetres (seeds 1-3; 0.2 mm
is far below scanner noise of 1-3 mm, yet enough to change the analysis proxy's
triangulation), each extracted in full; it prints the largest joint shift from the
clean body's skeleton per copy and the joint that moved most (the floor under which
two triangulations of one body cannot be expected to agree, joint by joint).
"""
import argparse
import sys

import numpy as np

import _common
from core import evaluation as ev  # noqa: E402

#: The frame change: mm, Z-up, yawed and off-origin.
FRAME = ev.FrameChange()
#: The normal noise column's seed, the remesh column's vertices, the repeatability copies' seeds.
NOISE_SEED = 11
REMESH_VERTICES = 20000
REPEAT_SEEDS = (1, 2, 3)


def joints_of(V, F):
    """``{name: (3,) position}`` of the complete extraction of ``V (n, 3), F (m, 3)``."""
    from core import pipeline

    r = pipeline.extract(V, F)
    return {k: np.array(v["position"]) for k, v in r.to_json()["joints"].items()}


def _degraded_columns(V, F, G, seeds, noise_mm, remesh):
    """The limb errors of the degraded copies: ``{"degraded_cm", "seed<k>_cm", ...}``."""
    out = {}
    for k, seed in enumerate(seeds):
        Vd, Fd = ev.scan_like(V, F, seed=seed)
        e = ev.limb_error_cm(joints_of(Vd, Fd), G)
        if k == 0:
            out["degraded_cm"] = e
        out[f"seed{seed}_cm"] = e
    if noise_mm > 0:
        Vn, Fn = ev.normal_noise(V, F, noise_mm / 1000.0, NOISE_SEED)
        out["noise_cm"] = ev.limb_error_cm(joints_of(Vn, Fn), G)
    if remesh:
        import trimesh

        from core.prepare import cluster_decimate

        v, f = trimesh.remesh.subdivide(V, F)
        v, f = cluster_decimate(v, f, REMESH_VERTICES)
        out["remesh_cm"] = ev.limb_error_cm(joints_of(v, f), G)
    return out


def _repeat(V, F, Jc, repeat_mm):
    """Per noisy copy: ``(largest joint shift, its joint, mean shift)`` in cm from ``Jc``."""
    shifts = []
    for seed in REPEAT_SEEDS:
        rng = np.random.default_rng(seed)
        Jr = joints_of(V + rng.normal(0.0, repeat_mm / 1000.0, V.shape), F)
        d = ev.joint_shifts_cm(Jr, Jc)
        k = max(d, key=d.get)
        shifts.append((d[k], k, float(np.mean(list(d.values())))))
    return shifts


def _frame_shift(V, F, Jc):
    """The largest joint shift (cm) of the body in mm, Z-up, yawed and off-origin."""
    Jf = joints_of(FRAME.apply(V), F)
    back = {k: FRAME.invert(p) for k, p in Jf.items()}
    return float(max(ev.joint_shifts_cm(back, Jc).values()))


def run(body_id, bodies=_common.DEFAULT_BODIES, seeds=(7,), noise_mm=0.0, remesh=False, repeat_mm=0.0):
    """The robustness figures of one clean dev body: ``{"id", "clean_cm", "degraded_cm",
    "seed<k>_cm", "noise_cm", "remesh_cm", "repeat", "frame_shift_cm"}`` (cm), or
    ``{"id", "error"}`` when an extraction is refused."""
    from core.errors import SkelexError

    V, F, G = ev.canonical_body(bodies, body_id)
    out = {"id": body_id}
    try:
        Jc = joints_of(V, F)
        out["clean_cm"] = ev.limb_error_cm(Jc, G)
        out.update(_degraded_columns(V, F, G, seeds, noise_mm, remesh))
        if repeat_mm > 0:
            out["repeat"] = _repeat(V, F, Jc, repeat_mm)
        out["frame_shift_cm"] = _frame_shift(V, F, Jc)
    except SkelexError as exc:
        out["error"] = str(exc)
    return out


def _run_star(args):
    return run(*args)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="*")
    ap.add_argument("--bodies", default=_common.DEFAULT_BODIES)
    ap.add_argument("--seeds", type=int, nargs="+", default=[7])
    ap.add_argument("--noise", type=float, default=0.0, help="normal noise (mm) of an extra column")
    ap.add_argument("--remesh", action="store_true")
    ap.add_argument("--repeat", type=float, default=0.0, help="repeatability under vertex noise of this many mm")
    ap.add_argument("--jobs", type=int, default=1)
    args = ap.parse_args(argv)
    ids = _common.clean_body_ids(args.bodies, args.only)
    tasks = [(i, args.bodies, tuple(args.seeds), args.noise, args.remesh, args.repeat) for i in ids]
    if args.jobs > 1:
        from multiprocessing import Pool

        with Pool(args.jobs) as pool:
            res = pool.map(_run_star, tasks)
    else:
        res = [_run_star(t) for t in tasks]
    extra = [f"seed{s}_cm" for s in args.seeds[1:]] + (["noise_cm"] if args.noise > 0 else []) + \
        (["remesh_cm"] if args.remesh else [])
    names = {"noise_cm": f"n{args.noise:g}mm", "remesh_cm": "remesh"}
    print(f"{'body':34s} {'clean':>6s} {'degr.':>6s} {'diff':>6s} {'frame':>6s} "
          + " ".join(f"{names.get(k, k[:-3]):>8s}" for k in extra)
          + "  (cm; limb-joint mean; frame = max joint shift; extra columns: difference to clean)")
    worst = {}
    for r in res:
        if "error" in r:
            print(f"{r['id']:34s} FAILED: {r['error'][:120]}")
            continue
        d = r["degraded_cm"] - r["clean_cm"]
        cols = [r[k] - r["clean_cm"] for k in extra]
        for k, v in zip(["degraded"] + extra, [d] + cols):
            worst[k] = max(worst.get(k, -np.inf), v)
        print(f"{r['id']:34s} {r['clean_cm']:6.2f} {r['degraded_cm']:6.2f} {d:6.2f} {r['frame_shift_cm']:6.2f} "
              + " ".join(f"{v:+8.2f}" for v in cols))
    rep = [r for r in res if "repeat" in r]
    if rep:
        print(f"repeatability: {args.repeat:g} mm of vertex noise, three copies per body (cm; worst joint "
              f"shift from the clean skeleton, the joint, the mean shift of all joints)")
        for r in rep:
            print(f"{r['id']:34s} " + "   ".join(f"{w:5.2f} {k:22s} {m:4.2f}" for w, k, m in r["repeat"]))
        W = np.array([[w for w, _, _ in r["repeat"]] for r in rep])
        M_ = np.array([[m for _, _, m in r["repeat"]] for r in rep])
        print(f"repeatability: worst joint shift per copy {W.mean():.2f} cm on average, "
              f"median {np.median(W):.2f}, max {W.max():.2f}; mean joint shift {M_.mean():.2f} cm")
    if worst:
        print("largest increase over clean: " + ", ".join(f"{names.get(k, k.replace('_cm', ''))} {v:+.2f}"
                                                       for k, v in worst.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
