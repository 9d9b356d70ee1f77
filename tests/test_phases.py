"""The onset phase as the sampling unit of f50 (`pipeline.analysis.phases`), on synthetic
boundaries with a known answer, and survival curves that cross 0.5 more than once."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.analysis.phases import crossings, median_order_k, phase_brackets, phase_interval
from pipeline.analysis.survival import fit_survival


def _walkers(thresholds, forces):
    """One walker per (phase, force): it walks when |F| is below its phase's threshold."""
    ph, f = np.meshgrid(np.arange(len(thresholds)), forces, indexing="ij")
    walk = f < np.asarray(thresholds)[:, None]
    return f.ravel().astype(float), walk.ravel(), ph.ravel().astype(float)


def test_median_order_statistics_are_the_binomial_ones():
    k, cover = median_order_k(16)
    assert k == 4 and cover == pytest.approx(1 - 2 * 697 / 65536)  # P(Bin(16,.5) <= 3)
    assert median_order_k(5) == (1, pytest.approx(1 - 2 / 32))  # no k reaches 95 %
    assert median_order_k(48)[0] == 17


def test_each_phase_gets_the_bracket_of_its_own_threshold():
    f, w, ph = _walkers([33.0, 71.0, 500.0, -5.0], np.arange(0.0, 101.0, 10.0))
    b = phase_brackets(f, w, ph)
    assert b.lo_N.tolist() == [30.0, 70.0, 100.0, -math.inf]
    assert b.hi_N.tolist() == [40.0, 80.0, math.inf, 0.0]
    assert (b.errors == 0).all()
    # a non-monotone phase: falls at 40 N, walks again at 50-60 N, falls from 70 N
    f = np.arange(0.0, 101.0, 10.0)
    w = np.array([1, 1, 1, 1, 0, 1, 1, 0, 0, 0, 0], bool)
    b = phase_brackets(f, w, np.zeros(len(f)))
    assert (b.lo_N.iloc[0], b.hi_N.iloc[0], b.errors.iloc[0]) == (30.0, 70.0, 1)


def test_the_phase_interval_covers_the_median_threshold():
    """200 synthetic boundaries: 16 phases, each with its own threshold drawn from one
    distribution (its median the true f50), on a 5 N grid. The phase interval covers the
    true f50 at least 90 % of the time (nominally 97.9 %); the profile interval, which
    treats the 16 x 41 walkers as independent, covers it far less often."""
    rng = np.random.default_rng(7)
    forces = np.arange(0.0, 201.0, 5.0)
    hit_phase = hit_profile = 0
    for i in range(200):
        t = rng.normal(100.0, 15.0, 16)
        f, w, ph = _walkers(t, forces)
        pi = phase_interval(f, w, ph)
        assert pi["n_phases"] == 16
        hit_phase += pi["phase_ci_low_N"] <= 100.0 <= pi["phase_ci_high_N"]
        if i < 40:  # the pooled fit is slower: 40 draws show its under-coverage
            fit = fit_survival(f, w, phases=ph)
            assert (fit.f50_ci_low_N, fit.f50_ci_high_N) == (pi["hs_ci_low_N"], pi["hs_ci_high_N"])
            assert (fit.f50_order_ci_low_N, fit.f50_order_ci_high_N) == (
                pi["phase_ci_low_N"],
                pi["phase_ci_high_N"],
            )
            hit_profile += fit.f50_profile_ci_low_N <= 100.0 <= fit.f50_profile_ci_high_N
    assert hit_phase >= 180, hit_phase
    assert hit_profile < 30, hit_profile


def test_without_phases_the_interval_is_the_profile_one():
    f, w, ph = _walkers(np.linspace(60, 140, 16), np.arange(0.0, 201.0, 5.0))
    a, b = fit_survival(f, w), fit_survival(f, w, phases=ph)
    assert a.interval == "profile" and b.interval == "phase"
    assert a.f50_N == b.f50_N  # the point estimate is the pooled fit's
    assert (b.f50_ci_high_N - b.f50_ci_low_N) > 3 * (a.f50_ci_high_N - a.f50_ci_low_N)
    assert (b.f50_profile_ci_low_N, b.f50_profile_ci_high_N) == (a.f50_ci_low_N, a.f50_ci_high_N)
    pi = phase_interval(f, w, ph)
    assert (pi["hs_ci_low_N"], pi["hs_ci_high_N"]) == (b.f50_ci_low_N, b.f50_ci_high_N)
    assert b.phase_method == "interpolated" and b.ci_level == 0.95


def test_a_survival_curve_that_crosses_one_half_three_times_is_named():
    """The science check's walking-neural-speed example: P(walk) 1.00 at 45 N, 0.17 at 60 N,
    0.96 at 120 N, 0 at 170 N (24 phases each)."""
    f, w = [], []
    for force, k in ((45.0, 24), (60.0, 4), (120.0, 23), (170.0, 0)):
        f += [force] * 24
        w += [True] * k + [False] * (24 - k)
    cr = crossings(np.array(f), np.array(w))
    assert len(cr) == 3
    assert 45 < cr[0] < 60 < cr[1] < 120 < cr[2] < 170
    fit = fit_survival(np.array(f), np.array(w))
    assert fit.n_crossings == 3 and len(fit.crossings_N.split(";")) == 3
    mono = fit_survival(*_walkers([50.0] * 4, np.arange(0.0, 101.0, 10.0))[:2])
    assert mono.n_crossings == 1


