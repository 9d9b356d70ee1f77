"""The seed's Fig. 1b, measured: how the knee angle at BSP shapes the deceleration in stance.

The seed argues that a flexed knee at BSP shortens the natural deceleration after
touchdown and an extended knee lengthens it. This script measures, per step (touchdown to
the next touchdown), on `walking` (or --model):

* ``v_td``: the hip speed at touchdown (m/s);
* ``decel_mps``: how much the hip slows from touchdown to its minimum in the first half of
  the step (m/s), and ``t_decel_s``: when that minimum falls (s after touchdown);
* ``decel_impulse_mps``: the speed lost while decelerating, summed over the first half of
  the step (the integral of the negative part of the hip's acceleration, m/s);
* ``v_step``: the step's mean hip speed (m/s), and the knee at BSP (pi rad).

Cases: the unpushed gait with phi_c switched at 5 s to 0, 0.05 pi or 0.08 pi (steps of
10-20 s); and a +80 N, 0.5 s push at 8 onset phases across a stride, unmodulated against
phi_m = 0 (a 2 s window), per step after the onset. Writes reports/fig1b.json.

Run: ``.venv/bin/python scripts/fig1b.py [--model M] [--threads N]`` (about a minute).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from kernels import batch
from kernels import taichi_backend as tb
from kernels.layout import D
from kernels.params import PI, load_reading
from pipeline.stages.trace import trace_frame
from pipeline.stages.warmup import run_warmup

DT = 5e-4


def steps(tr, t_from: float, t_to: float) -> list[dict]:
    """Per-step measures of one walker's trace between `t_from` and `t_to` (s)."""
    t, vx = tr.t_s.to_numpy(), tr.dx1.to_numpy()
    tds = []
    for leg in "ab":
        td = tr[f"t_td_{leg}"].to_numpy()
        new = np.flatnonzero(np.diff(td) != 0) + 1
        tds += [(td[i], leg) for i in new if np.isfinite(td[i]) and td[i] > 0]
    tds.sort()
    out = []
    acc = np.gradient(vx, t)
    for (t0, leg), (t1, _) in zip(tds, tds[1:], strict=False):
        if not (t_from <= t0 and t1 <= t_to):
            continue
        i0, i1 = np.searchsorted(t, [t0, t1])
        ih = i0 + (i1 - i0) // 2
        seg = slice(i0, ih + 1)
        k = i0 + int(np.argmin(vx[seg]))
        knee = tr[f"knee_{leg}_rad"].to_numpy()[i0]
        out.append(
            {
                "t_td_s": float(t0),
                "leg": leg,
                "v_td": float(vx[i0]),
                "decel_mps": float(vx[i0] - vx[k]),
                "t_decel_s": float(t[k] - t0),
                "decel_impulse_mps": float(-np.sum(np.minimum(acc[seg], 0.0)) * DT),
                "v_step": float(np.mean(vx[i0:i1])),
                "knee_bsp_over_pi": float(knee / PI),
            }
        )
    return out


def mean_sd(rows: list[dict], key: str) -> list[float]:
    x = np.array([r[key] for r in rows])
    return [float(x.mean()), float(x.std())] if len(x) else [float("nan")] * 2


KEYS = ("v_td", "decel_mps", "t_decel_s", "decel_impulse_mps", "v_step", "knee_bsp_over_pi")


def main() -> None:
    from pipeline.stages.provenance import script_provenance

    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default="walking")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", default="reports/fig1b.json")
    a = ap.parse_args()
    backend = tb.TaichiBackend(threads=a.threads)
    r = load_reading(a.model)
    res: dict = {"model": a.model, "dt_s": DT, "unpushed": {}, "pushed": {}}

    # unpushed: phi_c switched at 5 s and held
    phis = (0.0, 0.05, 0.08)
    n = len(phis)
    s, d = batch.initial(r, n)
    e = batch.exp_rows(n, onset=5.0, window=1e9, phi_m=np.array(phis) * PI, t_stat=5.0)
    _, _, trace = tb.simulate(
        r, s, batch.param_rows(r, n), e, d, int(20.0 / DT), DT, trace_every=1, n_trace=n
    )
    for j, phi in enumerate(phis):
        rows = steps(trace_frame(trace[j], r), 10.0, 20.0)
        res["unpushed"][f"{phi:g}pi"] = {k: mean_sd(rows, k) for k in KEYS} | {"n": len(rows)}

    # pushed: +80 N at 8 phases across a stride, unmodulated vs phi_m = 0
    warm = run_warmup(r, backend, DT, 10.0, 0.5)  # cold start, so its times are ours
    onsets = warm.t_touchdown + np.arange(8) / 8 * warm.stride_s
    for phim in (0.05, 0.0):
        m = len(onsets)
        s, d = batch.initial(r, m)
        e = batch.exp_rows(
            m, force=80.0, onset=onsets, duration=0.5, phi_m=phim * PI, window=2.0, t_stat=5.0
        )
        _, dd, trace = tb.simulate(
            r, s, batch.param_rows(r, m), e, d, int(16.0 / DT), DT, trace_every=1, n_trace=m
        )
        per_step: dict[int, list] = {}
        v06 = []
        for j in range(m):
            tr = trace_frame(trace[j], r)
            t = tr.t_s.to_numpy()
            i = np.searchsorted(t, onsets[j] + 0.6)
            if i < len(t):
                v06.append(float(tr.dx1.to_numpy()[i]))
            for k, row in enumerate(steps(tr, onsets[j], onsets[j] + 2.6)):
                per_step.setdefault(k, []).append(row)
        res["pushed"][f"{phim:g}pi"] = {
            "fell": int(np.sum(dd[:, D["fallen"]] > 0.5)),
            "hip_speed_0.6s_after_onset": mean_sd([{"v": v} for v in v06], "v"),
            "steps_after_onset": [
                {k: mean_sd(rows, k) for k in KEYS} | {"n": len(rows)}
                for _, rows in sorted(per_step.items())
            ],
        }
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    res["provenance"] = script_provenance()
    Path(a.out).write_text(json.dumps(res, indent=1) + "\n")
    show(res)


def show(res: dict) -> None:
    print(f"{res['model']}: unpushed, phi_c held (mean over steps of 10-20 s)")
    print("phi_c   v_td   decel  t_decel  impulse  v_step  knee@BSP")
    for k, v in res["unpushed"].items():
        print(f"{k:7s} " + "  ".join(f"{v[key][0]:.4f}" for key in KEYS))
    for k, v in res["pushed"].items():
        print(
            f"+80 N, phi_m {k}: fell {v['fell']}/8, hip 0.6 s after onset "
            f"{v['hip_speed_0.6s_after_onset'][0]:.3f} m/s"
        )
        for i, st in enumerate(v["steps_after_onset"][:6]):
            print(f"  step {i} (n={st['n']}) " + "  ".join(f"{st[key][0]:.4f}" for key in KEYS))


if __name__ == "__main__":
    main()
