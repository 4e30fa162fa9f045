"""The Blender test matrix: the linux zip and the Blender layer on every Blender line we can run here.

    python3 scripts/blender_matrix.py [--targets bpy4.2 bpy4.5 bpy5.3 blender4.3] [--install-only]
                                      [--out out/matrix]

Builds the linux-x64 zip once (``scripts/build_extension.py``), then on each target:

- ``bpy4.2``: the PyPI bpy 4.2 module, Python 3.11, numpy 1.24.3 (Blender 4.2's), in
  ``.cache/venv-bpy42`` (made on first use);
- ``bpy4.5``: the repository's ``.venv`` (bpy 4.5, Python 3.11, numpy 1.26.4);
- ``bpy5.3``: the bpy 5.3 module, Python 3.13, numpy 2.3.5, in the trixie root
  (``scripts/trixie_root.sh``, made on first use);
- ``blender4.3``: Debian trixie's real Blender 4.3.2 binary (Python 3.13, numpy 2.2.4);

runs the Blender-layer tests (``tests/blender`` with that Python's pytest; inside the real
Blender through ``tests/run_in_blender.py``), and installs the zip into a fresh user folder,
enables it and rigs the sample with the installed extension's Rig Scan
(``tests/blender/install_check.py``; on bpy 5.3 in a venv with only bpy and numpy, so the
zip's own wheels are imported).  On the real Blender it then also runs
``blender -b --python scripts/rig.py -- samples/sample_body.ply -o OUT.blend`` with that user
folder (the installed extension provides scipy and numba).  Prints a table (target, Python,
numpy, result, install+rig time, first Rig Scan time) and exits 1 if any target fails.
``--install-only`` skips the tests (CI).  Logs go to ``--out``.  Needs root for the trixie
targets.  Not part of the default test run (about 15-25 minutes on two cores).
"""
import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SAMPLE = os.path.join(ROOT, "samples", "sample_body.ply")
TRIXIE = ["bash", os.path.join(ROOT, "scripts", "trixie_root.sh"), "run"]
BPY42 = os.path.join(ROOT, ".cache", "venv-bpy42")
#: bpy 4.2 pins numpy only loosely; Blender 4.2 bundles 1.24.3.  The rest: the zip's cp311 pins.
BPY42_REQS = ["bpy==4.2.*", "numpy==1.24.3", "pytest"] + [
    r.strip() for r in open(os.path.join(ROOT, "requirements.txt")) if re.match(r"(trimesh|matplotlib)==", r)]
SITE = "/opt/blender-site"  # the real Blender's extra site folder in the trixie root (pytest, trimesh, ...)
BLENDER_B = ["blender", "-b", "--factory-startup"]

TARGETS = {
    "bpy4.2": {"prefix": [], "python": os.path.join(BPY42, "bin", "python")},
    "bpy4.5": {"prefix": [], "python": os.path.join(ROOT, ".venv", "bin", "python")},
    "bpy5.3": {"prefix": TRIXIE, "python": "/opt/bpy53/bin/python", "install_python": "/opt/bpy53-bare/bin/python"},
    "blender4.3": {"prefix": TRIXIE, "binary": True},
}
VERSIONS = ("import sys, bpy, numpy; print('VERSIONS', '.'.join(map(str, bpy.app.version)), sys.version.split()[0], "
            "numpy.__version__)")


def sh(cmd, log, env=None, timeout=3600):
    """Run ``cmd``, append its output to ``log``; (returncode, stdout+stderr, seconds)."""
    t = time.perf_counter()
    with open(log, "a", encoding="utf-8") as fh:
        fh.write("\n$ " + " ".join(cmd) + "\n")
        fh.flush()
        try:
            p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                               timeout=timeout, cwd=ROOT)
            out, code = p.stdout, p.returncode
        except subprocess.TimeoutExpired as exc:
            out, code = (exc.stdout or b"").decode(errors="replace") + "\nTIMEOUT", 124
        fh.write(out)
    return code, out, time.perf_counter() - t