def test_the_adaptive_search_stops_when_the_phases_set_the_interval():
    from pipeline.analysis.adaptive import AdaptiveSettings, converged

    t = np.linspace(80, 120, 16)  # a 40 N spread over phases: no force grid narrows it
    s = AdaptiveSettings(target_halfwidth_N=1.0)
    coarse = fit_survival(
        *_walkers(t, np.arange(0.0, 201.0, 10.0))[:2],
        phases=_walkers(t, np.arange(0.0, 201.0, 10.0))[2],
    )
    fine_f = np.arange(0.0, 201.0, 0.5)
    fine = fit_survival(*_walkers(t, fine_f)[:2], phases=_walkers(t, fine_f)[2])
    assert not converged(coarse, s) and coarse.phase_resolution_N == 5.0
    assert converged(fine, s) and fine.phase_resolution_N <= 1.0
    assert fine.f50_ci_high_N - fine.f50_ci_low_N > 10.0  # the spread, not the grid


def test_the_walking_set_is_a_list_of_intervals():
    """Under +20 N the walking set has a second band beside [φ_b, φ_f] (issue 24): every run
    of walking scan points is an interval, the bisected band replaces its own run's ends."""
    from pipeline.tools.neutral import walking_set

    phis = np.round(np.arange(0.0, 0.101, 0.005), 6)
    ok = np.zeros(len(phis), bool)
    ok[2:9] = True  # 0.010-0.040
    ok[15:17] = True  # an island at 0.075-0.080
    assert walking_set(phis, ok) == [[0.01, 0.04], [0.075, 0.08]]
    got = walking_set(phis, ok, band=(0.0087, 0.0431))
    assert got == [[0.0087, 0.0431], [0.075, 0.08]]
    assert walking_set(phis, np.zeros(len(phis), bool)) == []


def test_a_bracket_straddling_an_interval_end_sets_the_resolution():
    """Issue 35: 15 phases placed to 2 N around 90-104 N and one tested only at 0, 60 and
    120 N (walks, walks, falls): its bracket [60, 120] reaches across the interval's lower
    end, so more forces there can move that end; the resolution is its half-width, 30 N,
    and the adaptive stop must not call the search converged (it counted only brackets
    wholly inside: 1 N)."""
    from pipeline.analysis.phases import phase_interval

    forces, walk, phases = [], [], []
    grid = np.arange(0.0, 201.0, 2.0)
    for i in range(15):
        t = 91.0 + i
        forces += list(grid)
        walk += list(grid < t)
        phases += [i / 16] * len(grid)
    for f, w in ((0.0, True), (60.0, True), (120.0, False)):
        forces.append(f)
        walk.append(w)
        phases.append(15 / 16)
    r = phase_interval(np.array(forces), np.array(walk), np.array(phases))
    assert r["phase_ci_low_N"] < 120.0
    assert r["phase_resolution_N"] == 30.0


@pytest.mark.parametrize(
    ("design", "step"),
    [
        ("random", 10.0),
        pytest.param("even", 5.0, marks=pytest.mark.slow),
        pytest.param("random", 5.0, marks=pytest.mark.slow),
        pytest.param("even", 10.0, marks=pytest.mark.slow),
    ],
)
def test_the_interpolated_interval_keeps_its_coverage_and_is_narrower(design, step):
    """Issue 35's goal on synthetic boundaries: 16 phases (random, or evenly spaced with a
    random start), each threshold 100 + 15 sin(2 pi phase) + N(0, 10) N (median 100.01 N),
    on a 5 or 10 N grid at a random offset, 200 draws. The interpolated interval covers the
    truth in at least 186 (93 %; 1,000 draws of scripts/f50_interval_study.py give 97-100 %
    on every design, and 200 vary by +-3 %), and is narrower than the order-statistic
    interval on average (by 12-15 % in the study)."""
    rng = np.random.default_rng(int(step) + (design == "even"))
    truth = 100.0143
    hit, w_hs, w_or = 0, [], []
    for _ in range(200):
        ph = rng.random(16) if design == "random" else (np.arange(16) + rng.random()) / 16
        t = 100.0 + 15.0 * np.sin(2 * np.pi * ph) + rng.normal(0.0, 10.0, 16)
        forces = np.arange(0.0, 201.0, step) + rng.random() * step
        f, w, p = _walkers(t, forces)
        pi = phase_interval(f, w, p)
        hit += pi["hs_ci_low_N"] <= truth <= pi["hs_ci_high_N"]
        w_hs.append(pi["hs_ci_high_N"] - pi["hs_ci_low_N"])
        w_or.append(pi["phase_ci_high_N"] - pi["phase_ci_low_N"])
    assert hit >= 186, hit
    assert np.mean(w_hs) < 0.95 * np.mean(w_or)


def test_below_six_phases_only_the_order_interval_is_given():
    f, w, ph = _walkers([40.0, 60.0, 80.0], np.arange(0.0, 101.0, 10.0))
    pi = phase_interval(f, w, ph)
    assert math.isnan(pi["hs_ci_low_N"]) and math.isnan(pi["hs_ci_high_N"])
    fit = fit_survival(f, w, phases=ph)
    assert fit.phase_method == "order statistics" and fit.ci_level == pytest.approx(0.75)
    assert (fit.f50_ci_low_N, fit.f50_ci_high_N) == (30.0, 80.0)
