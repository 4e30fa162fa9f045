"""The body parts' colours in Blender (linear RGBA): the core's one palette
(:mod:`core.parts`) with an opaque alpha, for the colour attribute and the panel's legend."""
import numpy as np

from ._core import parts

#: Alpha of every part colour (opaque).
ALPHA = 1.0
#: Debris and vertices without a part.
NO_PART_RGBA = (*parts.NO_PART_COLOUR, ALPHA)


def part_rgba(name, index=0):
    """RGBA of the part ``name`` (``index`` picks an extra colour for a part the palette
    does not know, :func:`core.parts.part_colour`)."""
    return (*parts.part_colour(name, index), ALPHA)


def rgba_table(part_names):
    """``(p + 1, 4) float32``: the RGBA of each part, then :data:`NO_PART_RGBA` (row ``p``)."""
    return np.array([part_rgba(nm, i) for i, nm in enumerate(part_names)] + [NO_PART_RGBA], np.float32)
