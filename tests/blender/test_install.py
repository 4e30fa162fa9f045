"""The built linux zip installs into the bpy module and registers (temporary user resources)."""
import glob
import os
import socket
import subprocess
import sys

import pytest

pytest.importorskip("bpy")

from blender_helpers import ROOT, blender_ext_tool, script_command  # noqa: E402


def _online():
    try:
        socket.create_connection(("pypi.org", 443), timeout=3).close()
        return True
    except OSError:
        return False


def _cached_linux_wheels():
    d = os.path.join(ROOT, "wheels")
    return os.path.isdir(d) and any("manylinux" in f and f.startswith("scipy") for f in os.listdir(d))


@pytest.fixture(scope="module")
def linux_zip(tmp_path_factory):
    """A zip of the CURRENT tree: built from the cached wheels (no network) when they are there."""
    if _cached_linux_wheels():
        out = tmp_path_factory.mktemp("dist")
        subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "build_extension.py"),
                        "--platforms", "linux-x64", "--no-download", "--out", str(out),
                        "--blender-ext", blender_ext_tool(),
                        "--build-dir", str(out / "build")], check=True, timeout=600, capture_output=True)
        return glob.glob(str(out / "skelex-*-linux_x64.zip"))[0]
    zips = glob.glob(os.path.join(ROOT, "dist", "skelex-*-linux_x64.zip"))
    if not zips:
        if not _online():
            pytest.skip("no built zip and no network to download the wheels")
        out = tmp_path_factory.mktemp("dist")
        subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "build_extension.py"),
                        "--platforms", "linux-x64", "--out", str(out), "--blender-ext", blender_ext_tool(),
                        "--build-dir", str(out / "build")], check=True, timeout=900)
        zips = glob.glob(str(out / "skelex-*-linux_x64.zip"))
    return zips[0]


def test_zip_installs_registers_and_rigs_the_sample(linux_zip, tmp_path):
    from gt_fixture import expected_parents

    sample = os.path.join(ROOT, "samples", "sample_body.ply")
    user = str(tmp_path / "user")
    p = subprocess.run(script_command(os.path.join(os.path.dirname(__file__), "install_check.py"),
                                      [linux_zip, user, sample]),
                       capture_output=True, text=True, timeout=600, env=dict(os.environ, BLENDER_USER_RESOURCES=user))
    out = p.stdout
    assert p.returncode == 0, (out + p.stderr)[-3000:]
    assert "ENABLED ['bl_ext.user_default.skelex']" in out
    assert "OPERATOR SKELEX_OT_rig_scan" in out and "PANEL True" in out
    core_line = [line for line in out.splitlines() if line.startswith("CORE")][0]
    assert str(tmp_path) in core_line  # the installed copy, not the repository's
    # Rig Scan of the installed extension on the sample body: its own code, a full rig
    assert str(tmp_path) in [line for line in out.splitlines() if line.startswith("RIGGING")][0]
    assert "IMPORT {'FINISHED'}" in out, out[-3000:]  # Import Scan works with the zip's wheels alone
    assert "RIG {'FINISHED'}" in out, out[-3000:]
    bones = eval([line for line in out.splitlines() if line.startswith("BONES")][0][6:])
    parent = dict(b.split("<") for b in bones)
    parent = {k: (v or None) for k, v in parent.items()}
    assert len(parent) == 24 and parent == expected_parents(list(parent))
    assert "METHOD bone heat" in out
    assert "UNWEIGHTED 0 " in out and "EMPTY_GROUPS 0" in out
    maxdev = float(out.split("MAXDEV ")[1].split()[0])
    assert maxdev < 2e-3
    assert "COLOURS ['skelex_part']" in out
