"""The whole extraction, stage by stage (Dellas et al., Figure 2).

``extract(V, F)`` runs: prepare (validate, frame, proxy) -> tailor (labels per
scale) -> plumber (tubes, blobs, shape graph) -> annotate (body parts) ->
joints (limbs, spine, tips) -> skeleton (H-ANIM tree, integrity).  All
stages after ``prepare`` run on the analysis proxy in the canonical frame;
this module maps the results back to every input vertex and to the input's
coordinates and units.
"""
import time
from dataclasses import dataclass, field, replace

import numpy as np

from .errors import SkelexError
from .prepare import PrepareParams, PreparedMesh, fine_surface, prepare, rebuild_proxy, uniform_target

SCHEMA = "skelex.skeleton/1"

#: (finest radii) Tailor's sample_spacing when Params.tailor is None: a third of the proxy (section 3: all).
TAILOR_SAMPLE_SPACING = 0.5
#: (tiers) Tailor's sample_tiers when Params.tailor is None: one subset for all radii (more moved the joints).
TAILOR_SAMPLE_TIERS = 1


@dataclass(frozen=True)
class Params:
    """All parameters of the method, one object per stage (defaults documented there)."""

    prepare: PrepareParams = field(default_factory=PrepareParams)
    """core.prepare.PrepareParams: validation, frame and proxy."""
    tailor: object = None
    """core.tailor.TailorParams; None = TailorParams with TAILOR_SAMPLE_SPACING and TAILOR_SAMPLE_TIERS."""
    plumber: object = None
    """core.plumber.PlumberParams; None = its defaults."""
    annotate: object = None
    """core.annotate.AnnotateParams; None = its defaults."""
    joints: object = None
    """core.joints.JointParams; None = its defaults."""


@dataclass
class ExtractionResult:
    """What :func:`extract` found.

    Attributes
    ----------
    prepared : PreparedMesh
    tailor, segmentation, annotation, joints : stage results (on the proxy)
    skeleton : core.skeleton.Skeleton or None
        Joint positions in *input* coordinates.
    parts : (n,) int
        Part id per input vertex (index into ``part_names``), -1 = not the body.
    part_names : list of str
    warnings : list of str
    timings_s : dict of str to float
    plausible : bool
        Whether the joints pass the final plausibility check (:func:`core.joints.implausible`);
        False only for a best attempt that :func:`extract` was allowed to return.
    """

    prepared: PreparedMesh
    tailor: object = None
    segmentation: object = None
    annotation: object = None
    joints: object = None
    skeleton: object = None
    parts: np.ndarray = None
    part_names: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    timings_s: dict = field(default_factory=dict)
    plausible: bool = True

    def to_json(self):
        """The ``skelex.skeleton/1`` document (positions in input coordinates)."""
        fr = self.prepared.frame
        out = {
            "schema": SCHEMA,
            "plausible": bool(self.plausible),
            "frame": {"up": [float(x) for x in fr.up], "front": [float(x) for x in fr.front],
                      "left": [float(x) for x in fr.left], "metres_per_unit": float(fr.metres_per_unit),
                      "units": fr.units, "stature_m": float(fr.stature_m)},
            "joints": {},
            "parts": {"names": list(self.part_names), "counts": {}},
            "warnings": list(self.warnings),
            "timings_s": {k: round(float(v), 4) for k, v in self.timings_s.items()},
        }
        if self.parts is not None:
            counts = np.bincount(self.parts[self.parts >= 0], minlength=len(self.part_names))
            out["parts"]["counts"] = {n: int(c) for n, c in zip(self.part_names, counts)}
            out["parts"]["unassigned"] = int((self.parts < 0).sum())
        if self.skeleton is not None:
            out["joints"] = self.skeleton.to_json()
        return out


#: The stages that run numba kernels (those of their module, and the ones it imports).
_KERNEL_STAGES = ("tailor", "plumber", "annotate", "joints")


def uncompiled_kernels(module):
    """Names of the numba kernels of ``module`` that the next call will compile: not
    compiled in this process and not in the on-disk cache for this CPU model and these
    sources (the first run on a machine, or after an update, compiles them once: up to a
    minute for all stages, unless prebuilt caches were shipped; see :mod:`core.kernels`).
    Best effort: ``[]`` when numba's cache cannot be inspected."""
    from .kernels import uncompiled

    return uncompiled(module)


#: Added to a progress text when the step is about to compile numba kernels.
FIRST_USE_NOTE = " (compiling on first use; later runs load it)"


def first_use_note(module):
    """:data:`FIRST_USE_NOTE` when ``module`` has kernels still to compile
    (:func:`uncompiled_kernels`), else ``""``."""
    return FIRST_USE_NOTE if uncompiled_kernels(module) else ""


