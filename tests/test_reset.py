"""The CPG-reset strategy (`cpg_reset`): the reset itself, bitwise nothing at 0, the kernel
against the NumPy reference, and the sweep's target (the limit cycle at touchdown)."""

from __future__ import annotations

import numpy as np

from kernels import batch, reference
from kernels import equations as eq
from kernels.layout import CPG_COORDS, EXP, D, S
from kernels.params import DEFAULT_READING, load_reading

READING = load_reading(DEFAULT_READING)  # the kernel the suite compiles anyway
TARGET = np.linspace(-1.0, 1.0, len(CPG_COORDS))


def _cols(a: np.ndarray) -> list:
    return [a[:, k] for k in range(a.shape[1])]


def _reset(r: float, touched: bool, t: float = 2.0, onset: float = 1.0) -> tuple:
    s, d = batch.initial(READING, 1)
    s[0, S["u3"]], s[0, S["v7"]] = 0.37, -0.81
    d[0, D["t_td_a"]] = t if touched else t - 0.1
    e = batch.exp_rows(
        1,
        onset=onset,
        cpg_reset=r,
        **{f"reset_{c}": v for c, v in zip(CPG_COORDS, TARGET, strict=True)},
    )
    return s[0], np.array(eq.cpg_reset(_cols(s), t, _cols(e), _cols(d)))[:, 0]


def test_a_full_reset_lands_on_the_target_a_half_reset_halfway_and_zero_nowhere():
    s0, s1 = _reset(1.0, True)
    k = [S[c] for c in CPG_COORDS]
    assert np.array_equal(s1[k], TARGET)
    others = [i for i in range(len(s0)) if i not in k]
    assert np.array_equal(s1[others], s0[others])  # the body and neurons 13-16 untouched
    _, half = _reset(0.5, True)
    np.testing.assert_allclose(half[k], 0.5 * (s0[k] + TARGET), rtol=1e-15)
    for r, touched, onset in ((0.0, True, 1.0), (1.0, False, 1.0), (1.0, True, 3.0)):
        s0, s1 = _reset(r, touched, onset=onset)  # no reset, no touchdown, before onset
        assert np.array_equal(s0, s1)


def _batch(resets):
    n = len(resets)
    s, d = batch.initial(READING, n)
    e = batch.exp_rows(
        n,
        force=-120.0,
        onset=0.3,
        duration=0.4,
        cpg_reset=np.asarray(resets, float),
        **{f"reset_{c}": v for c, v in zip(CPG_COORDS, TARGET * 0.1, strict=True)},
    )
    return s, d, batch.param_rows(READING, n), e


def test_kernel_equals_the_reference_with_resets(ti_backend):
    """From the steady gait just before a leg A touchdown (phase 0.95), 0.1 s through it:
    the reset happens (the two walkers part) and both backends agree to 1e-9."""
    from pipeline.stages.warmup import run_warmup

    w = run_warmup(READING, ti_backend, 5e-4, 6.0, 0.5)
    s, d, t0 = w.snapshot(np.array([0.95, 0.95]))
    e = batch.exp_rows(
        2,
        onset=float(t0[0]),
        cpg_reset=np.array([1.0, 0.0]),
        **{f"reset_{c}": v for c, v in zip(CPG_COORDS, TARGET * 0.1, strict=True)},
    )
    p = batch.param_rows(READING, 2)
    n = 200
    s1, d1, _ = ti_backend.simulate(READING, s, p, e, d, n, 5e-4)
    s2, d2, _ = reference.simulate(READING, s, p, e, d, n, 5e-4)
    assert d1[0, D["t_td_a"]] > t0[0] and not np.array_equal(s1[0], s1[1])  # it reset
    assert np.max(np.abs(s1 - s2)) < 1e-9


