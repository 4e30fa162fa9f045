"""The modal Rig Scan's engine: a :class:`rigging.RigJob` run from the main loop's timer,
its bpy-free stages in a worker thread and the core's analysis in a child process
(:mod:`core.child`), so that the UI stays live and a cancel ends the run at once."""
import os
import sys
import threading
import time
import traceback

from ._core import SkelexError, analysis_modules, child, rig
from .rigging import RigJob, run_core


class Cancelled(Exception):
    """Rig Scan was cancelled (raised by the worker's progress callback between stages).

    Not a SkelexError: the core catches only its own errors, so this one ends the
    analysis wherever it is raised."""


#: The interpreter's thread switch interval while a worker runs, seconds (Python's default
#: is 5 ms): Blender's main thread waits up to one interval for the GIL at each Python
#: callback (draws, events, timers), so a short one keeps the UI live (docs/tuning/rig.md).
WORKER_SWITCH_INTERVAL_S = 0.0002
_switch = {"users": 0, "saved": None}
_switch_lock = threading.Lock()


class worker_priority:
    """Context manager for a worker thread (the analysis, the kernels' warm-up): a short
    thread switch interval (:data:`WORKER_SWITCH_INTERVAL_S`) while any worker runs.  (The
    worker's CPU priority is left alone: a lowered one, holding the GIL on a busy machine,
    keeps the UI thread waiting.)"""

    def __enter__(self):
        with _switch_lock:
            if _switch["users"] == 0:
                _switch["saved"] = sys.getswitchinterval()
                sys.setswitchinterval(min(WORKER_SWITCH_INTERVAL_S, _switch["saved"]))
            _switch["users"] += 1
        return self

    def __exit__(self, *exc):
        with _switch_lock:
            _switch["users"] -= 1
            if _switch["users"] == 0 and _switch["saved"] is not None:
                sys.setswitchinterval(_switch["saved"])
        return False


#: :meth:`RigRunner.stats` of the last modal run that ended (measurements, tests).
LAST_RUN = {}
#: Whether the modal run's analysis runs in a child process (:mod:`core.child`) rather
#: than in its worker thread: the Python/numpy parts of the core hold the GIL, which
#: starves the UI; the child costs its start-up (docs/tuning/rig.md).
#: ``SKELEX_ANALYSIS_IN_THREAD=1`` in the environment selects the thread (measurements).
ANALYSE_IN_CHILD = not os.environ.get("SKELEX_ANALYSIS_IN_THREAD")
#: Worker threads of cancelled runs that have not yet reached their next stage (a new
#: run waits for them rather than competing for the CPU).
ABANDONED = []