def _stage_note(name):
    if name not in _KERNEL_STAGES:
        return ""
    import importlib

    try:
        return first_use_note(importlib.import_module(f"{__package__}.{name}"))
    except ImportError:
        return ""


def _stage(result, name, fn, progress, frac):
    if progress is not None:
        progress(frac, name + _stage_note(name))
    t = time.perf_counter()
    value = fn()
    result.timings_s[name] = time.perf_counter() - t
    return value


#: (fractions of the body's vertices) Clustering caps of the second tries of a failed decimated body.
RETRY_UNIFORM_FRACTIONS = (1.0 / 3.0, 0.5)

#: (times proxy_vertices) A failed decimated body up to this size is last tried undecimated.
RETRY_UNDECIMATED_FACTOR = 2.5


#: (fraction of the mesh's extent) Largest float32 rounding of a vertex: beyond, analysed as given.
FLOAT32_MAX_ERROR = 1e-6


def as_stored(V):
    """The vertices rounded to float32 as a 3D tool stores them.

    Blender's importers keep the file's coordinates in float32 (any axis change goes
    into the object's transform), so the analysis reads them so too: the same mesh
    then gives the same rig, to the bit, in Blender and on the command line.  Unless
    the rounding would move a vertex by more than :data:`FLOAT32_MAX_ERROR` of the
    mesh's extent (coordinates far from the origin, e.g. a geo-referenced scan): the
    coordinates are then analysed as given, with a warning.

    Parameters
    ----------
    V : (n, 3) array_like
        Vertices.

    Returns
    -------
    V32 : (n, 3) float64
        The float32 values (exactly, in float64); ``V`` itself (as given) when it is no
        finite ``(n, 3)`` array (the validation says why) or when the rounding is too coarse.
    warning : str or None
        Why the coordinates were not rounded.
    """
    try:
        V64 = np.asarray(V, dtype=np.float64)
    except (TypeError, ValueError):
        return V, None
    if V64.ndim != 2 or V64.shape[1] != 3 or not len(V64) or not np.isfinite(V64).all() \
            or np.abs(V64).max() > np.finfo(np.float32).max / 2:
        return V, None
    V32 = V64.astype(np.float32).astype(np.float64)
    extent = float(np.ptp(V64, axis=0).max())
    err = float(np.abs(V32 - V64).max())
    if err > FLOAT32_MAX_ERROR * extent:
        return V, (f"the coordinates lie far from the origin (up to {np.abs(V64).max():.4g}, for a mesh "
                   f"{extent:.4g} across): stored in float32, as in Blender, they would move by up to "
                   f"{err / extent:.1e} of its size, so they are analysed as given and Blender may rig the "
                   "mesh differently; move the scan near the origin")
    return V32, None


def extract(V, F, params=None, progress=None, allow_implausible=False):
    """Extract the H-ANIM control skeleton and body parts of a standing body scan.

    The vertices are analysed as a 3D tool stores them, in float32 (:func:`as_stored`).
    When the scan was decimated for the analysis and the result is not a standing
    body (a stage refused the shape, or the final plausibility check of
    :func:`core.joints.implausible` fails), the analysis is tried again on
    differently built proxies (``RETRY_UNIFORM_FRACTIONS``); the first plausible
    result is returned, with a warning.  When none is plausible, the shape is
    refused (a :class:`SkelexError` saying which checks fail), or, with
    ``allow_implausible``, the first attempt is returned with ``plausible = False``.

    Parameters
    ----------
    V : (n, 3) float
        Vertices in any units and axis convention.
    F : (m, 3) int
        Triangles.
    params : Params, optional
    progress : callable(fraction: float, stage: str), optional
        Called as each stage starts.
    allow_implausible : bool
        Return a result whose joints fail the final plausibility check (the best
        attempt, ``result.plausible`` False, with a warning) instead of refusing it.

    Returns
    -------
    ExtractionResult

    Raises
    ------
    SkelexError
        Bad input, or a shape that is not a standing human (also when the joints
        found fail the final plausibility check, unless ``allow_implausible``; the
        error then has the attribute ``implausible = True``).
    """
    params = params or Params()
    t0 = time.perf_counter()
    V, far = as_stored(V)
    first_error, result = None, None
    try:
        result = _extract_once(V, F, params, progress)
        problems, prep = _problems(result, params), result.prepared
    except SkelexError as exc:
        prep = getattr(exc, "prepared", None)
        if prep is None or not prep.decimated:
            raise
        first_error, problems = exc, [str(exc)]
    if not problems:
        return _noted(result, far)
    second = _second_try(V, F, params, progress, prep, problems[0], t0)
    if second is not None:
        return _noted(second, far)
    if first_error is not None:
        raise first_error
    why = "; ".join(problems)
    if not allow_implausible:
        exc = SkelexError(f"the joints found are not those of a standing human (the final plausibility "
                          f"check fails: {why}); is the mesh a person standing upright, with two arms and "
                          "two legs apart from the body?")
        exc.implausible = True
        raise exc
    result.plausible = False
    result.warnings.append("the joints fail the final plausibility check: " + why)
    return _noted(result, far)


