"""Two readings side by side on the paper's conditions: gait, gate, knee at BSP, f50s.

    .venv/bin/python scripts/readings_side_by_side.py MODEL=RESULTS_DIR [MODEL=RESULTS_DIR ...]

Each RESULTS_DIR is `configs/survival.toml` run on that reading (48 evenly spaced onset
phases, 2 N steps, 0.5 s pushes, 2 s window), e.g.
``flexwalk sweep configs/survival.toml --model walking --out results/survival-walking``.
Per reading it prints, as Markdown:

* the gait of a 60 s unpushed walk (`pipeline.stages.trace.simulate_one`): speed, step period,
  knee at BSP, same-leg steps;
* the gate duty: the fraction of the steady stride (t > 20 s) that leg A's knee spring is
  switched on, by the gate the reading uses (the seed's g(g(u13) - g(u14)) for a neural
  gate, the kinematic latch otherwise), and how long before touchdown it opens;
* f50 of the seed's four conditions (`pipeline.analysis.thresholds.PAPER`) with the 95 %
  interval that resamples the onset phase (docs/STATISTICS.md), and the rescue ratios;
* its departures from the seed as printed (`literal`): every variant switch and parameter
  that differs, and the connections it adds, removes or reweights.
"""

from __future__ import annotations

import sys
from dataclasses import fields
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from kernels.params import PI, load_reading  # noqa: E402


def gait(model: str, backend) -> dict:
    """Gait and gate of a 60 s unpushed walk from the reading's start."""
    from pipeline.stages.report.draw import gate_timing
    from pipeline.stages.trace import simulate_one

    r = load_reading(model)
    s, tr = simulate_one(r, backend, t_end=60.0, trace_dt=5e-4)
    duty, lead = gate_timing(tr, r.variant.gate)
    return {
        "gate": r.variant.gate,
        "speed": s["mean_speed_mps"],
        "step": s["step_period_s"],
        "knee": s["knee_angle_at_bsp_over_pi"],
        "same_leg": s["n_same_leg_steps"],
        "duty": duty,
        "lead": lead,
    }


def f50s(results: Path) -> dict:
    """f50 [phase 95 %] per paper condition, from a survival-config dataset."""
    from pipeline.analysis.thresholds import PAPER, thresholds_table
    from pipeline.stages import store

    df = store.read_dataset(results)
    df["outcome"] = df.outcome.astype(str)
    th = thresholds_table(df, ["phi_m_rad"])
    out = {}
    for c in PAPER:
        r = th[(th.direction == c.direction) & np.isclose(th.phi_m_rad, c.phi_m_over_pi * PI)]
        if not r.empty:
            r = r.iloc[0]
            out[c.label] = (r.f50_N, r.f50_ci_low_N, r.f50_ci_high_N, int(r.n_crossings))
    return out


def departures(model: str) -> list[str]:
    """What the reading changes from the seed as printed (the `literal` reading)."""
    r, seed = load_reading(model), load_reading("literal")
    out = [
        f"variant.{f.name} = {getattr(r.variant, f.name)!r} (seed: {getattr(seed.variant, f.name)!r})"
        for f in fields(r.variant)
        if getattr(r.variant, f.name) != getattr(seed.variant, f.name)
    ]
    out += [
        f"{f.name} {getattr(seed.params, f.name):.4g} → {getattr(r.params, f.name):.4g}"
        for f in fields(r.params)
        if getattr(r.params, f.name) != getattr(seed.params, f.name)
    ]
    w, w0 = {(i, j): x for i, j, x in r.weights}, {(i, j): x for i, j, x in seed.weights}
    out += [f"{i}->{j} added ({w[i, j]:g})" for i, j in sorted(set(w) - set(w0))]
    out += [f"{i}->{j} removed" for i, j in sorted(set(w0) - set(w))]
    out += [
        f"{i}->{j} {w0[i, j]:g} → {w[i, j]:g}"
        for i, j in sorted(set(w) & set(w0))
        if w[i, j] != w0[i, j]
    ]
    return out


def main(argv: list[str] | None = None) -> int:
    from kernels.taichi_backend import TaichiBackend
    from pipeline.analysis.thresholds import PAPER

    pairs = [a.split("=", 1) for a in (argv if argv is not None else sys.argv[1:])]
    if not pairs or any(len(p) != 2 for p in pairs):
        print(__doc__)
        return 2
    backend = TaichiBackend("cpu", threads=2)
    models = [m for m, _ in pairs]
    g = {m: gait(m, backend) for m in models}
    f = {m: f50s(Path(d)) for m, d in pairs}
    print("| | " + " | ".join(f"`{m}`" for m in models) + " |")
    print("|---|" + "---|" * len(models))
    rows = [
        ("posture gate", lambda m: f"`{g[m]['gate']}`"),
        ("gait (60 s)", lambda m: f"{g[m]['speed']:.3f} m/s, step {g[m]['step']:.4f} s"),
        ("same-leg steps", lambda m: str(g[m]["same_leg"])),
        ("knee at BSP (φ_c = 0.05π)", lambda m: f"{g[m]['knee']:.4f}π"),
        (
            "gate duty (leg A), opens before TD",
            lambda m: f"{100 * g[m]['duty']:.1f} % of the stride, {1e3 * g[m]['lead']:.0f} ms",
        ),
    ]
    for c in PAPER:

        def cell(m, c=c):
            if c.label not in f[m]:
                return "–"
            v, lo, hi, n = f[m][c.label]
            note = f", crosses 0.5 {n}×" if n > 1 else ""
            return f"{v:.1f} N [{lo:.1f}, {hi:.1f}]{note}"

        rows.append((f"f50, {c.label}", cell))

    def ratio(m, num, den):
        a, b = f[m].get(num), f[m].get(den)
        return f"{a[0] / b[0]:.2f}×" if a and b else "–"

    labels = [c.label for c in PAPER]
    rows.append(
        ("forward rescue (φ_m = 0 / unmodulated)", lambda m: ratio(m, labels[1], labels[0]))
    )
    rows.append(("backward rescue (0.08π / unmodulated)", lambda m: ratio(m, labels[3], labels[2])))
    for name, fn in rows:
        print(f"| {name} | " + " | ".join(fn(m) for m in models) + " |")
    for m in models:
        print(f"\nDepartures of `{m}` from the seed as printed (`literal`):\n")
        print("\n".join(f"- {d}" for d in departures(m)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
