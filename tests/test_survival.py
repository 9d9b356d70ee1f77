"""Survival estimators on synthetic draws: coverage, monotone fits, sampling, the search."""

import math

import numpy as np
import pandas as pd
import pytest

from pipeline.analysis.adaptive import AdaptiveSettings, search
from pipeline.analysis.survival import (
    fit_survival,
    isotonic_f50,
    survival_curve,
    survival_estimates,
    wilson,
)
from pipeline.stages.config import ConfigError, config_from_dict


def _draws(rng, forces, phases, f50, scale):
    f = np.repeat(np.asarray(forces, dtype=float), phases)
    return f, rng.random(len(f)) < 1.0 / (1.0 + np.exp((f - f50) / scale))


def test_wilson_interval_matches_its_formula():
    k, n, z = np.array([0, 3, 10]), np.array([10, 10, 10]), 1.959963984540054
    lo, hi = wilson(k, n)
    p = k / n
    mid = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    np.testing.assert_allclose(lo, mid - half, atol=1e-12)
    np.testing.assert_allclose(hi, mid + half, atol=1e-12)
    assert lo[0] == 0 and hi[2] == pytest.approx(1)


def test_f50_interval_covers_the_truth_at_about_its_stated_rate():
    """Known logistic truth (f50 = 40 N, scale 3 N), 48 phases at 21 forces, 200 draws:
    the 95 % profile interval holds 40 N in 90-99 % of them, and f90/f10 are unbiased."""
    rng = np.random.default_rng(2026)
    hits, f90, f10 = 0, [], []
    for _ in range(200):
        fit = fit_survival(*_draws(rng, np.arange(20, 61, 2), 48, 40.0, 3.0))
        assert fit.fit == "logit"
        hits += fit.f50_ci_low_N <= 40.0 <= fit.f50_ci_high_N
        f90.append(fit.f90_N)
        f10.append(fit.f10_N)
    assert 0.90 <= hits / 200 <= 0.99, hits
    assert np.mean(f90) == pytest.approx(40 - 3 * math.log(9), abs=0.3)
    assert np.mean(f10) == pytest.approx(40 + 3 * math.log(9), abs=0.3)


def test_monotone_fits_cope_with_non_monotone_data():
    """Isolated survivals far above the band (as the walker shows at 108-114 N) and a dip
    below it: both fits stay decreasing and f50 stays at the band."""
    rng = np.random.default_rng(7)
    f, w = _draws(rng, np.arange(0, 151, 2), 48, 80.0, 2.0)
    w[(f >= 108) & (f <= 114) & (rng.random(len(f)) < 0.3)] = True  # isolated survivals
    w[(f == 40) & (rng.random(len(f)) < 0.5)] = False  # a dip well below the band
    c = survival_curve(f, w)
    assert (np.diff(c.p_walk) > 0).any()  # the data themselves are not monotone
    fit = fit_survival(f, w)
    assert fit.fit == "logit" and fit.slope_per_N < 0
    assert abs(fit.f50_N - 80.0) < 3.0 and abs(fit.f50_iso_N - 80.0) < 3.0
    # pooled adjacent violators: 1, 0.5, 0.5, 0 -> still 0.5 at 20 N, then 0
    assert isotonic_f50(np.array([0, 10, 20, 30.0]), np.array([1, 0, 1, 0], bool)) == 20.0


def test_sharp_boundary_and_censored_cases():
    f = np.repeat(np.arange(0, 101, 10.0), 8)
    sharp = fit_survival(f, f <= 60)
    assert (
        sharp.fit == "separated"
        and sharp.f50_N == 65
        and (sharp.f50_ci_low_N, sharp.f50_ci_high_N) == (60, 70)
    )
    allw = fit_survival(f, np.ones(len(f), bool))
    assert allw.fit == "all_walk" and allw.f50_ci_low_N == 100 and allw.f50_ci_high_N == math.inf
    allf = fit_survival(f[f > 0], np.zeros((f > 0).sum(), bool))
    assert allf.fit == "all_fall" and allf.f50_ci_high_N == 10


