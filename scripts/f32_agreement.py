"""The float32 lever: run the default sweep with the kernel in float32 and compare each
walker's outcome with the float64 dataset.

Run: ``.venv/bin/python scripts/f32_agreement.py [f32|libm] [results/default]`` after
``make sweep``. Writes ``reports/bench/{mode}_agreement.json``. The issue's bar for an
opt-in float32 mode is >= 99.5 % of walkers with the same outcome. ``libm`` is the yardstick:
float64 with libm sin/cos instead of the kernel's polynomial, a last-bit perturbation only.
"""

import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main() -> int:
    import pandas as pd

    from kernels import body, taichi_backend
    from kernels import equations as eq
    from pipeline.stages import store
    from pipeline.stages.config import load_config
    from pipeline.stages.provenance import script_provenance
    from pipeline.stages.sweep import run_sweep

    mode = sys.argv[1] if len(sys.argv) > 1 else "f32"
    ref_dir = Path(sys.argv[2] if len(sys.argv) > 2 else ROOT / "results" / "default")
    precision = "f32" if mode == "f32" else "f64"
    backend = taichi_backend.TaichiBackend("cpu", threads=2, precision=precision)
    if mode == "libm":
        body.sincos = lambda x: (eq.sin(x), eq.cos(x))  # Kin's sines: libm, not polynomial
    cfg = load_config(ROOT / "configs" / "default.toml")
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run_sweep(cfg, Path(tmp) / mode, backend, quiet=True)
        wall = time.perf_counter() - t0
        f32 = store.read_dataset(Path(tmp) / mode).set_index("walker_id").sort_index()
    f64 = store.read_dataset(ref_dir).set_index("walker_id").sort_index()
    same = (f32.outcome.astype(str) == f64.outcome.astype(str)).to_numpy()
    both = pd.crosstab(f64.outcome.astype(str), f32.outcome.astype(str))
    doc = {
        "mode": mode,
        "walkers": int(len(same)),
        "same_outcome_fraction": float(same.mean()),
        "bar": 0.995,
        "accepted": bool(same.mean() >= 0.995),
        "sweep_wall_s": wall,
        "outcomes_default_rows_mode_cols": {r: both.loc[r].to_dict() for r in both.index},
    }
    doc["provenance"] = script_provenance()
    out = ROOT / "reports" / "bench" / f"{mode}_agreement.json"
    out.write_text(json.dumps(doc, indent=1))
    print(json.dumps(doc, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
