"""The H-ANIM control skeleton built from the detected joints (paper section 4.2, Figure 3).

The paper's goal is a skeleton that "precisely reproduces the topology of the
H-ANIM skeleton" (section 4): this module fixes that topology (H-Anim 2.0,
ISO/IEC 19774-1:2019, LOA-1 plus the spine and clavicle joints the method
detects; NOTES.md section 4), fills it from a :class:`core.joints.JointSet`,
and gives the names used by other tools (H-Anim 1.1, Mixamo, Unreal, Rigify)
for retargeting.

All positions of a :class:`Skeleton` are in one frame: the canonical frame
(metres, +Y up, facing +Z, left +X) when built by :func:`build_skeleton`,
input coordinates after :meth:`Skeleton.transformed`.
"""
from dataclasses import dataclass, field

import numpy as np

from .errors import SkelexError

#: (name, parent, kind) in topological order (every parent precedes its children).
HIERARCHY = (
    ("humanoid_root", None, "joint"),
    ("sacroiliac", "humanoid_root", "joint"),
    ("l_hip", "sacroiliac", "joint"),
    ("l_knee", "l_hip", "joint"),
    ("l_talocrural", "l_knee", "joint"),
    ("l_metatarsophalangeal", "l_talocrural", "joint"),
    ("l_forefoot_tip", "l_metatarsophalangeal", "site"),
    ("r_hip", "sacroiliac", "joint"),
    ("r_knee", "r_hip", "joint"),
    ("r_talocrural", "r_knee", "joint"),
    ("r_metatarsophalangeal", "r_talocrural", "joint"),
    ("r_forefoot_tip", "r_metatarsophalangeal", "site"),
    ("vl5", "humanoid_root", "joint"),
    ("vl1", "vl5", "joint"),
    ("vt10", "vl1", "joint"),
    ("vt1", "vt10", "joint"),
    ("vc4", "vt1", "joint"),
    ("skullbase", "vc4", "joint"),
    ("skull_tip", "skullbase", "site"),
    ("l_sternoclavicular", "vt1", "joint"),
    ("l_shoulder", "l_sternoclavicular", "joint"),
    ("l_elbow", "l_shoulder", "joint"),
    ("l_radiocarpal", "l_elbow", "joint"),
    ("l_hand_tip", "l_radiocarpal", "site"),
    ("r_sternoclavicular", "vt1", "joint"),
    ("r_shoulder", "r_sternoclavicular", "joint"),
    ("r_elbow", "r_shoulder", "joint"),
    ("r_radiocarpal", "r_elbow", "joint"),
    ("r_hand_tip", "r_radiocarpal", "site"),
)
JOINT_NAMES = tuple(h[0] for h in HIERARCHY)
PARENT = {h[0]: h[1] for h in HIERARCHY}
KIND = {h[0]: h[2] for h in HIERARCHY}

#: Fraction of the ankle -> forefoot-tip segment at which the ball of the foot
#: (metatarsophalangeal joint) lies when it has to be derived: the metatarsal
#: heads sit at about 70-75% of the foot length from the heel, i.e. about 0.7 of
#: the ankle-to-toe-tip distance (reconstructed; used only for ground-truth files
#: that do not carry the joint).
BALL_OF_FOOT_FRACTION = 0.7
#: Share (0-1) of the least confidence of the detected joints a derived joint gets (it was
#: not measured, only placed from its neighbours).
DERIVED_CONFIDENCE = 0.5


def _presets():
    """Name of every H-Anim 2.0 joint in each preset (NOTES.md section 4 table).

    Where the table is silent the names are invented in the preset's own style
    (marked below), so that every joint has a unique name in every preset.
    """
    hanim2 = {n: n for n in JOINT_NAMES}
    return {"hanim2": hanim2, "hanim1": _hanim1(), "mixamo": _mixamo(), "unreal": _unreal(), "rigify": _rigify()}


