"""Rough ground (`terrain_sigma_m`, `terrain_step_m`, `terrain_seed`): the generator, the
kernel against the NumPy reference on it, bitwise level ground at sigma = 0, and the MFPT
estimators on synthetic data with a known answer."""

from __future__ import annotations

import numpy as np
import pytest

from kernels import batch, reference
from kernels.body import rough_level
from kernels.layout import EXP, D, S
from kernels.params import DEFAULT_READING, load_reading
from pipeline.analysis.metastability import (
    exact_interval,
    geometric_mfpt,
    mfpt_row,
    seed_bootstrap,
)

READING = load_reading(DEFAULT_READING)  # the kernel the suite compiles anyway


def _levels(seed: float, sigma: float = 0.02, step: float = 0.3, n: int = 4000) -> np.ndarray:
    e = batch.exp_rows(n, rough_x=0.0, rough_sigma=sigma, rough_step=step, rough_seed=seed)
    x = (np.arange(n) + 0.5) * step  # the middle of each level
    return rough_level(x, [e[:, k] for k in range(e.shape[1])])


def test_the_levels_are_a_seeds_standard_normal_numbers():
    """Mean 0 and standard deviation sigma over 4000 levels, bounded at 6 sigma, the same
    for the same seed, different for another; nothing before rough_x; 0 at sigma = 0."""
    a, b = _levels(3.0), _levels(4.0)
    assert abs(a.mean()) < 0.05 * 0.02 and abs(a.std() / 0.02 - 1) < 0.05
    assert np.abs(a).max() <= 6 * 0.02 and np.abs(a).max() > 2.5 * 0.02
    assert np.array_equal(a, _levels(3.0)) and not np.allclose(a, b)
    assert abs(np.corrcoef(a[:-1], a[1:])[0, 1]) < 0.05  # neighbours are independent
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.05  # and seeds too
    assert np.all(_levels(3.0, sigma=0.0) == 0.0)
    e = batch.exp_rows(1, rough_x=1.0, rough_sigma=0.05, rough_seed=1.0)
    assert rough_level(np.array([0.99]), [e[:, k] for k in range(e.shape[1])])[0] == 0.0


def _rough_batch(sigmas, rough_x=0.3):
    n = len(sigmas)
    s, d = batch.initial(READING, n)
    e = batch.exp_rows(
        n, rough_x=rough_x, rough_sigma=np.asarray(sigmas, float), rough_step=0.3, rough_seed=7.0
    )
    return s, d, batch.param_rows(READING, n), e


def test_kernel_equals_the_reference_on_rough_ground(ti_backend):
    """0.3 s from the start on rough ground everywhere (the feet stand and land on it): the
    Taichi kernel and the NumPy reference agree to 1e-9 (the level trajectory's tolerance)."""
    s, d, p, e = _rough_batch([0.02, 0.0], rough_x=-5.0)
    n = int(0.3 / 5e-4)
    s1, d1, _ = ti_backend.simulate(READING, s, p, e, d, n, 5e-4)
    s2, d2, _ = reference.simulate(READING, s, p, e, d, n, 5e-4)
    assert d1[0, D["rough_a"]] != 0.0 or d1[0, D["rough_b"]] != 0.0  # it stood on rough ground
    assert np.max(np.abs(s1 - s2)) < 1e-9
    np.testing.assert_array_equal(d1[:, D["n_td_a"]], d2[:, D["n_td_a"]])


def test_zero_sigma_is_bitwise_level_ground_in_a_rough_kernel(ti_backend):
    """A sigma = 0 walker batched with a rough one (so the rough kernel runs it) ends
    bitwise where the level-ground kernel leaves it; the rough walker does not."""
    s, d, p, e = _rough_batch([0.0, 0.03])
    n = 6000
    mixed = ti_backend.simulate(READING, s, p, e, d, n, 5e-4)
    alone = ti_backend.simulate(READING, s[:1], p[:1], e[:1], d[:1], n, 5e-4)
    level = batch.exp_rows(1)
    plain = ti_backend.simulate(READING, s[:1], p[:1], level, d[:1], n, 5e-4)
    assert e[0, EXP["rough_x"]] == 0.3 and level[0, EXP["rough_x"]] != 0.3  # inputs differ
    for k in (0, 1):
        assert np.array_equal(mixed[k][0], alone[k][0]) and np.array_equal(alone[k][0], plain[k][0])
    assert not np.array_equal(mixed[0][1, S["x1"]], mixed[0][0, S["x1"]])


