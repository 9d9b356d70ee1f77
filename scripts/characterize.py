"""Measure the numbers quoted in docs/MODEL.md and docs/findings/mechanism.md; writes reports/characterize.json.

Run: ``.venv/bin/python scripts/characterize.py [--threads N]``. About two minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from kernels import batch, reference
from kernels import equations as eq
from kernels import taichi_backend as tb
from kernels.params import PI, Params, Variant, load_reading, with_params
from pipeline.stages.classify import Thresholds, outcome, summarize
from pipeline.tools.calibrate import closeness

D = eq.D


def run(r, n_steps, dt, exp=None, params=None, n=1, h_fall=0.5):
    s, d = batch.initial(r, n)
    p = batch.param_rows(r, n) if params is None else params
    e = batch.exp_rows(n) if exp is None else exp
    return tb.simulate(r, s, p, e, d, n_steps, dt, h_fall=h_fall)


def stable_dt(r, dts, t_end=6.0):
    """Per dt: diverged?, and the hip-x difference after `t_end` to the smallest dt."""
    res = {}
    ref = None
    for dt in sorted(dts):
        s, d, _ = run(r, int(round(t_end / dt)), dt, exp=batch.exp_rows(1, t_stat=2.0))
        div = bool(d[0, D["diverged"]]) or not np.isfinite(s).all()
        if ref is None:
            ref = s[0, 0]
        res[f"{dt:g}"] = {
            "diverged": div,
            "fallen": bool(d[0, D["fallen"]]),
            "t_fall_s": float(d[0, D["t_fall"]]),
            "hip_x_diff_m": float(abs(s[0, 0] - ref)) if not div else None,
        }
    return res


def ablations(walk, seed: Params, t_end=20.0, dt=5e-4):
    """Revert one departure at a time to the printed value: does it still walk?"""
    cases = {
        "none (walking reading)": walk,
        "D1 neural time constants as printed": with_params(
            walk,
            tau=seed.tau,
            tau_p=seed.tau_p,
            tau_14=seed.tau_14,
            tau_p_14=seed.tau_p_14,
            posture_time_scale=1.0,
        ),
        "D1 only tau' as printed (10/3)": with_params(walk, tau_p=seed.tau_p),
        "D2 literal gate g(g(u13)-g(u14))": replace(
            walk, variant=replace(walk.variant, gate="literal")
        ),
        "D2 swapped gate (15/16 gate leg A)": replace(
            walk, variant=replace(walk.variant, gate="swap")
        ),
        "D2 contact gate": replace(walk, variant=replace(walk.variant, gate="contact")),
        "D2 neural gate (hip flexor offset)": replace(
            walk, variant=replace(walk.variant, gate="flexor_offset")
        ),
        "D3 no knee-flexion stop": with_params(walk, k_kf=0.0, b_kf=0.0),
        "D4 joint gains as printed": with_params(
            walk, p1=seed.p1, p2=seed.p2, p3=seed.p3, p4=seed.p4
        ),
        "D4 hip limit as printed": with_params(walk, pe=seed.pe, pv=seed.pv, x0=seed.x0),
        "D4 joint viscosity b as printed": with_params(walk, b=seed.b),
        "D5 u0 as printed (0.3)": with_params(walk, u0=seed.u0),
        "D5 feedback gain 1": with_params(walk, fb_gain=1.0),
        "D5 posture spring as printed (400, 40)": with_params(walk, pb1=seed.pb1, pb2=seed.pb2),
        "D6 standing start (Appendix B.3)": replace(
            walk, start=replace(load_reading("literal").start)
        ),
        "inertia m l^2/12 (rod)": replace(walk, variant=replace(walk.variant, inertia="rod")),
    }
    out = {}
    for name, r in cases.items():
        s, d, _ = run(r, int(t_end / dt), dt, exp=batch.exp_rows(1, t_stat=5.0))
        m = summarize(s, d, r.params)
        out[name] = {
            "outcome": str(outcome(m, Thresholds())[0]),
            "t_fall_s": float(m["t_fall_s"][0]) if np.isfinite(m["t_fall_s"][0]) else None,
            "speed_mps": float(m["mean_speed_mps"][0]),
            "step_period_s": float(m["step_period_s"][0]),
            "same_leg_steps": int(m["n_same_leg"][0]),
        }
    return out


def phi_band(walk, t_end=30.0, dt=5e-4):
    """Hold phi_c constant at several values: walking band and knee angle at BSP."""
    phis = np.round(np.arange(0.0, 0.1301, 0.01), 3)
    n = len(phis)
    p = batch.param_rows(walk, n)
    p[:, list(Params.__dataclass_fields__).index("phi_normal")] = phis * PI
    e = batch.exp_rows(n, t_stat=10.0)
    s, d, _ = run(walk, int(t_end / dt), dt, exp=e, params=p, n=n)
    m = summarize(s, d, walk.params)
    outs = outcome(m, Thresholds())
    return {
        f"{ph:.2f}pi": {
            "outcome": str(o),
            "knee_at_bsp_over_pi": float(k / PI) if np.isfinite(k) else None,
            "speed_mps": float(v),
            "step_period_s": float(sp),
        }
        for ph, o, k, v, sp in zip(
            phis,
            outs,
            m["knee_at_bsp_mean_rad"],
            m["mean_speed_mps"],
            m["step_period_s"],
            strict=True,
        )
    }


def main() -> None:
    from pipeline.stages.provenance import script_provenance

    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", default="reports/characterize.json")
    args = ap.parse_args()
    tb.init(threads=args.threads)
    t0 = time.time()
    walk, lit, seed = load_reading("walking"), load_reading("literal"), Params()
    res: dict = {}
    s, d, _ = run(lit, int(20 / 5e-4), 5e-4)
    res["literal_t_fall_s"] = float(d[0, D["t_fall"]])
    res["literal_rod_t_fall_s"] = float(
        run(replace(lit, variant=Variant(inertia="rod")), int(20 / 5e-4), 5e-4)[1][0, D["t_fall"]]
    )
    dts = [1e-4, 2.5e-4, 5e-4, 7.5e-4, 1e-3, 1.25e-3, 1.5e-3, 2e-3]
    res["dt_walking_seed_inertia"] = stable_dt(walk, dts)
    res["dt_walking_rod_inertia"] = stable_dt(
        replace(walk, variant=replace(walk.variant, inertia="rod")), dts
    )
    res["dt_literal_seed_inertia"] = stable_dt(lit, dts, t_end=3.0)
    res["dt_literal_rod_inertia"] = stable_dt(
        replace(lit, variant=Variant(inertia="rod")), dts, t_end=3.0
    )
    for name, r, t_end, dt in (("literal", lit, 60.0, 5e-4), ("walking", walk, 8.0, 1e-4)):
        ts, u = reference.cpg_alone(r, t_end, dt)
        on1 = reference.burst_onsets(ts, u[:, 0], t_end / 3)
        on14 = reference.burst_onsets(ts, u[:, 13], t_end / 3)
        res[f"cpg_alone_{name}"] = {
            "period_s": float(np.median(np.diff(on1))),
            "bursts_neuron1": len(on1),
            "bursts_neuron14": len(on14),
        }
    res["ablations"] = ablations(walk, seed)
    res["phi_c_band"] = phi_band(walk)
    names = [n for n in Params.__dataclass_fields__ if getattr(seed, n) > 0]
    vals = np.array([[getattr(walk.params, n) for n in names]])
    res["closeness_to_seed"] = float(closeness(vals, tuple(names))[0])
    res["wall_s"] = time.time() - t0
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    res["provenance"] = script_provenance()
    Path(args.out).write_text(json.dumps(res, indent=1))
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
