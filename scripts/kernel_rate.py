"""Kernel walker-steps per second of one checkout, for same-session A/B runs.

    git worktree add /tmp/old COMMIT
    for i in 1 2 3; do python scripts/kernel_rate.py /tmp/old 1; python scripts/kernel_rate.py . 1; done

N = 2048 distinct steady-gait walkers (64 onset phases) of `walking`, 2,000 RK4 steps of
5e-4 s, best of 3 after a warm-up call; prints the rate. Run each in its own process. A
third argument MU puts every walker on ground of that friction coefficient (the cone's cost:
`python scripts/kernel_rate.py . 1 0.8`).
"""

from __future__ import annotations

import sys
import time

import numpy as np


def main() -> None:
    sys.path.insert(0, sys.argv[1] if len(sys.argv) > 1 else ".")
    threads = int(sys.argv[2]) if len(sys.argv) > 2 else 1
    from kernels import batch
    from kernels.params import load_reading
    from kernels.taichi_backend import TaichiBackend
    from pipeline.stages.warmup import run_warmup

    be = TaichiBackend("cpu", threads=threads)
    r = load_reading("walking")
    w = run_warmup(r, be, 5e-4, 6.0, 0.5)
    n = 2048
    s, d, _ = w.snapshot((np.arange(n) % 64) / 64)
    p, e = batch.param_rows(r, n), batch.exp_rows(n)
    if len(sys.argv) > 3:  # a finite ground: the friction cone compiled in (docs/MODEL.md D7)
        from kernels.params import PARAM_INDEX

        p[:, PARAM_INDEX["mu_g"]] = float(sys.argv[3])
    be.simulate(r, s, p, e, d, 10, 5e-4)
    best = []
    for _ in range(3):
        t0 = time.perf_counter()
        be.simulate(r, s, p, e, d, 2000, 5e-4)
        best.append(time.perf_counter() - t0)
    print(f"{n * 2000 / min(best):.3e}")


if __name__ == "__main__":
    main()
