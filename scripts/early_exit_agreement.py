"""Early exit against the full horizon: outcomes, `recovered` and the sweep phase's time.

    python scripts/early_exit_agreement.py [CONFIG ...]   # default: default paper survival

Runs each shipped config twice in one process on 2 threads, with early exit and with
``early_exit = false`` (no Fig. 3 walkers), and prints JSON: the sweep phase's seconds and
walkers per second of each, the fraction of walkers with the same outcome and the same
`recovered`, and how many walkers were retired early.
"""

from __future__ import annotations

import json
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main() -> int:
    from kernels.taichi_backend import TaichiBackend
    from pipeline.config import load_config
    from pipeline.run import run_sweep
    from pipeline.store import read_dataset

    backend = TaichiBackend("cpu", threads=2)
    out = {}
    for name in sys.argv[1:] or ["default", "paper", "survival"]:
        cfg = load_config(ROOT / "configs" / f"{name}.toml")
        r: dict = {}
        with tempfile.TemporaryDirectory() as tmp:
            for tag, on in (("early_exit", True), ("full", False)):
                c = replace(
                    cfg,
                    settings=replace(cfg.settings, early_exit=on, fig3_traces=False),
                    text=cfg.text + tag,
                )
                st = run_sweep(c, Path(tmp) / tag, backend, quiet=True)
                r[tag] = {"sweep_s": st["sweep_s"], "walkers_per_s": st["walkers"] / st["sweep_s"]}
            a, b = read_dataset(Path(tmp) / "early_exit"), read_dataset(Path(tmp) / "full")
        r["outcome_agreement"] = float((a.outcome.astype(str) == b.outcome.astype(str)).mean())
        r["recovered_agreement"] = float((a.recovered == b.recovered).mean())
        r["walkers"], r["settled"] = len(a), int(a.settled.sum())
        r["speedup"] = r["full"]["sweep_s"] / r["early_exit"]["sweep_s"]
        out[name] = r
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
