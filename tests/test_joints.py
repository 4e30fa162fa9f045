"""Tests of core.joints on ground-truth bodies (paper section 4.2).

The joints stage reads an ``Annotation``; :func:`standin_annotation` builds one from
the ground-truth part labels (transferred to the analysis proxy) with a simple
tube axis per part, so the joint method is tested on its own.
"""
import json
import os
from dataclasses import dataclass, field

import numpy as np
import pytest
from scipy.spatial import cKDTree

from conftest import BODIES

PART_NAMES = ("trunk", "head", "neck", "l_arm", "r_arm", "l_hand", "r_hand",
              "l_leg", "r_leg", "l_foot", "r_foot")
LIMB_JOINTS = ("l_hip", "r_hip", "l_knee", "r_knee", "l_talocrural", "r_talocrural",
               "l_shoulder", "r_shoulder", "l_elbow", "r_elbow", "l_radiocarpal", "r_radiocarpal")


@dataclass(frozen=True)
class StandinAnnotation:
    """The fields of core.annotate.Annotation that the joints stage reads."""

    parts: np.ndarray
    part_names: tuple
    axes: dict
    sections: dict
    warnings: tuple = field(default_factory=tuple)


def _slice_axis(P, start_hint, n_slices=24):
    """Ordered centroid polyline of slices of ``P`` along its principal direction,
    starting at the end nearer ``start_hint``; and the slice perimeters (approx.)."""
    c = P.mean(0)
    _, _, vt = np.linalg.svd(P - c, full_matrices=False)
    u = vt[0]
    if (start_hint - c) @ u > 0:
        u = -u
    t = (P - c) @ u
    edges = np.linspace(t.min(), t.max(), n_slices + 1)
    A, S = [], []
    for i in range(n_slices):
        m = (t >= edges[i]) & (t <= edges[i + 1])
        if m.sum() < 3:
            continue
        q = P[m].mean(0)
        A.append(q)
        r = np.linalg.norm((P[m] - q) - np.outer((P[m] - q) @ u, u), axis=1)
        S.append(2 * np.pi * float(np.mean(r)))
    return np.array(A), np.array(S)


def standin_annotation(pV, parts):
    """A stand-in Annotation from ground-truth parts on the analysis mesh (test helper)."""
    parts = np.asarray(parts)
    trunk = pV[parts == 0]
    tc = trunk.mean(0)
    axes, sections = {}, {}
    for i, name in enumerate(PART_NAMES):
        P = pV[parts == i]
        if name == "trunk" or len(P) < 10:
            continue
        if name in ("neck", "l_arm", "r_arm", "l_leg", "r_leg"):
            # start: the end nearest the trunk
            d, _ = cKDTree(trunk).query(P)
            hint = P[d <= np.percentile(d, 5)].mean(0)
        else:
            hint = tc
        A, S = _slice_axis(P, hint)
        axes[name] = A
        sections[name] = S
    return StandinAnnotation(parts=parts.astype(np.int8), part_names=PART_NAMES, axes=axes, sections=sections)


def prepared_body(body_id):
    """(pV, pF, tailor result, stand-in annotation, ground truth canonical dict)."""
    from core.mesh_io import load_mesh
    from core.prepare import prepare
    from core.tailor import tailor

    mesh = [f for f in os.listdir(BODIES) if f.startswith(body_id + ".") and f.endswith((".ply", ".obj"))]
    V, F = load_mesh(os.path.join(BODIES, mesh[0]))
    prep = prepare(V, F)
    with open(os.path.join(BODIES, body_id + ".joints.json")) as fh:
        J = json.load(fh)
    names = list(J["joints"])
    gt = dict(zip(names, prep.frame.to_canonical(np.array([J["joints"][n] for n in names]))))
    parts = np.load(os.path.join(BODIES, body_id + ".parts.npy"))
    _, nn = cKDTree(prep.V).query(prep.proxy_V)
    ann = standin_annotation(prep.proxy_V, parts[nn])
    tr = tailor(prep.proxy_V, prep.proxy_F)
    return prep.proxy_V, prep.proxy_F, tr, ann, gt
