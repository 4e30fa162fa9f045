"""Import Scan's pre-check: Blender's importers never see a file the bpy-free reader refuses.

Every file of the hostile corpus (tests/hostile.py) goes through the add-on's
``operators.import_scan`` in this one process, with the importers recorded:
a file ``core.mesh_io.load_mesh`` refuses is refused with the same message and
no importer runs; the scene is unchanged.  Files Blender's importers would
crash on (PLY counts of 10^12), hang on (FIFOs, /dev/zero) or silently accept
(PLY index 2^31-1 or -1, OBJ index 0, STL NaN) are among them.
"""
import os
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

from blender_helpers import bpy, scene  # noqa: E402,F401

import hostile  # noqa: E402

SILENT_IN_BLENDER = ["ply_b_index_2p31m1.ply", "ply_b_index_neg1.ply", "obj_index_0.obj", "stl_b_nan.stl",
                     "ply_b_1e12_vertices.ply", "ply_b_1e8_faces.ply", "a_fifo.obj", "dev_zero.stl",
                     "gltf_img_dotdot.gltf", "gltf_node_cycle.glb", "glb_instancing_2000.glb",
                     "ply_a_truncated.ply", "obj_mtllib_dev_zero.obj"]


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    root = str(tmp_path_factory.mktemp("hostile_bpy"))
    return os.path.join(root, "scans"), hostile.build(root)


def test_refused_files_never_reach_an_importer(scene, corpus, monkeypatch):  # noqa: F811
    from core.errors import SkelexError
    from core.mesh_io import load_mesh, read_scan
    from skelex_addon import operators

    scans, cases = corpus
    called = []
    for ext, fn in list(operators.IMPORTERS.items()):
        monkeypatch.setitem(operators.IMPORTERS, ext, lambda p, fn=fn: (called.append(p), fn(p)))
    checked = 0
    for c in cases:
        path = os.path.join(scans, c.name)
        if os.path.splitext(c.name)[1] not in operators.IMPORTERS:
            continue
        try:  # the whole bpy-free reader; FBX (no core reader): the file, structure and reference checks
            (read_scan if c.name.endswith(".fbx") else load_mesh)(path)
            core_error = None
        except SkelexError as exc:
            core_error = str(exc)
        n_objects = len(bpy.data.objects)
        del called[:]
        if core_error is None:
            continue  # readable: imported in the rig runs (test_hostile.py)
        with pytest.raises(SkelexError) as info:
            operators.import_scan(path)
        assert str(info.value) == core_error, c.name
        assert called == [], f"{c.name}: an importer saw a refused file"
        assert len(bpy.data.objects) == n_objects
        checked += 1
    assert checked >= 95
    names = {c.name for c in cases}
    assert set(SILENT_IN_BLENDER) <= names


def test_a_correct_file_is_imported_and_its_images_not_packed(scene, corpus):  # noqa: F811
    from skelex_addon import operators

    scans, _ = corpus
    objs = operators.import_scan(os.path.join(scans, "gltf_ok_subfolder.gltf"))
    assert len(objs[0].data.vertices) == 13380
    assert all(img.packed_file is None for img in bpy.data.images)


def test_an_importer_failure_is_one_line(scene, tmp_path, monkeypatch):  # noqa: F811
    from core.errors import SkelexError
    from skelex_addon import operators

    p = tmp_path / "body.fbx"
    p.write_bytes(b"Kaydara FBX Binary  \x00\x1a\x00" + b"\xe8\x1c\x00\x00" + b"\x00" * 200)
    n = len(bpy.data.objects)
    with pytest.raises(SkelexError) as info:
        operators.import_scan(str(p))
    msg = str(info.value)
    assert "\n" not in msg and "Traceback" not in msg and "could not be read by Blender's importer" in msg
    assert len(bpy.data.objects) == n
