"""The Blender layer of Skelex: the sidebar tab, Rig Scan and Import Scan.

Thin by design (STYLE.md): operators gather arrays, call the bpy-free core
and turn its results into Blender data (:mod:`.rigging`).
"""
import os

from . import warmup

# before anything imports a core stage: the kernel cache goes to the extension's user folder
warmup.configure(__package__, os.path.dirname(os.path.abspath(__file__)))

import bpy  # noqa: E402

from . import operators, props, ui  # noqa: E402

CLASSES = props.CLASSES + operators.CLASSES + ui.CLASSES


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    props.register()
    bpy.types.Scene.skelex_legend = bpy.props.CollectionProperty(type=props.SkelexLegendItem)
    bpy.types.TOPBAR_MT_file_import.append(operators.menu_import)
    if not bpy.app.background:  # (background: the first analysis compiles, synchronously)
        if warmup.start() is not None:
            bpy.app.timers.register(ui.redraw_while_warming, first_interval=0.5)


def unregister():
    bpy.types.TOPBAR_MT_file_import.remove(operators.menu_import)
    del bpy.types.Scene.skelex_legend
    props.unregister()
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
