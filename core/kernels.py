"""The core's compiled numba kernels: where their caches live, prebuilt caches, warm-up.

The flat modules of :data:`STAGE_MODULES` (mesh and geometry operations, the Tailor
kernel, the Plumber's sphere cut and volumes, the weight transfer) hold the numba kernels
(``@njit(cache=True)``) the stages call.  numba compiles each on its first call and
keeps the machine code in an on-disk cache: by default in ``__pycache__`` next to the
sources (the repository, the command line and the tests keep that default), and its
index is stamped with the source file's modification time and size.

An installed extension must not write into its own folder, and its files get new
modification times when Blender unpacks the zip, so the extension calls
:func:`configure` before it imports any stage:

- the caches go into ``cache_dir`` (the extension's user directory), stamped by a
  hash of the source file's *content*, so a cache stays valid when the sources are
  copied, unpacked or moved;
- caches prebuilt for this platform, Python and numba (``scripts/prebuild_kernels.py``,
  shipped in the zip) are copied from ``shipped_dir`` into ``cache_dir``: nothing
  compiles.  They hold code for numba's ``generic`` CPU of the architecture (a cache
  compiled for one CPU model misses on another), so the process then compiles for
  that CPU too (``NUMBA_CPU_NAME=generic``).

:func:`pending` lists the kernels the next analysis would still compile and
:func:`warm_up` compiles (or loads) them all ahead, for example from a background
thread while Blender's UI stays live; with ``processes=N`` child interpreters do the
compiling (numba's compiler holds the GIL) and this process only loads the result.
Every kernel releases the GIL while it runs (``nogil=True``).
"""
from __future__ import annotations

import hashlib
import importlib
import json
import os
import platform
import shutil
import sys
import threading

from .errors import SkelexError

__all__ = ["configure", "pending", "warm_up", "KERNELS", "STAGE_MODULES", "shipped_tag", "platform_tag",
           "stage_modules", "kernel_table", "parse_signature", "is_ready", "status", "uncompiled"]

#: The core modules with numba kernels: flat modules in core/ (the cache locator only
#: serves kernels whose source sits beside this file).
STAGE_MODULES = ("mesh", "geometry", "tailor_kernel", "sphere_cut", "volumes", "weight_transfer")

#: Every kernel an analysis and the core weight solver call, with the argument types it
#: is called with (one entry per compiled signature).  ``float64[2]`` is a C-contiguous
#: 2-d float64 array, a trailing ``r`` a read-only one; plain names are scalars.
#: Kernels inlined into their callers (``inline="always"``) are never compiled alone
#: and are not listed.  ``tests/test_kernels.py`` checks that an analysis and the weight
#: solvers compile nothing beyond this table.
KERNELS = {
    "mesh.iso_line_sums": ["float64[2] int64[2] float64[1] float64 int64"],
    "tailor_kernel.spread_subset": ["float64[2] int64[1] int32[1] float64"],
    "tailor_kernel.region_loops": [
        "float64[2] int32[1] int64[1] int32[1] int64[1] int32[2] int32[2] bool[1] float64[2] "
        "float64[1] float64[2] float64[1] float64 int64 int64 int64 int16[2] float32[3] "
        "float32[4] float32[2] bool[2] int32[2]"],
    "mesh.topology": ["int64[2] int64"],
    "volumes._boundary_sides": ["int64[2] int64[2] int64[1] int64[1] int64[1]"],
    "sphere_cut._sorted_marked": ["int64[1] bool[1]"],
    "sphere_cut._cut_kernel": [
        "float64[2] int64[2] int64[2] int64[1] int64[1] int64[1] int64[1] int64[1] float64[1] "
        "float64 int64[1] float64 int64[1] int64[1] int64[1] bool[1]"],
    "sphere_cut.label_components": ["int64[1] int64[1] bool[1]"],
    "geometry.dijkstra": ["int64[1] int64[1] float64[1] int64[1]"],
    "geometry._project_on_segments": ["float64[2] int64[2] float64[2] float64[2] float64[1] float64[1] bool"],
    "mesh.face_regions": ["int64[2] bool[2] int64"],
    "geometry._section_segments": ["float64[3] float64[2] float64[2] float64[1]r float64[2] float64[1] int64[1]"],
    "geometry.sagittal_cut_depths": ["float64[3] float64[1] float64 float64 float64[1] float64[1]"],
    "weight_transfer._blend_prune": ["int64[2] float64[2] float64[2] int64 float64"],
    "weight_transfer._closest_triangles": ["float64[2] float64[2] int64[2] int64[2] int64[1]"],
}

