"""Build the Skelex extension zips (one per platform) with the wheels the add-on needs.

    python scripts/build_extension.py [--platforms linux-x64 windows-x64 macos-arm64]
                                      [--no-download] [--out dist] [--kernels DIR] [--prebuild auto|no]
    python scripts/build_extension.py --print-requirements 3.13   # the pins of one Python line

1. ``pip download --only-binary=:all: --no-deps --python-version 3.11|3.13 --platform ...``
   the runtime wheels of the add-on's code path into ``./wheels/``, for both Python lines
   Blender runs: 3.11 (Blender 4.2-5.0) and 3.13 (Blender 5.1+, Debian's 4.3).  Blender
   installs only the wheels that match its own Python.  Never numpy: Blender bundles it
   (4.2: 1.24.3; 4.4-5.0: 1.26.4; 5.1+: numpy 2), so each line's pins must accept every
   numpy of its Blenders (``PINS``).  Which wheels: scipy always; numba + llvmlite when the
   core imports numba; fast-simplification when it imports it; scikit-learn + joblib +
   threadpoolctl when it imports sklearn; trimesh (pure Python) when it imports it: the
   add-on's Import Scan checks a file with the core's reader before Blender's importer
   sees it (found by scanning every ``.py`` file under ``core/``, sub-packages included).
2. Per platform, copies the extension (root ``__init__.py``, ``core/`` with its sub-packages,
   ``skelex_addon/``),
   that platform's wheels and, when there are any, its prebuilt numba kernel caches
   (``build/kernels/<platform>/<tag>/`` or ``--kernels DIR`` holding ``<platform>/`` folders ->
   ``kernels/<platform>/<tag>/`` in the extension; a cache whose kernel sources changed since
   ``scripts/prebuild_kernels.py`` made it is left out, with a warning) into ``build/extension/<platform>/`` with a
   generated manifest (``wheels = [...]``, ``platforms = [<platform>]``).
3. ``blender_ext.py validate`` and ``build --split-platforms`` (the tool inside the bpy
   wheel, or ``--blender-ext PATH``) into ``dist/``; prints each zip's size.
"""
import argparse
import os
import re
import shutil
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: Blender platform -> pip platform tags (pip accepts several).
PLATFORMS = {
    "linux-x64": ["manylinux_2_28_x86_64", "manylinux_2_27_x86_64", "manylinux_2_24_x86_64",
                  "manylinux_2_17_x86_64", "manylinux2014_x86_64"],
    "windows-x64": ["win_amd64"],
    "macos-arm64": ["macosx_14_0_arm64", "macosx_12_0_arm64", "macosx_11_0_arm64"],
}

#: Distributions per imported top-level module.
DISTS = {
    "scipy": ["scipy"],
    "numba": ["numba", "llvmlite"],
    "fast_simplification": ["fast-simplification"],
    "sklearn": ["scikit-learn", "joblib", "threadpoolctl"],
    "trimesh": ["trimesh"],
}

#: Pins per Python line.  3.11 is the repository's venv (requirements.txt): numba 0.61.2
#: accepts numpy 1.24-2.2, scipy 1.15.3 1.23.5-2.4, so Blender 4.2's 1.24.3 and 4.4-5.0's
#: 1.26.4.  3.13 must accept numpy 2.2 (Debian trixie's, its Blender 4.3) up to what
#: Blender 5.1+ bundles: numba 0.61.2 refuses numpy >= 2.3, numba 0.68.1 accepts < 2.6,
#: scipy 1.16.3 likewise < 2.6 (the scipy nearest 1.15.3 that does).  All have cp311 or
#: cp313 wheels for linux-x64, windows-x64 and macos-arm64.
PINS = {
    "3.11": {"scipy": "1.15.3", "numba": "0.61.2", "llvmlite": "0.44.0",
             "fast-simplification": "0.2.0",
             "scikit-learn": "1.7.2", "joblib": "1.5.2", "threadpoolctl": "3.6.0", "trimesh": "4.12.2"},
    "3.13": {"scipy": "1.16.3", "numba": "0.68.1", "llvmlite": "0.50.0",
             "fast-simplification": "0.2.0",
             "scikit-learn": "1.7.2", "joblib": "1.5.2", "threadpoolctl": "3.6.0", "trimesh": "4.12.2"},
}
PYTHONS = list(PINS)


