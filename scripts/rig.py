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

Batch mode runs ``--jobs`` long-lived worker processes (``rig.py --serve``: Blender
or the ``bpy`` module started once, each scan rigged in a fresh empty scene), takes
the scans from one queue, skips scans whose outputs exist (resumable), prints a
progress bar and writes ``summary.csv`` (status, time, CPU seconds, warnings,
minimum joint confidence); one bad scan never stops the batch: a scan the worker
refuses is a failed row, a worker that dies (a crash, a signal, out of memory) or
hangs past the time limit fails its scan and is started again for the next.  Distinct scans get distinct output names
(``body.ply`` and ``body.obj`` in one folder give ``body.ply.blend`` and
``body.obj.blend``); OUT_DIR may not be IN_DIR nor lie inside it; a lock file
(``.skelex-batch.lock``) keeps a second batch out of the same OUT_DIR; Ctrl-C
stops the workers and still writes the summary.

Outputs are checked before any work: none may be an input (by path, symbolic
or hard link) or another output of the run, a directory, a device or a FIFO;
a symbolic link is written through to its target; every output is written to
a temporary file in its folder and renamed into place.

Exit code: 0 on success; 2 on a user error (bad arguments, outputs or scan: one
line ``skelex: error: ...``); 1 when a batch has failed scans or on an
unexpected failure; 130 when interrupted.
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
EXPORT_EXTENSIONS = (".glb", ".gltf", ".fbx")
LOCK_NAME = ".skelex-batch.lock"


def script_args(argv):
    """Arguments for this script: those after ``--`` inside Blender, else ``argv[1:]``."""
    if "--" in argv:
        return argv[argv.index("--") + 1:]
    return argv[1:]


class _OneLineParser(argparse.ArgumentParser):
    """Usage errors are one line, ``skelex: error: ...``, exit 2 (as every other user error)."""

    def error(self, message):
        self.exit(2, f"skelex: error: {message} (see --help)\n")


def parse(args):
    ap = _OneLineParser(prog="rig.py", description=__doc__.split("\n\n")[0])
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
    if a.batch is not None and (a.mesh or a.output or a.export or a.report or a.joints or a.parts):
        ap.error("--batch takes IN_DIR OUT_DIR only (no MESH, -o, --export, --report, --joints, --parts)")
    if a.output is not None and not a.output.lower().endswith(".blend"):
        ap.error(f"-o '{a.output}': the output is a Blender file, OUT.blend")
    if a.export is not None and not a.export.lower().endswith(EXPORT_EXTENSIONS):
        ap.error(f"--export '{a.export}': unknown export type (use .glb, .gltf or .fbx)")
    if a.check and not (a.export and a.export.lower().endswith((".glb", ".gltf"))):
        ap.error("--check needs --export OUT.glb (or .gltf)")
    if a.parts and not a.joints:
        ap.error("--parts goes with --joints")
    if a.jobs < 1 or a.max_influences < 1 or a.proxy_above < 0:
        ap.error("--jobs and --max-influences must be at least 1, --proxy-above at least 0")
    return a


# ----------------------------------------------------------------------------- one scan

def _known_result(a, obj):
    """A result object from ``--joints``/``--parts``, mapped to the object's world space."""
    import numpy as np

    from core import prepare, skeleton
    from skelex_addon import rigging

    from core.errors import SkelexError

    doc = a.joints_doc
    try:
        if str(doc.get("schema", "")).startswith("skelex.skeleton"):
            sk = skeleton.Skeleton.from_json(doc["joints"])
        else:
            sk = skeleton.from_ground_truth(doc)
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        raise SkelexError(f"--joints '{a.joints}' is not a skeleton document ({type(exc).__name__}: "
                          f"{' '.join(str(exc).split())[:120]}).") from None
    M = np.array(obj.matrix_world)
    sk = sk.transformed(lambda P: P @ M[:3, :3].T + M[:3, 3])
    V, F = rigging.mesh_arrays(obj)
    V, F, _ = prepare.validate_mesh(V, F)
    frame = prepare.detect_frame(V, F)
    parts = a.parts_array.astype(np.int64) if a.parts else -np.ones(len(V), np.int64)
    if len(parts) != len(V):
        raise SkelexError(f"--parts '{a.parts}' holds {len(parts):,} labels, the mesh has {len(V):,} vertices.")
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
    # an empty scene; not read_factory_settings: in a real Blender that also resets the
    # preferences, which disables the installed extensions and removes their wheels (scipy,
    # numba, trimesh) from the user's site-packages while this script still needs them
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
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
    save_blend(a.output)
    if a.export:
        export(a.export, a.inputs)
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
        summary["check"] = check_gltf(a.export, summary["bone_names"], a.preset)
    return summary


