"""Elementary operations that work on every backend: NumPy arrays (one entry per walker),
Taichi expressions, the benchmark's JAX values and the codegen tracer.

Every model term is written with these, so the same code is traced into the Taichi kernel
and executed by the NumPy reference. There is no Python ``if`` on a value: data-dependent
choices use `select`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

Num = Any  # float, np.ndarray or a Taichi expression

ONSET_EPS = 1e-12  # s: a time window [a, b) opens at t = a despite rounding in t - a
TINY = 1e-300  # a signal's sign change counts from exactly zero


def _is_taichi(x: Num) -> bool:
    return type(x).__module__.startswith("taichi")


def _xp(x: Num):
    """The array module for `x`: jax.numpy for JAX values (the benchmark's JAX peer), else
    NumPy."""
    if type(x).__module__.startswith(("jax", "jaxlib")):
        # deferred: loads jax
        import jax.numpy as jnp

        return jnp
    return np


def sin(x: Num) -> Num:
    if _is_taichi(x):
        # deferred: loads taichi
        import taichi as ti

        return ti.sin(x)
    if hasattr(x, "_fw_sin"):  # a traced value (kernels.codegen)
        return x._fw_sin()
    return _xp(x).sin(x)


def cos(x: Num) -> Num:
    if _is_taichi(x):
        # deferred: loads taichi
        import taichi as ti

        return ti.cos(x)
    if hasattr(x, "_fw_cos"):
        return x._fw_cos()
    return _xp(x).cos(x)


# musl/fdlibm kernels on [-pi/4, pi/4] (error < 1 ulp) and a Cody-Waite reduction.
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
_INVPIO2 = 6.36619772367581382433e-01
_PIO2_1, _PIO2_1T = 1.57079632673412561417e00, 6.07710050650619224932e-11


def sincos_poly(x: Num) -> tuple[Num, Num]:
    """sin(x), cos(x) from polynomials only (no libm call), for |x| up to ~1e6 rad.

    Backend-neutral (NumPy or Taichi). Branch-free, so a compiler can keep it inline and
    vectorize it; agrees with libm to ~1 ulp on the angles of a walking body.
    """
    if _is_taichi(x):
        # deferred: loads taichi
        import taichi as ti

        rnd, flo, sel = ti.round, ti.floor, ti.select
    elif hasattr(x, "_fw_sel"):  # a traced value (kernels.codegen)
        rnd, flo, sel = (lambda a: a._fw_rint()), (lambda a: a._fw_floor()), x._fw_sel
    else:
        xp = _xp(x)
        rnd, flo, sel = xp.rint, xp.floor, xp.where
    n = let(rnd(x * _INVPIO2))
    r = let((x - n * _PIO2_1) - n * _PIO2_1T)
    z = let(r * r)
    w = let(z * z)
    sr = r + z * r * (_S1 + z * ((_S2 + z * (_S3 + z * _S4)) + z * w * (_S5 + z * _S6)))
    cr_ = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = let(0.5 * z)
    one_h = let(1.0 - hz)
    cr = one_h + (((1.0 - one_h) - hz) + z * cr_)
    sr, cr = let(sr), let(cr)
    q = let(n - 4.0 * flo(n * 0.25))  # quadrant 0..3
    odd = (q == 1.0) | (q == 3.0)
    s = sel(odd, cr, sr)
    c = sel(odd, sr, cr)
    s = sel(q >= 2.0, -s, s)
    c = sel((q == 1.0) | (q == 2.0), -c, c)
    return let(s), let(c)


def _poly_trig(x: Num) -> bool:
    """Whether sin/cos of `x` come from `sincos_poly`: in Taichi, and in poly-traced code."""
    return _is_taichi(x) or getattr(x, "_fw_poly", False)


def sincos(x: Num) -> tuple[Num, Num]:
    """(sin x, cos x): libm on NumPy, `sincos_poly` in Taichi; traced code chooses."""
    if _poly_trig(x):
        return sincos_poly(x)
    return sin(x), cos(x)


def cosine(x: Num) -> Num:
    """cos x alone: libm on NumPy, `sincos_poly` in Taichi and in poly-traced code (a libm
    call in the kernel would stop LLVM from vectorizing the loop over walker lanes)."""
    if _poly_trig(x):
        return sincos_poly(x)[1]
    return cos(x)


def floor(x: Num) -> Num:
    """The largest integer <= x, as a float (exact in IEEE arithmetic on every backend)."""
    if _is_taichi(x):
        # deferred: loads taichi
        import taichi as ti

        return ti.floor(x)
    if hasattr(x, "_fw_floor"):
        return x._fw_floor()
    return _xp(x).floor(x)


def let(x: Num) -> Num:
    """Bind a value to a variable: in Taichi this materializes the expression once, so
    shared sub-expressions are not re-expanded at every use (NumPy: identity)."""
    if _is_taichi(x):
        # deferred: loads taichi
        from taichi.lang import impl

        return impl.expr_init(x)
    return x


def lets(xs) -> list:
    """Each of `xs` held in its own variable."""
    return [let(x) for x in xs]


def relu(x: Num) -> Num:
    """The seed's f(z) = max(0, z)."""
    if _is_taichi(x):
        # deferred: loads taichi
        import taichi as ti

        return ti.max(x, 0.0)
    if hasattr(x, "_fw_max0"):
        return x._fw_max0()
    return _xp(x).maximum(x, 0.0)


def step(z: Num) -> Num:
    """The seed's g(z): 1.0 for z > 0, else 0.0."""
    return (z > 0) * 1.0


def select(c: Num, a: Num, b: Num) -> Num:
    """a where c == 1, b where c == 0 (c is a 0/1 float)."""
    if _is_taichi(c):
        # deferred: loads taichi
        import taichi as ti

        return ti.select(c > 0.5, a, b)
    if hasattr(c, "_fw_sel"):
        return c._fw_sel(c, a, b)
    if isinstance(c, float | int):
        return a if c > 0.5 else b
    return _xp(c).where(c > 0.5, a, b)
