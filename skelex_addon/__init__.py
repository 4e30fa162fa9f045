"""The Blender layer of Skelex: the sidebar tab, Rig Scan and Import Scan.

Thin by design (STYLE.md): operators gather arrays, call the bpy-free core
and turn its results into Blender data (:mod:`.rigging`).  The package itself
imports without ``bpy`` (the bpy-free helpers of the scripts, :mod:`.batch`);
:func:`register` imports the Blender modules.
"""
import os

from . import warmup

# before anything imports a core stage: the kernel cache goes to the extension's user folder
warmup.configure(__package__, os.path.dirname(os.path.abspath(__file__)))


def _blender_modules():
    from . import operators, props, ui

    return operators, props, ui


def register():
    import bpy

    operators, props, ui = _blender_modules()
    for cls in props.CLASSES + operators.CLASSES + ui.CLASSES:
        bpy.utils.register_class(cls)
    props.register()
    bpy.types.Scene.skelex_legend = bpy.props.CollectionProperty(type=props.SkelexLegendItem)
    bpy.types.TOPBAR_MT_file_import.append(operators.menu_import)
    if not bpy.app.background:  # (background: the first analysis compiles, synchronously)
        if warmup.start() is not None:
            bpy.app.timers.register(ui.redraw_while_warming, first_interval=0.5)


def unregister():
    import bpy

    operators, props, ui = _blender_modules()
    bpy.types.TOPBAR_MT_file_import.remove(operators.menu_import)
    del bpy.types.Scene.skelex_legend
    props.unregister()
    for cls in reversed(props.CLASSES + operators.CLASSES + ui.CLASSES):
        bpy.utils.unregister_class(cls)
