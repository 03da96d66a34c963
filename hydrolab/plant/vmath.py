"""Branch-free scalar math for the plant kernels, written so that LLVM can vectorise it.

The kernels' loops over parameter sets (:mod:`hydrolab.plant.lanes`) are vectorised by LLVM
only when their bodies contain no calls and no control flow it cannot turn into selects.
numba lowers ``math.log``/``math.exp`` to libm calls (no vector variants: the pip llvmlite has
no SVML), ``math.sqrt`` to a libm ``sqrt`` call, and ``a if c else b`` / ``max`` / ``and`` to
branches; any of them keeps a loop scalar. This module provides replacements:

* :func:`select` / :func:`select_int` — an LLVM ``select`` (both operands evaluated);
* :func:`data_ptr` — an array's data pointer (indexable; no reference counting);
* :func:`sqrt` — the ``llvm.sqrt.f64`` intrinsic (IEEE, correctly rounded: bitwise equal to
  libm's ``sqrt``);
* :func:`log` and :func:`exp` — polynomial evaluations after an exact range reduction
  through the IEEE-754 bit pattern (:func:`bits_of`, :func:`float_of`). Both are accurate to
  about 1 ulp over their stated domains (``tests/plant/test_vmath.py`` measures the error
  against libm on dense grids).

The scalar kernels use the same functions, so a set integrated in a vectorised batch and the
same set integrated alone give the same bits.

``log(x) = e ln 2 + 2 atanh(s)``, ``x = 2^e m``, ``m`` in ``[1/√2, √2)``, ``s = (m−1)/(m+1)``,
``|s| ≤ 0.1716``; the odd series of ``atanh`` to ``s^21`` (truncation < 1e-19 relative).
``exp(x) = 2^n exp(r)``, ``n = round(x / ln 2)``, ``r = x − n ln 2`` (Cody–Waite, two-part
``ln 2``), ``|r| ≤ 0.347``; Taylor to ``r^13`` (truncation < 5e-18 relative).

References
----------
W. J. Cody, W. Waite, *Software Manual for the Elementary Functions*, Prentice-Hall, 1980
(argument reduction with a split constant).
"""

from __future__ import annotations

import numba as nb
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

_jit_inline = nb.njit(cache=True, fastmath=False, error_model="numpy", inline="always")

LN2_HI = 6.93147180369123816490e-01  #: high part of ln 2 (its low 32 bits are zero)
LN2_LO = 1.90821492927058770002e-10  #: ln 2 − LN2_HI
INV_LN2 = 1.4426950408889634
SQRT2 = 1.4142135623730951
EXP_MIN = -708.0  #: :func:`exp` clamps its argument to [EXP_MIN, EXP_MAX] (normal results)
EXP_MAX = 709.0
_SHIFTER = 6755399441055744.0  # 1.5 * 2**52
_SHIFTER_BITS = 0x4338000000000000  # its bit pattern
_MANT = 0x000FFFFFFFFFFFFF
_ONE_BITS = 0x3FF0000000000000


@intrinsic
def bits_of(typingctx, x):
    """The IEEE-754 bit pattern of a float64 as an int64 (an LLVM ``bitcast``)."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))
    return types.int64(types.float64), codegen


@intrinsic
def float_of(typingctx, b):
    """The float64 whose IEEE-754 bit pattern is the int64 ``b`` (an LLVM ``bitcast``)."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())
    return types.float64(types.int64), codegen


@intrinsic
def sqrt(typingctx, x):
    """Square root through ``llvm.sqrt.f64`` (correctly rounded; NaN for x < 0)."""
    def codegen(context, builder, signature, args):
        fn = builder.module.declare_intrinsic("llvm.sqrt", [ir.DoubleType()])
        return builder.call(fn, [args[0]])
    return types.float64(types.float64), codegen


@intrinsic
def select(typingctx, c, a, b):
    """``a if c else b`` for float64 as an LLVM ``select`` (no branch; both are evaluated)."""
    def codegen(context, builder, signature, args):
        return builder.select(args[0], args[1], args[2])
    return types.float64(types.boolean, types.float64, types.float64), codegen


@intrinsic
def select_int(typingctx, c, a, b):
    """``a if c else b`` for int64 as an LLVM ``select``."""
    def codegen(context, builder, signature, args):
        return builder.select(args[0], args[1], args[2])
    return types.int64(types.boolean, types.int64, types.int64), codegen


