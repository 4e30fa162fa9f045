"""Mesh preparation: validation, the body frame, the main shell and the analysis proxy.

Every later stage works in the *canonical frame*: metres, +Y up, the body
facing +Z, its own left along +X (the H-ANIM frame, NOTES.md section 4),
origin on the floor below the body's centre.  :class:`BodyFrame` maps results
back to the input's own coordinates and units.
"""
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial import cKDTree

from ..errors import SkelexError
from .frame import UNIT_SCALES, BodyFrame, detect_frame
from .order import canonical_order
from .params import PrepareParams
from .proxy import cluster_decimate, decimate, surface_roughness, taubin_smooth, uniform_target
from .validation import (MIN_BODY_VERTICES, WELD_TOLERANCE, _check_single_body, _main_shell, orient_faces,
                         validate_mesh, weld)

__all__ = ["PrepareParams", "BodyFrame", "PreparedMesh", "prepare", "rebuild_proxy", "fine_surface",
           "validate_mesh", "weld", "orient_faces", "detect_frame", "canonical_order", "decimate",
           "cluster_decimate", "taubin_smooth", "surface_roughness", "uniform_target", "UNIT_SCALES"]


@dataclass(frozen=True)
class PreparedMesh:
    """A validated body mesh in the canonical frame, with its analysis proxy.

    Attributes
    ----------
    V_input : (n, 3) float
        Input vertices, input coordinates (untouched).
    F : (m, 3) int
        Input faces less degenerate ones.
    V : (n, 3) float
        Input vertices in the canonical frame (metres).
    frame : BodyFrame
    shell : (n,) int
        Connected-component index per input vertex.
    body_mask : (n,) bool
        Vertices of the main shell (the body); the rest is debris.
    proxy_V : (p, 3) float
        Analysis mesh vertices (canonical metres): the body shell, decimated when large.
    proxy_F : (q, 3) int
    proxy_of_input : (n,) int
        Nearest proxy vertex of every input vertex (for label transfer).
    proxy_V_smooth : (p, 3) float
        The proxy's vertices after Taubin smoothing (same faces ``proxy_F``; the
        proxy itself when smoothing is off): the denoised surface the shape
        analysis measures.
    decimated : bool
        Whether the proxy is a decimation of the body shell (else its own copy).
    warnings : list of str
    body_V : (b, 3) float
        The welded, consistently wound body shell (canonical metres) the proxy was
        built from (for :func:`rebuild_proxy` and :func:`fine_surface`).
    body_F : (c, 3) int
    body_of_input : (n,) int
        Vertex of ``body_V`` of every input vertex (-1 for debris).
    cells_smoothed : bool
        Whether the uniform clustering of the proxy assigned its cells on the smoothed
        copy of the body (``cluster_smoothing``; the body measured rough).
    """

    V_input: np.ndarray
    F: np.ndarray
    V: np.ndarray
    frame: BodyFrame
    shell: np.ndarray
    body_mask: np.ndarray
    proxy_V: np.ndarray
    proxy_F: np.ndarray
    proxy_of_input: np.ndarray
    proxy_V_smooth: np.ndarray = None
    decimated: bool = False
    warnings: list = field(default_factory=list)
    body_V: np.ndarray = None
    body_F: np.ndarray = None
    body_of_input: np.ndarray = None
    cells_smoothed: bool = False

def prepare(V, F, params=PrepareParams()):
    """Validate a scan, find its body frame and build the analysis proxy.

    The analysis mesh is the body shell, welded (coincident vertices merged),
    consistently wound outward, and decimated when large.  The input arrays
    are never modified.

    Parameters
    ----------
    V : (n, 3) float
        Input vertices, any units, any axis-aligned or slightly tilted up, any yaw.
    F : (m, 3) int

    Returns
    -------
    PreparedMesh
    """
    V, F, warnings = validate_mesh(V, F, params.max_vertices)
    scale = float(np.ptp(V, axis=0).max())
    Vw, Fw, inv = weld(V, F, scale * WELD_TOLERANCE)
    if len(Vw) < len(V):
        warnings.append(f"merged {len(V) - len(Vw)} duplicate vertices for the analysis.")
    shell_w, body_w, shell_area, main = _main_shell(Vw, Fw)
    shell = shell_w[inv]
    body_mask = body_w[inv]
    n_shells = len(shell_area)
    if n_shells > 1:
        other = np.delete(shell_area, main)
        warnings.append(
            f"{n_shells - 1} extra shell(s) besides the body ({int((~body_mask).sum())} vertices, "
            f"{100 * other.sum() / shell_area.sum():.1f}% of the area): treated as debris, not as body parts."
        )
    _check_single_body(Vw, shell_w, shell_area, main)
    used = np.zeros(len(Vw), bool)
    used[Fw.ravel()] = True
    body_w &= used
    body_mask &= body_w[inv]
    if body_w.sum() < MIN_BODY_VERTICES:
        raise SkelexError(
            f"the main shell has only {int(body_w.sum())} vertices; a body scan needs thousands."
        )
    bf = Fw[body_w[Fw[:, 0]]]
    frame = detect_frame(Vw, bf, params=params)
    # canonical coordinates quantised to a micrometre: the same body given in other
    # units, axes or yaw then yields bit-identical analysis input (rounding noise of
    # the frame change would otherwise flip discrete choices downstream)
    Vc = np.round(frame.to_canonical(V), params.canonical_decimals)
    # body shell as its own mesh
    idx = np.flatnonzero(body_w)
    remap = -np.ones(len(Vw), np.int64)
    remap[idx] = np.arange(len(idx))
    pV, pF = np.round(frame.to_canonical(Vw[idx]), params.canonical_decimals), remap[bf]
    pF, n_flipped = orient_faces(pV, pF)
    if n_flipped:
        warnings.append(f"re-wound {n_flipped} inconsistently oriented faces for the analysis.")
    # in an order of its own geometry: the same mesh in any vertex and face order gives
    # the same proxy and the same analysis (the frame's samples are order-free too)
    pV, pF, rank = canonical_order(pV, pF, params.canonical_decimals)
    remap = np.where(remap >= 0, rank[np.maximum(remap, 0)], -1)
    decimated = _decimates(len(pV), params)
    if decimated:
        qV, qF, proxy_of_input, note, smoothed = _decimated_proxy(pV, pF, Vc, params)
        warnings.append(note)
    else:  # the proxy is the welded body shell
        qV, qF, smoothed = pV, pF, False
        proxy_of_input = _shell_of_input(pV, remap[inv], Vc)
    return PreparedMesh(V_input=V, F=F, V=Vc, frame=frame, shell=shell, body_mask=body_mask,
                        proxy_V=qV, proxy_F=qF, proxy_of_input=proxy_of_input.astype(np.int64),
                        proxy_V_smooth=_smoothed(qV, qF, params), decimated=bool(decimated),
                        warnings=warnings, body_V=pV, body_F=pF, body_of_input=remap[inv],
                        cells_smoothed=smoothed)


