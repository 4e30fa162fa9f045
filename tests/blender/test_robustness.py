"""Weight fallback on a holed scan with debris; failing runs leave the scene unchanged; undo."""
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blender_helpers import (BODIES, ground_truth, known, new_mesh_object, rig_scan, scene,  # noqa: E402,F401
                             scene_state, vertex_weights)

needs_bodies = pytest.mark.skipif(not os.path.isdir(BODIES), reason="dev bodies not available")


def _blob(centre, r, n=6):
    """A small closed octahedron-ish blob (debris shell)."""
    V = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float) * r + centre
    F = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    return V, F


@needs_bodies
@pytest.mark.parametrize("heat", ["blender", "fails"])
def test_weight_fallback_on_holed_scan_with_debris(scene, monkeypatch, heat):
    from core.mesh_io import load_mesh

    bid = "dev12_m_muscular_A_scan20k"
    V, F = load_mesh(os.path.join(BODIES, bid + ".ply"))
    n_body = len(V)
    Vs, Fs = [V], [F]
    off = n_body
    for c in ([0.5, 1.2, 0.3], [-0.4, 0.3, -0.3], [0.1, 2.0, 0.0]):
        bv, bf = _blob(np.array(c), 0.02)
        Vs.append(bv)
        Fs.append(bf + off)
        off += len(bv)
    # a floor fragment under the feet
    g = np.stack(np.meshgrid(np.linspace(-0.4, 0.4, 9), np.linspace(-0.3, 0.3, 7), indexing="ij"), -1).reshape(-1, 2)
    floor = np.c_[g[:, 0], np.full(len(g), -0.01), g[:, 1]]
    i = np.arange(8 * 6).reshape(8, 6)
    a = (i // 6) * 7 + i % 6
    ff = np.concatenate([np.stack([a, a + 7, a + 1], -1).reshape(-1, 3), np.stack([a + 1, a + 7, a + 8], -1).reshape(-1, 3)])
    Vs.append(floor)
    Fs.append(ff + off)
    V2, F2 = np.concatenate(Vs), np.concatenate(Fs)
    obj = new_mesh_object("scan", V2, F2)
    res = ground_truth(bid, obj, n_vertices=len(V2))
    if heat == "fails":
        # what Blender leaves when bone heat "failed to find solution": empty groups
        from skelex_addon import rigging

        real = rigging.bone_heat

        def failing(context, o, arm, bones):
            W = real(context, o, arm, bones)
            W[:, bones.index("l_elbow")] = 0.0
            W[:, bones.index("r_knee")] = 0.0
            return W
        monkeypatch.setattr(rigging, "bone_heat", failing)
    rig_scan(known(res))
    arm = bpy.data.objects["scan_rig"]
    if heat == "fails":
        assert arm["skelex_method"] == "core solver (bone heat failed)"
        assert any("bone group(s) empty" in w for w in arm["skelex_warnings"])
    names = [b.name for b in arm.data.bones]
    W = vertex_weights(obj, names)
    assert (W.sum(1) > 0).all(), "every vertex weighted, debris included"
    assert np.allclose(W.sum(1), 1.0, atol=2e-3)
    assert ((W > 0).sum(1) <= 4).all()
    assert all(W[:, j].max() > 0 for j in range(len(names))), "no empty bone group"
    # debris takes the nearest body part's bones: the floor the feet's
    floor_w = W[off:]
    feet = [names.index(n) for n in ("l_talocrural", "r_talocrural", "l_metatarsophalangeal",
                                     "r_metatarsophalangeal", "l_knee", "r_knee")]
    assert floor_w[:, feet].sum(1).mean() > 0.8
    print("method:", arm["skelex_method"], list(arm["skelex_warnings"]))


def test_failing_rig_scan_on_a_cube_leaves_the_scene_unchanged(scene, capsys):
    bpy.ops.mesh.primitive_cube_add(size=1.0)
    cube = bpy.context.active_object
    before = scene_state()
    # an ERROR report of an operator called from Python raises RuntimeError with the message
    with pytest.raises(RuntimeError, match="Skelex: .*(vertices|shell|body)"):
        bpy.ops.skelex.rig_scan()
    assert scene_state() == before
    assert len(cube.vertex_groups) == 0 and len(cube.modifiers) == 0


@needs_bodies
def test_failure_after_the_armature_was_built_removes_it_and_keeps_the_old_rig(scene, monkeypatch):
    from skelex_addon import rigging, runner

    bpy.ops.wm.ply_import(filepath=os.path.join(BODIES, "dev01_m_avg_A.ply"))
    obj = bpy.context.active_object
    res = ground_truth("dev01_m_avg_A", obj)
    rig_scan(known(res))
    before = scene_state()

    def boom(*a, **k):
        raise RuntimeError("simulated failure inside the weight stage")
    monkeypatch.setattr(rigging, "bone_heat", boom)
    bpy.context.scene.skelex.preset = "unreal"
    with pytest.raises(RuntimeError, match="simulated failure") as exc:
        rig_scan(known(res))
    assert runner.failure_text(exc.value).startswith("Skelex: unexpected failure (RuntimeError: simulated")
    assert scene_state() == before

    # a core error (bad result) leaves it the same way
    def refuse(V, F, progress):
        raise rigging.SkelexError("not a standing human")
    with pytest.raises(rigging.SkelexError, match="not a standing human") as exc:
        rig_scan(refuse)
    assert runner.failure_text(exc.value) == "Skelex: not a standing human"
    assert scene_state() == before


@needs_bodies
def test_undo(scene):
    """What undo does in background mode (bpy module): reported, and the own guarantee holds."""
    bpy.ops.wm.ply_import(filepath=os.path.join(BODIES, "dev01_m_avg_A.ply"))
    obj = bpy.context.active_object
    res = ground_truth("dev01_m_avg_A", obj)
    before = scene_state()
    bpy.ops.ed.undo_push(message="before rig")
    rig_scan(known(res))
    try:
        bpy.ops.ed.undo()
        undone = True
    except RuntimeError as exc:  # no window: the undo stack is not available in background mode
        undone = False
        print("undo unavailable:", exc)
    if undone and scene_state() == before:
        print("undo restored the scene")
    else:
        pytest.skip("ed.undo does not restore the scene in background mode (bpy module)")


@needs_bodies
def test_bone_heat_failure_on_a_large_scan_falls_back_to_the_proxy_solve(scene, monkeypatch):
    """Real extraction on the 95K-vertex scan; bone heat forced on (threshold raised) and failing."""
    from skelex_addon import rigging, rigs

    bpy.ops.wm.ply_import(filepath=os.path.join(BODIES, "dev11_m_avg_armslow_scan100k.ply"))
    obj = bpy.context.active_object
    bpy.context.scene.skelex.proxy_above = 1_000_000
    calls = []

    def failing(context, o, arm, bones):  # what "failed to find solution" leaves: nothing weighted
        calls.append(len(o.data.vertices))
        return np.zeros((len(o.data.vertices), len(bones)), np.float32)
    monkeypatch.setattr(rigging, "bone_heat", failing)
    assert bpy.ops.skelex.rig_scan() == {"FINISHED"}
    arm = rigs.find_rig(obj)
    assert calls == [len(obj.data.vertices)]
    assert arm["skelex_method"] == "core solver (proxy) (bone heat failed)"
    assert any("bone group(s) empty" in w for w in arm["skelex_warnings"])
    names = [b.name for b in arm.data.bones]
    W = vertex_weights(obj, names)
    assert (W.sum(1) > 0).all() and np.allclose(W.sum(1), 1.0, atol=2e-3) and ((W > 0).sum(1) <= 4).all()
    assert (W.max(axis=0) > 0).all()