@intrinsic
def data_ptr(typingctx, a):
    """The data pointer of a C-contiguous array as a ``CPointer`` (indexable like the array:
    ``data_ptr(P)[q]`` is ``P[q]``).

    The shared kernel functions take their parameter and option arrays this way: a pointer is
    a plain value, so the inlined functions pass it on without the reference counting an
    array argument costs (numba increfs an array at each inlined call and cannot prune the
    pairs across their branches: measured 1.5x slower per trajectory). The caller keeps the
    array alive.
    """
    if not (isinstance(a, types.Array) and a.layout == "C"):
        return None

    def codegen(context, builder, signature, args):
        return context.make_array(signature.args[0])(context, builder, args[0]).data
    return types.CPointer(a.dtype)(a), codegen


@_jit_inline
def fmax(a, b):
    """``max(a, b)`` without a branch (for non-NaN arguments)."""
    return select(a > b, a, b)


@_jit_inline
def fmin(a, b):
    """``min(a, b)`` without a branch (for non-NaN arguments)."""
    return select(a < b, a, b)


@_jit_inline
def log(x):
    """Natural logarithm of a positive, normal, finite float64 (about 1 ulp).

    Zero, negative, subnormal, infinite and NaN arguments give meaningless results (no
    checks: the callers' arguments are bounded away from them, see the module docstring).
    """
    b = bits_of(x)
    e = (b >> 52) - 1023
    m = float_of((b & _MANT) | _ONE_BITS)  # in [1, 2)
    big = m > SQRT2
    m = select(big, 0.5 * m, m)
    e = select_int(big, e + 1, e)
    s = (m - 1.0) / (m + 1.0)
    # 2 atanh(s) = 2 s (1 + s2/3 + s2^2/5 + ... + s2^10/21), Estrin's scheme in s2 (depth 5
    # instead of Horner's 10: the scalar kernels are latency-bound)
    s2 = s * s
    s4 = s2 * s2
    s8 = s4 * s4
    q0 = 1.0 + s2 * (1.0 / 3.0)
    q1 = 1.0 / 5.0 + s2 * (1.0 / 7.0)
    q2 = 1.0 / 9.0 + s2 * (1.0 / 11.0)
    q3 = 1.0 / 13.0 + s2 * (1.0 / 15.0)
    q4 = 1.0 / 17.0 + s2 * (1.0 / 19.0)
    t0 = q0 + s4 * q1
    t1 = q2 + s4 * q3
    t2 = q4 + s4 * (1.0 / 21.0)
    p = t0 + s8 * (t1 + s8 * t2)
    fe = float(e)
    return fe * LN2_HI + (fe * LN2_LO + 2.0 * s * p)


@_jit_inline
def exp(x):
    """Exponential of a float64 (about 1 ulp), the argument clamped to [-708, 709].

    Below -708 the result is exp(-708) ≈ 3.3e-308 instead of a smaller or subnormal number
    (harmless where it is used: added to or multiplied by quantities of order 1..1e4).
    """
    x = select(x < EXP_MIN, EXP_MIN, select(x > EXP_MAX, EXP_MAX, x))
    # n = round(x / ln 2) by the 1.5 * 2^52 shifter: the addition rounds to an integer held in
    # the low mantissa bits, so neither a floor nor a float->int conversion is needed
    t = x * INV_LN2 + _SHIFTER
    n = t - _SHIFTER
    r = (x - n * LN2_HI) - n * LN2_LO
    # sum_{k=0}^{13} r^k / k!, Estrin's scheme (depth 4 instead of Horner's 13)
    r2 = r * r
    r4 = r2 * r2
    r8 = r4 * r4
    q0 = 1.0 + r
    q1 = 0.5 + r * (1.0 / 6.0)
    q2 = 1.0 / 24.0 + r * (1.0 / 120.0)
    q3 = 1.0 / 720.0 + r * (1.0 / 5040.0)
    q4 = 1.0 / 40320.0 + r * (1.0 / 362880.0)
    q5 = 1.0 / 3628800.0 + r * (1.0 / 39916800.0)
    q6 = 1.0 / 479001600.0 + r * (1.0 / 6227020800.0)
    t0 = q0 + r2 * q1
    t1 = q2 + r2 * q3
    t2 = q4 + r2 * q5
    p = (t0 + r4 * t1) + r8 * (t2 + r4 * q6)
    return p * float_of((bits_of(t) - _SHIFTER_BITS + 1023) << 52)
