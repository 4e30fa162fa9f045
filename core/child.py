"""The analysis (:func:`core.pipeline.extract`) in a child interpreter.

A host application's user interface (Blender's) stays responsive while a worker *thread*
waits on the child, whereas an analysis in a thread of the host holds its GIL for most
of the run (the Python and numpy parts of the stages).  The child is started as
:mod:`core.kernels` starts its compiling children: ``sys.executable`` (Blender's Python),
the parent's ``sys.path``, the same kernel cache folder and CPU model, the core imported
under :data:`core.kernels.ALIAS` when a cache folder is configured.  The input arrays and
the result travel pickled (exact), so the result equals the in-process one to the bit.

Protocol (the child's stdout, a private copy of it: anything printed goes to stderr):
pickled tuples ``("progress", fraction, text)``, then ``("result", result)`` or
``("error", message)`` (a SkelexError) or ``("crash", text)``.
"""
import pickle
import subprocess
import textwrap
import threading

from . import kernels
from .errors import SkelexError

_PACKAGE = __package__  # this core's package name in this process

#: How much lower the child's CPU priority is than its parent's (POSIX ``nice``
#: increment; below-normal priority class on Windows): the host's user interface and
#: the child share the CPU, and the interface must win it.
NICE = 10

_CODE = """
import importlib, importlib.util, os, pickle, sys
name, core_dir, cache_dir = sys.argv[1:4]
out = os.fdopen(os.dup(1), "wb")
os.dup2(2, 1)  # (stray prints must not corrupt the protocol)
try:
    os.nice({nice})  # (the host's user interface first; no GIL is shared, so no inversion)
except (AttributeError, OSError):
    pass
def send(*msg):
    pickle.dump(msg, out, protocol=pickle.HIGHEST_PROTOCOL)
    out.flush()
try:
""" + textwrap.indent(kernels.CHILD_IMPORT, "    ") + """\
    importlib.import_module(name + ".kernels").configure(cache_dir=None if cache_dir == "-" else cache_dir)
    job = pickle.load(sys.stdin.buffer)
    child = importlib.import_module(name + ".child")
    result = child._extract(job, lambda f, t: send("progress", float(f), str(t)))
except BaseException as exc:
    errors = sys.modules.get(name + ".errors")
    if errors is not None and isinstance(exc, errors.SkelexError):
        send("error", str(exc))
    else:
        import traceback
        send("crash", "".join(traceback.format_exception_only(type(exc), exc)).strip())
    sys.exit(1)
send("result", result)
"""


def _extract(job, progress):
    """The child's work: ``job`` is a dict (see :class:`ChildExtraction`)."""
    from . import pipeline

    params = None
    if job.get("n_scales"):
        from . import tailor

        params = pipeline.Params(tailor=tailor.TailorParams(n_scales=int(job["n_scales"])))
    result = pipeline.extract(job["V"], job["F"], params=params, progress=progress)
    if result.skeleton is None:
        raise SkelexError("the core returned no skeleton.")
    return result


class _Unpickler(pickle.Unpickler):
    """Resolves the child's names of core classes (``_skelex_core.x`` or ``core.x``) to
    this process's core package."""

    def __init__(self, f, child_name):
        super().__init__(f)
        self._child = child_name

    def find_class(self, module, name):
        if module == self._child or module.startswith(self._child + "."):
            module = _PACKAGE + module[len(self._child):]
        return super().find_class(module, name)


def command():
    """``(argv, env, package name)`` to start a child, or ``None`` when no child can
    share this process's kernels (no Python interpreter, or numba's default cache of a
    sub-package)."""
    child = kernels.child_interpreter()
    if child is None:
        return None
    exe, name, cache_arg, env = child
    argv = [exe, "-c", _CODE.format(alias=kernels.ALIAS, nice=NICE), name, kernels.CORE_DIR, cache_arg]
    return argv, env, name


class ChildExtraction:
    """:func:`core.pipeline.extract` of ``V, F`` in a child.

    Parameters
    ----------
    V : (n, 3) float64 ndarray
    F : (m, 3) int64 ndarray
    n_scales : int, optional
        Tailor's scale count (``TailorParams.n_scales``); 0 or None: the default.

    Raises
    ------
    SkelexError
        The child cannot be started (:func:`command` is None or the start fails).
    """

    def __init__(self, V, F, n_scales=None):
        cmd = command()
        if cmd is None:
            raise SkelexError("the analysis cannot run in a separate process here.")
        argv, env, self._name = cmd
        self._job = {"V": V, "F": F, "n_scales": int(n_scales or 0)}
        self._lock = threading.Lock()
        self._terminated = False
        try:
            self.proc = subprocess.Popen(argv, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         stderr=subprocess.DEVNULL,
                                         creationflags=getattr(subprocess, "CREATE_NO_WINDOW", 0)
                                         | getattr(subprocess, "BELOW_NORMAL_PRIORITY_CLASS", 0))
        except OSError as exc:
            raise SkelexError(f"the analysis process could not be started: {exc}.")

    def terminate(self):
        """Stop the child (idempotent); a running :meth:`run` then raises SkelexError."""
        with self._lock:
            self._terminated = True
            if self.proc.poll() is None:
                self.proc.kill()

    def run(self, progress=None):
        """Send the job, relay the progress, return the child's result.

        ``progress(fraction, text)`` is called on this thread for each stage; an exception
        it raises terminates the child and propagates.

        Raises
        ------
        SkelexError
            The analysis refused the mesh (the core's message), the child failed or was
            terminated.
        """
        try:
            try:
                pickle.dump(self._job, self.proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
                self.proc.stdin.close()
            except (OSError, ValueError):
                pass  # (the child ended early: its message, if any, follows on stdout)
            self._job = None
            stream = self.proc.stdout
            while True:
                try:
                    msg = _Unpickler(stream, self._name).load()
                except EOFError:
                    break
                if msg[0] == "progress":
                    if progress is not None:
                        progress(msg[1], msg[2])
                elif msg[0] == "result":
                    return msg[1]
                elif msg[0] == "error":
                    raise SkelexError(msg[1])
                else:
                    raise SkelexError(f"the analysis process failed ({msg[1]}).")
            if self._terminated:
                raise SkelexError("the analysis process was stopped.")
            raise SkelexError(f"the analysis process ended unexpectedly (exit code {self.proc.wait()}).")
        except BaseException:
            self.terminate()
            raise
        finally:
            try:
                self.proc.stdout.close()
            except OSError:
                pass
            self.proc.wait()
