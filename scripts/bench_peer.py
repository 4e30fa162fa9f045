#!/usr/bin/env python
"""Skelex against a peer auto-rigger, side by side: wall, CPU and limb-joint error per body.

    python scripts/bench_peer.py [--peer PATH_TO_AttachWeightsLinux] [--runs 3] [--only dev01 ...]

The peer is Pinocchio (Baran & Popovic 2007; GitHub elrond79/Pinocchio at 14fe424, built
with g++ after four one-line fixes: ``friend class ::Vector`` / ``friend class ::Rect``
in ``vector.h`` / ``rect.h``, ``this->setValue`` at ``quaddisttree.h:39``, ``-lm`` in
``AttachWeights/Makefile``).  It runs only when ``--peer`` is given, as
``AttachWeightsLinux BODY.obj -fit -skelOut S -weightOut W`` (skeleton and skin
weights: what it does per character) on an OBJ copy of each body (PLY bodies are
written out as OBJ in a temporary folder first).  Skelex runs as a user runs it:
``scripts/extract.py BODY -o OUT.json`` (start-up, reading and writing included;
numba's kernels cached).

Each body is measured ``--runs`` times, the two tools alternating (the order flips
every run), and the median is reported: wall seconds and CPU seconds (user + system
of the process and its threads).  The limb-12 error is the mean distance in cm of
the hips, knees, ankles, shoulders, elbows and wrists to the ground truth
(``<id>.joints.json``); Pinocchio's ``r*`` joints are the character's left (its
``rthigh`` is ``l_hip``, ``rhand`` the wrist ``l_radiocarpal``).  A 10M-step Python
loop is timed before and after (the host's speed, as ``bench.py`` prints it).
"""
import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import _common
from bench import _host_line  # noqa: E402
from core import evaluation as ev  # noqa: E402

#: Pinocchio's HumanSkeleton joints, in the order of its ``-skelOut`` lines, and the
#: H-ANIM limb joint each stands for (its ``r*`` side is the character's left).
PEER_JOINTS = ["shoulders", "back", "hips", "head", "lthigh", "lknee", "lankle", "lfoot",
               "rthigh", "rknee", "rankle", "rfoot", "lshoulder", "lelbow", "lhand",
               "rshoulder", "relbow", "rhand"]
PEER_TO_HANIM = {"rthigh": "l_hip", "lthigh": "r_hip", "rknee": "l_knee", "lknee": "r_knee",
                 "rankle": "l_talocrural", "lankle": "r_talocrural", "rshoulder": "l_shoulder",
                 "lshoulder": "r_shoulder", "relbow": "l_elbow", "lelbow": "r_elbow",
                 "rhand": "l_radiocarpal", "lhand": "r_radiocarpal"}
EXTRACT = os.path.join(_common.ROOT, "scripts", "extract.py")


def _children_cpu():
    import resource

    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def timed(cmd, cwd=None, timeout=900):
    """``(returncode, wall_s, cpu_s, stdout+stderr)`` of ``cmd`` (CPU: the child's, threads included)."""
    c, t = _children_cpu(), time.perf_counter()
    p = subprocess.run(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                       errors="replace", timeout=timeout)
    return p.returncode, time.perf_counter() - t, _children_cpu() - c, p.stdout


def write_obj(mesh_path, out_path):
    """The body as a plain OBJ (``v`` and ``f`` lines, the file's coordinates), for the peer."""
    from core import mesh_io

    V, F = mesh_io.load_mesh(mesh_path)
    with open(out_path, "w") as fh:
        fh.write("".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in V.tolist()))
        fh.write("".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in F.tolist()))


def read_peer_skeleton(path):
    """``{hanim_name: (3,) position}`` of the limb joints in a Pinocchio ``-skelOut`` file."""
    pos = {}
    for line in open(path):
        tok = line.split()
        if len(tok) >= 4 and tok[0].isdigit() and int(tok[0]) < len(PEER_JOINTS):
            name = PEER_JOINTS[int(tok[0])]
            if name in PEER_TO_HANIM:
                pos[PEER_TO_HANIM[name]] = np.array([float(v) for v in tok[1:4]])
    return pos


def limb_error_cm(pos, gt):
    """Mean distance (cm) of the 12 limb joints ``pos`` to the ground truth ``gt`` (a joints.json
    document); None when a joint is missing."""
    return ev.limb_error_cm(pos, gt["joints"], ev.UNIT_M[gt.get("units", "m")])


def run_skelex(mesh, tmp):
    out = os.path.join(tmp, "skelex.json")
    rc, wall, cpu, log = timed([sys.executable, EXTRACT, mesh, "-o", out, "-q"])
    if rc != 0:
        return wall, cpu, None, log.strip().splitlines()[-1:] or [f"exit {rc}"]
    doc = json.load(open(out))
    return wall, cpu, {j: np.array(v["position"]) for j, v in doc["joints"].items()}, None


