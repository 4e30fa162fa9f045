"""Subprocess body of test_install: install a zip into a throw-away user folder, enable it,
and rig a body scan with the INSTALLED extension's operator."""
import os
import sys

# python install_check.py ZIP USER [MESH], or inside Blender (BLENDER_USER_RESOURCES=USER set
# before it starts): blender -b --factory-startup --python install_check.py -- ZIP USER [MESH]
args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
zip_path, user = args[0], args[1]
mesh = args[2] if len(args) > 2 else None
os.environ["BLENDER_USER_RESOURCES"] = user
import bpy  # noqa: E402

bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
mods = [m for m in bpy.context.preferences.addons.keys() if m.endswith(".skelex")]
print("ENABLED", mods)
print("OPERATOR", hasattr(bpy.ops.skelex, "rig_scan") and bpy.ops.skelex.rig_scan.idname())
print("PANEL", hasattr(bpy.types, "SKELEX_PT_main"))
import importlib  # noqa: E402

core = importlib.import_module(mods[0] + ".core") if mods else None
print("CORE", core.__file__ if core else None)
import scipy  # noqa: E402

print("SCIPY", scipy.__file__)
if mesh and mods:
    import time

    rigging = importlib.import_module(mods[0] + ".skelex_addon.rigging")
    rigs = importlib.import_module(mods[0] + ".skelex_addon.rigs")
    print("RIGGING", rigging.__file__)
    # the artist's path: the installed add-on's Import Scan (the core's file checks, then Blender's importer)
    print("IMPORT", bpy.ops.skelex.import_scan(filepath=mesh))
    obj = bpy.context.active_object
    t = time.perf_counter()
    print("RIG", bpy.ops.skelex.rig_scan(), f"{time.perf_counter() - t:.1f}s")
    arm = rigs.find_rig(obj)
    print("BONES", sorted(f"{b.name}<{b.parent.name if b.parent else ''}" for b in arm.data.bones))
    print("METHOD", arm["skelex_method"])
    bones = {b.name for b in arm.data.bones}
    index = {vg.index for vg in obj.vertex_groups if vg.name in bones}
    total = [0.0] * len(obj.data.vertices)
    for v in obj.data.vertices:
        total[v.index] = sum(g.weight for g in v.groups if g.group in index)
    print("UNWEIGHTED", sum(w <= 0 for w in total), "MAXDEV", max(abs(w - 1) for w in total))
    print("EMPTY_GROUPS", sum(1 for vg in obj.vertex_groups if vg.name in bones
                             and not any(vg.index == g.group for v in obj.data.vertices for g in v.groups)))
    print("COLOURS", [a.name for a in obj.data.color_attributes])
sys.stdout.flush()
os._exit(0)