def _second_try(V, F, params, progress, prep, problem, t0):
    """The first analysis on another proxy of the body ``prep`` (:func:`_retry_proxies`)
    that is a standing body, with a warning saying why (``problem``: the first one's
    first problem); None when there is none.  ``t0``: when :func:`extract` started."""
    for alt_pp, how in _retry_proxies(prep, params.prepare):
        alt = replace(params, prepare=alt_pp)
        try:
            # the frame and the body shell stay; only the proxy is built again
            second = _extract_once(V, F, alt, progress, base=prep)
        except SkelexError:
            continue
        if not _problems(second, alt):
            second.warnings.insert(0, f"the first analysis was not a standing body ({problem}); the scan "
                                      f"was analysed again on a proxy {how}")
            second.timings_s["total"] = time.perf_counter() - t0
            return second
    return None


def _noted(result, warning):
    """``result`` with ``warning`` (if any) first among its warnings."""
    if warning:
        result.warnings.insert(0, warning)
    return result


def _retry_proxies(prep, pp):
    """The other proxies a decimated body's analysis may be tried again on: ``[(params,
    description)]``.  First, when its clustering assigned the cells on the raw positions
    (the body did not measure rough), the same clustering on the smoothed copy (a tear the
    roughness test missed); then the clusterings to ``RETRY_UNIFORM_FRACTIONS`` of its
    vertices; a small body (``RETRY_UNDECIMATED_FACTOR``) last on itself."""
    if prep is None or not prep.decimated or prep.body_V is None:
        return []
    out = []
    n = len(prep.body_V)
    if pp.cluster_smoothing > 0 and uniform_target(n, pp) and not prep.cells_smoothed:
        out.append((replace(pp, cluster_noise_ratio=0.0),
                    "clustered with its cells assigned on a smoothed copy of the body"))
    for frac in RETRY_UNIFORM_FRACTIONS:
        alt = replace(pp, uniform_max_fraction=frac)
        if uniform_target(n, alt):  # (else not clustered either way: no other proxy)
            out.append((alt, f"clustered to at most {frac:.2f} of its vertices"))
    if n <= RETRY_UNDECIMATED_FACTOR * pp.proxy_vertices:
        out.append((replace(pp, proxy_margin=float("inf")), "that is the body itself, not decimated"))
    return out


def _problems(result, params):
    """Reasons why a result is no standing body (empty if it is), by the limits of
    ``params.joints.plausibility``."""
    from .joints import JointParams, implausible

    return implausible(result.joints.joints, result.prepared.frame.stature_m,
                       (params.joints or JointParams()).plausibility)


def _extract_once(V, F, params, progress, base=None):
    """One run of the stages (see :func:`extract`); ``base``: the body as an earlier
    run prepared it, of which only the proxy is built again (``rebuild_proxy``)."""
    t0 = time.perf_counter()
    result = ExtractionResult(prepared=None)
    if base is None:
        prep = _stage(result, "prepare", lambda: prepare(V, F, params.prepare), progress, 0.0)
    else:
        prep = _stage(result, "prepare", lambda: rebuild_proxy(base, params.prepare), progress, 0.0)
    result.prepared = prep
    try:
        return _analyse(result, prep, params, progress, t0)
    except SkelexError as exc:
        exc.prepared = prep  # (extract may try another proxy of the same body)
        raise


