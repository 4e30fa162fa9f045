"""Access to the ground-truth development bodies (``../shared/bodies``) for tests."""
import json
import os

import numpy as np
import pytest

from conftest import BODIES
from core.evaluation import UNIT_M  # noqa: F401  (metres per unit of a ground-truth file)


def body_path(body_id):
    man = manifest()
    for b in man["bodies"]:
        if b["id"] == body_id:
            return os.path.join(BODIES, b["file"])
    raise KeyError(body_id)


def manifest():
    path = os.path.join(BODIES, "manifest.json")
    if not os.path.exists(path):
        pytest.skip(f"ground-truth bodies not found at {BODIES}")
    with open(path) as fh:
        return json.load(fh)


def load_body(body_id):
    """Return ``V (n,3), F (m,3), joints json dict, parts (n,) int8 or None``."""
    from core.mesh_io import load_mesh

    V, F = load_mesh(body_path(body_id))
    with open(os.path.join(BODIES, body_id + ".joints.json")) as fh:
        J = json.load(fh)
    p = os.path.join(BODIES, body_id + ".parts.npy")
    parts = np.load(p) if os.path.exists(p) else None
    return V, F, J, parts
