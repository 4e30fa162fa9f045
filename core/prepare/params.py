"""Parameters of mesh preparation (:func:`core.prepare.prepare`)."""
from dataclasses import dataclass


@dataclass(frozen=True)
class PrepareParams:
    """Parameters of mesh preparation (tuning history: docs/tuning/prepare_weights.md).

    The preparation is not part of Dellas et al.'s method (it starts from a clean body
    mesh); each value is given with the reason for it.

    Attributes
    ----------
    min_stature_m, max_stature_m : float
        Metres; the range of standing heights a unit may give (adults 1.4-2.1 m, widened for children).
    proxy_vertices : int
        Vertices; the analysis runs on a decimated proxy of about this size (bounds time and memory).
    proxy_margin : float
        Ratio; a body shell at most this many times ``proxy_vertices`` is analysed as it is.
    uniform_factor : float
        Ratio to ``proxy_vertices``; larger bodies are first clustered to this many proxies (density kept).
    uniform_max_fraction : float
        Fraction of the body's vertices the clustering keeps at most (the pipeline's second try uses 1/3).
    cluster_smoothing : int
        Umbrella passes of the copy the clustering assigns its cells on when the body is rough; 0 = off.
    cluster_noise_ratio : float
        Edge lengths; the :func:`surface_roughness` above which the cells are assigned on the smoothed copy.
    max_vertices : int
        Vertices; larger meshes are refused (memory safety on small machines).
    frame_samples : int
        Area-uniform surface samples the frame is measured on (the frame's spread over sample draws).
    symmetry_samples : int
        Samples of the left/right mirror test of the frame's refinement.
    symmetry_quantile : float
        Quantile (0-1) of the mirrored samples' distances to the surface: the symmetric part of a posed body.
    symmetry_median_weight : float
        Weight (0-1) of the median beside that quantile (keeps the objective from going flat about a trunk).
    canonical_decimals : int
        Decimals of canonical metres (6: 1 um), so other units, axes or yaw give bit-identical input.
    smooth_iterations : int
        Taubin passes (:func:`taubin_smooth`) of the denoised proxy copy the shape analysis measures; 0 = off.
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
