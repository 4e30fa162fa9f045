"""The same mesh gives the same rig in Blender and on the command line (issue 24), and an
implausible result is refused in Blender too.

The command line reads the file in float64 and analyses it rounded to float32
(``pipeline.as_stored``); Blender's importers store that float32 rounding and put any axis
change in the object's transform, and Rig Scan analyses the stored coordinates
(``rigging.run_core``), then maps the result through ``matrix_world``.
"""
import os
import sys

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_helpers import BODIES, ROOT, new_mesh_object, scene, scene_state  # noqa: E402,F401

SAMPLE = os.path.join(ROOT, "samples", "sample_body.ply")
CASES = {
    "sample": SAMPLE,
    "dev03 (OBJ: decimal text, Y-up)": os.path.join(BODIES, "dev03_f_avg_A.obj"),
    "dev15 (mm, Z-up, yawed, off-origin)": os.path.join(BODIES, "dev15_f_avg_T_mm_zup.ply"),
    "dev12 (20K scan: decimated proxy)": os.path.join(BODIES, "dev12_m_muscular_A_scan20k.ply"),
}


def _canonical_joints(result):
    return {n: np.asarray(getattr(j, "position", j), np.float64) for n, j in result.joints.joints.items()}


@pytest.mark.parametrize("case", list(CASES))
def test_rig_scan_and_the_command_line_give_the_same_rig(scene, case):
    from core import mesh_io, pipeline
    from skelex_addon import operators, rigging

    path = CASES[case]
    if not os.path.isfile(path):
        pytest.skip(f"{path} not available")
    V, F = mesh_io.load_mesh(path)
    cli = pipeline.extract(V, F)

    obj = operators.import_scan(path, orient="AUTO")[0]
    M = np.array(obj.matrix_world, np.float64)
    assert pipeline.similarity_scale(M) is not None and not np.allclose(M, np.eye(4))  # stood up in metres
    # (the core solver on the proxy: the weights are not what is compared)
    rep = rigging.rig_object(bpy.context, obj, rigging.RigSettings(weights="CORE", proxy_above=1))
    blend = rep.result

    # the analysis itself is the same to the bit: proxy, parts, joints in the canonical frame
    assert np.array_equal(blend.prepared.proxy_V, cli.prepared.proxy_V)
    assert np.array_equal(blend.parts, cli.parts)
    a, b = _canonical_joints(blend), _canonical_joints(cli)
    assert a.keys() == b.keys() and all(np.array_equal(a[n], b[n]) for n in a)
    assert blend.warnings == cli.warnings
    # the rig's joints, taken back from world space to the file's coordinates
    A, t = M[:3, :3], M[:3, 3]
    back = (np.asarray(blend.skeleton.positions) - t) @ np.linalg.inv(A).T
    P = np.asarray(cli.skeleton.positions)
    assert list(blend.skeleton.names) == list(cli.skeleton.names)
    size = float(np.ptp(V, axis=0).max())
    assert np.abs(back - P).max() <= 1e-9 * size, np.abs(back - P).max() / size
    # and the armature's bones are where the world-space joints are (float32 bones)
    arm = rep.armature
    Mw = np.array(arm.matrix_world)
    world = dict(zip(blend.skeleton.names, np.asarray(blend.skeleton.positions)))
    heads = {bn.name: np.array(bn.head_local) @ Mw[:3, :3].T + Mw[:3, 3] for bn in arm.data.bones}
    for name, h in heads.items():
        if name in world:
            assert np.linalg.norm(h - world[name]) < 1e-5, name


def test_an_object_transform_that_is_no_similarity_is_analysed_in_world_space(scene):
    """Stretched by its object scale, the body Blender shows is analysed (world space)."""
    from core import mesh_io, pipeline
    from skelex_addon import rigging

    V, F = mesh_io.load_mesh(SAMPLE)
    S = np.diag([1.0, 1.0, 1.1, 1.0])
    obj = new_mesh_object("stretched", V, F, matrix=S.tolist())
    M = np.array(obj.matrix_world, np.float64)  # (float32 in Blender)
    assert pipeline.similarity_scale(M) is None
    rep = rigging.rig_object(bpy.context, obj, rigging.RigSettings(weights="CORE", proxy_above=1))
    world = pipeline.extract(V @ M[:3, :3].T + M[:3, 3], F)
    assert np.array_equal(np.asarray(rep.result.skeleton.positions), np.asarray(world.skeleton.positions))


def test_rig_scan_refuses_a_creature_whose_tail_is_taken_for_an_arm(scene):
    sys.path.insert(0, os.path.join(ROOT, "tests"))
    from animal_shapes import tailed_creature

    V, F = tailed_creature()
    obj = new_mesh_object("creature", V, F, matrix=[[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])
    bpy.context.view_layer.update()  # (the matrix as Blender evaluates it from the object's rotation)
    before = scene_state()
    # an ERROR report of an operator called from Python raises RuntimeError with its message
    with pytest.raises(RuntimeError, match="Skelex: the joints found are not those of a standing human "
                                           r"\(the final plausibility check fails: the upper arms differ"):
        bpy.ops.skelex.rig_scan()
    assert scene_state() == before
    assert len(obj.vertex_groups) == 0 and len(obj.modifiers) == 0 and obj.parent is None