#: The package name the prebuilt caches are compiled under (``prebuild_kernels.py``
#: imports the core as this).  numba's cache records the module of each kernel and
#: imports it when the cache is loaded; the core is ``core`` in the repository and
#: ``bl_ext.<repository>.skelex.core`` in Blender, so every configured stage module is
#: also registered under this name (:class:`_Locator`).
ALIAS = "_skelex_core"

#: The name of the CPU model the shipped caches are compiled for.
PORTABLE_CPU = "generic"

#: The folder of the core package (its kernels' sources).
CORE_DIR = os.path.dirname(os.path.abspath(__file__))
_lock = threading.RLock()
_state = {"cache_dir": None, "shipped": None, "installed": False}
_source_hashes = {}


# ---------------------------------------------------------------------------
# tags


def platform_tag():
    """Blender's name of this platform: ``linux-x64``, ``windows-x64``, ``macos-arm64``..."""
    machine = platform.machine().lower()
    arch = {"x86_64": "x64", "amd64": "x64", "aarch64": "arm64", "arm64": "arm64"}.get(machine, machine)
    system = {"linux": "linux", "win32": "windows", "darwin": "macos"}.get(sys.platform, sys.platform)
    return f"{system}-{arch}"


def shipped_tag(numba_version=None):
    """The folder name of the prebuilt caches this interpreter can use,
    ``cp311-numba0.61.2`` (Python implementation and version, numba version)."""
    if numba_version is None:
        from importlib.metadata import version

        numba_version = version("numba")
    impl = "cp" if sys.implementation.name == "cpython" else sys.implementation.name
    abiflags = getattr(sys, "abiflags", "")
    return f"{impl}{sys.version_info[0]}{sys.version_info[1]}{abiflags}-numba{numba_version}"


def source_hash(path):
    """SHA-256 of the file's bytes (computed once per process)."""
    path = os.path.abspath(path)
    h = _source_hashes.get(path)
    if h is None:
        with open(path, "rb") as f:
            h = hashlib.sha256(f.read()).hexdigest()
        _source_hashes[path] = h
    return h


# ---------------------------------------------------------------------------
# the cache locator


def _locator_class():
    from numba.core.caching import _CacheLocator

    class _Locator(_CacheLocator):
        """numba cache locator for the core's kernels once :func:`configure` gave a
        cache directory: the caches go there, stamped by the source's content."""

        def __init__(self, py_func, py_file):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = _state["cache_dir"]

        def get_cache_path(self):
            return self._cache_path

        def get_source_stamp(self):
            return ("sha256", source_hash(self._py_file))

        def get_disambiguator(self):
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func, py_file):
            here = os.path.normcase(os.path.dirname(os.path.abspath(py_file)))
            if _state["cache_dir"] is None or here != os.path.normcase(CORE_DIR):
                return None
            _register_alias(py_func.__module__)
            self = cls(py_func, py_file)
            try:
                self.ensure_cache_path()
            except OSError:
                return None
            return self

    return _Locator


def _register_alias(modname):
    """Make ``_skelex_core.<stage>`` import this core's ``<stage>`` module (see
    :data:`ALIAS`)."""
    base = modname.rsplit(".", 1)[-1]
    mod = sys.modules.get(modname)
    pkg = sys.modules.get(modname.rsplit(".", 1)[0]) if "." in modname else None
    if mod is None or modname.startswith(ALIAS + "."):
        return
    if pkg is not None:
        sys.modules.setdefault(ALIAS, pkg)
    sys.modules.setdefault(ALIAS + "." + base, mod)


def _install_locator():
    from numba.core.caching import CacheImpl

    if _state["installed"]:
        return
    classes = CacheImpl._locator_classes
    classes.insert(0, _locator_class())
    _state["installed"] = True


def _use_portable_cpu():
    """Compile for numba's generic CPU of this architecture (the shipped caches'), when
    numba's code generator was not created yet.  Returns whether this process compiles
    for that CPU."""
    if "numba" not in sys.modules:
        os.environ["NUMBA_CPU_NAME"] = PORTABLE_CPU
        os.environ["NUMBA_CPU_FEATURES"] = ""
        return True
    from numba.core import config

    if config.CPU_NAME == PORTABLE_CPU:
        return True
    from numba.core.registry import cpu_target

    if "_toplevel_target_context" in vars(cpu_target):
        return False  # (the code generator already exists: the shipped caches will miss)
    os.environ["NUMBA_CPU_NAME"] = PORTABLE_CPU
    os.environ["NUMBA_CPU_FEATURES"] = ""
    config.reload_config()
    return config.CPU_NAME == PORTABLE_CPU


