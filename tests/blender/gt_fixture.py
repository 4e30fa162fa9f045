"""Ground-truth stand-in for ``core.pipeline.extract`` results (tests only).

Until the joints/skeleton stages land, the add-on is exercised with the dev
bodies' ground truth: ``<id>.joints.json`` (H-ANIM joints and sites) and
``<id>.parts.npy`` (part per vertex).  The objects built here expose exactly
the result fields the add-on reads: ``.skeleton`` (names, parents, positions,
kinds, confidence, warnings, to_json), ``.parts``, ``.part_names``,
``.warnings``, ``.timings_s``, ``.missing`` and ``.prepared.frame``.
"""
import json
import os
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

#: H-ANIM 2.0 parent of each joint (NOTES.md section 4), the hierarchy the rig uses.
HANIM_PARENT = {
    "humanoid_root": None,
    "sacroiliac": "humanoid_root",
    "vl5": "humanoid_root", "vl1": "vl5", "vt10": "vl1", "vt1": "vt10", "vc4": "vt1",
    "skullbase": "vc4", "skull_tip": "skullbase",
}
for _s in "lr":
    HANIM_PARENT.update({
        f"{_s}_hip": "sacroiliac", f"{_s}_knee": f"{_s}_hip", f"{_s}_talocrural": f"{_s}_knee",
        f"{_s}_metatarsophalangeal": f"{_s}_talocrural", f"{_s}_forefoot_tip": f"{_s}_metatarsophalangeal",
        f"{_s}_sternoclavicular": "vt1", f"{_s}_shoulder": f"{_s}_sternoclavicular",
        f"{_s}_elbow": f"{_s}_shoulder", f"{_s}_radiocarpal": f"{_s}_elbow", f"{_s}_hand_tip": f"{_s}_radiocarpal",
    })


@dataclass
class GTSkeleton:
    names: tuple
    parents: tuple
    positions: np.ndarray
    kinds: tuple
    confidence: np.ndarray
    warnings: list = field(default_factory=list)

    def to_json(self):
        return {n: {"position": [float(x) for x in p], "parent": (None if q is None else self.names[q]),
                    "kind": k, "confidence": float(c)}
                for n, p, q, k, c in zip(self.names, self.positions, self.parents, self.kinds, self.confidence)}


def expected_parents(names):
    """H-ANIM parent name of each present joint (missing joints skipped)."""
    present = set(names)
    out = {}
    for n in names:
        p = HANIM_PARENT[n]
        while p is not None and p not in present:
            p = HANIM_PARENT[p]
        out[n] = p
    return out


def gt_result(body_id, bodies_dir, V=None, transform=None):
    """A result object built from a dev body's ground truth.

    Parameters
    ----------
    body_id : str
        e.g. ``"dev01_m_avg_A"``.
    V : (n, 3) float, optional
        The vertices as given to ``extract`` (for extra debris vertices, whose
        parts are -1); default: the ground-truth vertex count.
    transform : callable (k,3)->(k,3), optional
        Maps file coordinates to the coordinates the mesh was given in.
    """
    meta = json.load(open(os.path.join(bodies_dir, body_id + ".joints.json")))
    parts = np.load(os.path.join(bodies_dir, body_id + ".parts.npy")).astype(np.int64)
    joints = meta["joints"]
    names = [n for n in HANIM_PARENT if n in joints]
    par = expected_parents(names)
    parents = tuple(None if par[n] is None else names.index(par[n]) for n in names)
    P = np.array([joints[n] for n in names], float)
    if transform is not None:
        P = transform(P)
    kinds = tuple("site" if n in meta["sites"] else "joint" for n in names)
    conf = np.linspace(0.95, 0.6, len(names))
    if V is not None and len(V) > len(parts):
        parts = np.concatenate([parts, -np.ones(len(V) - len(parts), np.int64)])
    up = np.array([0, 1.0, 0]) if meta["up"] == "+Y" else np.array([0, 0, 1.0])
    front = np.array(meta["front"], float)
    left = np.array(meta["left"], float)
    if transform is not None:
        o = transform(np.zeros((1, 3)))[0]
        up, front, left = (transform(v[None])[0] - o for v in (up, front, left))
        up, front, left = (v / np.linalg.norm(v) for v in (up, front, left))
    mpu = {"m": 1.0, "cm": 0.01, "mm": 0.001}[meta["units"]]
    frame = SimpleNamespace(up=up, front=front, left=left, metres_per_unit=mpu, units=meta["units"])
    skel = GTSkeleton(tuple(names), parents, P, kinds, conf, ["ground-truth skeleton (test fixture)"])
    return SimpleNamespace(skeleton=skel, parts=parts, part_names=list(meta["parts"]["names"]),
                           warnings=["ground-truth test fixture"], timings_s={"total": 0.0}, missing=[],
                           prepared=SimpleNamespace(frame=frame))
