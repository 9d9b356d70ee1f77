"""The friction a walker needs: friction_ratio_peak of datasets swept with --friction-check.

    flexwalk sweep configs/paper.toml --friction-check --out results/paper-friction
    python scripts/friction_table.py results/paper-friction [DIR ...]

Prints a markdown table per dataset: for the walkers still walking at the end, by φ_m and
push size (|F| <= 20 N, 30-100 N, above), the median and the 95th percentile of the peak
|F_t| / F_n the ground supplied after onset (a foot loaded with >= 5 % of body weight).
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main() -> int:
    import numpy as np
    import pandas as pd

    from pipeline.stages.store import provenance, read_dataset

    for d in sys.argv[1:]:
        df = read_dataset(Path(d))
        if df.friction_ratio_peak.isna().all():
            print(f"{d}: no friction_ratio_peak (sweep it with --friction-check)")
            continue
        models = ", ".join(provenance(Path(d))["models"])
        df = df[df.outcome.astype(str) == "walking"]
        size = pd.cut(df.force_N.abs(), [-1, 20, 100, np.inf], labels=["≤ 20", "30–100", "> 100"])
        print(f"\n{d} ({models}), walkers walking at the end\n")
        print("| φ_m (π) | push (N) | walkers | median | 95th percentile |\n|---|---|---|---|---|")
        for (pm, sz), g in df.groupby([df.phi_m_over_pi.round(4), size], observed=True):
            x = g.friction_ratio_peak
            print(f"| {pm:g} | {sz} | {len(x)} | {x.median():.2f} | {x.quantile(0.95):.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
