"""Test configuration: make the repository root importable as ``core``."""
import os
import sys

import pytest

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


@pytest.fixture
def file_order(monkeypatch):
    """Prepare meshes in their files' vertex and face order (``core.prepare.canonical_order``
    made the identity): the proxies of the earlier versions, on which some shapes showed
    the cases a test is about (a head with two tips, a foot with no terminal segment) that
    the canonical order of the same geometry does not happen to show."""
    import numpy as np

    from core import prepare

    def identity(V, F):
        n = len(V)
        return np.arange(n), np.arange(n), np.asarray(F, dtype=np.int64)

    monkeypatch.setattr(prepare, "canonical_order", identity)
