"""The artist's session inside a real Blender window (run by scripts/ui_screenshot.sh).

    blender --factory-startup --python scripts/ui_session.py -- ZIP SCAN READY_FILE [DONE_FILE]

Driven by a timer once the window is up: installs and enables the extension ZIP (into the
user folder of ``BLENDER_USER_RESOURCES``), imports SCAN with the add-on's *Import Scan*,
presses *Rig Scan* in the 3D View (the button's modal operator, the analysis in its worker
thread) and waits for it to end, then opens the sidebar on the Skelex tab, shows the part
colours (solid shading, colour type Attribute) and the armature in front, frames the body
and writes READY_FILE (a line of facts: the run's result and times).  The caller takes the
screenshot and creates DONE_FILE; Blender then quits.  Any failure is written to READY_FILE
as ``ERROR ...`` (Blender quits too).
"""
import os
import sys
import time
import traceback

import bpy

args = sys.argv[sys.argv.index("--") + 1:]
ZIP, SCAN, READY = args[0], args[1], args[2]
DONE = args[3] if len(args) > 3 else None
STATE = {"step": "install", "t0": time.perf_counter(), "log": []}
TIMEOUT_S = 900


def view3d():
    """(window, area, UI region, WINDOW region) of the largest 3D View."""
    win = bpy.context.window_manager.windows[0]
    areas = [a for a in win.screen.areas if a.type == "VIEW_3D"]
    area = max(areas, key=lambda a: a.width * a.height)
    regions = {r.type: r for r in area.regions}
    return win, area, regions.get("UI"), regions["WINDOW"]


def override():
    win, area, _ui, region = view3d()
    return bpy.context.temp_override(window=win, screen=win.screen, area=area, region=region)


def addon_module(name):
    mods = [m for m in bpy.context.preferences.addons.keys() if m.endswith(".skelex")]
    return sys.modules[f"{mods[0]}.skelex_addon.{name}"] if mods else None


def finish(text):
    with open(READY + ".tmp", "w") as fh:
        fh.write(text + "\n")
    os.replace(READY + ".tmp", READY)
    print("UI_SESSION", text, flush=True)


def quit_blender():
    with override():
        bpy.ops.wm.quit_blender()


def _install(s):
    with override():
        bpy.ops.extensions.package_install_files(filepath=ZIP, repo="user_default", enable_on_install=True)
    if addon_module("operators") is None:
        raise RuntimeError("the extension did not enable")
    s["step"] = "import"
    return 1.0


def _import(s):
    for o in list(bpy.context.scene.objects):  # the factory cube, camera and light
        bpy.data.objects.remove(o)
    with override():
        r = bpy.ops.skelex.import_scan(filepath=SCAN)
    if r != {"FINISHED"}:
        raise RuntimeError(f"Import Scan returned {r}")
    obj = bpy.context.view_layer.objects.active
    s["mesh"] = obj.name
    s["step"] = "rig"
    return 0.5


def _rig(s):
    obj = bpy.data.objects[s["mesh"]]
    for o in bpy.context.view_layer.objects:
        o.select_set(o == obj)
    bpy.context.view_layer.objects.active = obj
    with override():
        r = bpy.ops.skelex.rig_scan("INVOKE_DEFAULT")
    s["rig_return"] = sorted(r)
    s["rig_t0"] = time.perf_counter()
    s["step"] = "wait"
    return 0.5


def _wait(s):
    ops = addon_module("operators")
    if getattr(ops, "RUNNING", None):
        return 0.5
    s["rig_s"] = time.perf_counter() - s["rig_t0"]
    s["step"] = "view"
    return 0.5


def _view(s):
    obj = bpy.data.objects[s["mesh"]]
    rig = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    if not rig:
        raise RuntimeError(f"no armature after Rig Scan (returned {s['rig_return']})")
    win, area, ui, region = view3d()
    space = area.spaces.active
    space.show_region_ui = True
    space.shading.type = "SOLID"
    space.shading.color_type = "VERTEX"  # the "Attribute" colour type: the active colour attribute
    for o in bpy.context.view_layer.objects:
        o.select_set(False)
    bpy.context.view_layer.objects.active = obj
    with override():
        bpy.ops.view3d.view_axis(type="FRONT")
        bpy.ops.view3d.view_all()
    s["step"] = "tab"
    return 0.5


def _tab(s):
    win, area, ui, region = view3d()
    if ui is not None:
        try:
            ui.active_panel_category = "Skelex"
        except (AttributeError, TypeError) as exc:
            s["log"].append(f"tab: {exc}")
    area.tag_redraw()
    s["step"] = "ready"
    return 1.5


def _ready(s):
    obj = bpy.data.objects[s["mesh"]]
    rig = [o for o in bpy.data.objects if o.type == "ARMATURE"][0]
    _w, _a, ui, _r = view3d()
    tab = getattr(ui, "active_panel_category", None) if ui else None
    attrs = [a.name for a in obj.data.color_attributes]
    finish(f"OK rig_return={s['rig_return']} rig_s={s['rig_s']:.1f} bones={len(rig.data.bones)} "
           f"colours={attrs} tab={tab} in_front={rig.show_in_front} {' '.join(s['log'])}")
    s["step"] = "shot"
    return 0.5


def _shot(s):
    if DONE and not os.path.exists(DONE):
        return 0.5
    quit_blender()
    return None


#: The session's steps by name; each returns the seconds to the next call (None: the end).
STEPS = {"install": _install, "import": _import, "rig": _rig, "wait": _wait, "view": _view, "tab": _tab,
         "ready": _ready, "shot": _shot}


def step():
    """The timer callback: run the current step (one failure ends the session with ``ERROR``)."""
    s = STATE
    try:
        if time.perf_counter() - s["t0"] > TIMEOUT_S:
            raise RuntimeError(f"timed out in step '{s['step']}'")
        fn = STEPS.get(s["step"])
        return fn(s) if fn is not None else None
    except Exception as exc:
        traceback.print_exc()
        finish(f"ERROR {type(exc).__name__}: {exc}")
        quit_blender()
        return None


bpy.app.timers.register(step, first_interval=2.0)
