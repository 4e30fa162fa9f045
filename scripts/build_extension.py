"""Build the Skelex extension zips (one per platform) with the wheels the add-on needs.

    python scripts/build_extension.py [--platforms linux-x64 windows-x64 macos-arm64]
                                      [--no-download] [--out dist]

1. ``pip download --only-binary=:all: --python-version 3.11 --platform ... --no-deps``
   the runtime wheels of the add-on's code path into ``./wheels/`` (never numpy:
   Blender bundles it).  Which ones: scipy always; numba + llvmlite when the core
   imports numba; fast-simplification when it imports it; scikit-learn + joblib +
   threadpoolctl when it imports sklearn (found by scanning ``core/*.py``).
   trimesh is not needed: Blender imports meshes itself.
2. Copies the extension (root ``__init__.py``, ``core/``, ``skelex_addon/``) and the
   wheels into ``build/extension/`` with a generated manifest (``wheels = [...]``,
   ``platforms = [...]``).
3. ``blender_ext.py validate`` and ``build --split-platforms`` (the tool inside
   the bpy wheel, or ``--blender-ext PATH``) into ``dist/``.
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
    "linux-x64": ["manylinux_2_28_x86_64", "manylinux_2_17_x86_64", "manylinux2014_x86_64"],
    "windows-x64": ["win_amd64"],
    "macos-arm64": ["macosx_14_0_arm64", "macosx_12_0_arm64", "macosx_11_0_arm64"],
}

#: Wheels per imported top-level module (pins follow requirements.txt; NOTES.md section 7).
WHEELS = {
    "scipy": ["scipy==1.15.3"],
    "numba": ["numba==0.61.2", "llvmlite==0.44.0"],
    "fast_simplification": ["fast-simplification==0.2.0"],
    "sklearn": ["scikit-learn==1.7.2", "joblib==1.5.2", "threadpoolctl==3.6.0"],
}


def needed_modules(core_dir):
    """Third-party top-level modules imported anywhere in the core (numpy excluded)."""
    found = set()
    for f in sorted(os.listdir(core_dir)):
        if f.endswith(".py"):
            src = open(os.path.join(core_dir, f), encoding="utf-8").read()
            for m in re.finditer(r"^\s*(?:import|from)\s+([A-Za-z_][\w]*)", src, re.M):
                if m.group(1) in WHEELS:
                    found.add(m.group(1))
    found.add("scipy")
    return sorted(found)


def download(specs, platform, dest):
    cmd = [sys.executable, "-m", "pip", "download", "--only-binary=:all:", "--no-deps",
           "--python-version", "3.11", "--implementation", "cp", "--dest", dest]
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
    try:
        import bpy  # noqa: F401  (only to locate the tool)
    except ImportError:
        bpy = None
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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--platforms", nargs="+", default=list(PLATFORMS), choices=list(PLATFORMS))
    ap.add_argument("--no-download", action="store_true", help="use the wheels already in ./wheels/")
    ap.add_argument("--wheels-dir", default=os.path.join(ROOT, "wheels"))
    ap.add_argument("--build-dir", default=os.path.join(ROOT, "build", "extension"))
    ap.add_argument("--out", default=os.path.join(ROOT, "dist"))
    ap.add_argument("--blender-ext", help="path to blender_ext.py (default: inside the bpy module)")
    a = ap.parse_args(argv)

    mods = needed_modules(os.path.join(ROOT, "core"))
    specs = [s for m in mods for s in WHEELS[m]]
    print("core imports:", ", ".join(mods), "->", " ".join(specs))
    os.makedirs(a.wheels_dir, exist_ok=True)
    if not a.no_download:
        for p in a.platforms:
            download(specs, p, a.wheels_dir)
    names = {re.sub(r"[-_.]+", "_", s.split("==")[0]).lower(): s.split("==")[1] for s in specs}
    wheels = []
    for f in sorted(os.listdir(a.wheels_dir)):
        if not f.endswith(".whl") or f.lower().startswith("numpy"):
            continue
        dist, ver = f.split("-")[0].lower(), f.split("-")[1]
        if names.get(dist) == ver and wheel_platform(f) & set(a.platforms):
            wheels.append(f)
    for p in a.platforms:
        have = {w.split("-")[0].lower() for w in wheels if p in wheel_platform(w)}
        missing = set(names) - have
        if missing:
            raise SystemExit(f"no wheel of {', '.join(sorted(missing))} for {p} in {a.wheels_dir}")

    # the extension source: only what runs in Blender
    if os.path.isdir(a.build_dir):
        shutil.rmtree(a.build_dir)
    os.makedirs(a.build_dir)
    shutil.copy(os.path.join(ROOT, "__init__.py"), a.build_dir)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for d in ("core", "skelex_addon"):
        shutil.copytree(os.path.join(ROOT, d), os.path.join(a.build_dir, d), ignore=ignore)
    os.makedirs(os.path.join(a.build_dir, "wheels"))
    for w in wheels:
        shutil.copy(os.path.join(a.wheels_dir, w), os.path.join(a.build_dir, "wheels", w))
    with open(os.path.join(a.build_dir, "blender_manifest.toml"), "w", encoding="utf-8") as fh:
        fh.write(generated_manifest(os.path.join(ROOT, "blender_manifest.toml"), wheels, a.platforms))

    tool = a.blender_ext or blender_ext_tool()
    os.makedirs(a.out, exist_ok=True)
    subprocess.run([sys.executable, tool, "validate", a.build_dir], check=True)
    subprocess.run([sys.executable, tool, "build", "--source-dir", a.build_dir, "--output-dir", a.out,
                    "--split-platforms"], check=True)
    for f in sorted(os.listdir(a.out)):
        if f.endswith(".zip"):
            print(f"{f}: {os.path.getsize(os.path.join(a.out, f)) / 1e6:.1f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
