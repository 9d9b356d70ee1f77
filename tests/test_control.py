"""Known answers for every term of `kernels/control.py`, on plain floats (the equations run
on NumPy and on Taichi alike): the push and its window, the ankle factors, phi_c under both
policies, the speed command with its asymmetric gain and clamp, the gates of Eq. 2, the
posture torque and the active torques. `make mutation` mutates this file against them."""

from __future__ import annotations

import math

import pytest

from kernels import batch
from kernels.blocks.policy import speed_command
from kernels.control import (
    active_torques,
    ankle_levels,
    phi_c,
    posture_gates,
    posture_torque,
    push_force,
)
from kernels.layout import EXP, D, initial_discrete
from kernels.params import Params, ParamView, Variant

P = Params(
    phi_normal=0.157,
    pb1=600.0,
    pb2=9.0,
    p1=40.0,
    p2=25.0,
    p3=19.0,
    p4=6.5,
    pe=1400.0,
    pv=8.0,
    x0=0.12,
    alpha_l=1.1,
    alpha_r=0.9,
    gate_on_delay=0.05,
)
PV = ParamView(list(P.vector()))


def exp(**kw: float) -> list:
    row = batch.exp_rows(1, **kw)[0]
    return [float(x) for x in row]


def disc(**kw: float) -> list:
    d = [float(x) for x in initial_discrete(0.0, 0.0)]
    for k, v in kw.items():
        d[D[k]] = v
    return d


def test_gusts_blow_in_the_first_half_of_each_period_from_onset():
    e = exp(onset=2.0, gust=30.0, gust_period=0.8, sustained=-7.0)
    assert push_force(1.999, e) == 0.0
    assert push_force(2.0, e) == 23.0  # on from the onset itself
    assert push_force(2.399, e) == 23.0
    assert push_force(2.4, e) == -7.0  # the second half: off
    assert push_force(2.799, e) == -7.0
    assert push_force(2.8, e) == 23.0  # the next period
    assert push_force(2.0 + 0.8 * 1000 + 0.1, e) == 23.0
    assert push_force(2.0 + 0.8 * 1000 + 0.5, e) == -7.0
    assert push_force(2.7, exp(onset=2.0, gust=30.0)) == 0.0  # default period 1 s: off
    assert push_force(3.0, exp(onset=2.0, gust=30.0)) == 30.0  # and on again
    assert push_force(2.0, exp(onset=2.0, gust_period=0.8)) == 0.0  # no gust, no force
    e = exp(onset=2.1, gust=30.0, gust_period=0.8)  # counted from the onset, not from t = 0
    assert push_force(2.35, e) == 30.0 and push_force(2.55, e) == 0.0


def test_the_push_acts_in_its_window_and_a_sustained_force_from_onset():
    e = exp(force=80.0, onset=2.0, duration=0.5, sustained=-7.0)
    assert push_force(1.999, e) == 0.0
    assert push_force(2.0, e) == 80.0 - 7.0  # opens at the onset itself
    assert push_force(2.25, e) == 73.0
    assert push_force(2.4999, e) == 73.0
    assert push_force(2.5001, e) == -7.0  # the push ends, the sustained force stays
    assert push_force(50.0, e) == -7.0
    assert push_force(0.0, exp()) == 0.0


def test_the_ankle_factors_hold_in_their_window_only():
    e = exp(onset=1.0, ankle_duration=2.0, ankle_a=0.3, ankle_b=0.6)
    assert ankle_levels(0.99, e) == (1.0, 1.0)
    assert ankle_levels(1.0, e) == (0.3, 0.6)
    assert ankle_levels(2.9, e) == (0.3, 0.6)
    assert ankle_levels(3.01, e) == (1.0, 1.0)


def test_phi_c_is_phi_m_in_the_window_under_the_window_policy():
    e = exp(onset=3.0, window=2.0, phi_m=0.01)
    assert phi_c(2.99, e, PV) == P.phi_normal
    assert phi_c(3.0, e, PV) == 0.01
    assert phi_c(4.99, e, PV) == 0.01
    assert phi_c(5.01, e, PV) == P.phi_normal
    d = disc(cmd_set=1.0, phi_cmd=0.2)
    assert phi_c(4.0, e, PV, d) == 0.01  # policy 0: the window, whatever the command


def test_phi_c_follows_the_speed_command_from_onset_under_the_speed_policy():
    e = exp(onset=3.0, window=2.0, phi_m=0.01, policy=1.0)
    set_ = disc(cmd_set=1.0, phi_cmd=0.2)
    unset = disc(cmd_set=0.0, phi_cmd=0.2)
    assert phi_c(2.5, e, PV, set_) == P.phi_normal  # before onset: the window (unopened)
    assert phi_c(3.0, e, PV, set_) == 0.2  # from the onset itself
    assert phi_c(3.5, e, PV, set_) == 0.2
    assert phi_c(30.0, e, PV, set_) == 0.2  # no window end for the policy
    assert phi_c(3.5, e, PV, unset) == P.phi_normal  # no measured step yet