def _hanim1():
    """H-Anim 1.1 names of the H-Anim 2.0 joints."""
    hanim1 = {n: n for n in JOINT_NAMES}
    hanim1.update({"humanoid_root": "HumanoidRoot"})
    for s in "lr":
        hanim1[f"{s}_talocrural"] = f"{s}_ankle"
        hanim1[f"{s}_radiocarpal"] = f"{s}_wrist"
        hanim1[f"{s}_metatarsophalangeal"] = f"{s}_midtarsal"
    return hanim1


#: Names of the sided joints in the Mixamo, Unreal (UE5 mannequin) and Rigify presets:
#: templates with ``{S}`` for the preset's side token (:data:`_SIDE_TOKENS`).
_SIDED = {  # H-Anim 2.0 joint without side: (mixamo, unreal, rigify)
    "sternoclavicular": ("mixamorig:{S}Shoulder", "clavicle_{S}", "shoulder.{S}"),
    "shoulder": ("mixamorig:{S}Arm", "upperarm_{S}", "upper_arm.{S}"),
    "elbow": ("mixamorig:{S}ForeArm", "lowerarm_{S}", "forearm.{S}"),
    "radiocarpal": ("mixamorig:{S}Hand", "hand_{S}", "hand.{S}"),
    # invented in all three (no finger bones here)
    "hand_tip": ("mixamorig:{S}HandMiddle_End", "hand_end_{S}", "hand_end.{S}"),
    "hip": ("mixamorig:{S}UpLeg", "thigh_{S}", "thigh.{S}"),
    "knee": ("mixamorig:{S}Leg", "calf_{S}", "shin.{S}"),
    "talocrural": ("mixamorig:{S}Foot", "foot_{S}", "foot.{S}"),
    "metatarsophalangeal": ("mixamorig:{S}ToeBase", "ball_{S}", "toe.{S}"),
    "forefoot_tip": ("mixamorig:{S}Toe_End", "ball_end_{S}", "toe_end.{S}"),  # invented: unreal, rigify
}
_SIDE_TOKENS = {"mixamo": ("Left", "Right"), "unreal": ("l", "r"), "rigify": ("L", "R")}
_SIDED_COLUMN = {"mixamo": 0, "unreal": 1, "rigify": 2}


def _with_sides(preset, central):
    """``central`` (the joints without side) followed by the sided joints of ``preset``."""
    names = dict(central)
    col = _SIDED_COLUMN[preset]
    for s, token in zip("lr", _SIDE_TOKENS[preset]):
        names.update({f"{s}_{joint}": templates[col].format(S=token) for joint, templates in _SIDED.items()})
    return names


def _mixamo():
    """Mixamo names of the H-Anim 2.0 joints."""
    return _with_sides("mixamo", {
        "humanoid_root": "mixamorig:Hips",
        "sacroiliac": "mixamorig:Pelvis",          # invented (Mixamo merges it into Hips)
        "vl5": "mixamorig:Spine",
        "vl1": "mixamorig:Spine1",
        "vt10": "mixamorig:Spine2",
        "vt1": "mixamorig:Spine3",                # invented (Mixamo's Neck starts here)
        "vc4": "mixamorig:Neck",
        "skullbase": "mixamorig:Head",
        "skull_tip": "mixamorig:HeadTop_End",
    })


def _unreal():
    """Unreal (UE5 mannequin) names of the H-Anim 2.0 joints."""
    return _with_sides("unreal", {
        "humanoid_root": "pelvis",
        "sacroiliac": "sacrum",                   # invented
        "vl5": "spine_01",
        "vl1": "spine_02",
        "vt10": "spine_03",
        "vt1": "spine_04",                        # invented (UE5 mannequin style)
        "vc4": "neck_01",
        "skullbase": "head",
        "skull_tip": "head_end",                  # invented
    })


def _rigify():
    """Rigify names of the H-Anim 2.0 joints."""
    return _with_sides("rigify", {
        "humanoid_root": "spine",
        "sacroiliac": "pelvis",                   # invented (Rigify has pelvis.L/.R)
        "vl5": "spine.001",
        "vl1": "spine.002",
        "vt10": "spine.002.001",                  # invented (between the table's .002 and .003)
        "vt1": "spine.003",
        "vc4": "spine.004",
        "skullbase": "spine.006",
        "skull_tip": "spine.006_end",             # invented
    })


