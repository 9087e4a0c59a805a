"""What the compiled kernels (Numba) share: options, argument types and 3-vector helpers.

The kernels live beside their callers, one private module per sub-package that calls them
(``model/_kernels.py``, ``measures/_kernels.py``, ``laws/_kernels.py``), loaded on first use
through :mod:`._compiled`; a kernel module imports this module and the kernel modules of
earlier sub-packages only (the core's order, ``test/test_layers.py``).

Why compiled: a controller step evaluates a few hundred link-obstacle pairs (Panda with 64
spheres: 512) and contracts chain Hessians, with ~40 scalar operations per pair per formula.
Vectorised numpy spends almost all of that time in per-call overhead of ~150 tiny array
operations (~1 µs each, whatever the pair count); a compiled loop over pairs costs ~0.1 µs a
pair and one dispatch (~1 µs) a call. Measured on the paper arm (4 links, 2 obstacles), the
measure went from ~300 µs to ~5 µs and a whole controller step from ~620 µs to ~70 µs
(``bench/bench_controller.py``).

The public modules (:mod:`.measures.collidability`, :mod:`.model.hessian`,
:mod:`.measures.manipulability`, :mod:`.laws.pseudoinverse`, ...) keep their documented
formulas, validation and result types; they call the kernels, which are written as plain scalar
loops over the same expressions (3-vectors as tuples, so nothing is allocated per pair). The
tests compare them with straightforward numpy references written in the test files.

Conventions: every kernel takes C-contiguous float64 arrays and writes its array results into
output arrays the caller allocates; the signatures are explicit, so a mismatching argument
raises ``TypeError`` instead of compiling a new specialisation in the middle of a control loop
(the wrappers convert such arguments and retry, :func:`._compiled.call_kernel`). Floating point
follows IEEE (no fastmath) and numpy's error model (division by zero gives inf/nan, no
exception). The helpers here are compiled into the kernels that call them (not cached on their
own): Numba's cache does not see a change in them (:mod:`._compiled` then drops the kernels'
cache).
"""

from __future__ import annotations

import math

from numba import float64, njit, types

__all__ = [
    '_OPTIONS',
    '_M',
    '_T3',
    '_V',
    '_IM',
    '_IT3',
    '_IV',
    '_helper',
    '_add',
    '_sub',
    '_scl',
    '_div',
    '_mul',
    '_ediv',
    '_dot',
    '_norm',
    '_cross',
    '_rot',
    '_rot_t',
    '_col',
]

_OPTIONS = {'cache': True, 'nogil': True, 'error_model': 'numpy'}

# Outputs (writeable) and inputs (read-only types, which accept writeable arrays too).
_M = float64[:, ::1]
_T3 = float64[:, :, ::1]
_V = float64[::1]
_IM = types.Array(float64, 2, 'C', readonly=True)
_IT3 = types.Array(float64, 3, 'C', readonly=True)
_IV = types.Array(float64, 1, 'C', readonly=True)


def _helper(function):
    """A small function compiled into its callers (not cached on its own)."""
    return njit(nogil=True, error_model='numpy')(function)


# --- 3-vectors as tuples ------------------------------------------------------------------------


@_helper
def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@_helper
def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@_helper
def _scl(s, a):
    return (s * a[0], s * a[1], s * a[2])


@_helper
def _div(a, s):
    return (a[0] / s, a[1] / s, a[2] / s)


@_helper
def _mul(a, b):
    return (a[0] * b[0], a[1] * b[1], a[2] * b[2])


@_helper
def _ediv(a, b):
    return (a[0] / b[0], a[1] / b[1], a[2] / b[2])


@_helper
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@_helper
def _norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@_helper
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@_helper
def _rot(R, x):
    """R x."""
    return (
        R[0, 0] * x[0] + R[0, 1] * x[1] + R[0, 2] * x[2],
        R[1, 0] * x[0] + R[1, 1] * x[1] + R[1, 2] * x[2],
        R[2, 0] * x[0] + R[2, 1] * x[1] + R[2, 2] * x[2],
    )


@_helper
def _rot_t(R, x):
    """R^T x."""
    return (
        R[0, 0] * x[0] + R[1, 0] * x[1] + R[2, 0] * x[2],
        R[0, 1] * x[0] + R[1, 1] * x[1] + R[2, 1] * x[2],
        R[0, 2] * x[0] + R[1, 2] * x[1] + R[2, 2] * x[2],
    )


@_helper
def _col(M, k):
    """Column k of a (3, n) matrix."""
    return (M[0, k], M[1, k], M[2, k])
