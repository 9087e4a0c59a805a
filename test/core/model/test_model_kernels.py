"""The model's compiled kernels (core/model/_kernels.py) against plain references.

The chain Hessian contractions against the (3, n, n) tensor of ``point_hessian``, which shares
no code with the kernels.
"""

import numpy as np

from collidability_ros.core.model.hessian import (
    hessian_along_left,
    jacobian_derivative_along,
    point_hessian,
)


def test_hessian_contractions_match_the_tensor():
    rng = np.random.default_rng(5)
    for n in (1, 4, 7):
        J_lin, J_ang = rng.normal(size=(2, 3, n)), rng.normal(size=(2, 3, n))
        v, y = rng.normal(size=n), rng.normal(size=3)
        H = point_hessian(J_lin, J_ang)  # (2, 3, n, n)
        np.testing.assert_allclose(
            jacobian_derivative_along(J_lin, J_ang, v), H @ v, rtol=1e-12, atol=1e-12
        )
        np.testing.assert_allclose(
            hessian_along_left(J_lin[0], J_ang[0], y),
            np.einsum('r,rjk->jk', y, H[0]),
            rtol=1e-12,
            atol=1e-12,
        )