def needed_modules(core_dir):
    """Third-party top-level modules imported anywhere in the core, its sub-packages
    (``core/prepare/``, ...) included (numpy excluded)."""
    found = set()
    for folder, dirs, files in os.walk(core_dir):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for f in sorted(files):
            if not f.endswith(".py"):
                continue
            with open(os.path.join(folder, f), encoding="utf-8") as fh:
                src = fh.read()
            for m in re.finditer(r"^\s*(?:import|from)\s+([A-Za-z_][\w]*)", src, re.M):
                if m.group(1) in DISTS:
                    found.add(m.group(1))
    found.add("scipy")
    return sorted(found)


def requirements(mods, python):
    """``name==version`` specs of one Python line for the modules ``mods``."""
    return [f"{d}=={PINS[python][d]}" for m in mods for d in DISTS[m]]


def download(specs, platform, python, dest):
    cmd = [sys.executable, "-m", "pip", "download", "--only-binary=:all:", "--no-deps",
           "--python-version", python, "--implementation", "cp", "--dest", dest]
    for tag in PLATFORMS[platform]:
        cmd += ["--platform", tag]
    cmd += specs
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def wheel_platform(name):
    """Blender platforms a wheel file serves."""
    if name.endswith("-none-any.whl"):
        return set(PLATFORMS)
    out = set()
    if "manylinux" in name and "x86_64" in name:
        out.add("linux-x64")
    if "win_amd64" in name:
        out.add("windows-x64")
    if "macosx" in name and ("arm64" in name or "universal2" in name):
        out.add("macos-arm64")
    return out


def wheel_pythons(name):
    """Python lines (of ``PYTHONS``) a wheel file serves, from its python and abi tags."""
    py, abi = name[:-4].split("-")[-3:-1]
    tags = py.split(".")
    out = set()
    for p in PYTHONS:
        cp = "cp" + p.replace(".", "")
        if cp in tags or "py3" in tags or (abi == "abi3" and any(
                t.startswith("cp3") and int(t[3:]) <= int(cp[3:]) for t in tags)):
            out.add(p)
    return out


def norm(dist):
    return re.sub(r"[-_.]+", "_", dist).lower()


def select_wheels(wheels_dir, mods, platform):
    """The wheel files of ``platform`` for every Python line; exits naming what is missing."""
    files = sorted(f for f in os.listdir(wheels_dir) if f.endswith(".whl") and not f.lower().startswith("numpy"))
    chosen, missing = set(), []
    for py in PYTHONS:
        for m in mods:
            for d in DISTS[m]:
                hit = [f for f in files if norm(f.split("-")[0]) == norm(d) and f.split("-")[1] == PINS[py][d]
                       and platform in wheel_platform(f) and py in wheel_pythons(f)]
                if not hit:
                    missing.append(f"{d}=={PINS[py][d]} (Python {py})")
                else:
                    chosen.add(hit[-1])
    if missing:
        raise SystemExit(f"no wheel of {', '.join(missing)} for {platform} in {wheels_dir}")
    return sorted(chosen)


def generated_manifest(src, wheels, platforms):
    """The repository manifest with ``wheels`` and ``platforms`` set (and wheels not excluded)."""
    text = open(src, encoding="utf-8").read()
    text = re.sub(r'^\s*"/wheels/",\s*\n', "", text, flags=re.M)
    text = re.sub(r"^(wheels|platforms)\s*=.*\n", "", text, flags=re.M)
    block = "wheels = [\n" + "".join(f'  "./wheels/{w}",\n' for w in wheels) + "]\n"
    block += "platforms = [" + ", ".join(f'"{p}"' for p in platforms) + "]\n"
    # top-level keys must precede the first [table]
    i = text.index("\n[")
    return text[:i + 1] + block + text[i + 1:]