def _analyse(result, prep, params, progress, t0):
    """The stages after :func:`core.prepare.prepare`, filling ``result``."""
    result.warnings.extend(prep.warnings)
    pV, pF = prep.proxy_V, prep.proxy_F
    # Tailor's sphere curves, Plumber's tubes and the joints' sections are measured on
    # the denoised proxy (scanner noise lengthens the curves and wrinkles the
    # sections); the part annotation keeps the proxy's own positions (same vertices)
    pS = prep.proxy_V_smooth
    from . import annotate as _annotate
    from . import joints as _joints
    from . import plumber as _plumber
    from . import skeleton as _skeleton
    from . import tailor as _tailor

    tp = params.tailor if params.tailor is not None else _tailor.TailorParams(
        sample_spacing=TAILOR_SAMPLE_SPACING, sample_tiers=TAILOR_SAMPLE_TIERS)
    result.tailor = _stage(result, "tailor", lambda: _tailor.tailor(pS, pF, params=tp), progress, 0.1)
    seg = _stage(result, "plumber", lambda: _plumber.segment(pS, pF, result.tailor, params.plumber), progress, 0.4)
    result.segmentation = seg
    ann = _stage(result, "annotate", lambda: _annotate.annotate(pV, pF, seg, params.annotate), progress, 0.6)
    result.annotation = ann
    result.warnings.extend(getattr(ann, "warnings", []))
    fine = fine_surface(prep) if prep.decimated else None
    js = _stage(result, "joints", lambda: _joints.find_joints(pS, pF, result.tailor, ann, params.joints,
                                                              fine=fine), progress, 0.7)
    result.joints = js
    result.warnings.extend(getattr(js, "warnings", []))
    skel = _stage(result, "skeleton", lambda: _skeleton.build_skeleton(js), progress, 0.9)
    result.warnings.extend(getattr(skel, "warnings", []))
    # back to the input: parts per input vertex, positions in input coordinates
    parts = np.asarray(ann.parts)[prep.proxy_of_input].astype(np.int64)
    parts[~prep.body_mask] = -1
    result.parts = parts
    result.part_names = list(ann.part_names)
    result.skeleton = skel.transformed(prep.frame.to_input)
    result.warnings = list(dict.fromkeys(result.warnings))  # stages may repeat a warning
    result.timings_s["total"] = time.perf_counter() - t0
    if progress is not None:
        progress(1.0, "done")
    return result


#: (relative to s^2) How far A.T @ A may be from s^2 I for a similarity: a stored transform's float32 round-off.
SIMILARITY_TOLERANCE = 1e-5


def similarity_scale(matrix, tol=SIMILARITY_TOLERANCE):
    """The scale ``s`` of an affine ``(4, 4)`` (or ``(3, 4)``) matrix ``[[A, t], [0, 1]]``
    whose ``A`` is ``s`` times a rotation or mirror (``A.T @ A == s**2 I`` to ``tol``
    relative, float32 round-off of a stored transform included), else ``None``."""
    A = np.asarray(matrix, dtype=np.float64)[:3, :3]
    G = A.T @ A
    s2 = float(np.trace(G)) / 3.0
    if not (np.isfinite(s2) and s2 > 0) or np.abs(G - s2 * np.eye(3)).max() > tol * s2:
        return None
    return float(np.sqrt(s2))


#: Names of units of :attr:`core.prepare.BodyFrame.units` by metres per unit.
_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}

#: (natural log of metres per unit) A mapped frame takes the unit name this close to its scale, else keeps its own.
UNIT_NAME_TOLERANCE = 0.01


def mapped_result(result, matrix):
    """``result`` of the analysis of ``V`` as the result for ``V @ A.T + t`` (``matrix``
    ``(4, 4)`` = ``[[A, t], [0, 1]]``, a similarity: :func:`similarity_scale`): the
    skeleton and the body frame (``prepared.frame``, ``prepared.V_input``) mapped, the
    analysis itself (canonical frame: proxy, parts, joints) unchanged.  Used by the
    add-on, which analyses a Blender object's stored coordinates (the numbers the
    command line reads from the file) and rigs it in world space.

    Raises
    ------
    SkelexError
        ``matrix`` is no similarity (the body would be sheared or stretched).
    """
    M = np.asarray(matrix, dtype=np.float64)
    s = similarity_scale(M)
    if s is None:
        raise SkelexError("the object's transform stretches or shears the mesh; apply its scale "
                          "(Object > Apply > Scale) or rig it without a non-uniform scale.")
    A, t = M[:3, :3], M[:3, 3]
    fr = result.prepared.frame
    # canonical = mpu * R (p - o) for p = A^-1 (w - t): mpu/s * (s R A^-1) (w - (A o + t))
    R = s * (fr.rotation @ np.linalg.inv(A))
    mpu = fr.metres_per_unit / s
    units = min(_UNITS, key=lambda u: abs(np.log(_UNITS[u] / mpu)))
    frame = replace(fr, left=R[0], up=R[1], front=R[2], metres_per_unit=mpu, origin=A @ fr.origin + t,
                    units=units if abs(np.log(_UNITS[units] / mpu)) < UNIT_NAME_TOLERANCE else fr.units)
    prep = result.prepared
    V_input = None if prep.V_input is None else np.asarray(prep.V_input, np.float64) @ A.T + t
    out = replace(result, prepared=replace(prep, frame=frame, V_input=V_input),
                  warnings=list(result.warnings), timings_s=dict(result.timings_s))
    if result.skeleton is not None:
        out.skeleton = result.skeleton.transformed(lambda P: P @ A.T + t)
    return out
