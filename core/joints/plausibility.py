"""The final plausibility check of a standing body's joints."""
import numpy as np

from .params import PlausibilityParams


def implausible(joints, stature, p=None):
    """The final plausibility check of a standing body's joints (the paper's last
    step: symmetry and proportions, here as hard limits that no standing person
    breaks): the reasons the joints cannot be a standing body, empty if none.

    Parameters
    ----------
    joints : dict
        Joint name -> ``(3,)`` position in the canonical frame (metres, +Y up).
    stature : float
        Body height (metres).
    p : PlausibilityParams, optional

    Returns
    -------
    list of str
    """
    p = p or PlausibilityParams()
    P = {n: np.asarray(getattr(j, "position", j), dtype=np.float64) for n, j in joints.items()}
    out = []
    y = {n: float(q[1]) for n, q in P.items()}
    sho = max(y["l_shoulder"], y["r_shoulder"])
    if y["skull_tip"] < sho or y["skullbase"] < y["humanoid_root"]:
        out.append("the head is not above the shoulders")
    elif not (p.crown_above_shoulder[0] * stature <= y["skull_tip"] - sho <= p.crown_above_shoulder[1] * stature
              and y["skullbase"] - sho >= p.skullbase_above_shoulder * stature):
        out.append(f"the head and the shoulders are not where a person has them (crown "
                   f"{(y['skull_tip'] - sho) / stature:.2f}, skull base {(y['skullbase'] - sho) / stature:.2f} "
                   f"statures above the shoulders)")
    for s in "lr":
        if not (y[f"{s}_hip"] > y[f"{s}_knee"] > y[f"{s}_talocrural"]):
            out.append(f"the {s} leg's joints are not one above the other (hip, knee, ankle)")
        if y[f"{s}_shoulder"] < y[f"{s}_hip"]:
            out.append(f"the {s} shoulder is below the hip")

    def seg(a, b):
        return float(np.linalg.norm(P[a] - P[b]))

    for a, b, what in (("shoulder", "elbow", "upper arms"), ("elbow", "radiocarpal", "forearms"),
                       ("hip", "knee", "thighs"), ("knee", "talocrural", "shanks")):
        la, lb = seg(f"l_{a}", f"l_{b}"), seg(f"r_{a}", f"r_{b}")
        if min(la, lb) < p.min_segment * stature or max(la, lb) > p.max_lr_segment_ratio * min(la, lb):
            out.append(f"the {what} differ in length ({100 * la:.0f} / {100 * lb:.0f} cm)")
    return out
