"""Programmatic scan defects for robustness tests: those of :mod:`core.evaluation`.

Each function takes ``V (n,3), F (m,3)`` in metres and returns a new ``(V, F)``; the
first ``n`` vertices keep their index, so ground-truth parts still apply to them.
"""
from core.evaluation import (add_debris, add_floor, duplicate_vertices, flip_faces,  # noqa: F401
                             normal_noise, punch_holes, scan_like)
