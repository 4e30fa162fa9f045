"""Hostile and broken scans (tests/hostile.py) through ``extract.py`` and ``rig.py``.

Every case ends with exit 2 and exactly one line on stderr (``skelex: error:``),
or with a correct result (the sample body's skeleton, a rigged .blend and
.glb); no signal, no traceback, no run past 60 s, no peak memory above 1.5 GB
(each child's own peak, from ``os.wait4``; an address-space limit guards the
machine), no byte of a file outside the scan's folder in any output, and the
scans byte-identical after all runs, a batch included.

The cases run as subprocesses, two at a time (the CI machine has two cores);
``rig.py`` refuses most of them before it imports ``bpy``, the rest go through
the add-on's ``import_scan`` (its bpy-free pre-check, then Blender's importer).
"""
import collections
import csv
import hashlib
import json
import os
import resource
import signal
import stat
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from conftest import ROOT

import hostile

PY = sys.executable
EXTRACT = os.path.join(ROOT, "scripts", "extract.py")
RIG = os.path.join(ROOT, "scripts", "rig.py")
TIMEOUT_S = 60
PEAK_LIMIT_KB = 1.5 * 2**20          # 1.5 GB resident, for files under 10 MB
AS_GUARD = 8 << 30                  # address space: bpy and numba reserve much more than they touch
REQUIRED_CLASSES = {"huge declared counts", "truncation", "wrong counts", "bad indices", "NaN/inf/1e300",
                    "external references", "devices", "FIFO", "symlink out", "symlink loop", "directories",
                    "empty", "instancing bombs", "node cycles", "zero-area/degenerate", "permission denied",
                    "inconsistent", "correct file"}
REQUIRED_FORMATS = {"ply ascii", "ply binary", "obj", "stl ascii", "stl binary", "off", "gltf", "glb"}

try:
    import bpy  # noqa: F401

    HAVE_BPY = True
except ImportError:
    HAVE_BPY = False


Run = collections.namedtuple("Run", "rc out err seconds peak_kb timed_out")


def _guard():
    resource.setrlimit(resource.RLIMIT_AS, (AS_GUARD, AS_GUARD))


def run_measured(cmd, timeout=TIMEOUT_S, cwd=None, env=None):
    """Run ``cmd``; its exit code, output, time and its own peak resident memory (KB)."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         cwd=cwd, env=env, preexec_fn=_guard, start_new_session=True)
    bufs = {}

    def drain(name, fh):
        bufs[name] = fh.read()

    readers = [threading.Thread(target=drain, args=(n, f)) for n, f in (("out", p.stdout), ("err", p.stderr))]
    for r in readers:
        r.start()
    killed = []

    def kill():
        killed.append(True)
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except OSError:
            pass

    timer = threading.Timer(timeout, kill)
    timer.start()
    _, status, usage = os.wait4(p.pid, 0)
    timer.cancel()
    p.returncode = os.waitstatus_to_exitcode(status)
    for r in readers:
        r.join()
    return Run(p.returncode, bufs["out"].decode("utf-8", "replace"), bufs["err"].decode("utf-8", "replace"),
               time.perf_counter() - t0, usage.ru_maxrss, bool(killed))


def _tree_digest(folder):
    """Every entry of ``folder`` (recursive): file bytes, link targets, kinds and modes."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(folder):
        for n in dirnames + filenames:
            p = os.path.join(dirpath, n)
            st = os.lstat(p)
            rel = os.path.relpath(p, folder)
            if stat.S_ISLNK(st.st_mode):
                out[rel] = ("link", os.readlink(p))
            elif stat.S_ISREG(st.st_mode):
                os.chmod(p, st.st_mode | stat.S_IRUSR) if not st.st_mode & stat.S_IRUSR else None
                with open(p, "rb") as fh:
                    out[rel] = ("file", hashlib.sha256(fh.read()).hexdigest(), stat.S_IMODE(st.st_mode))
                os.chmod(p, stat.S_IMODE(st.st_mode))
            else:
                out[rel] = ("other", stat.S_IFMT(st.st_mode))
    return out


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    root = str(tmp_path_factory.mktemp("hostile"))
    cases = hostile.build(root)
    scans = os.path.join(root, "scans")
    return {"root": root, "scans": scans, "cases": cases, "digest": _tree_digest(scans)}


def _joints(path):
    doc = json.load(open(path))
    return {k: np.array(v["position"], float) for k, v in doc["joints"].items()}