def test_estimates_per_condition_and_direction_count_0N_for_both():
    rng = np.random.default_rng(3)
    rows = []
    for pm, lim in ((0.0, 80.0), (0.1, 40.0)):
        f, w = _draws(rng, np.arange(-120, 121, 4), 16, lim, 2.0)
        w = np.where(f < 0, rng.random(len(f)) < 1 / (1 + np.exp((-f - 100) / 2)), w)
        rows.append(
            pd.DataFrame(
                {"force_N": f, "phi_m_rad": pm, "outcome": np.where(w, "walking", "fell_forward")}
            )
        )
    est = survival_estimates(pd.concat(rows), ["phi_m_rad"])
    assert len(est) == 4 and set(est.direction) == {"forward", "backward"}
    fw = est.set_index(["phi_m_rad", "direction"]).f50_N
    assert abs(fw[0.0, "forward"] - 80) < 2 and abs(fw[0.1, "forward"] - 40) < 2
    assert abs(fw[0.0, "backward"] - 100) < 2
    assert (est.n_walkers == 16 * 31).all()  # 30 forces of one sign plus 0 N


def test_phase_sampling_is_deterministic_given_its_seed():
    def phases(spec):
        return config_from_dict({"axes": {"onset_phase": spec}}).walkers["onset_phase"]

    assert np.array_equal(phases({"count": 4}), [0.0, 0.25, 0.5, 0.75])
    a, b = phases({"random": 64, "seed": 1}), phases({"random": 64, "seed": 1})
    assert np.array_equal(a, b) and not np.array_equal(a, phases({"random": 64, "seed": 2}))
    assert (0 <= a).all() and (a < 1).all() and np.all(np.diff(a) >= 0)
    for spec, msg in (({"count": 0}, "must be in 1..100000"), ({"random": 8, "seed": -1}, ">= 0")):
        with pytest.raises(ConfigError, match=msg):
            phases(spec)
    with pytest.raises(ConfigError, match="finite bounds"):
        config_from_dict({"axes": {"push_duration_s": {"count": 3}}})


@pytest.mark.parametrize("f50, scale", [(38.0, 3.0), (131.7, 1.0), (57.3, 0.0)])
def test_adaptive_search_finds_a_synthetic_boundary(f50, scale):
    """Logistic and sharp (scale 0) boundaries: the search reaches the interval width that a
    2 N grid of the same 48 phases gives, holds the truth in its interval, and needs at
    least 4x fewer walkers than that grid (5.9x in the median over 30 synthetic searches,
    4.8x at worst: scripts/adaptive_efficiency.py)."""
    rng = np.random.default_rng(11)

    def evaluate(forces):
        f = np.repeat(forces, 48)
        if scale == 0:
            return f, f <= f50
        return f, rng.random(len(f)) < 1.0 / (1.0 + np.exp((f - f50) / scale))

    dense = fit_survival(*evaluate(np.arange(0, 201, 2.0)))
    width = (dense.f50_ci_high_N - dense.f50_ci_low_N) / 2
    s = AdaptiveSettings(target_halfwidth_N=width)
    fit, f, _, rounds = search(evaluate, 200.0, s)
    assert (fit.f50_ci_high_N - fit.f50_ci_low_N) / 2 <= width
    assert fit.f50_ci_low_N <= f50 <= fit.f50_ci_high_N
    assert len(f) * 4 <= 101 * 48 and rounds < s.max_rounds


def test_adaptive_config_validates():
    cfg = config_from_dict(
        {
            "sweep": {"sampling": "adaptive"},
            "axes": {"force_N": {"min": -100, "max": 100}, "onset_phase": {"count": 8}},
            "adaptive": {"target_halfwidth_N": 0.5},
        }
    )
    assert cfg.adaptive.target_halfwidth_N == 0.5 and cfg.force_range == (-100, 100)
    assert cfg.n_walkers == 8 and (cfg.walkers["force_N"] == 0).all()
    for data, msg in (
        ({"sweep": {"sampling": "adaptive"}, "axes": {"force_N": [10.0]}}, "needs a range"),
        ({"axes": {"force_N": [1.0]}, "adaptive": {}}, "needs sampling = 'adaptive'"),
        (
            {
                "sweep": {"sampling": "adaptive"},
                "axes": {"force_N": {"min": 0, "max": 9}},
                "adaptive": {"forces_per_round": 0},
            },
            "adaptive.forces_per_round: must be > 0",
        ),
    ):
        with pytest.raises(ConfigError, match=msg):
            config_from_dict(data, "x.toml")
