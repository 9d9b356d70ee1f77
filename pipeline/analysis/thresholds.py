"""Robustness thresholds: the largest survived force per condition and push direction.

A *condition* is every swept axis but the force (`condition_columns`); rows of different
conditions are never pooled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from kernels.params import PI
from pipeline.analysis.survival import by_condition, survival_estimates
from pipeline.axes import DEFAULTS, PHASE, axis_columns, sampling_units


@dataclass(frozen=True)
class PaperClaim:
    """One of the seed's push results, as the seed states it (Sec. 3 and Fig. 3)."""

    label: str  # the condition, as the report names it
    direction: str  # "forward" or "backward"
    phi_m_over_pi: float  # phi_m during the window (0.05: no modulation)
    force_N: float  # the force the claim names
    states: str  # the claim in the seed's words
    where: str  # where the seed states it
    check: str  # the sign flexwalk checks: "falls" (the Fig. 3 push topples it) or "rescue"
    threshold: bool  # the seed gives force_N as a threshold (else only as one tested push)


# `states`: the seed's words, verbatim in quotation marks, with what is read from a figure
# marked as such; `where`: where the seed says it
PAPER = (
    PaperClaim(
        "forward, unmodulated",
        "forward",
        0.05,
        20.0,
        '"the walking could be maintained when the force was weaker than 20 N (Newton); when '
        'the force was stronger than the value, the walking system fell forward (see Fig. 3a)"',
        "Sec. 3, second paragraph (verbatim); Fig. 3a, upper: a 150 N push falls",
        "falls",
        True,
    ),
    PaperClaim(
        "forward, φ_m = 0",
        "forward",
        0.00,
        150.0,
        '"In this case, the walking could be maintained when the force was weaker than 150 N '
        "(see Fig. 3b). This result was little changed although the phase when the external "
        'force was given was variously changed." (Fig. 3a, lower, overcomes 150 N: the text '
        "and the figure disagree at 150 N)",
        "Sec. 3, second paragraph (verbatim); Fig. 3a, lower, and 3b",
        "rescue",
        True,
    ),
    PaperClaim(
        "backward, unmodulated",
        "backward",
        0.05,
        150.0,
        "read from a figure, not stated: Fig. 3c's upper stick figure, φ_c always 0.05π under "
        "a 150 N backward push for 0.5 s, is the case the modulation 'enabled ... to overcome'",
        "Fig. 3c caption (an inference from the figure)",
        "falls",
        False,
    ),
    PaperClaim(
        "backward, φ_m = 0.08π",
        "backward",
        0.08,
        150.0,
        '"Set at φ_m = 0.08π rad, similar results were obtained (Figs. 3c–d)." (Fig. 3c, '
        "lower: the 150 N backward push overcome)",
        "Sec. 3, third paragraph (verbatim); Fig. 3c, lower, and 3d",
        "rescue",
        False,
    ),
)
FIG3_FORCE_N = 150.0  # the push of the seed's Fig. 3 (0.5 s, forward and backward)
FIG3_PANELS = (("a_b", "forward", 0.0), ("c_d", "backward", 0.08 * PI))  # (panel, dir, phi_m)


def largest_survived(df: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """Largest |force| (N) per group and push direction such that every weaker push of that
    direction in the group, from 0 N up, was survived (outcome 'walking').

    Returns columns `by` + direction ("forward" or "backward"), largest_survived_N,
    censored (True when even the largest force tested was survived), upper_edge_N (the
    largest |force| survived at all) and isolated_falls (forces below the upper edge that
    fell: near-threshold falls that a last-bit change can add or remove).
    """
    rows = []
    for cond, direction, h in by_condition(df, by):
        h = h.assign(f=h.force_abs_N).sort_values("f")
        ok = h.assign(w=h.outcome == "walking").groupby("f").w.all().sort_index()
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
        rows.append(
            {
                **cond,
                "direction": direction,
                "largest_survived_N": float(best),
                "censored": bool(censored),
                "upper_edge_N": upper,
                "isolated_falls": holes,
            }
        )
    return pd.DataFrame(rows)


def condition_columns(df: pd.DataFrame, phase: bool = False) -> list[str]:
    """The axis columns a threshold is taken per: every axis but the force and the terrain
    seed, and (unless `phase`) but the onset phase: the sampling units
    (`axes.sampling_units`), over which survival is a probability."""
    skip = {"force_N"} | (set(sampling_units()) - ({PHASE} if phase else set()))
    return [c for c in axis_columns(df.columns) if c not in skip]


def thresholds_table(df: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """Per condition `by` (onset phases pooled) and direction: the survival fit (f50 with its
    profile interval, f90, f10, the isotonic cross-check) beside the strict threshold (every
    weaker push survived at every phase) and the upper edge."""
    fit = survival_estimates(df, by)
    strict = largest_survived(df, by)
    if fit.empty:
        return fit
    return fit.merge(strict, on=[*by, "direction"], how="left")


def rescue_forces(th: pd.DataFrame) -> tuple[float, float]:
    """Forces (N) for Fig. 3: the paper's 150 N, or where this dataset's modulated walkers
    survive: the largest survived force at phi_m = 0 forward, 0.08 pi backward, for the
    first onset phase (Fig. 3 pushes at phase 0) and the 0.5 s push."""
    out = []
    for direction, sign, phim in (("forward", +1, 0.0), ("backward", -1, 0.08 * PI)):
        t = th[(th.direction == direction) & np.isclose(th.phi_m_rad, phim)]
        d0 = DEFAULTS["push_duration_s"]
        if "push_duration_s" in t and (t.push_duration_s == d0).any():
            t = t[t.push_duration_s == d0]
        if "onset_phase" in t and len(t):
            t = t[t.onset_phase == t.onset_phase.min()]
        f = float(t.largest_survived_N.min()) if len(t) else 150.0
        out.append(sign * (min(150.0, f) if f > 0 else 150.0))
    return out[0], out[1]


def boundary_walkers(df: pd.DataFrame, th: pd.DataFrame, by: list[str], k: int = 2) -> pd.DataFrame:
    """Per condition (`by`) and direction with an f50 in `th`: the `k` walking and the `k`
    fallen walkers whose |force| lies nearest its f50, the boundary cases a scientist
    replays (`flexwalk replay`). Columns: `by`, direction, f50_N, walker_id, force_N,
    onset_phase, outcome, distance_from_f50_N."""
    rows = []
    fits = th.set_index([*by, "direction"]) if not th.empty else None
    for cond, direction, h in by_condition(df, by):
        key = tuple(cond[c] for c in by) + (direction,)
        key = key if by else direction
        if fits is None or key not in fits.index:
            continue
        f50 = float(np.atleast_1d(fits.loc[key, "f50_N"])[0])
        if not np.isfinite(f50):
            continue
        h = h.assign(gap=(h.force_abs_N - f50).abs())
        walked = h.outcome == "walking"
        near = pd.concat([h[walked].nsmallest(k, "gap"), h[~walked].nsmallest(k, "gap")])
        for _, w in near.sort_values("gap").iterrows():
            rows.append(
                {
                    **cond,
                    "direction": direction,
                    "f50_N": f50,
                    "walker_id": int(w.walker_id),
                    "force_N": float(w.force_N),
                    "onset_phase": float(w.onset_phase),
                    "outcome": str(w.outcome),
                    "distance_from_f50_N": float(w.gap),
                }
            )
    return pd.DataFrame(rows)
