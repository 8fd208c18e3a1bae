"""Real spherical harmonics of order 2 (9 coefficients), for numpy and Dr.Jit alike.

The functions use arithmetic only, so they take numpy arrays on the host (octree
build) and Dr.Jit arrays on the device (gather). Basis and sign convention follow
Sloan, "Stupid spherical harmonics tricks" (2008): index k = l (l + 1) + m.
"""

import math

SH_COEFFS = 9

#: Y_lm(w) = SH_NORM[k] * polynomial_k(x, y, z)
_C0 = 0.5 * math.sqrt(1.0 / math.pi)
_C1 = math.sqrt(3.0 / (4.0 * math.pi))
_C2 = 0.5 * math.sqrt(15.0 / math.pi)
_C20 = 0.25 * math.sqrt(5.0 / math.pi)
_C22 = 0.25 * math.sqrt(15.0 / math.pi)

#: Zonal factors A_l of the clamped cosine max(0, n.w) (Ramamoorthi & Hanrahan 2001):
#: max(0, n.w) ~= sum_lm A_l Y_lm(n) Y_lm(w).
CLAMPED_COSINE_BAND = (math.pi, 2.0 * math.pi / 3.0, math.pi / 4.0)
_BAND_OF = (0, 1, 1, 1, 2, 2, 2, 2, 2)


def sh_basis(x, y, z):
    """The 9 basis functions at unit direction (x, y, z); returns a list."""
    return [_C0 + 0.0 * x,
            _C1 * y, _C1 * z, _C1 * x,
            _C2 * x * y, _C2 * y * z, _C20 * (3.0 * z * z - 1.0), _C2 * x * z,
            _C22 * (x * x - y * y)]


def clamped_cosine_sh(x, y, z):
    """Coefficients of w -> max(0, n.w) for the unit normal n = (x, y, z); a list of 9."""
    return [CLAMPED_COSINE_BAND[_BAND_OF[k]] * b for k, b in enumerate(sh_basis(x, y, z))]


def sh_eval(coeffs, x, y, z):
    """Evaluates sum_k coeffs[k] Y_k at the unit direction (x, y, z)."""
    basis = sh_basis(x, y, z)
    value = coeffs[0] * basis[0]
    for k in range(1, SH_COEFFS):
        value = value + coeffs[k] * basis[k]
    return value
