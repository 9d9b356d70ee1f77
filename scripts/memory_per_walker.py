"""Memory per walker of one kernel call at 10^6 walkers (issue: per-reading inputs once).

    python scripts/memory_per_walker.py [N]   # default 1,000,000

Builds N unpushed walkers of `walking` (states, discrete states, parameter and experiment
rows, as `pipeline.scenario` lays them out), then runs one Taichi kernel call of 1 step on
1 thread, and prints JSON: the bytes per walker of the caller's input arrays, and the peak
memory the call allocates per walker on top of them (its own copies: the packed state, the
inputs it passes to the kernel, the results; NumPy's allocations as `tracemalloc` counts
them: the Taichi CPU kernel reads and writes those arrays in place).
"""

from __future__ import annotations

import json
import sys
import tracemalloc
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main() -> int:

    from kernels import batch
    from kernels.params import load_reading
    from kernels.taichi_backend import TaichiBackend

    n = int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000
    b = TaichiBackend("cpu", threads=1)
    r = load_reading("walking")
    s, d = batch.initial(r, 8)
    b.simulate(r, s, batch.param_rows(r, 8), batch.exp_rows(8), d, 1, 5e-4)  # compile
    s, d = batch.initial(r, n)
    p, e = batch.param_rows(r, n), batch.exp_rows(n)
    inputs = s.nbytes + d.nbytes + p.nbytes + e.nbytes
    tracemalloc.start()
    b.simulate(r, s, p, e, d, 1, 5e-4)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    from pipeline.stages.provenance import script_provenance

    out = {
        "provenance": script_provenance(),
        "walkers": n,
        "input_bytes_per_walker": inputs / n,
        "experiment_columns": int(e.shape[1]),
        "call_peak_bytes_per_walker": peak / n,
    }
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