@pytest.fixture(scope="module")
def runs(corpus):
    """Every case through extract.py, and through rig.py when bpy is there (two at a time)."""
    root, scans = corpus["root"], corpus["scans"]
    jobs = []
    for c in corpus["cases"]:
        out = os.path.join(root, "out", "extract", c.name)
        os.makedirs(out)
        jobs.append(("extract", c, [PY, EXTRACT, os.path.join(scans, c.name), "-o", os.path.join(out, "s.json"),
                                    "--labels", os.path.join(out, "labels.npy"), "-q"]))
        if HAVE_BPY:
            out = os.path.join(root, "out", "rig", c.name)
            os.makedirs(out)
            jobs.append(("rig", c, [PY, RIG, os.path.join(scans, c.name), "-o", os.path.join(out, "r.blend"),
                                    "--export", os.path.join(out, "r.glb"),
                                    "--summary", os.path.join(out, "summary.json")]))
    ref = os.path.join(root, "out", "reference.json")
    r = run_measured([PY, EXTRACT, hostile.SAMPLE, "-o", ref, "-q"], timeout=600)  # first use may compile
    assert r.rc == 0, r.err
    # the slow ones (correct files, rigged in full) first, so two run side by side
    jobs.sort(key=lambda j: (j[1].expect != "ok", j[0] != "rig"))
    with ThreadPoolExecutor(2) as ex:
        results = list(ex.map(lambda j: (j[0], j[1], run_measured(j[2], cwd=scans)), jobs))
    return {"results": results, "reference": _joints(ref)}


def test_corpus_covers_every_class(corpus):
    cases = corpus["cases"]
    assert len(cases) >= 80
    assert REQUIRED_CLASSES <= {c.cls for c in cases}
    assert REQUIRED_FORMATS <= {c.fmt for c in cases}
    assert len({c.name for c in cases}) == len(cases)
    files = [c for c in cases if os.path.isfile(os.path.join(corpus["scans"], c.name))]
    assert all(os.path.getsize(os.path.join(corpus["scans"], c.name)) < 10 << 20 for c in files)


def _check_run(tool, case, r, reference, root):
    where = f"{tool} {case.name} ({case.cls})"
    assert not r.timed_out, f"{where}: still running after {TIMEOUT_S} s"
    assert r.rc >= 0, f"{where}: killed by signal {-r.rc}"
    assert "Traceback" not in r.err and "Traceback" not in r.out, f"{where}: {r.err[-800:]}"
    assert r.peak_kb < PEAK_LIMIT_KB, f"{where}: peak {r.peak_kb / 1024:.0f} MB"
    out = os.path.join(root, "out", tool, case.name)
    if case.expect == "ok":
        assert r.rc == 0, f"{where}: expected a correct result, got {r.rc}: {r.err[-600:]}"
        if tool == "extract":
            got = _joints(os.path.join(out, "s.json"))
            assert sorted(got) == sorted(reference)
            worst = max(np.linalg.norm(got[k] - reference[k]) for k in reference)
            assert worst < 0.01, f"{where}: a joint {worst * 100:.2f} cm from the sample's"
            assert len(np.load(os.path.join(out, "labels.npy"))) > 13000
        else:
            s = json.load(open(os.path.join(out, "summary.json")))
            assert s["status"] == "ok" and s["bones"] == 24, s
            assert os.path.getsize(os.path.join(out, "r.blend")) > 100_000
            assert open(os.path.join(out, "r.glb"), "rb").read(4) == b"glTF"
        return
    lines = r.err.strip().splitlines()
    if r.rc == 0 and case.cls == "permission denied" and os.geteuid() == 0:
        return  # root reads a chmod-000 file; any clean result will do
    assert r.rc == 2, f"{where}: exit {r.rc}, stderr {r.err[-600:]!r}"
    assert len(lines) == 1 and lines[0].startswith("skelex: error: "), f"{where}: {r.err[-800:]!r}"
    made = [f for f in os.listdir(out) if f != "summary.json"]
    assert made == [], f"{where}: outputs written on a refused scan: {made}"


def test_extract_every_case(corpus, runs):
    for tool, case, r in runs["results"]:
        if tool == "extract":
            _check_run(tool, case, r, runs["reference"], corpus["root"])


@pytest.mark.skipif(not HAVE_BPY, reason="needs the bpy module")
def test_rig_every_case(corpus, runs):
    for tool, case, r in runs["results"]:
        if tool == "rig":
            _check_run(tool, case, r, runs["reference"], corpus["root"])


