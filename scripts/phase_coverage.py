"""Coverage of the two f50 intervals on synthetic boundaries with a known answer (the
numbers of docs/STATISTICS.md; `tests/test_phases.py` asserts the same construction).

    .venv/bin/python scripts/phase_coverage.py [DRAWS] [PROFILE_DRAWS]

Each draw: 16 onset phases, each with its own threshold from N(100 N, 15 N), one walker per
phase and force on a 5 N grid from 0 to 200 N (it walks below its phase's threshold); the
true f50 is the distribution's median, 100 N. Prints how often the phase interval and the
profile interval (each walker independent; slower, so fewer draws) cover it, and their
mean widths. Seed 7, as in the test.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from pipeline.analysis.phases import phase_interval  # noqa: E402
from pipeline.analysis.survival import fit_survival  # noqa: E402


def walkers(thresholds: np.ndarray, forces: np.ndarray):
    ph, f = np.meshgrid(np.arange(len(thresholds)), forces, indexing="ij")
    return f.ravel().astype(float), (f < thresholds[:, None]).ravel(), ph.ravel().astype(float)


def main(draws: int = 200, profile_draws: int = 60) -> int:
    rng = np.random.default_rng(7)
    forces = np.arange(0.0, 201.0, 5.0)
    hit_ph, hit_pr, w_ph, w_pr = 0, 0, [], []
    for i in range(draws):
        f, w, ph = walkers(rng.normal(100.0, 15.0, 16), forces)
        pi = phase_interval(f, w, ph)
        hit_ph += pi["phase_ci_low_N"] <= 100.0 <= pi["phase_ci_high_N"]
        w_ph.append(pi["phase_ci_high_N"] - pi["phase_ci_low_N"])
        if i < profile_draws:
            fit = fit_survival(f, w)
            hit_pr += fit.f50_ci_low_N <= 100.0 <= fit.f50_ci_high_N
            w_pr.append(fit.f50_ci_high_N - fit.f50_ci_low_N)
    print(f"phase interval: covered {hit_ph}/{draws}, mean width {np.mean(w_ph):.1f} N")
    print(f"profile interval: covered {hit_pr}/{profile_draws}, mean width {np.mean(w_pr):.1f} N")
    return 0


if __name__ == "__main__":
    sys.exit(main(*(int(a) for a in sys.argv[1:3])))
