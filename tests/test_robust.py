"""Scan defects and frame changes must not move the rig (issue: real scans and bad input).

A clean dev body is degraded programmatically (fixed seeds: normal noise, holes
at the head top and soles, flipped faces, unwelded seams, debris, a floor
fragment) and re-expressed in mm, Z-up, yawed and off-origin.
"""
import os
import sys

import pytest

from conftest import ROOT

sys.path.insert(0, os.path.join(ROOT, "scripts"))
import robustness  # noqa: E402

BODIES = ["dev01_m_avg_A", "dev08_m_old_thin_A"]


@pytest.fixture(scope="module", params=BODIES)
def figures(request):
    import bodies

    bodies.manifest()  # skips without the ground-truth bodies
    r = robustness.run(request.param)
    assert "error" not in r, r.get("error")
    return r


def test_degraded_body_keeps_its_joints(figures):
    assert figures["degraded_cm"] <= 2.0
    assert figures["degraded_cm"] - figures["clean_cm"] <= 0.5


def test_units_up_axis_and_yaw_do_not_move_joints(figures):
    assert figures["frame_shift_cm"] <= 1.0
