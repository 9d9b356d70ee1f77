"""Known answers for every event of `kernels/events.py`, on plain floats (the equations run
on NumPy and on Taichi alike): the contact anchor and its debounce, the touchdown's
bookkeeping (step counts and sums, the knee at BSP, the off-rhythm step, the speed
policy's command), the posture-gate latches, early exit's settle count, the steady-part
time integrals, the friction peak and the fall check. `make mutation` mutates the file
against them."""

from __future__ import annotations

import math

import pytest

from kernels import batch
from kernels.body import Kin, contact_forces
from kernels.events import (
    FRICTION_MIN_LOAD,
    events,
    fall_check,
    friction_peak,
    settle,
    time_summaries,
)
from kernels.layout import N_NEURON, SETTLE_COORDS, D, initial_discrete
from kernels.params import Params, ParamView, Variant

P = Params()
PV = ParamView(list(P.vector()))
V = Variant()
A_DOWN = 0.89  # hip height (m) that puts a vertical leg A's ankle 1 cm below level ground


def exp(**kw: float) -> list:
    return [float(x) for x in batch.exp_rows(1, **kw)[0]]


def disc(**kw: float) -> list:
    d = [float(x) for x in initial_discrete(0.0, 0.0)]
    for k, v in kw.items():
        d[D[k]] = v
    return d


def state(x1=0.3, x2=A_DOWN, x3=0.0, x4=0.0, x5=0.5, x6=0.5, qd=None, u=None) -> list:
    """Leg A vertical (its ankle at x1, x2 - 0.9), leg B swung up (ankle 0.1 m up)."""
    return [x1, x2, x3, x4, x5, x6] + list(qd or [0.0] * 6) + list(u or [0.0] * 2 * N_NEURON)


def knee_a(s: list) -> float:
    return s[2] - s[3]


# -- contact and touchdown ------------------------------------------------------------------


def test_a_touchdown_anchors_the_ankle_and_counts_once():
    s = state(x3=0.1, x4=-0.05)
    k = Kin(s[0:6], s[6:12], PV)
    assert k.ya < 0 < k.yb
    d = events(s, 1.0, PV, exp(), disc(), V)
    assert d[D["contact_a"]] == 1.0 and d[D["contact_b"]] == 0.0
    assert d[D["ax_a"]] == k.xa and d[D["ay_a"]] == 0.0  # on level ground
    assert d[D["t_td_a"]] == 1.0 and d[D["t_last_td"]] == 1.0 and d[D["last_leg"]] == 0.0
    assert d[D["n_td_a"]] == 1.0 and d[D["n_td_b"]] == 0.0
    assert d[D["x_last_td"]] == 0.3
    assert d[D["knee_last"]] == pytest.approx(0.15)
    # the next step, still below: no second touchdown, the anchor stays
    d2 = events(state(x1=0.31, x3=0.1, x4=-0.05), 1.001, PV, exp(), d, V)
    assert d2[D["n_td_a"]] == 1.0 and d2[D["ax_a"]] == k.xa and d2[D["t_td_a"]] == 1.0


def test_a_touchdown_on_a_step_of_the_ground_anchors_at_its_height():
    s = state(x2=A_DOWN + 0.05)  # ankle 4 cm above level, 1 cm below a 5 cm step
    d = events(s, 1.0, PV, exp(step_x=0.0, step_h=0.05), disc(), V)
    assert d[D["contact_a"]] == 1.0 and d[D["ay_a"]] == pytest.approx(0.05)
    assert events(s, 1.0, PV, exp(), disc(), V)[D["contact_a"]] == 0.0


@pytest.mark.parametrize(
    "t_lo, t_td, counts",
    [
        (1.0 - P.td_min_air - 1e-3, 1.0 - P.td_min_interval - 1e-3, True),
        (1.0 - P.td_min_air + 1e-3, -1e3, False),  # too short in the air: a bounce
        (-1e3, 1.0 - P.td_min_interval + 1e-3, False),  # too soon after the last touchdown
    ],
)
def test_a_touchdown_is_debounced_by_air_time_and_interval(t_lo, t_td, counts):
    d = events(state(), 1.0, PV, exp(), disc(t_lo_a=t_lo, t_td_a=t_td), V)
    assert d[D["contact_a"]] == 1.0  # contact is the ankle below the ground, debounced or not
    assert d[D["ax_a"]] == 0.3  # the anchor is set at every contact onset
    assert d[D["n_td_a"]] == float(counts)
    assert d[D["t_td_a"]] == (1.0 if counts else t_td)


