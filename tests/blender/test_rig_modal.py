"""The modal Rig Scan's engine (runner.RigRunner) driven as its timer does, without a window:
the analysis in a child process (or a worker thread), progress, cancel, failures, the wait for
the warm-up, and the main loop's responsiveness while the worker runs."""
import os
import threading
import time

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_helpers import BODIES, ROOT, ground_truth, known, rig_scan, scene, vertex_weights  # noqa: E402,F401

needs_bodies = pytest.mark.skipif(not os.path.isdir(BODIES), reason="dev bodies not available")
SAMPLE = os.path.join(ROOT, "samples", "sample_body.ply")


def _drive(runner, tick=0.01, on_step=None, limit=300.0):
    """Step the runner as the modal timer does until it ends; returns its final state."""
    t0 = time.perf_counter()
    while True:
        state = runner.step(bpy.context)
        if on_step is not None:
            on_step(runner)
        if state != "RUNNING":
            return state
        assert time.perf_counter() - t0 < limit, "the run does not end"
        time.sleep(tick)


def _settings(**kw):
    from skelex_addon import operators

    s = operators.settings_of(bpy.context.scene)
    for k, v in kw.items():
        setattr(s, k, v)
    return s


def _state():
    """Objects, parents, modifiers, vertex groups with weights, attributes, data blocks."""
    out = {"data": {k: sorted(x.name for x in getattr(bpy.data, k)) for k in ("objects", "meshes", "armatures")}}
    for o in bpy.data.objects:
        d = {"parent": (o.parent.name if o.parent else None, o.parent_type),
             "matrix": np.round(np.array(o.matrix_world), 6).tolist(),
             "modifiers": [(m.name, m.type, getattr(m, "object", None) and m.object.name, m.show_viewport)
                           for m in o.modifiers]}
        if o.type == "MESH":
            names = [vg.name for vg in o.vertex_groups]
            d.update(groups=names, weights=hash(vertex_weights(o, names).tobytes()),
                     attributes=sorted(a.name for a in o.data.attributes))
        out[o.name] = d
    return out


def test_modal_run_gives_the_synchronous_rig_and_keeps_the_main_loop_live(scene):
    """Real extraction of the sample: the runner's rig equals rig_object's, the worker leaves
    the main loop (the modal timer) short gaps, and the progress goes forward."""
    from skelex_addon import rigging, rigs
    from skelex_addon.runner import RigRunner

    bpy.ops.wm.ply_import(filepath=SAMPLE)
    obj = bpy.context.active_object
    seen = []
    threads = []

    def watch(r):
        if not seen or seen[-1] != r.status:
            seen.append(r.status)
        threads.append(r.thread is not None)

    runner = RigRunner(bpy.context, obj, _settings())
    assert _drive(runner, on_step=watch) == "FINISHED", runner.error
    stats = runner.stats()
    rep = runner.report
    arm = rigs.find_rig(obj)
    bones = [b.name for b in arm.data.bones]
    W_modal = vertex_weights(obj, bones)
    print(f"modal run: {stats['seconds']:.1f} s, {stats['steps']} steps, largest gap {stats['max_gap_s']:.3f} s")
    # the analysis ran in a worker while the loop kept stepping
    assert sum(threads) > 20
    assert stats["in_child"] and stats["max_gap_s"] < 1.0, stats
    fr = [f for f, _ in seen]
    assert fr == sorted(fr) and fr[-1] == 1.0
    assert any(t.startswith("analysing: tailor") for _, t in seen)
    # the synchronous path gives the same rig
    assert rigging.rig_object(bpy.context, obj, _settings()).method == rep.method
    arm = rigs.find_rig(obj)
    assert [b.name for b in arm.data.bones] == bones
    assert np.array_equal(vertex_weights(obj, bones), W_modal)
    assert len([o for o in bpy.data.objects if o.type == "ARMATURE"]) == 1
    # ... and the same analysis, to the bit (the child's result travels pickled)
    sync = rigging.rig_object(bpy.context, obj, _settings()).result
    a, b = rep.result, sync
    assert a.skeleton.names == b.skeleton.names and a.skeleton.parents == b.skeleton.parents
    assert np.array_equal(a.skeleton.positions, b.skeleton.positions)
    assert np.array_equal(a.skeleton.confidence, b.skeleton.confidence)
    assert np.array_equal(a.parts, b.parts) and list(a.part_names) == list(b.part_names)
    assert type(a) is type(b) and type(a.skeleton) is type(b.skeleton)


