"""The body: P and Q against an independent sympy Lagrangian, energy, order, symmetry."""

import numpy as np
import pytest

from kernels import batch, derive, reference
from kernels import equations as eq
from kernels.layout import LEG_SLOTS
from kernels.params import Params, Reading, Start, Variant, load_reading, with_params

CONSTS = Params()


def _consts(p: Params, v: Variant):
    f = v.inertia_factor
    return (
        p.m1,
        p.m2,
        p.m3,
        p.m4,
        p.m5,
        p.l1,
        p.l2,
        p.l3,
        p.l4,
        f * p.m2 * p.l1**2,
        f * p.m3 * p.l2**2,
        f * p.m4 * p.l3**2,
        f * p.m5 * p.l4**2,
        p.grav,
    )


@pytest.fixture(scope="module")
def sym():
    return derive.numeric()


@pytest.mark.parametrize("inertia", ["seed", "rod"])
def test_mass_matrix_and_q_match_sympy(sym, rng, inertia):
    v = Variant(inertia=inertia)
    pv = eq.ParamView(CONSTS.vector())
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, 6)
        w = rng.uniform(-4, 4, 6)
        k = eq.Kin(list(q), list(w), pv)
        pm = np.array(eq.mass_matrix(k, pv, v), dtype=float)
        gc = np.array(eq.gravity_coriolis(k, list(w), pv), dtype=float)
        np.testing.assert_allclose(pm, sym["P"](q, w, _consts(CONSTS, v)), rtol=0, atol=1e-12)
        np.testing.assert_allclose(
            gc, np.ravel(sym["Q"](q, w, _consts(CONSTS, v))), rtol=0, atol=1e-10
        )


def test_ground_forces_map_through_ankle_jacobian(sym, rng):
    pv = eq.ParamView(CONSTS.vector())
    for _ in range(10):
        q, w = rng.uniform(-1, 1, 6), rng.uniform(-2, 2, 6)
        k = eq.Kin(list(q), list(w), pv)
        fg = tuple(rng.normal(0, 100, 4))
        got = np.array(eq.ground_generalized(k, fg, pv), dtype=float)
        ja = np.array(sym["J_ankle_a"](q, w, _consts(CONSTS, Variant())), dtype=float)
        jb = np.array(sym["J_ankle_b"](q, w, _consts(CONSTS, Variant())), dtype=float)
        want = ja.T @ np.array(fg[:2]) + jb.T @ np.array(fg[2:])
        np.testing.assert_allclose(got, want, atol=1e-10)
        # the ankle positions are the ones the Jacobian differentiates (seed's cos/sin swap fixed)
        assert np.isclose(k.xa, q[0] + 0.4 * np.sin(q[2]) + 0.5 * np.sin(q[3]))
        assert np.isclose(k.ya, q[1] - 0.4 * np.cos(q[2]) - 0.5 * np.cos(q[3]))


def test_joint_torques_are_relative_torques(rng):
    """Each torque does work on the relative rate of the joint it names."""
    w = rng.normal(size=6)
    for idx, rel in [
        (0, w[2] - w[4]),  # T_r1: hip, thigh A against thigh B
        (1, w[3] - w[2]),  # T_r2: knee A, shank against thigh
        (2, -w[3]),  # T_r3: ankle A, ground against shank
        (3, w[4] - w[2]),
        (4, w[5] - w[4]),
        (5, -w[5]),
    ]:
        tr = [0.0] * 6
        tr[idx] = 1.0
        qj = np.array(eq.joint_generalized((0.0,) * 4, tuple(tr)))
        assert np.isclose(qj @ w, rel)


def _passive(reading: Reading) -> Reading:
    off = {n: 0.0 for n in ("kg", "bg", "kr", "br", "b", "p1", "p2", "p3", "p4", "pe", "pv")}
    return with_params(reading, pb1=0.0, pb2=0.0, **off)


def _energy(sym, states, p: Params, v: Variant):
    c = _consts(p, v)
    return np.array([sym["energy"](s[:6], s[6:12], c) for s in states])


def _passive_state(n=1):
    r = _passive(Reading(start=Start(x3=0.6, x4=-0.3, x5=-0.4, x6=0.2)))
    s, d = batch.initial(r, n)
    s[:, 1] = 200.0  # high above the ground for the whole run
    s[:, 8:12] = [3.0, -2.0, -1.0, 4.0]
    s[:, 7] = 5.0
    return r, s, d