def test_a_lift_off_clears_contact_and_stamps_the_time():
    up = state(x2=A_DOWN + 0.05)
    d = events(up, 2.0, PV, exp(), disc(contact_a=1.0, t_lo_a=-5.0, ax_a=0.2), V)
    assert d[D["contact_a"]] == 0.0 and d[D["t_lo_a"]] == 2.0 and d[D["ax_a"]] == 0.2
    still = events(up, 2.0, PV, exp(), disc(t_lo_a=-5.0), V)  # not in contact: no lift-off
    assert still[D["t_lo_a"]] == -5.0


def _td(t: float, last_leg: float, t_last: float, t_stat: float = 0.0, **e) -> list:
    d0 = disc(last_leg=last_leg, t_last_td=t_last)
    return events(state(x3=0.1, x4=-0.05), t, PV, exp(t_stat=t_stat, **e), d0, V)


def test_alternating_steps_are_counted_and_summed_after_the_steady_start():
    d = _td(3.0, last_leg=1.0, t_last=2.6)  # leg A after leg B, 0.4 s later
    assert d[D["n_alt"]] == 1.0 and d[D["n_same"]] == 0.0
    assert d[D["step_sum"]] == pytest.approx(0.4)
    assert d[D["step_sumsq"]] == pytest.approx(0.16)
    assert d[D["knee_n"]] == 1.0
    assert d[D["knee_sum"]] == pytest.approx(0.15)
    assert d[D["knee_sumsq"]] == pytest.approx(0.0225)
    same = _td(3.0, last_leg=0.0, t_last=2.6)  # leg A after leg A
    assert same[D["n_alt"]] == 0.0 and same[D["n_same"]] == 1.0 and same[D["step_sum"]] == 0.0
    early = _td(3.0, last_leg=1.0, t_last=2.6, t_stat=3.5)  # before the steady part
    for k in ("n_alt", "n_same", "step_sum", "knee_n", "knee_sum"):
        assert early[D[k]] == 0.0, k
    assert early[D["n_td_a"]] == 1.0 and early[D["knee_last"]] == pytest.approx(0.15)
    at = _td(3.0, last_leg=1.0, t_last=2.6, t_stat=3.0)  # the steady part opens at t_stat
    assert at[D["n_alt"]] == 1.0


@pytest.mark.parametrize(
    "interval, last_leg, win_end, ref, bad",
    [
        (0.40, 1.0, 2.0, 0.40, False),  # on rhythm
        (0.43, 1.0, 2.0, 0.40, True),  # 7.5 % off, beyond the 5 % tolerance
        (0.41, 1.0, 2.0, 0.40, False),  # 2.5 % off: within it
        (0.40, 0.0, 2.0, 0.40, True),  # on time but the same leg again
        (0.43, 1.0, 3.5, 0.40, False),  # still inside the window: not judged
        (0.43, 1.0, 2.0, 0.0, False),  # no reference rhythm: never judged
    ],
)
def test_the_last_off_rhythm_step_is_stamped_after_the_window(
    interval, last_leg, win_end, ref, bad
):
    d = _td(3.0, last_leg, 3.0 - interval, onset=1.0, window=win_end - 1.0, step_ref=ref)
    assert d[D["t_last_bad"]] == (3.0 if bad else -1e3)


def test_the_speed_command_is_taken_at_a_real_touchdown_only():
    e = dict(policy=1.0, speed_gain=0.5, speed_gain_slow=0.5, v_ref=1.0)
    e |= dict(phi_c_min=-3.0, phi_c_max=3.0)
    d0 = disc(last_leg=1.0, t_last_td=2.5, x_last_td=-0.2)
    d = events(state(x3=0.1, x4=-0.05), 3.0, PV, exp(**e), d0, V)
    assert d[D["cmd_set"]] == 1.0
    assert d[D["v_step"]] == pytest.approx(1.0)  # 0.5 m in 0.5 s
    assert d[D["phi_cmd"]] == pytest.approx(P.phi_normal)  # at v_ref: the normal phi_c
    first = events(state(x3=0.1, x4=-0.05), 3.0, PV, exp(**e), disc(), V)  # none before it
    assert first[D["cmd_set"]] == 0.0 and first[D["v_step"]] == 0.0
    assert first[D["n_td_a"]] == 1.0  # a touchdown all the same
    once = disc(last_leg=1.0, t_last_td=3.0, x_last_td=-0.2)  # both feet in one step
    both = events(state(x3=0.1, x4=-0.05), 3.0, PV, exp(**e), once, V)
    assert both[D["cmd_set"]] == 0.0
    recent = disc(last_leg=1.0, t_last_td=-99.0, x_last_td=-0.2)  # after t = -100 s: counts
    assert events(state(), 1.0, PV, exp(**e), recent, V)[D["cmd_set"]] == 1.0