def _child_procs(runner, timeout=60.0):
    """Wait until the run's analysis child reports a stage; returns its Popen."""
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout:
        assert runner.step(bpy.context) == "RUNNING", runner.error
        ch = runner.child
        if ch is not None and runner.status[1].startswith("analysing: "):
            return ch.proc
        time.sleep(0.02)
    raise AssertionError("the analysis child never reported a stage")


@needs_bodies
def test_cancel_kills_the_analysis_child_and_changes_nothing(scene):
    from skelex_addon.runner import RigRunner

    bpy.ops.wm.ply_import(filepath=os.path.join(BODIES, "dev01_m_avg_A.ply"))
    obj = bpy.context.active_object
    before = _state()
    runner = RigRunner(bpy.context, obj, _settings())
    proc = _child_procs(runner)
    worker = runner.thread
    assert proc.poll() is None
    t = time.perf_counter()
    runner.cancel()
    assert runner.step(bpy.context) == "CANCELLED"
    proc.wait(1.0)
    ended = time.perf_counter() - t
    worker.join(1.0)
    print(f"cancel: the child ended after {1000 * ended:.0f} ms (exit code {proc.returncode})")
    assert ended < 1.0 and proc.returncode is not None and not worker.is_alive()
    assert _state() == before


def test_a_refused_mesh_in_the_child_is_an_error_report(scene):
    """A non-human mesh: the child's SkelexError is the run's error; nothing is created."""
    from skelex_addon import rigging
    from skelex_addon.runner import RigRunner

    bpy.ops.mesh.primitive_uv_sphere_add(segments=64, ring_count=32, radius=0.5)
    obj = bpy.context.active_object
    before = _state()
    runner = RigRunner(bpy.context, obj, _settings())
    seen = []
    assert _drive(runner, on_step=lambda r: seen.append(r.child is not None)) == "FAILED"
    assert any(seen) and runner.stats()["in_child"], "the analysis ran in a child"
    with pytest.raises(rigging.SkelexError) as exc:
        rigging.rig_object(bpy.context, obj, _settings())
    print(f"refused: {runner.error}")
    assert runner.error == f"Skelex: {exc.value}"
    assert _state() == before


@needs_bodies
def test_main_loop_gaps_child_process_vs_thread(scene, monkeypatch):
    """The 20K scan: the longest main-loop gap with the analysis in a child vs a thread."""
    from skelex_addon import runner as runner_module
    from skelex_addon.runner import RigRunner

    bpy.ops.wm.ply_import(filepath=os.path.join(BODIES, "dev12_m_muscular_A_scan20k.ply"))
    obj = bpy.context.active_object
    gaps = {}
    for mode in (True, False):
        monkeypatch.setattr(runner_module, "ANALYSE_IN_CHILD", mode)
        runner = RigRunner(bpy.context, obj, _settings())
        assert _drive(runner) == "FINISHED", runner.error
        st = runner.stats()
        assert st["in_child"] == mode
        gaps["child" if mode else "thread"] = st
    for k, st in gaps.items():
        print(f"dev12 {k}: {st['seconds']:.1f} s, {st['steps']} steps, largest gap {st['max_gap_s']:.3f} s, "
              f"long gaps {st['long_gaps'][:5]}")
    assert gaps["child"]["max_gap_s"] < 0.5, gaps["child"]


def _slow_extractor(res, stages=6, pause=0.3, started=None):
    """A ground-truth 'extraction' that reports ``stages`` stages ``pause`` s apart."""
    def extract(V, F, progress):
        for i in range(stages):
            progress(i / stages, f"stage {i}")
            if started is not None:
                started.set()
            time.sleep(pause)
        progress(1.0, "done")
        return res
    return extract


@needs_bodies
def test_cancel_during_the_analysis_ends_at_once_and_changes_nothing(scene):
    from skelex_addon.runner import RigRunner

    bpy.ops.wm.ply_import(filepath=os.path.join(BODIES, "dev01_m_avg_A.ply"))
    obj = bpy.context.active_object
    res = ground_truth("dev01_m_avg_A", obj)
    # a rigged mesh with another rig too: all of it must stay as it is
    rig_scan(known(res))
    obj.modifiers.new("Other", "ARMATURE")
    obj.vertex_groups.new(name="pin")
    before = _state()
    started = threading.Event()
    runner = RigRunner(bpy.context, obj, _settings(preset="mixamo", old_rig="REMOVE"),
                       extractor=_slow_extractor(res, started=started))
    assert runner.step(bpy.context) == "RUNNING"
    assert started.wait(5.0)
    worker = runner.thread
    t = time.perf_counter()
    runner.cancel()
    assert runner.step(bpy.context) == "CANCELLED"
    latency = time.perf_counter() - t
    worker.join(5.0)
    stopped = time.perf_counter() - t
    print(f"cancel: the run ended after {1000 * latency:.1f} ms, the worker stopped after {1000 * stopped:.0f} ms")
    assert latency < 0.05 and not worker.is_alive() and stopped < 0.5
    assert _state() == before
    assert runner.step(bpy.context) == "CANCELLED"  # (further timer events change nothing)


