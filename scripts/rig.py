"""Rig body scans headlessly with the Skelex add-on's own code.

Runs inside Blender or with the ``bpy`` module::

    blender -b --python scripts/rig.py -- MESH -o OUT.blend [--export OUT.glb|OUT.fbx]
            [--preset mixamo] [--report OUT.png] [--weights auto|core] [--check]
    python scripts/rig.py MESH -o OUT.blend ...
    python scripts/rig.py --batch IN_DIR OUT_DIR [--jobs N] [--export-format glb|fbx]

``--joints FILE`` rigs with a known skeleton (a dev body's ``*.joints.json`` or a
``skelex.skeleton/1`` document, in the mesh file's coordinates) instead of
extracting one; ``--parts FILE.npy`` gives its part labels.  ``--check``
re-imports the exported glTF and verifies the joint names and that a rotated
knee bends the shin (shin vertices move, thigh vertices do not).

Batch mode runs one worker subprocess per scan (``--jobs`` at a time), skips
scans whose outputs exist (resumable), prints a progress bar and writes
``summary.csv`` (status, time, warnings, minimum joint confidence); one bad
scan never stops the batch.  Exit code: 0 on success, 1 on a rig error, 2 on
bad arguments.
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

SCAN_EXTENSIONS = (".obj", ".ply", ".stl", ".glb", ".gltf", ".fbx")


def script_args(argv):
    """Arguments for this script: those after ``--`` inside Blender, else ``argv[1:]``."""
    if "--" in argv:
        return argv[argv.index("--") + 1:]
    return argv[1:]


def parse(args):
    ap = argparse.ArgumentParser(prog="rig.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("mesh", nargs="?", help="scan to rig (OBJ, PLY, STL, glTF, FBX)")
    ap.add_argument("-o", "--output", help="output .blend")
    ap.add_argument("--export", help="also export the rig: OUT.glb, OUT.gltf or OUT.fbx")
    ap.add_argument("--preset", default="hanim2", choices=["hanim2", "hanim1", "mixamo", "unreal", "rigify"])
    ap.add_argument("--weights", default="auto", choices=["auto", "core"])
    ap.add_argument("--max-influences", type=int, default=4)
    ap.add_argument("--loa", default="LOA2", choices=["LOA1", "LOA2"])
    ap.add_argument("--proxy-above", type=int, default=60_000,
                    help="weight meshes with more vertices on the analysis proxy (0 = never)")
    ap.add_argument("--report", help="write a PNG report of parts and skeleton")
    ap.add_argument("--joints", help="rig with this skeleton instead of extracting one")
    ap.add_argument("--parts", help="part labels (.npy, one per vertex) for --joints")
    ap.add_argument("--check", action="store_true", help="re-import the glTF export and test a knee bend")
    ap.add_argument("--summary", help="write a JSON summary of this run (batch workers)")
    ap.add_argument("--batch", nargs=2, metavar=("IN_DIR", "OUT_DIR"))
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--export-format", default="glb", choices=["glb", "fbx", "none"])
    a = ap.parse_args(args)
    if a.batch is None and (a.mesh is None or a.output is None):
        ap.error("give MESH -o OUT.blend, or --batch IN_DIR OUT_DIR")
    return a


# ----------------------------------------------------------------------------- one scan

def _known_result(a, obj):
    """A result object from ``--joints``/``--parts``, mapped to the object's world space."""
    import numpy as np

    from core import prepare, skeleton
    from skelex_addon import rigging

    doc = json.load(open(a.joints))
    if doc.get("schema", "").startswith("skelex.skeleton"):
        sk = skeleton.Skeleton.from_json(doc["joints"])
    else:
        sk = skeleton.from_ground_truth(doc)
    M = np.array(obj.matrix_world)
    sk = sk.transformed(lambda P: P @ M[:3, :3].T + M[:3, 3])
    V, F = rigging.mesh_arrays(obj)
    V, F, _ = prepare.validate_mesh(V, F)
    frame = prepare.detect_frame(V, F)
    parts = np.load(a.parts).astype(np.int64) if a.parts else -np.ones(len(V), np.int64)
    names = list(doc.get("parts", {}).get("names", [])) if a.parts else []

    class Known:
        pass

    r = Known()
    r.skeleton, r.parts, r.part_names = sk, parts, names
    r.warnings, r.timings_s, r.missing = [f"skeleton read from {os.path.basename(a.joints)}"], {}, []
    r.prepared = Known()
    r.prepared.frame = frame
    return r