def test_the_speed_command_is_the_policy_with_its_asymmetric_gain_and_clamp():
    e = exp(speed_gain=1.5, speed_gain_slow=0.5, v_ref=1.2, phi_c_min=-0.2, phi_c_max=0.25)
    d = disc(x_last_td=10.0, v_filt=9.9)
    v, cmd = speed_command(10.65, 0.5, 1.0, e, d, PV, EXP, D)  # 0.65 m in 0.5 s: 1.3 m/s
    assert v == pytest.approx(1.3)
    assert cmd == pytest.approx(P.phi_normal - 1.5 * 0.1)  # faster: the forward gain
    v, cmd = speed_command(10.55, 0.5, 1.0, e, d, PV, EXP, D)  # 1.1 m/s: slower, the slow gain
    assert cmd == pytest.approx(P.phi_normal + 0.5 * 0.1)
    _, cmd = speed_command(12.0, 0.5, 1.0, e, d, PV, EXP, D)  # 4 m/s: clamped at the floor
    assert cmd == -0.2
    _, cmd = speed_command(10.0, 0.5, 1.0, e, d, PV, EXP, D)  # 0 m/s: 0.157 + 0.6 -> ceiling
    assert cmd == 0.25
    # a touchdown that is not real (real = 0) divides by interval + 1, never by 0
    v, _ = speed_command(10.65, 0.0, 0.0, e, d, PV, EXP, D)
    assert v == pytest.approx(0.65)
    # with a sensor time constant the command reads the filtered speed
    ef = exp(speed_gain=1.5, speed_gain_slow=0.5, v_ref=1.2, speed_tau=0.3, phi_c_max=9.0)
    df = disc(x_last_td=10.0, v_filt=1.4)
    v, cmd = speed_command(10.65, 0.5, 1.0, ef, df, PV, EXP, D)
    assert v == pytest.approx(1.3) and cmd == pytest.approx(P.phi_normal - 1.5 * 0.2)


class _K:
    """The ankle heights the contact gate reads."""

    xa, ya, xb, yb = 0.3, -0.01, 0.9, 0.02


U = [0.0] * 16


def _u(u13: float, u14: float, u15: float, u16: float) -> list:
    u = list(U)
    u[12:16] = [u13, u14, u15, u16]
    return u


@pytest.mark.parametrize(
    "u, want",
    [
        ((0.5, -0.1, 0.5, 0.4), (1.0, 0.0)),  # A: 13 on, 14 off -> open; B: both on -> shut
        ((-0.1, 0.3, 0.2, -0.3), (0.0, 1.0)),
        ((-0.1, -0.2, -0.3, -0.4), (0.0, 0.0)),
    ],
)
def test_the_literal_gate_is_eq2s_g_of_g13_minus_g14(u, want):
    d = disc()
    assert posture_gates(_u(*u), _K(), 0.0, d, PV, Variant(gate="literal")) == want
    swapped = posture_gates(_u(*u), _K(), 0.0, d, PV, Variant(gate="swap"))
    assert swapped == (want[1], want[0])


def test_the_contact_gate_needs_contact_and_the_foot_at_the_ground():
    e = exp()
    d = disc(contact_a=1.0, contact_b=1.0)
    assert posture_gates(U, _K(), 0.0, d, PV, Variant(gate="contact"), e) == (1.0, 0.0)
    d = disc(contact_a=0.0, contact_b=1.0)
    assert posture_gates(U, _K(), 0.0, d, PV, Variant(gate="contact"), e) == (0.0, 0.0)
    assert posture_gates(U, _K(), 0.0, d, PV, Variant(gate="always")) == (1.0, 1.0)


def test_the_contact_gate_reads_each_legs_own_rough_level():
    """On rough ground each ankle's ground is the level drawn under that leg: A at -0.01 m
    is above a level of -0.02 m (shut), B at +0.02 m is below one of +0.03 m (open)."""
    e, v = exp(), Variant(gate="contact", ground="rough")
    d = disc(contact_a=1.0, contact_b=1.0, rough_a=-0.02, rough_b=0.03)
    assert posture_gates(U, _K(), 0.0, d, PV, v, e) == (0.0, 1.0)
    d = disc(contact_a=1.0, contact_b=1.0, rough_a=0.0, rough_b=0.0)
    assert posture_gates(U, _K(), 0.0, d, PV, v, e) == (1.0, 0.0)  # the level ground's