def _temp_name(folder, suffix):
    """A name in ``folder`` that does not exist yet (Blender's writers make the file themselves)."""
    import secrets

    while True:
        p = os.path.join(folder, f".skelex-{os.getpid()}-{secrets.token_hex(4)}{suffix}")
        if not os.path.lexists(p):
            return p


def save_blend(path):
    """Save the scene to ``path`` atomically: a temporary file in its folder, renamed into place.

    A symbolic link is written through to its target (the link stays).
    """
    import bpy

    target = os.path.realpath(path)
    folder = os.path.dirname(target)
    os.makedirs(folder, exist_ok=True)
    tmp = _temp_name(folder, ".blend")
    try:
        bpy.ops.wm.save_as_mainfile(filepath=tmp, check_existing=False, copy=True)
        os.replace(tmp, target)
    finally:
        for p in (tmp, tmp + "1"):
            if os.path.lexists(p):
                os.unlink(p)


def export(path, inputs=()):
    """Export the rig to ``path`` (.glb, .gltf with its .bin, .fbx) atomically.

    The exporter writes into a temporary folder beside the target; its files
    are renamed into place only if none of them is an input of the run.
    """
    import shutil
    import tempfile

    import bpy

    from core import safe_io
    from core.errors import SkelexError

    target = os.path.realpath(path)
    folder, base = os.path.split(target)
    ext = os.path.splitext(target)[1].lower()
    os.makedirs(folder, exist_ok=True)
    tmpdir = tempfile.mkdtemp(prefix=f".skelex-{os.getpid()}-", dir=folder)  # (pid: a batch clears a dead worker's)
    try:
        tmp = os.path.join(tmpdir, base)
        if ext in (".glb", ".gltf"):
            bpy.ops.export_scene.gltf(filepath=tmp, export_format="GLB" if ext == ".glb" else "GLTF_SEPARATE",
                                      export_skins=True, export_yup=True)
        elif ext == ".fbx":
            bpy.ops.export_scene.fbx(filepath=tmp, add_leaf_bones=False, use_armature_deform_only=True)
        else:
            raise SkelexError(f"--export '{path}': unknown export type (use .glb, .gltf or .fbx)")
        made = sorted(os.listdir(tmpdir))
        if base not in made:
            raise SkelexError(f"--export '{path}': Blender's exporter wrote no file.")
        for f in made:
            dest = os.path.join(folder, f)
            safe_io.check_outputs({"--export": dest}, inputs)
        for f in [f for f in made if f != base] + [base]:  # the main file last: complete when it appears
            os.replace(os.path.join(tmpdir, f), os.path.join(folder, f))
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)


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

    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)  # (see rig_one)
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

def _worker_args(mesh, out_blend, export_path, a, summary):
    """The single-scan arguments of one batch scan (what a worker rigs it with)."""
    rest = [mesh, "-o", out_blend, "--preset", a.preset, "--weights", a.weights,
            "--max-influences", str(a.max_influences), "--loa", a.loa, "--proxy-above", str(a.proxy_above),
            "--summary", summary]
    if export_path:
        rest += ["--export", export_path]
    return rest


def _worker_command(rest):
    """The command of a worker process running this script with ``rest``."""
    script = os.path.abspath(__file__)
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


#: Starts the line on which a ``--serve`` worker reports a scan (the rest is JSON); a line
#: of Blender's own output may precede it on the same line.
RESULT_MARK = "\x1eskelex-result "


