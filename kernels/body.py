"""The body: kinematics, mass matrix, gravity and Coriolis terms, ground contact, passive
joint torques, the map of joint torques to generalized forces, and the block solve of
P(x) a = Q (Appendix A). Units: m, kg, N, N m, rad.
"""

from __future__ import annotations

from .layout import EXP, D
from .ops import TINY, Num, floor, let, lets, relu, select, sincos, step
from .params import ParamView, Variant


def link_moments(p: ParamView) -> tuple[Num, Num, Num, Num, Num]:
    """Total mass (kg) and the first mass moments of the links about their proximal joints
    (kg m): thigh A with its shank, shank A, thigh B with its shank, shank B."""
    mt = p.m1 + p.m2 + p.m3 + p.m4 + p.m5
    ha = (0.5 * p.m2 + p.m3) * p.l1
    sa = 0.5 * p.m3 * p.l2
    hb = (0.5 * p.m4 + p.m5) * p.l3
    sb = 0.5 * p.m5 * p.l4
    return mt, ha, sa, hb, sb


# Park-Miller's minimal standard generator, s -> A s mod M: every product is below 2^47,
# so plain float64 arithmetic is exact, and every backend draws the same numbers bit for bit.
# floor(a * (1 / M)) is floor(a / M) here: a = A s is never a multiple of the prime M, so
# a / M is at least 1 / M (4.7e-10) from an integer, far more than the product's rounding.
_LCG_M, _LCG_A = 2147483647.0, 48271.0
_LCG_INV_M = 1.0 / _LCG_M
_N_UNIFORM = 12  # Irwin-Hall: the sum of 12 uniforms minus 6 has mean 0 and variance 1
# The generator's start from (seed, level index): two rounds of squaring modulo the prime
# Q = 2^26 - 5 (products below 2^52: exact). A start linear in the index would make every
# draw of level k + 1 a fixed rotation of level k's, and neighbouring levels correlated.
_MIX_Q = 67108859.0


def _mod(a: Num, m: float) -> Num:
    return let(a - m * floor(a / m))


def _lcg(s: Num) -> Num:
    a = _LCG_A * s
    return let(a - _LCG_M * floor(a * _LCG_INV_M))


def rough_level(x: Num, e: list) -> Num:
    """Height (m) of the rough ground's level under x: from rough_x on, a new level every
    rough_step m, each rough_sigma times an approximately standard normal number (Irwin-Hall:
    12 uniforms minus 6; bounded at +-6) drawn from (rough_seed, the level's index) alone,
    so both feet see the same ground and a walker's ground is its seed's. 0 m before
    rough_x, and exactly 0 m everywhere at rough_sigma = 0."""
    k = floor((x - e[EXP["rough_x"]]) / e[EXP["rough_step"]])
    t = _mod(_mod(k, _MIX_Q) + e[EXP["rough_seed"]] * 7919.0 + 12345.0, _MIX_Q)
    t = _mod(t * t + 4099.0, _MIX_Q)
    t = _mod(t * t + 104729.0, _MIX_Q)
    s = 1.0 + _mod(t + e[EXP["rough_seed"]] * 65537.0, _LCG_M - 1.0)  # in 1 .. M - 1
    z = -0.5 * _N_UNIFORM
    for _ in range(_N_UNIFORM):
        s = _lcg(s)
        z = z + s * _LCG_INV_M
    return e[EXP["rough_sigma"]] * z * step(x - e[EXP["rough_x"]])


def smooth_terrain(x: Num, e: list) -> Num:
    """The ramp and the step (m): a ramp of angle asin(slope_sin) from slope_x on and a step
    of step_h at step_x (`layout.EXP_NAMES`)."""
    ramp = e[EXP["slope_sin"]] / e[EXP["slope_cos"]] * relu(x - e[EXP["slope_x"]])
    return ramp + e[EXP["step_h"]] * step(x - e[EXP["step_x"]])