# ---------------------------------------------------------------------------
# public interface


def cache_dir():
    """The kernel cache folder :func:`configure` set, or ``None`` (numba's default, beside
    the sources)."""
    return _state["cache_dir"]


def child_interpreter():
    """How a child interpreter can run this core with this process's kernel caches.

    Returns
    -------
    (exe, name, cache_arg, env) or None
        The interpreter, the package name the child imports the core under
        (:data:`CHILD_IMPORT`; :data:`ALIAS` when a cache folder is configured), the cache
        folder to configure there (``"-"``: numba's default), and the environment (this
        ``sys.path``, this CPU model).  ``None`` when ``sys.executable`` is not a Python
        interpreter (an embedding application's binary) or the core is a sub-package
        with numba's default cache (a child could not share it).
    """
    exe = sys.executable or ""
    if "python" not in os.path.basename(exe).lower():
        return None
    if _state["cache_dir"] is not None:
        name, cache_arg = ALIAS, _state["cache_dir"]
    elif "." not in __package__:
        name, cache_arg = __package__, "-"
    else:
        return None
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if isinstance(p, str) and p)
    if "numba" in sys.modules:
        from numba.core import config

        for var, value in (("NUMBA_CPU_NAME", config.CPU_NAME), ("NUMBA_CPU_FEATURES", config.CPU_FEATURES)):
            if value is None:
                env.pop(var, None)
            else:
                env[var] = value
    return exe, name, cache_arg, env


def configure(cache_dir=None, shipped_dir=None):
    """Say where the kernels' caches go; use prebuilt ones when they match.

    Call before any core stage module is imported (stage modules imported earlier are
    switched over too, keeping what they compiled).

    Parameters
    ----------
    cache_dir : str or os.PathLike, optional
        A writable folder for the compiled kernels.  ``None``: numba's default, next to
        the sources (the repository and the command line).
    shipped_dir : str or os.PathLike, optional
        A folder of prebuilt caches (``scripts/prebuild_kernels.py --out``): either
        holding ``<tag>/`` folders (:func:`shipped_tag`) or ``<platform>/<tag>/``
        (:func:`platform_tag`).  When one matches this interpreter its caches are copied
        into ``cache_dir`` and the process compiles for their CPU model; otherwise the
        kernels compile on first use (or in :func:`warm_up`).  Needs ``cache_dir``.

    Raises
    ------
    SkelexError
        ``cache_dir`` cannot be created or written, or ``shipped_dir`` is given without it.
    """
    with _lock:
        if cache_dir is None:
            if shipped_dir is not None:
                raise SkelexError("prebuilt kernels need a cache folder to be used from (cache_dir).")
            _state["cache_dir"] = None
            return
        cache_dir = os.path.abspath(os.fspath(cache_dir))
        try:
            os.makedirs(cache_dir, exist_ok=True)
            probe = os.path.join(cache_dir, f".write-test-{os.getpid()}")
            with open(probe, "wb"):
                pass
            os.remove(probe)
        except OSError as exc:
            raise SkelexError(f"the kernel cache folder '{cache_dir}' cannot be written: {exc.strerror or exc}.")
        source = _find_shipped(shipped_dir) if shipped_dir is not None else None
        if source is not None and _use_portable_cpu():
            _copy_shipped(source, cache_dir)
            _state["shipped"] = source
        else:
            _state["shipped"] = None
        _state["cache_dir"] = cache_dir
        _install_locator()
        _recache_imported()


def _find_shipped(shipped_dir):
    shipped_dir = os.fspath(shipped_dir)
    try:
        tag = shipped_tag()
    except Exception:  # (numba not installed: nothing can be used)
        return None
    for d in (os.path.join(shipped_dir, tag), os.path.join(shipped_dir, platform_tag(), tag)):
        if os.path.isfile(os.path.join(d, "manifest.json")):
            try:
                with open(os.path.join(d, "manifest.json"), encoding="utf-8") as f:
                    man = json.load(f)
            except (OSError, ValueError):
                continue
            if man.get("platform") == platform_tag() and man.get("tag") == tag:
                return d
    return None


