"""A report image a person wants to see: the body's parts, the skeleton, the joint table.

Uses matplotlib (Agg) lazily; bpy-free.  Parts are coloured with the one palette of
:mod:`core.parts`.
"""
import numpy as np

from .mesh_io import atomic_path
from .parts import part_colours

def _draw_mesh(ax, V, F, colours, view):
    """Painter's-algorithm render of a mesh projected on a view.

    view: (right (3,), up (3,), towards-viewer (3,))."""
    from matplotlib.collections import PolyCollection

    r, u, t = (np.asarray(a, float) for a in view)
    P = np.stack([V @ r, V @ u], axis=1)
    depth = (V @ t)[F].mean(axis=1)
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    nn = np.linalg.norm(n, axis=1)
    nn[nn == 0] = 1
    shade = 0.35 + 0.65 * np.abs((n / nn[:, None]) @ t)
    fc = colours[F].mean(axis=1) * shade[:, None]
    order = np.argsort(depth)
    pc = PolyCollection(P[F[order]], facecolors=np.clip(fc[order], 0, 1), edgecolors="none", antialiased=False)
    ax.add_collection(pc)
    ax.set_xlim(P[:, 0].min() - 0.05, P[:, 0].max() + 0.05)
    ax.set_ylim(P[:, 1].min() - 0.05, P[:, 1].max() + 0.05)
    ax.set_aspect("equal")
    ax.axis("off")


def write_report(path, result, title=None):
    """Write a PNG: front and side views with parts and skeleton, and the joint table.

    Parameters
    ----------
    path : str
        PNG file to write (atomically).
    result : core.pipeline.ExtractionResult
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    prep = result.prepared
    V = prep.V
    F = prep.F[prep.body_mask[prep.F[:, 0]]]
    colours = part_colours(result.parts, result.part_names)
    sk = result.skeleton
    J = prep.frame.to_canonical(sk.positions)
    names = list(sk.names)
    fig = plt.figure(figsize=(16, 10), dpi=100)
    gs = fig.add_gridspec(1, 3, width_ratios=[1.15, 0.75, 1.1])
    views = [("front", ((1, 0, 0), (0, 1, 0), (0, 0, 1))), ("side (left)", ((0, 0, -1), (0, 1, 0), (1, 0, 0)))]
    for k, (label, view) in enumerate(views):
        ax = fig.add_subplot(gs[0, k])
        _draw_mesh(ax, V, F, colours, view)
        r, u, t = (np.asarray(a, float) for a in view)
        P = np.stack([J @ r, J @ u], axis=1)
        for i, p in enumerate(sk.parents):
            if p is not None:
                j = names.index(p)
                ax.plot([P[i, 0], P[j, 0]], [P[i, 1], P[j, 1]], "-", color="k", lw=1.6, zorder=5)
        conf = np.asarray(sk.confidence, float)
        ax.scatter(P[:, 0], P[:, 1], c=conf, cmap="RdYlGn", vmin=0, vmax=1, s=30, edgecolors="k", zorder=6)
        if k == 0:
            for i, nm in enumerate(names):
                side = -1 if nm.startswith("r_") else 1
                ax.annotate(nm, P[i], xytext=(6 * side, 2), textcoords="offset points", fontsize=6.5,
                            ha="left" if side > 0 else "right", zorder=7)
        ax.set_title(label)
    ax = fig.add_subplot(gs[0, 2])
    ax.axis("off")
    rows = []
    corr = getattr(sk, "corrections", None) or [()] * len(names)
    for i, nm in enumerate(names):
        c = "; ".join(corr[i]) if corr[i] else ""
        rows.append([nm, sk.kinds[i], f"{sk.confidence[i]:.2f}", c[:48]])
    tab = ax.table(cellText=rows, colLabels=["joint", "kind", "conf.", "corrections"], loc="upper left",
                   cellLoc="left", colWidths=[0.3, 0.12, 0.1, 0.55])
    tab.auto_set_font_size(False)
    tab.set_fontsize(7)
    tab.scale(1, 1.05)
    legend = ", ".join(result.part_names)
    warn = result.warnings[:6]
    txt = f"parts: {legend}\n" + "\n".join("warning: " + w[:110] for w in warn)
    fig.text(0.02, 0.01, txt, fontsize=7, va="bottom")
    fr = prep.frame
    fig.suptitle(title or f"Skelex: {len(names)} joints, stature {fr.stature_m:.2f} m, units {fr.units}, "
                 f"{result.timings_s.get('total', 0):.2f} s")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