# the rod inertia is a switch no shipped reading uses: its own kernel, in test-slow (its mass
# matrix is checked against sympy above in make test)
@pytest.mark.parametrize("inertia", ["seed", pytest.param("rod", marks=pytest.mark.slow)])
def test_passive_body_conserves_energy(sym, ti_backend, inertia):
    r, s, d = _passive_state()
    r = Reading(variant=Variant(inertia=inertia), params=r.params, start=r.start)
    p, e = batch.param_rows(r, 1), batch.exp_rows(1)
    n = 10000
    _, _, tr = ti_backend.simulate(r, s, p, e, d, n, 5e-4, h_fall=-1e9, trace_every=100, n_trace=1)
    en = _energy(sym, tr[0], r.params, r.variant)
    kin = 0.5 * 74.0 * (5.0 + 9.8 * 5.0) ** 2  # order of the kinetic energy reached (J)
    drift = np.max(np.abs(en - en[0]))
    assert drift / kin < 1e-6, f"energy drift {drift:.3e} J"


def test_rk4_is_fourth_order_against_the_analytic_free_fall(ti_backend):
    """diffrax-style order test against an exact solution: with no contact and no push the
    centre of mass falls on a parabola under g whatever the internal torques, so RK4's error
    in it must shrink as dt^4. The active `walking` reading: neurons and joints all on."""
    w = load_reading("walking")
    r = Reading(variant=w.variant, params=w.params, weights=w.weights, start=w.start)
    _, s, d = _passive_state(1)
    s[:, 12:44] = np.random.default_rng(3).normal(0, 0.5, 32)  # neurons mid-burst
    p, e = batch.param_rows(r, 1), batch.exp_rows(1)
    pv = eq.ParamView(r.params.vector())
    x0, y0, vx0, vy0 = eq.centre_of_mass(list(s[0, :6]), pv, list(s[0, 6:12]))
    com0, v0 = np.array([x0, y0]), np.array([vx0, vy0])
    t_end = 0.2
    exact = com0 + v0 * t_end + np.array([0.0, -0.5 * r.params.grav * t_end**2])
    dts = np.array([0.001, 0.0005, 0.00025, 0.000125])  # the stiff knee stops bound dt
    errs = []
    for dt in dts:
        out, dd, _ = ti_backend.simulate(r, s, p, e, d, round(t_end / dt), dt, h_fall=-1e9)
        assert dd[0, eq.D["t"]] == pytest.approx(t_end)  # never frozen by a fall or divergence
        assert dd[0, eq.D["contact_a"]] == 0 and dd[0, eq.D["contact_b"]] == 0
        com = np.array(eq.centre_of_mass(list(out[0, :6]), pv))
        errs.append(np.max(np.abs(com - exact)))
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert errs[-1] < 1e-6, errs
    assert abs(slope - eq.RK4_ORDER) < 0.4, f"observed order {slope:.2f}, errors {errs}"


def _mirror(s: np.ndarray) -> np.ndarray:
    m = s.copy()
    m[..., [2, 3, 4, 5]] = s[..., [4, 5, 2, 3]]
    m[..., [8, 9, 10, 11]] = s[..., [10, 11, 8, 9]]
    for base in (12, 28):
        idx = np.r_[6:12, 0:6, 14, 15, 12, 13]
        m[..., base : base + 16] = s[..., base + idx]
    return m


def _mirror_disc(d: np.ndarray) -> np.ndarray:
    m = d.copy()
    for name in LEG_SLOTS:
        m[..., eq.D[f"{name}_a"]] = d[..., eq.D[f"{name}_b"]]
        m[..., eq.D[f"{name}_b"]] = d[..., eq.D[f"{name}_a"]]
    return m


@pytest.mark.parametrize("gate", ["literal", "contact"])
def test_mirrored_state_gives_mirrored_derivative(rng, gate):
    r = Reading(variant=Variant(gate=gate))
    n = 16
    s, d = batch.initial(r, n)
    s = s + rng.normal(0, 0.3, s.shape)
    s[:, 1] = 0.8
    d[:, eq.D["contact_a"]] = rng.integers(0, 2, n)
    d[:, eq.D["contact_b"]] = rng.integers(0, 2, n)
    d[:, eq.D["ax_a"]] = rng.normal(0, 0.2, n)
    d[:, eq.D["ax_b"]] = rng.normal(0, 0.2, n)
    p, e = batch.param_rows(r, n), batch.exp_rows(n)
    a = reference.derivative(r, s, 0.0, p, e, d)
    b = reference.derivative(r, _mirror(s), 0.0, p, e, _mirror_disc(d))
    np.testing.assert_allclose(_mirror(a), b, rtol=1e-12, atol=1e-9)
