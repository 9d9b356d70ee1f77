"""When to read a phase response: configs/prc.toml's walkers read at several horizons.

    python scripts/prc_horizons.py [--horizons 5 10 20 40] [--work DIR]

Runs configs/prc.toml once with early exit (as it was read before 2026-12-22, 10 s horizon)
and once per horizon without it, into DIR (default build/prc_horizons), then prints, per
reading, the mean phase shift per force and, between successive horizons, the rms and the
mean change of the pushed walkers' shifts (cycles, wrapped to [-0.5, 0.5)). A shift that
keeps changing by the same rms between readings is not converging: that rms is the
resolution the gait supports (docs/findings/phase-response.md). Markdown to stdout.
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizons", type=float, nargs="+", default=[5.0, 10.0, 20.0, 40.0])
    ap.add_argument("--work", type=Path, default=ROOT / "build" / "prc_horizons")
    a = ap.parse_args()
    # deferred: loads the pipeline (and Taichi)
    import numpy as np
    import pandas as pd

    from pipeline.cli import main as flexwalk

    text = (ROOT / "configs" / "prc.toml").read_text()
    base = tomllib.loads(text)
    a.work.mkdir(parents=True, exist_ok=True)
    runs: dict[str, pd.DataFrame] = {}
    for label, horizon, early in [("early exit, 10 s", 10.0, True)] + [
        (f"{h:g} s", h, False) for h in a.horizons
    ]:
        cfg = text.replace(f"horizon_s = {base['settings']['horizon_s']}", f"horizon_s = {horizon}")
        cfg = cfg.replace("early_exit = false", f"early_exit = {str(early).lower()}")
        path = a.work / f"prc_{horizon:g}_{int(early)}.toml"
        path.write_text(cfg)
        out = a.work / path.stem
        args = ["sweep", str(path), "--out", str(out), "--quiet", "--overwrite"]
        if flexwalk(args) != 0:
            return 1
        runs[label] = pd.read_parquet(out).set_index("walker_id")
    forces = sorted(next(iter(runs.values())).force_N.unique())
    print("| reading | " + " | ".join(f"{f:+g} N" for f in forces) + " |")
    print("|---|" + "---|" * len(forces))
    for label, df in runs.items():
        m = df.groupby("force_N").phase_shift.mean()
        print(f"| {label} | " + " | ".join(f"{m[f]:+.4f}" for f in forces) + " |")
    print("\n| between | rms change | mean change |\n|---|---|---|")
    labels = [k for k in runs if k != "early exit, 10 s"]
    for x, y in zip(labels[:-1], labels[1:], strict=True):
        pushed = runs[x].force_N != 0
        d = runs[y].phase_shift[pushed] - runs[x].phase_shift[pushed]
        d = (d + 0.5) % 1.0 - 0.5
        print(f"| {x} and {y} | {np.sqrt((d**2).mean()):.4f} | {d.mean():+.4f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
