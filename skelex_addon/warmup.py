"""The analysis kernels' one-time preparation, started when the add-on is enabled.

The core's numba kernels compile on first use (about a minute on two cores) unless a
cache holds them.  As an installed extension the cache is the extension's *user*
folder (``bpy.utils.extension_path_user``; the extension's own folder may be
read-only), seeded from the caches shipped in the zip (``kernels/<platform>``).
:func:`configure` points the core there (before any core stage is imported) and,
with a UI, :func:`start` loads or compiles every kernel in a background thread; Rig
Scan waits for it (:func:`waiting_text`) instead of compiling a second time.  In
background mode (``blender -b``, the bpy module) nothing runs in the background:
the first analysis compiles what it needs, synchronously.
"""
import os
import platform
import sys
import threading
import time

from . import _core

#: ``state``: 'idle' (nothing started), 'running', 'ready', 'failed' or 'unavailable'
#: (no kernel module in this core); ``text``/``fraction``: the last progress;
#: ``seconds``: how long the preparation took; ``prepared``: how many kernels it loaded or
#: compiled (0: all were ready); ``error``: why it failed; ``cache_error``: why the cache
#: could not be moved to the user folder (numba's default is used then).
STATE = {"state": "idle", "text": "", "fraction": 0.0, "seconds": None, "prepared": None, "error": None,
         "cache_dir": None, "shipped_dir": None, "cache_error": None}
_thread = None


def platform_tag():
    """Blender's name of this platform (``linux-x64``, ``windows-x64``, ``macos-arm64``, ...)."""
    os_name = {"linux": "linux", "win32": "windows", "darwin": "macos"}.get(sys.platform, sys.platform)
    m = platform.machine().lower()
    arch = {"x86_64": "x64", "amd64": "x64", "aarch64": "arm64", "arm64": "arm64"}.get(m, m)
    return f"{os_name}-{arch}"


def extension_package(addon_package):
    """The extension's package (``bl_ext.<repo>.<id>``) of the add-on package, or None when
    the add-on does not run as an installed extension (a repository checkout)."""
    parts = (addon_package or "").split(".")
    if len(parts) >= 4 and parts[0] == "bl_ext":
        return ".".join(parts[:3])
    return None


def kernels_module():
    """``core.kernels``, or None when this core has none."""
    return _core.kernels


def configure(addon_package, addon_dir):
    """Point the core's kernel cache at the extension's user folder (installed extension only).

    Must run before any core stage module is imported (the package's ``__init__`` calls
    it first).  The cache is ``bpy.utils.extension_path_user(<extension>, "kernels")``,
    seeded from ``<extension>/kernels/<platform>`` when the zip ships one.

    Parameters
    ----------
    addon_package : str
        ``__package__`` of the add-on (``bl_ext.<repo>.skelex.skelex_addon`` when installed).
    addon_dir : str
        The add-on's folder (the extension's root is its parent).
    """
    kernels = kernels_module()
    if kernels is None:
        STATE.update(state="unavailable")
        return
    ext = extension_package(addon_package)
    if ext is None:
        return  # a repository checkout: the core's own default cache
    import bpy

    shipped = os.path.join(os.path.dirname(addon_dir), "kernels", platform_tag())
    shipped = shipped if os.path.isdir(shipped) else None
    try:
        cache_dir = bpy.utils.extension_path_user(ext, path="kernels", create=True)
        STATE.update(cache_dir=cache_dir, shipped_dir=shipped)
        kernels.configure(cache_dir=cache_dir, shipped_dir=shipped)
    except Exception as exc:  # (the add-on still works: numba's default cache, compiled on use)
        STATE.update(cache_error=f"the kernel cache could not be set up ({exc})")


def start(kernels=None):
    """Load (from the cache) or compile every kernel in a daemon thread, once."""
    global _thread
    kernels = kernels or kernels_module()
    if kernels is None:
        STATE.update(state="unavailable")
        return None
    if _thread is not None and _thread.is_alive():
        return _thread

    def progress(fraction, text=""):
        STATE.update(fraction=float(fraction), text=str(text))

    def work():
        t = time.perf_counter()
        try:
            from .runner import worker_priority

            with worker_priority():
                todo = kernels.pending()  # (imports the stages: ~0.6 s, so here and not in register)
                # also when nothing is to compile: loading the cached kernels into the process
                # holds the GIL in bursts (seconds in all), better now than during Rig Scan
                kernels.warm_up(progress=progress)
            STATE.update(prepared=len(todo))
        except Exception as exc:  # the analysis compiles on use then; the panel says why
            STATE.update(state="failed", error=f"{type(exc).__name__}: {exc}",
                         seconds=time.perf_counter() - t)
            return
        STATE.update(state="ready", fraction=1.0, text="", seconds=time.perf_counter() - t)

    STATE.update(state="running", fraction=0.0, text="", error=None, seconds=None)
    _thread = threading.Thread(target=work, name="skelex-warm-up", daemon=True)
    _thread.start()
    return _thread


def busy():
    """Whether the warm-up thread is running."""
    return _thread is not None and _thread.is_alive()


def waiting_text():
    """What Rig Scan shows while it waits for the warm-up (None when there is no wait)."""
    if not busy():
        return None
    text = STATE.get("text") or ""
    return "preparing the analysis (first use)" + (f": {text}" if text else "")


def wait(timeout=None):
    """Block until the warm-up ends (the synchronous Rig Scan: no compiling twice)."""
    if _thread is not None:
        _thread.join(timeout)