PRESETS = _presets()


def bone_name_map(preset="hanim2"):
    """Names of the skeleton's joints in a naming convention.

    Parameters
    ----------
    preset : {'hanim2', 'hanim1', 'mixamo', 'unreal', 'rigify'}
        'hanim2' (default) is ISO/IEC 19774-1:2019; 'hanim1' the H-Anim 1.1 names
        (HumanoidRoot, l_ankle, l_wrist, l_midtarsal); the others the common
        retargeting conventions of NOTES.md section 4.

    Returns
    -------
    dict of str to str
        H-Anim 2.0 name -> name in the preset, for every joint and site of
        :data:`JOINT_NAMES` (the names are unique within a preset).

    Raises
    ------
    SkelexError
        Unknown preset.
    """
    try:
        return dict(PRESETS[preset])
    except (KeyError, TypeError):
        raise SkelexError(
            f"unknown bone-name preset {preset!r}; use one of {', '.join(sorted(PRESETS))}."
        ) from None


@dataclass(frozen=True)
class Skeleton:
    """An H-ANIM control skeleton.

    Attributes
    ----------
    names : tuple of str
        H-Anim 2.0 joint and site names, parents before children.
    parents : tuple of (str or None)
        Parent name of each joint; None for ``humanoid_root``.
    positions : (k, 3) float
        Joint centres (sites: surface points).
    kinds : tuple of str
        'joint' or 'site' per entry.
    confidence : (k,) float
        0..1 per joint (1 for ground truth).
    corrections : tuple of tuple of str
        Integrity corrections applied to each joint (empty when none).
    warnings : tuple of str
    """

    names: tuple
    parents: tuple
    positions: np.ndarray
    kinds: tuple
    confidence: np.ndarray
    corrections: tuple = ()
    warnings: tuple = field(default_factory=tuple)

    def __post_init__(self):
        k = len(self.names)
        P = np.asarray(self.positions, dtype=np.float64)
        if P.shape != (k, 3):
            raise SkelexError(f"skeleton: positions must be ({k}, 3), got {P.shape}.")
        object.__setattr__(self, "positions", P)
        C = np.asarray(self.confidence, dtype=np.float64).reshape(-1)
        if C.shape != (k,):
            raise SkelexError(f"skeleton: confidence must have {k} entries, got {C.shape}.")
        object.__setattr__(self, "confidence", C)
        if not self.corrections:
            object.__setattr__(self, "corrections", tuple(() for _ in range(k)))
        if len(self.parents) != k or len(self.kinds) != k or len(self.corrections) != k:
            raise SkelexError("skeleton: names, parents, kinds and corrections must have one entry per joint.")
        seen = set()
        for n, p in zip(self.names, self.parents):
            if p is not None and p not in seen:
                raise SkelexError(f"skeleton: the parent {p!r} of {n!r} must come before it.")
            seen.add(n)

    def __getitem__(self, name):
        """Position ``(3,)`` of the joint ``name``."""
        return self.positions[self.index(name)]

    def index(self, name):
        try:
            return self.names.index(name)
        except ValueError:
            raise SkelexError(f"skeleton: no joint named {name!r}.") from None

    def children(self, name):
        """Names of the joints whose parent is ``name``."""
        return tuple(n for n, p in zip(self.names, self.parents) if p == name)

    def renamed(self, preset="hanim2"):
        """The names of this skeleton in ``preset`` (see :func:`bone_name_map`), same order."""
        m = bone_name_map(preset)
        return tuple(m.get(n, n) for n in self.names)

    def transformed(self, fn):
        """The same skeleton with positions mapped by ``fn``.

        Parameters
        ----------
        fn : callable
            Maps ``(k, 3)`` points to ``(k, 3)`` points (e.g. ``BodyFrame.to_input``).

        Returns
        -------
        Skeleton
        """
        P = np.asarray(fn(self.positions.copy()), dtype=np.float64)
        if P.shape != self.positions.shape:
            raise SkelexError(f"skeleton: the transform returned shape {P.shape}, expected {self.positions.shape}.")
        return Skeleton(names=self.names, parents=self.parents, positions=P, kinds=self.kinds,
                        confidence=self.confidence.copy(), corrections=self.corrections,
                        warnings=self.warnings)

    def to_json(self):
        """``{name: {"position": [x, y, z], "parent": name|None, "kind": ..., "confidence": c}}``.

        Corrections, when any, are listed under ``"corrections"`` of the joint.
        """
        out = {}
        for i, n in enumerate(self.names):
            d = {"position": [float(x) for x in self.positions[i]], "parent": self.parents[i],
                 "kind": self.kinds[i], "confidence": round(float(self.confidence[i]), 4)}
            if self.corrections[i]:
                d["corrections"] = list(self.corrections[i])
            out[n] = d
        return out

    @classmethod
    def from_json(cls, d, warnings=()):
        """Inverse of :meth:`to_json` (entries are re-ordered parents first).

        Raises
        ------
        SkelexError
            A joint without a position, or a parent that is not in the document.
        """
        if not isinstance(d, dict) or not d:
            raise SkelexError("skeleton JSON: expected a non-empty object of joints.")
        names = list(d)
        for n in names:
            if "position" not in d[n] or len(d[n]["position"]) != 3:
                raise SkelexError(f"skeleton JSON: joint {n!r} has no [x, y, z] position.")
            p = d[n].get("parent")
            if p is not None and p not in d:
                raise SkelexError(f"skeleton JSON: the parent {p!r} of {n!r} is not in the document.")
        order, placed = [], set()
        while len(order) < len(names):
            progressed = False
            for n in names:
                p = d[n].get("parent")
                if n not in placed and (p is None or p in placed):
                    order.append(n)
                    placed.add(n)
                    progressed = True
            if not progressed:
                raise SkelexError("skeleton JSON: the parent links contain a cycle.")
        return cls(names=tuple(order), parents=tuple(d[n].get("parent") for n in order),
                   positions=np.array([d[n]["position"] for n in order], dtype=np.float64),
                   kinds=tuple(d[n].get("kind", KIND.get(n, "joint")) for n in order),
                   confidence=np.array([float(d[n].get("confidence", 1.0)) for n in order]),
                   corrections=tuple(tuple(d[n].get("corrections", ())) for n in order),
                   warnings=tuple(warnings))


