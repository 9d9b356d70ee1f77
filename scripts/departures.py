"""Move a reading's departures back toward the printed seed while walking and the mechanism
hold, and tabulate the closeness after each step (the neural posture issue, "Departures").

A departure is a parameter whose value differs from Appendix B's (`kernels.params.Params`
defaults; parameters the seed prints as 0 or does not have, such as the knee-flexion stop,
are not counted). First, each departure is tested for an effect: the parameter is scaled by
1.1 and the body's state after 6 s compared bit for bit with the unchanged reading's. A
parameter without effect is flagged and left out of the closeness (`effective closeness`).

Then, one departure at a time (largest closeness term first, --passes passes), the value is
moved toward the printed one in log space by the largest of 100 %, 50 %, 25 %, 10 % of the
remaining distance that still holds, all tried in one batch:

* **walks:** 20 s unpushed, no fall, strictly alternating, steps 0.25-0.6 s, step CV < 2 %;
* **the knee follows phi_c:** phi_c switched at 5 s to 0, 0.05 pi, 0.08 pi and held: the
  knee at BSP within 0.015 pi of each;
* **the forward rescue:** a +60 N, 0.5 s push at 4 onsets 10-10.5 s: phi_m = 0 (2 s window)
  survives at least 3 of them and more than the unmodulated walker does;
* **the backward rescue:** a -125 N push at the same onsets: phi_m = 0.08 pi survives more
  than the unmodulated walker.

Run: ``.venv/bin/python scripts/departures.py [--model walking]`` (a few minutes); writes
reports/departures-MODEL.json and prints the table.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from kernels import batch
from kernels import taichi_backend as tb
from kernels.layout import N_BODY
from kernels.params import PARAM_INDEX, PARAM_NAMES, PI, Params, load_reading
from pipeline.stages.classify import Thresholds, summarize

SEED = Params()
DT = 5e-4
FRACTIONS = (1.0, 0.5, 0.25, 0.1)
ONSETS = (10.0, 10.16, 10.32, 10.48)
KNEE_PHIS = (0.0, 0.05, 0.08)


def departures(p: Params) -> list[str]:
    """Parameters that differ from the printed value (printed > 0 only)."""
    return [n for n in PARAM_NAMES if getattr(SEED, n) > 0 and getattr(p, n) != getattr(SEED, n)]


def term(p: Params, n: str) -> float:
    return abs(math.log(getattr(p, n) / getattr(SEED, n)))


def no_effect(r, names: list[str], backend) -> list[str]:
    """Departures whose 10 % change leaves the body's state after 6 s bitwise unchanged."""
    prm = batch.param_rows(r, len(names) + 1)
    for k, n in enumerate(names):
        prm[k + 1, PARAM_INDEX[n]] *= 1.1
    s, d = batch.initial(r, len(names) + 1)
    e = batch.exp_rows(len(names) + 1, t_stat=2.0)
    s, _, _ = backend.simulate(r, s, prm, e, d, int(6.0 / DT), DT, h_fall=0.5)
    return [n for k, n in enumerate(names) if np.array_equal(s[k + 1, :N_BODY], s[0, :N_BODY])]


