"""The paper's push experiment against the ground's friction coefficient: a table per reading.

    flexwalk sweep configs/friction.toml --out results/friction
    python scripts/friction_study.py results/friction [--csv FILE]

Each model of the dataset is a reading with its own `mu_g` (configs/friction/*.toml; inf:
the unlimited ground). Per reading and mu: the unpushed walkers (force 0, every onset phase):
the share walking, their mean speed, slip per step and required coefficient of friction
(`rcof_peak`, median over phases); the f50 of the paper's four conditions (0.5 s pushes;
unmodulated phi_m = 0.05 pi, phi_m = 0 forward, 0.08 pi backward) with the interval over
onset phases and its actual coverage; and the forward rescue factor f50(phi_m = 0) /
f50(unmodulated). Markdown to stdout.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

CONDITIONS = (  # (direction, phi_m / pi, label)
    ("forward", 0.05, "fwd, unmod"),
    ("forward", 0.0, "fwd, φ_m = 0"),
    ("backward", 0.05, "bwd, unmod"),
    ("backward", 0.08, "bwd, φ_m = 0.08π"),
)


def _interval(r) -> str:
    if r.n_crossings > 1:  # no f50: P(walk) crosses one half more than once
        return "non-monotone, crosses ½ at " + ", ".join(
            f"{float(x):.0f}" for x in str(r.crossings_N).split(";")
        )
    lo, hi = r.f50_ci_low_N, r.f50_ci_high_N
    lo_t = "−∞" if not math.isfinite(lo) else f"{lo:.0f}"
    hi_t = "∞" if not math.isfinite(hi) else f"{hi:.0f}"
    return f"{r.f50_N:.1f} [{lo_t}, {hi_t}]"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("results", type=Path)
    ap.add_argument("--csv", type=Path)
    args = ap.parse_args()
    import numpy as np
    import pandas as pd

    from kernels.params import PI, load_reading
    from pipeline.analysis.thresholds import condition_columns, thresholds_table
    from pipeline.stages.store import read_dataset

    df = read_dataset(args.results)
    df["outcome"] = df.outcome.astype(str)
    by = [c for c in condition_columns(df) if df[c].nunique() > 1 or c == "phi_m_rad"]
    th = thresholds_table(df, by)
    rows = []
    for model, g in df.groupby("model", sort=False):
        r = load_reading(model)
        base = r.name.split("-mu")[0]
        zero = g[(g.force_N == 0) & np.isclose(g.phi_m_over_pi, 0.05)]
        walking = zero[zero.outcome == "walking"]
        row = {
            "reading": base,
            "mu": r.params.mu_g,
            "walkers": len(g),
            "walks": f"{len(walking)}/{len(zero)}",
            "speed_mps": walking.mean_speed_mps.mean(),
            "slip_per_step_mm": 1e3 * (walking.slip_m / walking.n_steps.clip(lower=1)).mean(),
            "rcof_peak": walking.rcof_peak.median(),
        }
        t = th[th.model == model]
        f50 = {}
        for direction, pm, label in CONDITIONS:
            c = t[(t.direction == direction) & np.isclose(t.phi_m_rad, pm * PI)]
            if c.empty:
                row[label] = "n/a"
                continue
            c = c.iloc[0]
            f50[(direction, pm)] = c.f50_N if c.n_crossings <= 1 else np.nan
            row[label] = _interval(c)
            row["coverage"] = c.ci_level  # the reported interval's (interpolated: 0.95)
        row["rescue"] = f50.get(("forward", 0.0), np.nan) / f50.get(("forward", 0.05), np.nan)
        rows.append(row)
    out = pd.DataFrame(rows).sort_values(["reading", "mu"], ascending=[False, True])
    cols = ["reading", "mu", "walkers", "walks", "speed_mps", "slip_per_step_mm", "rcof_peak"]
    cols += [c[2] for c in CONDITIONS] + ["rescue"]
    print(f"{args.results}: {len(df)} walkers, {df.onset_phase.nunique()} onset phases; f50 (N) "
          f"[interval over onset phases, coverage {out.coverage.min():.3f}]\n")  # fmt: skip
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for _, r in out.iterrows():
        cells = []
        for c in cols:
            v = r[c]
            if c == "mu":
                v = "∞" if math.isinf(v) else f"{v:g}"
            elif isinstance(v, float):
                v = f"{v:.3f}" if c in ("speed_mps", "rcof_peak") else f"{v:.2f}"
            cells.append(str(v))
        print("| " + " | ".join(cells) + " |")
    if args.csv:
        out.to_csv(args.csv, index=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