def _derive_missing(pos, warnings):
    """Joints that follow from others by a convention (in place on ``pos``)."""
    def have(*names):
        return all(n in pos for n in names)

    if "humanoid_root" not in pos and have("l_hip", "r_hip"):
        # the ground-truth convention: the midpoint of the two hip centres
        pos["humanoid_root"] = 0.5 * (pos["l_hip"] + pos["r_hip"])
        warnings.append("humanoid_root derived as the midpoint of the hips.")
    for s in "lr":
        a, t, m = f"{s}_talocrural", f"{s}_forefoot_tip", f"{s}_metatarsophalangeal"
        if m not in pos and have(a, t):
            pos[m] = pos[a] + BALL_OF_FOOT_FRACTION * (pos[t] - pos[a])
            warnings.append(f"{m} derived on the ankle-to-toe-tip line (ball of the foot).")
    if "sacroiliac" not in pos and have("humanoid_root", "vl5"):
        pos["sacroiliac"] = 0.5 * (pos["humanoid_root"] + pos["vl5"])
        warnings.append("sacroiliac derived between humanoid_root and vl5.")


def _assemble(pos, conf, corr, warnings, source):
    missing = [n for n in JOINT_NAMES if n not in pos]
    if missing:
        raise SkelexError(
            f"{source}: the skeleton cannot be built, these joints were not found: {', '.join(missing)}."
        )
    return Skeleton(names=JOINT_NAMES, parents=tuple(PARENT[n] for n in JOINT_NAMES),
                    positions=np.array([pos[n] for n in JOINT_NAMES], dtype=np.float64),
                    kinds=tuple(KIND[n] for n in JOINT_NAMES),
                    confidence=np.array([conf.get(n, 1.0) for n in JOINT_NAMES]),
                    corrections=tuple(tuple(corr.get(n, ())) for n in JOINT_NAMES),
                    warnings=tuple(warnings))


