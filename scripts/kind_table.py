"""s50 per perturbation kind, direction and condition of a finished dataset, as a markdown
table (docs/findings/perturbations.md quotes it):

    flexwalk sweep configs/gusts.toml --out results/gusts
    python scripts/kind_table.py results/gusts [DIR ...]

s50 is the size half the onset phases survive (`pipeline.analysis.perturbations`: the push's
fit over the phases, the phases resampled for the interval). A curve with more than one
crossing is named by its crossings, not by an s50; an "all walk" fit gives the largest size
tried as a lower bound. Columns: every condition that varies in the dataset (φ_m, the
window, a gust's period, ...), nothing pooled.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def _cell(r) -> str:
    if r.fit == "all_walk":
        return f"≥ {r.s50_ci_low:g} (all walk)"
    if r.n_crossings and r.n_crossings > 1:
        return f"not monotone: crosses at {r.crossings}"
    if r.s50 < 0:  # fewer than half the phases walk even unperturbed
        return "< 0 (most fall unperturbed)"
    return f"{r.s50:.3g} [{r.s50_ci_low:g}, {r.s50_ci_high:g}]"


def main() -> int:
    import numpy as np

    from pipeline.analysis.perturbations import size_estimates
    from pipeline.axes import axis_columns, is_dynamic
    from pipeline.stages.store import provenance, read_dataset

    for d in sys.argv[1:]:
        df = read_dataset(Path(d))
        est = size_estimates(df)
        est = est[est.perturbation != "push"]
        conds = [c for c in axis_columns(est.columns) if est[c].nunique(dropna=False) > 1]
        conds += [c for c in est.columns if is_dynamic(c) and c not in conds]
        models = ", ".join(provenance(Path(d))["models"])
        print(f"\n{d} ({models}, {len(df):,} walkers)\n")
        names = {"phi_m_rad": "φ_m", "window_s": "window"}
        heads = ["kind", "direction", *(names.get(c, c) for c in conds), "s50 [95 % interval]"]
        print("| " + " | ".join(heads) + " |\n|" + "---|" * len(heads))
        order = ["perturbation", "direction", *conds]
        for _, r in est.sort_values(order).iterrows():
            vals = []
            for c in conds:
                v = r[c]
                if c == "phi_m_rad":
                    vals.append(f"{v / np.pi:.2f}π")
                elif isinstance(v, float) and v >= 1e8:
                    vals.append("rest of run")
                else:
                    vals.append("–" if v != v else f"{v:g}" if isinstance(v, float) else str(v))
            print(f"| {r.perturbation} | {r.direction} | " + " | ".join(vals) + f" | {_cell(r)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