def blender_ext_tool():
    import importlib.util

    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        raise SystemExit("the bpy module is not installed: pass --blender-ext PATH/TO/blender_ext.py")
    base = list(spec.submodule_search_locations)[0]
    for v in sorted(os.listdir(base), reverse=True):
        p = os.path.join(base, v, "scripts", "addons_core", "bl_pkg", "cli", "blender_ext.py")
        if os.path.isfile(p):
            return p
    raise SystemExit("blender_ext.py not found inside the bpy module")


def kernel_caches(kernels_dir, platform):
    """``(fresh, stale)``: the prebuilt kernel cache folders (``<tag>`` as ``cp313-numba0.68.1``)
    of ``platform`` whose kernel sources match the core now, and those that do not (numba
    would miss them: they are left out); see ``scripts/prebuild_kernels.py``."""
    d = os.path.join(kernels_dir, platform)
    if not os.path.isdir(d):
        return [], []
    import importlib.util

    spec = importlib.util.spec_from_file_location("prebuild_kernels", os.path.join(ROOT, "scripts", "prebuild_kernels.py"))
    pk = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(pk)
    changed = pk.stale(kernels_dir)
    tags = sorted(t for t in os.listdir(d) if os.path.isdir(os.path.join(d, t)))
    fresh = [t for t in tags if f"{platform}/{t}" in changed and not changed[f"{platform}/{t}"]]
    return fresh, [t for t in tags if t not in fresh]


