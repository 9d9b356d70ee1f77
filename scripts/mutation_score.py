"""The mutation score of the last `mutmut run` (`make mutation`): killed / all mutants, per
mutated file (each must reach MIN_SCORE).

Usage: .venv/bin/python scripts/mutation_score.py [MIN_SCORE]   (default 0.90)

Prints the counts per status and the surviving mutants (most are equivalent: an unused
argument set to None, a dtype that the inputs already have; read them with `mutmut show`),
and exits 1 if the score is below MIN_SCORE. Timeouts count as killed (the tests noticed).
"""

from __future__ import annotations

import re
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
    ok = bool(status)

    def module_of(name: str) -> str:  # "pkg.mod.x_fn__mutmut_3", "pkg.mod.xǁClassǁfn__..."
        return re.split(r"\.x[_ǁ]", name)[0]

    for module in sorted({module_of(n) for n in status}):  # each mutated file apart
        mine = {n: st for n, st in status.items() if module_of(n) == module}
        counts = Counter(mine.values())
        caught = counts["killed"] + counts["timeout"]
        score = caught / len(mine)
        print(f"{module}: {dict(counts)} score {caught}/{len(mine)} = {score:.1%}")
        ok &= score >= min_score
    for name, st in sorted(status.items()):
        if st == "survived":
            print(f"  survived: {name}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(float(sys.argv[1]) if len(sys.argv) > 1 else 0.90))
