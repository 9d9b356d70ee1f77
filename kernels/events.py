"""Events, once per step: contact anchors, debounced touchdowns, gate latches, the gait
summaries the classifier reads, and the fall check (the one threshold the kernel applies:
a fallen walker must stop costing time, so the hip height is tested every step).
"""

from __future__ import annotations

from .blocks import policy
from .body import MU_CAP, Kin, contact_forces, contact_terms, rough_level, smooth_terrain
from .layout import EXP, FAR_M, SETTLE_COORDS, SETTLE_DISC, D, S
from .neural import HIP_FLEX_A, HIP_FLEX_B
from .ops import ONSET_EPS, TINY, Num, cosine, let, lets, select, step
from .params import ParamView, Variant


def events(s: list, t: Num, p: ParamView, e: list, d: list, v: Variant) -> list:
    """Update contact anchors, touchdowns, gate latches and summaries at time `t`."""
    d = list(d)
    q, qd, u = s[0:6], s[6:12], s[12:28]
    k = Kin(q, qd, p)
    stat = let(step(t - e[EXP["t_stat"]] + ONSET_EPS))
    legs = (
        ("a", 0.0, 1.0, k.xa, k.ya, q[2] - q[3], qd[2], u[HIP_FLEX_A]),
        ("b", 1.0, 0.0, k.xb, k.yb, q[4] - q[5], qd[4], u[HIP_FLEX_B]),
    )
    td_a = 0.0
    for leg, me, other, xf, yf, knee, thigh_w, u_flex in legs:
        d, td, below, real_lift = _contact(d, leg, xf, yf, t, p, e, v)
        if leg == "a":
            td_a = td
        d = perturbed_steps(d, other, td, xf, q[0], t, e)
        d = _touchdown(d, leg, me, other, td, knee, q[0], t, stat, p, e)
        if v.gate in ("swing_extreme", "flexor_offset", "liftoff"):
            d = _latch(d, leg, below, real_lift, thigh_w, u_flex, t, p, v)
        d = lets(d)
    if v.contact_friction == "cone" or v.friction == "on":
        d = ground_grip(d, k, t, p, e, v)
    d = settle(s, t, e, d, td_a)
    d[D["hip_min"]] = select(step(d[D["hip_min"]] - q[1]), q[1], d[D["hip_min"]])
    pre = 1.0 - stat
    d[D["x_stat"]] = select(pre, q[0], d[D["x_stat"]])
    d[D["t_stat_reached"]] = select(pre, t, d[D["t_stat_reached"]])
    return lets(d)


def _contact(
    d: list, leg: str, xf: Num, yf: Num, t: Num, p: ParamView, e: list, v: Variant
) -> tuple[list, Num, Num, Num]:
    """Leg `leg`'s contact at the ankle (xf, yf) (m): the anchor set where the ankle goes
    below the ground, the lift-off time, the contact flag; returns (d, a debounced touchdown
    (0/1), below the ground (0/1), a debounced lift-off (0/1))."""
    c = d[D[f"contact_{leg}"]]
    if v.ground == "rough":  # the level under the ankle, drawn once a step
        rough = let(rough_level(xf, e))
        d[D[f"rough_{leg}"]] = rough
        ground = let(smooth_terrain(xf, e) + rough)
    else:
        ground = let(smooth_terrain(xf, e))
    below = let(step(ground - yf))
    onset = let(below * (1.0 - c))
    lift = let((1.0 - below) * c)
    td = let(
        onset
        * step(t - d[D[f"t_lo_{leg}"]] - p.td_min_air)
        * step(t - d[D[f"t_td_{leg}"]] - p.td_min_interval)
    )
    real_lift = let(lift * step(t - d[D[f"t_td_{leg}"]] - p.td_min_interval))
    d[D[f"ax_{leg}"]] = select(onset, xf, d[D[f"ax_{leg}"]])
    d[D[f"ay_{leg}"]] = select(onset, ground, d[D[f"ay_{leg}"]])
    d[D[f"t_lo_{leg}"]] = select(lift, t, d[D[f"t_lo_{leg}"]])
    d[D[f"contact_{leg}"]] = below
    return d, td, below, real_lift