def test_messages_say_what_is_wrong(corpus, runs):
    err = {c.name: r.err for tool, c, r in runs["results"] if tool == "extract"}
    expect = {"a_directory.ply": "is a directory", "a_fifo.obj": "is a FIFO", "dev_zero.stl": "is a device",
              "loop1.ply": "symbolic link loop", "link_out.ply": "leading outside",
              "ply_a_truncated.ply": "truncated: the header declares 26,756 faces, the file holds 22,296",
              "stl_b_truncated.stl": "declares 26,756 triangles", "obj_index_0.obj": "vertex 0",
              "gltf_node_cycle.glb": "cycle", "glb_instancing_2000.glb": "instancing",
              "gltf_buf_pct_dotdot.gltf": "out of the scan's folder", "gltf_buf_http.gltf": "nothing is fetched",
              "obj_1e300.obj": "1e+300", "empty.ply": "empty"}
    if os.geteuid() != 0:
        expect["unreadable.off"] = "permission denied"
    for name, text in expect.items():
        assert text in err[name], f"{name}: {err[name]!r}"


def test_no_byte_from_outside_the_folder_in_any_output(corpus, runs):
    """The secret planted beside the scans' folder is in no output (.blend, .glb, JSON, labels, summaries)."""
    n = 0
    for dirpath, _, files in os.walk(os.path.join(corpus["root"], "out")):
        for f in files:
            data = open(os.path.join(dirpath, f), "rb").read()
            assert hostile.SECRET not in data, os.path.join(dirpath, f)
            n += 1
    assert n >= 8  # the correct files' outputs at least


def test_inputs_unchanged_after_all_runs(corpus, runs):
    assert _tree_digest(corpus["scans"]) == corpus["digest"]


def test_limits_measured(runs, capsys):
    """Print the figures (exit codes, worst peak and time per tool)."""
    table = collections.defaultdict(collections.Counter)
    worst = collections.defaultdict(lambda: [0.0, 0.0])
    for tool, case, r in runs["results"]:
        table[tool][r.rc] += 1
        worst[tool][0] = max(worst[tool][0], r.peak_kb / 1024)
        worst[tool][1] = max(worst[tool][1], r.seconds)
    by_class = collections.defaultdict(lambda: collections.defaultdict(collections.Counter))
    for tool, case, r in runs["results"]:
        by_class[case.cls][tool][r.rc] += 1
    with capsys.disabled():
        print()
        for cls in sorted(by_class):
            row = "  ".join(f"{tool} {dict(sorted(by_class[cls][tool].items()))}" for tool in sorted(by_class[cls]))
            print(f"  {cls:24s} {sum(by_class[cls]['extract'].values()):3d} cases  exit codes: {row}")
        for tool in table:
            print(f"{tool}: exit codes {dict(sorted(table[tool].items()))}, peak {worst[tool][0]:.0f} MB, "
                  f"slowest {worst[tool][1]:.1f} s")
    assert all(w[0] * 1024 < PEAK_LIMIT_KB and w[1] < TIMEOUT_S for w in worst.values())


# ----------------------------------------------------------------------------- batch

BATCH_PICK = ["ply_a_truncated.ply", "ply_b_1e12_vertices.ply", "gltf_img_dotdot.gltf", "glb_instancing_2000.glb",
              "a_fifo.obj", "link_out.ply", "obj_index_0.obj", "stl_b_nan.stl", "a_directory.ply", "loop1.ply",
              "loop2.ply"]


@pytest.fixture(scope="module")
def batch_dir(corpus):
    """A scans folder for batches: hostile files (copies, links, a FIFO) and body.ply + body.obj."""
    import shutil

    d = os.path.join(corpus["root"], "batch_in")
    os.makedirs(d)
    src = corpus["scans"]
    for n in BATCH_PICK:
        p = os.path.join(src, n)
        if os.path.islink(p):  # the same link: absolute targets (out of the folder) or a loop in it
            os.symlink(os.readlink(p), os.path.join(d, n))
        elif stat.S_ISFIFO(os.lstat(p).st_mode):
            os.mkfifo(os.path.join(d, n))
        elif os.path.isdir(p):
            os.mkdir(os.path.join(d, n))
        else:
            shutil.copy(p, d)
    shutil.copy(os.path.join(src, "ply_a_body.ply"), os.path.join(d, "body.ply"))
    shutil.copy(os.path.join(src, "obj_mtllib_missing_body.obj"), os.path.join(d, "body.obj"))
    return d


