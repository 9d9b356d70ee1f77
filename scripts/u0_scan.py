"""Why the printed tonic input u0 = 0.3 does not walk (docs/MODEL.md, D5).

    python scripts/u0_scan.py

For u0 from 0.29 to 0.86 on the `walking` reading: the single BVP neuron's oscillation
threshold (where the equilibrium's trace (1 - u*^2)/tau - b/tau' changes sign), the CPG's
own period with the body clamped standing (`reference.cpg_alone`), the walker's outcome
over 20 s, and, over its first 4 s, the thigh angle x3 (rad) at each onset of leg A's hip
flexor burst (u1 > 0) and the step lengths (m): whether the CPG's bursts wait for the body
(entrained by the thigh feedback of (A1)) or run on their own clock. Prints JSON.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def threshold(tau: float, tau_p: float, a: float, b: float) -> float:
    """The tonic input (1) above which a single BVP neuron oscillates (a Hopf point)."""
    u_star = -np.sqrt(1.0 - b * tau / tau_p)  # trace zero: (1 - u^2)/tau = b/tau'
    return float(u_star**3 / 3.0 - u_star + (u_star + a) / b)


def main() -> int:
    from kernels import batch
    from kernels.params import load_reading, with_params
    from kernels.reference import burst_onsets, cpg_alone
    from kernels.taichi_backend import TaichiBackend
    from pipeline.stages.trace import simulate_one, trace_frame

    backend = TaichiBackend("cpu", threads=2)
    r = load_reading("walking")
    p = r.params
    out = {"single_neuron_threshold_u0": threshold(p.tau, p.tau_p, p.a, p.b_bvp), "scan": []}
    for u0 in (0.29, 0.3, 0.4, 0.5, 0.6, 0.86):
        rr = with_params(r, u0=u0)
        ts, u = cpg_alone(rr, 12.0, 5e-4, every=4)
        on = burst_onsets(ts, u[:, 0], 4.0)
        s, _ = simulate_one(rr, backend, t_end=20.0)
        s0, d0 = batch.initial(rr, 1)
        _, _, tr = backend.simulate(
            rr,
            s0,
            batch.param_rows(rr, 1),
            batch.exp_rows(1),
            d0,
            8000,
            5e-4,
            trace_every=2,
            n_trace=1,
        )
        f = trace_frame(tr[0], rr)
        t = f.t_s.to_numpy()
        x3_on = np.interp(burst_onsets(t, f.u1.to_numpy(), 0.0), t, f.x3.to_numpy())
        tds = sorted(set(f.t_td_a[f.t_td_a > 0]) | set(f.t_td_b[f.t_td_b > 0]))
        steps = np.diff(np.interp(tds, t, f.x1.to_numpy()))
        out["scan"].append(
            {
                "u0": u0,
                "cpg_alone_period_s": float(np.diff(on).mean()),
                "walker": s["outcome"],
                "t_fall_s": s["t_fall_s"],
                "thigh_a_at_flexor_onsets_rad": [round(float(x), 3) for x in x3_on],
                "step_lengths_m": [round(float(x), 3) for x in steps],
            }
        )
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