# -- the estimators --------------------------------------------------------------------------


def _geometric(rng, mfpt=40.0, n_seeds=50, phases=4, horizon=60):
    k = rng.geometric(1.0 / mfpt, size=n_seeds * phases).astype(float)
    return np.minimum(k, horizon), k <= horizon, np.repeat(np.arange(n_seeds), phases)


def test_geometric_mfpt_and_its_intervals_cover_a_known_answer():
    """Censored geometric steps with MFPT 40 (horizon 60, a fifth censored): the estimate
    is unbiased to 5 %, and both intervals cover 40 in at least 90 % of 200 draws."""
    rng = np.random.default_rng(11)
    est, boot, exact = [], 0, 0
    for _ in range(200):
        steps, fell, seeds = _geometric(rng)
        est.append(geometric_mfpt(steps, fell))
        lo, hi = seed_bootstrap(steps, fell, seeds)
        boot += lo <= 40 <= hi
        elo, ehi = exact_interval(steps, fell)
        exact += elo <= 40 <= ehi
    assert abs(np.mean(est) / 40 - 1) < 0.05
    assert boot >= 180 and exact >= 180


def test_the_seed_bootstrap_widens_when_a_seed_decides_the_outcome():
    """When the ground decides (every phase of a seed falls at the same step), the steps are
    not independent: the seed bootstrap is wider than the model's exact interval."""
    rng = np.random.default_rng(5)
    k = np.repeat(rng.geometric(1 / 30, size=40).astype(float), 6)
    steps, fell, seeds = np.minimum(k, 80), k <= 80, np.repeat(np.arange(40), 6)
    lo, hi = seed_bootstrap(steps, fell, seeds)
    elo, ehi = exact_interval(steps, fell)
    assert (hi - lo) > 1.5 * (ehi - elo)


def test_mfpt_row_counts_and_no_fall():
    r = mfpt_row(np.array([10.0, 20.0, 30.0, 40.0]), np.array([1, 0, 1, 0], bool), np.arange(4))
    assert r["mfpt_steps"] == 50.0 and r["n_falls"] == 2 and r["censored_fraction"] == 0.5
    none = mfpt_row(np.array([50.0, 50.0]), np.array([0, 0], bool), np.arange(2))
    assert none["mfpt_steps"] == np.inf and none["mfpt_exact_ci_high_steps"] == np.inf
    # one-sided with no fall: T / (chi2(0.95; 2) / 2), not the two-sided 100 / 3.689
    assert none["mfpt_exact_ci_low_steps"] == pytest.approx(100 / 2.996, rel=1e-3)


def test_a_rough_sweep_reaches_mfpt_csv_and_its_figure(tmp_path):
    """Through the CLI: steps_to_fall in the dataset, mfpt.csv per (model, sigma) with the
    seed as the sampling unit (never a condition), and the survival-over-steps figure."""
    import pandas as pd

    from pipeline.cli import main

    cfg = tmp_path / "r.toml"
    cfg.write_text(
        '[sweep]\nmodel = "walking"\n[axes]\nterrain_sigma_m = [0.0, 0.02]\n'
        "terrain_seed = { count = 3 }\nonset_phase = [0.0]\n"
        "[settings]\nhorizon_s = 5.0\nwarmup_s = 6.0\nfig3_traces = false\n"
    )
    out, rep = tmp_path / "o", tmp_path / "rep"
    assert main(["sweep", str(cfg), "--out", str(out), "--report", str(rep), "--quiet"]) == 0
    df = pd.read_parquet(out)
    assert sorted(df.terrain_seed.unique()) == [0.0, 1.0, 2.0]
    rough = df[df.terrain_sigma_m > 0]
    assert (rough.outcome.astype(str).str.startswith("fell")).all()  # 2 cm: every seed falls
    assert (rough.steps_to_fall > 0).all() and (rough.steps_to_fall < 20).all()
    m = pd.read_csv(rep / "mfpt.csv")
    assert list(m.terrain_sigma_m) == [0.0, 0.02] and "terrain_seed" not in m
    assert (m.n_seeds == 3).all() and m.censored_fraction.tolist() == [1.0, 0.0]
    r = m.iloc[1]
    assert r.mfpt_steps == rough.steps_to_fall.sum() / 3
    assert "src='mfpt_survival.png'" in (rep / "index.html").read_text()