def serve():
    """A batch worker (``rig.py --serve``): rig the scans sent on stdin, one JSON list of
    single-scan arguments a line, until stdin closes; report each on stdout after
    :data:`RESULT_MARK` (``status``, ``message``, ``cpu_s``: CPU seconds of the scan in
    this process, threads included).  Blender and the core are loaded once.  A scan that
    fails with a user error is reported and the next one is taken; after an unexpected
    failure (or out of memory) the worker reports it and exits, and the batch starts a
    fresh one.  Ctrl-C is the batch's: the worker ignores it (the batch stops it)."""
    import signal

    from core import mesh_io
    from core.errors import SkelexError

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import bpy  # noqa: F401  (start-up once: Blender, then the add-on and the core)
    import skelex_addon  # noqa: F401
    from core import pipeline  # noqa: F401

    cpu = _cpu_s
    for line in sys.stdin:
        c0, fatal = cpu(), False
        try:
            a = parse(json.loads(line))
            prepare_single(a)
            res = rig_one(a)
            res["cpu_s"] = round(cpu() - c0, 2)
            mesh_io.write_json(a.summary, res)
            res = {"status": "ok", "cpu_s": res["cpu_s"]}
        except SkelexError as exc:
            res = {"status": "error", "message": " ".join(str(exc).split())}
        except MemoryError:
            res, fatal = {"status": "error", "message": "out of memory; decimate the scan (for example to 500K "
                                                        "vertices) and retry."}, True
        except (Exception, SystemExit) as exc:  # a bug, not the user's: reported, then a fresh worker
            if os.environ.get("SKELEX_DEBUG"):
                import traceback

                traceback.print_exc()
            res, fatal = {"status": "error", "message": f"unexpected failure ({type(exc).__name__}: "
                                                        f"{' '.join(str(exc).split())[:200]}); please report it "
                                                        "with the scan."}, True
        res.setdefault("cpu_s", round(cpu() - c0, 2))
        sys.stdout.write("\n" + RESULT_MARK + json.dumps(res) + "\n")
        sys.stdout.flush()
        if fatal:
            return 1
    return 0


def _remove_temporaries(folder, pid):
    """Remove what a worker that died left of its atomic writes in ``folder`` (named by its pid)."""
    import shutil

    prefix = f".skelex-{pid}-"
    for f in os.listdir(folder):
        if f.startswith(prefix):
            p = os.path.join(folder, f)
            if os.path.isdir(p) and not os.path.islink(p):
                shutil.rmtree(p, ignore_errors=True)
            else:
                os.unlink(p)


