"""The numba kernels' caches (core.kernels): where they go, that they survive being moved,
prebuilt caches, and that the kernel table lists every kernel an analysis compiles.

``configure`` changes the process for good (numba's cache locator, the CPU model), so
every configured case runs in a fresh interpreter.  The cases compile two small kernels
only (about a second each); the whole set is compiled by ``scripts/prebuild_kernels.py``.
"""
import inspect
import json
import os
import shutil
import stat
import subprocess
import sys
import textwrap

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: Two kernels that compile in about a second: the cases compile only these.
CHEAP = ["geometry.dijkstra", "mesh.face_regions"]


def run(code, path=ROOT, **env):
    """Run ``code`` in a fresh interpreter with ``path`` first on ``sys.path``; its last
    stdout line is JSON and is returned."""
    prelude = f"import json, sys, time\nsys.path.insert(0, {str(path)!r})\n"
    e = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", **env)
    for k in ("NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES", "NUMBA_CACHE_DIR"):
        if k not in env:
            e.pop(k, None)
    p = subprocess.run([sys.executable, "-c", prelude + textwrap.dedent(code)], cwd=str(path), env=e,
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


#: Loads (or compiles) the CHEAP kernels in a configured process; reports numba's
#: per-dispatcher cache statistics and what is pending before and after.
LOAD = """
from core import kernels
if CACHE is not None:
    kernels.configure(cache_dir=CACHE, shipped_dir=SHIPPED)
before = kernels.pending()
t = time.perf_counter()
kernels.warm_up(names=CHEAP, processes=PROCESSES)
dt = time.perf_counter() - t
stats = {}
for name, disp, sigs in kernels.kernel_table(set(CHEAP)):
    stats[name] = [sum(disp.stats.cache_hits.values()), sum(disp.stats.cache_misses.values())]
from numba.core import config
print(json.dumps({"before": before, "after": kernels.pending(), "seconds": dt, "stats": stats,
                  "cpu": config.CPU_NAME or "host"}))
"""


def load(cache, path=ROOT, shipped=None, processes=0):
    """LOAD in a fresh interpreter (``cache`` None: numba's default cache, not configured)."""
    code = (f"CACHE = {None if cache is None else str(cache)!r}\nSHIPPED = {None if shipped is None else str(shipped)!r}\n"
            f"CHEAP = {CHEAP!r}\nPROCESSES = {processes!r}\n")
    return run(code + LOAD, path=path)


def copy_core(dst):
    """A copy of the core package in ``dst/core`` (no caches), files dated an hour later."""
    shutil.copytree(os.path.join(ROOT, "core"), os.path.join(dst, "core"),
                    ignore=shutil.ignore_patterns("__pycache__"))
    for f in os.listdir(os.path.join(dst, "core")):
        p = os.path.join(dst, "core", f)
        st = os.stat(p)
        os.utime(p, (st.st_atime + 3600, st.st_mtime + 3600))
    return os.path.join(dst, "core")


def tree(path):
    return sorted(os.path.relpath(os.path.join(d, f), path) for d, _, fs in os.walk(path) for f in fs)


def test_a_cold_cache_lists_the_kernels_warm_up_fills_it_and_a_new_process_loads_them(tmp_path):
    from core import kernels

    cache = tmp_path / "cache"
    cold = load(cache)
    assert cold["before"] == list(kernels.KERNELS)             # nothing cached: all pending
    assert cold["after"] == [k for k in kernels.KERNELS if k not in CHEAP]
    assert all(st == [0, 1] for st in cold["stats"].values())  # compiled once each
    assert cold["cpu"] == "host"                               # no shipped caches: this CPU
    assert any(f.startswith("geometry.dijkstra-") and f.endswith(".nbi") for f in os.listdir(cache))

    warm = load(cache)                                         # a fresh process, same folder
    assert warm["before"] == cold["after"]
    assert all(st == [1, 0] for st in warm["stats"].values())  # loaded, nothing compiled
    assert warm["seconds"] < min(2.0, cold["seconds"])


def test_the_cache_survives_a_move_and_new_file_dates_and_the_source_folder_is_never_written(tmp_path):
    src_a = copy_core(tmp_path / "a")
    load(tmp_path / "cache_a", path=tmp_path / "a")
    # another copy of the sources (new dates: as Blender unzipping an extension), read-only,
    # and the cache folder copied elsewhere
    src_b = copy_core(tmp_path / "b")
    shutil.copytree(tmp_path / "cache_a", tmp_path / "cache_b")
    files_b = tree(src_b)
    for p in [src_b] + [os.path.join(src_b, f) for f in files_b]:
        os.chmod(p, stat.S_IREAD | stat.S_IEXEC if os.path.isdir(p) else stat.S_IREAD)
    try:
        moved = load(tmp_path / "cache_b", path=tmp_path / "b")
        assert all(st == [1, 0] for st in moved["stats"].values())
        assert not set(CHEAP) & set(moved["before"])
        assert tree(src_b) == files_b                     # numba wrote nothing beside the sources
    finally:
        for p in [src_b] + [os.path.join(src_b, f) for f in files_b]:
            os.chmod(p, stat.S_IRWXU)
    assert "__pycache__" not in os.listdir(src_a)
    # the stamp is the sources' content: an edited module's kernels compile again
    with open(os.path.join(src_b, "geometry.py"), "a") as f:
        f.write("\n# edited\n")
    edited = load(tmp_path / "cache_b", path=tmp_path / "b")
    assert edited["stats"]["geometry.dijkstra"] == [0, 1]
    assert edited["stats"]["mesh.face_regions"] == [1, 0]


def test_prebuilt_caches_are_used_without_compiling_and_give_the_same_results(tmp_path):
    from core import geometry, kernels

    out = tmp_path / "ship"
    p = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "prebuild_kernels.py"), "--out", str(out),
                        "--only", *CHEAP, "-q"], capture_output=True, text=True, timeout=600,
                       env={k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")})
    assert p.returncode == 0, p.stderr[-3000:]
    shipped = out / kernels.platform_tag()
    (tag,) = os.listdir(shipped)
    assert tag == kernels.shipped_tag()
    with open(shipped / tag / "manifest.json") as f:
        manifest = json.load(f)
    assert manifest["cpu_name"] == "generic" and manifest["kernels"] == sorted(CHEAP)
    # --check: the caches match these sources, not an edited copy of them
    check = [sys.executable, os.path.join(ROOT, "scripts", "prebuild_kernels.py"), "--check", str(out)]
    p = subprocess.run(check, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and "up to date" in p.stdout, p.stdout + p.stderr
    edited = copy_core(tmp_path / "edited")
    with open(os.path.join(edited, "mesh.py"), "a") as f:
        f.write("\n# edited\n")
    p = subprocess.run(check + ["--core", edited], capture_output=True, text=True, timeout=120)
    assert p.returncode == 1 and "stale: mesh.py" in p.stdout, p.stdout + p.stderr

    used = load(tmp_path / "user_cache", shipped=shipped)
    assert used["cpu"] == "generic"
    assert not set(CHEAP) & set(used["before"])
    assert all(st == [1, 0] for st in used["stats"].values())
    # the prebuilt kernel (compiled for the generic CPU, under another package name) runs
    # and gives what this process's kernel gives
    ptr, nbr = np.array([0, 2, 4, 6, 8]), np.array([1, 3, 0, 2, 1, 3, 0, 2])
    wt = np.array([1.0, 2.5, 1.0, 0.5, 0.5, 1.25, 2.5, 1.25])
    res = run(f"""
        from core import kernels
        import numpy as np
        kernels.configure(cache_dir={str(tmp_path / 'user_cache')!r}, shipped_dir={str(shipped)!r})
        from core import geometry
        d = geometry.dijkstra(np.array({ptr.tolist()}), np.array({nbr.tolist()}), np.array({wt.tolist()}),
                               np.array([0]))
        print(json.dumps({{"d": d.tolist(), "misses": sum(geometry.dijkstra.stats.cache_misses.values())}}))
        """)
    assert res["misses"] == 0
    assert res["d"] == geometry.dijkstra(ptr, nbr, wt, np.array([0])).tolist() == [0.0, 1.0, 1.5, 2.5]
    # a shipped folder for another numba (or Python) is not used
    os.rename(shipped / tag, shipped / "cp27-numba0.1")
    other = load(tmp_path / "user_cache_2", shipped=shipped)
    assert other["cpu"] == "host" and all(st == [0, 1] for st in other["stats"].values())


def test_warm_up_in_child_processes_leaves_nothing_to_compile_here(tmp_path):
    """warm_up(processes=N): children compile, this process only loads (numba's statistics:
    cache hits, no misses), configured or with numba's default cache beside the sources."""
    from core import kernels

    configured = load(tmp_path / "cache", processes=2)
    assert configured["before"] == list(kernels.KERNELS)
    assert all(st == [1, 0] for st in configured["stats"].values())
    assert not set(CHEAP) & set(configured["after"])
    src = copy_core(tmp_path / "repo")
    default = load(None, path=tmp_path / "repo", processes=1)
    assert all(st == [1, 0] for st in default["stats"].values())
    assert any(f.startswith("geometry.dijkstra-") for f in os.listdir(os.path.join(src, "__pycache__")))


def test_the_first_use_notice_counts_only_code_for_this_cpu_model(tmp_path):
    """pipeline.uncompiled_kernels (the progress text's first-use notice) in a configured
    process: pending until compiled; code cached for another CPU model does not count."""
    code = f"""
        from core import kernels
        kernels.configure(cache_dir={str(tmp_path / 'cache')!r})
        from core import annotate, pipeline
        before = pipeline.uncompiled_kernels(annotate)
        if COMPILE:
            kernels.warm_up(names=["geometry.dijkstra"])
        print(json.dumps({{"before": before, "after": pipeline.uncompiled_kernels(annotate)}}))
        """
    host = run("COMPILE = True\n" + textwrap.dedent(code))
    assert "dijkstra" in host["before"] and "dijkstra" not in host["after"]
    assert {"topology", "iso_line_sums"} <= set(host["after"])   # (imported kernels count too)
    again = run("COMPILE = False\n" + textwrap.dedent(code))
    assert "dijkstra" not in again["before"]
    generic = run("COMPILE = False\n" + textwrap.dedent(code), NUMBA_CPU_NAME="generic", NUMBA_CPU_FEATURES="")
    assert "dijkstra" in generic["before"]


def test_configure_refuses_a_cache_folder_it_cannot_write(tmp_path):
    res = run(f"""
        from core import kernels
        from core.errors import SkelexError
        open({str(tmp_path / 'file')!r}, 'w').close()
        try:
            kernels.configure(cache_dir={str(tmp_path / 'file' / 'sub')!r})
            print(json.dumps("configured"))
        except SkelexError as exc:
            print(json.dumps(str(exc)))
        """)
    assert "cannot be written" in res


def test_the_table_lists_every_kernel_and_signature_an_analysis_and_the_weights_compile():
    """Running the sample through the analysis, the heat solver and the proxy-to-scan weight
    transfer compiles exactly the signatures in kernels.KERNELS (so warm_up leaves nothing
    for an analysis to compile), and every kernel runs without holding the GIL."""
    from core import kernels, pipeline, weights
    from core.mesh_io import load_mesh

    V, F = load_mesh(os.path.join(ROOT, "samples", "sample_body.ply"))
    r = pipeline.extract(V, F)
    sk, prep = r.skeleton, r.prepared
    names = list(sk.names)
    par = [(-1 if p is None else names.index(p)) for p in sk.parents]
    bones = [None if k == "site" else n for n, k in zip(names, sk.kinds)]
    P = prep.frame.to_canonical(sk.positions)
    W, _ = weights.solve_weights(prep.V, prep.F, P, par, bones, parts=np.asarray(r.annotation.parts))
    X = prep.V[:500] + 1e-4
    weights.transfer_weights(W, prep.V, prep.F, X, np.arange(500))

    compiled = {}
    for mod in kernels.stage_modules():
        for name, obj in vars(mod).items():
            if hasattr(obj, "py_func") and obj.__module__ == mod.__name__ \
                    and obj.targetoptions.get("inline") != "always":
                compiled[mod.__name__.rsplit(".", 1)[-1] + "." + name] = obj
    assert sorted(compiled) == sorted(kernels.KERNELS)
    sources = {name: inspect.getsource(d.py_func) for name, d in compiled.items()}
    for name, disp in compiled.items():
        listed = [kernels.parse_signature(s) for s in kernels.KERNELS[name]]
        # (a kernel called only by another one runs inside that one's cached code)
        inner = [o for o, src in sources.items() if o != name and name.split(".")[1] + "(" in src]
        assert disp.signatures or inner, f"{name} did not run"
        assert set(disp.signatures) <= set(listed), name
        assert disp.targetoptions.get("nogil") is True, name
    assert kernels.pending() == []
    assert pipeline.uncompiled_kernels(weights) == []


@pytest.mark.parametrize("bad", ["tailor._no_such_kernel"])
def test_warm_up_refuses_an_unknown_kernel_name(bad):
    from core import kernels
    from core.errors import SkelexError

    with pytest.raises(SkelexError, match="unknown kernels"):
        kernels.warm_up(names=[bad])