def setup(names, log):
    """The targets' Pythons (made when missing); exits when one cannot be made."""
    steps = []
    if "bpy4.5" in names:
        steps.append(["bash", os.path.join(ROOT, "scripts", "setup.sh")])
    if "bpy4.2" in names and not os.path.isfile(os.path.join(BPY42, ".skelex-ready")):
        py = shutil.which("python3.11") or sys.executable
        reqs = BPY42_REQS + subprocess.run(
            [sys.executable, os.path.join(ROOT, "scripts", "build_extension.py"), "--print-requirements", "3.11"],
            capture_output=True, text=True, check=True).stdout.split()
        steps += [[py, "-m", "venv", BPY42], [os.path.join(BPY42, "bin", "python"), "-m", "pip", "install", "-q"] + reqs,
                  ["touch", os.path.join(BPY42, ".skelex-ready")]]
    if {"bpy5.3", "blender4.3"} & set(names):
        steps.append(["bash", os.path.join(ROOT, "scripts", "trixie_root.sh")])
    for cmd in steps:
        print("+", " ".join(cmd), flush=True)
        code, out, _ = sh(cmd, log)
        if code:
            raise SystemExit(f"matrix: setup failed ({' '.join(cmd)}):\n{out[-3000:]}")


def build_zip(out_dir, log):
    dist = os.path.join(out_dir, "dist")
    shutil.rmtree(dist, ignore_errors=True)
    cmd = [os.path.join(ROOT, ".venv", "bin", "python"), os.path.join(ROOT, "scripts", "build_extension.py"),
           "--platforms", "linux-x64", "--out", dist, "--build-dir", os.path.join(out_dir, "extension")]
    if os.path.isdir(os.path.join(ROOT, "wheels")):
        cmd.append("--no-download")
    code, out, _ = sh(cmd, log)
    if code and "--no-download" in cmd:  # the cached wheels are not the pinned ones: download them
        cmd.remove("--no-download")
        code, out, _ = sh(cmd, log)
    if code:
        raise SystemExit("matrix: the zip did not build:\n" + out[-3000:])
    zips = [os.path.join(dist, f) for f in os.listdir(dist) if f.endswith("linux_x64.zip")]
    print(f"zip: {zips[0]} ({os.path.getsize(zips[0]) / 1e6:.1f} MB)", flush=True)
    return zips[0]


def check_install(out):
    """Problems in install_check.py's output (empty: the installed extension rigged the sample)."""
    bad = []
    need = ["ENABLED ['bl_ext.user_default.skelex']", "OPERATOR SKELEX_OT_rig_scan", "PANEL True",
            "IMPORT {'FINISHED'}",
            "RIG {'FINISHED'}", "METHOD bone heat", "UNWEIGHTED 0 ", "EMPTY_GROUPS 0", "COLOURS ['skelex_part']"]
    bad += [f"missing '{n}'" for n in need if n not in out]
    m = re.search(r"^BONES (\[.*\])$", out, re.M)
    if not m or len(eval(m.group(1))) != 24:
        bad.append("not 24 bones")
    for key in ("CORE", "RIGGING"):
        m = re.search(rf"^{key} (\S+)", out, re.M)
        if not m or "/extensions/user_default/skelex/" not in m.group(1):
            bad.append(f"{key} is not the installed copy")
    m = re.search(r"MAXDEV ([0-9.e-]+)", out)
    if not m or float(m.group(1)) >= 2e-3:
        bad.append("weights do not sum to 1")
    return bad


