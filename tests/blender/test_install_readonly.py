"""The installed extension works from a read-only folder: the kernel cache goes to the
extension's user folder (seeded from the zip's prebuilt caches), the warm-up thread runs,
and Rig Scan (modal engine and operator) rigs the sample; nothing is written into the
extension's own folder."""
import os
import shlex
import shutil
import subprocess

import pytest

pytest.importorskip("bpy")

from blender_helpers import ROOT, script_command  # noqa: E402
from test_install import linux_zip  # noqa: E402,F401 (fixture: a zip of the current tree)

CHECK = os.path.join(os.path.dirname(os.path.abspath(__file__)), "install_readonly_check.py")


def _read_only_command(folder, cmd):
    """``cmd`` with ``folder`` read-only: ``chmod -R a-w``, and for root (whom permissions do not
    stop) also a read-only bind mount in a private mount namespace."""
    subprocess.run(["chmod", "-R", "a-w", folder], check=True)
    if os.geteuid() != 0:
        return cmd
    if shutil.which("unshare") is None:
        pytest.skip("running as root without unshare: cannot make the folder read-only")
    q = " ".join(shlex.quote(c) for c in cmd)  # (a real Blender's command holds quotes)
    return ["unshare", "-m", "--propagation", "private", "sh", "-c",
            f"mount --bind '{folder}' '{folder}' && mount -o remount,ro,bind '{folder}' '{folder}' && exec {q}"]


def _files(folder):
    return sorted(os.path.relpath(os.path.join(d, f), folder) for d, _, fs in os.walk(folder) for f in fs + [""])


def test_read_only_extension_folder(linux_zip, tmp_path):  # noqa: F811
    user = str(tmp_path / "user")
    env = dict(os.environ, BLENDER_USER_RESOURCES=user)  # (a real Blender reads it when it starts)
    p = subprocess.run(script_command(CHECK, ["install", linux_zip, user]), capture_output=True, text=True, env=env,
                       timeout=600)
    assert p.returncode == 0, (p.stdout + p.stderr)[-3000:]
    ext = [ln.split(" ", 1)[1] for ln in p.stdout.splitlines() if ln.startswith("EXTDIR ")][0]
    before = _files(ext)
    cmd = _read_only_command(ext, script_command(CHECK, ["rig", user, os.path.join(ROOT, "samples",
                                                                                    "sample_body.ply")]))
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=900, env=env)
        after = _files(ext)
    finally:
        subprocess.run(["chmod", "-R", "u+w", ext])  # (so that pytest can remove tmp_path)
    out = p.stdout
    print(out)
    assert p.returncode == 0, (out + p.stderr)[-3000:]
    line = {ln.split(" ", 1)[0]: ln.split(" ", 1)[1] for ln in out.splitlines() if " " in ln}
    assert line["ENABLED"].startswith("True")
    # the cache is the extension's user folder, not its own; the shipped caches are found
    cache = line["CACHE"]
    assert cache.startswith(user) and not cache.startswith(ext + os.sep)
    assert os.path.isdir(cache) and any(f.endswith((".nbi", ".nbc")) for _, _, fs in os.walk(cache) for f in fs)
    shipped = os.path.join(ext, "kernels", "linux-x64")
    if os.path.isdir(shipped):
        assert line["SHIPPED"] == shipped
    assert line["CACHE_ERROR"] == "None"
    assert line["WARMUP"].startswith("ready") and line["PENDING"] == "[]"
    assert line["MODAL"].startswith("FINISHED None") and line["BONES"] == "24 bone heat"
    assert line["RIG"].startswith("{'FINISHED'}") and line["GROUPS"] == "24"
    assert after == before, "files were written into the extension's folder"
