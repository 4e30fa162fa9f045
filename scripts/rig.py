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

def rig_one(a):
    """Rig ``a.mesh``; returns a summary dict.  Raises SkelexError on failure."""
    import bpy

    import skelex_addon
    from skelex_addon import headless, operators, rigging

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
    extractor = None
    if a.joints:
        known = headless.known_input(a.joints_doc, obj, a.parts_array if a.parts else None,
                                     what=f"--joints '{a.joints}'", parts_what=f"--parts '{a.parts}'",
                                     label=os.path.basename(a.joints))
        extractor = lambda V, F, progress: known  # noqa: E731
    settings = rigging.RigSettings(preset=a.preset, weights=a.weights.upper(),
                                   max_influences=a.max_influences, loa=a.loa,
                                   proxy_above=a.proxy_above)
    last = [-1]

    def progress(frac, text):
        pct = int(100 * frac)
        if pct // 10 != last[0] // 10:
            print(f"  {pct:3d}% {text}", flush=True)
        last[0] = pct

    rep = rigging.rig_object(bpy.context, obj, settings, progress, extractor=extractor)
    headless.save_blend(a.output)
    if a.export:
        headless.export(a.export, a.inputs)
    if a.report:
        headless.write_report(a.report, obj, rep)
    conf = rep.armature.get("skelex_confidence", {})
    summary = {"mesh": a.mesh, "status": "ok", "time_s": round(time.perf_counter() - t0, 2),
               "method": rep.method, "bones": rep.n_bones, "vertices": rep.n_vertices,
               "warnings": list(rep.warnings),
               "timings_s": {k: round(float(v), 3) for k, v in rep.timings_s.items()},
               "min_confidence": round(min((float(conf[k]) for k in conf.keys()), default=float("nan")), 3),
               "bone_names": [b.name for b in rep.armature.data.bones]}
    if a.check:
        summary["check"] = headless.check_gltf(a.export, summary["bone_names"], a.preset)
    return summary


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


def serve():
    """A batch worker (``rig.py --serve``): rig the scans sent on stdin, one JSON list of
    single-scan arguments a line, until stdin closes; report each on stdout after
    :data:`skelex_addon.batch.RESULT_MARK` (``status``, ``message``, ``cpu_s``: CPU seconds
    of the scan in this process, threads included).  Blender and the core are loaded once.
    A scan that fails with a user error is reported and the next one is taken; after an
    unexpected failure (or out of memory) the worker reports it and exits, and the batch
    starts a fresh one.  Ctrl-C is the batch's: the worker ignores it (the batch stops it)."""
    import signal

    from core import mesh_io
    from core.errors import SkelexError

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import bpy  # noqa: F401  (start-up once: Blender, then the add-on and the core)
    import skelex_addon  # noqa: F401
    from core import pipeline  # noqa: F401
    from skelex_addon.batch import RESULT_MARK, cpu_s

    for line in sys.stdin:
        c0, fatal = cpu_s(), False
        try:
            a = parse(json.loads(line))
            prepare_single(a)
            res = rig_one(a)
            res["cpu_s"] = round(cpu_s() - c0, 2)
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
        res.setdefault("cpu_s", round(cpu_s() - c0, 2))
        sys.stdout.write("\n" + RESULT_MARK + json.dumps(res) + "\n")
        sys.stdout.flush()
        if fatal:
            return 1
    return 0


def batch(a):
    """Rig every scan of ``a.batch``'s IN_DIR into OUT_DIR (see the module docstring); the exit code."""
    from skelex_addon import batch as batches

    in_dir, out_dir = a.batch
    batches.check_batch_dirs(in_dir, out_dir)
    os.makedirs(out_dir, exist_ok=True)
    lock = batches.BatchLock(out_dir)
    lock.acquire()
    try:
        run = _BatchRun(a, in_dir, out_dir)
        interrupted = run.run_all()
        return run.finish(interrupted)
    finally:
        lock.release()


