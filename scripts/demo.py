#!/usr/bin/env python
"""Rig the bundled sample body: skeleton JSON, part labels, report image, .blend and .glb.

    python scripts/demo.py [--mesh MESH] [--out OUT_DIR]
"""
import argparse
import os
import subprocess
import sys

import _common


def warm_up_kernels():
    """Compile the analysis kernels on first use in two processes at once (about half
    the wall time of compiling them in the extraction); later runs only find them cached."""
    from core import kernels

    if kernels.pending():
        print("demo: compiling the analysis kernels (once on this machine, in two processes)")
        kernels.warm_up(processes=2)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mesh", default=_common.SAMPLE)
    ap.add_argument("--out", default=os.path.join(_common.ROOT, "out", "demo"))
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    py = sys.executable
    here = os.path.dirname(os.path.abspath(__file__))
    name = os.path.splitext(os.path.basename(args.mesh))[0]
    j = os.path.join(args.out, name + ".skeleton.json")
    warm_up_kernels()
    cmd = [py, os.path.join(here, "extract.py"), args.mesh, "-o", j,
           "--labels", os.path.join(args.out, name + ".labels.npy"),
           "--report", os.path.join(args.out, name + ".report.png")]
    print("$", " ".join(cmd))
    rc = subprocess.call(cmd)
    if rc != 0:
        print("demo: the extraction did not complete (see the message above).")
        return rc
    rig = os.path.join(here, "rig.py")
    if not os.path.exists(rig):
        print("demo: not yet: the Blender rigging script (scripts/rig.py) is not in this version; "
              "the .blend and .glb are missing.")
        return 0
    cmd = [py, rig, args.mesh, "-o", os.path.join(args.out, name + ".blend"),
           "--export", os.path.join(args.out, name + ".glb")]
    print("$", " ".join(cmd))
    rc = subprocess.call(cmd)
    if rc == 0:
        print(f"demo: wrote {args.out}/ ({', '.join(sorted(os.listdir(args.out)))})")
    return rc


if __name__ == "__main__":
    sys.exit(main())