def rig_one(a):
    """Rig ``a.mesh``; returns a summary dict.  Raises SkelexError on failure."""
    import bpy

    import skelex_addon
    from skelex_addon import operators, rigging

    t0 = time.perf_counter()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    try:
        skelex_addon.register()
    except ValueError:
        pass  # already registered in this process
    objs = operators.import_scan(os.path.abspath(a.mesh), orient="AUTO")
    obj = objs[0]
    bpy.context.view_layer.update()
    if a.joints:
        known = _known_result(a, obj)
        rigging.EXTRACTOR = lambda V, F, progress: known
    settings = rigging.RigSettings(preset=a.preset, weights=a.weights.upper(),
                                   max_influences=a.max_influences, loa=a.loa,
                                   proxy_above=a.proxy_above)
    last = [-1]

    def progress(frac, text):
        pct = int(100 * frac)
        if pct // 10 != last[0] // 10:
            print(f"  {pct:3d}% {text}", flush=True)
        last[0] = pct

    rep = rigging.rig_object(bpy.context, obj, settings, progress)
    out = os.path.abspath(a.output)
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    bpy.ops.wm.save_as_mainfile(filepath=out, check_existing=False)
    if a.export:
        export(a.export)
    if a.report:
        write_report(a.report, obj, rep)
    conf = rep.armature.get("skelex_confidence", {})
    summary = {"mesh": a.mesh, "status": "ok", "time_s": round(time.perf_counter() - t0, 2),
               "method": rep.method, "bones": rep.n_bones, "vertices": rep.n_vertices,
               "warnings": list(rep.warnings),
               "timings_s": {k: round(float(v), 3) for k, v in rep.timings_s.items()},
               "min_confidence": round(min((float(conf[k]) for k in conf.keys()), default=float("nan")), 3),
               "bone_names": [b.name for b in rep.armature.data.bones]}
    if a.check:
        if not (a.export and a.export.lower().endswith((".glb", ".gltf"))):
            raise SystemExit("--check needs --export OUT.glb")
        summary["check"] = check_gltf(a.export, summary["bone_names"], a.preset)
    return summary


def export(path):
    import bpy

    path = os.path.abspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext in (".glb", ".gltf"):
        bpy.ops.export_scene.gltf(filepath=path, export_format="GLB" if ext == ".glb" else "GLTF_SEPARATE",
                                  export_skins=True, export_yup=True)
    elif ext == ".fbx":
        bpy.ops.export_scene.fbx(filepath=path, add_leaf_bones=False, use_armature_deform_only=True)
    else:
        raise SystemExit(f"unknown export type '{ext}' (use .glb, .gltf or .fbx)")


def write_report(path, obj, rep):
    """PNG of the parts and the skeleton (``core.report``); never fails the rig."""
    try:
        from core import report

        report.write_report(path, rep.result)
        print("  report:", path)
    except Exception as exc:
        print(f"  report not written: {exc}")


