"""The friction-cone check: the kernel's peak |F_t| / F_n equals the ratio recomputed from
its own trace, it changes nothing else, and it is compiled in only when asked for."""

import numpy as np

from kernels import batch
from kernels.body import Kin, contact_forces
from kernels.events import FRICTION_MIN_LOAD
from kernels.layout import EXP, N_DISC, N_STATE, D, S
from kernels.params import DEFAULT_READING, ParamView, load_reading
from pipeline.stages.warmup import run_warmup

R = load_reading(DEFAULT_READING)


def _run(ti_backend, check: float, n_steps: int = 1400):
    w = run_warmup(R, ti_backend, 5e-4, 6.0, 0.5)
    s, d, onset = w.snapshot(np.zeros(1))
    e = batch.exp_rows(1, onset=onset + 0.05, friction_check=check)
    p = batch.param_rows(R, 1)
    return ti_backend.simulate(R, s, p, e, d, n_steps, 5e-4, trace_every=1, n_trace=1), p, e


def test_the_peak_ratio_is_the_traces_own(ti_backend):
    (s1, d1, tr), p, e = _run(ti_backend, 1.0)
    (s0, d0, _), _, _ = _run(ti_backend, 0.0)
    # a measurement only: the walker's state is bitwise the unchecked one's
    assert np.array_equal(s1, s0)
    assert d0[0, D["friction_peak"]] == 0.0  # not measured without the check
    tr = tr[0]
    rows, after = tr[:-1], tr[1:]  # the state at a step's start; the contacts its events set
    pv = ParamView(p[0])
    q = [rows[:, S[f"x{i}"]] for i in range(1, 7)]
    qd = [rows[:, S[f"dx{i}"]] for i in range(1, 7)]
    disc = [after[:, N_STATE + k] for k in range(N_DISC)]
    load = FRICTION_MIN_LOAD * pv.grav * (pv.m1 + pv.m2 + pv.m3 + pv.m4 + pv.m5)
    t = rows[:, N_STATE + D["t"]]
    ratios = []
    for on, _sn, _cs, ft, fn in contact_forces(Kin(q, qd, pv), disc, pv, list(e[0]), R.variant):
        ok = (on > 0.5) & (fn >= load) & (t >= e[0, EXP["onset"]])
        ratios.append(np.where(ok, np.abs(ft) / np.where(ok, fn, 1.0), 0.0))
    want = float(np.max(ratios))
    got = float(d1[0, D["friction_peak"]])
    assert want > 0.05  # the walker stood on a loaded foot: the comparison has teeth
    np.testing.assert_allclose(got, want, rtol=1e-9)


def test_the_check_is_compiled_in_only_where_a_walker_asks():
    on = batch.exp_rows(2, friction_check=np.array([0.0, 1.0]))
    off = batch.exp_rows(2)
    assert batch.for_batch(R, on).variant.friction == "on"
    assert batch.for_batch(R, off).variant.friction == "off"
