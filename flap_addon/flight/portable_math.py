"""exp, sin and atan2 that give the same bits on every machine.

A flight is chaotic: one different last bit in a wing's target grows into another
flight within seconds, so a champion replays its recorded fitness only if every
number of its flight is computed the same way. numpy's own exp, sin and arctan2 are
not: on a CPU with AVX-512 they run vectorised kernels that round differently from
the C library the same numpy calls elsewhere (measured: the example champion reached
the target on one machine and missed it on another, same numpy, same MuJoCo).

exp and sin here are range reduction and fdlibm's polynomials written in numpy's
+, −, ×, ÷, rint and ldexp, which IEEE 754 defines to the bit; they are within 1 ulp
of the C library's result, sin 2 ulp for large angles (tests/engine/test_portable_math.py). atan2 runs the C
library's one element at a time: numpy's vectorised one also differed between two
memory alignments of the same numbers.
"""

import math

import numpy as np
from numpy.typing import NDArray

_LN2_HIGH = 6.93147180369123816490e-01  # ln 2 in 33 bits: k·_LN2_HIGH is exact for |k| < 2^20
_LN2_LOW = 1.90821492927058770002e-10
_EXP = (1.66666666666666019037e-01, -2.77777777770155933842e-03, 6.61375632143793436117e-05,
        -1.65339022054652515390e-06, 4.13813679705723846039e-08)
_EXP_CLIP = (-746.0, 710.0)  # beyond these exp is 0 or inf in double precision

_PIO2_1, _PIO2_2, _PIO2_3 = 1.57079632673412561417e+00, 6.07710050630396597660e-11, 2.02226624871116645580e-21
_PIO2_3_TAIL = 8.47842766036889956997e-32  # π/2 in 33-bit pieces: exact products for |k| < 2^20
_SIN = (-1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04,
        2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10)
_COS = (4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05,
        -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11)


def _horner(coefficients: "list[float] | tuple[float, ...]", z: NDArray[np.float64]) -> NDArray[np.float64]:
    """c[0]·z^(n-1) + … + c[n-1], highest power first."""
    result = np.full_like(z, coefficients[0])
    for coefficient in coefficients[1:]:
        result = result * z + coefficient
    return result


def _nearest_multiples(x: NDArray[np.float64], step_inverse: float) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """k = the integer nearest x/step, as a float and an int (0 where x is not finite)."""
    k = np.rint(x * step_inverse)
    k = np.where(np.isfinite(k), k, 0.0)
    return k, k.astype(np.int64)


def exp(x: "NDArray[np.float64] | float") -> NDArray[np.float64]:
    """e^x: 2^k · e^r with x = k·ln2 + r, |r| ≤ ln2/2, e^r by fdlibm's rational form."""
    x = np.clip(np.asarray(x, dtype=float), *_EXP_CLIP)
    k, exponent = _nearest_multiples(x, 1.0 / math.log(2.0))
    high, low = x - k * _LN2_HIGH, k * _LN2_LOW
    r = high - low
    t = r * r
    c = r - t * _horner(_EXP[::-1], t)
    result: NDArray[np.float64] = np.ldexp(1.0 - ((low - (r * c) / (2.0 - c)) - high), exponent)
    return result


def sin(x: "NDArray[np.float64] | float") -> NDArray[np.float64]:
    """sin x from x = k·π/2 + r, |r| ≤ π/4, and fdlibm's sin and cos kernels on r.

    Within 1 ulp for |x| < 2000 (a wing's phase in a 20 s flight), 2 ulp up to
    2^20·π/2; beyond, still the same bits everywhere, with an error that grows.
    """
    x = np.asarray(x, dtype=float)
    with np.errstate(invalid="ignore"):  # inf and nan give nan, as numpy's sin does
        return _sin(x)


def _sin(x: NDArray[np.float64]) -> NDArray[np.float64]:
    k, quadrant = _nearest_multiples(x, 2.0 / math.pi)
    r = ((x - k * _PIO2_1) - k * _PIO2_2) - k * _PIO2_3 - k * _PIO2_3_TAIL
    z = r * r
    sine = r + (z * r) * (_SIN[0] + z * _horner(_SIN[:0:-1], z))
    half = 0.5 * z
    one_minus_half = 1.0 - half
    cosine = one_minus_half + (((1.0 - one_minus_half) - half) + z * z * _horner(_COS[::-1], z))
    quadrant &= 3
    result: NDArray[np.float64] = np.where(quadrant % 2 == 0, sine, cosine) * np.where(quadrant < 2, 1.0, -1.0)
    return np.where(np.isfinite(x), result, np.nan)


def atan2(y: NDArray[np.float64], x: NDArray[np.float64]) -> NDArray[np.float64]:
    """atan2 from the C library, one element at a time."""
    return np.array(list(map(math.atan2, y.tolist(), x.tolist())), dtype=float)
