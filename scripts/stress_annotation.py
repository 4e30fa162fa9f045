#!/usr/bin/env python
"""Stress test of the segmentation + annotation (Plumber + Annotate) on body variants.

    python scripts/stress_annotation.py [--jobs N] [--only KIND ...] [--bodies ID ...] [--json OUT]

Variants of every ground-truth body (``../shared/bodies``):

* ``p7000``, ``p9000``, ``p12000``: the file as it is, analysis proxy of that size;
* ``scan0``, ``scan1``: clean bodies (not the ``_scan`` ones) in metres, +Y up, degraded
  by ``core.evaluation.scan_like`` with that seed (noise, holes, flipped faces,
  unwelded seams, debris, a floor fragment); ground truth applies to the first ``n``
  vertices;
* ``mirror``: ``x -> -x`` in the file frame with the face winding reversed (the
  body's left becomes its right: ground-truth ``l_``/``r_`` names swapped);
* ``rot``: metres, +Y up, then a tilt of 2-5 degrees about a horizontal axis and any yaw.

For each variant: all 11 parts present, the ground-truth left arm + hand (right arm +
hand, legs + feet) labelled on its own side rather than the other (>= 90 %), vertex
agreement >= 90 %, no exception.  The
prepare + tailor results are cached per variant under ``out/cache_stress/`` (keyed by
the sources of ``core/prepare.py`` and ``core/tailor.py``); Plumber and Annotate run
every time.
"""
import argparse
import hashlib
import json
import os
import pickle
import sys
import time
import traceback
from multiprocessing import Pool

import numpy as np

import _common
from core import evaluation as ev  # noqa: E402

ROOT = _common.ROOT
CACHE = os.path.join(ROOT, "out", "cache_stress")
KINDS = ("p7000", "p9000", "p12000", "scan0", "scan1", "mirror", "rot")
#: A variant passes with at least this vertex agreement (fraction).
MIN_AGREEMENT = 0.90
#: ... and each ground-truth limb at least this share on its own side (fraction).
MIN_SIDE = ev.MIN_SIDE_SHARE
#: The proxy size of the variants that do not set it (the pipeline's default).
DEFAULT_PROXY = 12000


def _src_key():
    """A hash of the core's sources the cached analyses depend on (every core module: a
    restructuring moves code between files)."""
    h = hashlib.sha1()
    core = os.path.join(ROOT, "core")
    for dirpath, dirnames, files in sorted(os.walk(core)):
        dirnames[:] = sorted(d for d in dirnames if d != "__pycache__")
        for f in sorted(files):
            if f.endswith(".py"):
                with open(os.path.join(dirpath, f), "rb") as fh:
                    h.update(os.path.relpath(os.path.join(dirpath, f), core).encode() + fh.read())
    return h.hexdigest()[:10]


def _rotation(seed):
    rng = np.random.RandomState(1000 + seed)
    tilt = np.radians(rng.uniform(2.0, 5.0))
    a = rng.uniform(0, 2 * np.pi)
    axis = np.array([np.cos(a), 0.0, np.sin(a)])
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R_tilt = np.eye(3) + np.sin(tilt) * K + (1 - np.cos(tilt)) * K @ K
    yaw = rng.uniform(0, 2 * np.pi)
    c, s_ = np.cos(yaw), np.sin(yaw)
    R_yaw = np.array([[c, 0, s_], [0, 1, 0], [-s_, 0, c]])
    return R_yaw @ R_tilt, np.degrees(tilt), np.degrees(yaw)


def make_variant(entry, kind, bodies_dir):
    """Return ``V, F, gt_parts (n_gt,), gt_names, proxy_vertices, note``."""
    from core.mesh_io import load_mesh

    truth = ev.load_ground_truth(bodies_dir, entry)
    gt = truth.doc
    V, F = load_mesh(truth.mesh_path)
    parts, names = truth.parts, list(truth.part_names)
    proxy, note = DEFAULT_PROXY, ""
    idx = int(entry["id"][3:5])
    if kind.startswith("p"):
        proxy = int(kind[1:])
    elif kind.startswith("scan"):
        V = ev.canonical_metres(V, gt)
        V, F = ev.scan_like(V, F, seed=int(kind[4:]))
    elif kind == "mirror":
        V = V * [-1.0, 1.0, 1.0]
        F = F[:, ::-1].copy()
        names = [("r_" + n[2:]) if n.startswith("l_") else ("l_" + n[2:]) if n.startswith("r_") else n
                 for n in names]
    elif kind == "rot":
        R, tilt, yaw = _rotation(idx)
        V = ev.canonical_metres(V, gt) @ R.T
        note = f"tilt {tilt:.1f} yaw {yaw:.0f}"
    else:
        raise ValueError(kind)
    return np.ascontiguousarray(V), np.ascontiguousarray(F), parts, names, proxy, note


