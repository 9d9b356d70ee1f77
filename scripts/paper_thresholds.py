"""The strict thresholds of docs/REPRODUCTION.md's first table, for one `configs/paper.toml`
dataset: per condition, the median over the onset phases of the largest survived force,
then the value at each phase, and the upper edge (the largest force survived at all).

    .venv/bin/python scripts/paper_thresholds.py RESULTS_DIR

e.g. after ``flexwalk sweep configs/paper.toml --model walking --out results/paper-walking``.
Prints one Markdown row per condition.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from kernels.params import PI  # noqa: E402
from pipeline.analysis.thresholds import largest_survived  # noqa: E402
from pipeline.stages import store  # noqa: E402

CONDITIONS = (
    ("forward, unmodulated", "forward", 0.05),
    ("forward, φ_m = 0", "forward", 0.0),
    ("backward, unmodulated", "backward", 0.05),
    ("backward, φ_m = 0.08π", "backward", 0.08),
    ("forward, φ_m = 0.08π", "forward", 0.08),
    ("backward, φ_m = 0", "backward", 0.0),
)


def main(argv: list[str] | None = None) -> int:
    args = argv if argv is not None else sys.argv[1:]
    if len(args) != 1:
        print(__doc__)
        return 2
    df = store.read_dataset(Path(args[0]))
    df["outcome"] = df.outcome.astype(str)
    th = largest_survived(df, ["phi_m_rad", "onset_phase"])
    for label, direction, pm in CONDITIONS:
        t = th[(th.direction == direction) & np.isclose(th.phi_m_rad, pm * PI)]
        t = t.sort_values("onset_phase")
        f = df[
            np.isclose(df.phi_m_rad, pm * PI)
            & (np.sign(df.force_N) == (1 if direction == "forward" else -1))
        ]
        walked = (
            f[f.outcome == "walking"].groupby("onset_phase").force_N.apply(lambda x: x.abs().max())
        )
        per = ", ".join(f"{v:g}" for v in t.largest_survived_N)
        edges = ", ".join(f"{v:g}" for v in walked.reindex(t.onset_phase, fill_value=0.0))
        print(f"| {label} | {np.median(t.largest_survived_N):g} N ({per}) | upper edge ({edges}) |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
