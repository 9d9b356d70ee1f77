"""The default reading walks, and its push responses have the paper's signs."""

from dataclasses import replace

import numpy as np
import pytest

from kernels import equations as eq
from kernels.layout import U0
from kernels.neural import initial_state, neural_rest_state
from kernels.params import PI, load_reading, reading_from_dict
from pipeline.stages.classify import Thresholds
from pipeline.stages.run import run_chunk
from pipeline.stages.trace import simulate_one
from pipeline.stages.warmup import run_warmup


def _gait(backend, t_end):
    s, _ = simulate_one(load_reading("walking"), backend, t_end=t_end, transient_s=5.0)
    assert s["outcome"] == "walking"
    assert 0.5 <= s["mean_speed_mps"] <= 2.0
    assert 0.3 <= s["step_period_s"] <= 1.0
    assert s["n_same_leg_steps"] == 0  # strict alternation
    assert s["step_period_cv"] < 0.02
    # the paper's mechanism: the knee reaches BSP at phi_c
    assert abs(s["knee_angle_at_bsp_rad"] - 0.05 * PI) < 0.02 * PI
    return s


def test_default_reading_walks_30s(ti_backend):
    _gait(ti_backend, 30.0)


@pytest.mark.slow
def test_default_reading_walks_60s_at_both_dt(ti_backend):
    a = _gait(ti_backend, 60.0)
    b, _ = simulate_one(load_reading("walking"), ti_backend, t_end=60.0, dt=2.5e-4)
    assert b["outcome"] == "walking"
    assert b["step_period_s"] == pytest.approx(a["step_period_s"], rel=0.01)
    assert b["mean_speed_mps"] == pytest.approx(a["mean_speed_mps"], rel=0.01)


@pytest.mark.parametrize(
    "model, min_step",
    [
        ("walking-near-seed", 0.3),
        ("walking-paper", 0.3),
        ("walking-contrast", 0.3),
        ("walking-robust", 0.25),
    ],  # robust: 0.28 s steps, below the plausible 0.3 s (documented)
)
def test_other_shipped_readings_walk(ti_backend, model, min_step):
    s, _ = simulate_one(load_reading(model), ti_backend, t_end=20.0, transient_s=5.0)
    assert s["outcome"] == "walking" and s["n_same_leg_steps"] == 0
    assert min_step <= s["step_period_s"] <= 1.0 and 0.5 <= s["mean_speed_mps"] <= 2.0
    assert abs(s["knee_angle_at_bsp_rad"] - 0.05 * PI) < 0.02 * PI


def test_literal_reading_falls(ti_backend):
    s, _ = simulate_one(load_reading("literal"), ti_backend, t_end=10.0)
    assert s["outcome"] == "fell_forward" and s["t_fall_s"] < 5.0


def test_rest_start_is_the_networks_fixed_point_and_the_literal_reading_falls_backward(
    ti_backend,
):
    # R16 read as "every neuron starts at its rest state": the fixed point of Eq. 1 for the
    # standing posture, u1 nudged by the listed 0.1 on top of it
    r = load_reading("literal")
    rest = replace(r, start=replace(r.start, neurons="rest"))
    s0 = initial_state(rest)
    u, v = neural_rest_state(r.params, r.variant, r.weights, list(s0[:6]))
    assert np.allclose(u, -0.9933, atol=1e-4)  # tonic 0.3: every output f(u) is 0 at rest
    du, dv = eq.neurons(
        list(u),
        list(v),
        [0.0] * 16,
        [0.0] * 16,
        eq.ParamView(r.params.vector()),
        r.variant,
        r.weights,
    )
    assert max(map(abs, du + dv)) < 1e-8
    assert s0[U0] == u[0] + 0.1 and np.array_equal(s0[U0 + 1 : U0 + 16], u[1:])
    assert reading_from_dict(rest.to_dict()) == rest
    out, _ = simulate_one(rest, ti_backend, t_end=10.0)
    assert out["outcome"] == "fell_backward" and 2.0 < out["t_fall_s"] < 5.0


@pytest.fixture(scope="module")
def pushed(ti_backend):
    r = load_reading("walking")
    warm = run_warmup(r, ti_backend, 5e-4, 10.0, 0.5)
    cases = [
        (150.0, 0.05),
        (70.0, 0.05),
        (70.0, 0.0),  # forward: unmodulated vs phi_m = 0
        (-120.0, 0.05),
        (-120.0, 0.08),  # backward: unmodulated vs phi_m = 0.08 pi
    ]
    n = len(cases)
    walkers = {
        "force_N": np.array([f for f, _ in cases]),
        "onset_phase": np.zeros(n),
        "push_duration_s": np.full(n, 0.5),
        "phi_m": np.array([p * PI for _, p in cases]),
        "window_s": np.full(n, 2.0),
        "model": np.array(["walking"] * n, dtype=object),
    }
    df = run_chunk(warm, walkers, np.arange(n), 10.0, Thresholds(), ti_backend)
    return dict(zip(cases, df.outcome.astype(str), strict=True))


def test_unmodulated_150N_forward_push_falls_forward(pushed):
    assert pushed[(150.0, 0.05)] == "fell_forward"


def test_phi_m_zero_rescues_a_forward_push(pushed):
    assert pushed[(70.0, 0.05)] == "fell_forward"
    assert pushed[(70.0, 0.0)] == "walking"


def test_phi_m_008pi_rescues_a_backward_push(pushed):
    assert pushed[(-120.0, 0.05)] == "fell_backward"
    assert pushed[(-120.0, 0.08)] == "walking"


@pytest.mark.parametrize("phi_m_over_pi", [0.0, 0.08])
def test_knee_at_bsp_follows_a_change_of_phi_c(ti_backend, phi_m_over_pi):
    """Switch phi_c without a push: from the second BSP in the window on, the knee at BSP
    sits within 0.02 pi of the new phi_c, and it returns to 0.05 pi afterwards."""
    from pipeline.stages.report.draw import touchdowns

    r = load_reading("walking")
    walker = {"force_N": 0.0, "push_duration_s": 0.5, "phi_m": phi_m_over_pi * PI, "window_s": 4.0}
    s, tr = simulate_one(r, ti_backend, t_end=20.0, onset_s=10.0, values=walker, transient_s=2.0)
    assert s["outcome"] == "walking"
    tds = touchdowns(tr, "a")
    knee = np.interp(tds, tr.t_s, tr.knee_a_rad) / PI
    inside = knee[(tds > 10.0) & (tds < 14.0)][1:]
    after = knee[tds > 16.0]
    assert len(inside) >= 3 and len(after) >= 3
    assert np.all(np.abs(inside - phi_m_over_pi) < 0.02), inside
    assert np.all(np.abs(after - 0.05) < 0.02), after