def run_peer(peer, obj, tmp):
    skel, weights = os.path.join(tmp, "peer_skeleton.out"), os.path.join(tmp, "peer_attachment.out")
    for p in (skel, weights):
        if os.path.exists(p):
            os.unlink(p)
    rc, wall, cpu, log = timed([peer, obj, "-fit", "-skelOut", skel, "-weightOut", weights], cwd=tmp)
    if rc != 0 or not os.path.exists(skel) or "Error" in log:
        return wall, cpu, None, [ln for ln in log.splitlines() if "rror" in ln][-1:] or [f"exit {rc}"]
    return wall, cpu, read_peer_skeleton(skel), None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--peer", help="Pinocchio's AttachWeightsLinux (runs the peer only when given)")
    ap.add_argument("--bodies", default=_common.DEFAULT_BODIES)
    ap.add_argument("--only", nargs="*", help="body ids (default dev01 .. dev10)")
    ap.add_argument("--runs", type=int, default=3)
    a = ap.parse_args(argv)
    if a.peer and not (os.path.isfile(a.peer) and os.access(a.peer, os.X_OK)):
        ap.error(f"--peer '{a.peer}' is not an executable file")
    ids = a.only or [f"dev{i:02d}" for i in range(1, 11)]
    entries = [e for e in ev.body_entries(a.bodies) if any(e["id"] == i or e["id"].startswith(i + "_") for i in ids)]
    print(_host_line("before"), flush=True)
    tools = ["skelex"] + (["peer"] if a.peer else [])
    rows = []
    tmp = tempfile.mkdtemp(prefix="skelex-peer-")
    try:
        for e in entries:
            mesh = os.path.join(a.bodies, e["file"])
            gt = json.load(open(os.path.join(a.bodies, e["joints"])))
            obj = os.path.join(tmp, e["id"] + ".obj")
            if a.peer:
                write_obj(mesh, obj)
            meas = {t: {"wall": [], "cpu": [], "err": None, "fail": None} for t in tools}
            for r in range(a.runs):
                for t in (tools if r % 2 == 0 else tools[::-1]):
                    wall, cpu, pos, fail = run_skelex(mesh, tmp) if t == "skelex" else run_peer(a.peer, obj, tmp)
                    m = meas[t]
                    m["wall"].append(wall)
                    m["cpu"].append(cpu)
                    if fail:
                        m["fail"] = fail[0][:80]
                    elif m["err"] is None:
                        m["err"] = limb_error_cm(pos, gt)
            row = {"id": e["id"]}
            for t in tools:
                m = meas[t]
                row[t] = {"wall": statistics.median(m["wall"]), "cpu": statistics.median(m["cpu"]),
                          "err": m["err"], "fail": m["fail"]}
            rows.append(row)
            line = f"{e['id']:<28}" + "".join(
                f"  {t}: {row[t]['wall']:5.2f} s wall {row[t]['cpu']:5.2f} s CPU "
                + (f"{row[t]['err']:5.2f} cm" if row[t]["err"] is not None else f"failed ({row[t]['fail']})")
                for t in tools)
            print(line, flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(_host_line("after"))
    print()

    def col(t, k):
        return [r[t][k] for r in rows if r[t][k] is not None]

    def cell(vals, fmt, unit):
        if not vals:
            return "-"
        return f"{statistics.median(vals):{fmt}} {unit} (median; {min(vals):{fmt}}-{max(vals):{fmt}})"

    names = {"skelex": "Skelex extract.py", "peer": "Pinocchio"}
    w = 42
    print(f"{'':<24}" + "".join(f"{names[t]:<{w}}" for t in tools) + ("ratio Pinocchio / Skelex" if a.peer else ""))
    stats = {t: {"wall": statistics.median(col(t, "wall")), "cpu": statistics.median(col(t, "cpu")),
                 "err": float(np.mean(col(t, "err"))) if col(t, "err") else None} for t in tools}
    print(f"{'wall per body':<24}" + "".join(f"{cell(col(t, 'wall'), '.2f', 's'):<{w}}" for t in tools)
          + (f"{stats['peer']['wall'] / stats['skelex']['wall']:.2f}" if a.peer else ""))
    print(f"{'CPU per body':<24}" + "".join(f"{cell(col(t, 'cpu'), '.2f', 's'):<{w}}" for t in tools)
          + (f"{stats['peer']['cpu'] / stats['skelex']['cpu']:.2f}" if a.peer else ""))
    errs = {t: (f"{stats[t]['err']:.2f} cm (mean of {len(col(t, 'err'))} bodies)" if stats[t]["err"] is not None
                else "-") for t in tools}
    ratio = (f"{stats['peer']['err'] / stats['skelex']['err']:.2f}"
             if a.peer and stats["peer"]["err"] and stats["skelex"]["err"] else "")
    print(f"{'limb-12 error':<24}" + "".join(f"{errs[t]:<{w}}" for t in tools) + ratio)
    fails = {t: sum(r[t]["fail"] is not None for r in rows) for t in tools}
    if any(fails.values()):
        print(f"{'failed bodies':<24}" + "".join(f"{fails[t]:<{w}}" for t in tools))
    return 0


if __name__ == "__main__":
    sys.exit(main())
