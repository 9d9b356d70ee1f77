"""Early exit against the full horizon: outcomes, `recovered` and the simulated time.

    python scripts/early_exit_agreement.py [CONFIG ...]   # default: early-exit-mix default

Runs each shipped config twice in one process on 2 threads, without early exit
(``early_exit = false``) and with it (no Fig. 3 walkers; the full run goes first, so the
kernels are compiled before either is timed... the second run's time is the fair one), and
prints JSON per config and per group of walkers (the perturbation kind, with the speed
policy, ``params.*``/``weights.*`` and phi_m held as groups of their own): the simulated
time after onset of each run (the sum of t_end - onset, s) and their ratio, the walkers
retired early, and the fraction with the same outcome and the same `recovered`. The sweep
phase's seconds are printed too, for the record.
"""

from __future__ import annotations

import json
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def groups(df):
    """Each walker's group: its perturbation kind, or the controller and axes that act on it
    for the whole run (speed policy, params/weights, phi_m held), else 'push'/'none'."""
    import numpy as np

    from kernels.layout import is_held
    from pipeline.analysis.perturbations import kind_of
    from pipeline.axes import is_dynamic

    g = kind_of(df).astype(str).to_numpy(dtype=object)
    own = df.get("phi_c_policy")
    if own is not None:
        g = np.where(own.astype(str) == "speed", "speed policy / " + g, g)
    for c in df.columns:
        if is_dynamic(c) and df[c].nunique() > 1:
            mode = df[c].mode().iloc[0]
            g = np.where(df[c] != mode, c, g)
    held = is_held(df["window_s"]) & (g != "none")
    return np.where(held, g + " / phi_m held", g)


def compare(a, b) -> dict:
    """Agreement and simulated time of the early-exit run `a` and the full run `b`."""
    after_a = float((a.t_end_s - a.onset_s).sum())
    after_b = float((b.t_end_s - b.onset_s).sum())
    return {
        "walkers": len(a),
        "settled": int(a.settled.sum()),
        "simulated_after_onset_s": {"early_exit": after_a, "full": after_b},
        "time_ratio": after_b / after_a if after_a > 0 else None,
        "outcome_agreement": float((a.outcome.astype(str) == b.outcome.astype(str)).mean()),
        "recovered_agreement": float((a.recovered == b.recovered).mean()),
    }


def main() -> int:
    from kernels.taichi_backend import TaichiBackend
    from pipeline.stages.config import load_config
    from pipeline.stages.provenance import script_provenance
    from pipeline.stages.store import read_dataset
    from pipeline.stages.sweep import run_sweep

    backend = TaichiBackend("cpu", threads=2)
    out: dict = {"provenance": script_provenance()}
    for name in sys.argv[1:] or ["early-exit-mix", "default"]:
        cfg = load_config(ROOT / "configs" / f"{name}.toml")
        r: dict = {}
        with tempfile.TemporaryDirectory() as tmp:
            for tag, on in (("full", False), ("early_exit", True)):
                c = replace(
                    cfg,
                    settings=replace(cfg.settings, early_exit=on, fig3_traces=False),
                    text=cfg.text + tag,
                )
                st = run_sweep(c, Path(tmp) / tag, backend, quiet=True)
                r[f"sweep_s_{tag}"] = st["sweep_s"]
            a = read_dataset(Path(tmp) / "early_exit").sort_values("walker_id")
            b = read_dataset(Path(tmp) / "full").sort_values("walker_id")
        a, b = a.reset_index(drop=True), b.reset_index(drop=True)
        r["all"] = compare(a, b)
        g = groups(b)
        r["by_group"] = {k: compare(a[g == k], b[g == k]) for k in sorted(set(g))}
        out[name] = r
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
