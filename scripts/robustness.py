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
import json
import os
import sys

import numpy as np

import _common

sys.path.insert(0, os.path.join(_common.ROOT, "tests"))
from evaluate import LIMB  # noqa: E402

Z_UP = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])


def _yaw(deg):
    t = np.radians(deg)
    return np.array([[np.cos(t), 0, np.sin(t)], [0, 1, 0], [-np.sin(t), 0, np.cos(t)]])


def joints_of(V, F):
    from core import pipeline

    r = pipeline.extract(V, F)
    pipeline.require_complete(r)
    return {k: np.array(v["position"]) for k, v in r.to_json()["joints"].items()}


def limb_error(J, gt, s=1.0):
    return float(np.mean([np.linalg.norm(J[k] * s - np.asarray(gt[k]) * s) * 100 for k in LIMB]))


def run(body_id, bodies=_common.DEFAULT_BODIES, seeds=(7,), noise_mm=0.0, remesh=False, repeat_mm=0.0):
    import degrade
    from core.errors import SkelexError
    from core.mesh_io import load_mesh

    man = {b["id"]: b for b in json.load(open(os.path.join(bodies, "manifest.json")))["bodies"]}
    b = man[body_id]
    gt = json.load(open(os.path.join(bodies, b["joints"])))
    V, F = load_mesh(os.path.join(bodies, b["file"]))
    # to the canonical frame of the generator (metres, +Y up, facing +Z), where the
    # degradations (holes at the crown and soles, a floor) are defined
    M = np.asarray(gt["recipe"]["canonical_to_file_matrix"], float)
    Minv = np.linalg.inv(M)

    def canon(P):
        P = np.asarray(P, float)
        return P @ Minv[:3, :3].T + Minv[:3, 3]

    V = canon(V)
    G = {k: canon(np.asarray(v)[None])[0] for k, v in gt["joints"].items()}
    out = {"id": body_id}
    try:
        Jc = joints_of(V, F)
        out["clean_cm"] = limb_error(Jc, G)
        for k, seed in enumerate(seeds):
            Vd, Fd = degrade.scan_like(V, F, seed=seed)
            e = limb_error(joints_of(Vd, Fd), G)
            if k == 0:
                out["degraded_cm"] = e
            out[f"seed{seed}_cm"] = e
        if noise_mm > 0:
            Vn, Fn = degrade.normal_noise(V, F, noise_mm / 1000.0, 11)
            out["noise_cm"] = limb_error(joints_of(Vn, Fn), G)
        if remesh:
            import trimesh

            from core.prepare import cluster_decimate

            v, f = trimesh.remesh.subdivide(V, F)
            v, f = cluster_decimate(v, f, 20000)
            out["remesh_cm"] = limb_error(joints_of(v, f), G)
        if repeat_mm > 0:
            shifts = []
            for seed in (1, 2, 3):
                rng = np.random.default_rng(seed)
                Jr = joints_of(V + rng.normal(0.0, repeat_mm / 1000.0, V.shape), F)
                d = {k: float(np.linalg.norm(Jr[k] - Jc[k]) * 100) for k in Jc}
                k = max(d, key=d.get)
                shifts.append((d[k], k, float(np.mean(list(d.values())))))
            out["repeat"] = shifts
        M = Z_UP @ _yaw(211.0)
        t = np.array([0.3, -1.2, 2.0])
        Jf = joints_of((V @ M.T + t) * 1000.0, F)
        back = {k: (p / 1000.0 - t) @ M for k, p in Jf.items()}
        out["frame_shift_cm"] = float(max(np.linalg.norm(back[k] - Jc[k]) * 100 for k in Jc))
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
