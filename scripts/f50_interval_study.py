"""Coverage and width of the f50 intervals with the onset phase as the sampling unit, on
synthetic boundaries with a known answer, and (with DIR) on a push dataset.

    python scripts/f50_interval_study.py [--draws 2000] [--boot-draws 100] [DIR]

Each synthetic draw: n onset phases (random, or evenly spaced from a random start), each
threshold 100 + 15 sin(2 pi phase) + N(0, 10) N (its median over the cycle, 100.01 N, is
the true f50), one walker per phase and force on a grid of the given step from a random
offset (it walks below its phase's threshold). Per design it prints how often, and how
wide, the intervals are:

- `order`: the distribution-free order-statistic interval (`phases.phase_interval`, each
  end its bracket's outer edge; exact coverage phase_level);
- `interpolated`: the reported one (`phases.median_interval`: Hettmansperger–Sheather on the
  brackets' outer edges);
- `midpoints`: Hettmansperger–Sheather on the brackets' midpoints, each end widened by
  1/8 of its bracket (a candidate that was not shipped: where the thresholds crowd into one
  grid gap it claims more than the grid resolves);
- `phase bootstrap`: the logistic fit's f50 over phases resampled with replacement (the
  cluster bootstrap, 200 resamples, percentile; on the first `--boot-draws` draws only).

With DIR (a push dataset, e.g. configs/survival.toml's): per condition and direction, the
three intervals and their widths, and the ratio of the interpolated width to the phase
bootstrap's (2,000 resamples). Markdown to stdout.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pipeline.analysis import phases as P  # noqa: E402

TRUTH = 100.0143  # N: the median of 100 + 15 sin(2 pi U) + N(0, 10), U uniform (4e5 draws)
DESIGNS = [(n, step, d) for d in ("random", "even") for n, step in
           ((8, 10.0), (16, 5.0), (16, 10.0), (48, 2.0), (48, 5.0))]  # fmt: skip
MARGIN = 0.125  # of a bracket, the midpoint candidate's widening at each end


def logit_f50(f: np.ndarray, w: np.ndarray, weight: np.ndarray) -> float:
    """The weighted logistic fit's f50 (N), by Newton's method on standardized forces."""
    m, s = f.mean(), f.std() or 1.0
    x, a, b = (f - m) / s, 0.0, -1.0
    for _ in range(60):
        p = 1.0 / (1.0 + np.exp(-(a + b * x)))
        r, v = weight * (w - p), weight * p * (1 - p) + 1e-12
        h = np.array([[v.sum(), (v * x).sum()], [(v * x).sum(), (v * x * x).sum()]])
        da, db = np.linalg.solve(h + 1e-9 * np.eye(2), [r.sum(), (r * x).sum()])
        a, b = a + da, b + db
        if abs(da) + abs(db) < 1e-10:
            break
    return float(m - a / b * s)


def phase_bootstrap(f, w, ph, n_boot: int, rng) -> tuple[float, float]:
    """The cluster bootstrap of the logistic f50 over onset phases: 95 % percentile (N)."""
    u, inv = np.unique(ph, return_inverse=True)
    out = np.empty(n_boot)
    for b in range(n_boot):
        count = np.bincount(rng.integers(0, len(u), len(u)), minlength=len(u))
        out[b] = logit_f50(f, w.astype(float), count[inv].astype(float))
    lo, hi = np.percentile(out, [2.5, 97.5])
    return float(lo), float(hi)


def midpoints(b) -> tuple[float, float]:
    """Hettmansperger–Sheather on the brackets' midpoints, widened by MARGIN of a bracket."""
    # deferred: loads pandas
    import pandas as pd

    lo, hi = b.lo_N.to_numpy(float), b.hi_N.to_numpy(float)
    ok = np.isfinite(lo) & np.isfinite(hi)
    mid = np.where(ok, (lo + hi) / 2, np.where(np.isfinite(lo), np.inf, -np.inf))
    half = np.where(ok, MARGIN * (hi - lo), 0.0)
    return P.median_interval(pd.DataFrame({"lo_N": mid - half, "hi_N": mid + half}))


