"""Shared helpers of the command-line scripts (bpy-free).

Importing it puts the repository root on ``sys.path`` (for ``core``; never ``tests``).
"""
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

#: The ground-truth dev bodies: ``$SKELEX_BODIES`` as the tests read it, else ``../shared/bodies``.
DEFAULT_BODIES = os.environ.get("SKELEX_BODIES", os.path.join(os.path.dirname(ROOT), "shared", "bodies"))
SAMPLE = os.path.join(ROOT, "samples", "sample_body.ply")


def clean_body_ids(bodies=DEFAULT_BODIES, only=None):
    """Ids of the bodies of ``bodies/manifest.json`` that are not degraded scans (the
    clean dev bodies), in manifest order; ``only`` restricts them."""
    from core.evaluation import clean_body_ids as ids

    return ids(bodies, only)
