"""The Blender layer of Skelex: the sidebar tab, Rig Scan and Import Scan.

Thin by design (STYLE.md): operators gather arrays, call the bpy-free core
and turn its results into Blender data (:mod:`.rigging`).
"""
import bpy

from . import operators, props, ui

CLASSES = props.CLASSES + operators.CLASSES + ui.CLASSES


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    props.register()
    bpy.types.Scene.skelex_legend = bpy.props.CollectionProperty(type=props.SkelexLegendItem)
    bpy.types.TOPBAR_MT_file_import.append(operators.menu_import)


def unregister():
    bpy.types.TOPBAR_MT_file_import.remove(operators.menu_import)
    del bpy.types.Scene.skelex_legend
    props.unregister()
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
