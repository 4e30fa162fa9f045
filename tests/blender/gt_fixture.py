"""Ground-truth stand-in for the core's analysis (tests only).

The add-on is exercised with the dev bodies' ground truth as well as with the real
extraction: ``<id>.joints.json`` (H-ANIM joints and sites) and ``<id>.parts.npy``
(part per vertex) become the rig's input, a :class:`core.rig.RigInput` (the skeleton,
part labels and body frame the rig reads; no proxy).
"""
import json
import os
from dataclasses import replace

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
    """The rig input (:class:`core.rig.RigInput`) of a dev body's ground truth.

    Parameters
    ----------
    body_id : str
        e.g. ``"dev01_m_avg_A"``.
    V : (n, 3) float, optional
        The vertices given to ``extract``: vertices beyond the ground truth's
        count (added debris) get part -1.
    transform : callable (k,3)->(k,3), optional
        Maps file coordinates to the coordinates the mesh was given in.
    """
    from core.prepare import BodyFrame
    from core.rig import RigInput
    from core.skeleton import from_ground_truth

    meta = json.load(open(os.path.join(bodies_dir, body_id + ".joints.json")))
    parts = np.load(os.path.join(bodies_dir, body_id + ".parts.npy")).astype(np.int64)
    sk = from_ground_truth(meta)
    if transform is not None:
        sk = sk.transformed(transform)
    # varied confidences so that the panel and reports have something to show
    sk = replace(sk, confidence=np.linspace(0.95, 0.6, len(sk.names)),
                 warnings=("ground-truth skeleton (test fixture)",) + tuple(sk.warnings))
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
    P = np.asarray(sk.positions, float)
    frame = BodyFrame(up=up, front=front, left=left, metres_per_unit=mpu, units=meta["units"],
                      origin=np.zeros(3), stature_m=float(np.ptp(P @ up)) * mpu)
    return RigInput(skeleton=sk, frame=frame, parts=parts, part_names=list(meta["parts"]["names"]),
                    warnings=["ground-truth test fixture"], timings_s={"total": 0.0})