def terrain(x: Num, e: list) -> Num:
    """Ground height y_g(x) in m, per walker: level, the ramp and the step, and rough ground
    from rough_x on; level ground at the defaults."""
    return smooth_terrain(x, e) + rough_level(x, e)


def ground_under(xf: Num, e: list, d: list, leg: str, v: Variant | None) -> Num:
    """The ground height (m) under leg `leg`'s ankle at x = xf within a step: the ramp and
    step at xf, and, with ``v.ground == "rough"``, the rough level that `events` drew under
    the ankle at the step's start (the ankle moves well under a millimetre in a step;
    drawing a level costs 12 generator steps, so it is drawn once a step, not at every
    right-hand-side evaluation)."""
    if v is not None and v.ground == "rough":
        return smooth_terrain(xf, e) + d[D[f"rough_{leg}"]]
    return smooth_terrain(xf, e)


def surface_frame(x: Num, e: list) -> tuple[Num, Num]:
    """(sin, cos) of the ground's angle at x: the ramp's beyond slope_x, else level."""
    on = step(x - e[EXP["slope_x"]])
    return select(on, e[EXP["slope_sin"]], 0.0), select(on, e[EXP["slope_cos"]], 1.0)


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
    mt, ha, sa, hb, sb = link_moments(p)
    x = x1 + (ha * s3 + sa * s4 + hb * s5 + sb * s6) / mt
    y = x2 - (ha * c3 + sa * c4 + hb * c5 + sb * c6) / mt
    if qd is None:
        return x, y
    v1, v2, v3, v4, v5, v6 = qd
    vx = v1 + (ha * c3 * v3 + sa * c4 * v4 + hb * c5 * v5 + sb * c6 * v6) / mt
    vy = v2 + (ha * s3 * v3 + sa * s4 * v4 + hb * s5 * v5 + sb * s6 * v6) / mt
    return x, y, vx, vy


def mass_matrix(k: Kin, p: ParamView, v: Variant) -> list[list[Num]]:
    """P(x), 6x6 (kg, kg m, kg m^2). Appendix A with lengths for the seed's "I_1", "I_3"."""
    f = v.inertia_factor
    i1, i2 = f * p.m2 * p.l1 * p.l1, f * p.m3 * p.l2 * p.l2
    i3, i4 = f * p.m4 * p.l3 * p.l3, f * p.m5 * p.l4 * p.l4
    mt, ha, sa, hb, sb = link_moments(p)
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
    mt, ha, sa, hb, sb = link_moments(p)
    w3, w4, w5, w6 = v3 * v3, v4 * v4, v5 * v5, v6 * v6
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


def ground_reaction(
    k: Kin, d: list, p: ParamView, e: list, v: Variant | None = None
) -> tuple[Num, Num, Num, Num]:
    """F_g1..F_g4 (N): spring-dampers anchored at each ankle's touchdown point, in the
    ground's frame: the normal part resists penetration (its damper only when pressing in),
    the tangential part is the friction spring; rotated back to x, y. On level ground the
    frame is (1, 0), (0, 1) and the terms are exactly the level-ground ones.

    When the force starts (`Variant.contact_force`): ``"flag"`` from the step after the
    step-start contact flag is set (the anchor is the ankle at that step's start);
    ``"seed"`` whenever the ankle is below the terrain, as the seed states it: an ankle that
    goes below within a step, before its flag is set, is anchored where it is (its friction
    spring starts unstretched, its normal spring from the surface)."""
    out = []
    for on, sn, cs, ft, fn in contact_forces(k, d, p, e, v):
        out += [on * (cs * ft - sn * fn), on * (cs * fn + sn * ft)]
    return tuple(lets(out))


MU_CAP = 1e6  # a friction coefficient above this is the unlimited ground's (no inf * 0)