def test_a_latched_gate_opens_its_delay_after_the_latch_is_set():
    d = disc(latch_a=1.0, t_set_a=2.0, latch_b=0.0, t_set_b=2.0)
    v = Variant(gate="swing_extreme")
    assert posture_gates(U, _K(), 2.049, d, PV, v) == (0.0, 0.0)
    assert posture_gates(U, _K(), 2.05, d, PV, v) == (1.0, 0.0)  # exactly at the delay
    d = disc(latch_a=1.0, t_set_a=2.0, latch_b=1.0, t_set_b=1.9)
    assert posture_gates(U, _K(), 2.0, d, PV, v) == (0.0, 1.0)
    d = disc(latch_a=0.0, t_set_a=2.0, latch_b=1.0, t_set_b=2.0)
    assert posture_gates(U, _K(), 2.05, d, PV, v) == (0.0, 1.0)  # B exactly at its delay
    assert posture_gates(U, _K(), 2.049, d, PV, v) == (0.0, 0.0)  # B just before it
    d = disc(latch_a=0.0, t_set_a=-5.0, latch_b=1.0, t_set_b=-5.0)  # set long ago
    assert posture_gates(U, _K(), 1.0, d, PV, v) == (0.0, 1.0)


def test_the_posture_torque_is_eq2_with_its_damper():
    t = posture_torque(0.3, 2.0, 1.0, 0.1, PV, Variant())
    assert t == pytest.approx(600.0 * 0.2 + 9.0 * 2.0)
    assert posture_torque(0.3, 2.0, 0.0, 0.1, PV, Variant()) == 0.0
    lit = posture_torque(0.3, 2.0, 1.0, 0.1, PV, Variant(posture_damping="literal_square"))
    assert lit == pytest.approx(600.0 * 0.2 - 9.0 * 4.0)


def _y(**kw: float) -> list:
    y = [0.0] * 16
    for k, v in kw.items():
        y[int(k[1:])] = v
    return y


def test_the_active_torques_are_the_seeds_t_r1_to_t_r6():
    """Each neuron output at its own value, so that each term is told apart."""
    y = _y(y0=1.1, y1=0.2, y2=0.7, y3=0.05, y4=0.9, y5=0.3, y6=0.4, y7=1.3, y8=0.15, y9=0.6)
    y[10], y[11] = 0.8, 0.25
    q = [0.0, 0.9, 0.35, 0.1, -0.2, -0.3]
    qd = [1.2, 0.0, 0.5, 0.0, -0.7, 0.0]
    fg = (0.0, 120.0, 0.0, 0.0)  # leg A on the ground, leg B in the air
    tr = active_torques(q, qd, y, fg, (3.0, -2.0), PV, Variant(), ankle=(0.5, 1.0))
    ea = max(0.35 + 0.2 - 0.12, 0.0)  # the hip limit: only A's thighs are far enough apart
    lim_a = -1400.0 * ea * ea - 8.0 * (0.5 + 0.7)
    assert tr[0] == pytest.approx(40.0 * (1.1 - 0.2) + lim_a)
    assert tr[1] == pytest.approx(25.0 * (0.7 - 0.05) + 3.0)
    assert tr[2] == pytest.approx(1.1 * 0.5 * (19.0 * 0.9 - 6.5 * 0.3))
    # B's flexor is on (y6 > 0): its damper acts, its spring not (the thighs are not apart)
    assert tr[3] == pytest.approx(40.0 * (0.4 - 1.3) - 8.0 * (-0.7 - 0.5))
    assert tr[4] == pytest.approx(25.0 * (0.15 - 0.6) - 2.0)
    assert tr[5] == 0.0  # leg B's ankle in the air
    # leg B on the ground, its hip flexor on and its thighs apart the other way
    fg = (0.0, 0.0, 0.0, 80.0)
    q = [0.0, 0.9, -0.3, 0.1, 0.35, -0.3]
    tr = active_torques(q, qd, y, fg, (0.0, 0.0), PV, Variant(), ankle=(1.0, 0.8))
    eb = 0.35 + 0.3 - 0.12
    assert tr[3] == pytest.approx(40.0 * (0.4 - 1.3) - 1400.0 * eb * eb - 8.0 * (-0.7 - 0.5))
    assert tr[2] == 0.0 and tr[5] == pytest.approx(0.9 * 0.8 * (19.0 * 0.8 - 6.5 * 0.25))
    assert tr[0] == pytest.approx(40.0 * (1.1 - 0.2) - 8.0 * (0.5 + 0.7))  # A: damper only
    # the other reading of the ankle neurons: the knee flexors drive the ankles
    tr = active_torques(q, qd, y, fg, (0.0, 0.0), PV, Variant(ankle_neurons="literal_3_4"))
    assert tr[5] == pytest.approx(0.9 * (19.0 * 0.15 - 6.5 * 0.6))
    assert not any(math.isnan(x) for x in tr)
