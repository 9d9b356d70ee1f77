"""Independent sympy derivation of the body's equations of motion (Lagrange).

Run ``python -m kernels.derive`` to print P and Q. The tests compare the implemented
`equations.mass_matrix`, `gravity_coriolis` and the force/torque maps with these.

Generalized coordinates: hip (x1, x2), thigh and shank angles x3..x6 from the downward
vertical. Links are rigid with their centre of mass at mid-length and inertia I_k about it.
"""

from __future__ import annotations

from functools import lru_cache

import sympy as sp


@lru_cache(maxsize=1)
def derive() -> dict:
    """Symbolic P (6x6), the velocity/gravity part of Q, and the input Jacobians."""
    t = sp.symbols("t")
    m1, m2, m3, m4, m5 = sp.symbols("m1:6", positive=True)
    l1, l2, l3, l4 = sp.symbols("l1:5", positive=True)
    i1, i2, i3, i4 = sp.symbols("I1:5", positive=True)
    g = sp.symbols("g", positive=True)
    xs = [sp.Function(f"x{k}")(t) for k in range(1, 7)]
    x1, x2, x3, x4, x5, x6 = xs
    qd = [sp.diff(x, t) for x in xs]

    def pt(base, ang, r):
        return (base[0] + r * sp.sin(ang), base[1] - r * sp.cos(ang))

    hip = (x1, x2)
    knee_a, knee_b = pt(hip, x3, l1), pt(hip, x5, l3)
    ankle_a, ankle_b = pt(knee_a, x4, l2), pt(knee_b, x6, l4)
    coms = [
        (m1, hip, None, 0),
        (m2, pt(hip, x3, l1 / 2), x3, i1),
        (m3, pt(knee_a, x4, l2 / 2), x4, i2),
        (m4, pt(hip, x5, l3 / 2), x5, i3),
        (m5, pt(knee_b, x6, l4 / 2), x6, i4),
    ]
    kin = 0
    pot = 0
    for m, (cx, cy), ang, inertia in coms:
        vx, vy = sp.diff(cx, t), sp.diff(cy, t)
        kin += sp.Rational(1, 2) * m * (vx**2 + vy**2)
        if ang is not None:
            kin += sp.Rational(1, 2) * inertia * sp.diff(ang, t) ** 2
        pot += m * g * cy
    lag = kin - pot
    eqs = [sp.diff(sp.diff(lag, qd[k]), t) - sp.diff(lag, xs[k]) for k in range(6)]
    qdd = [sp.diff(x, t, 2) for x in xs]
    pm = sp.Matrix(6, 6, lambda r, c: sp.expand(eqs[r]).coeff(qdd[c]))
    rest = [sp.simplify(-(eqs[r] - sum(pm[r, c] * qdd[c] for c in range(6)))) for r in range(6)]
    # input maps: ankle forces (virtual work) and relative joint torques
    jac_a = sp.Matrix([[sp.diff(ankle_a[d], x) for x in xs] for d in range(2)])
    jac_b = sp.Matrix([[sp.diff(ankle_b[d], x) for x in xs] for d in range(2)])
    # plain symbols for lambdify
    q = sp.symbols("q1:7")
    w = sp.symbols("w1:7")
    subs = {qd[k]: w[k] for k in range(6)}
    subs.update({xs[k]: q[k] for k in range(6)})

    def plain(e):
        return e.subs(subs)

    consts = (m1, m2, m3, m4, m5, l1, l2, l3, l4, i1, i2, i3, i4, g)
    return {
        "P": pm.applyfunc(plain),
        "Q": sp.Matrix([plain(r) for r in rest]),
        "J_ankle_a": jac_a.applyfunc(plain),
        "J_ankle_b": jac_b.applyfunc(plain),
        "energy": plain(kin + pot),
        "q": q,
        "w": w,
        "consts": consts,
    }


def numeric() -> dict:
    """Lambdified functions f(q, w, consts) for P, Q, ankle Jacobians and energy."""
    d = derive()
    args = (d["q"], d["w"], d["consts"])
    return {
        k: sp.lambdify(args, d[k], "numpy") for k in ("P", "Q", "J_ankle_a", "J_ankle_b", "energy")
    }


if __name__ == "__main__":
    d = derive()
    sp.pprint(d["P"])
    sp.pprint(d["Q"])