# -- the posture-gate latches ---------------------------------------------------------------


@pytest.mark.parametrize("gate", ["swing_extreme", "flexor_offset", "liftoff"])
def test_a_latch_sets_at_its_trigger_and_clears_after_the_next_touchdown(gate):
    v = Variant(gate=gate)
    up = state(x2=A_DOWN + 0.05)  # leg A in the air
    if gate == "swing_extreme":  # the swing thigh turns back: its forward extreme
        s_on, prev, contact = state(x2=A_DOWN + 0.05, qd=[0, 0, -0.1, 0, 0, 0]), 0.2, 0.0
    elif gate == "flexor_offset":  # the hip flexor's burst ends
        u = [0.0] * 2 * N_NEURON
        u[0] = -0.1  # u1 (neuron 1: hip flexor A)
        s_on, prev, contact = state(x2=A_DOWN + 0.05, u=u), 0.3, 0.0
    else:  # the lift-off itself
        s_on, prev, contact = up, 0.0, 1.0
    d0 = disc(prev_a=prev, contact_a=contact, t_td_a=0.5)
    d = events(s_on, 1.0, PV, exp(), d0, v)
    assert d[D["latch_a"]] == 1.0 and d[D["t_set_a"]] == 1.0 and d[D["latch_b"]] == 0.0
    later = events(up, 1.2, PV, exp(), {**dict(enumerate(d)), D["prev_a"]: -1.0}.values(), v)
    assert later[D["latch_a"]] == 1.0 and later[D["t_set_a"]] == 1.0  # held, not re-set
    # touchdown at 1.5 s; the latch clears gate_off_delay after it
    held = disc(latch_a=1.0, t_set_a=1.0, t_td_a=1.5, contact_a=1.0, prev_a=-1.0)
    before = events(state(), 1.5 + P.gate_off_delay - 1e-3, PV, exp(), held, v)
    after = events(state(), 1.5 + P.gate_off_delay + 1e-3, PV, exp(), held, v)
    assert before[D["latch_a"]] == 1.0 and after[D["latch_a"]] == 0.0
    set_later = disc(latch_a=1.0, t_set_a=1.6, t_td_a=1.5, contact_a=1.0, prev_a=-1.0)
    assert events(state(), 2.0, PV, exp(), set_later, v)[D["latch_a"]] == 1.0  # not its td


@pytest.mark.parametrize("gate", ["swing_extreme", "flexor_offset"])
def test_a_latch_waits_for_its_signal_to_cross_zero(gate):
    v = Variant(gate=gate)
    u = [0.0] * 2 * N_NEURON
    u[0] = 0.2  # the hip flexor still bursting
    s = state(x2=A_DOWN + 0.05, qd=[0, 0, 0.3, 0, 0, 0], u=u)  # the thigh still swinging
    d = events(s, 1.0, PV, exp(), disc(prev_a=0.1), v)
    assert d[D["latch_a"]] == 0.0
    assert d[D["prev_a"]] == (0.3 if gate == "swing_extreme" else 0.2)  # the signal, kept
    falling = disc(prev_a=-0.1)  # the signal was already below zero: no crossing now
    neg = state(x2=A_DOWN + 0.05, qd=[0, 0, -0.3, 0, 0, 0], u=[-0.2] * 2 * N_NEURON)
    assert events(neg, 1.0, PV, exp(), falling, v)[D["latch_a"]] == 0.0
    if gate == "swing_extreme":  # a thigh in stance turning back is no swing extreme
        stance = state(qd=[0, 0, -0.3, 0, 0, 0])
        assert events(stance, 1.0, PV, exp(), disc(prev_a=0.1), v)[D["latch_a"]] == 0.0


