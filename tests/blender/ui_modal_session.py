"""The modal Rig Scan in a real Blender window (run by test_ui_modal.py, under Xvfb).

    blender --enable-event-simulate --python ui_modal_session.py -- ZIP SCAN OUT_JSON [SHOT_FLAG]

Driven by ``bpy.app.timers`` once the window is up: installs and enables the extension ZIP
(its warm-up thread starts at once), imports SCAN with Import Scan and presses Rig Scan
(``INVOKE_DEFAULT`` in the 3D View: the modal operator) without waiting for the warm-up.
A 20 ms timer of its own measures how long Blender's main loop is starved while the run
goes on.  Then a second Rig Scan (another preset) is cancelled with a simulated Esc key
press during its analysis: how long until the operator ended, until its worker stopped,
and whether the scene is as before.  Writes OUT_JSON and quits.  With SHOT_FLAG, the
file SHOT_FLAG is created while the first run analyses (the caller then screenshots the
progress in the status bar and the sidebar).
"""
import json
import os
import sys
import time
import traceback

import bpy

args = sys.argv[sys.argv.index("--") + 1:]
ZIP, SCAN, OUT = args[0], args[1], args[2]
SHOT = args[3] if len(args) > 3 else None
S = {"step": "install", "t0": time.perf_counter(), "out": {}, "ticks": []}
TIMEOUT_S = 900


def view3d():
    win = bpy.context.window_manager.windows[0]
    area = max((a for a in win.screen.areas if a.type == "VIEW_3D"), key=lambda a: a.width * a.height)
    region = [r for r in area.regions if r.type == "WINDOW"][0]
    return win, area, region


def override():
    win, area, region = view3d()
    return bpy.context.temp_override(window=win, screen=win.screen, area=area, region=region)


def mod(name):
    pkg = [m for m in bpy.context.preferences.addons.keys() if m.endswith(".skelex")]
    return sys.modules[f"{pkg[0]}.skelex_addon.{name}"] if pkg else None


def scene_state():
    out = {}
    for o in bpy.data.objects:
        d = {"parent": o.parent.name if o.parent else None, "mods": [(m.name, m.show_viewport) for m in o.modifiers]}
        if o.type == "MESH":
            d["groups"] = [g.name for g in o.vertex_groups]
            d["attrs"] = sorted(a.name for a in o.data.attributes)
        out[o.name] = d
    return out


def heartbeat():
    """The main loop's pulse: a 20 ms timer; its gaps are how long the UI was starved."""
    S["ticks"].append(time.perf_counter())
    return 0.02 if S["step"] != "quit" else None