class RigRunner:
    """Runs a :class:`RigJob` from a main-thread loop (the modal operator's timer events).

    Each :meth:`step` does a little and returns ``'RUNNING'``, ``'FINISHED'``,
    ``'CANCELLED'`` or ``'FAILED'`` (then :attr:`error` is the message for the user).  The
    bpy-free stages run in a worker thread, the core's analysis in a child process that the
    worker waits on (:data:`ANALYSE_IN_CHILD`); their progress is recorded in
    :attr:`status` (``(fraction, text)``) for the caller to show, and :meth:`cancel` kills
    the child, makes the worker's next progress call raise, and the run end at once with
    nothing created.

    Parameters
    ----------
    context, obj, settings
        As for :func:`rigging.rig_object`.
    wait : callable() -> str or None, optional
        While it returns a text (e.g. the kernels' first-use preparation), the run waits
        and shows it.
    extractor : callable(V, F, progress) -> core.rig.RigInput, optional
        The rig's input instead of the core's analysis (:class:`rigging.RigJob`); it runs
        in the worker thread.
    """

    MAIN_STAGES = ("build", "heat", "commit")

    def __init__(self, context, obj, settings=None, wait=None, extractor=None):
        self.status = (0.0, "starting")
        self.error = None
        self.report = None
        self._cancel = False
        self._wait = wait
        self.thread = None
        self._exc = None
        self.child = None        # the analysis' ChildExtraction while it runs
        self.in_child = False     # whether the analysis ran in a child process
        self.waited_s = 0.0
        self._t_wait = None
        self.t_start = time.perf_counter()
        self.state = "RUNNING"
        self.steps = 0
        self.max_gap_s = 0.0      # longest time between two steps while the worker ran
        self.long_gaps = []       # (gap over 0.1 s, the status then)
        self._last_step = None
        self.job = RigJob(context, obj, settings, self._progress, extractor)
        if ANALYSE_IN_CHILD:
            self.job.analysis = self._core_in_child
        self.stages = ["analyse", "build", "heat", "solve", "commit"]

    def _core_in_child(self, V, F, settings, progress, stored=None):
        """:func:`rigging.run_core` with the extraction in a child process (worker thread); in
        this thread when no child can be started."""
        if child.command() is None:
            return run_core(V, F, settings, progress, stored)
        pipeline = analysis_modules()[0]
        local = stored is not None and pipeline.similarity_scale(stored[1]) is not None
        try:
            ch = child.ChildExtraction(stored[0] if local else V, F, n_scales=settings.n_scales)
        except SkelexError:
            return run_core(V, F, settings, progress, stored)
        self.child, self.in_child = ch, True
        try:
            if self._cancel:
                raise Cancelled()
            result = ch.run(progress)
        except SkelexError:
            if self._cancel:
                raise Cancelled() from None
            raise
        finally:
            ch.terminate()
            self.child = None
        return rig.RigInput.from_extraction(pipeline.mapped_result(result, stored[1]) if local else result)

    def _progress(self, fraction, text):
        # only the worker is stopped here: the main-thread stages are short and end cleanly
        # (their cancel is the next step), and commit's last call must not undo a commit
        if self._cancel and threading.current_thread() is not threading.main_thread():
            raise Cancelled()
        self.status = (float(fraction), text)

    def cancel(self):
        """Stop the run: the analysis' child is killed, the worker stops at its next
        stage, the new armature is removed."""
        self._cancel = True
        ch = self.child
        if ch is not None:
            ch.terminate()

    def _start_thread(self, stage):
        def work():
            try:
                with worker_priority():
                    getattr(self.job, stage)()
            except BaseException as exc:  # (handed to the main thread)
                self._exc = exc
        self._exc = None
        self.thread = threading.Thread(target=work, name=f"skelex-{stage}", daemon=True)
        self.thread.start()

    def stats(self):
        """The run's figures: state, seconds, steps taken, ``max_gap_s`` (the longest the
        main loop went without a step while the worker ran: how long the UI was starved)."""
        return {"state": self.state, "seconds": time.perf_counter() - self.t_start, "steps": self.steps,
                "max_gap_s": self.max_gap_s, "waited_s": self.waited_s, "long_gaps": list(self.long_gaps[:20]),
                "in_child": self.in_child}

    def _end(self, state, error=None):
        self.state = state
        ch = self.child
        if ch is not None:
            ch.terminate()
        LAST_RUN.clear()
        LAST_RUN.update(self.stats())
        if self.thread is not None and self.thread.is_alive():
            ABANDONED.append(self.thread)
        self.thread = None
        if state != "FINISHED":
            self.job.discard()
        self.error = error
        return state

    def step(self, context):
        """Advance the run; see the class docstring for the return values."""
        t = time.perf_counter()
        if self._last_step is not None and self.thread is not None:
            gap = t - self._last_step
            self.max_gap_s = max(self.max_gap_s, gap)
            if gap > 0.1:
                self.long_gaps.append((round(gap, 3), self.status[1]))
        self._last_step = t
        self.steps += 1
        if self.state != "RUNNING":
            return self.state
        if self._cancel:
            return self._end("CANCELLED")
        if self.thread is not None:
            if self.thread.is_alive():
                return "RUNNING"
            self.thread = None
            exc, self._exc = self._exc, None
            if exc is not None:
                return self._failed(exc)
            self.stages.pop(0)
        elif self.stages and self.stages[0] == "analyse":
            # before the analysis: wait for the kernels' preparation and cancelled runs
            while ABANDONED and not ABANDONED[0].is_alive():
                ABANDONED.pop(0)
            text = self._wait() if self._wait is not None else None
            if text is None and ABANDONED:
                text = "waiting for the cancelled run to stop"
            if text is not None:
                if self._t_wait is None:
                    self._t_wait = time.perf_counter()
                self.status = (0.0, text)
                return "RUNNING"
            if self._t_wait is not None:
                self.waited_s = time.perf_counter() - self._t_wait
                self.job.rep.timings_s["wait"] = self.waited_s
        while self.stages and not self.job.needs(self.stages[0]):
            self.stages.pop(0)
        if not self.stages:
            return self._end("FINISHED")
        stage = self.stages[0]
        if stage not in self.MAIN_STAGES:
            self.status = STAGE_PROGRESS[stage]
            self._start_thread(stage)
            return "RUNNING"
        if context.mode != "OBJECT":
            self.status = (self.status[0], "waiting for Object Mode to write the rig")
            return "RUNNING"
        try:
            out = getattr(self.job, stage)(context)
        except BaseException as exc:
            return self._failed(exc)
        self.stages.pop(0)
        if stage == "commit":
            self.report = out
            return self._end("FINISHED")
        while self.stages and not self.job.needs(self.stages[0]):
            self.stages.pop(0)
        if self.stages:
            self.status = STAGE_PROGRESS[self.stages[0]]
        return "RUNNING"

    def _failed(self, exc):
        if isinstance(exc, Cancelled):
            return self._end("CANCELLED")
        return self._end("FAILED", failure_text(exc))


def failure_text(exc):
    """The user's one-line report of a failed Rig Scan: a SkelexError's message, anything
    else (a bug) an unexpected failure, its traceback printed on the console (never shown
    to the user)."""
    if isinstance(exc, SkelexError):
        return f"Skelex: {exc}"
    traceback.print_exception(type(exc), exc, exc.__traceback__)
    return f"Skelex: unexpected failure ({type(exc).__name__}: {exc})."


#: The progress shown while a stage is about to run (what the stage itself reports first).
STAGE_PROGRESS = {"analyse": (0.05, "analysing"), "build": (0.6, "building the armature"),
                  "heat": (0.7, "skin weights"), "solve": (0.8, "skin weights"),
                  "commit": (0.9, "writing the rig")}
