"""Walkers that the adaptive boundary search needs against a dense grid, for the same f50
interval width.

    python scripts/adaptive_efficiency.py [DENSE_RESULTS]   # default results/survival

1. Synthetic: 30 searches (6 logistic or sharp boundaries x 5 seeds) against a 2 N grid of
   the same 48 phases over 0-200 N; each search's target is the grid's own f50 half-width.
2. The walker: for each condition of the dense `configs/survival.toml` dataset (run it
   first: `flexwalk sweep configs/survival.toml`), an adaptive search of the same condition
   and direction to that condition's dense half-width. Prints JSON.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def synthetic() -> dict:
    from pipeline.analysis.adaptive import AdaptiveSettings, search
    from pipeline.analysis.survival import fit_survival

    grid = np.arange(0, 201, 2.0)
    ratios, covered = [], []
    for f50, scale in [(38, 3), (80, 1), (131.7, 1.0), (57.3, 0), (20.9, 2.5), (112.9, 1.5)]:
        for seed in (0, 1, 2, 3, 11):
            rng = np.random.default_rng(seed)

            def evaluate(forces, f50=f50, scale=scale, rng=rng):
                f = np.repeat(forces, 48)
                if scale == 0:
                    return f, f <= f50
                return f, rng.random(len(f)) < 1 / (1 + np.exp((f - f50) / scale))

            dense = fit_survival(*evaluate(grid))
            hw = (dense.f50_ci_high_N - dense.f50_ci_low_N) / 2
            fit, f, _, _ = search(evaluate, 200.0, AdaptiveSettings(target_halfwidth_N=hw))
            ratios.append(len(grid) * 48 / len(f))
            covered.append(bool(fit.f50_ci_low_N <= f50 <= fit.f50_ci_high_N))
    return {
        "searches": len(ratios),
        "ratio_min": min(ratios),
        "ratio_median": float(np.median(ratios)),
        "ratio_max": max(ratios),
        "truth_covered": float(np.mean(covered)),
    }


def walker(dense_dir: Path) -> list[dict]:
    from kernels.params import PI
    from kernels.taichi_backend import TaichiBackend
    from pipeline.analysis.thresholds import thresholds_table
    from pipeline.stages import store
    from pipeline.stages.adaptive import run_adaptive
    from pipeline.stages.config import load_config

    backend = TaichiBackend("cpu", threads=2)
    df = store.read_dataset(dense_dir)
    df["outcome"] = df.outcome.astype(str)
    dense = thresholds_table(df, ["phi_m_rad"])
    rows = []
    for r in dense.itertuples():
        hw = (r.f50_ci_high_N - r.f50_ci_low_N) / 2
        sign = "max = 200.0, min = 0.0" if r.direction == "forward" else "min = -200.0, max = 0.0"
        text = (
            f'[sweep]\nname = "adaptive-check"\nsampling = "adaptive"\n[axes]\n'
            f"force_N = {{ {sign} }}\nonset_phase = {{ count = 48 }}\n"
            f'phi_m = ["{r.phi_m_rad / PI:.4f}pi"]\n[adaptive]\ntarget_halfwidth_N = {hw:.6f}\n'
            "[settings]\nfig3_traces = false\n"
        )
        with tempfile.TemporaryDirectory() as tmp:
            cfg_path = Path(tmp) / "a.toml"
            cfg_path.write_text(text)
            stats = run_adaptive(load_config(cfg_path), Path(tmp) / "res", backend, quiet=True)
            a = store.read_dataset(Path(tmp) / "res")
            a["outcome"] = a.outcome.astype(str)
            fit = thresholds_table(a, ["phi_m_rad"])
            fit = fit[fit.direction == r.direction].iloc[0]
        dense_n = int(
            ((np.sign(df.force_N) == (1 if r.direction == "forward" else -1)) | (df.force_N == 0))[
                np.isclose(df.phi_m_rad, r.phi_m_rad)
            ].sum()
        )
        rows.append(
            {
                "phi_m_over_pi": round(r.phi_m_rad / PI, 3),
                "direction": r.direction,
                "dense_walkers": dense_n,
                "dense_f50_N": r.f50_N,
                "dense_halfwidth_N": hw,
                "dense_f50_iso_N": r.f50_iso_N,
                "adaptive_walkers": stats["walkers"],
                "adaptive_rounds": stats["rounds"],
                "adaptive_f50_N": fit.f50_N,
                "adaptive_halfwidth_N": (fit.f50_ci_high_N - fit.f50_ci_low_N) / 2,
                "ratio": dense_n / stats["walkers"],
            }
        )
    return rows


def main() -> int:
    dense = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "results" / "survival"
    out = {"synthetic": synthetic()}
    if dense.is_dir():
        out["walker"] = walker(dense)
    else:
        out["walker"] = f"{dense}: no dense dataset; run flexwalk sweep configs/survival.toml"
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
