"""How far can the posture neurons' numbers move before a neural reading stops walking?

    python scripts/neural_tolerance.py [--model walking-neural] [--horizon 20]
    python scripts/neural_tolerance.py --search      # the sturdier-reading search

The neural-default issue asks for a reading whose gait survives tau'_14 and tau_14 within
+-20 % and the CPG -> posture weights within +-20 %. This script measures that tolerance
with the sweep's own machinery (`pipeline.stages.sweep.run_sweep`, `sampling = "list"`): every walker
starts from the reading's steady gait at one of 4 onset phases, with one number scaled
(``params.*`` / ``weights.*`` axes replace it from the onset on), unpushed, and must walk
`--horizon` s. The numbers, each scaled x 0.6 ... x 1.4 in 0.05 steps:

* ``tau_p_14``: tau'_14 = tau'_16, the plateau (recovery) time constant of the timer neurons;
* ``tau_14``: tau_14 = tau_16, their fast time constant;
* ``drive``: the CPG -> 14/16 drive, ``1->14`` and ``7->16`` together (one factor, both legs);
* ``release``: the CPG -> 13/15 inhibition, ``7->13`` and ``1->15`` together;

and the 16 corners of all four at x 0.8 / x 1.2 at once. A number's tolerance is the widest
run of factors around x 1 at which every phase walks.

``--search`` scores a grid of candidate readings (walking-neural with the timer's tonic input
u0_14, its plateau tau'_14, the drive weight and the posture spring p_b1 changed), each by
the same measure from its own steady gait, and writes the frontier. Writes
reports/neural_tolerance.json (with provenance) and prints a table.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

FACTORS = np.round(np.arange(0.6, 1.4001, 0.05), 2)
PHASES = (0.0, 0.25, 0.5, 0.75)
PAIRS = {"drive": ("1->14", "7->16"), "release": ("7->13", "1->15")}
TARGETS = ("tau_p_14", "tau_14", "drive", "release")
# the search grid around walking-neural (u0_14 -1.16, tau'_14 0.1515, drive 0.5, p_b1 619)
U0_14 = (-1.46, -1.31, -1.16, -1.01)
TAU_P_14 = (0.13, 0.1515, 0.175)
DRIVE = (0.4, 0.5, 0.65)
PB1 = (619.0, 900.0)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(float(v)) if isinstance(v, float) else repr(v)


def write_reading(r, path: Path) -> Path:
    """`r` as a reading TOML (`kernels.params.load_reading(path) == r`)."""
    d = r.to_dict()
    lines = [f"{k} = {_toml_value(d[k])}" for k in ("name", "description", "status")]
    for tab in ("variant", "params", "start"):
        lines += ["", f"[{tab}]", *(f"{k} = {_toml_value(v)}" for k, v in d[tab].items())]
    lines += ["", "[weights]"]
    seed = {(i, j) for i, j, _ in r.weights}
    from kernels.params import SEED_WEIGHTS

    for i, j, _ in SEED_WEIGHTS:  # a seed connection the reading removes
        if (i, j) not in seed:
            lines.append(f'"{i}->{j}" = 0.0')
    lines += [f'"{i}->{j}" = {float(w)!r}' for i, j, w in r.weights]
    path.write_text("\n".join(lines) + "\n")
    return path


def _walkers(r) -> list[dict]:
    """The walker table: (target, factor, phase) rows and the joint +-20 % corners."""
    p = r.params
    w = {f"{i}->{j}": x for i, j, x in r.weights}
    base = {"tau_p_14": p.tau_p_14, "tau_14": p.tau_14}

    def scaled(target: str, f: float) -> dict:
        if target in base:
            return {f"params.{target}": base[target] * f}
        return {f"weights.{c}": w[c] * f for c in PAIRS[target]}

    rows = []
    for target in TARGETS:
        for f in FACTORS:
            rows += [{"onset_phase": ph, **scaled(target, float(f))} for ph in PHASES]
    for corner in itertools.product((0.8, 1.2), repeat=len(TARGETS)):
        vals: dict = {}
        for target, f in zip(TARGETS, corner, strict=True):
            vals |= scaled(target, f)
        rows += [{"onset_phase": ph, **vals} for ph in PHASES]
    return rows


def tolerance(reading_path: Path, backend, horizon: float, out: Path) -> dict:
    """Walk fractions per target and factor, each target's tolerance and the corners'."""
    from kernels.params import load_reading
    from pipeline.stages.config import config_from_dict
    from pipeline.stages.store import read_dataset
    from pipeline.stages.sweep import run_sweep

    r = load_reading(reading_path)
    rows = _walkers(r)
    keys = sorted({k for row in rows for k in row})
    full = [{k: row.get(k, _default(r, k)) for k in keys} for row in rows]
    cfg = config_from_dict(
        {
            "sweep": {"name": "neural-tolerance", "model": str(reading_path), "sampling": "list"},
            "walkers": full,
            "settings": {"horizon_s": horizon, "fig3_traces": False, "output": str(out)},
        }
    )
    run_sweep(cfg, out, backend, quiet=True, overwrite=True)
    df = read_dataset(out).sort_values("walker_id").reset_index(drop=True)
    walked = (df.outcome.astype(str) == "walking").to_numpy()
    n_one = len(TARGETS) * len(FACTORS) * len(PHASES)
    res: dict = {"targets": {}}
    k = 0
    for target in TARGETS:
        frac = []
        for _ in FACTORS:
            frac.append(float(walked[k : k + len(PHASES)].mean()))
            k += len(PHASES)
        ok = np.array(frac) == 1.0
        i1 = int(np.argmin(abs(FACTORS - 1.0)))
        lo = hi = i1
        if ok[i1]:
            while lo > 0 and ok[lo - 1]:
                lo -= 1
            while hi < len(ok) - 1 and ok[hi + 1]:
                hi += 1
            band = [float(FACTORS[lo]), float(FACTORS[hi])]
        else:
            band = None
        res["targets"][target] = {"walk_fraction": frac, "tolerance": band}
    corners = walked[n_one:]
    res["corners_walk_fraction"] = float(corners.mean())
    res["corners_all_walk"] = bool(corners.all())
    res["passes_20pct"] = bool(
        all(
            t["tolerance"] and t["tolerance"][0] <= 0.8 and t["tolerance"][1] >= 1.2
            for t in res["targets"].values()
        )
    )
    return res


def qualify(reading_path: Path, backend, out: Path) -> dict:
    """The issue's other conditions for a candidate: a 60 s alternating walk at a human pace
    with the gate open in late swing; the gate neural (cutting the CPG -> posture
    projections falls within 20 s); the knee at BSP within 0.01 pi of phi_c for phi_c = 0,
    0.02 pi and 0.05 pi (switched after 5 s); and the rescue, forward f50 with phi_m = 0
    over f50 unmodulated (0.5 s push, 2 s window, 8 onset phases, 0-200 N in 5 N steps,
    10 s after onset), f50 from `pipeline.analysis.survival.fit_survival` with phases."""
    from dataclasses import replace

    from kernels.params import PI, load_reading
    from pipeline.analysis.survival import fit_survival
    from pipeline.stages.config import config_from_dict
    from pipeline.stages.report.draw import gate_timing
    from pipeline.stages.store import read_dataset
    from pipeline.stages.sweep import run_sweep
    from pipeline.stages.trace import simulate_one

    r = load_reading(reading_path)
    s, tr = simulate_one(r, backend, t_end=60.0, trace_dt=5e-4)
    q: dict = {
        "outcome_60s": s["outcome"],
        "same_leg_steps": s["n_same_leg_steps"],
        "speed_mps": s["mean_speed_mps"],
        "step_period_s": s["step_period_s"],
    }
    duty, lead = gate_timing(tr, r.variant.gate)
    q["gate_duty"], q["gate_lead_s"] = duty, None if np.isnan(lead) else lead
    cut = replace(r, weights=tuple(w for w in r.weights if not (w[0] <= 12 < w[1])))
    q["ablation_outcome"] = simulate_one(cut, backend, t_end=20.0)[0]["outcome"]
    knee = {}
    for pc in (0.0, 0.02, 0.05):
        v = {"push_duration_s": 0.5, "phi_m": pc * PI, "window_s": 100.0}
        sk, _ = simulate_one(r, backend, t_end=25.0, onset_s=5.0, values=v)
        knee[str(pc)] = (sk["outcome"], sk["knee_angle_at_bsp_over_pi"])
    q["knee_at_bsp_over_pi"] = knee
    q["knee_follows"] = all(
        o == "walking" and abs(k - float(pc)) < 0.01 for pc, (o, k) in knee.items()
    )
    cfg = config_from_dict(
        {
            "sweep": {"name": "neural-rescue", "model": str(reading_path)},
            "axes": {
                "force_N": {"start": 0.0, "stop": 200.0, "step": 5.0},
                "onset_phase": {"count": 8},
                "phi_m_over_pi": [0.05, 0.0],
            },
            "settings": {"horizon_s": 10.0, "fig3_traces": False, "output": str(out)},
        }
    )
    run_sweep(cfg, out, backend, quiet=True, overwrite=True)
    df = read_dataset(out)
    f50 = {}
    for pm, g in df.groupby("phi_m_over_pi"):
        fit = fit_survival(
            g.force_N.to_numpy(),
            (g.outcome.astype(str) == "walking").to_numpy(),
            phases=g.onset_phase.to_numpy(),
        )
        f50[f"{pm:g}"] = [fit.f50_N, fit.f50_ci_low_N, fit.f50_ci_high_N]
    q["f50_N"] = f50
    q["rescue"] = f50["0"][0] / f50["0.05"][0]
    q["qualifies"] = bool(
        q["outcome_60s"] == "walking"
        and q["same_leg_steps"] == 0
        and q["ablation_outcome"].startswith("fell")
        and q["knee_follows"]
        and q["rescue"] >= 4.0
    )
    return q


def margin(res: dict) -> float:
    """The smallest relative change, over the four numbers, that stops the gait: the
    tolerance band's nearer edge (0.4 where every factor tried walks)."""
    out = 0.4
    for t in res["targets"].values():
        if not t["tolerance"]:
            return 0.0
        lo, hi = t["tolerance"]
        out = min(out, 1.0 - lo if lo > FACTORS[0] else 0.4, hi - 1.0 if hi < FACTORS[-1] else 0.4)
    return round(out, 2)


