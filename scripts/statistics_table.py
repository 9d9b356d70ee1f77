"""The f50 of the seed's four conditions with its intervals (the profile one, each walker
independent; the reported one over onset phases, interpolated to 95 % from 6 phases on; the
order-statistic one with its exact coverage), and the non-monotone conditions.

    .venv/bin/python scripts/statistics_table.py RESULTS_DIR [--duration S]

Prints Markdown (docs/STATISTICS.md and README.md quote it for results/default, from
`make sweep`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from kernels.params import PI  # noqa: E402
from pipeline.analysis.thresholds import PAPER, condition_columns, thresholds_table  # noqa: E402
from pipeline.stages import store  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", type=Path)
    ap.add_argument("--duration", type=float, default=0.5, help="push duration (s)")
    args = ap.parse_args(argv)
    df = store.read_dataset(args.results)
    df["outcome"] = df.outcome.astype(str)
    by = [c for c in condition_columns(df) if df[c].nunique() > 1 or c == "phi_m_rad"]
    th = thresholds_table(df, by)
    t = th[th.push_duration_s == args.duration] if "push_duration_s" in th else th
    print(f"{args.results}: {len(df)} walkers, {df.onset_phase.nunique()} onset phases\n")
    print(
        "| condition | f50 (N) | profile 95 % | over phases, reported (coverage) | "
        "order statistics (exact coverage) | non-monotone phases |"
    )
    print("|---|---|---|---|---|---|")
    for c in PAPER:
        r = t[(t.direction == c.direction) & np.isclose(t.phi_m_rad, c.phi_m_over_pi * PI)]
        if r.empty:
            continue
        r = r.iloc[0]
        print(
            f"| {c.label} | {r.f50_N:.1f} | [{r.f50_profile_ci_low_N:.1f}, "
            f"{r.f50_profile_ci_high_N:.1f}] | [{r.f50_ci_low_N:.1f}, {r.f50_ci_high_N:.1f}] "
            f"({r.ci_level:.3g}) | [{r.f50_order_ci_low_N:.1f}, {r.f50_order_ci_high_N:.1f}] "
            f"({r.phase_level:.3f}) | {r.non_monotone_phases} |"
        )
    bad = th[th.n_crossings > 1]
    print(
        f"\nnon-monotone conditions (P(walk) crosses 0.5 more than once): {len(bad)} of {len(th)}"
    )
    for r in bad.itertuples():
        cond = ", ".join(
            f"{k} = {getattr(r, k) / PI:.3g}π" if k == "phi_m_rad" else f"{k} = {getattr(r, k)}"
            for k in by
        )
        print(f"- {r.direction}, {cond}: crossings at {r.crossings_N} N")
    return 0


if __name__ == "__main__":
    sys.exit(main())
