"""When walkers fall after onset: the horizon a result needs.

    python scripts/fall_times.py results/default [DIR ...]

Prints, per dataset, its reading(s) and horizon, the falls, how many came more than 5 s and
8 s after onset, and the 99th percentile and the latest fall time after onset (s), by the
perturbation kind (pushes and the kinds that last).
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main() -> int:
    from pipeline.analysis.perturbations import kind_of
    from pipeline.stages.store import provenance, read_dataset

    print(
        "| dataset | reading | horizon (s) | kind | falls | > 5 s | > 8 s | 99 % (s) | latest (s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for d in sys.argv[1:]:
        df = read_dataset(Path(d))
        prov = provenance(Path(d))
        fell = df[df.outcome.astype(str).str.startswith("fell")]
        after = fell.t_fall_s - fell.onset_s
        for kind, t in after.groupby(kind_of(fell).astype(str)):
            print(
                f"| {d} | {', '.join(prov['models'])} | {prov['horizon_s']:g} | {kind} | "
                f"{len(t)} | {int((t > 5).sum())} | {int((t > 8).sum())} | "
                f"{t.quantile(0.99):.2f} | {t.max():.2f} |"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
