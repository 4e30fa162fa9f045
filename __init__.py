"""Skelex Blender extension entry point.

The repository root is the extension root.  This module must not import
``bpy`` at import time (pytest imports it while collecting), so the add-on
package is only imported inside :func:`register`.
"""


def register():
    from . import skelex_addon

    skelex_addon.register()


def unregister():
    from . import skelex_addon

    skelex_addon.unregister()
