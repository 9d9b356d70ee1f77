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