def _draw(n: int, step: float, design: str, rng):
    ph = rng.random(n) if design == "random" else (np.arange(n) + rng.random()) / n
    t = 100.0 + 15.0 * np.sin(2 * np.pi * ph) + rng.normal(0.0, 10.0, n)
    grid = np.arange(0.0, 201.0, step) + rng.random() * step
    p, g = np.meshgrid(np.arange(n), grid, indexing="ij")
    return g.ravel(), (g < t[:, None]).ravel(), p.ravel().astype(float)


def synthetic(draws: int, boot_draws: int) -> None:
    print("| phases | grid (N) | design | order | interpolated | midpoints | phase bootstrap |")
    print("|---" * 7 + "|")
    for n, step, design in DESIGNS:
        rng = np.random.default_rng(n * 100 + int(step) + (design == "even"))
        hits, width = np.zeros(4), np.zeros(4)
        n_boot = 0
        for i in range(draws):
            f, w, ph = _draw(n, step, design, rng)
            b = P.phase_brackets(f, w, ph)
            o = P.phase_interval(f, w, ph)
            ivs = [(o["phase_ci_low_N"], o["phase_ci_high_N"]), P.median_interval(b), midpoints(b)]
            if i < boot_draws:
                ivs.append(phase_bootstrap(f, w, ph, 200, rng))
                n_boot += 1
            for j, (lo, hi) in enumerate(ivs):
                hits[j] += lo <= TRUTH <= hi
                width[j] += hi - lo
        cells = [
            f"{hits[j] / d:.3f}, {width[j] / d:.1f} N"
            for j, d in enumerate([draws] * 3 + [max(n_boot, 1)])
        ]
        print(f"| {n} | {step:g} | {design} | " + " | ".join(cells) + " |")
    print(f"\nCoverage, mean width; {draws} draws ({boot_draws} for the bootstrap).")


def dataset(path: Path) -> None:
    # deferred: loads pandas
    import pandas as pd

    from pipeline.analysis.survival import fit_survival

    df = pd.read_parquet(path)
    rng = np.random.default_rng(20261222)
    print("\n| φ_m / π | direction | f50 (N) | order | interpolated | phase bootstrap | "
          "width ratio interpolated / bootstrap | order / bootstrap |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for (pm, sign), g in df.groupby([(df.phi_m_rad / np.pi).round(3), np.sign(df.force_N)]):
        if sign == 0:
            continue
        g = pd.concat([g, df[(df.force_N == 0) & ((df.phi_m_rad / np.pi).round(3) == pm)]])
        f, w, ph = (
            g.force_N.abs().to_numpy(),
            (g.outcome == "walking").to_numpy(),
            g.onset_phase.to_numpy(),
        )
        fit = fit_survival(f, w, phases=ph)
        bo = phase_bootstrap(f, w, ph, 2000, rng)
        o = (fit.f50_order_ci_low_N, fit.f50_order_ci_high_N)
        hs = (fit.f50_ci_low_N, fit.f50_ci_high_N)
        wb = bo[1] - bo[0]
        print(f"| {pm:g} | {'forward' if sign > 0 else 'backward'} | {fit.f50_N:.1f} | "
              f"[{o[0]:.1f}, {o[1]:.1f}] | [{hs[0]:.1f}, {hs[1]:.1f}] | [{bo[0]:.1f}, {bo[1]:.1f}] | "
              f"{(hs[1] - hs[0]) / wb:.2f} | {(o[1] - o[0]) / wb:.2f} |")  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset", nargs="?", type=Path)
    ap.add_argument("--draws", type=int, default=2000)
    ap.add_argument("--boot-draws", type=int, default=100)
    a = ap.parse_args()
    if a.draws:
        synthetic(a.draws, a.boot_draws)
    if a.dataset:
        dataset(a.dataset)
    return 0


if __name__ == "__main__":
    sys.exit(main())