def test_the_literal_gate_keeps_no_latch():
    d = events(state(x2=A_DOWN + 0.05), 1.0, PV, exp(), disc(contact_a=1.0, prev_a=0.5), V)
    assert d[D["latch_a"]] == 0.0 and d[D["prev_a"]] == 0.5 and d[D["t_set_a"]] == -1e3


# -- whole-run summaries --------------------------------------------------------------------


def test_the_lowest_hip_and_the_steady_start_are_tracked():
    d = events(state(x2=1.2), 1.0, PV, exp(t_stat=2.0), disc(hip_min=1.5), V)
    assert d[D["hip_min"]] == 1.2 and d[D["x_stat"]] == 0.3 and d[D["t_stat_reached"]] == 1.0
    d = events(state(x2=1.3), 2.5, PV, exp(t_stat=2.0), d, V)
    assert d[D["hip_min"]] == 1.2  # not higher
    assert d[D["x_stat"]] == 0.3 and d[D["t_stat_reached"]] == 1.0  # frozen after t_stat


def test_time_summaries_integrate_the_contact_pattern_and_low_pass_the_speed():
    d = time_summaries(
        disc(contact_a=1.0, contact_b=1.0, v_filt=1.0), 0.01, exp(speed_tau=0.09), 2.0, 2.0
    )
    assert d[D["v_filt"]] == pytest.approx(1.0 + 0.01 / 0.1 * 1.0)  # implicit Euler
    assert d[D["ds_time"]] == pytest.approx(0.01) and d[D["air_time"]] == 0.0
    assert d[D["stat_time"]] == pytest.approx(0.01)
    air = time_summaries(disc(), 0.01, exp(), 2.0, 1.5)
    assert air[D["air_time"]] == pytest.approx(0.01) and air[D["ds_time"]] == 0.0
    assert air[D["v_filt"]] == 1.5  # tau = 0: the filtered speed is the speed
    single = time_summaries(disc(contact_a=1.0), 0.01, exp(), 2.0)
    assert single[D["air_time"]] == 0.0 and single[D["ds_time"]] == 0.0
    early = time_summaries(disc(), 0.01, exp(t_stat=3.0), 2.0)
    assert early[D["stat_time"]] == 0.0 and early[D["air_time"]] == 0.0


# -- early exit ----------------------------------------------------------------------------


def _settle_exp(eps: float = 0.1, k: float = 2.0, settle_from: float = 1.0, **extra) -> list:
    e = dict(settle_eps=eps, settle_k=k, settle_from=settle_from)
    e.update({f"ref_{n}": 0.0 for n in SETTLE_COORDS})
    e.update({f"inv_{n}": 1.0 for n in SETTLE_COORDS})
    e.update(extra)
    return exp(**e)


def _near(gap: float = 0.05) -> list:
    """A state whose largest settle coordinate is `gap` from the zero section state."""
    s = [0.0] * (12 + 2 * N_NEURON)
    s[1] = gap
    return s


def test_settle_counts_consecutive_touchdowns_near_the_cycle():
    e = _settle_exp()
    d = settle(_near(0.05), 2.0, e, disc(), 1.0)
    assert d[D["n_close"]] == 1.0 and d[D["last_dist"]] == pytest.approx(0.05)
    assert d[D["settled"]] == 0.0
    d = settle(_near(0.06), 2.5, e, d, 1.0)
    assert d[D["n_close"]] == 2.0 and d[D["settled"]] == 1.0  # settle_k = 2
    far = settle(_near(0.2), 2.5, e, disc(n_close=1.0), 1.0)
    assert far[D["n_close"]] == 0.0 and far[D["last_dist"]] == pytest.approx(0.2)  # restarts
    no_td = settle(_near(0.05), 2.0, e, disc(n_close=1.0), 0.0)
    assert no_td[D["n_close"]] == 1.0 and no_td[D["last_dist"]] == -1.0  # not a touchdown
    early = settle(_near(0.05), 0.5, e, disc(), 1.0)
    assert early[D["n_close"]] == 0.0  # before settle_from
    assert settle(_near(0.05), 1.0, e, disc(), 1.0)[D["n_close"]] == 1.0  # from it on
    off = settle(_near(0.0), 2.0, _settle_exp(eps=0.0), disc(), 1.0)
    assert off[D["n_close"]] == 0.0 and off[D["settled"]] == 0.0  # eps 0: never


