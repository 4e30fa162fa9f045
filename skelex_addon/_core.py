"""The bpy-free core, imported explicitly both inside the installed extension and in tests.

Inside the extension the add-on is ``<extension>.skelex_addon`` and the core is its
sibling ``<extension>.core``; in the repository (tests, scripts) the repo root is on
``sys.path`` and the core is the top-level package ``core``.

The modules imported here load no numba kernel.  The ones that do (``pipeline`` and
``prepare`` import the stage modules) come from :func:`analysis_modules`, on first use:
the kernel cache must be configured first (:func:`skelex_addon.warmup.configure`, which
the add-on's ``__init__`` calls before anything else).
"""
try:
    from .. import core
except (ImportError, ValueError):  # a repository checkout: tests and scripts
    IN_EXTENSION = False
    import core
    from core import child, errors, kernels, mesh_io, parts, report, rig, safe_io, skeleton
else:  # the installed extension
    IN_EXTENSION = True
    from ..core import child, errors, kernels, mesh_io, parts, report, rig, safe_io, skeleton

SkelexError = errors.SkelexError

__all__ = ["core", "child", "errors", "kernels", "mesh_io", "parts", "report", "rig", "safe_io", "skeleton",
           "SkelexError",
           "IN_EXTENSION", "analysis_modules"]


def analysis_modules():
    """``(pipeline, prepare, tailor)``: the core's analysis modules (they import the
    numba stage modules), imported on first use."""
    if IN_EXTENSION:
        from ..core import pipeline, prepare, tailor
    else:
        from core import pipeline, prepare, tailor
    return pipeline, prepare, tailor
