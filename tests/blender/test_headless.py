"""The headless script (scripts/rig.py), its batch mode and the in-Blender test runner."""
import csv
import os
import subprocess

import pytest

pytest.importorskip("bpy")

from blender_helpers import BODIES, ROOT, script_command  # noqa: E402

needs_bodies = pytest.mark.skipif(not os.path.isdir(BODIES), reason="dev bodies not available")
SCRIPT = os.path.join(ROOT, "scripts", "rig.py")


def _run(args, timeout=240):
    return subprocess.run(script_command(SCRIPT, args), capture_output=True, text=True, timeout=timeout,
                          cwd=ROOT)


def test_rig_script_real_extraction_writes_blend_glb_and_report(tmp_path):
    """The real path headlessly: extraction, rig, glTF export that bends, the core report image."""
    sample = os.path.join(ROOT, "samples", "sample_body.ply")
    out, glb, png, js = tmp_path / "body.blend", tmp_path / "body.glb", tmp_path / "body.png", tmp_path / "s.json"
    # the Blender form (arguments after "--") is what `blender -b --python` passes
    p = _run(["--", sample, "-o", str(out), "--export", str(glb), "--preset", "mixamo", "--check",
              "--report", str(png), "--summary", str(js)])
    assert p.returncode == 0, p.stderr[-2000:]
    assert out.stat().st_size > 100_000 and glb.stat().st_size > 100_000
    assert "glTF check" in p.stdout and "mixamorig" not in p.stderr
    assert "report not written" not in p.stdout, p.stdout[-2000:]
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 50_000
    import json

    summary = json.load(open(js))
    assert summary["status"] == "ok" and summary["bones"] == 24 and summary["method"] == "bone heat"
    assert "mixamorig:LeftLeg" in summary["bone_names"]
    assert {"extract", "armature", "weights", "write"} <= set(summary["timings_s"])


@needs_bodies
def test_rig_script_with_a_known_skeleton(tmp_path):
    b = os.path.join(BODIES, "dev01_m_avg_A")
    out = tmp_path / "body.blend"
    p = _run([b + ".ply", "-o", str(out), "--joints", b + ".joints.json", "--parts", b + ".parts.npy",
              "--export-format", "none", "--weights", "core"])
    assert p.returncode == 0, p.stderr[-2000:]
    assert "24 bones, core solver" in p.stdout and out.stat().st_size > 100_000


def test_rig_script_reports_a_bad_scan(tmp_path):
    bad = tmp_path / "broken.ply"
    bad.write_bytes(b"ply\nformat ascii 1.0\nelement vertex 3\nend_header\n0 0 0\n")
    p = _run([str(bad), "-o", str(tmp_path / "x.blend")])
    assert p.returncode == 2
    assert p.stderr.startswith("skelex: error: ") and p.stderr.count("\n") == 1
    assert "truncated: the header declares 3 vertices, the file holds 1" in p.stderr
    assert "Traceback" not in p.stderr and not (tmp_path / "x.blend").exists()


def test_batch_is_resumable_and_survives_a_bad_scan(tmp_path):
    import numpy as np

    src = tmp_path / "in"
    src.mkdir()
    # a cube (not a body: fails) and garbage bytes (fails): the batch goes on and records both
    (src / "garbage.ply").write_bytes(b"not a mesh")
    (src / "cube.obj").write_text("\n".join(["v %d %d %d" % tuple(c) for c in np.ndindex(2, 2, 2)]
                                            + ["f 1 2 4", "f 1 4 3", "f 5 6 8", "f 5 8 7"]))
    dst = tmp_path / "out"
    # a scan rigged by an earlier run (its outputs exist): skipped, its row kept
    (src / "done.ply").write_bytes(b"not read again")
    dst.mkdir()
    (dst / "done.blend").write_bytes(b"x")
    (dst / "done.summary.json").write_text('{"mesh": "done.ply", "status": "ok", "time_s": 3.0, "bones": 24}')
    p = _run(["--batch", str(src), str(dst), "--jobs", "2", "--export-format", "none"])
    assert p.returncode == 1, p.stderr[-2000:]  # scans failed
    assert "1 already done, 2 to rig" in p.stdout
    rows = {r["mesh"]: r for r in csv.DictReader(open(dst / "summary.csv"))}
    assert sorted(rows) == ["cube.obj", "done.ply", "garbage.ply"]
    assert rows["done.ply"]["status"] == "ok" and rows["done.ply"]["resumed"] == "1"
    assert all(rows[m]["status"] == "error" and rows[m]["message"] for m in ("cube.obj", "garbage.ply"))
    # failed scans are retried by the next run, done ones are not
    p = _run(["--batch", str(src), str(dst), "--jobs", "1", "--export-format", "none"])
    assert "1 already done, 2 to rig" in p.stdout


def _children(pid):
    """Pids of the live child processes of ``pid`` (Linux /proc)."""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except (OSError, IndexError):
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                out.append(int(d))
    return out


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="finds the worker through /proc")
def test_batch_worker_crash_fails_its_scan_and_a_fresh_worker_goes_on(tmp_path):
    """One long-lived worker rigs the scans; killed (as a crash would end it) in the
    middle of a scan, that scan is failed with the signal, a fresh worker rigs the rest,
    every row has its CPU seconds, and the batch exits 1."""
    import shutil
    import signal
    import time

    src = tmp_path / "in"
    src.mkdir()
    for n in ("a", "b", "c"):
        shutil.copy(os.path.join(ROOT, "samples", "sample_body.ply"), src / f"{n}.ply")
    dst = tmp_path / "out"
    p = subprocess.Popen(script_command(SCRIPT, ["--batch", str(src), str(dst), "--jobs", "1",
                                                 "--export-format", "none"]),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    deadline, killed = time.time() + 120, None
    while killed is None and time.time() < deadline and p.poll() is None:
        kids = _children(p.pid)
        if kids:
            time.sleep(1.5)  # (the worker has its first scan: it is sent at once)
            os.kill(kids[0], signal.SIGKILL)
            killed = kids[0]
        time.sleep(0.05)
    out, err = p.communicate(timeout=600)
    assert killed is not None, (out[-1000:], err[-1000:])
    assert p.returncode == 1, (out[-1500:], err[-1500:])
    assert "Traceback" not in out + err
    rows = {r["mesh"]: r for r in csv.DictReader(open(dst / "summary.csv"))}
    assert sorted(rows) == ["a.ply", "b.ply", "c.ply"]
    failed = [r for r in rows.values() if r["status"] != "ok"]
    assert len(failed) == 1 and "died of signal 9" in failed[0]["message"], rows
    for r in rows.values():
        if r["status"] == "ok":
            assert float(r["cpu_s"]) > 0.1 and os.path.getsize(dst / (r["mesh"][:-4] + ".blend")) > 100_000
    assert not [f for f in os.listdir(dst) if f.startswith(".skelex-")]
    assert not (dst / ".skelex-batch.lock").exists()


def test_run_in_blender_runs_pytest(tmp_path):
    t = tmp_path / "test_tiny.py"
    t.write_text("import bpy\n\ndef test_bpy():\n    assert bpy.app.version >= (4, 2, 0)\n")
    runner = os.path.join(ROOT, "tests", "run_in_blender.py")
    p = subprocess.run(script_command(runner, ["--", str(t), "-q", "-p", "no:cacheprovider"]),
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stdout[-2000:]
    assert "1 passed" in p.stdout
    t.write_text("def test_fails():\n    assert False\n")
    p = subprocess.run(script_command(runner, ["--", str(t), "-q", "-p", "no:cacheprovider"]),
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 1