def _copy_shipped(source, cache_dir):
    """Copy the prebuilt cache files into ``cache_dir`` where they are missing or differ."""
    for name in sorted(os.listdir(source)):
        if not name.endswith((".nbi", ".nbc")):
            continue
        src, dst = os.path.join(source, name), os.path.join(cache_dir, name)
        try:
            if os.path.exists(dst) and os.path.getsize(dst) == os.path.getsize(src):
                with open(src, "rb") as a, open(dst, "rb") as b:
                    if a.read() == b.read():
                        continue
            tmp = f"{dst}.tmp-{os.getpid()}"
            shutil.copyfile(src, tmp)
            os.replace(tmp, dst)
        except OSError:
            continue  # (that kernel compiles on first use instead)


def stage_modules():
    """The imported core stage modules, importing them."""
    return [importlib.import_module(f"{__package__}.{name}") for name in STAGE_MODULES]


def _recache_imported():
    """Point the caches of stage modules imported before :func:`configure` at the
    configured folder."""
    for name in STAGE_MODULES:
        mod = sys.modules.get(f"{__package__}.{name}")
        if mod is None:
            continue
        for obj in vars(mod).values():
            if _is_cached_kernel(obj) and obj.__module__ == mod.__name__:
                obj.enable_caching()


def _is_cached_kernel(obj):
    return hasattr(obj, "py_func") and hasattr(obj, "signatures") and getattr(obj, "_cache", None) is not None \
        and type(obj._cache).__name__ != "NullCache"


def parse_signature(text):
    """Argument types of a :data:`KERNELS` entry, as numba's dispatcher keys them."""
    from numba.core import types

    out = []
    for tok in text.split():
        readonly = tok.endswith("r")
        tok = tok[:-1] if readonly else tok
        if "[" in tok:
            name, nd = tok[:-1].split("[")
            dtype = types.boolean if name == "bool" else getattr(types, name)
            out.append(types.Array(dtype, int(nd), "C", readonly=readonly))
        else:
            out.append(types.boolean if tok == "bool" else getattr(types, tok))
    return tuple(out)


def kernel_table(names=None):
    """``[(name, dispatcher, [argument types, ...]), ...]`` of the kernels ``names`` (all of
    :data:`KERNELS` when ``None``)."""
    if names is not None:
        unknown = sorted(set(names) - set(KERNELS))
        if unknown:
            raise SkelexError(f"unknown kernels {unknown}; the kernels are {sorted(KERNELS)}.")
    mods = {m.__name__.rsplit(".", 1)[-1]: m for m in stage_modules()}
    out = []
    for name, sigs in KERNELS.items():
        if names is not None and name not in names:
            continue
        mod, func = name.split(".")
        out.append((name, getattr(mods[mod], func), [parse_signature(s) for s in sigs]))
    return out


def is_ready(dispatcher, sig):
    """Whether ``dispatcher`` runs ``sig`` without compiling: compiled in this process,
    or in its on-disk cache for this code generator (CPU model, sources)."""
    if tuple(sig) in dispatcher.overloads:
        return True
    cache = getattr(dispatcher, "_cache", None)
    if cache is None or type(cache).__name__ == "NullCache":
        return False
    try:
        key = cache._index_key(tuple(sig), dispatcher.targetctx.codegen())
        index = cache._cache_file._load_index()
        name = index.get(key)
        return name is not None and os.path.isfile(os.path.join(cache.cache_path, name))
    except Exception:  # (numba internals differ between versions: assume it compiles)
        return False


def pending():
    """Names of the kernels (``"tailor_kernel.region_loops"``...) that the next analysis or
    weight solve would still compile; imports the stage modules.

    Returns
    -------
    list of str
    """
    with _lock:
        return [name for name, disp, sigs in kernel_table() if not all(is_ready(disp, s) for s in sigs)]


def warm_up(progress=None, names=None, processes=0):
    """Compile, or load from the cache, every kernel now, so that later analyses start
    at once; afterwards :func:`pending` is ``[]``.

    Blocking; safe to run in a background thread (numba compiles under its own lock) or
    in another process configured with the same ``cache_dir``.

    Parameters
    ----------
    progress : callable, optional
        ``progress(fraction, text)``, called before each kernel (from several threads
        when ``processes`` > 0, one call at a time).
    names : iterable of str, optional
        Only these kernels (names of :data:`KERNELS`).
    processes : int
        ``0``: compile in this process.  ``N`` > 0: the kernels still to compile are
        compiled by ``N`` child interpreters (``sys.executable``), a module's kernels in
        one child, and then loaded here from the cache: numba's compiler is Python code
        that holds the GIL, so a compilation in a child leaves this process (Blender's
        UI) responsive, and two children on two cores finish sooner (Tailor's kernel
        alone is more than half of the work).  What a child could not compile is
        compiled here.
    """
    kernels = kernel_table(None if names is None else set(names))
    todo = [(name, disp, sig) for name, disp, sigs in kernels for sig in sigs]
    lock = threading.Lock()

    def report(fraction, text):
        if progress is not None:
            with lock:
                progress(fraction, text)

    base = 0.0  # (the children's share of the progress bar)
    if processes and processes > 0:
        missing = sorted({name for name, disp, sig in todo if not is_ready(disp, sig)})
        if missing:
            base = 0.9
            from .kernel_children import compile_in_children

            compile_in_children(missing, int(processes), lambda f, text: report(base * f, text))
    for i, (name, disp, sig) in enumerate(todo):
        verb = "loading" if is_ready(disp, sig) else "compiling"
        report(base + (1.0 - base) * i / len(todo), f"{verb} kernel {name}")
        disp.compile(sig)
    report(1.0, "kernels ready")


