"""Adaptive boundary search: place forces where the survival curve is uncertain.

A dense grid spends most of its walkers far from the boundary, where every phase walks or
every phase falls. The search here runs, per condition and direction, rounds of forces at
all the condition's onset phases:

1. round 0: `initial_forces` evenly spaced over [0, F_max];
2. then, from the current fit (`survival.fit_survival`):
   - a logistic fit: `forces_per_round` new forces spread evenly where the fitted P(walk)
     runs from about 0.83 to 0.17 (f50 +- 1.6 / |slope|, and at least the f50 interval):
     the forces that inform f50 most;
   - a sharp boundary (walks and falls do not overlap): the gap between the strongest
     all-survived and the weakest all-fell force, bisected by the new forces;
   - everything survived: the range is extended (the largest force doubled, up to F_max's
     `extend` multiple); everything fell: new forces below the weakest tested;
3. stop when the f50 interval's half-width is at most `target_halfwidth_N`, when a sharp
   boundary's gap is at most twice that, when (with the phase as the sampling unit) every
   phase that sets the interval is placed to within that (`phase_resolution_N`: more forces
   cannot narrow a spread over phases), or after `max_rounds` rounds.

Forces are rounded to `resolution_N` and never repeated (the same force at the same phases
would give the same outcomes). The rule depends only on earlier rounds' outcomes, so a
search is deterministic and can be replayed from its stored rows.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pipeline.analysis.survival import SurvivalFit, fit_survival


@dataclass(frozen=True)
class AdaptiveSettings:
    """The `[adaptive]` table of a sweep config."""

    target_halfwidth_N: float = 1.0  # N, stop when the f50 interval is this narrow (each side)
    initial_forces: int = 5  # evenly spaced over [0, F_max] in round 0
    forces_per_round: int = 4
    max_rounds: int = 20
    resolution_N: float = 0.01  # N, forces are multiples of this
    extend: float = 2.0  # an all-survived range may grow to this multiple of F_max


def halfwidth(fit: SurvivalFit) -> float:
    """Half the width of the f50 interval (N); inf where it is open."""
    return (fit.f50_ci_high_N - fit.f50_ci_low_N) / 2.0


def converged(fit: SurvivalFit, s: AdaptiveSettings) -> bool:
    """The f50 interval is narrow enough; or, with the phase as the sampling unit, the
    interval is set by the spread over phases and the forces already place every phase
    that sets it to within the target (more forces would not narrow it)."""
    if fit.fit not in ("logit", "separated"):
        return False
    if halfwidth(fit) <= s.target_halfwidth_N:
        return True
    return fit.interval == "phase" and fit.phase_resolution_N <= s.target_halfwidth_N


def initial_forces(f_max: float, s: AdaptiveSettings) -> np.ndarray:
    return _round(np.linspace(0.0, f_max, s.initial_forces), s)


def _round(f: np.ndarray, s: AdaptiveSettings) -> np.ndarray:
    return np.unique(np.round(np.asarray(f) / s.resolution_N) * s.resolution_N)


def next_forces(
    forces: np.ndarray, fit: SurvivalFit, f_max: float, s: AdaptiveSettings
) -> np.ndarray:
    """The next round's |F| (N), none of them tested before; empty when nothing is left.
    `forces` holds every walker's |F| so far (a force once per walker)."""
    tested = np.unique(forces)
    k = s.forces_per_round
    top = f_max * s.extend
    if fit.fit == "logit":
        # where P(walk) runs from about 0.83 to 0.17 (logit +-1.6): the forces that inform
        # f50 most; at least the f50 interval itself
        spread = 1.6 / abs(fit.slope_per_N) if fit.slope_per_N else np.ptp(tested) / 4
        hw = halfwidth(fit)
        spread = max(spread, hw if math.isfinite(hw) else 0.0, k * s.resolution_N)
        cand = fit.f50_N + np.linspace(-spread, spread, k)
    elif fit.fit == "separated":
        cand = np.linspace(fit.f50_ci_low_N, fit.f50_ci_high_N, k + 2)[1:-1]
    elif fit.fit == "all_walk":
        edge = tested.max()
        cand = np.linspace(edge, min(top, max(2 * edge, edge + 1.0)), k + 1)[1:]
    elif fit.fit == "all_fall":
        cand = np.linspace(0.0, tested.min(), k + 1)[:-1]
    else:  # "flat": no decreasing fit yet; spread over the tested range
        cand = np.linspace(tested.min(), tested.max(), k + 2)[1:-1]
    cand = _round(np.clip(cand, 0.0, top), s)
    return np.setdiff1d(cand, _round(tested, s))


def search(
    evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    f_max: float,
    s: AdaptiveSettings = AdaptiveSettings(),
) -> tuple[SurvivalFit, np.ndarray, np.ndarray, int]:
    """Run one condition's search. `evaluate(forces)` runs every onset phase at each |F| and
    returns (|F| per walker, walked per walker). Returns (final fit, |F|, walked, rounds)."""
    forces = initial_forces(f_max, s)
    if s.max_rounds < 1:
        raise ValueError(f"max_rounds must be >= 1, got {s.max_rounds}")
    all_f, all_w = np.zeros(0), np.zeros(0, dtype=bool)
    for r in range(s.max_rounds):
        f, w = evaluate(forces)
        all_f, all_w = np.r_[all_f, f], np.r_[all_w, w]
        fit = fit_survival(all_f, all_w)
        if converged(fit, s) or r == s.max_rounds - 1:
            return fit, all_f, all_w, r + 1
        forces = next_forces(all_f, fit, f_max, s)
        if len(forces) == 0:
            return fit, all_f, all_w, r + 1
    raise AssertionError("unreachable: the last round returns")