def _cpu_s(children=False):
    """CPU seconds (user + system, all threads) of this process, or of its ended and
    waited-for children (None where the platform does not count them)."""
    try:
        import resource
    except ImportError:  # (Windows: the process's own time only)
        return None if children else time.process_time()
    r = resource.getrusage(resource.RUSAGE_CHILDREN if children else resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


class _Worker:
    """One ``rig.py --serve`` process of a batch and the threads that read its output."""

    def __init__(self, env):
        import collections
        import queue
        import threading

        self.p = subprocess.Popen(_worker_command(["--serve"]), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True, errors="replace", env=env, bufsize=1)
        self.results, self.err = queue.Queue(), collections.deque(maxlen=40)
        self.readers = [threading.Thread(target=self._read_out, daemon=True),
                        threading.Thread(target=self._read_err, daemon=True)]
        for t in self.readers:
            t.start()

    def _read_out(self):
        for line in self.p.stdout:
            i = line.find(RESULT_MARK)
            if i >= 0:
                try:
                    self.results.put(json.loads(line[i + len(RESULT_MARK):]))
                except ValueError:
                    pass
        self.results.put(None)  # the worker ended

    def _read_err(self):
        for line in self.p.stderr:
            if line.strip():
                self.err.append(line.rstrip())

    def rig(self, args, timeout):
        """The worker's report on one scan, or None when the worker died; raises
        ``subprocess.TimeoutExpired`` past ``timeout`` seconds (the worker is then killed)."""
        import queue

        self.err.clear()
        try:
            self.p.stdin.write(json.dumps(args) + "\n")
            self.p.stdin.flush()
        except OSError:  # (the worker already ended)
            pass
        try:
            return self.results.get(timeout=timeout)
        except queue.Empty:
            self.kill()
            raise subprocess.TimeoutExpired(self.p.args, timeout) from None

    def death(self):
        """Why the worker ended (after :meth:`rig` returned None): one line."""
        try:
            code = self.p.wait(30)
        except subprocess.TimeoutExpired:
            self.kill()
            code = self.p.returncode
        for t in self.readers:
            t.join(5)
        lines = [ln for ln in self.err if ln.startswith("skelex: error:")] or list(self.err)
        last = lines[-1].replace("skelex: error: ", "", 1) if lines else ""
        if code is not None and code < 0:
            return f"the worker died of signal {-code}" + (f": {last}" if last else "")
        return f"the worker ended with exit code {code}" + (f": {last}" if last else "")

    def close(self, timeout=60):
        try:
            self.p.stdin.close()
        except OSError:
            pass
        try:
            self.p.wait(timeout)
        except subprocess.TimeoutExpired:
            self.kill()

    def kill(self):
        if self.p.poll() is None:
            self.p.kill()
        self.p.wait()


def output_names(scans):
    """Distinct output names for the scans of one folder.

    A scan's outputs are named by its stem (``body.ply`` -> ``body.blend``)
    unless another scan has the same stem, in which case both keep their
    extension (``body.ply.blend``, ``body.obj.blend``).

    Parameters
    ----------
    scans : list of str
        File names (unique, as in one folder).

    Returns
    -------
    names : dict
        ``scan -> output stem``.
    """
    names = {f: os.path.splitext(f)[0] for f in scans}
    while True:
        seen = {}
        for f, n in names.items():
            seen.setdefault(n, []).append(f)
        clash = [f for fs in seen.values() if len(fs) > 1 for f in fs if names[f] != f]
        if not clash:
            return names
        for f in clash:
            names[f] = f


class _BatchLock:
    """An exclusive lock on OUT_DIR (``.skelex-batch.lock``): one batch writes into a folder at a time."""

    def __init__(self, out_dir):
        self.path = os.path.join(out_dir, LOCK_NAME)
        self.fh = None

    def acquire(self):
        from core.errors import SkelexError

        fd = os.open(self.path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
        self.fh = os.fdopen(fd, "r+")
        try:
            import fcntl

            fcntl.flock(self.fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # no flock (Windows): the lock file's pid
            self.fh.seek(0)
            other = self.fh.read().strip()
            if other.isdigit() and int(other) != os.getpid() and _alive(int(other)):
                self.fh.close()
                raise SkelexError(f"another batch (pid {other}) is writing into '{os.path.dirname(self.path)}' "
                                  f"(lock file {LOCK_NAME}); wait for it or give another OUT_DIR.")
        except OSError:
            self.fh.seek(0)
            other = self.fh.read().strip() or "?"
            self.fh.close()
            raise SkelexError(f"another batch (pid {other}) is writing into '{os.path.dirname(self.path)}' "
                              f"(lock file {LOCK_NAME}); wait for it or give another OUT_DIR.") from None
        self.fh.seek(0)
        self.fh.truncate()
        self.fh.write(str(os.getpid()))
        self.fh.flush()

    def release(self):
        if self.fh is not None:
            try:
                os.unlink(self.path)
            except OSError:
                pass
            self.fh.close()
            self.fh = None


def _alive(pid):
    try:
        os.kill(pid, 0)
        return True
    except OSError:
        return False


def check_batch_dirs(in_dir, out_dir):
    """Refuse a missing IN_DIR and an OUT_DIR that is IN_DIR, inside it, a file or not writable (before any work)."""
    from core import safe_io
    from core.errors import SkelexError

    if not os.path.lexists(in_dir):
        raise SkelexError(f"--batch IN_DIR '{in_dir}': no such folder.")
    if not os.path.isdir(in_dir):
        raise SkelexError(f"--batch IN_DIR '{in_dir}' is not a folder.")
    if not os.access(in_dir, os.R_OK | os.X_OK):
        raise SkelexError(f"--batch IN_DIR '{in_dir}': permission denied.")
    rin, rout = os.path.realpath(in_dir), os.path.realpath(out_dir)
    if rout == rin:
        raise SkelexError(f"--batch OUT_DIR '{out_dir}' is IN_DIR: the rigs would overwrite scans and be taken "
                          "for scans on the next run; give another folder.")
    if os.path.commonpath([rin, rout]) == rin:
        raise SkelexError(f"--batch OUT_DIR '{out_dir}' is inside IN_DIR '{in_dir}'; give a folder outside it.")
    if os.path.lexists(out_dir) and not os.path.isdir(out_dir):
        raise SkelexError(f"--batch OUT_DIR '{out_dir}' is not a folder.")
    safe_io.check_outputs({"OUT_DIR": os.path.join(out_dir, "summary.csv")})


def batch(a):
    from core import mesh_io
    from core.errors import SkelexError

    in_dir, out_dir = a.batch
    check_batch_dirs(in_dir, out_dir)
    os.makedirs(out_dir, exist_ok=True)
    lock = _BatchLock(out_dir)
    lock.acquire()
    try:
        return _batch(a, in_dir, out_dir, mesh_io, SkelexError)
    finally:
        lock.release()


def _batch(a, in_dir, out_dir, mesh_io, SkelexError):
    scans = sorted(f for f in os.listdir(in_dir)
                   if f.lower().endswith(SCAN_EXTENSIONS) and not f.startswith(".skelex-"))
    names = output_names(scans)
    rows, todo = {}, []
    for f in scans:
        stem = names[f]
        js = os.path.join(out_dir, stem + ".summary.json")
        if os.path.isfile(js) and os.path.isfile(os.path.join(out_dir, stem + ".blend")):
            try:
                row = json.load(open(js))
            except ValueError:
                todo.append(f)
                continue
            rows[f] = dict(row, mesh=f, resumed=True)
        else:
            todo.append(f)
    print(f"batch: {len(scans)} scans, {len(scans) - len(todo)} already done, {len(todo)} to rig", flush=True)
    # the machine's cores shared between the workers (no oversubscription by BLAS / numba threads)
    threads = str(max(1, (os.cpu_count() or 1) // max(1, a.jobs)))
    env = dict(os.environ, OMP_NUM_THREADS=threads, OPENBLAS_NUM_THREADS=threads, MKL_NUM_THREADS=threads,
               NUMBA_NUM_THREADS=threads)
    t_batch = time.perf_counter()
    done = [0]
    import threading

    stop = threading.Event()
    workers, guard, local = set(), threading.Lock(), threading.local()

    def run(f):
        if stop.is_set():
            return
        stem = names[f]
        js = os.path.join(out_dir, stem + ".summary.json")
        exp = None if a.export_format == "none" else os.path.join(out_dir, f"{stem}.{a.export_format}")
        args = _worker_args(os.path.join(in_dir, f), os.path.join(out_dir, stem + ".blend"), exp, a, js + ".part")
        t = time.perf_counter()
        try:
            w = getattr(local, "worker", None)
            if w is None or w.p.poll() is not None:
                with guard:
                    if stop.is_set():
                        return
                    w = local.worker = _Worker(env)
                    workers.add(w)
            try:
                res = w.rig(args, timeout=3600)
            except subprocess.TimeoutExpired:
                local.worker = None
                _remove_temporaries(out_dir, w.p.pid)
                raise
            if res is None:  # the worker died on this scan: the next one gets a fresh worker
                local.worker = None
            if stop.is_set():
                row = {"mesh": f, "status": "interrupted", "message": "stopped by Ctrl-C"}
            elif res is None:
                row = {"mesh": f, "status": "error", "message": w.death()[:300]}
                _remove_temporaries(out_dir, w.p.pid)
            elif res.get("status") == "ok" and os.path.isfile(js + ".part"):
                os.replace(js + ".part", js)
                row = dict(json.load(open(js)), mesh=f)
            else:
                row = {"mesh": f, "status": "error", "message": str(res.get("message") or "failed")[:300],
                       "cpu_s": res.get("cpu_s")}
        except subprocess.TimeoutExpired:
            row = {"mesh": f, "status": "error", "message": "timed out (3600 s); the worker was stopped"}
        except Exception as exc:  # one bad scan (or worker) never stops the batch
            row = {"mesh": f, "status": "error", "message": f"{type(exc).__name__}: {exc}"[:300]}
        if os.path.lexists(js + ".part"):
            os.unlink(js + ".part")
        row.setdefault("time_s", round(time.perf_counter() - t, 2))
        with guard:
            rows[f] = row
            done[0] += 1
            n = max(len(todo), 1)
            bar = "#" * int(30 * done[0] / n)
            print(f"\r[{bar:<30}] {done[0]}/{n} {f}: {row['status']}", flush=True)

    interrupted = False
    ex = ThreadPoolExecutor(max_workers=max(1, a.jobs))
    try:
        futures = [ex.submit(run, f) for f in todo]
        for fu in futures:
            while True:
                try:
                    fu.result(timeout=0.5)
                    break
                except TimeoutError:
                    continue
    except KeyboardInterrupt:
        interrupted = True
        stop.set()
        with guard:
            procs = [w.p for w in workers]
        for p in procs:
            if p.poll() is None:
                p.terminate()
        deadline = time.time() + 10
        for p in procs:
            try:
                p.wait(max(0.1, deadline - time.time()))
            except subprocess.TimeoutExpired:
                p.kill()
    finally:
        ex.shutdown(wait=True, cancel_futures=True)
        for w in list(workers):
            w.close()
    for f in todo:
        rows.setdefault(f, {"mesh": f, "status": "interrupted" if interrupted else "error",
                            "message": "not run (Ctrl-C)" if interrupted else "not run"})
    path = os.path.join(out_dir, "summary.csv")
    with mesh_io.atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["mesh", "status", "resumed", "time_s", "cpu_s", "vertices", "bones", "method", "extract_s",
                    "weights_s", "min_confidence", "n_warnings", "warnings", "message"])
        for f in sorted(rows):
            r = rows[f]
            ts = r.get("timings_s", {})
            w.writerow([f, r.get("status"), int(bool(r.get("resumed"))),
                        r.get("time_s"), "" if r.get("cpu_s") is None else r["cpu_s"],
                        r.get("vertices", ""), r.get("bones", ""), r.get("method", ""),
                        round(ts["extract"], 2) if "extract" in ts else "",
                        round(ts["weights"], 2) if "weights" in ts else "",
                        r.get("min_confidence", ""), len(r.get("warnings", [])), " | ".join(r.get("warnings", [])),
                        r.get("message", "")])
    bad = sum(r.get("status") != "ok" for r in rows.values())
    word = "interrupted" if interrupted else "done"
    kids = _cpu_s(children=True)  # (the workers: all ended and waited for by now)
    cpu = "" if kids is None else f", {_cpu_s() + kids:.1f} CPU s, the workers' start-up included"
    print(f"batch {word}: {len(rows) - bad} ok, {bad} failed or not run in {time.perf_counter() - t_batch:.1f} s "
          f"({max(1, a.jobs)} job(s){cpu}); summary: {path}", flush=True)
    if interrupted:
        return 130
    return 1 if bad else 0


def prepare_single(a):
    """Everything a single rig checks before any work (bpy-free): side inputs, outputs, the scan's header.

    Sets ``a.inputs`` (files the run reads), ``a.joints_doc``, ``a.parts_array``.
    """
    import numpy as np

    from core import mesh_io, safe_io
    from core.errors import SkelexError

    ext = os.path.splitext(a.mesh)[1].lower()
    if ext not in SCAN_EXTENSIONS:
        raise SkelexError(f"'{os.path.basename(a.mesh)}': unsupported type '{ext or '(none)'}'; use "
                          + ", ".join(SCAN_EXTENSIONS) + ".")
    a.inputs = safe_io.scan_inputs(a.mesh) + [os.path.abspath(p) for p in (a.joints, a.parts) if p]
    a.joints_doc = a.parts_array = None
    if a.joints:
        raw = safe_io.read_regular(a.joints, 64 << 20, base=os.path.dirname(os.path.abspath(a.joints)),
                                   what=f"--joints '{a.joints}'")
        try:
            a.joints_doc = json.loads(raw.decode("utf-8"))
        except RecursionError:
            raise SkelexError(f"--joints '{a.joints}': the JSON is nested too deeply.") from None
        except (UnicodeDecodeError, ValueError) as exc:
            raise SkelexError(f"--joints '{a.joints}' is not valid JSON ({str(exc).splitlines()[0][:100]}).") \
                from None
        if not isinstance(a.joints_doc, dict):
            raise SkelexError(f"--joints '{a.joints}' is not a skeleton document (a JSON object is needed).")
    if a.parts:
        import io

        raw = safe_io.read_regular(a.parts, 256 << 20, base=os.path.dirname(os.path.abspath(a.parts)),
                                   what=f"--parts '{a.parts}'")
        try:
            arr = np.load(io.BytesIO(raw), allow_pickle=False)
        except (ValueError, OSError, EOFError) as exc:
            raise SkelexError(f"--parts '{a.parts}' is not a .npy array ({' '.join(str(exc).split())[:100]}).") \
                from None
        if arr.ndim != 1 or not np.issubdtype(arr.dtype, np.integer):
            raise SkelexError(f"--parts '{a.parts}' must be one integer label per vertex, got {arr.dtype} "
                              f"{arr.shape}.")
        a.parts_array = arr
    outputs = {"-o": a.output, "--export": a.export, "--report": a.report, "--summary": a.summary}
    if a.export and a.export.lower().endswith(".gltf"):
        outputs["--export's buffer"] = os.path.splitext(a.export)[0] + ".bin"
    safe_io.check_outputs(outputs, a.inputs)
    mesh_io.read_scan(a.mesh)  # file kind, links, header counts against the size (the full check at import)


def main(argv=None):
    args = script_args(sys.argv if argv is None else argv)
    if args == ["--serve"]:  # a batch's worker (see serve)
        return serve()
    a = parse(args)
    from core.errors import SkelexError

    try:
        if a.batch:
            return batch(a)
        prepare_single(a)
        summary = rig_one(a)
    except SkelexError as exc:
        msg = " ".join(str(exc).split())
        print(f"skelex: error: {msg}", file=sys.stderr)
        if a.summary and not a.batch:
            try:
                from core import mesh_io

                mesh_io.write_json(a.summary, {"mesh": a.mesh, "status": "error", "message": msg})
            except (OSError, SkelexError):
                pass
        return 2
    except MemoryError:
        print("skelex: error: out of memory; decimate the scan (for example to 500K vertices) and retry.",
              file=sys.stderr)
        return 2
    from core import mesh_io

    print(f"rigged {a.mesh}: {summary['bones']} bones, {summary['method']}, {summary['time_s']} s -> {a.output}")
    for w in summary["warnings"]:
        print("  warning:", w)
    if "check" in summary:
        print("  glTF check:", summary["check"])
    if a.summary:
        mesh_io.write_json(a.summary, summary)
    return 0


if __name__ == "__main__":
    try:
        code = main()
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 2
        if not isinstance(exc.code, (int, type(None))):
            print(f"skelex: error: {exc.code}", file=sys.stderr)
    except KeyboardInterrupt:
        print("skelex: interrupted; the outputs of this scan were not written.", file=sys.stderr)
        code = 130
    except BaseException as exc:  # a bug, not the user's: one line (SKELEX_DEBUG=1 shows the traceback)
        if os.environ.get("SKELEX_DEBUG"):
            import traceback

            traceback.print_exc()
        print(f"skelex: error: unexpected failure ({type(exc).__name__}: {' '.join(str(exc).split())[:200]}); "
              "please report it with the scan.", file=sys.stderr)
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)  # the bpy module can hang in its exit handlers
