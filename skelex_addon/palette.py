"""The fixed colour palette of body parts (linear RGBA), shown as the panel's legend."""

PART_COLORS = {
    "trunk": (0.80, 0.20, 0.20, 1.0),
    "head": (0.95, 0.80, 0.20, 1.0),
    "neck": (0.95, 0.50, 0.10, 1.0),
    "l_arm": (0.20, 0.45, 0.90, 1.0),
    "r_arm": (0.10, 0.75, 0.85, 1.0),
    "l_hand": (0.55, 0.25, 0.85, 1.0),
    "r_hand": (0.85, 0.30, 0.70, 1.0),
    "l_leg": (0.20, 0.70, 0.25, 1.0),
    "r_leg": (0.60, 0.85, 0.20, 1.0),
    "l_foot": (0.35, 0.25, 0.15, 1.0),
    "r_foot": (0.65, 0.50, 0.35, 1.0),
}
#: Debris and vertices without a part.
NO_PART_COLOR = (0.35, 0.35, 0.35, 1.0)
#: Parts the palette does not know get these, in order.
EXTRA_COLORS = ((0.9, 0.9, 0.9, 1.0), (0.1, 0.1, 0.5, 1.0), (0.5, 0.1, 0.1, 1.0), (0.1, 0.5, 0.1, 1.0))


def color_of(name, index=0):
    """RGBA of the part ``name`` (``index`` picks an extra colour for unknown parts)."""
    return PART_COLORS.get(name, EXTRA_COLORS[index % len(EXTRA_COLORS)])
