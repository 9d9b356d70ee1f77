"""Outcome predicates on synthetic summaries: each is pure and thresholds come from config."""

import numpy as np
import pytest

from pipeline.stages import classify as c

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


def test_a_settled_walker_has_recovered_and_its_time_counts_from_onset():
    """Early exit retires a walker on the limit cycle: recovered though its last off-rhythm
    step is close to its (early) end; the recovery time is after onset, never negative."""
    m = _m(t_last_off_rhythm_s=[19.9, 19.9, 3.0], t_end_s=[20.0, 20.0, 20.0])
    m = {k: np.broadcast_to(v, (3,)) for k, v in m.items()}
    m["settled"] = np.array([True, False, False])
    ok, t_rec = c.recovered(m, np.array([6.0, 6.0, 6.0]), 0.32, TH)
    assert ok.tolist() == [True, False, True]
    assert t_rec[0] == pytest.approx(13.9) and np.isnan(t_rec[1])
    assert t_rec[2] == 0.0  # off rhythm last before the onset: recovered at once
    fallen = {**m, "fallen": np.array([True, False, False]), "settled": np.ones(3, bool)}
    assert not c.recovered(fallen, np.full(3, 6.0), 0.32, TH)[0][0]  # only walkers recover


def test_summarize_places_each_walkers_ankles_with_its_own_leg_lengths():
    from kernels import batch
    from kernels.layout import S
    from kernels.params import PARAM_INDEX, load_reading

    walk = load_reading("walking")
    s = np.zeros((2, len(S)))
    s[:, S["x3"]] = s[:, S["x4"]] = 0.3  # leg A forward
    s[:, S["x5"]] = s[:, S["x6"]] = -0.2  # leg B back
    s[:, S["x2"]] = 0.3
    d = np.tile(batch.initial(walk, 1)[1], (2, 1))
    p = batch.param_rows(walk, 2)
    p[1, PARAM_INDEX["l3"]] = p[1, PARAM_INDEX["l4"]] = 1.5  # a long leg B, far behind
    lean = c.summarize(s, d, p)["lean_m"]
    assert lean[0] < 0 < lean[1]  # behind the feet with the reading's legs, ahead with its own
    assert c.summarize(s, d, walk.params)["lean_m"][1] == lean[0]  # the reading's: wrong
    m = {k: v for k, v in c.summarize(s, d, p).items()}
    m["fallen"] = np.array([True, True])
    assert c.outcome(m, TH).tolist() == ["fell_backward", "fell_forward"]


def test_the_boundaries_of_each_predicate():
    """Exactly at a threshold: lean 0 falls forward, the minimum speed and step count walk,
    a last off-rhythm step exactly `recover_steps` steps before the end has not recovered."""
    fell = _m(fallen=True, lean_m=0.0, t_fall_s=4.0)
    assert c.outcome(fell, TH)[0] == "fell_forward"
    edge = _m(mean_speed_mps=TH.min_speed_mps, n_steps=TH.min_steps)
    assert c.outcome(edge, TH)[0] == "walking"
    end = 20.0 - TH.recover_steps * 0.25
    ok, _ = c.recovered(_m(t_last_off_rhythm_s=end, t_end_s=20.0), np.array([6.0]), 0.25, TH)
    assert not ok[0]
    ok, _ = c.recovered(_m(t_last_off_rhythm_s=end - 1e-9, t_end_s=20.0), np.array([6.0]), 0.25, TH)
    assert ok[0]


def test_the_predicates_take_the_kernels_float_flags():
    """The kernel's flags are floats 0.0/1.0 (discrete-state slots): read as booleans."""
    m = _m(
        fallen=[1.0, 0.0, 0.0],
        diverged=[0.0, 1.0, 0.0],
        lean_m=[0.2, 0.0, 0.0],
        mean_speed_mps=[1.0, 1.0, 1.0],
        n_steps=[9, 9, 9],
    )
    m = {k: np.broadcast_to(v, (3,)) for k, v in m.items()}
    assert c.outcome(m, TH).tolist() == ["fell_forward", "diverged", "walking"]
    m["settled"] = np.array([0.0, 0.0, 1.0])
    m["t_last_off_rhythm_s"] = np.full(3, 19.9)
    assert c.recovered(m, np.full(3, 6.0), 0.3, TH)[0].tolist() == [False, False, True]