def test_settle_takes_the_largest_scaled_gap_and_ignores_unscaled_coordinates():
    s = _near(0.05)
    s[7] = 0.3  # dx2: 0.3 away, scaled by 1/10
    e = _settle_exp(inv_dx2=0.1, ref_x3=0.5, inv_x3=0.0)  # x3 0.5 away but not counted
    d = settle(s, 2.0, e, disc(), 1.0)
    assert d[D["last_dist"]] == pytest.approx(0.05)
    s[7] = 0.8
    assert settle(s, 2.0, e, disc(), 1.0)[D["last_dist"]] == pytest.approx(0.08)
    # the speed controller's own state counts where it is scaled
    ctl = _settle_exp(ref_phi_cmd=0.1, inv_phi_cmd=2.0)
    assert settle(_near(0.0), 2.0, ctl, disc(phi_cmd=0.2), 1.0)[D["last_dist"]] == pytest.approx(
        0.2
    )
    vf = _settle_exp(ref_v_filt=1.0, inv_v_filt=1.0)
    assert settle(_near(0.0), 2.0, vf, disc(v_filt=1.3), 1.0)[D["last_dist"]] == pytest.approx(0.3)


def test_settle_runs_inside_events_on_leg_a_touchdowns():
    e = _settle_exp(k=1.0)
    s = state(x3=0.1, x4=-0.05)
    gap = max(abs(x) for x in s[1:])  # every coordinate scaled by 1 around 0
    d = events(s, 2.0, PV, _settle_exp(k=1.0, settle_eps=gap + 0.01), disc(), V)
    assert d[D["settled"]] == 1.0 and d[D["last_dist"]] == pytest.approx(gap)
    b_only = state(x3=0.5, x4=0.5, x5=0.0, x6=0.0)  # leg B touches down, leg A in the air
    d = events(b_only, 2.0, PV, e, disc(), V)
    assert d[D["n_td_b"]] == 1.0 and d[D["n_close"]] == 0.0 and d[D["last_dist"]] == -1.0


# -- the friction peak ----------------------------------------------------------------------


def _sliding_stance(x2: float = A_DOWN - 0.01, vy: float = -0.1) -> tuple[list, list]:
    s = state(x2=x2, qd=[0.2, vy, 0, 0, 0, 0])
    d = disc(contact_a=1.0, ax_a=0.25, ay_a=0.0)
    return s, d


def test_the_friction_peak_is_the_largest_loaded_ratio_after_onset():
    v = Variant(friction="on")
    s, d = _sliding_stance()
    k = Kin(s[0:6], s[6:12], PV)
    (on, _, _, ft, fn), _b = contact_forces(k, d, PV, exp(), v)
    body_weight = P.grav * (P.m1 + P.m2 + P.m3 + P.m4 + P.m5)
    assert on == 1.0 and fn > FRICTION_MIN_LOAD * body_weight and ft != 0.0
    got = friction_peak(s, 1.0, PV, exp(onset=0.5), d, v)[D["friction_peak"]]
    assert got == pytest.approx(abs(ft) / fn, rel=1e-12)
    assert friction_peak(s, 1.0, PV, exp(onset=1.5), d, v)[D["friction_peak"]] == 0.0
    assert friction_peak(s, 1.0, PV, exp(onset=1.0), d, v)[D["friction_peak"]] > 0.0
    high = {**dict(enumerate(d)), D["friction_peak"]: 50.0}.values()
    assert friction_peak(s, 1.0, PV, exp(onset=0.5), list(high), v)[D["friction_peak"]] == 50.0


def test_a_lightly_loaded_foot_gives_no_friction_ratio():
    v = Variant(friction="on")
    body_weight = P.grav * (P.m1 + P.m2 + P.m3 + P.m4 + P.m5)
    s, d = _sliding_stance(A_DOWN + 0.01 - 1e-3, vy=0.0)  # 1 mm deep, not moving down
    on, _, _, ft, fn = contact_forces(Kin(s[0:6], s[6:12], PV), d, PV, exp(), v)[0]
    assert on == 1.0 and 0 < fn < FRICTION_MIN_LOAD * body_weight and ft != 0.0
    assert friction_peak(s, 1.0, PV, exp(onset=0.5), d, v)[D["friction_peak"]] == 0.0