def check(r, cands: list[Params], backend) -> list[dict]:
    """Whether walking and the mechanism hold, for each candidate parameter set."""
    pn = r.params.phi_normal
    cases = [(0.0, 1e9, pn, 1e9, 5.0)]  # (force, onset, phi_m, window, t_stat)
    cases += [(0.0, 5.0, f * PI, 1e9, 7.0) for f in KNEE_PHIS]
    for force, phim in ((60.0, pn), (60.0, 0.0), (-125.0, pn), (-125.0, 0.08 * PI)):
        cases += [(force, t, phim, 2.0, 5.0) for t in ONSETS]
    k = len(cases)
    n = len(cands) * k
    prm = np.repeat(np.array([c.vector() for c in cands]), k, axis=0)
    cs = np.array(cases * len(cands))
    e = batch.exp_rows(
        n,
        force=cs[:, 0],
        onset=cs[:, 1],
        duration=0.5,
        phi_m=cs[:, 2],
        window=cs[:, 3],
        t_stat=cs[:, 4],
    )
    s, d = batch.initial(r, n)
    s, d, _ = backend.simulate(r, s, prm, e, d, int(20.0 / DT), DT, h_fall=Thresholds().h_fall_m)
    m = summarize(s, d, r.params)
    alive = ~(np.asarray(m["fallen"]) | np.asarray(m["diverged"]))
    out = []
    for c in range(len(cands)):
        b = c * k
        walk = bool(alive[b]) and m["n_same_leg"][b] == 0 and 0.25 <= m["step_period_s"][b] <= 0.6
        walk = walk and m["step_period_cv"][b] < 0.02
        knees = [float(m["knee_at_bsp_mean_rad"][b + 1 + j]) for j in range(len(KNEE_PHIS))]
        knee_ok = all(
            alive[b + 1 + j] and abs(knees[j] - f * PI) < 0.015 * PI
            for j, f in enumerate(KNEE_PHIS)
        )
        g = [int(alive[b + 4 + 4 * j : b + 8 + 4 * j].sum()) for j in range(4)]
        fwd = g[1] >= 3 and g[1] > g[0]
        bwd = g[3] > g[2]
        out.append(
            {
                "walks": walk,
                "knee_ok": bool(knee_ok),
                "forward_rescue": bool(fwd),
                "backward_rescue": bool(bwd),
                "speed_mps": float(m["mean_speed_mps"][b]),
                "knee_over_pi": [x / PI for x in knees],
                "survived_of_4": g,
                "holds": bool(walk and knee_ok and fwd and bwd),
            }
        )
    return out


def main() -> None:
    from pipeline.stages.provenance import script_provenance

    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default="walking")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--passes", type=int, default=4)
    a = ap.parse_args()
    backend = tb.TaichiBackend(threads=a.threads)
    r = load_reading(a.model)
    deps = departures(r.params)
    inert = no_effect(r, deps, backend)
    live = [n for n in deps if n not in inert]

    def closeness(p: Params, names: list[str]) -> float:
        return float(sum(term(p, n) for n in names))

    base = check(r, [r.params], backend)[0]
    p = r.params
    rows = [
        {
            "step": "start",
            "param": "",
            "value": None,
            "printed": None,
            "closeness": closeness(p, deps),
            "effective_closeness": closeness(p, live),
            **base,
        }
    ]
    print(
        f"{a.model}: {len(deps)} departures, closeness {rows[0]['closeness']:.2f}; "
        f"no effect on the body: {', '.join(inert) or 'none'}; effective "
        f"{rows[0]['effective_closeness']:.2f}; holds at the start: {base['holds']}"
    )
    for sweep in range(a.passes):
        for n in sorted(live, key=lambda n: -term(p, n)):
            if term(p, n) == 0:
                continue
            now, seed = getattr(p, n), getattr(SEED, n)
            vals = [now * (seed / now) ** f for f in FRACTIONS]
            cands = [
                replace(p, **{n: v if f < 1 else seed})
                for f, v in zip(FRACTIONS, vals, strict=True)
            ]
            res = check(r, cands, backend)
            ok = [j for j, x in enumerate(res) if x["holds"]]
            if not ok:
                print(f"  pass {sweep + 1}: {n} {now:.4g} (printed {seed:.4g}): no step holds")
                continue
            j = ok[0]
            p = cands[j]
            rows.append(
                {
                    "step": f"pass {sweep + 1}",
                    "param": n,
                    "value": getattr(p, n),
                    "printed": seed,
                    "fraction": FRACTIONS[j],
                    "closeness": closeness(p, deps),
                    "effective_closeness": closeness(p, live),
                    **res[j],
                }
            )
            print(
                f"  pass {sweep + 1}: {n} {now:.4g} -> {getattr(p, n):.4g} (printed {seed:.4g},"
                f" {FRACTIONS[j]:.0%} of the way): closeness {rows[-1]['closeness']:.2f},"
                f" effective {rows[-1]['effective_closeness']:.2f}, "
                f"{res[j]['speed_mps']:.3f} m/s"
            )
    out = {
        "model": a.model,
        "departures": deps,
        "no_effect": inert,
        "steps": rows,
        "final": {n: getattr(p, n) for n in deps},
    }
    path = Path(f"reports/departures-{r.name}.json")
    path.parent.mkdir(parents=True, exist_ok=True)
    out["provenance"] = script_provenance()
    path.write_text(json.dumps(out, indent=1, default=float) + "\n")
    print(f"-> {path}")


if __name__ == "__main__":
    main()
