"""Subprocess body of test_install_readonly (bpy module, or Blender with ``--python ... --``).

``install ZIP USER``: install the zip into the throw-away user folder without enabling it, print
the extension's folder.  ``rig USER MESH``: enable the installed extension (its folder made
read-only by the caller), run its kernel warm-up as the UI would (a background thread, waited
for here), then Rig Scan through the modal engine (RigRunner) and through the operator; print
timings, where the kernel cache went and the rig's facts.
"""
import os
import sys
import time

args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
mode, user = args[0], args[2] if args[0] == "install" else args[1]
os.environ["BLENDER_USER_RESOURCES"] = user
import bpy  # noqa: E402

bpy.ops.wm.read_factory_settings(use_empty=True)
if mode == "install":
    bpy.ops.extensions.package_install_files(filepath=args[1], repo="user_default", enable_on_install=False)
    print("EXTDIR", os.path.join(bpy.utils.user_resource("EXTENSIONS", path="user_default"), "skelex"))
else:
    import importlib

    mesh = args[2]
    t0, c0 = time.perf_counter(), time.process_time()
    bpy.ops.preferences.addon_enable(module="bl_ext.user_default.skelex")
    pkg = "bl_ext.user_default.skelex"
    print("ENABLED", pkg in bpy.context.preferences.addons, f"{time.perf_counter() - t0:.2f}s")
    warmup = importlib.import_module(pkg + ".skelex_addon.warmup")
    rigging = importlib.import_module(pkg + ".skelex_addon.rigging")
    rigs = importlib.import_module(pkg + ".skelex_addon.rigs")
    runner_module = importlib.import_module(pkg + ".skelex_addon.runner")
    kernels = importlib.import_module(pkg + ".core.kernels")
    print("CACHE", warmup.STATE["cache_dir"])
    print("SHIPPED", warmup.STATE["shipped_dir"])
    print("CACHE_ERROR", warmup.STATE["cache_error"])
    t = time.perf_counter()
    warmup.start()  # what register() does when Blender has a UI
    warmup.wait()
    print("WARMUP", warmup.STATE["state"], warmup.STATE["prepared"], warmup.STATE["error"],
          f"{time.perf_counter() - t:.2f}s")
    print("PENDING", kernels.pending())
    print("IMPORT", bpy.ops.skelex.import_scan(filepath=mesh))
    obj = bpy.context.active_object
    t, c = time.perf_counter(), time.process_time()
    runner = runner_module.RigRunner(bpy.context, obj, rigging.RigSettings())
    while runner.step(bpy.context) == "RUNNING":
        time.sleep(0.01)
    st = runner.stats()
    print("MODAL", st["state"], runner.error, f"{st['seconds']:.2f}s", f"cpu={time.process_time() - c:.2f}s",
          f"gap={st['max_gap_s']:.3f}")
    print("FIRST_RIG_AFTER_ENABLE", f"{time.perf_counter() - t0:.2f}s", f"cpu={time.process_time() - c0:.2f}s")
    arm = rigs.find_rig(obj)
    print("BONES", len(arm.data.bones), arm["skelex_method"])
    t = time.perf_counter()
    print("RIG", bpy.ops.skelex.rig_scan(), f"{time.perf_counter() - t:.2f}s")
    print("GROUPS", sum(1 for b in rigs.find_rig(obj).data.bones if b.name in obj.vertex_groups))
sys.stdout.flush()
os._exit(0)
