"""Skelex core: bpy-free extraction of an H-ANIM control skeleton from a body scan.

The stages follow Dellas et al., "Knowledge-based extraction of control
skeletons for animation": ``prepare`` -> ``tailor`` -> ``plumber`` ->
``annotate`` -> ``joints`` -> ``skeleton`` (and ``weights`` for skinning).
Every stage works on plain arrays ``V (n,3) float`` and ``F (m,3) int``.
"""
from .errors import SkelexError

__all__ = ["SkelexError"]
