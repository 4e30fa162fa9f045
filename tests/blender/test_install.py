"""The built linux zip installs into the bpy module and registers (temporary user resources)."""
import glob
import os
import socket
import subprocess
import sys

import pytest

pytest.importorskip("bpy")

from blender_helpers import ROOT  # noqa: E402


def _online():
    try:
        socket.create_connection(("pypi.org", 443), timeout=3).close()
        return True
    except OSError:
        return False


@pytest.fixture(scope="module")
def linux_zip(tmp_path_factory):
    zips = glob.glob(os.path.join(ROOT, "dist", "skelex-*-linux_x64.zip"))
    if not zips:
        if not _online():
            pytest.skip("no built zip and no network to download the wheels")
        out = tmp_path_factory.mktemp("dist")
        subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "build_extension.py"),
                        "--platforms", "linux-x64", "--out", str(out),
                        "--build-dir", str(out / "build")], check=True, timeout=900)
        zips = glob.glob(str(out / "skelex-*-linux_x64.zip"))
    return zips[0]


def test_zip_installs_and_registers(linux_zip, tmp_path):
    p = subprocess.run([sys.executable, os.path.join(os.path.dirname(__file__), "install_check.py"),
                        linux_zip, str(tmp_path / "user")], capture_output=True, text=True, timeout=600)
    out = p.stdout
    assert p.returncode == 0, (out + p.stderr)[-3000:]
    assert "ENABLED ['bl_ext.user_default.skelex']" in out
    assert "OPERATOR SKELEX_OT_rig_scan" in out and "PANEL True" in out
    core_line = [line for line in out.splitlines() if line.startswith("CORE")][0]
    assert str(tmp_path) in core_line  # the installed copy, not the repository's