def _decimates(n, params):
    """Whether a body shell of ``n`` vertices is analysed on a decimated proxy."""
    return n > params.proxy_margin * params.proxy_vertices


def _shell_of_input(body_V, body_of_input, Vc):
    """Shell vertex of every input vertex ``(n,) int64`` when the proxy is the body shell
    ``body_V (b, 3)``: ``body_of_input (n,)`` (-1 off the shell), debris to its nearest
    shell vertex (``Vc (n, 3)``, canonical input vertices)."""
    near = np.array(body_of_input, dtype=np.int64)
    off = near < 0
    if off.any():
        _, near[off] = cKDTree(body_V).query(Vc[off], k=1)
    return near


def _smoothed(V, F, params):
    return taubin_smooth(V, F, params.smooth_iterations) if params.smooth_iterations > 0 else V


#: The warning of a decimated analysis (replaced when the proxy is built again).
_PROXY_NOTE = "analysed on a {:,}-vertex proxy of the {:,}-vertex body."


def _decimated_proxy(V, F, Vc, params):
    """The analysis proxy of a large body shell ``V (b, 3), F (c, 3)``: uniform
    clustering (:func:`uniform_target`), then quadric decimation to ``proxy_vertices``;
    with the nearest proxy vertex of each of the input vertices ``Vc (n, 3)``, the
    warning that says so and whether the clustering assigned its cells on the smoothed
    copy."""
    n0 = len(V)
    target = uniform_target(n0, params)
    rough = False
    # the decimation in a spread order of the body's own geometry, its proxy then in the
    # body's Morton order (:func:`canonical_order`)
    V, F, _ = canonical_order(V, F, params.canonical_decimals, spread=True)
    if target:
        rough = params.cluster_smoothing > 0 and surface_roughness(V, F) > params.cluster_noise_ratio
        V, F = cluster_decimate(V, F, target, params.cluster_smoothing if rough else 0)
    qV, qF = decimate(V, F, params.proxy_vertices)
    qV, qF, _ = canonical_order(qV, qF, params.canonical_decimals)
    _, near = cKDTree(qV).query(Vc, k=1, workers=-1)
    return qV, qF, near, _PROXY_NOTE.format(len(qV), n0), bool(rough)


def rebuild_proxy(prep, params):
    """The same prepared body with its analysis proxy built again with ``params``
    (another ``uniform_max_fraction``; or a ``proxy_margin`` that leaves the body
    undecimated, when the proxy is the body shell itself): the frame, the shells and
    the canonical vertices are kept, so only the decimation is redone.

    Parameters
    ----------
    prep : PreparedMesh
        A decimated body (``prep.decimated``).
    params : PrepareParams

    Returns
    -------
    PreparedMesh
    """
    if not prep.decimated or prep.body_V is None:
        raise SkelexError("prepare: only a decimated body's proxy can be built again.")
    head = _PROXY_NOTE.split("{")[0]
    warnings = [w for w in prep.warnings if not w.startswith(head)]
    if not _decimates(len(prep.body_V), params):  # the body shell itself
        qV, qF = prep.body_V, prep.body_F
        near = _shell_of_input(qV, prep.body_of_input, prep.V)
        return replace(prep, proxy_V=qV, proxy_F=qF, proxy_of_input=near.astype(np.int64),
                       proxy_V_smooth=_smoothed(qV, qF, params), warnings=warnings,
                       decimated=False, cells_smoothed=False)
    qV, qF, near, note, smoothed = _decimated_proxy(prep.body_V, prep.body_F, prep.V, params)
    return replace(prep, proxy_V=qV, proxy_F=qF, proxy_of_input=near.astype(np.int64),
                   proxy_V_smooth=_smoothed(qV, qF, params), warnings=warnings + [note],
                   cells_smoothed=smoothed)


def fine_surface(prep):
    """The full-resolution body shell of a prepared body, for the measurements the joint
    stage takes there (extremal points, foot sections): ``(body_V (b, 3), body_F (c, 3),
    proxy_of_body (b,))``, the last the proxy vertex of each shell vertex (that of its
    input vertices)."""
    m = prep.body_of_input >= 0
    proxy_of_body = np.zeros(len(prep.body_V), dtype=np.int64)
    proxy_of_body[prep.body_of_input[m]] = prep.proxy_of_input[m]
    return prep.body_V, prep.body_F, proxy_of_body