def check_gltf(path, bone_names, preset):
    """Re-import ``path``: same joint names; rotating the knee moves the shin, not the thigh."""
    import bpy
    import numpy as np

    from core.skeleton import bone_name_map

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=os.path.abspath(path))
    arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    meshes = [o for o in bpy.data.objects if o.type == "MESH"]
    if len(arms) != 1 or not meshes:
        raise RuntimeError(f"glTF check: expected one armature and a mesh, got {len(arms)} / {len(meshes)}")
    arm, mesh = arms[0], max(meshes, key=lambda o: len(o.data.vertices))
    got = sorted(b.name for b in arm.data.bones)
    if got != sorted(bone_names):
        raise RuntimeError(f"glTF check: joint names differ: {sorted(set(got) ^ set(bone_names))}")
    names = bone_name_map(preset)
    knee, hip = names["l_knee"], names["l_hip"]

    def group_weight(name):
        vg = mesh.vertex_groups[name]
        w = np.zeros(len(mesh.data.vertices))
        for v in mesh.data.vertices:
            for g in v.groups:
                if g.group == vg.index:
                    w[v.index] = g.weight
        return w

    def coords():
        dg = bpy.context.evaluated_depsgraph_get()
        dg.update()
        ev = mesh.evaluated_get(dg)
        me = ev.to_mesh()
        co = np.empty(len(me.vertices) * 3, np.float32)
        me.vertices.foreach_get("co", co)
        ev.to_mesh_clear()
        return co.reshape(-1, 3)

    shin, thigh = group_weight(knee) > 0.95, group_weight(hip) > 0.95
    rest = coords()
    pb = arm.pose.bones[knee]
    pb.rotation_mode = "XYZ"
    pb.rotation_euler = (np.radians(60), 0, 0)
    bpy.context.view_layer.update()
    moved = np.linalg.norm(coords() - rest, axis=1)
    res = {"shin_vertices": int(shin.sum()), "thigh_vertices": int(thigh.sum()),
           "shin_move_median": float(np.median(moved[shin])) if shin.any() else 0.0,
           "thigh_move_p95": float(np.percentile(moved[thigh], 95)) if thigh.any() else 0.0}
    if not (shin.sum() > 20 and thigh.sum() > 20 and res["shin_move_median"] > 0.02
            and res["thigh_move_p95"] < 0.05 * res["shin_move_median"]):
        raise RuntimeError(f"glTF check: the knee does not bend the shin alone: {res}")
    return res


# ----------------------------------------------------------------------------- batch

def _worker_command(mesh, out_blend, export_path, a, summary):
    script = os.path.abspath(__file__)
    rest = [mesh, "-o", out_blend, "--preset", a.preset, "--weights", a.weights,
            "--max-influences", str(a.max_influences), "--loa", a.loa, "--proxy-above", str(a.proxy_above),
            "--summary", summary]
    if export_path:
        rest += ["--export", export_path]
    try:
        import bpy

        in_blender = not getattr(bpy.app, "_is_module", None) and os.path.basename(
            bpy.app.binary_path or "").lower().startswith("blender")
    except ImportError:
        in_blender = False
    if in_blender:  # the worker gets this process's sys.path (site folders given by --python-expr)
        expr = f"import sys; sys.path[:0] = [p for p in {sys.path!r} if p not in sys.path]"
        return [bpy.app.binary_path, "-b", "--factory-startup", "--python-expr", expr, "--python", script,
                "--"] + rest
    return [sys.executable, script] + rest