def test_summarize_reads_every_summary_slot():
    """Each metric from a discrete row with known sums (hand-computed answers)."""
    from kernels.layout import N_STATE, D, S, initial_discrete

    s = np.zeros((1, N_STATE))
    s[0, S["x1"]], s[0, S["x2"]], s[0, S["dx1"]] = 12.0, 0.8, 1.3
    d = initial_discrete(2.0, 0.0)[None, :].copy()
    vals = {
        "t": 20.0,
        "t_stat_reached": 10.0,
        "x_stat": 0.5,
        "stat_time": 10.0,
        "n_alt": 4.0,
        "n_same": 1.0,
        "step_sum": 1.2,
        "step_sumsq": 0.3604,
        "knee_n": 5.0,
        "knee_sum": 0.5,
        "knee_last": 0.12,
        "hip_min": 0.61,
        "ds_time": 2.0,
        "air_time": 0.5,
        "t_last_bad": 14.0,
        "t_last_td": 19.7,
        "settled": 1.0,
        "last_dist": 0.01,
        "fallen": 0.0,
        "t_fall": -1.0,
    }
    for k, v in vals.items():
        d[0, D[k]] = v
    from kernels.params import Params

    m = {k: np.asarray(v)[0] for k, v in c.summarize(s, d, Params()).items()}
    assert m["t_end_s"] == 20.0 and m["distance_m"] == 10.0 and m["hip_vx_mps"] == 1.3
    assert m["mean_speed_mps"] == pytest.approx((12.0 - 0.5) / 10.0)
    assert m["n_steps"] == 4 and m["n_same_leg"] == 1 and m["step_period_s"] == pytest.approx(0.3)
    assert m["step_period_cv"] == pytest.approx(np.sqrt(0.3604 / 4 - 0.09) / 0.3)
    assert m["knee_at_bsp_mean_rad"] == pytest.approx(0.1) and m["knee_at_bsp_last_rad"] == 0.12
    assert m["min_hip_height_m"] == 0.61
    assert m["double_support_frac"] == pytest.approx(0.2) and m["flight_frac"] == pytest.approx(
        0.05
    )
    assert m["t_last_off_rhythm_s"] == 14.0 and m["t_last_td_s"] == 19.7
    assert m["settled"] and m["settle_distance"] == 0.01
    assert not m["fallen"] and not m["diverged"] and np.isnan(m["t_fall_s"])
    assert m["lean_m"] == pytest.approx(12.0 - (12.0 + 0.0 + 0.0))  # legs straight down
    d[0, D["fallen"]], d[0, D["t_fall"]] = 1.0, 15.5
    d[0, D["n_alt"]] = d[0, D["knee_n"]] = d[0, D["stat_time"]] = 0.0
    m = {k: np.asarray(v)[0] for k, v in c.summarize(s, d, Params()).items()}
    assert m["fallen"] and m["t_fall_s"] == 15.5
    for k in ("step_period_s", "knee_at_bsp_mean_rad", "knee_at_bsp_last_rad", "mean_speed_mps"):
        assert np.isnan(m[k]), k
    s[0, S["x3"]] = np.nan
    assert c.summarize(s, d, Params())["diverged"][0]


def test_summarize_at_the_edges_of_its_sums():
    """One step, one knee sample, half a second of steady part, a flagged divergence, and a
    NaN state in one walker of two: each metric as defined, per walker."""
    from kernels.layout import N_STATE, D, S, initial_discrete
    from kernels.params import Params

    s = np.zeros((2, N_STATE))
    s[:, S["x1"]] = 3.0
    d = np.tile(initial_discrete(2.0, 0.0), (2, 1))
    for k, v in {
        "t": 10.5,
        "t_stat_reached": 10.0,
        "x_stat": 2.5,
        "stat_time": 0.5,
        "n_alt": 1.0,
        "step_sum": 0.31,
        "step_sumsq": 0.0961,
        "knee_n": 1.0,
        "knee_sum": 0.2,
        "knee_last": 0.2,
        "ds_time": 0.1,
    }.items():
        d[:, D[k]] = v
    d[1, D["n_alt"]], d[1, D["step_sum"]], d[1, D["step_sumsq"]] = 2.0, 0.6, 0.1802
    d[1, D["diverged"]] = 1.0
    m = c.summarize(s, d, Params())
    assert m["mean_speed_mps"][0] == pytest.approx(1.0)  # 0.5 m in 0.5 s
    assert m["step_period_s"][0] == pytest.approx(0.31) and np.isnan(m["step_period_cv"][0])
    assert m["step_period_cv"][1] == pytest.approx(np.sqrt(0.1802 / 2 - 0.09) / 0.3)
    assert m["knee_at_bsp_mean_rad"][0] == pytest.approx(0.2)
    assert m["knee_at_bsp_last_rad"][0] == 0.2
    assert m["double_support_frac"][0] == pytest.approx(0.2)
    assert m["diverged"].tolist() == [False, True]
    s[0, S["u3"]] = np.inf
    assert c.summarize(s, d, Params())["diverged"].tolist() == [True, True]
    d[1, D["diverged"]] = 0.0
    assert c.summarize(s, d, Params())["diverged"].tolist() == [True, False]
