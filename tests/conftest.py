"""Test configuration: make the repository root importable as ``core``."""
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

BODIES = os.environ.get("SKELEX_BODIES", os.path.join(os.path.dirname(ROOT), "shared", "bodies"))
