"""The unperturbed gait on ground of finite friction (the friction cone, departure D7).

    python scripts/friction_gait.py [--models walking-neural,walking] [--mu 0.3,0.5,...]
                                    [--t-end 30] [--json FILE]

For each reading and friction coefficient mu, two walkers, integrated together in one
kernel call per reading:
- "cold": started from the reading's initial state at t = 0 on ground of coefficient mu
  (the whole walk, gait onset included, on that ground);
- "moved": the reading's steady gait on the unlimited ground (its warm-up, leg A's
  touchdown), put on ground of coefficient mu there: does the limit cycle survive it?
Both are measured from 5 s (cold) or the move (moved) to `--t-end`: outcome, speed, step
period, slip per step (m), stances with slip, rcof_peak (the largest |F_t| / F_n on a foot
with >= 30 % of body weight) and the fraction of that loaded time above 0.8.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--models", default="walking-neural,walking")
    ap.add_argument("--mu", default="0.3,0.5,0.7,0.8,0.9,1.2,2,inf")
    ap.add_argument("--t-end", type=float, default=30.0)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    import numpy as np

    from kernels import batch
    from kernels.layout import N_DISC, D
    from kernels.params import PARAM_INDEX, load_reading
    from kernels.taichi_backend import TaichiBackend
    from pipeline.stages.classify import Thresholds, outcome, summarize
    from pipeline.stages.warmup import run_warmup

    be = TaichiBackend("cpu", threads=2)
    mus = [float(x) for x in args.mu.split(",")]
    dt, out = 5e-4, []
    print("| reading | mu | start | outcome | speed (m/s) | step (s) | slip per step (mm) | "
          "stances with slip | rcof_peak | loaded time > 0.8 |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in args.models.split(","):
        r = load_reading(name)
        n = len(mus)
        s0, d0 = batch.initial(r, n)
        w = run_warmup(r, be, dt, 10.0, 0.5)
        s1, d1, t1 = w.snapshot(np.zeros(n))
        s = np.concatenate([s0, s1])
        d = np.concatenate([d0, d1])
        t0 = np.concatenate([np.zeros(n), t1])
        e = batch.exp_rows(2 * n, t_stat=np.concatenate([np.full(n, 5.0), t1]), friction_check=1.0)
        p = batch.param_rows(r, 2 * n)
        p[:, PARAM_INDEX["mu_g"]] = mus + mus
        steps = int(round(args.t_end / dt))
        # the moved walkers run from their snapshot time for the same span after the move
        sf, df_, _ = be.simulate(r, s[:n], p[:n], e[:n], d[:n], steps, dt)
        sm, dm, _ = be.simulate(r, s[n:], p[n:], e[n:], d[n:], steps - int(round(5.0 / dt)), dt)
        assert df_.shape[1] == N_DISC
        th = Thresholds()
        for label, ss, dd, pp in (("cold", sf, df_, p[:n]), ("moved", sm, dm, p[n:])):
            m = summarize(ss, dd, pp)
            oc = outcome(m, th)
            for k, mu in enumerate(mus):
                steps_n = max(int(m["n_steps"][k]), 1)
                row = {
                    "reading": name,
                    "mu": mu,
                    "start": label,
                    "outcome": str(oc[k]),
                    "speed_mps": float(m["mean_speed_mps"][k]),
                    "step_s": float(m["step_period_s"][k]),
                    "slip_per_step_m": float(dd[k, D["slip_m"]]) / steps_n,
                    "slip_stances": int(dd[k, D["slip_steps"]]),
                    "rcof_peak": float(m["rcof_peak"][k]),
                    "rcof_above_frac": float(m["rcof_above_frac"][k]),
                    "t_fall_s": float(m["t_fall_s"][k]) - (0.0 if label == "cold" else t0[n + k]),
                }
                out.append(row)
                fell = "" if row["outcome"] == "walking" else f" at {row['t_fall_s']:.1f} s"
                print(f"| {name} | {'∞' if math.isinf(mu) else f'{mu:g}'} | {label} | "
                      f"{row['outcome']}{fell} | {row['speed_mps']:.3f} | {row['step_s']:.4f} | "
                      f"{1e3 * row['slip_per_step_m']:.2f} | {row['slip_stances']} | "
                      f"{row['rcof_peak']:.3f} | {row['rcof_above_frac']:.3f} |")  # fmt: skip
    if args.json:
        from pipeline.stages.provenance import script_provenance

        res = {"rows": out, "provenance": script_provenance()}
        args.json.write_text(json.dumps(res, indent=1, allow_nan=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
