"""The mutation score of the last `mutmut run` (`make mutation`): killed / all mutants.

Usage: .venv/bin/python scripts/mutation_score.py [MIN_SCORE]   (default 0.90)

Prints the counts per status and the surviving mutants (most are equivalent: an unused
argument set to None, a dtype that the inputs already have; read them with `mutmut show`),
and exits 1 if the score is below MIN_SCORE. Timeouts count as killed (the tests noticed).
"""

from __future__ import annotations

import subprocess
import sys
from collections import Counter


def main(min_score: float) -> int:
    out = subprocess.run(
        [sys.executable, "-m", "mutmut", "results", "--all", "true"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    status = dict(line.strip().rsplit(": ", 1) for line in out.splitlines() if ": " in line)
    counts = Counter(status.values())
    caught = counts["killed"] + counts["timeout"]
    total = sum(counts.values())
    score = caught / total if total else 0.0
    print(dict(counts), f"score {caught}/{total} = {score:.1%}")
    for name, st in sorted(status.items()):
        if st == "survived":
            print(f"  survived: {name}")
    return 0 if total and score >= min_score else 1


if __name__ == "__main__":
    sys.exit(main(float(sys.argv[1]) if len(sys.argv) > 1 else 0.90))
