"""Where the unlimited ground's friction spike comes from: |F_t| / F_n over one stride.

    python scripts/friction_spike.py [--model walking-neural] [--mu inf] [--plot FILE]

Traces one stride of the reading's steady gait (its warm-up; leg A's touchdown at phase 0)
on ground of friction coefficient `--mu` (inf: the seed's unlimited ground) at every RK4
step, and prints, per foot: when its ratio |F_t| / F_n peaks (s after its own touchdown,
and relative to the other foot's lift-off), the normal load there (share of body weight),
the split of F_t into spring and damper, and the fraction of its loaded contact time (>= 30 %
and >= 5 % of body weight) with a ratio above 0.8 and above 1. `--plot` draws the ratio
and the load over the stride.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

OKABE_ITO = {"blue": "#0072B2", "orange": "#E69F00", "grey": "#999999", "green": "#009E73"}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", default="walking-neural")
    ap.add_argument("--mu", type=float, default=float("inf"))
    ap.add_argument("--plot", type=Path)
    args = ap.parse_args()
    import numpy as np

    from kernels import batch
    from kernels.body import Kin, contact_terms
    from kernels.layout import N_STATE, D, S
    from kernels.params import PARAM_INDEX, ParamView, load_reading
    from kernels.taichi_backend import TaichiBackend
    from pipeline.stages.warmup import run_warmup

    r = load_reading(args.model)
    r = replace(r, params=replace(r.params, mu_g=args.mu))
    be = TaichiBackend("cpu", threads=2)
    dt = 5e-4
    w = run_warmup(r, be, dt, 10.0, 0.5)
    s, d, t0 = w.snapshot(np.zeros(1))
    e = batch.exp_rows(1, t_stat=t0)
    p = batch.param_rows(r, 1)
    n = int(round(w.stride_s / dt)) + 2
    _, _, tr = be.simulate(r, s, p, e, d, n, dt, trace_every=1, n_trace=1)
    tr = tr[0]
    rows, after = tr[:-1], tr[1:]  # a step's start state; the contacts its events set
    pv = ParamView(p[0])
    bw = pv.grav * (pv.m1 + pv.m2 + pv.m3 + pv.m4 + pv.m5)
    q = [rows[:, S[f"x{i}"]] for i in range(1, 7)]
    qd = [rows[:, S[f"dx{i}"]] for i in range(1, 7)]
    disc = [after[:, N_STATE + k] for k in range(len(D))]
    t = rows[:, N_STATE + D["t"]] - t0
    terms = contact_terms(Kin(q, qd, pv), disc, pv, list(e[0]), r.variant)
    print(f"{args.model}, mu = {args.mu:g}: one stride of {w.stride_s:.4f} s from leg A's "
          f"touchdown (t = 0); body weight {bw:.1f} N; mu_g index {PARAM_INDEX['mu_g']}")  # fmt: skip
    series = {}
    for leg, other, c in (("A", 1, terms[0]), ("B", 0, terms[1])):
        on = c["on"] > 0.5
        fn, ft = np.where(on, c["fn"], 0.0), np.where(on, c["ft"], 0.0)
        vt = ft + pv.kg * np.where(on, c["stretch"], 0.0)  # -b_g v_t: the damper's share
        ratio = np.where(on & (fn > 0), np.abs(ft) / np.where(fn > 0, fn, 1.0), np.nan)
        lift_other = np.flatnonzero(terms[other]["on"][:-1] > terms[other]["on"][1:])
        td = np.flatnonzero(~on[:-1] & on[1:])
        series[leg] = (ratio, fn / bw)
        for load in (0.3, 0.05):
            loaded = on & (fn >= load * bw)
            if not loaded.any():
                continue
            k = int(np.nanargmax(np.where(loaded, ratio, np.nan)))
            td_k = td[td <= k][-1] + 1 if (td <= k).any() else 0
            lo = lift_other[lift_other <= k]
            lo_txt = f"{(k - lo[-1]) * dt * 1e3:+.1f} ms after the other foot's lift-off" if len(
                lo) else "before the other foot lifts off"  # fmt: skip
            above = [np.mean(ratio[loaded] > x) for x in (0.8, 1.0)]
            print(f"  foot {leg}, load >= {load:.0%}: peak {ratio[k]:.2f} at t = {t[k]:.4f} s, "
                  f"{(k - td_k) * dt * 1e3:.1f} ms after its touchdown, {lo_txt}; F_n = "
                  f"{fn[k] / bw:.2f} BW, F_t = {ft[k]:.0f} N (spring {ft[k] - vt[k]:.0f}, damper "
                  f"{vt[k]:.0f}); loaded time above 0.8: {above[0]:.3f}, above 1: {above[1]:.3f}")  # fmt: skip
    if args.plot:
        # deferred: loads matplotlib
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
        for leg, col in (("A", OKABE_ITO["blue"]), ("B", OKABE_ITO["orange"])):
            ratio, load = series[leg]
            a1.plot(t, ratio, color=col, lw=1.2, label=f"foot {leg}")
            a2.plot(t, load, color=col, lw=1.2, label=f"foot {leg}")
        a1.axhline(0.8, color=OKABE_ITO["grey"], ls="--", lw=1, label="μ = 0.8")
        a1.set_yscale("log")
        a1.set_ylabel("|F_t| / F_n")
        a2.axhline(0.3, color=OKABE_ITO["grey"], ls=":", lw=1, label="30 % of body weight")
        a2.set_ylabel("normal load (body weights)")
        a2.set_xlabel("time after leg A's touchdown (s)")
        for a in (a1, a2):
            a.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=10, frameon=False)
            a.tick_params(labelsize=10)
        a1.set_title(f"{args.model}, μ = {args.mu:g}: the friction the ground supplies, one stride",
                     fontsize=11)  # fmt: skip
        fig.tight_layout()
        args.plot.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.plot, dpi=120)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
