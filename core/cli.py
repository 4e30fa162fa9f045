"""The command line of the extraction (``scripts/extract.py``), bpy-free.

    python scripts/extract.py MESH -o SKELETON.json [--labels LABELS.npy] [--report REPORT.png] [--force]

Exit codes: 0 success, 2 the input or the analysis failed (one line on stderr says why;
joints that fail the final plausibility check too, unless ``--force``), 1 a bug (one
line; ``SKELEX_DEBUG=1`` shows the traceback), 130 interrupted.  The pipeline (and its
numba kernels) is imported only after the mesh was read: a refused file costs no
compilation.
"""
import argparse
import os
import sys
import time

from .errors import SkelexError

__all__ = ["extract_main", "EXTRACT_DESCRIPTION"]

#: The one-line description of ``extract.py --help``.
EXTRACT_DESCRIPTION = "Extract the H-ANIM skeleton and body parts of a body scan (bpy-free)."


class _OneLineParser(argparse.ArgumentParser):
    """Usage errors are one line, ``skelex: error: ...``, exit 2 (as every other user error)."""

    def error(self, message):
        self.exit(2, f"skelex: error: {message} (see --help)\n")


def _parser():
    ap = _OneLineParser(description=EXTRACT_DESCRIPTION)
    ap.add_argument("mesh", help="OBJ, PLY, STL, OFF, glTF or GLB file of a standing body")
    ap.add_argument("-o", "--output", required=True, help="skeleton JSON to write")
    ap.add_argument("--labels", help="write one part id per input vertex (.npy, int16)")
    ap.add_argument("--report", help="write a report image (.png)")
    ap.add_argument("--names", choices=["hanim2", "hanim1"], default="hanim2", help="joint naming")
    ap.add_argument("-q", "--quiet", action="store_true")
    ap.add_argument("--force", action="store_true", help="write the best attempt when the joints fail the final "
                    "plausibility check (marked \"plausible\": false) instead of refusing the mesh")
    return ap


def _extract(args):
    """Read, analyse and write as ``args`` say; returns ``(result, skeleton document)``."""
    from . import mesh_io, safe_io

    # outputs first, before any work: never an input, a device or another output of the run
    safe_io.check_outputs({"-o": args.output, "--labels": args.labels, "--report": args.report},
                          safe_io.scan_inputs(args.mesh))
    t = time.perf_counter()
    V, F = mesh_io.load_mesh(args.mesh)
    from . import pipeline  # after the reader's checks: a refused file costs no numba import
    t_load = time.perf_counter() - t

    def progress(frac, text):  # only the one-off compilation is worth a line here
        if not args.quiet and text.endswith(pipeline.FIRST_USE_NOTE):
            print(f"skelex: {text}", file=sys.stderr, flush=True)

    result = pipeline.extract(V, F, progress=progress, allow_implausible=args.force)
    result.timings_s["load"] = t_load
    doc = result.to_json()
    if args.names == "hanim1":
        from . import skeleton as sk

        doc["joints"] = sk.rename_json(doc["joints"], "hanim1")
    if args.labels:
        import numpy as np

        mesh_io.write_npy(args.labels, result.parts.astype(np.int16))
    if args.report:
        from . import report

        report.write_report(args.report, result)
    mesh_io.write_json(args.output, doc)
    return result, doc


def _summary(args, result, doc):
    """The lines after a successful run: a best attempt's warning, the summary unless quiet."""
    if not doc["plausible"]:
        print(f"skelex: warning: {args.output} holds a best attempt that is no plausible standing human "
              "(\"plausible\": false)", file=sys.stderr)
    if not args.quiet:
        n = len(doc["joints"])
        print(f"wrote {args.output}: {n} joints, {len(doc['warnings'])} warnings, "
              f"{result.timings_s.get('total', 0):.2f} s")
        for w in doc["warnings"]:
            print("  warning:", w)


def extract_main(argv=None):
    """Run the ``extract.py`` command line.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code (0, 1, 2 or 130; usage errors exit 2 through ``SystemExit``).
    """
    args = _parser().parse_args(argv)
    try:
        result, doc = _extract(args)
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
    _summary(args, result, doc)
    return 0
