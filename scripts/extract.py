#!/usr/bin/env python
"""Extract the H-ANIM skeleton and body parts of a body scan (bpy-free).

    python scripts/extract.py MESH -o SKELETON.json [--labels LABELS.npy] [--report REPORT.png] [--force]

Exit codes: 0 success, 2 the input or the analysis failed (the message says why; joints that
fail the final plausibility check too, unless ``--force``).  The command line is
``core.cli.extract_main``; this file only puts the repository root on ``sys.path``.
"""
import sys

import _common  # noqa: F401  (puts the repo root on sys.path)

from core.cli import extract_main as main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
