#!/usr/bin/env python
"""Evaluate the extraction on a folder of bodies with ground truth.

    python scripts/evaluate.py [BODIES_DIR] [--jobs N] [--json OUT.json] [--only ID ...]

For every body of the folder's ``manifest.json``: runs the extraction, prints
per-joint errors in cm against the ground-truth joints (``<id>.joints.json``)
and the part-label agreement against ``<id>.parts.npy``.
"""
import argparse
import sys
import time
from multiprocessing import Pool

import numpy as np

import _common
from core.evaluation import LIMB_JOINTS as LIMB  # noqa: E402  (the 12 joints of the limb mean)

SHORT = {"l_hip": "lHip", "r_hip": "rHip", "l_knee": "lKne", "r_knee": "rKne", "l_talocrural": "lAnk",
         "r_talocrural": "rAnk", "l_shoulder": "lSho", "r_shoulder": "rSho", "l_elbow": "lElb",
         "r_elbow": "rElb", "l_radiocarpal": "lWri", "r_radiocarpal": "rWri", "humanoid_root": "root",
         "skullbase": "skBs", "vl5": "vl5", "vl1": "vl1", "vt10": "vt10", "vt1": "vt1", "vc4": "vc4",
         "sacroiliac": "sacr", "skull_tip": "skTp", "l_hand_tip": "lHTp", "r_hand_tip": "rHTp",
         "l_forefoot_tip": "lFTp", "r_forefoot_tip": "rFTp", "l_sternoclavicular": "lStc",
         "r_sternoclavicular": "rStc"}
#: The table's columns after the limb figures, and the joints only the per-joint means show.
COLUMNS = list(LIMB) + ["humanoid_root", "skullbase"]
EXTRA = ["sacroiliac", "vl5", "vl1", "vt10", "vt1", "vc4", "l_sternoclavicular", "r_sternoclavicular",
         "skull_tip", "l_hand_tip", "r_hand_tip", "l_forefoot_tip", "r_forefoot_tip"]


def evaluate_body(args):
    """One body's row: ``{"id", "ok", "time_s", "errors_cm", "parts_agreement", ...}`` or its error."""
    bodies_dir, entry, proxy = args
    from core import evaluation as ev
    from core import mesh_io, pipeline
    from core.errors import SkelexError
    from core.prepare import PrepareParams

    out = {"id": entry["id"], "ok": False}
    gt = ev.load_ground_truth(bodies_dir, entry)
    t = time.perf_counter()
    try:
        V, F = mesh_io.load_mesh(gt.mesh_path)
        params = pipeline.Params(prepare=PrepareParams(proxy_vertices=proxy)) if proxy else None
        res = pipeline.extract(V, F, params)
    except SkelexError as exc:
        out["error"] = str(exc)
        out["time_s"] = time.perf_counter() - t
        return out
    out["time_s"] = time.perf_counter() - t
    out["ok"] = True
    out["warnings"] = list(res.warnings)
    found = {n: j["position"] for n, j in res.to_json()["joints"].items()}
    out["errors_cm"] = ev.joint_errors_cm(found, gt.joints, gt.scale_m)
    if gt.parts is not None:
        # compared by name; vertices that are debris in the ground truth are skipped
        pa = ev.part_agreement(res.parts, res.part_names, gt.parts, gt.part_names)
        out["parts_agreement"] = pa.agreement
        out["parts_per_name"] = pa.per_part
        out["parts_missing"] = ev.missing_parts(res.parts, res.part_names, expected=gt.part_names)
    return out


def fmt(x, w=5):
    return ("-" if x is None else f"{x:.1f}").rjust(w)


def print_table(rows):
    """Print the per-body table, the per-joint means and the summary line; returns the summary."""
    from core.evaluation import limb_summary

    cols = COLUMNS
    print("Joint errors (cm) per body; limb = mean of the 12 limb joints; parts = vertex agreement (%)")
    head = f"{'body':34s} {'limb':>5s} {'max':>5s} " + " ".join(SHORT[c].rjust(5) for c in cols) + \
        f" {'parts':>6s} {'time':>5s}"
    print(head)
    per_joint = {c: [] for c in cols + EXTRA}
    limb_means, failures = [], 0
    for r in rows:
        if not r["ok"]:
            failures += 1
            print(f"{r['id']:34s} FAILED: {r.get('error', '?')[:150]}")
            continue
        e = r["errors_cm"]
        lm, mx = limb_summary(e)
        if lm is not None:
            limb_means.append(lm)
        for c in cols + EXTRA:
            if e.get(c) is not None:
                per_joint[c].append(e[c])
        pa = r.get("parts_agreement")
        print(f"{r['id']:34s} {fmt(lm)} {fmt(mx)} " + " ".join(fmt(e.get(c)) for c in cols) +
              f" {fmt(None if pa is None else 100 * pa, 6)} {r['time_s']:5.1f}")
    print()
    print("Mean error per joint over the bodies (cm):")
    print("  " + "  ".join(f"{SHORT[c]} {np.mean(v):.1f}" for c, v in per_joint.items() if v))
    ok = [r for r in rows if r["ok"]]
    pas = [r["parts_agreement"] for r in ok if r.get("parts_agreement") is not None]
    summary = (f"bodies {len(rows)}, failed {failures}; limb-joint mean {np.mean(limb_means):.2f} cm, "
               f"worst body {np.max(limb_means):.2f} cm" if limb_means else f"bodies {len(rows)}, failed {failures}")
    if pas:
        summary += f"; parts agreement mean {100 * np.mean(pas):.1f}%, min {100 * np.min(pas):.1f}%"
    print(summary)
    return summary


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("bodies", nargs="?", default=_common.DEFAULT_BODIES)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", help="write all figures to this JSON file")
    ap.add_argument("--only", nargs="*", help="body ids to evaluate")
    ap.add_argument("--proxy", type=int, default=0, help="analysis proxy size (default: the pipeline's)")
    args = ap.parse_args(argv)
    from core.evaluation import body_entries

    work = [(args.bodies, e, args.proxy) for e in body_entries(args.bodies, args.only)]
    if args.jobs > 1:
        with Pool(args.jobs) as pool:
            rows = list(pool.imap(evaluate_body, work))
    else:
        rows = [evaluate_body(w) for w in work]
    summary = print_table(rows)
    if args.json:
        from core.mesh_io import write_json

        write_json(args.json, {"rows": rows, "summary": summary})
    return 0


if __name__ == "__main__":
    sys.exit(main())
