"""Analytic non-humans that get through the annotation to the final plausibility check
(shared by ``test_refusal.py`` and the Blender tests)."""
import numpy as np

from shapes import capsule_sdf, sdf_mesh


def tailed_creature(h=0.02):
    """A creature 1.8 m tall standing on two legs, with a head, one arm hanging at 45
    degrees and a long tail rising from its lower back: closed, outward-oriented mesh
    ``V (n, 3), F (m, 3)`` in the canonical frame (+Y up, facing +Z).  Five limbs leave
    its trunk as a human's do, so the annotation takes the tail for the second arm; the
    joints found on it are no person's (its "upper arm" is five times the other)."""
    parts = [capsule_sdf((0, 0.95, 0), (0, 1.35, 0), 0.16),            # trunk
             capsule_sdf((0, 1.45, 0), (0, 1.58, 0), 0.05),            # neck
             capsule_sdf((0, 1.66, 0), (0, 1.70, 0), 0.10),            # head
             capsule_sdf((0.20, 1.42, 0), (0.62, 1.00, 0), 0.045),     # the one arm
             capsule_sdf((-0.05, 0.95, -0.12), (-0.5, 1.1, -0.4), 0.04)]  # the tail
    parts += [capsule_sdf((s * 0.09, 0.85, 0), (s * 0.12, 0.08, 0), 0.065) for s in (1, -1)]  # legs
    return sdf_mesh(lambda X: np.min(np.stack([f(X) for f in parts]), axis=0),
                    (-0.75, -0.02, -0.6), (0.75, 1.84, 0.3), h)