# -- the fall check -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "s, e, h_fall, fallen",
    [
        (state(x2=0.9), {}, 0.5, 0.0),
        (state(x2=0.49), {}, 0.5, 1.0),  # the hip below h_fall
        (state(x2=0.51), {}, 0.5, 0.0),
        (state(x2=0.6), dict(step_x=0.0, step_h=0.15), 0.5, 1.0),  # 0.45 m above a step
        (state(x2=0.6), dict(step_x=0.0, step_h=0.05), 0.5, 0.0),  # 0.55 m above it
        (state(x2=0.3, x3=0.0, x5=1.0), {}, 0.1, 1.0),  # knee A below the ground
        (state(x2=0.3, x3=1.0, x5=0.0), {}, 0.1, 1.0),  # knee B below the ground
        (state(x2=0.3, x3=1.0, x5=1.0), {}, 0.1, 0.0),  # both knees above it
    ],
)
def test_a_fall_is_a_low_hip_or_a_knee_on_the_ground(s, e, h_fall, fallen):
    f, div = fall_check(s, PV, h_fall, exp(**e), disc(), V)
    assert f == fallen and div == 0.0


def test_a_state_that_blows_up_or_is_nan_has_diverged():
    big = state()
    big[12] = 2e8
    assert fall_check(big, PV, 0.5, exp(), disc(), V)[1] == 1.0
    ok = state()
    ok[12] = 0.99e8 - sum(abs(x) for x in ok)
    assert fall_check(ok, PV, 0.5, exp(), disc(), V)[1] == 0.0
    nan = state()
    nan[3] = math.nan
    assert fall_check(nan, PV, 0.5, exp(), disc(), V)[1] == 1.0


def test_on_rough_ground_the_fall_check_uses_the_levels_under_both_ankles():
    rough = Variant(ground="rough")
    d = disc(rough_a=0.1, rough_b=0.0)  # the mean level under the hip: 0.05 m
    assert fall_check(state(x2=0.54), PV, 0.5, exp(), d, rough)[0] == 1.0
    assert fall_check(state(x2=0.56), PV, 0.5, exp(), d, rough)[0] == 0.0
    assert fall_check(state(x2=0.54), PV, 0.5, exp(), d, V)[0] == 0.0  # smooth: ignored
    other = disc(rough_a=0.0, rough_b=0.1)  # the same mean from the other ankle
    assert fall_check(state(x2=0.54), PV, 0.5, exp(), other, rough)[0] == 1.0


# -- boundaries the tests above leave open ------------------------------------------------


def test_a_contact_held_below_the_ground_is_no_new_onset_and_keeps_its_anchor():
    d0 = disc(contact_a=1.0, ax_a=0.2, ay_a=0.0, t_lo_a=-5.0, t_td_a=0.5)
    d = events(state(), 1.0, PV, exp(), d0, V)
    assert d[D["ax_a"]] == 0.2 and d[D["ay_a"]] == 0.0 and d[D["t_lo_a"]] == -5.0
    assert d[D["t_td_a"]] == 0.5 and d[D["n_td_a"]] == 0.0


def test_leg_b_touches_down_after_leg_a_as_an_alternating_step():
    b = state(x3=0.5, x4=0.5, x5=0.05, x6=-0.02)  # leg B down, leg A up
    d = events(b, 3.0, PV, exp(), disc(last_leg=0.0, t_last_td=2.6), V)
    assert d[D["n_td_b"]] == 1.0 and d[D["last_leg"]] == 1.0
    assert d[D["knee_last"]] == pytest.approx(0.07)  # leg B's knee: x5 - x6
    assert d[D["n_alt"]] == 1.0 and d[D["n_same"]] == 0.0
    again = events(b, 3.0, PV, exp(), disc(last_leg=1.0, t_last_td=2.6), V)
    assert again[D["n_same"]] == 1.0 and again[D["n_alt"]] == 0.0