def ground_mu(ax: Num, p: ParamView, e: list) -> Num:
    """The friction coefficient (1) under an anchor at ground x `ax` (m): the slippery
    patch's on [patch_x, patch_end), else the reading's mu_g; at most `MU_CAP`."""
    on = step(ax - e[EXP["patch_x"]] + 1e-12) * step(e[EXP["patch_end"]] - ax)
    mu = let(select(on, e[EXP["patch_mu"]], p.mu_g))
    return let(select(step(mu - MU_CAP), MU_CAP, mu))


def _clamp(x: Num, c: Num) -> Num:
    """x limited to [-c, c] (c >= 0)."""
    return select(step(x - c), c, select(step(-c - x), -c, x))


def friction_cone(stretch: Num, vt: Num, fn: Num, mu: Num, p: ParamView) -> tuple[Num, Num]:
    """The stick-slip ("bristle") contact of departure D7: (the stretch the tangential spring
    keeps, m; the tangential force, N). The spring's stretch is held within mu F_n / k_g,
    the anchor sliding the rest (`events.ground_grip` moves it), and the spring-damper force
    is then capped at mu F_n: the damper's share is clamped in the force but never stored in
    the spring, so a sliding foot is not pushed on by stretch its speed put there. Both are
    continuous where slip starts and stops; under the cap the seed's -k_g s - b_g v_t."""
    cap = let(mu * relu(fn))
    kept = let(_clamp(stretch, cap / (p.kg + TINY)))
    return kept, let(_clamp(-p.kg * kept - p.bg * vt, cap))


def contact_terms(k: Kin, d: list, p: ParamView, e: list, v: Variant | None = None) -> list:
    """Per leg (A, B), a dict: ``on`` (1 while the ground force acts, else 0), ``sn``, ``cs``
    (the ground's angle where the foot touched down), ``stretch`` (m, the ankle's tangential
    distance from its anchor), ``kept`` (m, the stretch the spring keeps: all of it on the
    unlimited ground), ``ft``, ``fn`` (N, the tangential and normal force in that frame,
    before the on switch)."""
    seed_rule = v is not None and v.contact_force == "seed"
    cone = v is not None and v.contact_friction == "cone"
    out = []
    for leg, xf, yf, vx, vy in (("a", k.xa, k.ya, k.vxa, k.vya), ("b", k.xb, k.yb, k.vxb, k.vyb)):
        flag = d[D[f"contact_{leg}"]]
        ground = let(ground_under(xf, e, d, leg, v))
        below = step(ground - yf)
        on = below if seed_rule else flag * below
        ax, ay = d[D[f"ax_{leg}"]], d[D[f"ay_{leg}"]]
        if seed_rule:  # not yet anchored: anchor here
            ax, ay = let(select(flag, ax, xf)), let(select(flag, ay, ground))
        sn, cs = surface_frame(ax, e)  # the frame where the foot touched down
        dx, dy = xf - ax, yf - ay
        dt_, dn = let(cs * dx + sn * dy), let(cs * dy - sn * dx)  # tangential, normal
        vt, vn = let(cs * vx + sn * vy), let(cs * vy - sn * vx)
        fn = -p.kg * dn + p.bg * relu(-vn)
        if cone:
            fn = let(fn)
            kept, ft = friction_cone(dt_, vt, fn, ground_mu(ax, p, e), p)
        else:
            kept, ft = dt_, -p.kg * dt_ - p.bg * vt
        out.append({"on": on, "sn": sn, "cs": cs, "stretch": dt_, "kept": kept, "ft": ft, "fn": fn})
    return out


def contact_forces(k: Kin, d: list, p: ParamView, e: list, v: Variant | None = None) -> list:
    """Per leg (A, B): (on, sin, cos, F_t, F_n) of `contact_terms`; `ground_reaction`
    rotates them back to x, y."""
    return [(c["on"], c["sn"], c["cs"], c["ft"], c["fn"]) for c in contact_terms(k, d, p, e, v)]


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
