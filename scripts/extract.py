#!/usr/bin/env python
"""Extract the H-ANIM skeleton and body parts of a body scan (bpy-free).

    python scripts/extract.py MESH -o SKELETON.json [--labels LABELS.npy] [--report REPORT.png] [--force]

Exit codes: 0 success, 2 the input or the analysis failed (the message says why; joints that
fail the final plausibility check too, unless ``--force``).
"""
import argparse
import os
import sys
import time

import _common  # noqa: F401  (puts the repo root on sys.path)

from core.errors import SkelexError


class _OneLineParser(argparse.ArgumentParser):
    """Usage errors are one line, ``skelex: error: ...``, exit 2 (as every other user error)."""

    def error(self, message):
        self.exit(2, f"skelex: error: {message} (see --help)\n")


def main(argv=None):
    ap = _OneLineParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("mesh", help="OBJ, PLY, STL, OFF, glTF or GLB file of a standing body")
    ap.add_argument("-o", "--output", required=True, help="skeleton JSON to write")
    ap.add_argument("--labels", help="write one part id per input vertex (.npy, int16)")
    ap.add_argument("--report", help="write a report image (.png)")
    ap.add_argument("--names", choices=["hanim2", "hanim1"], default="hanim2", help="joint naming")
    ap.add_argument("-q", "--quiet", action="store_true")
    ap.add_argument("--force", action="store_true", help="write the best attempt when the joints fail the final "
                    "plausibility check (marked \"plausible\": false) instead of refusing the mesh")
    args = ap.parse_args(argv)
    try:
        from core import mesh_io, safe_io

        # outputs first, before any work: never an input, a device or another output of the run
        safe_io.check_outputs({"-o": args.output, "--labels": args.labels, "--report": args.report},
                              safe_io.scan_inputs(args.mesh))
        t = time.perf_counter()
        V, F = mesh_io.load_mesh(args.mesh)
        from core import pipeline  # after the reader's checks: a refused file costs no numba import
        t_load = time.perf_counter() - t
        def progress(frac, text):  # only the one-off compilation is worth a line here
            if not args.quiet and text.endswith(pipeline.FIRST_USE_NOTE):
                print(f"skelex: {text}", file=sys.stderr, flush=True)

        result = pipeline.extract(V, F, progress=progress, allow_implausible=args.force)
        result.timings_s["load"] = t_load
        pipeline.require_complete(result)
        doc = result.to_json()
        if args.names == "hanim1":
            from core import skeleton as sk

            doc["joints"] = sk.rename_json(doc["joints"], "hanim1")
        if args.labels:
            import numpy as np

            mesh_io.write_npy(args.labels, result.parts.astype(np.int16))
        if args.report:
            from core import report

            report.write_report(args.report, result)
        mesh_io.write_json(args.output, doc)
    except SkelexError as exc:
        force = " (--force writes the best attempt, \"plausible\": false)" if getattr(exc, "implausible", 0) else ""
        print(f"skelex: error: {exc}{force}", file=sys.stderr)
        return 2
    except MemoryError:
        print("skelex: error: out of memory; decimate the scan (for example to 500K vertices) and retry.",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("skelex: interrupted; nothing written.", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug, not the user's: one line (SKELEX_DEBUG=1 shows the traceback)
        if os.environ.get("SKELEX_DEBUG"):
            raise
        print(f"skelex: error: unexpected failure ({type(exc).__name__}: {' '.join(str(exc).split())[:200]}); "
              "please report it with the scan.", file=sys.stderr)
        return 1
    if not doc["plausible"]:
        print(f"skelex: warning: {args.output} holds a best attempt that is no plausible standing human "
              "(\"plausible\": false)", file=sys.stderr)
    if not args.quiet:
        n = len(doc["joints"])
        print(f"wrote {args.output}: {n} joints, {len(doc['warnings'])} warnings, "
              f"{result.timings_s.get('total', 0):.2f} s")
        for w in doc["warnings"]:
            print("  warning:", w)
    return 0


if __name__ == "__main__":
    sys.exit(main())