def _touchdown(
    d: list,
    leg: str,
    me: float,
    other: float,
    td: Num,
    knee: Num,
    x_hip: Num,
    t: Num,
    stat: Num,
    p: ParamView,
    e: list,
) -> list:
    """A touchdown's bookkeeping (`td` 0/1), by concern, each reading the row as the last
    left it: every φ_c policy's (`blocks.policy`; before the step's own, which it reads),
    the gait statistics' step counts and sums, the recovery stamp, the knee at BSP."""
    for q in policy.POLICIES:
        if q.touchdown is not None:
            d = q.touchdown(d, td, x_hip, t, e, p, EXP, D)
    is_alt = let(step(0.5 - abs(d[D["last_leg"]] - other)))
    interval = let(t - d[D["t_last_td"]])
    d = _step_counts(d, td, is_alt, interval, x_hip, stat)
    d = _recovery_stamp(d, td, is_alt, interval, t, e)
    d[D["last_leg"]] = select(td, me, d[D["last_leg"]])
    d[D["t_last_td"]] = select(td, t, d[D["t_last_td"]])
    d[D[f"n_td_{leg}"]] = d[D[f"n_td_{leg}"]] + td
    d = _knee_at_bsp(lets(d), leg, td, knee, t, stat)
    return d


def _step_counts(d: list, td: Num, is_alt: Num, interval: Num, x_hip: Num, stat: Num) -> list:
    """Gait statistics: alternating and same-leg touchdowns over the steady part (`stat`),
    the step period's sums (s, s^2), the hip x at the touchdown (m)."""
    d[D["x_last_td"]] = select(td, x_hip, d[D["x_last_td"]])
    n_alt = let(td * is_alt * stat)
    d[D["n_alt"]] = d[D["n_alt"]] + n_alt
    d[D["n_same"]] = d[D["n_same"]] + td * (1.0 - is_alt) * stat
    d[D["step_sum"]] = d[D["step_sum"]] + n_alt * interval
    d[D["step_sumsq"]] = d[D["step_sumsq"]] + n_alt * interval * interval
    return d


def _recovery_stamp(d: list, td: Num, is_alt: Num, interval: Num, t: Num, e: list) -> list:
    """The last touchdown after the window that is off the reference rhythm (a same-leg
    step, or an interval more than recover_tol of step_ref from it): `classify.recovered`
    reads its time."""
    ref = e[EXP["step_ref"]]
    off = step(abs(interval - ref) - e[EXP["recover_tol"]] * ref)
    win_end = e[EXP["onset"]] + e[EXP["window"]]
    bad = td * step(t - win_end) * (1.0 - is_alt * (1.0 - off)) * step(ref)
    d[D["t_last_bad"]] = select(bad, t, d[D["t_last_bad"]])
    return d


def _knee_at_bsp(d: list, leg: str, td: Num, knee: Num, t: Num, stat: Num) -> list:
    """The knee angle (rad) at each touchdown (BSP): its sums over the steady part and the
    last; the leg's touchdown time (s)."""
    kb = let(td * stat)
    d[D["knee_n"]] = d[D["knee_n"]] + kb
    d[D["knee_sum"]] = d[D["knee_sum"]] + kb * knee
    d[D["knee_sumsq"]] = d[D["knee_sumsq"]] + kb * knee * knee
    d[D["knee_last"]] = select(td, knee, d[D["knee_last"]])
    d[D[f"t_td_{leg}"]] = select(td, t, d[D[f"t_td_{leg}"]])
    return d


def perturbed_steps(d: list, other: float, td: Num, xf: Num, x_hip: Num, t: Num, e: list) -> list:
    """The steps a walker takes on its perturbation (`steps_to_fall`), read before this
    touchdown's bookkeeping (`other`: the other leg's code in last_leg): touchdowns from onset on, and on rough ground from the first
    whose ankle (at `xf` m) is on it. A touchdown is broken when it is the same leg as the
    last, off the rhythm (its interval more than break_tol of step_ref from it) or not ahead
    (the hip at `x_hip` m not past where it was at the last touchdown); a run of broken
    touchdowns (a stumble, a collapse's shuffle) counts as one step, its first."""
    rough_x = e[EXP["rough_x"]]
    on_rough = step(xf - rough_x) + step(rough_x - 0.5 * FAR_M)  # level kinds: from onset
    counts = let(td * step(t - e[EXP["onset"]] + ONSET_EPS) * on_rough)
    ref = e[EXP["step_ref"]]
    interval = t - d[D["t_last_td"]]
    off = step(abs(interval - ref) - e[EXP["break_tol"]] * ref) * step(ref)
    same = step(abs(d[D["last_leg"]] - other) - 0.5)
    back = step(d[D["x_last_td"]] - x_hip + TINY)
    broken = let(step(off + back + same - 0.5))
    d[D["pert_steps"]] = d[D["pert_steps"]] + counts * (1.0 - broken * d[D["in_break"]])
    d[D["in_break"]] = select(counts, broken, d[D["in_break"]])
    return d


