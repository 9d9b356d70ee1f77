"""What a finished `flexwalk sensitivity` study with f50 outputs says beyond its indices
(docs/findings/sensitivity.md, "Sobol' indices of the six"): how well each point's boundary
search placed its f50 (the interval's half-width, onset phases the sampling unit, and the
spread over phases it cannot narrow below), how often a condition alone topples the
unpushed walker (f50 = 0), the rescue factors' quantiles, and their rank correlations
(Spearman) with the gait's outputs over the walking points.

Usage: .venv/bin/python scripts/sensitivity_summary.py [OUT]
OUT: the study's folder (default results/sensitivity/sobol).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.analysis.survival import survival_estimates
from pipeline.tools.sensitivity_outputs import CONDITIONS, MODEL, PHI_M, RESCUES

GAIT = ["speed_mps", "step_period_s", "knee_at_bsp_rad", "floquet_max"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", nargs="?", default="results/sensitivity/sobol", help="the study")
    out = Path(ap.parse_args(argv).out)
    y = pd.read_csv(out / "outputs.csv").set_index("point")
    walking = y[y.walks == 1]
    print(f"{out}: {len(y)} points, {len(walking)} walk")
    if (out / "search").is_dir():
        rows = pd.read_parquet(out / "search")
        print(f"search: {len(rows):,} walkers, {len(rows) / max(len(walking), 1):,.0f} a point")
        est = survival_estimates(rows, [MODEL.column, PHI_M.column])
        est = est.assign(hw=(est.f50_ci_high_N - est.f50_ci_low_N) / 2)
        for label, sign, pm, _ in CONDITIONS:
            d = "forward" if sign > 0 else "backward"
            e = est[(est.direction == d) & np.isclose(est[PHI_M.column] / np.pi, pm)]
            col = f"f50: {label}"
            zero = int((y[col] == 0).sum()) if col in y else "?"
            f50 = y[col].median() if col in y else float("nan")  # as the output reads it
            print(
                f"  {label}: median f50 {f50:.1f} N, half-width median "
                f"{e.hw.median():.1f} N, open intervals {int((~np.isfinite(e.hw)).sum())}, "
                f"phase spread median {e.phase_resolution_N.median():.1f} N, f50 = 0 at {zero}"
            )
    for name, _, _ in RESCUES:
        if name not in walking:
            continue
        r = walking[name].dropna()
        q = r.quantile([0.0, 0.25, 0.5, 0.75, 1.0]).round(2).tolist()
        print(f"{name}: min, quartiles, max {q}; above 1 at {(r > 1).mean():.0%} of the points")
        cols = [c for c in [*GAIT, *(f"f50: {c[0]}" for c in CONDITIONS)] if c in walking]
        rho = walking[[*cols, name]].corr(method="spearman")[name].drop(name).round(2)
        print("  Spearman with " + ", ".join(f"{k} {v:+.2f}" for k, v in rho.items()))
    for c in GAIT:
        if c in walking:
            print(f"{c}: range [{walking[c].min():.3g}, {walking[c].max():.3g}]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