class _BatchRun:
    """One batch: the scans still to rig, the workers (one per job thread), the rows."""

    def __init__(self, a, in_dir, out_dir):
        import threading

        from skelex_addon import batch as batches

        self.batches, self.a, self.in_dir, self.out_dir = batches, a, in_dir, out_dir
        scans = sorted(f for f in os.listdir(in_dir)
                       if f.lower().endswith(SCAN_EXTENSIONS) and not f.startswith(".skelex-"))
        self.names = batches.output_names(scans)
        self.rows, self.todo = {}, []
        for f in scans:
            stem = self.names[f]
            js = os.path.join(out_dir, stem + ".summary.json")
            if os.path.isfile(js) and os.path.isfile(os.path.join(out_dir, stem + ".blend")):
                try:
                    row = json.load(open(js))
                except ValueError:
                    self.todo.append(f)
                    continue
                self.rows[f] = dict(row, mesh=f, resumed=True)
            else:
                self.todo.append(f)
        print(f"batch: {len(scans)} scans, {len(scans) - len(self.todo)} already done, {len(self.todo)} to rig",
              flush=True)
        # the machine's cores shared between the workers (no oversubscription by BLAS / numba threads)
        threads = str(max(1, (os.cpu_count() or 1) // max(1, a.jobs)))
        self.env = dict(os.environ, OMP_NUM_THREADS=threads, OPENBLAS_NUM_THREADS=threads,
                        MKL_NUM_THREADS=threads, NUMBA_NUM_THREADS=threads)
        self.t0 = time.perf_counter()
        self.done = 0
        self.stop = threading.Event()
        self.workers, self.guard, self.local = set(), threading.Lock(), threading.local()

    def _worker(self):
        """This job thread's worker, a fresh one when it has none or it ended (None once stopped)."""
        w = getattr(self.local, "worker", None)
        if w is None or w.p.poll() is not None:
            with self.guard:
                if self.stop.is_set():
                    return None
                w = self.local.worker = self.batches.Worker(_worker_command(["--serve"]), self.env)
                self.workers.add(w)
        return w

    def _rig(self, f, js):
        """The row of scan ``f`` rigged by this thread's worker (its summary at ``js``)."""
        stem, a = self.names[f], self.a
        exp = None if a.export_format == "none" else os.path.join(self.out_dir, f"{stem}.{a.export_format}")
        args = _worker_args(os.path.join(self.in_dir, f), os.path.join(self.out_dir, stem + ".blend"), exp, a,
                            js + ".part")
        w = self._worker()
        if w is None:
            return None
        try:
            res = w.rig(args, timeout=3600)
        except subprocess.TimeoutExpired:
            self.local.worker = None
            self.batches.remove_temporaries(self.out_dir, w.p.pid)
            raise
        if res is None:  # the worker died on this scan: the next one gets a fresh worker
            self.local.worker = None
        if self.stop.is_set():
            return {"mesh": f, "status": "interrupted", "message": "stopped by Ctrl-C"}
        if res is None:
            row = {"mesh": f, "status": "error", "message": w.death()[:300]}
            self.batches.remove_temporaries(self.out_dir, w.p.pid)
            return row
        if res.get("status") == "ok" and os.path.isfile(js + ".part"):
            os.replace(js + ".part", js)
            return dict(json.load(open(js)), mesh=f)
        return {"mesh": f, "status": "error", "message": str(res.get("message") or "failed")[:300],
                "cpu_s": res.get("cpu_s")}

    def run(self, f):
        """Rig scan ``f`` (a job thread) and record its row; one bad scan never stops the batch."""
        if self.stop.is_set():
            return
        js = os.path.join(self.out_dir, self.names[f] + ".summary.json")
        t = time.perf_counter()
        try:
            row = self._rig(f, js)
            if row is None:
                return
        except subprocess.TimeoutExpired:
            row = {"mesh": f, "status": "error", "message": "timed out (3600 s); the worker was stopped"}
        except Exception as exc:  # (a worker that cannot start, a bad summary)
            row = {"mesh": f, "status": "error", "message": f"{type(exc).__name__}: {exc}"[:300]}
        if os.path.lexists(js + ".part"):
            os.unlink(js + ".part")
        row.setdefault("time_s", round(time.perf_counter() - t, 2))
        with self.guard:
            self.rows[f] = row
            self.done += 1
            n = max(len(self.todo), 1)
            bar = "#" * int(30 * self.done / n)
            print(f"\r[{bar:<30}] {self.done}/{n} {f}: {row['status']}", flush=True)

    def run_all(self):
        """Rig the scans on ``--jobs`` threads; True when Ctrl-C stopped the batch."""
        interrupted = False
        ex = ThreadPoolExecutor(max_workers=max(1, self.a.jobs))
        try:
            futures = [ex.submit(self.run, f) for f in self.todo]
            for fu in futures:
                while True:
                    try:
                        fu.result(timeout=0.5)
                        break
                    except TimeoutError:
                        continue
        except KeyboardInterrupt:
            interrupted = True
            self.stop.set()
            with self.guard:
                procs = [w.p for w in self.workers]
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
            for w in list(self.workers):
                w.close()
        return interrupted

    def finish(self, interrupted):
        """Write ``summary.csv`` and print the totals; the exit code."""
        rows = self.rows
        for f in self.todo:
            rows.setdefault(f, {"mesh": f, "status": "interrupted" if interrupted else "error",
                                "message": "not run (Ctrl-C)" if interrupted else "not run"})
        path = os.path.join(self.out_dir, "summary.csv")
        self.batches.write_summary(path, rows)
        bad = sum(r.get("status") != "ok" for r in rows.values())
        word = "interrupted" if interrupted else "done"
        cpu_s = self.batches.cpu_s
        kids = cpu_s(children=True)  # (the workers: all ended and waited for by now)
        cpu = "" if kids is None else f", {cpu_s() + kids:.1f} CPU s, the workers' start-up included"
        print(f"batch {word}: {len(rows) - bad} ok, {bad} failed or not run in {time.perf_counter() - self.t0:.1f} s "
              f"({max(1, self.a.jobs)} job(s){cpu}); summary: {path}", flush=True)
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