def _latch(
    d: list,
    leg: str,
    below: Num,
    real_lift: Num,
    thigh_w: Num,
    u_flex: Num,
    t: Num,
    p: ParamView,
    v: Variant,
) -> list:
    """The posture gate's latch of leg `leg` (`Variant.gate`): set at its trigger (the swing
    thigh's forward extreme, the end of the hip flexor's burst, or the lift-off), cleared
    `gate_off_delay` s after the next touchdown."""
    latch, prev = d[D[f"latch_{leg}"]], d[D[f"prev_{leg}"]]
    if v.gate == "swing_extreme":  # swing thigh turns back: its forward extreme
        trig = (1.0 - below) * step(prev) * step(-thigh_w + TINY)
        sig = thigh_w
    elif v.gate == "flexor_offset":  # the hip flexor's burst ends
        trig = step(prev) * step(-u_flex + TINY)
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
    return d


def settle(s: list, t: Num, e: list, d: list, td_a: Num) -> list:
    """Early exit (Attractors.jl's recurrence idea): at each leg A touchdown after
    `settle_from`, the largest scaled distance of `SETTLE_COORDS` from the limit cycle's
    section state; `settle_k` consecutive touchdowns within `settle_eps` mark the walker
    settled, and the kernel retires it as walking. settle_eps = 0 never settles. The
    controller's state (`SETTLE_DISC`, read here after this touchdown's command) counts
    where its scale inv_* is not 0."""
    dist = 0.0
    values = [(n, s[S[n]]) for n in SETTLE_COORDS] + [(n, d[D[n]]) for n in SETTLE_DISC]
    for name, x in values:
        gap = let(abs(x - e[EXP[f"ref_{name}"]]) * e[EXP[f"inv_{name}"]])
        dist = let(select(step(gap - dist), gap, dist))  # bound: no re-expanded chain
    check = let(td_a * step(t - e[EXP["settle_from"]] + ONSET_EPS) * step(e[EXP["settle_eps"]]))
    close = step(e[EXP["settle_eps"]] - dist)
    n_close = let(select(check, (d[D["n_close"]] + 1.0) * close, d[D["n_close"]]))
    d[D["n_close"]] = n_close
    d[D["last_dist"]] = select(check, dist, d[D["last_dist"]])
    d[D["settled"]] = select(step(n_close - e[EXP["settle_k"]] + 0.5), 1.0, d[D["settled"]])
    return lets(d)


RCOF_LOAD = 0.3  # of body weight: a foot carrying less gives no required friction
RCOF_LIMIT = 0.8  # 1: dry rubber on concrete, the ratio whose excess `rcof_above` counts


def ground_grip(d: list, k: Kin, t: Num, p: ParamView, e: list, v: Variant) -> list:
    """The friction the ground supplies, once a step, after the contact events. With the
    friction cone (`Variant.contact_friction` "cone") each anchor slides along the ground
    so that the spring keeps only the stretch the cone allows (`body.friction_cone`): the
    slid distance from the measurement start on adds to slip_m, and a stance's first slip
    to slip_steps. For a walker on a finite ground (its mu_g, or a slippery patch) or one that
    asks (friction_check): the required coefficient of friction |F_t| / F_n on feet carrying
    at least `RCOF_LOAD` of body weight (its peak, and how many such foot-steps exceed
    `RCOF_LIMIT`). Measured from the earlier of the onset and t_stat on. Compiled in where
    the cone is or the check (`Variant.friction`) is: each walker's measure is its own,
    whatever the batch."""
    d = list(d)
    after = let(step(t - select(step(e[EXP["onset"]] - e[EXP["t_stat"]]), e[EXP["t_stat"]],
                                e[EXP["onset"]]) + ONSET_EPS))  # fmt: skip
    finite = step(MU_CAP - p.mu_g) + step(e[EXP["patch_end"]] - e[EXP["patch_x"]])
    asks = let(step(e[EXP["friction_check"]] + finite))  # 1: this walker's friction is measured
    load = RCOF_LOAD * p.grav * (p.m1 + p.m2 + p.m3 + p.m4 + p.m5)
    peak = d[D["rcof_peak"]]
    for leg, c in zip("ab", contact_terms(k, d, p, e, v), strict=True):
        on = c["on"]
        if v.contact_friction == "cone":
            slid = let(on * (c["stretch"] - c["kept"]))  # m, along the ground
            d[D[f"ax_{leg}"]] = d[D[f"ax_{leg}"]] + slid * c["cs"]
            d[D[f"ay_{leg}"]] = d[D[f"ay_{leg}"]] + slid * c["sn"]
            slips = let(step(abs(slid) - 1e-12) * after)
            d[D["slip_m"]] = d[D["slip_m"]] + abs(slid) * after
            d[D["slip_steps"]] = d[D["slip_steps"]] + slips * (1.0 - d[D[f"slipped_{leg}"]])
            d[D[f"slipped_{leg}"]] = select(slips, 1.0, d[D[f"slipped_{leg}"]]) * on
        loaded = let(on * step(c["fn"] - load) * after * asks)
        ratio = let(abs(c["ft"]) / select(loaded, c["fn"], 1.0))
        peak = let(select(loaded * step(ratio - peak), ratio, peak))
        d[D["rcof_n"]] = d[D["rcof_n"]] + loaded
        d[D["rcof_above"]] = d[D["rcof_above"]] + loaded * step(ratio - RCOF_LIMIT)
    d[D["rcof_peak"]] = peak
    return lets(d)