def test_the_speed_command_needs_a_touchdown_after_t_minus_100_s():
    e = dict(policy=1.0, speed_gain=0.5, v_ref=1.0, phi_c_min=-3.0, phi_c_max=3.0)
    old = disc(last_leg=1.0, t_last_td=-100.5, x_last_td=-0.2)
    assert events(state(), 1.0, PV, exp(**e), old, V)[D["cmd_set"]] == 0.0


def test_a_signal_that_reaches_exactly_zero_triggers_the_latch():
    for gate, s in (
        ("swing_extreme", state(x2=A_DOWN + 0.05)),  # thigh rate exactly 0
        ("flexor_offset", state(x2=A_DOWN + 0.05)),  # flexor exactly 0
    ):
        d = events(s, 1.0, PV, exp(), disc(prev_a=0.2), Variant(gate=gate))
        assert d[D["latch_a"]] == 1.0, gate


def test_a_latched_gate_is_not_set_again_by_a_second_trigger():
    v = Variant(gate="swing_extreme")
    s = state(x2=A_DOWN + 0.05, qd=[0, 0, -0.1, 0, 0, 0])
    d = events(s, 1.2, PV, exp(), disc(latch_a=1.0, t_set_a=1.0, t_td_a=0.5, prev_a=0.2), v)
    assert d[D["latch_a"]] == 1.0 and d[D["t_set_a"]] == 1.0


def test_the_liftoff_gate_needs_a_lift_off_after_the_touchdown_interval():
    v = Variant(gate="liftoff")
    up = state(x2=A_DOWN + 0.05, qd=[0, 0, 0.4, 0, 0, 0])
    soon = disc(contact_a=1.0, t_td_a=1.0 - P.td_min_interval + 0.05)
    d = events(up, 1.0, PV, exp(), soon, v)
    assert d[D["contact_a"]] == 0.0 and d[D["latch_a"]] == 0.0  # a bounce, not a lift-off
    late = disc(contact_a=1.0, t_td_a=1.0 - P.td_min_interval - 0.05)
    d = events(up, 1.0, PV, exp(), late, v)
    assert d[D["latch_a"]] == 1.0 and d[D["prev_a"]] == 0.4  # its signal: the thigh rate


def test_leg_b_latches_on_its_own_thigh():
    v = Variant(gate="swing_extreme")
    s = state(x5=0.5, x6=0.5, qd=[0, 0, 0.3, 0, -0.1, 0])  # leg B's thigh turns back
    d = events(s, 1.0, PV, exp(), disc(prev_b=0.2, prev_a=0.2), v)
    assert d[D["latch_b"]] == 1.0 and d[D["prev_b"]] == -0.1
    assert d[D["latch_a"]] == 0.0 and d[D["prev_a"]] == 0.3


def test_on_rough_ground_a_foot_lands_on_the_level_drawn_under_it():
    from kernels.body import rough_level

    rough = Variant(ground="rough")
    e = exp(rough_x=-5.0, rough_sigma=0.02, rough_step=0.3, rough_seed=3.0)
    s = state(x2=A_DOWN)
    xa = Kin(s[0:6], s[6:12], PV).xa
    level = rough_level(xa, e)
    assert level != 0.0
    d = events(state(x2=A_DOWN + 0.01 + level - 0.001), 1.0, PV, e, disc(), rough)
    assert d[D["rough_a"]] == level and d[D["contact_a"]] == 1.0
    assert d[D["ay_a"]] == pytest.approx(level)
    d = events(state(x2=A_DOWN + 0.01 + level + 0.001), 1.0, PV, e, disc(), rough)
    assert d[D["contact_a"]] == 0.0
    assert events(s, 1.0, PV, e, disc(), V)[D["rough_a"]] == 0.0  # smooth: never drawn


def test_the_fall_check_reads_the_ground_under_the_hip_not_above_it():
    before = state(x1=0.3, x2=0.6)  # hip before a step at x = 0.5 m, 0.6 m up
    assert fall_check(before, PV, 0.5, exp(step_x=0.5, step_h=0.15), disc(), V)[0] == 0.0


def test_divergence_is_the_state_sum_beyond_1e8():
    s = state(x1=0.0, x2=0.0, x5=0.0, x6=0.0)
    s[12] = 1e8 + 0.5
    assert fall_check(s, PV, -1.0, exp(), disc(), V)[1] == 1.0
    s[12] = 1e8 - 0.5
    assert fall_check(s, PV, -1.0, exp(), disc(), V)[1] == 0.0