def batch(a):
    in_dir, out_dir = a.batch
    os.makedirs(out_dir, exist_ok=True)
    scans = sorted(f for f in os.listdir(in_dir) if f.lower().endswith(SCAN_EXTENSIONS))
    rows, todo = [], []
    for f in scans:
        stem = os.path.splitext(f)[0]
        js = os.path.join(out_dir, stem + ".summary.json")
        if os.path.isfile(js) and os.path.isfile(os.path.join(out_dir, stem + ".blend")):
            rows.append(json.load(open(js)) | {"resumed": True})
        else:
            todo.append(f)
    print(f"batch: {len(scans)} scans, {len(scans) - len(todo)} already done, {len(todo)} to rig")
    # the machine's cores shared between the workers (no oversubscription by BLAS / numba threads)
    threads = str(max(1, (os.cpu_count() or 1) // max(1, a.jobs)))
    env = dict(os.environ, OMP_NUM_THREADS=threads, OPENBLAS_NUM_THREADS=threads, MKL_NUM_THREADS=threads,
               NUMBA_NUM_THREADS=threads)
    t_batch = time.perf_counter()
    done = [0]

    def run(f):
        stem = os.path.splitext(f)[0]
        js = os.path.join(out_dir, stem + ".summary.json")
        exp = None if a.export_format == "none" else os.path.join(out_dir, f"{stem}.{a.export_format}")
        cmd = _worker_command(os.path.join(in_dir, f), os.path.join(out_dir, stem + ".blend"), exp, a,
                              js + ".part")
        t = time.perf_counter()
        try:
            p = subprocess.run(cmd, capture_output=True, text=True, timeout=3600, env=env)
            if p.returncode == 0 and os.path.isfile(js + ".part"):
                os.replace(js + ".part", js)
                row = json.load(open(js))
            else:
                err = (p.stderr.strip().splitlines() or p.stdout.strip().splitlines() or ["failed"])[-1]
                row = {"mesh": f, "status": "error", "message": err[:300]}
        except subprocess.TimeoutExpired:
            row = {"mesh": f, "status": "error", "message": "timed out"}
        except Exception as exc:  # one bad scan (or worker) never stops the batch
            row = {"mesh": f, "status": "error", "message": f"{type(exc).__name__}: {exc}"[:300]}
        row.setdefault("time_s", round(time.perf_counter() - t, 2))
        done[0] += 1
        n = max(len(todo), 1)
        bar = "#" * int(30 * done[0] / n)
        print(f"\r[{bar:<30}] {done[0]}/{n} {f}: {row['status']}", flush=True)
        return row

    with ThreadPoolExecutor(max_workers=max(1, a.jobs)) as ex:
        rows += list(ex.map(run, todo))
    path = os.path.join(out_dir, "summary.csv")
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["mesh", "status", "resumed", "time_s", "vertices", "bones", "method", "extract_s", "weights_s",
                    "min_confidence", "n_warnings", "warnings", "message"])
        for r in sorted(rows, key=lambda r: os.path.basename(r.get("mesh", ""))):
            ts = r.get("timings_s", {})
            w.writerow([os.path.basename(r.get("mesh", "")), r.get("status"), int(bool(r.get("resumed"))),
                        r.get("time_s"), r.get("vertices", ""), r.get("bones", ""), r.get("method", ""),
                        round(ts["extract"], 2) if "extract" in ts else "",
                        round(ts["weights"], 2) if "weights" in ts else "",
                        r.get("min_confidence", ""), len(r.get("warnings", [])), " | ".join(r.get("warnings", [])),
                        r.get("message", "")])
    bad = sum(r.get("status") != "ok" for r in rows)
    print(f"batch: {len(rows) - bad} ok, {bad} failed in {time.perf_counter() - t_batch:.1f} s "
          f"({max(1, a.jobs)} job(s)); summary: {path}")
    return 0


def main(argv=None):
    a = parse(script_args(sys.argv if argv is None else argv))
    if a.batch:
        return batch(a)
    from core.errors import SkelexError

    try:
        summary = rig_one(a)
    except SkelexError as exc:
        print(f"skelex: error: {exc}", file=sys.stderr)
        if a.summary:
            json.dump({"mesh": a.mesh, "status": "error", "message": str(exc)}, open(a.summary, "w"))
        return 1
    print(f"rigged {a.mesh}: {summary['bones']} bones, {summary['method']}, {summary['time_s']} s -> {a.output}")
    for w in summary["warnings"]:
        print("  warning:", w)
    if "check" in summary:
        print("  glTF check:", summary["check"])
    if a.summary:
        json.dump(summary, open(a.summary, "w"), indent=1)
    return 0


if __name__ == "__main__":
    try:
        code = main()
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 2
    except BaseException:
        import traceback

        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)  # the bpy module can hang in its exit handlers