def test_an_interval_reaching_resamples_without_a_fall_is_unbounded_not_nan():
    steps = np.array([100.0] * 18 + [30.0, 40.0])
    fell = np.array([False] * 18 + [True, True])
    lo, hi = seed_bootstrap(steps, fell, np.arange(20))
    assert np.isfinite(lo) and hi == np.inf


def test_few_falls_get_the_exact_interval_and_none_a_one_sided_bound():
    """Below EXACT_BELOW falls the reported interval is the exact one (the bootstrap over
    seeds has too few falls to resample); with none it is [2 T / chi2(0.95; 2), inf]."""
    from scipy.stats import chi2

    from pipeline.analysis.metastability import EXACT_BELOW, mfpt_row

    steps = np.full(100, 95.0)
    seeds = np.arange(100)
    none = mfpt_row(steps, np.zeros(100, bool), seeds)
    assert none["mfpt_ci_method"].startswith("exact")
    assert none["mfpt_ci_low_steps"] == pytest.approx(2 * 9500 / chi2.ppf(0.95, 2))
    assert none["mfpt_ci_high_steps"] == np.inf
    one = np.zeros(100, bool)
    one[7] = True
    r = mfpt_row(steps, one, seeds)  # the bootstrap alone gave [3,112, inf]
    lo, hi = 9500 / (chi2.ppf(0.975, 4) / 2), 9500 / (chi2.ppf(0.025, 2) / 2)
    assert (r["mfpt_ci_low_steps"], r["mfpt_ci_high_steps"]) == pytest.approx((lo, hi))
    many = np.zeros(100, bool)
    many[:EXACT_BELOW] = True
    assert mfpt_row(steps, many, seeds)["mfpt_ci_method"] == "seed bootstrap"


def test_the_reported_interval_covers_at_four_falls():
    """Geometric walkers (100 terrain seeds, 95 steps each, about 4 falls a draw): the
    reported 95 % interval covers the true MFPT in at least 93 % of 200 draws."""
    from pipeline.analysis.metastability import mfpt_row

    rng = np.random.default_rng(4)
    p = 1 - (1 - 0.04) ** (1 / 95)  # P(fall within 95 steps) = 0.04: 4 falls expected
    hits, falls = 0, []
    for _ in range(200):
        k = rng.geometric(p, size=100).astype(float)
        fell = k <= 95
        steps = np.where(fell, k, 95.0)
        r = mfpt_row(steps, fell, np.arange(100))
        falls.append(fell.sum())
        hits += r["mfpt_ci_low_steps"] <= 1 / p <= r["mfpt_ci_high_steps"]
    assert 3 <= np.mean(falls) <= 5
    assert hits / 200 >= 0.93, hits


def test_a_stopped_walker_is_a_first_passage_as_a_push_counts_it():
    """Issue 35: one rule for 'stopped' everywhere: any outcome but walking is a failure
    (the push's survival counts walking only), so the MFPT's first passage includes it;
    only walkers still walking are censored."""
    import pandas as pd

    from pipeline.analysis.metastability import ended

    o = pd.Series(["walking", "fell_forward", "fell_backward", "stopped", "diverged"])
    assert ended(o).tolist() == [False, True, True, True, True]
    m = mfpt_row(np.array([50.0, 10.0, 10.0, 10.0, 10.0]), ended(o), np.arange(5))
    assert m["n_falls"] == 4 and m["mfpt_steps"] == 90.0 / 4


def test_the_km_median_is_statsmodels_quantile():
    """Issue 35: the KM median is `SurvfuncRight.quantile(0.5)`, with its interval."""
    from statsmodels.duration.survfunc import SurvfuncRight

    from pipeline.analysis.metastability import km_median

    rng = np.random.default_rng(3)
    steps = rng.geometric(0.1, 300).astype(float)
    fell = steps < 40
    steps = np.minimum(steps, 40.0)
    med, lo, hi = km_median(steps, fell)
    sf = SurvfuncRight(steps, fell.astype(float))
    assert med == sf.quantile(0.5) and lo <= med <= hi
    assert 5.0 <= med <= 9.0  # the geometric law's median is 7
    r = mfpt_row(steps, fell, np.arange(300))
    assert (r["km_median_steps"], r["km_median_ci_low_steps"]) == (med, lo)