def prebuild_missing(kernels_dir, platforms):
    """Prebuild the linux-x64 kernel caches that are missing or stale, where this host can:
    Python 3.11 with this interpreter when it is 3.11 with the bundled numba pin, Python 3.13
    inside the Debian trixie root of ``scripts/trixie_root.sh`` when it has been built.
    Windows and macOS caches cannot be built here (their zips compile on first use)."""
    import platform as _platform

    if "linux-x64" not in platforms or sys.platform != "linux" or _platform.machine() != "x86_64":
        return
    fresh, _ = kernel_caches(kernels_dir, "linux-x64")
    script = os.path.join(ROOT, "scripts", "prebuild_kernels.py")
    for py in PYTHONS:
        tag = f"cp{py.replace('.', '')}-numba{PINS[py]['numba']}"
        if tag in fresh:
            continue
        if py == f"{sys.version_info[0]}.{sys.version_info[1]}":
            try:
                import numba
            except ImportError:
                numba = None
            if numba is None or numba.__version__ != PINS[py]["numba"]:
                print(f"prebuild: no numba {PINS[py]['numba']} in this Python: {tag} not prebuilt", flush=True)
                continue
            cmd = [sys.executable, script, "--out", kernels_dir, "-q"]
        elif py == "3.13" and os.path.isdir(os.path.join(ROOT, ".cache", "trixie", "opt", "blender-site")):
            cmd = ["bash", os.path.join(ROOT, "scripts", "trixie_root.sh"), "run", "env",
                   "PYTHONPATH=/opt/blender-site", "/usr/bin/python3", script, "--out", os.path.abspath(kernels_dir),
                   "-q"]
        else:
            print(f"prebuild: no Python {py} here (for 3.13: bash scripts/trixie_root.sh): {tag} not prebuilt; "
                  "that line compiles its kernels on first use", flush=True)
            continue
        print(f"prebuild: compiling the kernels for {tag} (about a minute)", flush=True)
        subprocess.run(cmd, check=True, cwd=ROOT)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--platforms", nargs="+", default=list(PLATFORMS), choices=list(PLATFORMS))
    ap.add_argument("--no-download", action="store_true", help="use the wheels already in ./wheels/")
    ap.add_argument("--wheels-dir", default=os.path.join(ROOT, "wheels"))
    ap.add_argument("--build-dir", default=os.path.join(ROOT, "build", "extension"))
    ap.add_argument("--out", default=os.path.join(ROOT, "dist"))
    ap.add_argument("--kernels", default=os.path.join(ROOT, "build", "kernels"),
                    help="folder of prebuilt numba caches, one <platform>/ subfolder each (default build/kernels)")
    ap.add_argument("--blender-ext", help="path to blender_ext.py (default: inside the bpy module)")
    ap.add_argument("--prebuild", choices=["auto", "no"], default="auto",
                    help="auto (default): prebuild missing or stale linux-x64 kernel caches first "
                         "(Python 3.11 here, 3.13 in the trixie root when built); no: ship what --kernels holds")
    ap.add_argument("--print-requirements", metavar="PYTHON", choices=PYTHONS,
                    help="print the wheel pins of one Python line (3.11 or 3.13) and exit")
    a = ap.parse_args(argv)

    mods = needed_modules(os.path.join(ROOT, "core"))
    if a.print_requirements:
        print(" ".join(requirements(mods, a.print_requirements)))
        return 0
    for py in PYTHONS:
        print(f"core imports: {', '.join(mods)} -> Python {py}: {' '.join(requirements(mods, py))}")
    os.makedirs(a.wheels_dir, exist_ok=True)
    if not a.no_download:
        for p in a.platforms:
            for py in PYTHONS:
                download(requirements(mods, py), p, py, a.wheels_dir)
    chosen = {p: select_wheels(a.wheels_dir, mods, p) for p in a.platforms}
    if a.prebuild == "auto":
        prebuild_missing(a.kernels, a.platforms)

    manifest = open(os.path.join(ROOT, "blender_manifest.toml"), encoding="utf-8").read()
    ext_id = re.search(r'^id\s*=\s*"([^"]+)"', manifest, re.M).group(1)
    version = re.search(r'^version\s*=\s*"([^"]+)"', manifest, re.M).group(1)
    tool = a.blender_ext or blender_ext_tool()
    os.makedirs(a.out, exist_ok=True)
    built = []
    for p in a.platforms:
        # the extension source: only what runs in Blender
        src = os.path.join(a.build_dir, p)
        if os.path.isdir(src):
            shutil.rmtree(src)
        os.makedirs(src)
        shutil.copy(os.path.join(ROOT, "__init__.py"), src)
        ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
        for d in ("core", "skelex_addon"):
            shutil.copytree(os.path.join(ROOT, d), os.path.join(src, d), ignore=ignore)
        os.makedirs(os.path.join(src, "wheels"))
        for w in chosen[p]:
            shutil.copy(os.path.join(a.wheels_dir, w), os.path.join(src, "wheels", w))
        fresh, stale = kernel_caches(a.kernels, p)
        for t in fresh:
            shutil.copytree(os.path.join(a.kernels, p, t), os.path.join(src, "kernels", p, t), ignore=ignore)
        for t in stale:
            print(f"WARNING: {os.path.join(a.kernels, p, t)} is stale (the kernel sources changed since it was "
                  "prebuilt) and is not shipped; rerun scripts/prebuild_kernels.py for that Python", flush=True)
        kernels = ", ".join(fresh) if fresh else None
        with open(os.path.join(src, "blender_manifest.toml"), "w", encoding="utf-8") as fh:
            fh.write(generated_manifest(os.path.join(ROOT, "blender_manifest.toml"), chosen[p], [p]))
        subprocess.run([sys.executable, tool, "validate", src], check=True)
        subprocess.run([sys.executable, tool, "build", "--source-dir", src, "--output-dir", a.out,
                        "--split-platforms"], check=True)
        built.append((f"{ext_id}-{version}-{p.replace('-', '_')}.zip", p, len(chosen[p]), kernels))
    print("\nzip sizes:")
    for f, p, n, kernels in built:
        size = os.path.getsize(os.path.join(a.out, f))
        print(f"  {f}: {size / 1e6:.1f} MB ({n} wheels for Python {' and '.join(PYTHONS)}"
              f"{', prebuilt kernels ' + kernels if kernels else ', no prebuilt kernels'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