def build_skeleton(jointset):
    """The H-ANIM skeleton of a :class:`core.joints.JointSet` (paper section 4.2, last step).

    Joints are linked in the H-Anim 2.0 hierarchy (:data:`HIERARCHY`); joints the
    detector did not return but which follow from others by convention
    (``humanoid_root`` = midpoint of the hips, the ball of the foot on the
    ankle-toe line) are derived with a warning.

    Parameters
    ----------
    jointset : core.joints.JointSet

    Returns
    -------
    Skeleton
        Positions in the jointset's frame (canonical metres).

    Raises
    ------
    SkelexError
        A joint of the hierarchy is missing and cannot be derived.
    """
    joints = getattr(jointset, "joints", None)
    if not isinstance(joints, dict):
        raise SkelexError("build_skeleton: expected a JointSet with a 'joints' dict.")
    pos = {n: np.asarray(j.position, dtype=np.float64).reshape(3) for n, j in joints.items()}
    conf = {n: float(j.confidence) for n, j in joints.items()}
    corr = {n: tuple(j.corrections) for n, j in joints.items()}
    warnings = list(getattr(jointset, "warnings", ()))
    before = set(pos)
    _derive_missing(pos, warnings)
    for n in set(pos) - before:
        conf[n] = DERIVED_CONFIDENCE * min(conf.get(p, 1.0) for p in pos if p in before) if before else 0.0
    return _assemble(pos, conf, corr, warnings, "build_skeleton")


def from_ground_truth(doc):
    """A :class:`Skeleton` from a dev body's ``<id>.joints.json`` document.

    The positions stay in the file's frame and units.  The ground truth has no
    ball-of-foot joint: ``l/r_metatarsophalangeal`` is placed on the segment
    from the ankle to the forefoot tip at :data:`BALL_OF_FOOT_FRACTION`.

    Parameters
    ----------
    doc : dict
        The parsed joints file (``{"joints": {name: [x, y, z]}, ...}``) or just
        its ``joints`` mapping.

    Returns
    -------
    Skeleton
        Confidence 1 everywhere; derived joints are listed in ``warnings``.
    """
    joints = doc.get("joints", doc) if isinstance(doc, dict) else None
    if not isinstance(joints, dict):
        raise SkelexError("from_ground_truth: expected the joints JSON document (a dict).")
    pos = {}
    for n, p in joints.items():
        if n in PARENT:
            p = np.asarray(p, dtype=np.float64).reshape(-1)
            if p.shape != (3,):
                raise SkelexError(f"from_ground_truth: joint {n!r} is not an [x, y, z] point.")
            pos[n] = p
    warnings = []
    _derive_missing(pos, warnings)
    return _assemble(pos, {}, {}, warnings, "from_ground_truth")


def rename_json(joints_json, preset="hanim2"):
    """The ``joints`` dict of :meth:`Skeleton.to_json` with names in another convention.

    Parameters
    ----------
    joints_json : dict of str to dict
        H-Anim 2.0 name -> ``{"position", "parent", ...}`` (as from :meth:`Skeleton.to_json`).
    preset : str
        A preset of :func:`bone_name_map`.

    Returns
    -------
    dict of str to dict
        The same entries (copied) keyed by the preset's names, with ``"parent"``
        mapped the same way; names the preset does not know are kept as they are.

    Raises
    ------
    SkelexError
        Unknown preset, or not a joints dict.
    """
    if not isinstance(joints_json, dict):
        raise SkelexError("rename_json: expected the 'joints' dict of a skeleton document.")
    names = bone_name_map(preset)
    out = {}
    for n, d in joints_json.items():
        e = dict(d) if isinstance(d, dict) else {"position": d}
        if e.get("parent") is not None:
            e["parent"] = names.get(e["parent"], e["parent"])
        out[names.get(n, n)] = e
    return out