def prepared_and_tailored(entry, kind, bodies_dir):
    from core.prepare import PrepareParams, prepare
    from core.tailor import tailor

    os.makedirs(CACHE, exist_ok=True)
    path = os.path.join(CACHE, f"{entry['id']}.{kind}.{_src_key()}.pkl")
    if os.path.exists(path):
        with open(path, "rb") as fh:
            return pickle.load(fh)
    V, F, parts, names, proxy, note = make_variant(entry, kind, bodies_dir)
    from core.pipeline import TAILOR_SAMPLE_SPACING, TAILOR_SAMPLE_TIERS
    from core.tailor import TailorParams

    P = prepare(V, F, PrepareParams(proxy_vertices=proxy))
    # as the pipeline: Tailor and Plumber on the denoised proxy, the annotation on the proxy
    T = tailor(P.proxy_V_smooth, P.proxy_F,
               params=TailorParams(sample_spacing=TAILOR_SAMPLE_SPACING, sample_tiers=TAILOR_SAMPLE_TIERS))
    out = {"pV": P.proxy_V, "pS": P.proxy_V_smooth, "pF": P.proxy_F, "poi": P.proxy_of_input, "body": P.body_mask,
           "tailor": T, "gt": parts, "names": names, "note": note}
    tmp = path + f".{os.getpid()}.tmp"
    with open(tmp, "wb") as fh:
        pickle.dump(out, fh, protocol=4)
    os.replace(tmp, path)
    return out


def run_variant(args):
    bodies_dir, entry, kind = args
    from core.annotate import annotate
    from core.errors import SkelexError
    from core.plumber import segment

    row = {"id": entry["id"], "kind": kind, "ok": False}
    try:
        d = prepared_and_tailored(entry, kind, bodies_dir)
    except SkelexError as exc:
        row["error"] = "prepare/tailor: " + str(exc)
        return row
    row["note"] = d["note"]
    row["proxy"] = int(len(d["pV"]))
    t = time.perf_counter()
    try:
        seg = segment(d["pS"], d["pF"], d["tailor"])
        ann = annotate(d["pV"], d["pF"], seg)
    except SkelexError as exc:
        row["error"] = str(exc)
        return row
    except Exception as exc:  # a crash is a failure of the stage, reported as such
        row["error"] = "CRASH " + "".join(traceback.format_exception_only(type(exc), exc)).strip()
        return row
    row["time_s"] = time.perf_counter() - t
    gt, names = d["gt"], d["names"]
    n_gt = len(gt)
    pred = np.asarray(ann.parts)[d["poi"][:n_gt]].astype(np.int64)
    pred[~d["body"][:n_gt]] = -1
    pa = ev.part_agreement(pred, ann.part_names, gt, names)
    row["agreement"] = pa.agreement
    row["recall"] = pa.per_part
    row["missing"] = ev.missing_parts(ann.parts, ann.part_names)
    # sides: the ground-truth left arm+hand (leg+foot) is mostly labelled left, not right
    swapped = ev.wrong_side_limbs(pred, ann.part_names, gt, names, MIN_SIDE)
    row["swapped"] = swapped
    row["ok"] = not row["missing"] and not swapped and row["agreement"] >= MIN_AGREEMENT
    if not row["ok"]:
        row["error"] = ("missing " + ",".join(row["missing"]) + " " if row["missing"] else "") + \
            ("wrong side " + ",".join(swapped) + " " if swapped else "") + \
            (f"agreement {100 * row['agreement']:.1f}" if row["agreement"] < MIN_AGREEMENT else "")
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("bodies_dir", nargs="?", default=_common.DEFAULT_BODIES)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only", nargs="*", choices=KINDS, help="variant kinds")
    ap.add_argument("--bodies", nargs="*", help="body ids")
    ap.add_argument("--json", help="write the rows to this JSON file")
    args = ap.parse_args(argv)
    entries = ev.body_entries(args.bodies_dir, args.bodies)
    kinds = args.only or KINDS
    work = []
    for e in entries:
        for k in kinds:
            if k.startswith("scan") and ("_scan" in e["id"]):
                continue  # scans are degraded already
            work.append((args.bodies_dir, e, k))
    if args.jobs > 1:
        with Pool(args.jobs) as pool:
            rows = list(pool.imap(run_variant, work))
    else:
        rows = [run_variant(w) for w in work]
    by = {}
    for r in rows:
        by.setdefault(r["id"], {})[r["kind"]] = r
    print("Parts agreement (%) per body and variant ('!' = failed, FAIL = no annotation); criteria: 11 parts,")
    print(f"ground-truth left/right limbs >= {100 * MIN_SIDE:.0f}% on their own side, agreement >= "
          f"{100 * MIN_AGREEMENT:.0f}%, no exception.")
    print(f"{'body':34s} " + " ".join(k.rjust(7) for k in kinds))
    for bid, ks in by.items():
        cells = []
        for k in kinds:
            r = ks.get(k)
            if r is None:
                cells.append("".rjust(7))
            elif "agreement" not in r:
                cells.append("FAIL".rjust(7))
            else:
                cells.append((f"{100 * r['agreement']:.1f}" + ("" if r["ok"] else "!")).rjust(7))
        print(f"{bid:34s} " + " ".join(cells))
    fails = [r for r in rows if not r["ok"]]
    print()
    for r in fails:
        print(f"FAIL {r['id']} {r['kind']} {r.get('note', '')}: {r.get('error', '?')[:200]}")
    ags = [r["agreement"] for r in rows if "agreement" in r]
    times = [r["time_s"] for r in rows if "time_s" in r]
    print(f"variants {len(rows)}, failed {len(fails)}; agreement mean {100 * np.mean(ags):.1f}%, "
          f"min {100 * np.min(ags):.1f}%; plumber+annotate {np.mean(times):.2f} s mean, {np.max(times):.2f} s max")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())
