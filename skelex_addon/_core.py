"""Access to the bpy-free core, both inside the installed extension and in tests.

Inside the extension the add-on is ``<extension>.skelex_addon`` and the core is
its sibling ``<extension>.core``; in the repository (tests, scripts) the repo
root is on ``sys.path`` and the core is the top-level package ``core``.
"""
try:
    from .. import core  # noqa: F401  (installed extension)
except (ImportError, ValueError):
    import core  # noqa: F401  (repository checkout: tests and scripts)

from importlib import import_module


def module(name):
    """The core submodule ``name`` (e.g. ``"pipeline"``), imported on first use."""
    return import_module(core.__name__ + "." + name)


SkelexError = core.SkelexError
