"""Never a confident wrong rig: joints that fail the final plausibility check are refused
(issue 27), unless the caller asks for the best attempt; the analysis reads the vertices
as Blender stores them, in float32 (issue 24)."""
import json

import numpy as np
import pytest
import trimesh

from animal_shapes import tailed_creature
from bodies import body_path, load_body
from core import pipeline
from core.cli import extract_main
from core.errors import SkelexError


@pytest.fixture(scope="module")
def creature():
    return tailed_creature()


@pytest.fixture(scope="module")
def creature_ply(creature, tmp_path_factory):
    p = tmp_path_factory.mktemp("creature") / "creature.ply"
    trimesh.Trimesh(*creature, process=False).export(p)
    return p


def test_a_creature_whose_tail_is_taken_for_an_arm_is_refused(creature):
    with pytest.raises(SkelexError) as info:
        pipeline.extract(*creature)
    msg = str(info.value)
    assert "final plausibility check" in msg and "upper arms differ in length" in msg, msg
    assert "\n" not in msg
    assert info.value.implausible is True


def test_the_best_attempt_when_asked_for_is_marked_implausible(creature):
    r = pipeline.extract(*creature, allow_implausible=True)
    assert r.plausible is False
    doc = r.to_json()
    assert doc["plausible"] is False and len(doc["joints"]) > 20
    assert r.warnings[-1].startswith("the joints fail the final plausibility check: the upper arms differ")


def test_a_standing_body_is_plausible():
    V, F, _, _ = load_body("dev01_m_avg_A")
    r = pipeline.extract(V, F)
    assert r.plausible is True and r.to_json()["plausible"] is True
    assert not any("plausibility" in w for w in r.warnings)


def test_the_command_line_refuses_it_in_one_line(creature_ply, tmp_path, capsys):
    out = tmp_path / "out.json"
    rc = extract_main([str(creature_ply), "-o", str(out), "--labels", str(tmp_path / "l.npy"), "-q"])
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and err.startswith("skelex: error: the joints found are not")
    assert "upper arms differ" in err and "--force" in err and "Traceback" not in err
    assert not out.exists() and not (tmp_path / "l.npy").exists()


def test_force_writes_the_best_attempt_with_plausible_false(creature_ply, tmp_path, capsys):
    out = tmp_path / "out.json"
    rc = extract_main([str(creature_ply), "-o", str(out), "--force", "-q"])
    err = capsys.readouterr().err
    assert rc == 0
    doc = json.load(open(out))
    assert doc["plausible"] is False and "l_elbow" in doc["joints"]
    assert any(w.startswith("the joints fail the final plausibility check") for w in doc["warnings"])
    assert err.count("skelex: warning:") == 1 and "plausible" in err


def test_the_analysis_reads_float32_as_blender_stores_it():
    """dev03's OBJ read in float64 and the float32 rounding Blender's importer stores are
    one input: the same skeleton, parts and warnings to the bit (before, 0.003 cm apart)."""
    from core import mesh_io

    V, F = mesh_io.load_mesh(body_path("dev03_f_avg_A"))
    V32 = V.astype(np.float32).astype(np.float64)
    assert not np.array_equal(V, V32)
    a, b = pipeline.extract(V, F), pipeline.extract(V32, F)
    assert np.array_equal(a.skeleton.positions, b.skeleton.positions)
    assert np.array_equal(a.parts, b.parts) and a.warnings == b.warnings
    assert np.array_equal(a.prepared.V_input, V32)


def test_far_coordinates_are_analysed_as_given_with_a_warning():
    V, _, _, _ = load_body("dev01_m_avg_A")
    same, why = pipeline.as_stored(V)           # a float32 PLY: already as stored
    assert why is None and np.array_equal(same, V)
    far = V + [20000.0, 0.0, 0.0]               # 20 km off: float32 steps of 2 mm
    kept, why = pipeline.as_stored(far)
    assert kept is far and "far from the origin" in why
    near = V + [3.0, 0.0, 0.0]
    q, why = pipeline.as_stored(near)
    assert why is None and np.array_equal(q, near.astype(np.float32))
    # not arrays of points: left to the validation's message
    assert pipeline.as_stored([[0.0, np.nan, 0.0]])[1] is None
    with pytest.raises(SkelexError):
        pipeline.extract(np.array([[0.0, 0, 0], [1, 0, 0], [0, np.inf, 0]]), np.array([[0, 1, 2]]))
