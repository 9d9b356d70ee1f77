"""Two datasets side by side: `flexwalk compare A B`.

Walkers are matched on their axis columns (not on walker ids, so two sweeps of different
sizes compare where they overlap). Reported: the outcome flips, and per condition and
direction the change in f50 (with both intervals) and in the strict threshold; optionally a
figure of f50 against phi_m for both.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from kernels.params import PI
from pipeline.analysis.thresholds import condition_columns, thresholds_table
from pipeline.axes import axis_columns
from pipeline.stages import store


def compare(a: str | Path, b: str | Path, figure: str | Path | None = None) -> dict:
    """What differs between datasets `a` and `b` (both complete); JSON-ready."""
    for r in (a, b):
        store.require_dataset(r, partial_flag=None)  # compare reads finished datasets
    da, db = store.read_dataset(a), store.read_dataset(b)
    keys = [c for c in axis_columns(da.columns) if c in db.columns]
    m = da[keys + ["outcome"]].merge(db[keys + ["outcome"]], on=keys, suffixes=("_a", "_b"))
    m["outcome_a"], m["outcome_b"] = m.outcome_a.astype(str), m.outcome_b.astype(str)
    flips = m[m.outcome_a != m.outcome_b]
    by = [
        c
        for c in condition_columns(da)
        if c in keys and (da[c].nunique() > 1 or db[c].nunique() > 1)
    ]
    ta, tb = thresholds_table(da, by), thresholds_table(db, by)
    cols = ["f50_N", "f50_ci_low_N", "f50_ci_high_N", "largest_survived_N"]
    th = ta[[*by, "direction", *cols]].merge(
        tb[[*by, "direction", *cols]], on=[*by, "direction"], suffixes=("_a", "_b")
    )
    th["f50_change_N"] = th.f50_N_b - th.f50_N_a
    th["disjoint_intervals"] = (th.f50_ci_low_N_b > th.f50_ci_high_N_a) | (
        th.f50_ci_high_N_b < th.f50_ci_low_N_a
    )
    if figure is not None and not th.empty and "phi_m_rad" in th:
        _figure(th, figure)
    flip_counts = flips.groupby(["outcome_a", "outcome_b"]).size()
    return {
        "warnings": differences(store.provenance(a), store.provenance(b), da, db),
        "a": str(a),
        "b": str(b),
        "walkers_a": len(da),
        "walkers_b": len(db),
        "matched": len(m),
        "matched_on": keys,
        "outcome_flips": int(len(flips)),
        "flips": {f"{i} -> {j}": int(n) for (i, j), n in flip_counts.items()},
        "thresholds": th.replace({np.nan: None}).to_dict(orient="records"),
    }


# the protocol a dataset's rows depend on besides its axes: (provenance key, what it is)
PROTOCOL = (
    ("dt_s", "dt"),
    ("horizon_s", "horizon"),
    ("warmup_s", "warm-up"),
    ("thresholds", "classifier thresholds"),
    ("early_exit", "early exit"),
)


def differences(pa: dict, pb: dict, da: pd.DataFrame, db: pd.DataFrame) -> list[str]:
    """Why walkers matched on their axes may still not be the same experiment: a different
    dt, horizon, warm-up, classification or early exit, or a different force grid."""
    out = [
        f"the {what} differs: {pa.get(k)!r} against {pb.get(k)!r}"
        for k, what in PROTOCOL
        if pa.get(k) != pb.get(k)
    ]
    fa, fb = np.unique(da.force_N), np.unique(db.force_N)
    if not np.array_equal(fa, fb):
        out.append(
            f"the force grid differs: {len(fa)} forces in {fa.min():g}..{fa.max():g} N "
            f"against {len(fb)} in {fb.min():g}..{fb.max():g} N (f50s from other grids)"
        )
    return out


def _figure(th: pd.DataFrame, path: str | Path) -> None:
    # deferred: loads PIL, matplotlib
    import matplotlib

    matplotlib.use("Agg")
    # deferred: loads PIL, matplotlib
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, direction in zip(axes, ("forward", "backward"), strict=True):
        g = th[th.direction == direction]
        for c in [c for c in th.columns if c.startswith("push_duration_s")][:1]:
            g = g[g[c] == g[c].iloc[0]] if len(g) else g
        g = g.sort_values("phi_m_rad")
        for tag, style in (("a", "o-"), ("b", "s--")):
            ax.errorbar(
                g.phi_m_rad / PI,
                g[f"f50_N_{tag}"],
                yerr=[
                    (g[f"f50_N_{tag}"] - g[f"f50_ci_low_N_{tag}"]).clip(lower=0),
                    (g[f"f50_ci_high_N_{tag}"] - g[f"f50_N_{tag}"]).clip(lower=0),
                ],
                fmt=style,
                ms=3,
                capsize=2,
                label=tag.upper(),
            )
        ax.set_title(direction, fontsize=10)
        ax.set_xlabel("φ$_m$ / π")
    axes[0].set_ylabel("f50 (N), 95 % interval")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