def frontier(rows: list[dict]) -> list[dict]:
    """The Pareto front of (tolerance margin, rescue) over the scored readings."""
    pts = []
    for r in rows:
        if "qualify" not in r:
            continue
        name = r.get("model") or ", ".join(
            f"{k} {r[k]}" for k in ("u0_14", "tau_p_14", "drive", "pb1")
        )
        pts.append({"name": name, "tolerance": margin(r), "rescue": r["qualify"]["rescue"]})
    return sorted(
        (
            p
            for p in pts
            if not any(
                q["tolerance"] >= p["tolerance"] and q["rescue"] >= p["rescue"] and q != p
                for q in pts
            )
        ),
        key=lambda p: p["tolerance"],
    )


def _default(r, key: str) -> float:
    if key.startswith("params."):
        return float(getattr(r.params, key[len("params.") :]))
    if key.startswith("weights."):
        return {f"{i}->{j}": x for i, j, x in r.weights}[key[len("weights.") :]]
    return {"onset_phase": 0.0}[key]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="walking-neural")
    ap.add_argument("--horizon", type=float, default=20.0)
    ap.add_argument("--search", action="store_true")
    ap.add_argument("--out", default=str(ROOT / "reports" / "neural_tolerance.json"))
    a = ap.parse_args()

    from kernels.params import load_reading, with_params
    from kernels.taichi_backend import TaichiBackend
    from pipeline.stages.provenance import script_provenance
    from pipeline.stages.warmup import WarmupError

    backend = TaichiBackend("cpu", threads=2)
    t0 = time.perf_counter()
    out: dict = {"provenance": script_provenance(), "horizon_s": a.horizon}
    with tempfile.TemporaryDirectory() as tmp:
        base = load_reading(a.model)
        path = write_reading(base, Path(tmp) / "base.toml")
        out["base"] = {"model": a.model, **tolerance(path, backend, a.horizon, Path(tmp) / "b")}
        out["base"]["qualify"] = qualify(path, backend, Path(tmp) / "q")
        _print(a.model, out["base"])
        if a.search:
            out["search"] = []
            for u0_14, tp, drive, pb1 in itertools.product(U0_14, TAU_P_14, DRIVE, PB1):
                r = with_params(base, u0_14=u0_14, tau_p_14=tp, pb1=pb1)
                wts = tuple(
                    (i, j, drive if f"{i}->{j}" in PAIRS["drive"] else x) for i, j, x in r.weights
                )
                r = type(r)(**{**r.__dict__, "weights": wts, "name": "candidate"})
                p = write_reading(r, Path(tmp) / "cand.toml")
                row: dict = {"u0_14": u0_14, "tau_p_14": tp, "drive": drive, "pb1": pb1}
                try:
                    res = tolerance(p, backend, a.horizon, Path(tmp) / "c")
                except WarmupError as e:  # this candidate's own start does not walk
                    out["search"].append({**row, "warmup_error": str(e)})
                    print(f"{row}: the warm-up does not walk")
                    continue
                res["qualify"] = qualify(p, backend, Path(tmp) / "q")
                row |= res
                out["search"].append(row)
                _print(f"u0_14={u0_14} tau'14={tp} drive={drive} pb1={pb1}", res)
        out["frontier"] = frontier([out["base"], *out["search"]])
        for r in out["frontier"]:
            print(
                f"frontier: tolerance +-{r['tolerance']:.2f}, rescue {r['rescue']:.2f}: {r['name']}"
            )
    out["wall_s"] = time.perf_counter() - t0
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(out, indent=1))
    print(f"wrote {a.out} ({out['wall_s']:.0f} s)")
    return 0


def _print(name: str, res: dict) -> None:
    bands = "  ".join(
        f"{t} {v['tolerance'] if v['tolerance'] else 'none'}" for t, v in res["targets"].items()
    )
    print(
        f"{name}: {bands}  corners {res['corners_walk_fraction']:.2f}  +-20%: {res['passes_20pct']}"
    )
    if "qualify" in res:
        q = res["qualify"]
        print(
            f"    60 s {q['outcome_60s']} same-leg {q['same_leg_steps']} {q['speed_mps']:.3f} m/s "
            f"step {q['step_period_s']:.4f} s duty {q['gate_duty']:.3f} lead {q['gate_lead_s']} "
            f"ablation {q['ablation_outcome']} knee {q['knee_at_bsp_over_pi']} "
            f"f50 {q['f50_N']} rescue {q['rescue']:.2f} -> qualifies {q['qualifies']}"
        )


if __name__ == "__main__":
    raise SystemExit(main())
