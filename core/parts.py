"""The body parts: their names and the one palette every view of them uses.

The annotation labels each vertex with an index into :data:`PART_NAMES`; the report
image, the part images of the scripts and the Blender layer's colour attribute and
legend all colour a part with :func:`part_colour`.
"""
import numpy as np

__all__ = ["PART_NAMES", "PART_COLOURS", "NO_PART_COLOUR", "part_colour", "part_colours"]

#: Part labels (paper section 4.1 label set, with sides), index = value in ``parts``.
PART_NAMES = ("trunk", "head", "neck", "l_arm", "r_arm", "l_hand", "r_hand",
              "l_leg", "r_leg", "l_foot", "r_foot")

#: Linear RGB in [0, 1] per part; left and right sides differ in hue.
PART_COLOURS = {
    "trunk": (0.80, 0.20, 0.20),
    "head": (0.95, 0.80, 0.20),
    "neck": (0.95, 0.50, 0.10),
    "l_arm": (0.20, 0.45, 0.90),
    "r_arm": (0.10, 0.75, 0.85),
    "l_hand": (0.55, 0.25, 0.85),
    "r_hand": (0.85, 0.30, 0.70),
    "l_leg": (0.20, 0.70, 0.25),
    "r_leg": (0.60, 0.85, 0.20),
    "l_foot": (0.35, 0.25, 0.15),
    "r_foot": (0.65, 0.50, 0.35),
}

#: Debris and vertices without a part.
NO_PART_COLOUR = (0.35, 0.35, 0.35)

#: Parts the palette does not know get these, in order.
EXTRA_COLOURS = ((0.90, 0.90, 0.90), (0.10, 0.10, 0.50), (0.50, 0.10, 0.10), (0.10, 0.50, 0.10))


def part_colour(name, index=0):
    """RGB of the part ``name``; ``index`` picks an extra colour for a part the palette
    does not know (e.g. palm, finger)."""
    return PART_COLOURS.get(name, EXTRA_COLOURS[index % len(EXTRA_COLOURS)])


def part_colours(parts, part_names):
    """Per-vertex RGB for part ids.

    Parameters
    ----------
    parts : (n,) int
        Index into ``part_names`` per vertex, -1 for no part.
    part_names : sequence of str

    Returns
    -------
    (n, 3) float
    """
    table = np.array([part_colour(n, i) for i, n in enumerate(part_names)] + [NO_PART_COLOUR], float)
    parts = np.asarray(parts)
    return table[np.where(parts >= 0, parts, len(part_names))]