#: How a child interpreter imports the core (``name``, ``core_dir``): under ``ALIAS`` from
#: its folder, or under its own top-level name (shared by the warm-up children of
#: :mod:`core.kernel_children` and :mod:`core.child`; a ``str.format`` template taking
#: ``alias``).
CHILD_IMPORT = """\
if name == {alias!r}:
    spec = importlib.util.spec_from_file_location(name, core_dir + "/__init__.py",
                                                  submodule_search_locations=[core_dir])
    pkg = importlib.util.module_from_spec(spec)
    sys.modules[name] = pkg
    spec.loader.exec_module(pkg)
else:
    sys.path.insert(0, os.path.dirname(core_dir))
"""


def status():
    """A summary for diagnostics: the cache folder, the prebuilt caches used, the CPU
    model compiled for, and the pending kernels."""
    from numba.core import config

    return {"cache_dir": _state["cache_dir"], "shipped": _state["shipped"],
            "cpu_name": config.CPU_NAME or "host", "pending": pending()}


def _has_cached_code(dispatcher):
    """Whether ``dispatcher``'s on-disk cache holds code of its current bytecode for this
    code generator (any signature)."""
    cache = dispatcher._cache
    codegen = dispatcher.targetctx.codegen()
    probe = cache._index_key((), codegen)  # (signature, magic tuple, bytecode hashes)
    for key in cache._cache_file._load_index():
        if key[1:] == probe[1:]:
            return True
    return False


def _core_modules_used(module):
    """``module`` and the core modules its namespace draws on, transitively (a stage's
    kernels may sit in :mod:`core.geometry` or :mod:`core.mesh`, called through helpers)."""
    prefix = __package__ + "."
    seen, order, todo = set(), [], [module]
    while todo:
        m = todo.pop()
        if m.__name__ in seen:
            continue
        seen.add(m.__name__)
        order.append(m)
        for obj in vars(m).values():
            name = obj.__name__ if isinstance(obj, type(sys)) else getattr(obj, "__module__", None)
            if isinstance(name, str) and name.startswith(prefix) and name not in seen and name in sys.modules:
                todo.append(sys.modules[name])
    return order


def uncompiled(module):
    """Names of the kernels that a call of ``module``'s functions would compile: those in
    its namespace and in the core modules it draws on (:func:`_core_modules_used`), not
    compiled in this process and not in the on-disk cache for this CPU model and these
    sources.  Kernels inlined into their callers are never compiled alone and never
    listed.  Best effort: ``[]`` when numba's cache cannot be inspected.

    Parameters
    ----------
    module : module

    Returns
    -------
    list of str
        Kernel names (as in their own module), sorted.
    """
    found = {}
    for m in _core_modules_used(module):
        for name, obj in vars(m).items():
            if hasattr(obj, "py_func") and hasattr(obj, "signatures"):
                found.setdefault(name, obj)
    out = []
    for name, obj in sorted(found.items()):
        if obj.signatures:
            continue
        if getattr(obj, "targetoptions", {}).get("inline") == "always":
            continue
        try:
            cache = getattr(obj, "_cache", None)
            if cache is None or type(cache).__name__ == "NullCache":
                out.append(name)
                continue
            key = obj.py_func.__module__.rsplit(".", 1)[-1] + "." + obj.py_func.__qualname__
            if key in KERNELS:
                ready = all(is_ready(obj, parse_signature(s)) for s in KERNELS[key])
            else:
                ready = _has_cached_code(obj)
        except Exception:  # (numba internals differ between versions: no notice then)
            return []
        if not ready:
            out.append(name)
    return out
