"""The Taichi kernel against the NumPy reference, and basic dynamics of the model."""

import numpy as np
import pytest

from kernels import batch, reference, taichi_backend
from kernels import equations as eq
from kernels.params import DEFAULT_READING, Reading, Variant, load_reading


def _random_batch(r, rng, n=64):
    s, d = batch.initial(r, n)
    s = s + rng.normal(0, 0.4, s.shape)
    s[:, 1] = rng.uniform(0.7, 0.95, n)
    s[:, 6:12] *= 5
    d[:, eq.D["contact_a"]] = rng.integers(0, 2, n)
    d[:, eq.D["contact_b"]] = rng.integers(0, 2, n)
    d[:, eq.D["latch_a"]] = rng.integers(0, 2, n)
    d[:, eq.D["ax_a"]] = rng.normal(0, 0.3, n)
    d[:, eq.D["ax_b"]] = rng.normal(0, 0.3, n)
    e = batch.exp_rows(n, force=rng.normal(0, 100, n), onset=0.0, duration=1.0, window=1.0)
    # half of the walkers under gusts, blowing or not at t = 0.25 s
    e[:, eq.EXP["gust"]] = rng.normal(0, 50, n) * (np.arange(n) % 2)
    e[:, eq.EXP["gust_period"]] = rng.uniform(0.2, 2.0, n)
    e[:, eq.EXP["sustained"]] = rng.normal(0, 20, n)
    return s, d, batch.param_rows(r, n), e


@pytest.mark.parametrize("model", ["literal", "walking"])
def test_taichi_derivative_equals_reference(ti_backend, rng, model):
    r = load_reading(model)
    s, d, p, e = _random_batch(r, rng)
    a = reference.derivative(r, s, 0.25, p, e, d)
    b = ti_backend.derivative(r, s, 0.25, p, e, d)
    scale = np.maximum(1.0, np.abs(a))
    assert np.max(np.abs(a - b) / scale) < 1e-12


@pytest.mark.slow  # ~100 s of NumPy steps; make test keeps the derivative, trace and outcome agreement
def test_taichi_trajectory_matches_reference_over_5s(ti_backend):
    """Same trajectory for 5 s. Last-bit differences (sin/cos, block vs dense solve) grow
    with the gait's finite-time Lyapunov exponent (about 6/s, docs/MODEL.md), so the state
    agrees to 1e-7 for 3 s, and the gait (touchdowns, hip travel) for the whole 5 s."""
    r = load_reading("walking")
    n, dt = 2, 5e-4
    s, d = batch.initial(r, n)
    p = batch.param_rows(r, n)
    e = batch.exp_rows(n, force=[0.0, 60.0], onset=2.0, duration=0.5, phi_m=0.0, window=2.0)
    every = 100
    s1, d1, t1 = ti_backend.simulate(r, s, p, e, d, int(5 / dt), dt, trace_every=every, n_trace=n)
    s2, d2, t2 = reference.simulate(r, s, p, e, d, int(5 / dt), dt, trace_every=every)
    assert d1[0, eq.D["n_td_a"]] >= 6  # it walked, so contact events were exercised
    err = np.abs(t1[:, :, :44] - t2[:, :, :44]).max(axis=(0, 2))
    t = np.arange(len(err)) * every * dt
    assert err[t <= 1.0].max() < 1e-9, err
    assert err[t <= 3.0].max() < 1e-7, err
    for k in ("n_td_a", "n_td_b", "fallen"):
        np.testing.assert_array_equal(d1[:, eq.D[k]], d2[:, eq.D[k]])
    np.testing.assert_allclose(s1[:, 0], s2[:, 0], atol=1e-2)
    np.testing.assert_allclose(d1[:, eq.D["t_last_td"]], d2[:, eq.D["t_last_td"]], atol=2 * dt)


@pytest.mark.parametrize("name, lo, hi", [("literal", 4.0, 9.0), ("walking", 0.5, 1.5)])
def test_cpg_alone_alternates_with_clamped_body(name, lo, hi):
    """Neurons only (body fixed standing): the hip flexors of the two legs alternate."""
    r = load_reading(name)
    t_end = 40.0 if name == "literal" else 6.0
    # the neurons alone are not stiff: dt = 2e-3 s (literal) and 5e-4 s (walking) resolve them
    ts, u = reference.cpg_alone(r, t_end, 2e-3 if name == "literal" else 5e-4, every=2)
    on1 = reference.burst_onsets(ts, u[:, 0], t_end / 3)
    on7 = reference.burst_onsets(ts, u[:, 6], t_end / 3)
    assert len(on1) >= 2 and len(on7) >= 2
    period = np.median(np.diff(on1))
    assert lo < period < hi, f"{name}: CPG period {period:.3f} s"
    # leg B's flexor bursts fall between leg A's: anti-phase
    lag = np.array([np.min((on7 - t)[on7 > t]) for t in on1[:-1] if (on7 > t).any()])
    assert np.all(np.abs(lag / period - 0.5) < 0.2), f"{name}: lag/period {lag / period}"


@pytest.mark.parametrize("force", [400.0, -400.0])
def test_strong_push_topples_in_its_direction(ti_backend, force):
    from pipeline.stages.classify import Thresholds, outcome, summarize

    r = load_reading("walking")
    s, d = batch.initial(r, 1)
    e = batch.exp_rows(1, force=force, onset=3.0, duration=0.5, phi_m=r.params.phi_normal)
    s, d, _ = ti_backend.simulate(r, s, batch.param_rows(r, 1), e, d, int(8 / 5e-4), 5e-4)
    want = "fell_forward" if force > 0 else "fell_backward"
    assert outcome(summarize(s, d, r.params), Thresholds())[0] == want


