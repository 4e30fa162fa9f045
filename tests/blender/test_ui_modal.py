"""The modal Rig Scan in the real Blender 4.3 window (Debian trixie root, Xvfb): not part of
the default run (it needs root and the trixie root of scripts/trixie_root.sh); run it with

    SKELEX_UI=1 .venv/bin/python -m pytest -q -s -p no:cacheprovider tests/blender/test_ui_modal.py

Prints the measured figures (first Rig Scan after enabling, main-loop gaps, cancel latency) and
keeps a screenshot of the progress in out/ui/rig_scan_progress.png."""
import glob
import json
import os
import subprocess
import sys

import pytest

from blender_helpers import BODIES, ROOT  # noqa: E402

TRIXIE = os.path.join(ROOT, "scripts", "trixie_root.sh")
pytestmark = pytest.mark.skipif(
    not os.environ.get("SKELEX_UI") or os.geteuid() != 0 or not os.path.isfile(TRIXIE),
    reason="the real-Blender UI check runs with SKELEX_UI=1, as root, with scripts/trixie_root.sh")
SESSION = os.path.join(os.path.dirname(os.path.abspath(__file__)), "ui_modal_session.py")


@pytest.fixture(scope="module")
def zip_path(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "build_extension.py"), "--platforms", "linux-x64",
                    "--no-download", "--out", str(out), "--build-dir", str(out / "build")],
                   check=True, timeout=900, capture_output=True)
    return glob.glob(str(out / "skelex-*-linux_x64.zip"))[0]


def _session(zip_path, scan, work):
    work.mkdir(parents=True, exist_ok=True)
    user, out, shot = work / "user", work / "out.json", work / "shot"
    env = ["env", f"BLENDER_USER_RESOURCES={user}"]
    subprocess.run(["bash", TRIXIE, "run"] + env + [
        "blender", "-b", "--factory-startup", "--python-expr",
        "import bpy; bpy.context.preferences.view.show_splash = False; bpy.ops.wm.save_userpref()"],
        check=True, capture_output=True, timeout=300)
    png = os.path.join(ROOT, "out", "ui", "rig_scan_progress.png")
    os.makedirs(os.path.dirname(png), exist_ok=True)
    script = (f'blender --enable-event-simulate --window-geometry 0 0 1920 1080 --python "{SESSION}" -- '
              f'"{zip_path}" "{scan}" "{out}" "{shot}" > "{work}/blender.log" 2>&1 & pid=$!; '
              f'while kill -0 $pid 2>/dev/null; do '
              f'if [ -f "{shot}" ] && [ ! -f "{png}.tmp" ]; then import -window root "{png}.tmp.png" && '
              f'mv "{png}.tmp.png" "{png}" && touch "{png}.tmp"; fi; sleep 0.1; done; rm -f "{png}.tmp"')
    subprocess.run(["bash", TRIXIE, "run"] + env + ["xvfb-run", "-a", "-s", "-screen 0 1920x1080x24",
                                                    "sh", "-c", script], timeout=1200)
    log = (work / "blender.log").read_text(errors="replace") if (work / "blender.log").exists() else ""
    assert out.exists(), log[-3000:]
    return json.load(open(out)), log


@pytest.mark.parametrize("scan", ["sample", "dev12_m_muscular_A_scan20k"])
def test_modal_rig_scan_in_the_real_blender(zip_path, tmp_path, scan):
    path = (os.path.join(ROOT, "samples", "sample_body.ply") if scan == "sample"
            else os.path.join(BODIES, scan + ".ply"))
    if not os.path.isfile(path):
        pytest.skip(f"{path} not available")
    res, log = _session(zip_path, path, tmp_path / "s")
    print(json.dumps(res, indent=1))
    assert "error" not in res, log[-3000:]
    first = res["first_rig"]
    assert res["rig_return"] == ["RUNNING_MODAL"]
    assert first["runner"]["state"] == "FINISHED" and first["bones"] == 24
    assert any(s.startswith("analysing: tailor") for s in first["statuses"])
    # the modal loop keeps stepping while the worker analyses (bone heat, the one main-thread
    # stage, is not counted); the main loop's own figures are printed (on a 2-core host shared
    # with other work they depend on the load: median gap 0.03-0.65 s measured)
    assert first["runner"]["max_gap_s"] < 2.0 and first["runner"]["steps"] > 20, first
    c = res["cancel"]
    assert c["runner"]["state"] == "CANCELLED" and c["scene_unchanged"]
    assert c["operator_ended_s"] < 1.0 and c["worker_stopped_s"] < 10.0