def run_target(name, zip_path, work, out_dir, install_only):
    t = TARGETS[name]
    log = os.path.join(out_dir, f"{name}.log")
    open(log, "w").close()
    row = {"target": name, "python": "?", "numpy": "?", "result": "FAIL", "install": "-", "first": "-",
           "notes": []}
    pre = t["prefix"]
    blender = t.get("binary", False)
    site = f"import sys; sys.path.append('{SITE}')"
    vers = pre + (BLENDER_B + ["--python-expr", VERSIONS] if blender else [t["python"], "-c", VERSIONS])
    code, out, _ = sh(vers, log)
    m = re.search(r"^VERSIONS (\S+) (\S+) (\S+)", out, re.M)
    if not m:
        row["notes"].append("does not start")
        return row
    row.update(target=f"{name} ({m.group(1)})", python=m.group(2), numpy=m.group(3))
    ok = True
    if not install_only:
        if blender:
            cmd = pre + BLENDER_B + ["--python-expr", site, "--python", "tests/run_in_blender.py", "--",
                                     "tests/blender", "-q", "-p", "no:cacheprovider"]
        else:
            cmd = pre + [t["python"], "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests/blender"]
        code, out, sec = sh(cmd, log)
        summary = [line for line in out.splitlines() if re.search(r"\d+ (passed|failed|error)", line)]
        row["notes"].append(f"tests: {summary[-1].strip('= ') if summary else 'no summary'}")
        ok &= code == 0
    # install the zip into a fresh user folder, enable it, rig the sample with the installed Rig Scan
    user = os.path.join(work, name, "user")
    check = os.path.join(ROOT, "tests", "blender", "install_check.py")
    env = ["env", f"BLENDER_USER_RESOURCES={user}"]
    if blender:
        cmd = pre + env + BLENDER_B + ["--python", check, "--", zip_path, user, SAMPLE]
    else:
        cmd = pre + env + [t.get("install_python", t["python"]), check, zip_path, user, SAMPLE]
    code, out, sec = sh(cmd, log)
    bad = check_install(out) if code == 0 else [f"exit {code}: " + out.strip().splitlines()[-1][-200:]
                                                 if out.strip() else f"exit {code}"]
    m = re.search(r"RIG \{'FINISHED'\} ([0-9.]+)s", out)
    row["install"] = f"{sec:.0f} s"
    row["first"] = f"{float(m.group(1)):.1f} s" if m else "-"
    row["notes"].append("install+rig: " + ("ok" if not bad else "; ".join(bad)))
    ok &= not bad
    if blender:  # the headless script with the installed extension's wheels
        blend = os.path.join(work, name, "sample.blend")
        cmd = pre + env + ["blender", "-b", "--python", "scripts/rig.py", "--", SAMPLE, "-o", blend]
        code, out, sec = sh(cmd, log)
        good = code == 0 and os.path.isfile(blend) and os.path.getsize(blend) > 100_000
        row["notes"].append(f"rig.py: {'ok' if good else 'FAILED (exit %d)' % code} {sec:.0f} s")
        ok &= good
    row["result"] = "pass" if ok else "FAIL"
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--targets", nargs="+", default=list(TARGETS), choices=list(TARGETS))
    ap.add_argument("--install-only", action="store_true", help="only the install-and-rig check (no tests)")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "matrix"))
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    log = os.path.join(a.out, "setup.log")
    open(log, "w").close()
    setup(a.targets, log)
    zip_path = build_zip(a.out, log)
    work = tempfile.mkdtemp(prefix="skelex-matrix-", dir="/tmp")
    rows = []
    try:
        for name in a.targets:
            print(f"== {name}", flush=True)
            rows.append(run_target(name, zip_path, work, a.out, a.install_only))
            r = rows[-1]
            print(f"   {r['result']}: " + " | ".join(r["notes"]), flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    head = ("target", "Python", "numpy", "result", "install+rig", "first Rig Scan")
    table = [head] + [(r["target"], r["python"], r["numpy"], r["result"], r["install"], r["first"]) for r in rows]
    w = [max(len(str(row[i])) for row in table) for i in range(len(head))]
    print()
    for row in table:
        print("  ".join(str(c).ljust(w[i]) for i, c in enumerate(row)))
    for r in rows:
        print(f"{r['target']}: " + " | ".join(r["notes"]))
    print(f"logs: {a.out}")
    return 0 if all(r["result"] == "pass" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
