"""No flips under a micrometre of vertex noise (issue 24): a joint that jumped by
centimetres when the vertices moved by 1 um."""
import numpy as np

from bodies import load_body
from core import pipeline


def test_a_raised_arms_elbow_stays_put_under_1_um_of_noise():
    """dev22 raises its left arm 35 degrees above horizontal.  The provisional shoulder
    (the start of the upper segment that the elbow's proportion is measured from) came
    from the chest-wall rule, but with 1 um of noise the upper-arm line fitted to the
    first sections, still cut through the armpit junction, stood up nearly vertical; the
    rule refused it and the armpit loop's point 12 cm away was used: the elbow moved
    4.4 cm.  The arm's chord now stands in for such a line."""
    V, F, _, _ = load_body("dev22_m_tall_lean_asym")
    clean = pipeline.extract(V, F)
    noisy = pipeline.extract(V + np.random.default_rng(1).normal(0.0, 1e-6, V.shape), F)
    a = dict(zip(clean.skeleton.names, np.asarray(clean.skeleton.positions)))
    b = dict(zip(noisy.skeleton.names, np.asarray(noisy.skeleton.positions)))
    shift = {n: 100 * float(np.linalg.norm(a[n] - b[n])) for n in a}
    assert shift["l_elbow"] < 1.0, shift["l_elbow"]  # (4.45 cm before)
    assert max(shift.values()) < 2.5, max(shift, key=shift.get)
