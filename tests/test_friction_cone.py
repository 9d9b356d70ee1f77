"""The friction cone (departure D7): known answers of the stick-slip contact law on a
block, the slip's work and stretch bounds, the kernel against the NumPy reference with
slip, the required coefficient of friction within the cone, and where the cone is
compiled in."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from kernels import batch, reference
from kernels.body import MU_CAP, friction_cone, ground_mu
from kernels.layout import EXP, N_STATE, D, S
from kernels.params import DEFAULT_READING, PARAM_INDEX, Params, ParamView, load_reading
from pipeline.stages.warmup import run_warmup

R = load_reading(DEFAULT_READING)
PV = ParamView(list(Params().vector()))  # k_g = 3e4 N/m, b_g = 3e3 N s/m
G = 9.8


def _block(pull, mu: float, m: float = 10.0, t_end: float = 1.0, dt: float = 5e-4):
    """A block of mass m (kg) pressed on the ground by its weight, pulled by `pull(t)` (N):
    the contact's tangential spring-damper through `friction_cone`, its anchor slid once a
    step as `events.ground_grip` slides it. Returns per step (t, x, v, force, stretch,
    slid) arrays."""
    fn = m * G
    x = v = anchor = 0.0
    rows = []
    for k in range(int(round(t_end / dt))):
        t = k * dt
        kept, _ = friction_cone(x - anchor, v, fn, mu, PV)
        slid = (x - anchor) - kept
        anchor += slid  # the spring keeps only what the cone allows

        def acc(xx, vv, tt=t, a0=anchor):
            return (pull(tt) + friction_cone(xx - a0, vv, fn, mu, PV)[1]) / m

        # RK4 on (x, v) with the anchor held over the step, as the kernel holds it
        k1x, k1v = v, acc(x, v)
        k2x, k2v = v + 0.5 * dt * k1v, acc(x + 0.5 * dt * k1x, v + 0.5 * dt * k1v)
        k3x, k3v = v + 0.5 * dt * k2v, acc(x + 0.5 * dt * k2x, v + 0.5 * dt * k2v)
        k4x, k4v = v + dt * k3v, acc(x + dt * k3x, v + dt * k3v)
        force = friction_cone(x - anchor, v, fn, mu, PV)[1]
        rows.append((t, x, v, force, x - anchor, slid))
        x += dt / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        v += dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return np.array(rows).T


def test_a_pull_below_the_cone_sticks_and_one_above_it_slides_at_the_closed_form_speed():
    mu, m = 0.5, 10.0
    cap = mu * m * G  # 49 N
    _, x, v, f, _, slid = _block(lambda t: 0.8 * cap, mu, m)
    assert abs(v[-1]) < 1e-6 and np.all(slid == 0.0)  # sticks: no slip at all
    assert x[-1] == pytest.approx(0.8 * cap / PV.kg, rel=1e-3)  # the spring's static stretch
    t, x, v, f, _, slid = _block(lambda t: 1.6 * cap, mu, m)
    # slides: m dv/dt = F - mu F_n once the spring is on the cone (within a few ms), so
    # from then on v grows at the closed form's rate, and the friction force is mu F_n
    half = len(t) // 2
    rate = (v[-1] - v[half]) / (t[-1] - t[half])
    assert rate == pytest.approx((1.6 * cap - cap) / m, rel=1e-9)
    assert np.all(f[half:] == pytest.approx(-cap, rel=1e-12))
    assert v[-1] == pytest.approx((1.6 * cap - cap) / m * t[-1], rel=5e-3)
    assert np.all(np.abs(f) <= cap * (1 + 1e-12))
    assert np.sum(slid) > 0.5 * 0.5 * (0.6 * cap / m) * t[-1] ** 2  # most of the way slid


def test_the_slip_does_no_positive_work_and_the_spring_never_stretches_past_the_cone():
    mu, m = 0.7, 10.0
    cap = mu * m * G
    # a pull that swings both ways: stick, slip forward, stick, slip back
    _, _, _, f, stretch, slid = _block(lambda t: 1.5 * cap * math.sin(2 * math.pi * t), mu, m, 2.0)
    assert np.count_nonzero(slid) > 100 and np.any(slid > 0) and np.any(slid < 0)
    spring = -PV.kg * stretch  # the stored spring's force on the foot after the slide
    assert np.all(spring * slid <= 1e-15)  # its work on the anchor's slide: never positive
    assert np.max(np.abs(stretch)) <= cap / PV.kg * (1 + 1e-12)


def test_the_force_has_no_jump_where_slip_starts_or_stops():
    mu, m = 0.5, 10.0
    cap = mu * m * G
    _, _, _, f, _, slid = _block(lambda t: 2.0 * cap * t, mu, m, 1.0)  # a slow ramp
    start = np.flatnonzero(slid)[0]
    assert 0.45 < start * 5e-4 < 0.55  # it slips when the pull reaches the cone
    assert np.max(np.abs(np.diff(f))) < 0.05 * cap  # no jump anywhere


def test_the_unlimited_cone_is_the_seeds_spring_damper():
    s, vt, fn = 0.004, 0.3, 700.0
    kept, ft = friction_cone(s, vt, fn, MU_CAP, PV)
    assert kept == s and ft == pytest.approx(-PV.kg * s - PV.bg * vt, rel=1e-15)
    kept, ft = friction_cone(s, vt, fn, 0.1, PV)
    assert kept == pytest.approx(0.1 * fn / PV.kg) and ft == pytest.approx(-0.1 * fn)


def test_the_patch_sets_the_coefficient_under_an_anchor():
    e = list(batch.exp_rows(1, patch_mu=0.1, patch_x=2.0, patch_end=3.0)[0])
    p = list(Params().vector())
    p[PARAM_INDEX["mu_g"]] = 0.9
    pv = ParamView(p)
    assert [ground_mu(x, pv, e) for x in (1.99, 2.0, 2.5, 2.999, 3.0)] == [0.9, 0.1, 0.1, 0.1, 0.9]
    assert ground_mu(2.5, PV, list(batch.exp_rows(1)[0])) == MU_CAP  # inf: capped


def test_the_cone_is_compiled_in_only_where_a_ground_is_finite():
    e = batch.exp_rows(2)
    p = batch.param_rows(R, 2)
    assert batch.for_batch(R, e, p).variant.contact_friction == "unlimited"
    p[1, PARAM_INDEX["mu_g"]] = 0.8
    assert batch.for_batch(R, e, p).variant.contact_friction == "cone"
    patch = batch.exp_rows(2, patch_mu=0.1, patch_x=np.array([1e9, 2.0]), patch_end=3.0)
    assert batch.for_batch(R, patch).variant.contact_friction == "cone"
    icy = replace(R, params=replace(R.params, mu_g=0.8))
    assert batch.for_batch(icy, e).variant.contact_friction == "cone"


def test_a_reading_may_start_from_another(tmp_path):
    f = tmp_path / "icy.toml"
    f.write_text('base = "walking-neural"\nname = "icy"\n[params]\nmu_g = 0.8\n')
    r = load_reading(f)
    assert r.params == replace(R.params, mu_g=0.8) and r.weights == R.weights
    assert r.variant == R.variant and r.name == "icy"
    f.write_text('base = "no-such-reading"\n')
    with pytest.raises(Exception, match="base"):
        load_reading(f)


@pytest.fixture(scope="module")
def slipping(ti_backend):
    """Walkers from the default's steady gait put on ground of mu 0.5, 0.7, 1 and inf,
    the first three pushed forward 60 N: 1.5 s on the Taichi kernel."""
    w = run_warmup(R, ti_backend, 5e-4, 6.0, 0.5)
    s, d, onset = w.snapshot(np.zeros(4))
    mu = np.array([0.5, 0.7, 1.0, math.inf])
    e = batch.exp_rows(4, onset=onset, force=np.array([60.0, 60.0, 60.0, 0.0]), duration=0.5)
    p = batch.param_rows(R, 4)
    p[:, PARAM_INDEX["mu_g"]] = mu
    out = ti_backend.simulate(R, s, p, e, d, 3000, 5e-4, trace_every=1, n_trace=4)
    return mu, s, d, p, e, out


def test_the_required_friction_stays_in_the_cone_and_the_feet_slip(slipping):
    mu, _, _, _, _, (_, d, _) = slipping
    assert d[0, D["slip_m"]] > 0 and d[0, D["slip_steps"]] >= 1  # mu = 0.5 slips
    peak = d[:, D["rcof_peak"]]
    assert np.all(peak[:3] <= mu[:3] * (1 + 1e-9)), peak
    assert d[3, D["slip_m"]] == 0.0  # the unlimited ground never slides


def test_the_stretch_never_exceeds_the_cone_in_a_walkers_trace(slipping):
    from kernels.body import Kin, contact_terms

    mu, _, _, p, e, (_, _, tr) = slipping
    tr = tr[0][~np.isnan(tr[0][:, 0])]  # the mu = 0.5 walker
    rows, after = tr[:-1], tr[1:]  # the state at a step's start; the anchors its events slid
    pv = ParamView(p[0])
    q = [rows[:, S[f"x{i}"]] for i in range(1, 7)]
    qd = [rows[:, S[f"dx{i}"]] for i in range(1, 7)]
    disc = [after[:, N_STATE + k] for k in range(len(D))]
    v = replace(R.variant, contact_friction="cone")
    worst, slid = -1.0, 0
    for c in contact_terms(Kin(q, qd, pv), disc, pv, list(e[0]), v):
        on = c["on"] > 0.5
        bound = mu[0] * np.maximum(c["fn"], 0) / pv.kg
        excess = (np.abs(c["stretch"]) - bound) / np.maximum(bound, 1e-9)
        worst = max(worst, float(np.max(np.where(on, excess, -1.0))))
        slid += int(np.count_nonzero(on & (np.abs(np.abs(c["stretch"]) - bound) < 1e-12)))
    assert slid > 10  # steps spent on the cone: the bound is reached, not just respected
    assert worst <= 1e-9


def test_the_kernel_equals_the_reference_with_slip(slipping, ti_backend):
    mu, s, d, p, e, _ = slipping
    a = ti_backend.simulate(R, s[:1], p[:1], e[:1], d[:1], 1200, 5e-4)
    b = reference.ReferenceBackend().simulate(R, s[:1], p[:1], e[:1], d[:1], 1200, 5e-4)
    assert a[1][0, D["slip_m"]] > 0  # it slipped: the comparison has teeth
    np.testing.assert_allclose(a[0], b[0], atol=1e-9)
    np.testing.assert_allclose(a[1], b[1], atol=1e-9)


def test_an_unlimited_walker_in_a_cone_batch_is_the_unlimited_kernels(slipping, ti_backend):
    _, s, d, p, e, _ = slipping
    alone = ti_backend.simulate(R, s[3:], p[3:], e[3:], d[3:], 2000, 5e-4)
    assert not np.isfinite(p[3, PARAM_INDEX["mu_g"]])
    mixed = ti_backend.simulate(R, s[2:], p[2:], e[2:], d[2:], 2000, 5e-4)  # with mu = 1
    np.testing.assert_allclose(mixed[0][1], alone[0][0], atol=1e-9)
    assert e[3, EXP["patch_x"]] == 1e9


def test_the_reports_friction_table_pairs_readings_that_differ_only_in_mu():
    import pandas as pd

    from kernels.params import PI
    from pipeline.stages.report.friction import friction_table

    icy = str(Path(__file__).resolve().parent.parent / "configs/friction/walking-neural-mu0.8.toml")
    rows = []
    for model, fwd0, fwd5 in (
        ("walking-neural", 110.0, 25.0),
        (icy, 105.0, 20.0),
        ("walking", 85.0, 40.0),
    ):
        for direction, pm, f in (("forward", 0.0, fwd0), ("forward", 0.05, fwd5),
                                 ("backward", 0.05, 115.0), ("backward", 0.08, 140.0)):  # fmt: skip
            crossings = 3 if (model == icy and pm == 0.08) else 1
            rows.append({"model": model, "direction": direction, "phi_m_rad": pm * PI,
                         "f50_N": f, "f50_ci_low_N": f - 10, "f50_ci_high_N": f + 10,
                         "n_crossings": crossings})  # fmt: skip
    t = friction_table(pd.DataFrame(rows))
    assert list(t.reading) == ["walking-neural", "walking-neural"]  # `walking` has no pair
    assert list(t.mu) == [0.8, math.inf]
    assert list(t.rescue_forward) == [105.0 / 20.0, 110.0 / 25.0]
    assert math.isnan(t["backward, φ_m = 0.08π: f50_N"].iloc[0])  # non-monotone: no f50
    assert friction_table(pd.DataFrame(rows[8:])).empty  # one reading alone: no section


def test_a_patch_is_left_behind_its_ground_is_placed_from_onset_and_early_exit_waits_for_it():
    from pipeline import scenario

    cols = scenario.walker_columns(
        {"patch_length_m": np.array([0.0, 1.5]), "patch_mu": np.array([0.3, 0.3])}, 2
    )
    cond = scenario.persistent(cols)
    assert list(cond["patch_length_m"]) == [0.0, 0.0]  # never a condition of its own
    _, e = scenario.kernel_inputs(R, cols, np.array([10.0, 10.0]), x_onset=np.array([5.0, 5.0]))
    assert e[0, EXP["patch_mu"]] == math.inf and e[0, EXP["patch_x"]] == 1e9  # no patch
    assert list(e[1, [EXP["patch_mu"], EXP["patch_x"], EXP["patch_end"]]]) == [0.3, 5.0, 6.5]
    n = len(scenario.SETTLE_COORDS) + len(scenario.SETTLE_DISC)
    ee = scenario.early_exit_inputs(
        cols, np.array([10.0, 10.0]), 0.05, 3, np.zeros((2, n)), np.ones((2, n)), np.ones(2, bool)
    )
    assert ee["settle_from"][1] == pytest.approx(10.0 + 1.5 / scenario.PASS_SPEED_MPS)
    assert ee["settle_from"][1] > ee["settle_from"][0]
