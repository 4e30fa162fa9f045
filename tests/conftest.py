"""Test configuration: make the repository root importable as ``core``."""
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

BODIES = os.environ.get("SKELEX_BODIES", os.path.join(os.path.dirname(ROOT), "shared", "bodies"))

_EXIT = {"status": 0}


def pytest_sessionfinish(session, exitstatus):
    _EXIT["status"] = int(exitstatus)


def pytest_unconfigure(config):
    """Leave at once after a session that imported bpy.

    The bpy module's shutdown (atexit handlers and its memory leak checker) can
    hang for many minutes after the tests are done; the report is printed by
    now, so flush and exit with pytest's status.
    """
    if "bpy" in sys.modules:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_EXIT["status"])
