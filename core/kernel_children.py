"""Warm-up in child interpreters: the kernels compiled by ``sys.executable`` children
that share the cache folder (numba's compiler holds the GIL, so this process, Blender's
UI, stays responsive), for :func:`core.kernels.warm_up` with ``processes=N``."""
import threading

from .kernels import ALIAS, CHILD_IMPORT, CORE_DIR, child_interpreter


#: Rough CPU seconds of each module's kernels compiled cold (numba 0.61, this project's
#: 2-core host): how :func:`warm_up` shares them among child processes.
COMPILE_SECONDS = {"tailor_kernel": 25.0, "sphere_cut": 5.5, "mesh": 4.5, "geometry": 3.5,
                   "weight_transfer": 1.5, "volumes": 0.5}


#: Run by a warm-up child: import the core, configure the same cache folder, compile the
#: kernels named.
_CHILD = """
import importlib, importlib.util, os, sys
name, core_dir, cache_dir = sys.argv[1:4]
""" + CHILD_IMPORT + """\
k = importlib.import_module(name + ".kernels")
k.configure(cache_dir=None if cache_dir == "-" else cache_dir)
k.warm_up(progress=lambda f, t: print(t, flush=True), names=sys.argv[4:])
"""


def _share(names, processes):
    """The kernels ``names`` grouped by module and dealt to at most ``processes`` lists of
    about equal compile time (longest first)."""
    mods = {}
    for n in names:
        mods.setdefault(n.split(".")[0], []).append(n)
    bins = [[] for _ in range(max(1, processes))]
    load = [0.0] * len(bins)
    for mod in sorted(mods, key=lambda m: -COMPILE_SECONDS.get(m, 1.0)):
        i = load.index(min(load))
        bins[i] += mods[mod]
        load[i] += COMPILE_SECONDS.get(mod, 1.0)
    return [b for b in bins if b]


def compile_in_children(names, processes, report):
    """Compile the kernels ``names`` in at most ``processes`` child interpreters sharing
    this process's kernel caches and CPU model (:func:`core.kernels.child_interpreter`);
    ``report(fraction, text)`` follows them.  Returns quietly if children cannot be
    started (then the caller compiles)."""
    import subprocess

    child = child_interpreter()
    if child is None:
        return
    exe, name, cache_arg, env = child
    flags = getattr(subprocess, "CREATE_NO_WINDOW", 0)
    code = _CHILD.format(alias=ALIAS)
    total, done, lock = len(names), [0], threading.Lock()

    def follow(proc):
        for line in proc.stdout:
            text = line.strip()
            if text.startswith("compiling kernel ") or text.startswith("loading kernel "):
                with lock:
                    done[0] += 1
                    report(min(done[0] - 1, total) / total, text)
        proc.wait()

    try:
        procs = [subprocess.Popen([exe, "-c", code, name, CORE_DIR, cache_arg, *group], env=env,
                                  stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL,
                                  text=True, creationflags=flags)
                 for group in _share(names, processes)]
    except OSError:
        return
    readers = [threading.Thread(target=follow, args=(p,), daemon=True) for p in procs]
    for t in readers:
        t.start()
    for t in readers:
        t.join()
