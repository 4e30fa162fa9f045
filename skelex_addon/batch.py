"""A batch of rigs (``scripts/rig.py --batch``), bpy-free: the worker processes, the lock on
the output folder, the output names, the summary table.

A batch runs long-lived worker processes (``rig.py --serve``: Blender or the ``bpy``
module started once); :class:`Worker` sends each one the arguments of a scan and reads
its report (a line after :data:`RESULT_MARK`), and tells a worker that died or hung from
a scan that failed.
"""
import collections
import csv
import json
import os
import queue
import shutil
import subprocess
import threading
import time

from ._core import SkelexError, mesh_io, safe_io

LOCK_NAME = ".skelex-batch.lock"
#: The columns of ``summary.csv``, one row per scan.
SUMMARY_COLUMNS = ["mesh", "status", "resumed", "time_s", "cpu_s", "vertices", "bones", "method", "extract_s",
                   "weights_s", "min_confidence", "n_warnings", "warnings", "message"]


#: Starts the line on which a ``--serve`` worker reports a scan (the rest is JSON); a line
#: of Blender's own output may precede it on the same line.
RESULT_MARK = "\x1eskelex-result "


def remove_temporaries(folder, pid):
    """Remove what a worker that died left of its atomic writes in ``folder`` (named by its pid)."""
    prefix = f".skelex-{pid}-"
    for f in os.listdir(folder):
        if f.startswith(prefix):
            p = os.path.join(folder, f)
            if os.path.isdir(p) and not os.path.islink(p):
                shutil.rmtree(p, ignore_errors=True)
            else:
                os.unlink(p)


def cpu_s(children=False):
    """CPU seconds (user + system, all threads) of this process, or of its ended and
    waited-for children (None where the platform does not count them)."""
    try:
        import resource
    except ImportError:  # (Windows: the process's own time only)
        return None if children else time.process_time()
    r = resource.getrusage(resource.RUSAGE_CHILDREN if children else resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


class Worker:
    """One ``rig.py --serve`` process of a batch and the threads that read its output."""

    def __init__(self, command, env):
        self.p = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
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


class BatchLock:
    """An exclusive lock on OUT_DIR (``.skelex-batch.lock``): one batch writes into a folder at a time."""

    def __init__(self, out_dir):
        self.path = os.path.join(out_dir, LOCK_NAME)
        self.fh = None

    def acquire(self):
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
        self.fh = os.fdopen(fd, "r+")
        try:
            import fcntl

            fcntl.flock(self.fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # no flock (Windows): the lock file's pid
            self.fh.seek(0)
            other = self.fh.read().strip()
            if other.isdigit() and int(other) != os.getpid() and alive(int(other)):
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


def alive(pid):
    try:
        os.kill(pid, 0)
        return True
    except OSError:
        return False


def check_batch_dirs(in_dir, out_dir):
    """Refuse a missing IN_DIR and an OUT_DIR that is IN_DIR, inside it, a file or not writable (before any work)."""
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


def write_summary(path, rows):
    """``summary.csv`` (:data:`SUMMARY_COLUMNS`) of the batch's rows (``scan -> row dict``), atomically."""
    with mesh_io.atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(SUMMARY_COLUMNS)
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