@needs_bodies
@pytest.mark.parametrize("stage", ["heat", "solve"])
def test_cancel_after_the_armature_was_built_removes_it(scene, stage):
    """Cancelled just before ``stage`` (the solve: while its worker runs)."""
    from skelex_addon.runner import ABANDONED, RigRunner

    bpy.ops.wm.ply_import(filepath=os.path.join(BODIES, "dev01_m_avg_A.ply"))
    obj = bpy.context.active_object
    res = ground_truth("dev01_m_avg_A", obj)
    before = _state()
    runner = RigRunner(bpy.context, obj, _settings(), extractor=known(res))
    made = []
    while runner.stages and runner.stages[0] != stage:
        assert runner.step(bpy.context) == "RUNNING"
        if runner.job.arm_name:
            made.append(runner.job.arm_name)
        time.sleep(0.01)
    assert made and made[0] in bpy.data.objects, "the armature was built before this stage"
    if stage == "solve":
        assert runner.step(bpy.context) == "RUNNING" and runner.thread is not None
    runner.cancel()
    assert runner.step(bpy.context) == "CANCELLED"
    assert _state() == before
    for t in ABANDONED:
        t.join(10.0)


@needs_bodies
def test_failures_in_the_worker_are_reports_and_change_nothing(scene):
    from core.errors import SkelexError
    from skelex_addon.runner import RigRunner

    bpy.ops.wm.ply_import(filepath=os.path.join(BODIES, "dev01_m_avg_A.ply"))
    obj = bpy.context.active_object
    before = _state()

    def refuse(V, F, progress):
        progress(0.0, "prepare")
        raise SkelexError("four limbs reach the floor")
    runner = RigRunner(bpy.context, obj, _settings(), extractor=refuse)
    assert _drive(runner) == "FAILED" and runner.error == "Skelex: four limbs reach the floor"
    assert _state() == before

    def crash(V, F, progress):
        return None  # a broken result: the bpy-free stage fails with an AttributeError
    runner = RigRunner(bpy.context, obj, _settings(), extractor=crash)
    assert _drive(runner) == "FAILED"
    assert runner.error.startswith("Skelex: unexpected failure (AttributeError")
    assert _state() == before


@needs_bodies
def test_mesh_edited_during_the_analysis_is_refused(scene):
    from skelex_addon.runner import RigRunner

    bpy.ops.wm.ply_import(filepath=os.path.join(BODIES, "dev01_m_avg_A.ply"))
    obj = bpy.context.active_object
    res = ground_truth("dev01_m_avg_A", obj)
    started = threading.Event()
    runner = RigRunner(bpy.context, obj, _settings(), extractor=_slow_extractor(res, stages=2, pause=0.2,
                                                                                  started=started))
    runner.step(bpy.context)
    assert started.wait(5.0)
    obj.data.vertices[0].co.x += 0.01
    before = _state()
    assert _drive(runner) == "FAILED" and "was edited during Rig Scan" in runner.error
    assert _state() == before


@needs_bodies
def test_the_run_waits_for_the_warm_up(scene):
    from skelex_addon.runner import RigRunner

    bpy.ops.wm.ply_import(filepath=os.path.join(BODIES, "dev01_m_avg_A.ply"))
    obj = bpy.context.active_object
    res = ground_truth("dev01_m_avg_A", obj)
    calls = []
    until = time.perf_counter() + 0.3
    texts = []

    def warming():
        return "preparing the analysis (first use): tailor" if time.perf_counter() < until else None
    runner = RigRunner(bpy.context, obj, _settings(), wait=warming,
                       extractor=lambda V, F, progress: calls.append(1) or res)
    assert _drive(runner, on_step=lambda r: texts.append((bool(calls), r.status[1]))) == "FINISHED"
    waiting = [c for c, t in texts if t.startswith("preparing the analysis")]
    assert len(waiting) >= 5 and not any(waiting), "no analysis while the warm-up runs"
    assert calls == [1] and 0.25 < runner.stats()["waited_s"] < 2.0