@pytest.mark.skipif(not HAVE_BPY, reason="needs the bpy module")
def test_batch_distinct_names_failures_and_inputs_untouched(corpus, batch_dir):
    before = _tree_digest(batch_dir)
    out = os.path.join(corpus["root"], "batch_out")
    r = run_measured([PY, RIG, "--batch", batch_dir, out, "--jobs", "2"], timeout=600)
    assert r.rc == 1, r.out[-2000:] + r.err[-2000:]  # some scans failed
    assert "Traceback" not in r.out + r.err
    rows = {row["mesh"]: row for row in csv.DictReader(open(os.path.join(out, "summary.csv")))}
    assert rows["body.ply"]["status"] == "ok" and rows["body.obj"]["status"] == "ok"
    for n in ("body.ply", "body.obj"):  # both rigs kept: distinct names
        assert os.path.getsize(os.path.join(out, n + ".blend")) > 100_000
        assert open(os.path.join(out, n + ".glb"), "rb").read(4) == b"glTF"
    for n in BATCH_PICK:
        assert rows[n]["status"] == "error" and rows[n]["message"], rows[n]
        assert "Traceback" not in rows[n]["message"] and "\n" not in rows[n]["message"]
    assert "FIFO" in rows["a_fifo.obj"]["message"] and "directory" in rows["a_directory.ply"]["message"]
    assert _tree_digest(batch_dir) == before
    for dirpath, _, files in os.walk(out):
        for f in files:
            assert hostile.SECRET not in open(os.path.join(dirpath, f), "rb").read()
    assert not [f for f in os.listdir(out) if f.startswith(".skelex-")]
    # a rerun resumes the done scans, retries the failed ones, still exits 1
    r = run_measured([PY, RIG, "--batch", batch_dir, out, "--export-format", "none"], timeout=600)
    assert r.rc == 1 and "2 already done" in r.out, r.out[-1500:]
    assert _tree_digest(batch_dir) == before


def test_batch_refuses_bad_folders_before_any_work(corpus, batch_dir, tmp_path):
    missing_out = tmp_path / "never_made"
    r = run_measured([PY, RIG, "--batch", str(tmp_path / "nonexistent"), str(missing_out)])
    assert r.rc == 2 and r.err.count("\n") == 1 and "no such folder" in r.err, r.err
    assert not missing_out.exists()
    for out in (batch_dir, os.path.join(batch_dir, "inner")):
        r = run_measured([PY, RIG, "--batch", batch_dir, out])
        assert r.rc == 2 and r.err.startswith("skelex: error:") and r.err.count("\n") == 1, r.err
    assert not os.path.exists(os.path.join(batch_dir, "inner"))


def test_batch_lock_keeps_a_second_batch_out(corpus, tmp_path):
    import fcntl

    src = tmp_path / "in"
    src.mkdir()
    (src / "x.ply").write_bytes(b"not a mesh")
    out = tmp_path / "out"
    out.mkdir()
    with open(out / ".skelex-batch.lock", "w") as fh:  # a running batch holds it
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        fh.write("4242")
        fh.flush()
        r = run_measured([PY, RIG, "--batch", str(src), str(out)])
    assert r.rc == 2 and "another batch" in r.err and r.err.count("\n") == 1, r.err
    assert not (out / "summary.csv").exists()


@pytest.mark.skipif(not HAVE_BPY, reason="needs the bpy module")
def test_batch_ctrl_c_writes_the_summary(corpus, tmp_path):
    import shutil

    src = tmp_path / "in"
    src.mkdir()
    for i in range(3):
        shutil.copy(os.path.join(corpus["scans"], "ply_a_body.ply"), src / f"b{i}.ply")
    before = _tree_digest(str(src))
    out = tmp_path / "out"
    p = subprocess.Popen([PY, RIG, "--batch", str(src), str(out), "--export-format", "none"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(4)
    p.send_signal(signal.SIGINT)
    o, e = p.communicate(timeout=60)
    assert p.returncode == 130, (o[-1000:], e[-1000:])
    assert "Traceback" not in o + e and "KeyboardInterrupt" not in o + e
    rows = list(csv.DictReader(open(out / "summary.csv")))
    assert sorted(r["mesh"] for r in rows) == ["b0.ply", "b1.ply", "b2.ply"]
    assert any(r["status"] == "interrupted" for r in rows)
    assert not (out / ".skelex-batch.lock").exists()
    assert _tree_digest(str(src)) == before
