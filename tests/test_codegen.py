"""The traced step (used by the numba peer and the roofline count) equals the reference."""

import math

import numpy as np
import pytest

from kernels import batch, reference
from kernels.codegen import trace_step
from kernels.params import N_STATE, load_reading
from tests.conftest import bench_peer


def _run_traced(tr, n_steps: int):
    """Run the traced source for one walker, pushed 50 N from t = 0 for 1 s."""
    r = load_reading("walking")
    ns: dict = {"math": math}
    exec(compile(tr.source, "<traced>", "exec"), ns)  # noqa: S102
    s, d = batch.initial(r, 1)
    p, e = batch.param_rows(r, 1), batch.exp_rows(1, force=50.0, onset=0.0, duration=1.0)
    x = np.concatenate([s[0], d[0]])
    out = np.empty_like(x)
    for _ in range(n_steps):
        ns["step"](x, p[0], e[0], 5e-4, 0.5, out)
        x = out.copy()
    return x, (r, s, p, e, d)


@pytest.mark.parametrize("poly_trig", [False, True])
def test_traced_step_equals_reference_step(poly_trig):
    tr = trace_step(load_reading("walking"), poly_trig)
    x, args = _run_traced(tr, 300)
    s2, d2, _ = reference.simulate(*args, 300, 5e-4)
    np.testing.assert_allclose(x[:N_STATE], s2[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(x[N_STATE:], d2[0], rtol=0, atol=1e-12)
    # the roofline's work count: thousands of flops and a few dozen sin/cos per step
    assert 2000 < tr.flops < 10000
    n_trig = tr.ops.get("sin", 0) + tr.ops.get("cos", 0)
    assert (n_trig <= 2) if poly_trig else (40 <= n_trig <= 80)


def test_traced_polynomial_step_is_the_taichi_step(ti_backend):
    # the numba ablation with polynomial sin/cos runs bit for bit what the kernel runs
    x, args = _run_traced(trace_step(load_reading("walking"), poly_trig=True), 2000)
    s2, d2, _ = ti_backend.simulate(*args, 2000, 5e-4)
    assert np.array_equal(x[:N_STATE], s2[0]) and np.array_equal(x[N_STATE:], d2[0])


@pytest.mark.slow  # 37 s warm, more cold: the benchmark peers are checked in make test-slow
def test_numba_peer_matches_reference():
    numba_port = bench_peer("numba_port", "numba")

    r = load_reading("walking")
    s, d = batch.initial(r, 2)
    p, e = batch.param_rows(r, 2), batch.exp_rows(2)
    a, _, _ = numba_port.simulate(r, s, p, e, d, 2000, 5e-4)
    b, _, _ = reference.simulate(r, s, p, e, d, 2000, 5e-4)
    assert np.max(np.abs(a - b)) < 1e-8


@pytest.mark.slow
def test_jax_peer_matches_reference():
    jax_port = bench_peer("jax_port", "jax")

    r = load_reading("walking")
    s, d = batch.initial(r, 2)
    p, e = batch.param_rows(r, 2), batch.exp_rows(2, force=60.0, onset=0.2, duration=0.3)
    a, da, _ = jax_port.simulate(r, s, p, e, d, 1000, 5e-4)
    b, db, _ = reference.simulate(r, s, p, e, d, 1000, 5e-4)
    assert np.max(np.abs(a - b)) < 1e-8
    assert np.array_equal(da[:, 0], db[:, 0])  # the same contact state
