"""Which CPG neuron should drive the posture timer? A scan over the wiring of `walking-neural`.

`walking-neural`'s gate is g(g(u13) - g(u14)): neuron 13 is released by the other leg's hip
flexor (the printed 7 -| 13), neuron 14 is an excitable one-shot timer driven by its own
leg's hip flexor (an added 1 -> 14, weight 0.5; leg B mirrored: 7 -> 16). This scan replaces
that one drive by every other CPG neuron of the same leg and of the other leg (1-12, mirrored
for leg B by 1-6 <-> 7-12), with either sign, and scores each wiring (each is a fresh kernel
compile, about 20 s):

* walks 20 s unpushed (alternating), the gate's duty (fraction of the steady stride that
  leg A's gate is open, from the posture neurons' outputs in a trace);
* the knee at BSP with phi_c switched at 5 s to 0 and to 0.08 pi;
* survival over 16 onset phases of a +30 N push unmodulated and a +120 N push with
  phi_m = 0 (0.5 s push, 2 s window), and of a -125 N push unmodulated and with 0.08 pi.

Run: ``.venv/bin/python scripts/posture_wiring.py [--weight 0.5]`` (about 10 minutes);
writes reports/posture_wiring.json and prints a table.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from kernels import batch
from kernels import taichi_backend as tb
from kernels.layout import D
from kernels.params import PI, load_reading
from pipeline.stages.classify import Thresholds, summarize
from pipeline.stages.trace import trace_frame

DT = 5e-4
ONSETS = 10.0 + np.arange(16) / 16 * 0.645  # s, across one stride of the cold start's gait


def mirror(i: int) -> int:
    return i + 6 if i <= 6 else i - 6


def wiring(base: tuple, src: int, w: float) -> tuple:
    """`base` with the 14 (16) drive replaced by src -> 14 and mirror(src) -> 16."""
    keep = [(i, j, x) for i, j, x in base if not (j in (14, 16) and i <= 12)]
    return tuple(keep + [(src, 14, w), (mirror(src), 16, w)])


def score(r, backend) -> dict:
    pn = r.params.phi_normal
    cases = [(0.0, 1e9, pn, 5.0), (0.0, 5.0, 0.0, 7.0), (0.0, 5.0, 0.08 * PI, 7.0)]
    for force, phim in ((30.0, pn), (120.0, 0.0), (-125.0, pn), (-125.0, 0.08 * PI)):
        cases += [(force, t, phim, 5.0) for t in ONSETS]
    c = np.array(cases)
    n = len(c)
    e = batch.exp_rows(
        n,
        force=c[:, 0],
        onset=c[:, 1],
        duration=0.5,
        phi_m=c[:, 2],
        window=np.where(c[:, 0] == 0, 1e9, 2.0),
        t_stat=c[:, 3],
    )
    s, d = batch.initial(r, n)
    s, d, tr = backend.simulate(
        r,
        s,
        batch.param_rows(r, n),
        e,
        d,
        int(20.0 / DT),
        DT,
        h_fall=Thresholds().h_fall_m,
        trace_every=2,
        n_trace=1,
    )
    m = summarize(s, d, r.params)
    alive = ~(np.asarray(m["fallen"]) | np.asarray(m["diverged"]))
    f = trace_frame(tr[0], r)
    late = f[f.t_s > 10.0]
    # Eq. 2's gate g(g(u13) - g(u14)), g the unit step: open while u13 > 0 and u14 <= 0
    gate = ((late.u13 > 0) & (late.u14 <= 0)).mean() if len(late) else float("nan")
    k = 3
    surv = [int(alive[k + 16 * j : k + 16 * (j + 1)].sum()) for j in range(4)]
    return {
        "walks": bool(alive[0] and m["n_same_leg"][0] == 0 and m["n_steps"][0] > 20),
        "speed_mps": float(m["mean_speed_mps"][0]),
        "gate_duty": float(gate),
        "knee_at_0_over_pi": float(m["knee_at_bsp_mean_rad"][1] / PI),
        "knee_at_0.08_over_pi": float(m["knee_at_bsp_mean_rad"][2] / PI),
        "fwd30_unmod_of16": surv[0],
        "fwd120_phim0_of16": surv[1],
        "bwd125_unmod_of16": surv[2],
        "bwd125_phim008_of16": surv[3],
        "fell_at_s": float(d[0, D["t_fall"]]) if not alive[0] else None,
    }


def main() -> None:
    from pipeline.stages.provenance import script_provenance

    ap = argparse.ArgumentParser()
    ap.add_argument("--weight", type=float, default=0.5)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    backend = tb.TaichiBackend(threads=a.threads)
    base = load_reading("walking-neural")
    rows = []
    for src in range(1, 13):
        for sign in (1.0, -1.0):
            r = replace(base, weights=wiring(base.weights, src, sign * a.weight))
            row = {"drive": f"{src}->14", "weight": sign * a.weight, **score(r, backend)}
            rows.append(row)
            print(
                f"{row['drive']:>6} {row['weight']:+.2f}: walks {row['walks']!s:5} "
                f"{row['speed_mps']:.3f} m/s, gate {row['gate_duty']:.2f}, knee "
                f"{row['knee_at_0_over_pi']:.3f}/{row['knee_at_0.08_over_pi']:.3f} pi, fwd "
                f"{row['fwd30_unmod_of16']}/16 -> {row['fwd120_phim0_of16']}/16, bwd "
                f"{row['bwd125_unmod_of16']}/16 -> {row['bwd125_phim008_of16']}/16",
                flush=True,
            )
    out = Path("reports/posture_wiring.json")
    out.write_text(
        json.dumps(
            {
                "weight": a.weight,
                "onsets_s": ONSETS.tolist(),
                "rows": rows,
                "provenance": script_provenance(),
            },
            indent=1,
        )
        + "\n"
    )
    print(f"-> {out}")


if __name__ == "__main__":
    main()
