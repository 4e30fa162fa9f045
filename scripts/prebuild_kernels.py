#!/usr/bin/env python3
"""Compile the core's numba kernels ahead, into caches an installed extension loads.

    python scripts/prebuild_kernels.py --out build/kernels [--core DIR] [--only KERNEL ...]
    python scripts/prebuild_kernels.py --check build/kernels      # exit 1 when stale

Run it with the Python of the Blender line the caches are for, with exactly the numba and
llvmlite the extension bundles for that line importable (for example a ``pip install
--target`` of the bundled wheels on ``PYTHONPATH``, with that line's numpy): numba's
cache index holds the numba version and refuses another.  It writes

    OUT/<platform>/<tag>/manifest.json, *.nbi, *.nbc

(``<platform>`` as Blender names it, ``linux-x64``; ``<tag>`` as ``cp311-numba0.61.2``,
see ``core.kernels.shipped_tag``), which ``scripts/build_extension.py`` copies into the
zip as ``kernels/<platform>/`` and ``core.kernels.configure(shipped_dir=...)`` uses.

The code is compiled for numba's ``generic`` CPU of the architecture (the caches must
serve any CPU of the platform) and under the package name ``core.kernels.ALIAS``, the
name numba's cache records for each kernel's module (the extension's core is
``bl_ext.<repository>.skelex.core``, known only once installed).
"""
import argparse
import importlib.util
import json
import os
import shutil
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def import_core_as_alias(core_dir):
    """Import the core package from ``core_dir`` under the name ``_skelex_core``."""
    alias = "_skelex_core"
    spec = importlib.util.spec_from_file_location(alias, os.path.join(core_dir, "__init__.py"),
                                                  submodule_search_locations=[core_dir])
    pkg = importlib.util.module_from_spec(spec)
    sys.modules[alias] = pkg
    spec.loader.exec_module(pkg)
    kernels = importlib.import_module(alias + ".kernels")
    assert kernels.ALIAS == alias, "core.kernels.ALIAS changed: update prebuild_kernels.py"
    return kernels


def kernel_modules(core_dir=os.path.join(ROOT, "core")):
    """The core modules with numba kernels: ``core.kernels.STAGE_MODULES``, read from the
    source of ``core_dir/kernels.py`` (without importing numba)."""
    import ast

    with open(os.path.join(core_dir, "kernels.py"), encoding="utf-8") as f:
        tree = ast.parse(f.read())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "STAGE_MODULES" for t in node.targets):
            return tuple(ast.literal_eval(node.value))
    raise SystemExit(f"{core_dir}/kernels.py defines no STAGE_MODULES")


def stale(kernels_dir, core_dir=os.path.join(ROOT, "core")):
    """``{"<platform>/<tag>": [module file, ...]}``: the prebuilt caches under
    ``kernels_dir`` whose kernel modules' sources differ from ``core_dir``'s now (their
    caches would miss: numba's index is stamped by a hash of the module's source)."""
    import hashlib

    modules = kernel_modules(core_dir)
    now = {}
    for m in modules:
        with open(os.path.join(core_dir, m + ".py"), "rb") as f:
            now[m + ".py"] = hashlib.sha256(f.read()).hexdigest()
    out = {}
    for plat in sorted(os.listdir(kernels_dir)):
        for tag in sorted(os.listdir(os.path.join(kernels_dir, plat))):
            man = os.path.join(kernels_dir, plat, tag, "manifest.json")
            if not os.path.isfile(man):
                continue
            with open(man, encoding="utf-8") as f:
                built = json.load(f).get("sources_sha256", {})
            out[f"{plat}/{tag}"] = [f for f in sorted(now) if built.get(f) != now[f]]
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", help="output folder (gets <platform>/<tag>/)")
    ap.add_argument("--check", metavar="DIR", help="only say whether the caches in DIR match the sources (exit 1 if not)")
    ap.add_argument("--core", default=os.path.join(ROOT, "core"), help="the core package folder (default: this repository's)")
    ap.add_argument("--only", nargs="+", metavar="KERNEL", help="only these kernels (names of core.kernels.KERNELS)")
    ap.add_argument("-q", "--quiet", action="store_true")
    a = ap.parse_args(argv)
    if a.check:
        res = stale(a.check, os.path.abspath(a.core))
        for k, files in res.items():
            print(f"{k}: {'stale: ' + ', '.join(files) + ' changed since the build' if files else 'up to date'}")
        if not res:
            print(f"{a.check}: no prebuilt caches")
        return 1 if not res or any(res.values()) else 0
    if not a.out:
        ap.error("--out or --check is required")

    if "numba" in sys.modules:
        raise SystemExit("numba was imported before the CPU model could be set")
    os.environ["NUMBA_CPU_NAME"] = "generic"
    os.environ["NUMBA_CPU_FEATURES"] = ""
    core_dir = os.path.abspath(a.core)
    kernels = import_core_as_alias(core_dir)

    import numba
    import llvmlite
    import numpy

    tag, plat = kernels.shipped_tag(numba.__version__), kernels.platform_tag()
    dest = os.path.join(os.path.abspath(a.out), plat, tag)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="skelex-kernels-") as tmp:
        kernels.configure(cache_dir=tmp)
        from numba.core import config

        if config.CPU_NAME != "generic":
            raise SystemExit("numba does not compile for the generic CPU")

        times = {}
        last = [None, time.perf_counter()]

        def progress(frac, text):
            now = time.perf_counter()
            if last[0] is not None:
                times[last[0]] = round(now - last[1], 2)
            last[0], last[1] = text.split()[-1], now
            if not a.quiet and text != "kernels ready":
                print(f"  {text}", flush=True)

        kernels.warm_up(progress, names=a.only)
        left = [k for k in kernels.pending() if a.only is None or k in a.only]
        if left:
            raise SystemExit(f"kernels still not compiled: {left}")
        files = sorted(f for f in os.listdir(tmp) if f.endswith((".nbi", ".nbc")))
        if os.path.isdir(dest):
            shutil.rmtree(dest)
        os.makedirs(dest)
        for f in files:
            shutil.copy2(os.path.join(tmp, f), os.path.join(dest, f))
    sources = {f: kernels.source_hash(os.path.join(core_dir, f))
               for f in sorted(os.listdir(core_dir)) if f.endswith(".py")}
    manifest = {
        "schema": "skelex.kernels/1", "platform": plat, "tag": tag,
        "python": ".".join(map(str, sys.version_info[:3])), "numba": numba.__version__,
        "llvmlite": llvmlite.__version__, "numpy_at_build": numpy.__version__, "cpu_name": "generic",
        "kernels": sorted(a.only or kernels.KERNELS), "compile_s": times, "sources_sha256": sources,
    }
    with open(os.path.join(dest, "manifest.json"), "w", encoding="utf-8") as f:
        json.dump(manifest, f, indent=1, sort_keys=True)
        f.write("\n")
    size = sum(os.path.getsize(os.path.join(dest, f)) for f in os.listdir(dest))
    print(f"{dest}: {len(files)} files, {size / 1e6:.1f} MB, {len(a.only or kernels.KERNELS)} kernels "
          f"compiled in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
