"""Picture of the body parts found by Skelex (front and back views side by side).

Usage::

    python scripts/parts_image.py BODY [BODY ...] [--out DIR] [--truth] [--segments]

``BODY`` is a mesh path or the id of a dev body in ``../shared/bodies`` (for
example ``dev01_m_avg_A``).  The script runs prepare -> tailor -> plumber ->
annotate on the analysis proxy and writes ``DIR/<id>_parts.png`` (default
``out/parts``): the proxy in the canonical frame, faces coloured by part, the
front view (+Z towards the viewer) on the left and the back view on the right.
``--truth`` adds a second row with the ground-truth parts (dev bodies);
``--segments`` adds a row with the Plumber segments (tubes in saturated colours,
blobs in grey tones).
"""
import argparse
import json
import os

import numpy as np

import _common

ROOT = _common.ROOT
BODIES = _common.DEFAULT_BODIES


def render_views(ax_front, ax_back, V, F, face_rgb, title=""):
    """Draw the mesh orthographically from the front (+Z) and the back (-Z).

    Parameters
    ----------
    ax_front, ax_back : matplotlib Axes
    V : (n, 3) float
        Canonical frame (+Y up, front +Z, the body's left +X).
    F : (m, 3) int
    face_rgb : (m, 3) float
    """
    from matplotlib.collections import PolyCollection

    fn = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-12)
    for ax, sign, name in ((ax_front, 1.0, "front"), (ax_back, -1.0, "back")):
        # the viewer looks along -sign*Z; on screen x is the viewer's right
        X = V[:, 0] * sign
        Y = V[:, 1]
        depth = V[F, 2].mean(1) * sign
        order = np.argsort(depth)
        facing = fn[:, 2] * sign
        shade = 0.35 + 0.65 * np.clip(np.abs(facing), 0, 1)
        col = np.clip(face_rgb * shade[:, None], 0, 1)
        polys = np.stack([X[F], Y[F]], -1)[order]
        ax.add_collection(PolyCollection(polys, facecolors=col[order], edgecolors="none",
                                         antialiased=False))
        ax.set_xlim(X.min() - 0.05, X.max() + 0.05)
        ax.set_ylim(Y.min() - 0.05, Y.max() + 0.05)
        ax.set_aspect("equal")
        ax.axis("off")
        ax.set_title(f"{title} {name}".strip(), fontsize=8)


def part_face_colours(F, parts, names):
    """Face colours ``(m, 3)`` from per-vertex part ids ``(n,)`` (majority of the three
    corners, ties to the first), in the palette of :mod:`core.parts`."""
    from core.parts import part_colours

    pf = np.asarray(parts)[F]
    maj = np.where(pf[:, 1] == pf[:, 2], pf[:, 1], pf[:, 0])
    return part_colours(maj, names)


def segment_face_colours(F, seg):
    """Face colours from a Segmentation: tubes saturated, blobs grey tones."""
    rng = np.random.default_rng(0)
    lut = np.zeros((len(seg.segments), 3))
    for s in seg.segments:
        if s.kind == "tube":
            lut[s.id] = rng.uniform(0.2, 1.0, 3) * np.array([1, 1, 1])
            lut[s.id][rng.integers(3)] = 0.05
        else:
            lut[s.id] = rng.uniform(0.45, 0.95) * np.ones(3)
    return lut[seg.segment_of_vertex[F[:, 0]]]


def _resolve(body):
    if os.path.exists(body):
        return os.path.splitext(os.path.basename(body))[0], body, None
    with open(os.path.join(BODIES, "manifest.json")) as fh:
        man = json.load(fh)
    for b in man["bodies"]:
        if b["id"] == body:
            return b["id"], os.path.join(BODIES, b["file"]), os.path.join(BODIES, b["parts"])
    raise SystemExit(f"no such mesh or dev body: {body}")


def main(argv=None):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from core.mesh_io import load_mesh
    from core.pipeline import extract

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bodies", nargs="+")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "parts"))
    ap.add_argument("--truth", action="store_true")
    ap.add_argument("--segments", action="store_true")
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    for body in a.bodies:
        bid, path, parts_path = _resolve(body)
        V, F = load_mesh(path)
        r = extract(V, F)  # the pipeline's own stages (denoised proxy for Tailor/Plumber)
        prep, seg, ann = r.prepared, r.segmentation, r.annotation
        pV, pF = prep.proxy_V, prep.proxy_F
        rows = [("found", part_face_colours(pF, ann.parts, ann.part_names))]
        if a.segments:
            rows.append(("segments", segment_face_colours(pF, seg)))
        if a.truth and parts_path is not None:
            gt = np.load(parts_path)
            # ground truth per input vertex -> proxy vertex (majority of its input vertices)
            names = list(ann.part_names)
            votes = np.zeros((len(pV), len(names) + 1), np.int64)
            g = np.where(gt < 0, len(names), gt)
            np.add.at(votes, (prep.proxy_of_input[prep.body_mask], g[prep.body_mask]), 1)
            pg = votes.argmax(1)
            pg[pg == len(names)] = -1
            rows.append(("truth", part_face_colours(pF, pg, names)))
        fig, axes = plt.subplots(len(rows), 2, figsize=(8, 6.5 * len(rows)), squeeze=False)
        for (name, col), ax in zip(rows, axes):
            render_views(ax[0], ax[1], pV, pF, col, f"{bid} {name}")
        fig.tight_layout()
        out = os.path.join(a.out, f"{bid}_parts.png")
        fig.savefig(out, dpi=110)
        plt.close(fig)
        print(out, *ann.warnings, sep="\n  ")


if __name__ == "__main__":
    main()