FRICTION_MIN_LOAD = 0.05  # of body weight: a normal force below this gives no ratio


def friction_peak(s: list, t: Num, p: ParamView, e: list, d: list, v: Variant) -> list:
    """The friction-cone check (`Variant.friction` "on"): the largest |F_t| / F_n (1) the
    ground has had to supply at a step's start since onset, over legs whose normal force is
    at least `FRICTION_MIN_LOAD` of the body weight. The ground has no friction limit; this
    says what coefficient a real one would need."""
    d = list(d)
    k = Kin(s[0:6], s[6:12], p)
    load = FRICTION_MIN_LOAD * p.grav * (p.m1 + p.m2 + p.m3 + p.m4 + p.m5)
    after = step(t - e[EXP["onset"]] + ONSET_EPS)
    peak = d[D["friction_peak"]]
    for on, _sn, _cs, ft, fn in contact_forces(k, d, p, e, v):
        loaded = let(on * step(fn - load) * after)
        ratio = let(abs(ft) / select(loaded, fn, 1.0))
        peak = let(select(loaded * step(ratio - peak), ratio, peak))
    d[D["friction_peak"]] = peak
    return lets(d)


def time_summaries(d: list, dt: Num, e: list, t: Num, vx: Num = 0.0) -> list:
    """Time integrals of the contact pattern over the steady part (after `events`), and each
    φ_c policy's once-a-step bookkeeping from the hip speed `vx` (m/s)."""
    d = list(d)
    for q in policy.POLICIES:
        if q.each_step is not None:
            d = q.each_step(d, dt, e, vx, EXP, D)
    stat = step(t - e[EXP["t_stat"]] + ONSET_EPS)
    a, b = d[D["contact_a"]], d[D["contact_b"]]
    d[D["ds_time"]] = d[D["ds_time"]] + a * b * stat * dt
    d[D["air_time"]] = d[D["air_time"]] + (1.0 - a) * (1.0 - b) * stat * dt
    d[D["stat_time"]] = d[D["stat_time"]] + stat * dt
    return lets(d)


def fall_check(s: list, p: ParamView, h_fall: Num, e: list, d: list, v: Variant) -> tuple[Num, Num]:
    """(fallen, diverged) as 0/1: the hip less than h_fall (m) above the ground under it, or
    a knee below that ground (the ground under the hip: within 0.06 m of the ground under
    the knee on a 0.3 rad ramp, and one terrain evaluation instead of three; on rough
    ground its level is the mean of the levels under the two ankles, drawn this step)."""
    total = 0.0
    for x in s:
        total = total + abs(x)
    diverged = 1.0 - step(1e8 - total)  # NaN fails the comparison too
    ground = smooth_terrain(s[0], e)
    if v.ground == "rough":
        ground = ground + 0.5 * (d[D["rough_a"]] + d[D["rough_b"]])
    ground = let(ground)
    low_hip = step(h_fall - (s[1] - ground))
    knee_a = step(-(s[1] - p.l1 * cosine(s[2]) - ground))
    knee_b = step(-(s[1] - p.l3 * cosine(s[4]) - ground))
    fallen = step(low_hip + knee_a + knee_b)
    return fallen, diverged
