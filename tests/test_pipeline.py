"""Tests of core.pipeline: the second try on a decimated scan whose first analysis is
no standing body (the bundled sample body, subdivided so that it is decimated)."""
import os

import numpy as np
import pytest

from conftest import ROOT


@pytest.fixture(scope="module")
def large_sample():
    """The sample body (13K vertices) midpoint-subdivided once: 53K vertices, the same
    surface, analysed on a decimated proxy."""
    import trimesh

    from core.mesh_io import load_mesh

    V, F = load_mesh(os.path.join(ROOT, "samples", "sample_body.ply"))
    V, F = trimesh.remesh.subdivide(V, F)
    return np.asarray(V), np.asarray(F)


def test_an_implausible_first_analysis_is_tried_again_on_another_proxy(large_sample, monkeypatch):
    """The first result is declared implausible: extract analyses the scan again on a
    proxy whose clustering assigned its cells on the smoothed copy (the smooth sample was
    clustered on the raw positions), says so, and returns that (plausible) result; a
    plausible first result is returned as it is."""
    from core import joints, pipeline

    V, F = large_sample
    calls = []
    real = joints.implausible

    def first_fails(J, stature, limits=None):
        calls.append(1)
        return ["a test says the first one is wrong"] if len(calls) == 1 else real(J, stature, limits)

    monkeypatch.setattr(joints, "implausible", first_fails)
    r = pipeline.extract(V, F)
    assert len(calls) == 2
    assert r.prepared.decimated
    assert any("analysed again" in w and "smoothed copy" in w for w in r.warnings)
    assert np.isfinite(r.skeleton.positions).all()
    monkeypatch.setattr(joints, "implausible", real)
    r2 = pipeline.extract(V, F)
    assert not any("analysed again" in w for w in r2.warnings)


def test_a_refused_first_proxy_raises_the_first_error_when_no_retry_helps(large_sample, monkeypatch):
    """When every try is refused by a stage, the first try's error is what the user sees."""
    from core import annotate, pipeline
    from core.errors import SkelexError

    V, F = large_sample
    n = []

    def refuse(*a, **k):
        n.append(1)
        raise SkelexError(f"annotate: refused #{len(n)}")

    monkeypatch.setattr(annotate, "annotate", refuse)
    with pytest.raises(SkelexError, match="refused #1"):
        pipeline.extract(V, F)
    assert len(n) == 4  # the first proxy, the smoothed cells, the two fewer-cluster proxies


def test_an_implausible_undecimated_result_is_refused_or_returned_when_allowed(monkeypatch):
    """A body analysed as it is (no proxy to vary) is not analysed again; a failed
    plausibility check refuses it, or, when the caller allows it, is reported as a warning
    on a result marked implausible."""
    from core import joints, pipeline
    from core.errors import SkelexError
    from core.mesh_io import load_mesh

    V, F = load_mesh(os.path.join(ROOT, "samples", "sample_body.ply"))
    calls = []

    def always(J, stature, limits=None):
        calls.append(1)
        return ["a test says it is wrong"]

    monkeypatch.setattr(joints, "implausible", always)
    with pytest.raises(SkelexError, match="plausibility check fails: a test says it is wrong"):
        pipeline.extract(V, F)
    assert len(calls) == 1
    r = pipeline.extract(V, F, allow_implausible=True)
    assert not r.prepared.decimated and len(calls) == 2 and r.plausible is False
    assert any("plausibility check" in w and "a test says it is wrong" in w for w in r.warnings)


def test_tips_of_a_decimated_body_are_taken_on_its_own_surface(large_sample):
    """The subdivided sample is analysed on a decimated proxy, the sample itself is not:
    the hand and toe tips are still on the input's surface (the ends of the
    full-resolution caps, within 1.2 mm of an input vertex), and every tip, the crown
    included, and the balls of the feet (the widest foot sections, cut through the
    input) lie within 2.5 mm of the undecimated body's (the proxy's own extremal
    vertices were up to 4 mm away)."""
    from core import pipeline
    from core.mesh_io import load_mesh

    V0, F0 = load_mesh(os.path.join(ROOT, "samples", "sample_body.ply"))
    a = pipeline.extract(V0, F0)
    V, F = large_sample
    b = pipeline.extract(V, F)
    assert not a.prepared.decimated and b.prepared.decimated
    A = dict(zip(a.skeleton.names, a.skeleton.positions))
    B = dict(zip(b.skeleton.names, b.skeleton.positions))
    for n in ("l_hand_tip", "r_hand_tip", "l_forefoot_tip", "r_forefoot_tip"):
        assert np.min(np.linalg.norm(V - B[n], axis=1)) < 0.0012, n
    for n in ("skull_tip", "l_hand_tip", "r_hand_tip", "l_forefoot_tip", "r_forefoot_tip",
              "l_metatarsophalangeal", "r_metatarsophalangeal"):
        assert np.linalg.norm(A[n] - B[n]) < 0.0025, (n, np.linalg.norm(A[n] - B[n]))


