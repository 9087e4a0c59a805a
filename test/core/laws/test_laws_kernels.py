"""The laws' compiled kernels (core/laws/_kernels.py) against plain references.

The one-sided Jacobi SVD of the damped pseudoinverse against LAPACK's (numpy).
"""

import numpy as np

from collidability_ros.core.laws.pseudoinverse import damped_pseudoinverse


def test_jacobi_singular_values_match_lapack():
    rng = np.random.default_rng(13)
    for m, n in ((1, 3), (2, 2), (3, 3), (3, 7), (3, 9), (6, 7)):
        for scale in (1.0, 1e-6):
            J = rng.normal(size=(m, n)) * np.r_[1.0, np.full(m - 1, scale)][:, None]
            p = damped_pseudoinverse(J, threshold=1e-9, max_damping=1e-9)
            want = np.linalg.svd(J, compute_uv=False)
            np.testing.assert_allclose(p.singular_values, want, rtol=1e-12)
            np.testing.assert_allclose(p.J_pinv, np.linalg.pinv(J), rtol=1e-8, atol=1e-10)
