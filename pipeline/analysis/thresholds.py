"""Robustness thresholds: the largest survived force per condition and push direction.

A *condition* is every swept axis but the force (`condition_columns`); rows of different
conditions are never pooled.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from kernels.params import PI

from ..axes import axis_columns

PAPER = [  # (label, direction, phi_m/pi, largest survived force N, note)
    ("forward, unmodulated", +1, 0.05, 20.0, "falls above about 20 N"),
    ("forward, φ_m = 0", +1, 0.00, 150.0, "survives up to about 150 N"),
    ("backward, φ_m = 0.08π", -1, 0.08, 150.0, "'similar results' (Fig. 3c: 150 N)"),
]

FIG3_PANELS = (("a_b", +1, 0.0), ("c_d", -1, 0.08 * PI))  # Fig. 3: (panel, direction, phi_m)


def largest_survived(df: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """Largest |force| (N) per group and push direction such that every weaker push of that
    direction in the group, from 0 N up, was survived (outcome 'walking').

    Returns columns `by` + direction (+1 forward, -1 backward), largest_survived_N,
    censored (True when even the largest force tested was survived), upper_edge_N (the
    largest |force| survived at all) and isolated_falls (forces below the upper edge that
    fell: near-threshold falls that a last-bit change can add or remove).
    """
    rows = []
    for key, g in df.groupby(by, observed=True, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        for sign in (+1, -1):
            h = g[(np.sign(g.force_N) == sign) | (g.force_N == 0)]
            if (h.force_N != 0).sum() == 0:
                continue
            h = h.assign(f=h.force_N.abs()).sort_values("f")
            ok = (h.groupby("f").outcome.agg(lambda s: (s == "walking").all())).sort_index()
            fs = ok.index.to_numpy()
            bad = np.flatnonzero(~ok.to_numpy())
            if len(bad) == 0:
                best, censored = fs[-1], True
            elif bad[0] == 0:
                best, censored = 0.0, False
            else:
                best, censored = fs[bad[0] - 1], False
            okv = ok.to_numpy()
            upper = float(fs[okv].max()) if okv.any() else 0.0
            holes = int((~okv[fs < upper]).sum())
            rows.append({**dict(zip(by, key, strict=True)), "direction": sign,
                         "largest_survived_N": float(best), "censored": bool(censored),
                         "upper_edge_N": upper, "isolated_falls": holes})  # fmt: skip
    return pd.DataFrame(rows)


def condition_columns(df: pd.DataFrame) -> list[str]:
    """Every axis column of the dataset except the force: what a threshold is taken per."""
    return [c for c in axis_columns(df.columns) if c != "force_N"]


def rescue_forces(th: pd.DataFrame) -> tuple[float, float]:
    """Forces (N) for Fig. 3: the paper's 150 N, or where this dataset's modulated walkers
    survive: the largest survived force at phi_m = 0 forward, 0.08 pi backward, for the
    first onset phase (Fig. 3 pushes at phase 0) and the 0.5 s push."""
    out = []
    for sign, phim in ((+1, 0.0), (-1, 0.08 * PI)):
        t = th[(th.direction == sign) & np.isclose(th.phi_m_rad, phim)]
        if "push_duration_s" in t and (t.push_duration_s == 0.5).any():
            t = t[t.push_duration_s == 0.5]
        if "onset_phase" in t and len(t):
            t = t[t.onset_phase == t.onset_phase.min()]
        f = float(t.largest_survived_N.min()) if len(t) else 150.0
        out.append(sign * (min(150.0, f) if f > 0 else 150.0))
    return out[0], out[1]
