"""Render a body coloured by Tailor label (paper Table 1 colours) for checking by eye.

Usage::

    .venv/bin/python scripts/tailor_image.py /work/shared/bodies/dev01_m_avg_A.ply \
        [--out out/tailor_dev01.png] [--show 2 4 6] [--n 8]

Writes one PNG: a row per shown scale, front and back views (the body is assumed
+Y up, facing +Z, as most dev bodies).  When ``<id>.parts.npy`` and
``<id>.joints.json`` sit beside the mesh, prints per part and scale the percentage of
vertices of each label (e.g. how much of the arms and legs reads as Limb).
"""
import argparse
import json
import os
import time

import numpy as np

import _common  # noqa: E402,F401  (puts the repo root on sys.path)

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from core import tailor as T  # noqa: E402


def load(path):
    """(V, F) of a mesh file, as stored (no processing)."""
    import trimesh
    m = trimesh.load(path, process=False)
    return np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)


def face_labels(F, labels):
    """Majority label of each face's corners (ties: the first corner's), ``(m,) int``."""
    a, b, c = labels[F[:, 0]], labels[F[:, 1]], labels[F[:, 2]]
    return np.where(b == c, b, a)


def draw(ax, V, F, flab, back=False):
    """Painter's-algorithm render of front (view from +Z) or back (from -Z) faces."""
    s = -1.0 if back else 1.0
    P = V[F]
    n = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    vis = s * n[:, 2] > 0
    depth = s * P[vis][:, :, 2].mean(1)
    order = np.argsort(depth)
    xy = np.stack([s * P[vis][:, :, 0], P[vis][:, :, 1]], -1)[order]
    cols = np.asarray(T.LABEL_COLOURS)[flab[vis][order]]
    shade = np.clip(0.35 + 0.65 * np.abs(n[vis][order, 2]) / (np.linalg.norm(n[vis][order], axis=1) + 1e-30), 0, 1)
    ax.add_collection(PolyCollection(xy, facecolors=cols * shade[:, None], edgecolors="none"))
    ax.set_xlim(xy[..., 0].min() - 0.02, xy[..., 0].max() + 0.02)
    ax.set_ylim(xy[..., 1].min() - 0.02, xy[..., 1].max() + 0.02)
    ax.set_aspect("equal")
    ax.axis("off")


def part_stats(path, R):
    """Print, per body part and scale, the percentage of vertices per label."""
    base = path.rsplit(".", 1)[0]
    if not (os.path.exists(base + ".parts.npy") and os.path.exists(base + ".joints.json")):
        return
    parts = np.load(base + ".parts.npy")
    names = json.load(open(base + ".joints.json"))["parts"]["names"]
    groups = {"arms": ["l_arm", "r_arm"], "legs": ["l_leg", "r_leg"], "trunk": ["trunk"],
              "head": ["head"], "hands": ["l_hand", "r_hand"], "feet": ["l_foot", "r_foot"]}
    print("percent of vertices per label (columns: radii in cm)")
    print("%-6s %-6s " % ("part", "label") + " ".join("%6.1f" % (100 * r) for r in R.radii))
    for g, ns in groups.items():
        sel = np.isin(parts, [names.index(x) for x in ns if x in names])
        if not sel.any():
            continue
        for code, name in enumerate(T.LABEL_NAMES):
            pct = 100.0 * (R.labels[sel] == code).mean(0)
            if pct.max() >= 5:
                print("%-6s %-6s " % (g, name) + " ".join("%6.1f" % p for p in pct))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("mesh")
    ap.add_argument("--out", default=None, help="PNG path (default out/tailor_<id>.png)")
    ap.add_argument("--n", type=int, default=8, help="number of radii (default scale set)")
    ap.add_argument("--rmin", type=float, default=None)
    ap.add_argument("--rmax", type=float, default=None)
    ap.add_argument("--show", type=int, nargs="+", default=None, help="scale indices to draw")
    a = ap.parse_args(argv)
    V, F = load(a.mesh)
    params = T.TailorParams(n_scales=a.n, r_min=a.rmin, r_max=a.rmax)
    t = time.time()
    R = T.tailor(V, F, params=params)
    print("tailor: %d vertices, %d radii in %.2f s (incl. JIT load)" % (len(V), R.radii.size, time.time() - t))
    show = a.show if a.show else sorted({R.radii.size // 4, R.radii.size // 2, R.radii.size - 1})
    ident = os.path.basename(a.mesh).rsplit(".", 1)[0]
    out = a.out or os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                "out", "tailor_%s.png" % ident)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    fig, axes = plt.subplots(len(show), 2, figsize=(9, 6.5 * len(show)), squeeze=False)
    for i, k in enumerate(show):
        flab = face_labels(F, R.labels[:, k])
        for j, back in enumerate((False, True)):
            ax = axes[i, j]
            draw(ax, V, F, flab, back)
            ax.set_title("r = %.1f cm %s" % (100 * R.radii[k], "back" if back else "front"), fontsize=9)
    fig.legend(handles=[Patch(color=c, label=n) for n, c in zip(T.LABEL_NAMES, T.LABEL_COLOURS)],
               loc="lower center", ncol=8, fontsize=8, frameon=False)
    fig.suptitle(ident, fontsize=10)
    fig.tight_layout(rect=(0, 0.02, 1, 0.98))
    fig.savefig(out, dpi=80)
    print("wrote", out)
    part_stats(a.mesh, R)


if __name__ == "__main__":
    main()
