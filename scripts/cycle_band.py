"""The limit cycle across the neutral band: max |mu| against a constant phi_c, and the
multipliers of the shipped readings against the unit circle.

    python scripts/cycle_band.py [--out reports/cycle]

Writes cycle_band.json (every `flexwalk cycle --json` object, by reading and phi_c),
multipliers.png and band.png. Two protocols across [-0.05pi, 0.12pi]: phi_c held constant
from t = 0 (from rest, docs/findings/limit-cycle.md's band table), and by continuation from
the 0.08pi gait (`flexwalk cycle --continue-from 0.08pi`, steps of 0.0025pi held 2 s each),
which follows the orbit past phi_f, where a start from rest no longer converges. A phi_c
at which a protocol loses the gait is recorded as "no gait", with the reason. About three
minutes on 2 threads.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

PHI_C_OVER_PI = (
    -0.05, 0.0, 0.02, 0.04, 0.05, 0.06, 0.07, 0.08, 0.083, 0.085, 0.086, 0.087, 0.09, 0.095,
    0.0975, 0.1, 0.11, 0.12,
)  # fmt: skip
CONTINUE_FROM_OVER_PI = 0.08
CONVERGENCE = ((5e-4, 3e-2), (2.5e-4, 3e-2), (1e-4, 3e-2), (1e-4, 1e-2), (5e-5, 3e-2))


def main() -> int:
    import matplotlib

    from pipeline.stages.provenance import script_provenance

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from kernels.params import PI, load_reading
    from kernels.taichi_backend import TaichiBackend
    from pipeline.stages.warmup import WarmupError
    from pipeline.tools.cycle import CycleError, limit_cycle

    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(ROOT / "reports" / "cycle"))
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    be = TaichiBackend("cpu", threads=2)
    res: dict = {"readings": {}, "band": {}, "continued": {}, "convergence": []}
    for name in ("walking", "walking-neural"):
        res["readings"][name] = limit_cycle(load_reading(name), be)
    walk = load_reading("walking")
    for dt, h in CONVERGENCE:  # the multipliers against the step and the difference length
        c = limit_cycle(walk, be, dt=dt, h=h)
        res["convergence"].append(
            {
                "dt_s": dt,
                "fd_step": h,
                "period_s": c["period_s"],
                "max_abs_multiplier": c["max_abs_multiplier"],
                "ci95": c["max_abs_multiplier_ci95"],
                "residual": max(c["shooting_residual"]),
            }
        )
    for ph in PHI_C_OVER_PI:
        for key, start in (("band", None), ("continued", CONTINUE_FROM_OVER_PI * PI)):
            if start is not None and ph <= CONTINUE_FROM_OVER_PI:
                continue  # below the start the orbit is found from rest
            try:
                res[key][f"{ph:g}"] = limit_cycle(walk, be, phi_c=ph * PI, continue_from=start)
            except (WarmupError, CycleError) as e:
                res[key][f"{ph:g}"] = {"no_gait": str(e)}
    res["provenance"] = script_provenance()
    (out / "cycle_band.json").write_text(json.dumps(res, indent=1))

    fig, axes = plt.subplots(1, 2, figsize=(9, 4.4))
    t = np.linspace(0, 2 * np.pi, 400)
    for ax, (name, c) in zip(axes, res["readings"].items(), strict=True):
        mu = np.array(c["floquet_multipliers"])
        ax.plot(np.cos(t), np.sin(t), "k-", lw=0.8)
        ax.plot(mu[:, 0], mu[:, 1], "o", ms=4)
        lo, hi = c["max_abs_multiplier_ci95"]
        ax.set_title(
            f"{name}: max |μ| {c['max_abs_multiplier']:.2f} [{lo:.2f}, {hi:.2f}]", fontsize=9
        )
        ax.set_aspect("equal")
        ax.set_xlabel("Re μ")
        ax.set_ylabel("Im μ")
    fig.tight_layout()
    fig.savefig(out / "multipliers.png", dpi=120)

    fig, ax = plt.subplots(figsize=(6.4, 4))
    for key, label, fmt, dx in (
        ("band", "from rest", "o-", 0.0),
        ("continued", "continued from 0.08π", "s--", 0.0006),
    ):
        ok = [(float(k), v) for k, v in res[key].items() if "max_abs_multiplier" in v]
        if not ok:
            continue
        xs = np.array([k for k, _ in ok]) + dx
        ys = np.array([v["max_abs_multiplier"] for _, v in ok])
        ci = np.array([v["max_abs_multiplier_ci95"] for _, v in ok])
        ax.errorbar(xs, ys, yerr=[ys - ci[:, 0], ci[:, 1] - ys], fmt=fmt, capsize=3, label=label)
        for k, v in res[key].items():
            if "no_gait" in v:
                ax.plot(float(k) + dx, 1.05, "x", color="C3" if key == "band" else "C1")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xlabel("constant φ_c (π rad)")
    ax.set_ylabel("max |μ| (95% bootstrap interval)")
    ax.legend(fontsize=8, loc="lower left")
    ax.set_title("walking: the gait's stability across φ_c (x at 1.05: no gait)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "band.png", dpi=120)
    print(
        json.dumps(
            {
                k: (v.get("max_abs_multiplier"), v.get("period_s"))
                if "no_gait" not in v
                else "no gait"
                for k, v in {
                    **res["band"],
                    **{f"{k} (continued)": v for k, v in res["continued"].items()},
                }.items()
            }
        )
    )
    print(json.dumps(res["convergence"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
