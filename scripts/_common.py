"""Shared helpers of the command-line scripts (bpy-free)."""
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

DEFAULT_BODIES = os.path.join(os.path.dirname(ROOT), "shared", "bodies")
SAMPLE = os.path.join(ROOT, "samples", "sample_body.ply")
UNIT_M = {"m": 1.0, "cm": 0.01, "mm": 0.001}


def clean_body_ids(bodies=DEFAULT_BODIES, only=None):
    """Ids of the bodies of ``bodies/manifest.json`` that are not degraded scans (the
    clean dev bodies), in manifest order; ``only`` restricts them."""
    import json

    man = json.load(open(os.path.join(bodies, "manifest.json")))
    return [b["id"] for b in man["bodies"] if not b["degradations"] and (not only or b["id"] in only)]