def gaps(t0, t1):
    t = [x for x in S["ticks"] if t0 <= x <= t1]
    d = sorted(b - a for a, b in zip(t, t[1:]))
    if not d:
        return {}
    return {"max_gap_s": round(d[-1], 3), "p99_gap_s": round(d[int(0.99 * (len(d) - 1))], 3),
            "median_gap_s": round(d[len(d) // 2], 3), "ticks": len(t),
            "gaps_over_0.1s": sum(x > 0.1 for x in d), "gaps_over_0.5s": sum(x > 0.5 for x in d)}


def finish():
    S["out"]["session_s"] = round(time.perf_counter() - S["t0"], 2)
    with open(OUT, "w") as fh:
        json.dump(S["out"], fh, indent=1)
    S["step"] = "quit"
    with override():
        bpy.ops.wm.quit_blender()


def _install(o):
    t = time.perf_counter()
    with override():
        bpy.ops.extensions.package_install_files(filepath=ZIP, repo="user_default", enable_on_install=True)
    o["install_enable_s"] = round(time.perf_counter() - t, 2)
    S["t_enabled"] = time.perf_counter()
    for ob in list(bpy.context.scene.objects):
        bpy.data.objects.remove(ob)
    with override():
        assert bpy.ops.skelex.import_scan(filepath=SCAN) == {"FINISHED"}
    S["mesh"] = bpy.context.view_layer.objects.active.name
    o["warm_up_at_press"] = dict(mod("warmup").STATE)
    bpy.app.timers.register(heartbeat)
    S["step"] = "press"
    return 0.2


def _press(o):
    win, area, _r = view3d()  # the sidebar on the Skelex tab: the progress is shown there too
    area.spaces.active.show_region_ui = True
    for r in area.regions:
        if r.type == "UI":
            try:
                r.active_panel_category = "Skelex"
            except (AttributeError, TypeError):
                pass
    ob = bpy.data.objects[S["mesh"]]
    bpy.context.view_layer.objects.active = ob
    ob.select_set(True)
    S["t_press"] = time.perf_counter()
    with override():
        o["rig_return"] = sorted(bpy.ops.skelex.rig_scan("INVOKE_DEFAULT"))
    S["statuses"] = []
    S["step"] = "wait"
    return 0.05


def _wait(o):
    ops = mod("operators")
    if ops.RUNNING:
        st = ops.RUNNING[0].status[1]
        if not S["statuses"] or S["statuses"][-1] != st:
            S["statuses"].append(st)
        if SHOT and st.startswith("analysing: tailor") and not os.path.exists(SHOT):
            open(SHOT, "w").close()
            S["shot_t"] = time.perf_counter()
        return 0.05
    t = time.perf_counter()
    o["first_rig"] = {"wall_s": round(t - S["t_press"], 2),
                      "since_enable_s": round(t - S["t_enabled"], 2),
                      "runner": mod("runner").LAST_RUN.copy(),
                      "main_loop": gaps(S["t_press"], t), "statuses": S["statuses"]}
    arm = mod("rigs").find_rig(bpy.data.objects[S["mesh"]])
    o["first_rig"]["bones"] = len(arm.data.bones) if arm else 0
    o["first_rig"]["method"] = arm.get("skelex_method") if arm else None
    o["warm_up_after"] = {k: v for k, v in mod("warmup").STATE.items() if k != "text"}
    S["step"] = "cancel_press"
    # the first draws of the new rig compile shaders (seconds on a software GL): settle first
    return 8.0


def _cancel_press(o):
    bpy.context.scene.skelex.preset = "mixamo"
    S["before"] = scene_state()
    S["t_cancel_press"] = time.perf_counter()
    with override():
        bpy.ops.skelex.rig_scan("INVOKE_DEFAULT")
    S["step"] = "cancel_wait_analysis"
    return 0.02


def _cancel_wait_analysis(o):
    ops = mod("operators")
    if ops.RUNNING and not ops.RUNNING[0].status[1].startswith("analysing: tailor"):
        return 0.02
    S["worker"] = ops.RUNNING[0].thread if ops.RUNNING else None
    win, _a, _r = view3d()
    S["t_esc"] = time.perf_counter()
    win.event_simulate(type="ESC", value="PRESS")
    win.event_simulate(type="ESC", value="RELEASE")
    S["step"] = "cancel_wait_end"
    return 0.005


def _cancel_wait_end(o):
    ops = mod("operators")
    if ops.RUNNING:
        return 0.005
    t_end = time.perf_counter()
    w = S["worker"]
    if w is not None:
        w.join(60.0)
    t_worker = time.perf_counter()
    o["cancel"] = {"operator_ended_s": round(t_end - S["t_esc"], 3),
                   "worker_stopped_s": round(t_worker - S["t_esc"], 3),
                   "runner": mod("runner").LAST_RUN.copy(),
                   "main_loop": gaps(S["t_cancel_press"], t_end),
                   "scene_unchanged": scene_state() == S["before"]}
    finish()
    return None


#: What each step of the session does; each returns the seconds to the next call (None: done).
STEPS = {"install": _install, "press": _press, "wait": _wait, "cancel_press": _cancel_press,
         "cancel_wait_analysis": _cancel_wait_analysis, "cancel_wait_end": _cancel_wait_end}


def step():
    o = S["out"]
    try:
        if time.perf_counter() - S["t0"] > TIMEOUT_S:
            raise RuntimeError(f"timed out in step '{S['step']}'")
        return STEPS[S["step"]](o)
    except Exception as exc:
        traceback.print_exc()
        o["error"] = f"{type(exc).__name__}: {exc} (step {S['step']})"
        finish()
        return None


bpy.app.timers.register(step, first_interval=2.0)
