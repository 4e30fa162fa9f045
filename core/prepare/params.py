"""Parameters of mesh preparation (:func:`core.prepare.prepare`)."""
from dataclasses import dataclass


@dataclass(frozen=True)
class PrepareParams:
    """Parameters of mesh preparation.

    Attributes
    ----------
    min_stature_m, max_stature_m : float
        Plausible standing height of a person, metres; used to infer units
        (a standing adult is 1.4-2.1 m; children and margins widen it).
    proxy_vertices : int
        The analysis runs on a decimated proxy of about this many vertices
        when the body shell is larger than ``proxy_margin`` times it (labels
        are transferred back); a mesh barely larger is analysed as it is.
    proxy_margin : float
    uniform_factor : float
        A body shell larger than this many times ``proxy_vertices`` is first
        clustered to a uniform mesh of about that many times ``proxy_vertices``
        (:func:`cluster_decimate`), then decimated to the proxy: quadric
        decimation alone keeps the vertices where the input is detailed, so the
        proxy of a finely remeshed body would depend on the remeshing (the legs
        of a 1M-vertex body got 100 proxy vertices, against 650 from 20K).
    uniform_max_fraction : float
        The uniform clustering goes to at most this fraction of the body's vertices
        (1: to ``uniform_factor * proxy_vertices`` whenever the body is larger; the
        pipeline's second try on an implausible result uses 1/3, so that every cluster
        averages several scan vertices).
    cluster_smoothing : int
        Umbrella smoothing passes of the copy on which the uniform clustering assigns
        its cells (:func:`cluster_decimate`) when the body is rough at its own vertex
        spacing (``cluster_noise_ratio``): 1M-vertex remakes of dev bodies with 2 mm of
        vertex noise, limb error 1.88 -> 1.00 cm (dev17), 1.35 -> 0.95 (dev06), 1.63 ->
        1.33 (dev01); with 1 mm 0.80 / 0.86 / 1.16; 0 = off.
    cluster_noise_ratio : float
        The cells are assigned on the smoothed copy only when the body's roughness
        (:func:`surface_roughness`: median normal offset of a vertex from its
        neighbours' mean, in its edge lengths) exceeds this.  A clean dense mesh is
        near 0 (a 1M remake of a dev body: 0.00); 1M remakes with 0.1 / 0.2 / 0.3 / 0.5
        / 1 / 2 mm of noise measure 0.05 / 0.10 / 0.14 / 0.19 / 0.27 / 0.32.  At 0.3 mm
        the raw assignment tore dev06's 1M remake (limb error 5.67 cm, 0.86 smoothed).
        Only bodies above ``uniform_factor * proxy_vertices`` vertices are clustered:
        of the dev set, the 100K scans dev11 (0.055, raw) and dev13 (0.104, smoothed:
        limb error 1.2 -> 1.1 cm).  Applied to clean bodies too, the smoothed
        assignment moved the 1M remakes' skeletons away from their 20K versions (worst
        joint per body 0.75 -> 1.03 cm on average).
    max_vertices : int
        Refuse meshes larger than this (memory safety on small machines).
    frame_samples : int
        Area-uniform surface samples the frame is measured on (drawn in an order of the
        faces that does not depend on the input's order, :func:`_surface_samples`).
        With 12,000 the walking body's front came 1.8-5.2 degrees off over six seeds of
        the draw, the asymmetric scan's 1.0-3.1; with 24,000, 2.0-2.3 and 1.1-1.8 (the
        19 dev bodies: front error 0.76 -> 0.53 degrees on average, 5.2 -> 2.0 at most),
        for 50 ms more.
    symmetry_samples : int
        Points used for the left/right mirror-symmetry test of the frame.
    symmetry_quantile : float
    symmetry_median_weight : float
        The mirror error of a plane: this quantile of the distances from the mirrored
        samples to the surface (the part of the body that is symmetric: trunk, head),
        plus ``symmetry_median_weight`` of the median (weights ``1 - w`` and ``w``).
        With the median alone the swung legs and arms of a walking body and the pose of
        an asymmetric scan decided: over six vertex orders of each dev body the front
        was up to 21 (walk) and 12 (asymmetric scan) degrees off, and one order of the
        walk turned 55 degrees and swapped its legs.  With the 0.4 quantile alone, at
        most 2.6 degrees, but the objective is flat about a long cylindrical trunk (a
        four-legged animal's plane ended 9 degrees off); with a fifth of the median,
        at most 3.4 degrees on the bodies, 3.2 on the animal.
    canonical_decimals : int
        Canonical coordinates (metres) are rounded to this many decimals (6: one
        micrometre), so that a body given in other units, up axis or yaw gives
        bit-identical analysis input.
    smooth_iterations : int
        Taubin smoothing passes (:func:`taubin_smooth`) giving the denoised copy of
        the proxy (``PreparedMesh.proxy_V_smooth``) that Tailor, Plumber and the
        joints measure: scanner noise of a few millimetres along the normals
        lengthens the sphere intersection curves and wrinkles the limb sections;
        Taubin's two-step filter removes it without shrinking the body (3 mm noise:
        worst limb-joint shift 1.2 -> 0.6 cm on the dev bodies).  0 = off.
    """

    min_stature_m: float = 0.9
    max_stature_m: float = 2.5
    proxy_vertices: int = 12000
    proxy_margin: float = 1.25
    uniform_factor: float = 4.0
    uniform_max_fraction: float = 1.0
    cluster_smoothing: int = 2
    cluster_noise_ratio: float = 0.08
    max_vertices: int = 3_000_000
    frame_samples: int = 24000
    symmetry_samples: int = 800
    symmetry_quantile: float = 0.4
    symmetry_median_weight: float = 0.2
    canonical_decimals: int = 6
    smooth_iterations: int = 5