def test_lane_groups_equal_one_walker_at_a_time(ti_backend):
    """The SIMD kernel (LANES walkers at a time, a fallen walker's lane refilled) gives the
    one-walker kernel's bits: states, discrete states and traces, with fallen, diverged and
    idle lanes, and however the walkers are split into work items."""
    r = load_reading("walking")
    n = 13  # not a multiple of the lane count: lanes go idle
    s, d = batch.initial(r, n)
    s = s + np.random.default_rng(5).normal(0, 0.02, s.shape)
    s[5, 8] = np.nan  # diverges at once, beside live lanes
    force = np.array([0, 400, -400, 60, 0, 0, 250, -120, 0, 500, 30, -500, 0.0])
    e = batch.exp_rows(
        n, force=force, onset=0.3 + 0.04 * np.arange(n), duration=0.4, phi_m=0.0, window=0.8
    )
    p = batch.param_rows(r, n)
    out = {}
    for lanes, per_item in ((1, 1), (taichi_backend.LANES, None), (taichi_backend.LANES, n)):
        be = taichi_backend.TaichiBackend("cpu", threads=2, lanes=lanes)
        out[lanes, per_item] = be.simulate(
            r, s, p, e, d, 5000, 5e-4, trace_every=40, n_trace=9, per_item=per_item
        )
    base = out[1, 1]
    for key, got in out.items():
        for a, b in zip(base, got, strict=True):
            np.testing.assert_array_equal(a, b, err_msg=f"lanes, per_item = {key}")
    _, d1, tr = base
    fallen, diverged = d1[:, eq.D["fallen"]], d1[:, eq.D["diverged"]]
    assert diverged[5] == 1 and 0 < fallen.sum() < n - 1  # the groups mix live and dead lanes
    assert np.isnan(tr[5, 2:]).all() and not np.isnan(tr[0]).any()  # traces end at the fall


def test_empty_batch_is_a_no_op(ti_backend):
    r = load_reading("walking")
    s, d = batch.initial(r, 0)
    s1, d1, tr = ti_backend.simulate(r, s, batch.param_rows(r, 0), batch.exp_rows(0), d, 10, 5e-4)
    assert s1.shape == (0, s.shape[1]) and d1.shape == (0, d.shape[1]) and tr is None


def test_fallen_walkers_stop_integrating(ti_backend):
    r = load_reading("literal")
    s, d = batch.initial(r, 1)
    s, d, _ = ti_backend.simulate(r, s, batch.param_rows(r, 1), batch.exp_rows(1), d, 40000, 5e-4)
    assert d[0, eq.D["fallen"]] == 1
    assert d[0, eq.D["t"]] == pytest.approx(d[0, eq.D["t_fall"]])
    assert d[0, eq.D["t"]] < 19.0


def test_diverging_walker_is_flagged_not_walking(ti_backend):
    """A walker whose state runs away (sum |state| > 1e8) is frozen as diverged."""
    from pipeline.stages.classify import Thresholds, outcome, summarize

    r = load_reading(DEFAULT_READING)
    s, d = batch.initial(r, 1)
    s[0, 8] = 2e8  # rad/s: beyond the divergence test's bound
    s, d, _ = ti_backend.simulate(r, s, batch.param_rows(r, 1), batch.exp_rows(1), d, 4000, 1e-3)
    m = summarize(s, d, r.params)
    assert outcome(m, Thresholds())[0] == "diverged"
    assert m["t_end_s"][0] < 0.01  # at once, and the walker is frozen from then on
    assert not m["fallen"][0]  # a divergence is not reported as a fall either


@pytest.mark.slow  # a switch no shipped reading uses: its own kernel
def test_the_literal_squared_damper_blows_up(ti_backend):
    from pipeline.stages.classify import Thresholds, outcome, summarize

    r = Reading(variant=Variant(posture_damping="literal_square", gate="always"))
    s, d = batch.initial(r, 1)
    s[0, 8] = 30.0
    s, d, _ = ti_backend.simulate(r, s, batch.param_rows(r, 1), batch.exp_rows(1), d, 4000, 1e-3)
    m = summarize(s, d, r.params)
    assert outcome(m, Thresholds())[0] == "diverged"
    assert m["t_end_s"][0] < 0.01


def test_polynomial_sincos_matches_libm_to_one_ulp():
    # the kernel's branch-free sin/cos (no libm call) on every quadrant and far outside
    x = np.concatenate(
        [
            np.linspace(-8 * np.pi, 8 * np.pi, 400_001),
            np.arange(-40, 41) * (np.pi / 4),  # quadrant borders
            np.random.default_rng(3).uniform(-1e5, 1e5, 100_000),
            [0.0, -0.0, 1e-300, -1e-12],
        ]
    )
    s, c = eq.sincos_poly(x)
    for got, want in ((s, np.sin(x)), (c, np.cos(x))):
        err = np.abs(got - want)
        assert err.max() <= 2.0**-53  # absolute, everywhere
        big = np.abs(want) > 1e-6  # relative, away from the zeros (two-part reduction)
        assert np.max(err[big] / np.spacing(np.abs(want[big]))) <= 1.0
    with np.errstate(invalid="ignore"):
        s, c = eq.sincos_poly(np.array([np.nan, np.inf, -np.inf]))
    assert np.isnan(s).all() and np.isnan(c).all()  # a blown-up angle stays visible
