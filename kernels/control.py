"""The controller's terms: the hip push, the knee equilibrium angle phi_c and its window,
the posture gates and torque of Eq. 2, and the active joint torques T_r1..T_r6.
"""

from __future__ import annotations

from .blocks import policy
from .body import Kin, ground_under
from .layout import EXP, D
from .neural import (
    ANKLE_A,
    ANKLE_B,
    HIP_FLEX_A,
    HIP_FLEX_B,
    KNEE_FLEX_A,
    KNEE_FLEX_B,
    POSTURE_13,
    POSTURE_14,
    POSTURE_15,
    POSTURE_16,
)
from .ops import ONSET_EPS, Num, floor, let, lets, relu, select, step
from .params import ParamView, Variant


def push_force(t: Num, e: list) -> Num:
    """External horizontal hip force (N): the push in [onset, onset + duration), plus the
    sustained force from onset on, plus the gusts: from onset on, the gust force in the
    first half of each gust period and none in the second (a square wave)."""
    on = e[EXP["onset"]]
    after = let(step(t - on + ONSET_EPS))
    half = floor(2.0 * (t - on + ONSET_EPS) / e[EXP["gust_period"]])  # half-periods since onset
    blowing = 1.0 - (half - 2.0 * floor(0.5 * half))  # 1 in the even half-periods
    return (
        e[EXP["force"]] * after * step(on + e[EXP["duration"]] - t)
        + e[EXP["sustained"]] * after
        + e[EXP["gust"]] * after * blowing
    )


def ankle_levels(t: Num, e: list) -> tuple[Num, Num]:
    """Factors (1) on the ankle torque levels alpha_l, alpha_r: the perturbation's in
    [onset, onset + ankle_duration), else 1 (a sudden ankle impairment)."""
    on = e[EXP["onset"]]
    win = let(step(t - on + ONSET_EPS) * step(on + e[EXP["ankle_duration"]] - t))
    return select(win, e[EXP["ankle_a"]], 1.0), select(win, e[EXP["ankle_b"]], 1.0)


def phi_c(t: Num, e: list, p: ParamView, d: list | None = None) -> Num:
    """Knee equilibrium angle (rad): the window policy's (the paper's: phi_m in [onset,
    onset + window), else phi_normal), or from onset on the φ_c of the walker's policy
    (`blocks.policy.POLICIES`, its index the input ``policy``). Without the discrete row
    `d` only the window policy's."""
    window = policy.POLICIES[0].phi_c(t, e, p, d, EXP, D)
    if d is None:
        return window
    after = step(t - e[EXP["onset"]] + ONSET_EPS)
    out = window
    for k, q in enumerate(policy.POLICIES[1:], start=1):
        mine = step(0.5 - abs(e[EXP["policy"]] - float(k)))  # 1 for this policy's walkers
        out = select(mine * after, q.phi_c(t, e, p, d, EXP, D), out)
    return out


def posture_gates(
    u: list, k: Kin, t: Num, d: list, p: ParamView, v: Variant, e: list | None = None
) -> tuple:
    """The gate of Eq. 2 for leg A and leg B (0 or 1); the contact gate needs `e`."""
    if v.gate == "literal":
        return (
            step(step(u[POSTURE_13]) - step(u[POSTURE_14])),
            step(step(u[POSTURE_15]) - step(u[POSTURE_16])),
        )
    if v.gate == "swap":
        return (
            step(step(u[POSTURE_15]) - step(u[POSTURE_16])),
            step(step(u[POSTURE_13]) - step(u[POSTURE_14])),
        )
    if v.gate == "contact":
        assert e is not None, "the contact gate reads the terrain from the experiment row"
        return (
            d[D["contact_a"]] * step(ground_under(k.xa, e, d, "a", v) - k.ya),
            d[D["contact_b"]] * step(ground_under(k.xb, e, d, "b", v) - k.yb),
        )
    if v.gate == "always":
        return 1.0, 1.0
    # latched gates: open gate_on_delay after the latch is set, closed by `events`
    ga = d[D["latch_a"]] * step(t - d[D["t_set_a"]] - p.gate_on_delay + ONSET_EPS)
    gb = d[D["latch_b"]] * step(t - d[D["t_set_b"]] - p.gate_on_delay + ONSET_EPS)
    return ga, gb


def posture_torque(phi: Num, dphi: Num, gate: Num, target: Num, p: ParamView, v: Variant) -> Num:
    """T_bsp (N m, on the shank; positive extends the knee). Eq. 2."""
    if v.posture_damping == "literal_square":
        return let(gate * (p.pb1 * (phi - target) - p.pb2 * dphi * dphi))
    return let(gate * (p.pb1 * (phi - target) + p.pb2 * dphi))


def active_torques(
    q: list,
    qd: list,
    y: list,
    fg: tuple,
    t_bsp: tuple,
    p: ParamView,
    v: Variant,
    ankle: tuple | list = (1.0, 1.0),
) -> tuple:
    """T_r1..T_r6 (N m): hips, knees, ankles of legs A and B; `ankle` scales the ankle
    torque levels (`ankle_levels`)."""
    _, _, x3, _, x5, _ = q
    _, _, v3, _, v5, _ = qd
    ea, eb = relu(x3 - x5 - p.x0), relu(x5 - x3 - p.x0)
    lim_a = step(y[HIP_FLEX_A]) * (-p.pe * ea * ea - p.pv * (v3 - v5))
    lim_b = step(y[HIP_FLEX_B]) * (-p.pe * eb * eb - p.pv * (v5 - v3))
    tr1 = p.p1 * (y[HIP_FLEX_A] - y[HIP_FLEX_A + 1]) + lim_a
    tr4 = p.p1 * (y[HIP_FLEX_B] - y[HIP_FLEX_B + 1]) + lim_b
    tr2 = p.p2 * (y[KNEE_FLEX_A] - y[KNEE_FLEX_A + 1]) + t_bsp[0]
    tr5 = p.p2 * (y[KNEE_FLEX_B] - y[KNEE_FLEX_B + 1]) + t_bsp[1]
    ia, ib = (ANKLE_A, ANKLE_B) if v.ankle_neurons == "5_6" else (KNEE_FLEX_A, KNEE_FLEX_B)
    tr3 = p.alpha_l * ankle[0] * (p.p3 * y[ia] - p.p4 * y[ia + 1]) * step(fg[1])
    tr6 = p.alpha_r * ankle[1] * (p.p3 * y[ib] - p.p4 * y[ib + 1]) * step(fg[3])
    return tuple(lets([tr1, tr2, tr3, tr4, tr5, tr6]))
