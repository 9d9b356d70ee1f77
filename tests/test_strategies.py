"""The strategies table (`pipeline.stages.report.strategies`): labels from the axis table, the
knee's best phi_m per kind, and s50s outside the sizes tried named, not reported."""

from __future__ import annotations

import numpy as np
import pandas as pd

from kernels.params import PI
from pipeline.stages.report.strategies import _best_knee, strategy_label


def test_labels_name_the_knee_by_phi_m_and_add_the_reset():
    knee = {"phi_c_policy": "window", "phi_m_rad": 0.0, "window_s": 1e9}
    assert strategy_label(knee, False) == "knee φ_m = 0π"
    assert strategy_label({**knee, "window_s": 2.0}, False) == "knee φ_m = 0π"  # the protocol
    assert strategy_label({**knee, "cpg_reset": 1.0}, False) == "knee φ_m = 0π + CPG reset 1"
    none = {"phi_c_policy": "window", "phi_m_rad": 0.05 * PI, "cpg_reset": 0.5}
    assert strategy_label(none, False) == "CPG reset 0.5"
    assert strategy_label({**none, "model": "walking"}, True) == "walking, CPG reset 0.5"
    assert strategy_label({**knee, "phi_m_rad": 0.055 * PI}, False) == "knee φ_m = 0.055π"
    speed = {"phi_c_policy": "speed", "speed_gain": 1.2}
    assert strategy_label(speed, False).startswith("speed policy, gain 1.2")


def test_the_best_knee_per_kind_ranks_an_all_walk_fit_by_its_lower_bound():
    t = pd.DataFrame(
        {
            "strategy": ["m, knee φ_m = 0π", "m, knee φ_m = 0.08π", "m, no modulation"] * 2,
            "perturbation": ["push"] * 3 + ["slope"] * 3,
            "direction": ["forward"] * 3 + ["uphill"] * 3,
            "s50": [110.0, 20.0, 30.0, np.nan, 0.03, 0.05],
            "s50_ci_low": [100.0, 10.0, 20.0, 0.08, 0.02, 0.04],
            "fit": ["logit", "logit", "logit", "all_walk", "logit", "logit"],
        }
    )
    best = _best_knee(t).set_index("perturbation")
    assert list(best.strategy) == ["m, knee, best φ_m"] * 2
    assert best.loc["push", "best_of"] == "m, knee φ_m = 0π"
    assert best.loc["slope", "best_of"] == "m, knee φ_m = 0π"  # all walk beats 0.03 rad


def _two_designs(foreign: bool) -> pd.DataFrame:
    """Rough ground at phase 0 over 12 seeds (seed s walks up to 3 + 0.5 s mm), with its own
    level walkers; and, with `foreign`, a push grid's 8 onset phases at seed 0, whose
    unperturbed walkers share every controller column."""
    rows = []
    for seed in range(12):
        for sigma in (0.0, 0.002, 0.004, 0.006, 0.008, 0.01):
            walks = sigma * 1000 <= 3 + 0.5 * seed
            rows.append((sigma, float(seed), 0.0, 0.0, walks))
    if foreign:
        for ph in np.arange(8) / 8:
            for f in (0.0, 40.0, 80.0):
                rows.append((0.0, 0.0, ph, f, f < 60))
    df = pd.DataFrame(
        rows, columns=["terrain_sigma_m", "terrain_seed", "onset_phase", "force_N", "w"]
    )
    df["outcome"] = np.where(df.pop("w"), "walking", "fell_forward")
    df["phi_m_rad"], df["window_s"] = 0.05 * PI, 1e9
    return df


def test_rough_grounds_sigma50_takes_size_0_walkers_from_its_own_design():
    """Issue 35, item 2: the level walkers of another grid (8 phases at seed 0) are not
    rough ground's sample; the seeds are its unit. With them pooled the interval was
    [0, inf]; now the estimate is the one of rough ground's design alone, and bounded."""
    from pipeline.analysis.perturbations import size_estimates

    both = size_estimates(_two_designs(True))
    alone = size_estimates(_two_designs(False))
    r = both[both.perturbation == "rough_terrain"].iloc[0]
    a = alone[alone.perturbation == "rough_terrain"].iloc[0]
    assert r.n_walkers == a.n_walkers == 72
    assert (r.s50, r.s50_ci_low, r.s50_ci_high) == (a.s50, a.s50_ci_low, a.s50_ci_high)
    assert 0.003 < r.s50 < 0.009 and 0.0 < r.s50_ci_low < r.s50_ci_high < 0.01
    push = both[both.perturbation == "push"]
    assert len(push) == 1 and push.iloc[0].n_walkers == 24  # its own 8 phases, force 0 once each