def test_a_rebuilt_proxy_is_the_proxy_a_full_prepare_would_build(large_sample):
    """The second try keeps the frame and the body shell and builds only the proxy
    again: the proxy, its smoothed copy and the label transfer are those of a full
    ``prepare`` with the other clustering bound; a body that was not decimated has
    no proxy to rebuild (clear error)."""
    from dataclasses import replace

    from core.errors import SkelexError
    from core.prepare import PrepareParams, prepare, rebuild_proxy

    V, F = large_sample
    first = prepare(V, F)
    alt = replace(PrepareParams(), uniform_max_fraction=1.0 / 3.0)
    full, again = prepare(V, F, alt), rebuild_proxy(first, alt)
    assert first.decimated
    assert first.proxy_V.shape != again.proxy_V.shape or not np.array_equal(first.proxy_V, again.proxy_V)
    for name in ("proxy_V", "proxy_F", "proxy_V_smooth", "proxy_of_input", "V", "body_mask"):
        assert np.array_equal(getattr(full, name), getattr(again, name)), name
    assert again.warnings == full.warnings
    small = prepare(*load_sample())
    with pytest.raises(SkelexError, match="only a decimated"):
        rebuild_proxy(small, alt)


def load_sample():
    from core.mesh_io import load_mesh

    return load_mesh(os.path.join(ROOT, "samples", "sample_body.ply"))


def test_first_use_notice_names_the_kernels_not_yet_compiled_or_cached(tmp_path, monkeypatch):
    """The progress text tells of the one-off compilation: a kernel is pending until it is
    compiled, and a fresh import then finds it in numba's on-disk cache; kernels inlined
    into their callers are never pending."""
    import importlib

    from core.pipeline import FIRST_USE_NOTE, first_use_note, uncompiled_kernels

    (tmp_path / "skx_tmp_kernels.py").write_text(
        "from numba import njit\n\n\n"
        "@njit(cache=True, inline='always')\ndef helper(x):\n    return 2 * x\n\n\n"
        "@njit(cache=True)\ndef kernel(x):\n    return helper(x) + 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    mod = importlib.import_module("skx_tmp_kernels")
    try:
        assert uncompiled_kernels(mod) == ["kernel"]
        assert first_use_note(mod) == FIRST_USE_NOTE
        assert mod.kernel(1) == 3
        assert uncompiled_kernels(mod) == [] and first_use_note(mod) == ""
        mod = importlib.reload(mod)          # new dispatchers, as in a new process
        assert not mod.kernel.signatures and uncompiled_kernels(mod) == []
    finally:
        import sys
        sys.modules.pop("skx_tmp_kernels", None)


@pytest.mark.parametrize("which", ["sample", "large_sample"])
def test_the_same_mesh_in_another_order_gives_the_same_skeleton_and_parts(which, large_sample):
    """The bundled sample (analysed as it is: Tailor's vertex subset follows the vertex
    order) and its 53K subdivision (clustered and decimated: the decimation collapses
    edges in face order), given in another vertex and face order with every face's
    corners listed from another one: the same skeleton and the same part of every vertex,
    to the bit.  (In the file's order the proxy followed the input: the same 20K mesh
    reordered moved its worst joint 0.56 cm on average over 14 dev bodies, 1.65 at most.)"""
    from core import pipeline
    from core.mesh_io import load_mesh

    V, F = large_sample if which == "large_sample" else load_mesh(os.path.join(ROOT, "samples", "sample_body.ply"))
    rng = np.random.default_rng(11)
    pv = rng.permutation(len(V))
    new = np.empty(len(V), np.int64)
    new[pv] = np.arange(len(V))
    F2 = np.roll(new[F[rng.permutation(len(F))]], 2, axis=1)
    a, b = pipeline.extract(V, F), pipeline.extract(V[pv], F2)
    assert a.prepared.decimated == (which == "large_sample")
    assert np.array_equal(np.asarray(a.skeleton.positions), np.asarray(b.skeleton.positions))
    assert np.array_equal(a.parts[pv], b.parts)
    assert a.warnings == b.warnings


def test_the_plausibility_limits_come_from_the_joint_parameters():
    """extract refuses by JointParams.plausibility: the default limits pass the sample;
    an impossible minimum segment (half the stature) refuses it, and allow_implausible
    returns the attempt marked implausible with the reason."""
    from dataclasses import replace

    from core import mesh_io, pipeline
    from core.errors import SkelexError
    from core.joints import JointParams

    V, F = mesh_io.load_mesh(os.path.join(os.path.dirname(os.path.dirname(__file__)), "samples", "sample_body.ply"))
    assert pipeline.extract(V, F).plausible
    strict = JointParams()
    strict = replace(strict, plausibility=replace(strict.plausibility, min_segment=0.5))
    params = pipeline.Params(joints=strict)
    with pytest.raises(SkelexError) as err:
        pipeline.extract(V, F, params)
    assert getattr(err.value, "implausible", False)
    r = pipeline.extract(V, F, params, allow_implausible=True)
    assert not r.plausible and any("plausibility" in w for w in r.warnings)
