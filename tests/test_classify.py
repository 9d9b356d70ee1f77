"""Outcome predicates on synthetic summaries: each is pure and thresholds come from config."""

import numpy as np
import pytest

from pipeline import classify as c

TH = c.Thresholds()


def _m(**kw):
    base = {
        "fallen": False,
        "diverged": False,
        "lean_m": 0.0,
        "mean_speed_mps": 1.2,
        "n_steps": 20,
        "t_fall_s": np.nan,
        "t_end_s": 20.0,
        "t_last_off_rhythm_s": 5.0,
    }
    base.update(kw)
    return {k: np.atleast_1d(v) for k, v in base.items()}


@pytest.mark.parametrize(
    "kw, want",
    [
        ({}, "walking"),
        ({"fallen": True, "lean_m": 0.3, "t_fall_s": 4.0}, "fell_forward"),
        ({"fallen": True, "lean_m": -0.2, "t_fall_s": 4.0}, "fell_backward"),
        ({"mean_speed_mps": 0.05}, "stopped"),
        ({"n_steps": 1}, "stopped"),
        ({"diverged": True}, "diverged"),
        ({"diverged": True, "fallen": True}, "diverged"),
        ({"mean_speed_mps": np.nan}, "stopped"),
    ],
)
def test_outcome_of_synthetic_walkers(kw, want):
    assert c.outcome(_m(**kw), TH)[0] == want


def test_predicates_partition_a_batch():
    rng = np.random.default_rng(0)
    n = 500
    m = {
        "fallen": rng.random(n) < 0.3,
        "diverged": rng.random(n) < 0.1,
        "lean_m": rng.normal(size=n),
        "mean_speed_mps": rng.uniform(-1, 2, n),
        "n_steps": rng.integers(0, 30, n),
    }
    preds = [c.is_walking, c.fell_forward, c.fell_backward, c.is_stopped, c.is_diverged]
    total = sum(p(m, TH).astype(int) for p in preds)
    assert (total == 1).all()


def test_thresholds_come_from_config():
    m = _m(mean_speed_mps=0.3)
    assert c.outcome(m, c.Thresholds(min_speed_mps=0.2))[0] == "walking"
    assert c.outcome(m, c.Thresholds.from_dict({"min_speed_mps": 0.5}))[0] == "stopped"


def test_recovery_needs_steps_on_rhythm_before_the_end():
    m = _m(t_last_off_rhythm_s=[8.0, 19.5], t_end_s=[20.0, 20.0], n_steps=[20, 20])
    m = {k: np.broadcast_to(v, (2,)) for k, v in m.items()}
    ok, t_rec = c.recovered(m, np.array([6.0, 6.0]), 0.32, TH)
    assert ok.tolist() == [True, False]
    assert t_rec[0] == pytest.approx(2.0) and np.isnan(t_rec[1])


def test_speed_is_nan_when_the_walker_fell_before_the_steady_part(ti_backend):
    from kernels import batch
    from kernels.params import load_reading

    r = load_reading("walking")
    s, d = batch.initial(r, 1)
    e = batch.exp_rows(1, force=600.0, onset=0.5, duration=1.0, t_stat=5.0)
    s, d, _ = ti_backend.simulate(r, s, batch.param_rows(r, 1), e, d, 8000, 5e-4)
    m = c.summarize(s, d, r.params)
    assert m["fallen"][0] and np.isnan(m["mean_speed_mps"][0])
    assert c.outcome(m, TH)[0] == "fell_forward"