def test_zero_reset_is_bitwise_no_reset_in_a_reset_kernel(ti_backend):
    s, d, p, e = _batch([0.0, 1.0])
    n = 3000
    mixed = ti_backend.simulate(READING, s, p, e, d, n, 5e-4)
    plain_e = e[:1].copy()
    plain_e[0, EXP["cpg_reset"]] = 0.0
    plain = ti_backend.simulate(READING, s[:1], p[:1], plain_e, d[:1], n, 5e-4)
    assert np.array_equal(mixed[0][0], plain[0][0]) and np.array_equal(mixed[1][0], plain[1][0])
    # the mixed batch did run the reset: its resetting walker, same start, ends elsewhere
    assert mixed[1][1, D["n_td_a"]] >= 1 and not np.array_equal(mixed[0][1], mixed[0][0])


def test_the_sweep_resets_to_its_warm_ups_touchdown_state(ti_backend):
    """A simulate walker with cpg_reset 1 gets the warm-up's first snapshot's CPG as its
    target, and a full reset rescues a backward push that the unreset walker falls under
    (-120 N at phase 0.3 on the default reading, measured)."""
    from pipeline.stages.trace import simulate_one
    from pipeline.stages.warmup import run_warmup

    r = load_reading("walking-neural")
    w = run_warmup(r, ti_backend, 5e-4, 10.0, 0.5)
    assert np.array_equal(w.cpg_target()[:12], w.snapshots[0, S["u1"] : S["u1"] + 12])
    base = {"force_N": -120.0, "onset_phase": 0.3}
    no, _ = simulate_one(r, ti_backend, t_end=30.0, values=base)
    yes, _ = simulate_one(r, ti_backend, t_end=30.0, values={**base, "cpg_reset": 1.0})
    assert no["outcome"] == "fell_backward" and yes["outcome"] == "walking"


def test_the_reset_aims_at_its_own_conditions_cycle(ti_backend):
    """Issue 35: under phi_m = 0.04 pi held for the rest of the run the reset's target is
    that condition's cycle at leg A's touchdown, not the reading's (they differ); an
    unpushed walker that resets to it walks the condition's own gait (its step period and
    speed those of the walker that does not reset, to 1e-3; measured 4e-4 and 6e-4), where
    a reset to the reading's cycle pulled it off it (3e-3 and 2.6e-3)."""
    import pandas as pd

    from kernels.params import PI
    from pipeline import scenario
    from pipeline.stages.classify import Thresholds
    from pipeline.stages.conditions import walker_cycles
    from pipeline.stages.run import run_chunk
    from pipeline.stages.warmup import run_warmup

    warm = run_warmup(READING, ti_backend, 5e-4, 10.0, 0.5)
    w = {
        "phi_m": np.full(2, 0.04 * PI),
        "window_s": np.full(2, 1e9),
        "cpg_reset": np.array([0.0, 1.0]),
        "onset_phase": np.zeros(2),
        "model": np.array([DEFAULT_READING] * 2, dtype=object),
    }
    cyc = walker_cycles(warm, scenario.walker_columns(w, 2), 10.0, ti_backend, 0.5)
    assert cyc.has_cycle.all() and (cyc.condition > 0).all()
    assert np.array_equal(cyc.cpg[0], cyc.cpg[1])  # one condition: reset or not
    assert np.max(np.abs(cyc.cpg[1] - warm.cpg_target())) > 0.01
    # on rough ground (no cycle of its own) the same condition's level cycle is the target
    rough = {
        **{k: np.r_[v, v[:1]] for k, v in w.items()},
        "terrain_sigma_m": np.r_[0.0, 0.0, 0.004],
    }
    cr = walker_cycles(warm, scenario.walker_columns(rough, 3), 10.0, ti_backend, 0.5)
    assert np.array_equal(cr.cpg[2], cyc.cpg[0]) and not cr.has_cycle[2] and cr.has_cycle[0]
    assert cr.step_s[2] == cyc.step_s[0]
    df: pd.DataFrame = run_chunk(warm, w, np.arange(2), 10.0, Thresholds(), ti_backend)
    assert (df.outcome.astype(str) == "walking").all()
    for c in ("step_period_s", "mean_speed_mps"):
        assert abs(df[c][1] - df[c][0]) < 1e-3 * abs(df[c][0]), c
