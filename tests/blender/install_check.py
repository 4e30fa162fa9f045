"""Subprocess body of test_install: install a zip into a throw-away user folder, enable it."""
import os
import sys

zip_path, user = sys.argv[1], sys.argv[2]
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
sys.stdout.flush()
os._exit(0)
