"""Backend-neutral model equations, written once.

Every function here takes plain Python numbers, NumPy arrays (one entry per walker) or
Taichi expressions, and uses only arithmetic and the helpers below, so the same code is
traced into the Taichi kernel and executed by the NumPy reference. There is no Python
``if`` on a value: switches come from the compile-time `Variant`, and data-dependent
choices use `select`.

The array layouts (state, discrete state `D`, experiment inputs `EXP`) are declared in
`kernels.layout`; the discrete state carries what changes only at events and is updated once
per step by `events`, before the RK4 step.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .layout import (  # noqa: F401  (re-exported: the layout is part of this module's API)
    D_NAMES,
    EXP,
    EXP_NAMES,
    GLOBAL_SLOTS,
    LEG_SLOTS,
    N_DISC,
    N_NEURON,
    D,
    initial_discrete,
)
from .params import PARAM_INDEX, Variant

Num = Any  # float, np.ndarray or a Taichi expression

# ---------------------------------------------------------------------------------------------
# Elementary operations that work on every backend


def _is_taichi(x: Num) -> bool:
    return type(x).__module__.startswith("taichi")


def _xp(x: Num):
    """The array module for `x`: jax.numpy for JAX values (the benchmark's JAX peer), else
    NumPy."""
    if type(x).__module__.startswith(("jax", "jaxlib")):
        import jax.numpy as jnp

        return jnp
    return np


def sin(x: Num) -> Num:
    if _is_taichi(x):
        import taichi as ti

        return ti.sin(x)
    if hasattr(x, "_fw_sin"):  # a traced value (kernels.codegen)
        return x._fw_sin()
    return _xp(x).sin(x)


def cos(x: Num) -> Num:
    if _is_taichi(x):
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


def let(x: Num) -> Num:
    """Bind a value to a variable: in Taichi this materializes the expression once, so
    shared sub-expressions are not re-expanded at every use (NumPy: identity)."""
    if _is_taichi(x):
        from taichi.lang import impl

        return impl.expr_init(x)
    return x


def lets(xs) -> list:
    return [let(x) for x in xs]


def relu(x: Num) -> Num:
    """The seed's f(z) = max(0, z)."""
    if _is_taichi(x):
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
        import taichi as ti

        return ti.select(c > 0.5, a, b)
    if hasattr(c, "_fw_sel"):
        return c._fw_sel(c, a, b)
    if isinstance(c, float | int):
        return a if c > 0.5 else b
    return _xp(c).where(c > 0.5, a, b)


def terrain(x: Num) -> Num:
    """Ground height y_g(x) in m; level ground."""
    return x * 0.0


# ---------------------------------------------------------------------------------------------
# Parameter access


class ParamView:
    """Attribute access to one walker's (or a batch's) parameters by name."""

    def __init__(self, values: Any):
        self._values = values

    def __getattr__(self, name: str) -> Num:
        if name.startswith("_") or name not in PARAM_INDEX:
            raise AttributeError(name)
        return self._values[PARAM_INDEX[name]]


# ---------------------------------------------------------------------------------------------
# Kinematics


class Kin:
    """Sines, cosines, knee and ankle positions (m) and ankle velocities (m/s)."""

    def __init__(self, q: list, qd: list, p: ParamView):
        x1, x2, x3, x4, x5, x6 = q
        v1, v2, v3, v4, v5, v6 = qd
        self.s3, self.c3 = sincos(x3)
        self.s4, self.c4 = sincos(x4)
        self.s5, self.c5 = sincos(x5)
        self.s6, self.c6 = sincos(x6)
        # knee angles by the difference formulas: two fewer sin/cos pairs per evaluation
        self.s34, self.c34 = lets(
            [self.s3 * self.c4 - self.c3 * self.s4, self.c3 * self.c4 + self.s3 * self.s4]
        )
        self.s56, self.c56 = lets(
            [self.s5 * self.c6 - self.c5 * self.s6, self.c5 * self.c6 + self.s5 * self.s6]
        )
        self.knee_ay = x2 - p.l1 * self.c3
        self.knee_by = x2 - p.l3 * self.c5
        self.xa = x1 + p.l1 * self.s3 + p.l2 * self.s4
        self.ya = x2 - p.l1 * self.c3 - p.l2 * self.c4
        self.xb = x1 + p.l3 * self.s5 + p.l4 * self.s6
        self.yb = x2 - p.l3 * self.c5 - p.l4 * self.c6
        self.vxa = v1 + p.l1 * self.c3 * v3 + p.l2 * self.c4 * v4
        self.vya = v2 + p.l1 * self.s3 * v3 + p.l2 * self.s4 * v4
        self.vxb = v1 + p.l3 * self.c5 * v5 + p.l4 * self.c6 * v6
        self.vyb = v2 + p.l3 * self.s5 * v5 + p.l4 * self.s6 * v6
        for name in ("knee_ay", "knee_by", "xa", "ya", "xb", "yb", "vxa", "vya", "vxb", "vyb"):
            setattr(self, name, let(getattr(self, name)))


def centre_of_mass(q: list, p: ParamView, qd: list | None = None) -> tuple:
    """Whole-body centre of mass (x, y) in m: the hip mass plus each link's midpoint; with
    the rates `qd`, also its velocity (vx, vy) in m/s: (x, y, vx, vy)."""
    x1, x2, x3, x4, x5, x6 = q
    s3, c3 = sincos(x3)
    s4, c4 = sincos(x4)
    s5, c5 = sincos(x5)
    s6, c6 = sincos(x6)
    mt = p.m1 + p.m2 + p.m3 + p.m4 + p.m5
    ha = (0.5 * p.m2 + p.m3) * p.l1
    sa = 0.5 * p.m3 * p.l2
    hb = (0.5 * p.m4 + p.m5) * p.l3
    sb = 0.5 * p.m5 * p.l4
    x = x1 + (ha * s3 + sa * s4 + hb * s5 + sb * s6) / mt
    y = x2 - (ha * c3 + sa * c4 + hb * c5 + sb * c6) / mt
    if qd is None:
        return x, y
    v1, v2, v3, v4, v5, v6 = qd
    vx = v1 + (ha * c3 * v3 + sa * c4 * v4 + hb * c5 * v5 + sb * c6 * v6) / mt
    vy = v2 + (ha * s3 * v3 + sa * s4 * v4 + hb * s5 * v5 + sb * s6 * v6) / mt
    return x, y, vx, vy


# ---------------------------------------------------------------------------------------------
# Body terms


def mass_matrix(k: Kin, p: ParamView, v: Variant) -> list[list[Num]]:
    """P(x), 6x6 (kg, kg m, kg m^2). Appendix A with lengths for the seed's "I_1", "I_3"."""
    f = v.inertia_factor
    i1, i2 = f * p.m2 * p.l1 * p.l1, f * p.m3 * p.l2 * p.l2
    i3, i4 = f * p.m4 * p.l3 * p.l3, f * p.m5 * p.l4 * p.l4
    mt = p.m1 + p.m2 + p.m3 + p.m4 + p.m5
    ha = (0.5 * p.m2 + p.m3) * p.l1
    sa = 0.5 * p.m3 * p.l2
    hb = (0.5 * p.m4 + p.m5) * p.l3
    sb = 0.5 * p.m5 * p.l4
    p13, p23 = ha * k.c3, ha * k.s3
    p14, p24 = sa * k.c4, sa * k.s4
    p15, p25 = hb * k.c5, hb * k.s5
    p16, p26 = sb * k.c6, sb * k.s6
    p33 = 0.25 * p.m2 * p.l1 * p.l1 + p.m3 * p.l1 * p.l1 + i1
    p34 = 0.5 * p.m3 * p.l1 * p.l2 * k.c34
    p44 = i2 + 0.25 * p.m3 * p.l2 * p.l2
    p55 = (0.25 * p.m4 + p.m5) * p.l3 * p.l3 + i3
    p56 = 0.5 * p.m5 * p.l3 * p.l4 * k.c56
    p66 = 0.25 * p.m5 * p.l4 * p.l4 + i4
    z = 0.0
    p13, p23, p14, p24, p15, p25, p16, p26 = lets([p13, p23, p14, p24, p15, p25, p16, p26])
    mt, p33, p34, p44, p55, p56, p66 = lets([mt, p33, p34, p44, p55, p56, p66])
    return [
        [mt, z, p13, p14, p15, p16],
        [z, mt, p23, p24, p25, p26],
        [p13, p23, p33, p34, z, z],
        [p14, p24, p34, p44, z, z],
        [p15, p25, z, z, p55, p56],
        [p16, p26, z, z, p56, p66],
    ]


def gravity_coriolis(k: Kin, qd: list, p: ParamView) -> list[Num]:
    """Velocity-product and gravity parts of Q (N, N m)."""
    _, _, v3, v4, v5, v6 = qd
    ha = (0.5 * p.m2 + p.m3) * p.l1
    sa = 0.5 * p.m3 * p.l2
    hb = (0.5 * p.m4 + p.m5) * p.l3
    sb = 0.5 * p.m5 * p.l4
    w3, w4, w5, w6 = v3 * v3, v4 * v4, v5 * v5, v6 * v6
    mt = p.m1 + p.m2 + p.m3 + p.m4 + p.m5
    ka = 0.5 * p.m3 * p.l1 * p.l2
    kb = 0.5 * p.m5 * p.l3 * p.l4
    g = p.grav
    return lets(
        [
            ha * k.s3 * w3 + sa * k.s4 * w4 + hb * k.s5 * w5 + sb * k.s6 * w6,
            -ha * k.c3 * w3 - sa * k.c4 * w4 - hb * k.c5 * w5 - sb * k.c6 * w6 - mt * g,
            -ka * k.s34 * w4 - ha * g * k.s3,
            ka * k.s34 * w3 - sa * g * k.s4,
            -kb * k.s56 * w6 - hb * g * k.s5,
            kb * k.s56 * w5 - sb * g * k.s6,
        ]
    )


def ground_reaction(k: Kin, d: list, p: ParamView) -> tuple[Num, Num, Num, Num]:
    """F_g1..F_g4 (N): spring-dampers anchored at each ankle's touchdown point."""
    on_a = d[D["contact_a"]] * step(terrain(k.xa) - k.ya)
    on_b = d[D["contact_b"]] * step(terrain(k.xb) - k.yb)
    fg1 = on_a * (-p.kg * (k.xa - d[D["ax_a"]]) - p.bg * k.vxa)
    fg2 = on_a * (-p.kg * (k.ya - d[D["ay_a"]]) + p.bg * relu(-k.vya))
    fg3 = on_b * (-p.kg * (k.xb - d[D["ax_b"]]) - p.bg * k.vxb)
    fg4 = on_b * (-p.kg * (k.yb - d[D["ay_b"]]) + p.bg * relu(-k.vyb))
    return tuple(lets([fg1, fg2, fg3, fg4]))


def ground_generalized(k: Kin, fg: tuple, p: ParamView) -> list[Num]:
    """Generalized forces of the ankle forces (virtual work through the ankle Jacobian)."""
    fg1, fg2, fg3, fg4 = fg
    return [
        fg1 + fg3,
        fg2 + fg4,
        p.l1 * (fg1 * k.c3 + fg2 * k.s3),
        p.l2 * (fg1 * k.c4 + fg2 * k.s4),
        p.l3 * (fg3 * k.c5 + fg4 * k.s5),
        p.l4 * (fg3 * k.c6 + fg4 * k.s6),
    ]


def passive_torques(q: list, qd: list, p: ParamView) -> tuple[Num, Num, Num, Num]:
    """T_rp1..T_rp4 (N m): knee stops and joint viscosity, on thigh A, shank A, thigh B, B."""
    _, _, x3, x4, x5, x6 = q
    _, _, v3, v4, v5, v6 = qd
    # knee hyperextension stop (seed), its damper on the relative velocity (reading R4)
    hyp_a, hyp_b = x4 - x3, x6 - x5
    stop_a = p.kr * relu(hyp_a) - p.br * step(hyp_a) * (v3 - v4)
    stop_b = p.kr * relu(hyp_b) - p.br * step(hyp_b) * (v5 - v6)
    # knee flexion stop (departure D3): resists phi = x3 - x4 beyond phi_kf
    fa, fb = x3 - x4 - p.phi_kf, x5 - x6 - p.phi_kf
    flex_a = -p.k_kf * relu(fa) - p.b_kf * step(fa) * (v3 - v4)
    flex_b = -p.k_kf * relu(fb) - p.b_kf * step(fb) * (v5 - v6)
    knee_a = let(stop_a + flex_a)  # acts on the thigh; the shank gets the opposite
    knee_b = let(stop_b + flex_b)
    return tuple(
        lets(
            [
                knee_a - p.b * (v3 - v5) - p.b * (v3 - v4),
                -knee_a - p.b * (v4 - v3) - p.b * v4,
                knee_b - p.b * (v5 - v3) - p.b * (v5 - v6),
                -knee_b - p.b * (v6 - v5) - p.b * v6,
            ]
        )
    )


def neuron_outputs(u: list) -> list[Num]:
    """y_i = f(u_i)."""
    return lets([relu(ui) for ui in u])


def push_force(t: Num, e: list) -> Num:
    """External horizontal hip force (N) in [onset, onset + duration)."""
    on = e[EXP["onset"]]
    return e[EXP["force"]] * step(t - on + 1e-12) * step(on + e[EXP["duration"]] - t)


def phi_c(t: Num, e: list, p: ParamView) -> Num:
    """Knee equilibrium angle (rad): phi_m in [onset, onset + window), else phi_normal."""
    on = e[EXP["onset"]]
    inwin = step(t - on + 1e-12) * step(on + e[EXP["window"]] - t)
    return select(inwin, e[EXP["phi_m"]], p.phi_normal)


def posture_gates(u: list, k: Kin, t: Num, d: list, p: ParamView, v: Variant) -> tuple:
    """The gate of Eq. 2 for leg A and leg B (0 or 1)."""
    if v.gate == "literal":
        return step(step(u[12]) - step(u[13])), step(step(u[14]) - step(u[15]))
    if v.gate == "swap":
        return step(step(u[14]) - step(u[15])), step(step(u[12]) - step(u[13]))
    if v.gate == "contact":
        return (
            d[D["contact_a"]] * step(terrain(k.xa) - k.ya),
            d[D["contact_b"]] * step(terrain(k.xb) - k.yb),
        )
    if v.gate == "always":
        return 1.0, 1.0
    # latched gates: open gate_on_delay after the latch is set, closed by `events`
    ga = d[D["latch_a"]] * step(t - d[D["t_set_a"]] - p.gate_on_delay + 1e-12)
    gb = d[D["latch_b"]] * step(t - d[D["t_set_b"]] - p.gate_on_delay + 1e-12)
    return ga, gb


def posture_torque(phi: Num, dphi: Num, gate: Num, target: Num, p: ParamView, v: Variant) -> Num:
    """T_bsp (N m, on the shank; positive extends the knee). Eq. 2."""
    if v.posture_damping == "literal_square":
        return let(gate * (p.pb1 * (phi - target) - p.pb2 * dphi * dphi))
    return let(gate * (p.pb1 * (phi - target) + p.pb2 * dphi))


def active_torques(
    q: list, qd: list, y: list, fg: tuple, t_bsp: tuple, p: ParamView, v: Variant
) -> tuple:
    """T_r1..T_r6 (N m): hips, knees, ankles of legs A and B."""
    _, _, x3, _, x5, _ = q
    _, _, v3, _, v5, _ = qd
    ea, eb = relu(x3 - x5 - p.x0), relu(x5 - x3 - p.x0)
    lim_a = step(y[0]) * (-p.pe * ea * ea - p.pv * (v3 - v5))
    lim_b = step(y[6]) * (-p.pe * eb * eb - p.pv * (v5 - v3))
    tr1 = p.p1 * (y[0] - y[1]) + lim_a
    tr4 = p.p1 * (y[6] - y[7]) + lim_b
    tr2 = p.p2 * (y[2] - y[3]) + t_bsp[0]
    tr5 = p.p2 * (y[8] - y[9]) + t_bsp[1]
    ia, ib = (4, 10) if v.ankle_neurons == "5_6" else (2, 8)
    tr3 = p.alpha_l * (p.p3 * y[ia] - p.p4 * y[ia + 1]) * step(fg[1])
    tr6 = p.alpha_r * (p.p3 * y[ib] - p.p4 * y[ib + 1]) * step(fg[3])
    return tuple(lets([tr1, tr2, tr3, tr4, tr5, tr6]))


def joint_generalized(trp: tuple, tr: tuple) -> list[Num]:
    """Generalized forces of the joint torques (Appendix A's torque terms of q3..q6)."""
    tr1, tr2, tr3, tr4, tr5, tr6 = tr
    return [
        0.0,
        0.0,
        trp[0] + tr1 - tr2 - tr4,
        trp[1] + tr2 - tr3,
        trp[2] + tr4 - tr5 - tr1,
        trp[3] + tr5 - tr6,
    ]


def sensory_feedback(q: list, p: ParamView) -> list[Num]:
    """F_i of (A1), times the feedback gain: thigh-angle feedback to the hip neurons."""
    fa = relu(-q[2]) - relu(-q[4])
    fb = -fa
    out: list[Num] = [0.0] * N_NEURON
    out[0], out[1], out[6], out[7] = p.fb_gain * fa, p.fb_gain * fb, p.fb_gain * fb, p.fb_gain * fa
    return out


def neurons(u: list, w: list, y: list, fb: list, p: ParamView, v: Variant, weights) -> tuple:
    """du/dt, dv/dt of the 16 BVP neurons (Eq. 1), in 1/s."""
    inputs: list[Num] = [0.0] * N_NEURON
    for i, j, wij in weights:
        src, dst = (i, j) if v.weight_direction == "from_i_to_j" else (j, i)
        inputs[dst - 1] = inputs[dst - 1] + wij * y[src - 1]
    # reciprocals of the time constants once, then multiplications only
    inv = lets([1.0 / p.tau, 1.0 / p.tau_p, 1.0 / (p.tau * p.posture_time_scale),
                1.0 / (p.tau_p * p.posture_time_scale), 1.0 / (p.tau_14 * p.posture_time_scale),
                1.0 / (p.tau_p_14 * p.posture_time_scale)])  # fmt: skip
    du, dv = [], []
    for n in range(N_NEURON):
        if n in (13, 15):
            r_tau, r_taup = inv[4], inv[5]
        elif n in (12, 14):
            r_tau, r_taup = inv[2], inv[3]
        else:
            r_tau, r_taup = inv[0], inv[1]
        un = u[n]
        du.append((un - w[n] - un * un * un * (1.0 / 3.0) + inputs[n] + p.u0 + fb[n]) * r_tau)
        dv.append((un + p.a - p.b_bvp * w[n]) * r_taup)
    return lets(du), lets(dv)


# ---------------------------------------------------------------------------------------------
# Linear solve


def _solve2(a11: Num, a12: Num, a22: Num, r1: Num, r2: Num) -> tuple[Num, Num]:
    inv = let(1.0 / (a11 * a22 - a12 * a12))
    return let((a22 * r1 - a12 * r2) * inv), let((a11 * r2 - a12 * r1) * inv)


def solve_mass_block(pm: list[list[Num]], qv: list[Num]) -> list[Num]:
    """Solve P a = Q using its sparsity: two 2x2 leg blocks and a 2x2 hip Schur complement."""
    s11, s12, s22 = pm[0][0], pm[0][1], pm[1][1]
    r1, r2 = qv[0], qv[1]
    legs = []
    for i, j in ((2, 3), (4, 5)):
        a11, a12, a22 = pm[i][i], pm[i][j], pm[j][j]
        bi0, bi1, bj0, bj1 = pm[i][0], pm[i][1], pm[j][0], pm[j][1]
        # A^{-1} B columns and A^{-1} Q_leg
        c0i, c0j = _solve2(a11, a12, a22, bi0, bj0)
        c1i, c1j = _solve2(a11, a12, a22, bi1, bj1)
        di, dj = _solve2(a11, a12, a22, qv[i], qv[j])
        s11 = let(s11 - (bi0 * c0i + bj0 * c0j))
        s12 = let(s12 - (bi0 * c1i + bj0 * c1j))
        s22 = let(s22 - (bi1 * c1i + bj1 * c1j))
        r1 = let(r1 - (bi0 * di + bj0 * dj))
        r2 = let(r2 - (bi1 * di + bj1 * dj))
        legs.append((c0i, c0j, c1i, c1j, di, dj))
    a1, a2 = _solve2(s11, s12, s22, r1, r2)
    out = [a1, a2]
    for c0i, c0j, c1i, c1j, di, dj in legs:
        out.append(di - c0i * a1 - c1i * a2)
        out.append(dj - c0j * a1 - c1j * a2)
    return lets(out)


# ---------------------------------------------------------------------------------------------
# The right-hand side


def body_forces(s: list, t: Num, p: ParamView, e: list, d: list, v: Variant) -> tuple:
    """Mass matrix and total generalized force Q for state `s` at time `t`."""
    q, qd, u = s[0:6], s[6:12], s[12:28]
    k = Kin(q, qd, p)
    pm = mass_matrix(k, p, v)
    gc = gravity_coriolis(k, qd, p)
    fg = ground_reaction(k, d, p)
    qg = ground_generalized(k, fg, p)
    trp = passive_torques(q, qd, p)
    y = neuron_outputs(u)
    gate_a, gate_b = lets(posture_gates(u, k, t, d, p, v))
    target = let(phi_c(t, e, p))
    t_bsp = (
        posture_torque(q[2] - q[3], qd[2] - qd[3], gate_a, target, p, v),
        posture_torque(q[4] - q[5], qd[4] - qd[5], gate_b, target, p, v),
    )
    tr = active_torques(q, qd, y, fg, t_bsp, p, v)
    qj = joint_generalized(trp, tr)
    qv = [gc[n] + qg[n] + qj[n] for n in range(6)]
    qv[0] = qv[0] + push_force(t, e)
    qv = lets(qv)
    return pm, qv, y


def rhs(s: list, t: Num, p: ParamView, e: list, d: list, v: Variant, weights, solve=None) -> list:
    """ds/dt of the full 44-dimensional state."""
    pm, qv, y = body_forces(s, t, p, e, d, v)
    acc = (solve or solve_mass_block)(pm, qv)
    fb = lets(sensory_feedback(s[0:6], p))
    du, dv = neurons(s[12:28], s[28:44], y, fb, p, v, weights)
    return list(s[6:12]) + list(acc) + du + dv


def rk4_step(s: list, t: Num, dt: Num, p, e, d, v, weights, solve=None) -> list:
    """One classical RK4 step of `rhs`. The discrete state and the time-dependent inputs
    (push, phi_c, latched gates) are held at their values at the step's start `t`, so an
    onset on a step boundary acts from exactly that step (the body itself is autonomous)."""
    k1 = rhs(s, t, p, e, d, v, weights, solve)
    s2 = lets([s[n] + 0.5 * dt * k1[n] for n in range(len(s))])
    k2 = rhs(s2, t, p, e, d, v, weights, solve)
    s3 = lets([s[n] + 0.5 * dt * k2[n] for n in range(len(s))])
    k3 = rhs(s3, t, p, e, d, v, weights, solve)
    s4 = lets([s[n] + dt * k3[n] for n in range(len(s))])
    k4 = rhs(s4, t, p, e, d, v, weights, solve)
    h = dt / 6.0
    return lets([s[n] + h * (k1[n] + 2.0 * k2[n] + 2.0 * k3[n] + k4[n]) for n in range(len(s))])


# ---------------------------------------------------------------------------------------------
# Events, once per step


def events(s: list, t: Num, p: ParamView, e: list, d: list, v: Variant) -> list:
    """Update contact anchors, touchdowns, gate latches and summaries at time `t`."""
    d = list(d)
    q, qd, u = s[0:6], s[6:12], s[12:28]
    k = Kin(q, qd, p)
    stat = let(step(t - e[EXP["t_stat"]] + 1e-12))
    win_end = e[EXP["onset"]] + e[EXP["window"]]
    legs = (
        ("a", 0.0, 1.0, k.xa, k.ya, q[2] - q[3], qd[2], u[0]),
        ("b", 1.0, 0.0, k.xb, k.yb, q[4] - q[5], qd[4], u[6]),
    )
    for leg, me, other, xf, yf, knee, thigh_w, u_flex in legs:
        c = d[D[f"contact_{leg}"]]
        below = let(step(terrain(xf) - yf))
        onset = let(below * (1.0 - c))
        lift = let((1.0 - below) * c)
        td = let(
            onset
            * step(t - d[D[f"t_lo_{leg}"]] - p.td_min_air)
            * step(t - d[D[f"t_td_{leg}"]] - p.td_min_interval)
        )
        real_lift = let(lift * step(t - d[D[f"t_td_{leg}"]] - p.td_min_interval))
        d[D[f"ax_{leg}"]] = select(onset, xf, d[D[f"ax_{leg}"]])
        d[D[f"ay_{leg}"]] = select(onset, terrain(xf), d[D[f"ay_{leg}"]])
        d[D[f"t_lo_{leg}"]] = select(lift, t, d[D[f"t_lo_{leg}"]])
        d[D[f"contact_{leg}"]] = below
        # touchdown bookkeeping
        is_alt = let(step(0.5 - abs(d[D["last_leg"]] - other)))
        interval = let(t - d[D["t_last_td"]])
        n_alt = let(td * is_alt * stat)
        d[D["n_alt"]] = d[D["n_alt"]] + n_alt
        d[D["n_same"]] = d[D["n_same"]] + td * (1.0 - is_alt) * stat
        d[D["step_sum"]] = d[D["step_sum"]] + n_alt * interval
        d[D["step_sumsq"]] = d[D["step_sumsq"]] + n_alt * interval * interval
        ref = e[EXP["step_ref"]]
        off = step(abs(interval - ref) - e[EXP["recover_tol"]] * ref)
        bad = td * step(t - win_end) * (1.0 - is_alt * (1.0 - off)) * step(ref)
        d[D["t_last_bad"]] = select(bad, t, d[D["t_last_bad"]])
        d[D["last_leg"]] = select(td, me, d[D["last_leg"]])
        d[D["t_last_td"]] = select(td, t, d[D["t_last_td"]])
        d[D[f"n_td_{leg}"]] = d[D[f"n_td_{leg}"]] + td
        kb = let(td * stat)
        d = lets(d)
        d[D["knee_n"]] = d[D["knee_n"]] + kb
        d[D["knee_sum"]] = d[D["knee_sum"]] + kb * knee
        d[D["knee_sumsq"]] = d[D["knee_sumsq"]] + kb * knee * knee
        d[D["knee_last"]] = select(td, knee, d[D["knee_last"]])
        d[D[f"t_td_{leg}"]] = select(td, t, d[D[f"t_td_{leg}"]])
        # posture-gate latch
        if v.gate in ("swing_extreme", "flexor_offset", "liftoff"):
            latch, prev = d[D[f"latch_{leg}"]], d[D[f"prev_{leg}"]]
            if v.gate == "swing_extreme":  # swing thigh turns back: its forward extreme
                trig = (1.0 - below) * step(prev) * step(-thigh_w + 1e-300)
                sig = thigh_w
            elif v.gate == "flexor_offset":  # the hip flexor's burst ends
                trig = step(prev) * step(-u_flex + 1e-300)
                sig = u_flex
            else:
                trig = real_lift
                sig = thigh_w
            set_now = let(trig * (1.0 - latch))
            d[D[f"t_set_{leg}"]] = select(set_now, t, d[D[f"t_set_{leg}"]])
            latch = let(select(set_now, 1.0, latch))
            t_td = d[D[f"t_td_{leg}"]]
            clear = latch * step(t_td - d[D[f"t_set_{leg}"]]) * step(t - t_td - p.gate_off_delay)
            d[D[f"latch_{leg}"]] = latch * (1.0 - clear)
            d[D[f"prev_{leg}"]] = sig
        d = lets(d)
    d[D["hip_min"]] = select(step(d[D["hip_min"]] - q[1]), q[1], d[D["hip_min"]])
    pre = 1.0 - stat
    d[D["x_stat"]] = select(pre, q[0], d[D["x_stat"]])
    d[D["t_stat_reached"]] = select(pre, t, d[D["t_stat_reached"]])
    return lets(d)


def time_summaries(d: list, dt: Num, e: list, t: Num) -> list:
    """Time integrals of the contact pattern over the steady part (after `events`)."""
    d = list(d)
    stat = step(t - e[EXP["t_stat"]] + 1e-12)
    a, b = d[D["contact_a"]], d[D["contact_b"]]
    d[D["ds_time"]] = d[D["ds_time"]] + a * b * stat * dt
    d[D["air_time"]] = d[D["air_time"]] + (1.0 - a) * (1.0 - b) * stat * dt
    d[D["stat_time"]] = d[D["stat_time"]] + stat * dt
    return lets(d)


def fall_check(s: list, p: ParamView, h_fall: Num) -> tuple[Num, Num]:
    """(fallen, diverged) as 0/1: hip below h_fall (m) or a knee below the ground."""
    total = 0.0
    for x in s:
        total = total + abs(x)
    diverged = 1.0 - step(1e8 - total)  # NaN fails the comparison too
    low_hip = step(h_fall - s[1])
    knee_a = step(-(s[1] - p.l1 * cosine(s[2])))
    knee_b = step(-(s[1] - p.l3 * cosine(s[4])))
    fallen = step(low_hip + knee_a + knee_b)
    return fallen, diverged


def full_step(
    s: list, d: list, dt: Num, p, e, v: Variant, weights, h_fall: Num, solve=None, integrate=None
):
    """Events, one RK4 step, then the fall check. Returns (state, discrete state).

    `integrate` replaces `rk4_step` (same signature); the benchmark's scipy peer uses it.
    """
    t = d[D["t"]]
    d = events(s, t, p, e, d, v)
    d = time_summaries(d, dt, e, t)
    s = (integrate or rk4_step)(s, t, dt, p, e, d, v, weights, solve)
    t1 = t + dt
    d[D["t"]] = t1
    fallen, diverged = lets(fall_check(s, p, h_fall))
    newly = (
        let(fallen + diverged - (fallen * diverged))
        * (1.0 - d[D["fallen"]])
        * (1.0 - d[D["diverged"]])
    )
    d[D["t_fall"]] = select(newly * (1.0 - diverged), t1, d[D["t_fall"]])
    d[D["fallen"]] = select(newly * (1.0 - diverged), 1.0, d[D["fallen"]])
    d[D["diverged"]] = select(newly * diverged, 1.0, d[D["diverged"]])
    return s, lets(d)
