"""`steps_to_fall` counts the steps a walker takes on its perturbation (issue 35, item 1):
on rough ground from the first touchdown on it, a stumble (a run of broken touchdowns:
same leg, off the rhythm by more than break_tol, or not ahead) counted once. The kernel's
count is checked against a count by hand over each walker's touchdowns in its trace."""

from __future__ import annotations

import numpy as np
import pytest

from kernels import equations as eq
from kernels.layout import PackedView
from kernels.params import DEFAULT_READING, load_reading
from pipeline.stages.classify import Thresholds
from pipeline.stages.run import run_chunk
from pipeline.stages.warmup import run_warmup

READING = load_reading(DEFAULT_READING)
SIGMA, DISTANCE = 0.02, 0.5  # m: the reference ground, 0.5 m ahead of the hip


@pytest.fixture(scope="module")
def warm(ti_backend):
    return run_warmup(READING, ti_backend, 5e-4, 10.0, 0.5)


def _walker(warm, backend, seed: float, th: Thresholds):
    w = {
        "terrain_sigma_m": np.array([SIGMA]),
        "terrain_seed": np.array([seed]),
        "terrain_distance_m": np.array([DISTANCE]),
        "onset_phase": np.zeros(1),
        "model": np.array([DEFAULT_READING], dtype=object),
    }
    df = run_chunk(warm, w, np.arange(1), 4.0, th, backend, trace_every=1)
    tr = df.attrs["trace"]
    return df.iloc[0], PackedView(tr[np.isfinite(PackedView(tr).t)])


def _by_hand(v: PackedView, step_ref: float, tol: float) -> tuple[int, int]:
    """(steps, touchdowns) after the onset (the trace's first row) from the trace: each
    touchdown with its leg, hip x and ankle x; on the ground once the ankle is past the
    rough ground's start; a stumble's touchdowns count once."""
    kin = eq.Kin(
        [v.x1, v.x2, v.x3, v.x4, v.x5, v.x6], [0.0] * 6, eq.ParamView(READING.params.vector())
    )
    rough_x = v.x1[0] + DISTANCE
    events = [(v.t[0], "a", v.x1[0], kin.xa[0])]  # the onset is at leg A's touchdown
    for leg, ankle in (("a", kin.xa), ("b", kin.xb)):
        t = getattr(v, f"t_td_{leg}")
        events += [(t[k], leg, v.x1[k], ankle[k]) for k in np.flatnonzero(np.diff(t) != 0) + 1]
    events.sort()
    steps, stumbling, on = 0, False, False
    for (t0, leg0, x0, _), (t, leg, x, ankle) in zip(events[:-1], events[1:], strict=True):
        on = on or ankle >= rough_x
        if not on:
            continue
        broken = leg == leg0 or abs(t - t0 - step_ref) > tol * step_ref or x <= x0
        if not (broken and stumbling):
            steps += 1
        stumbling = broken
    return steps, len(events) - 1


@pytest.mark.parametrize("seed", [2.0, 6.0, 7.0])
def test_steps_to_fall_is_the_count_by_hand(warm, ti_backend, seed):
    """On 2 cm ground each of these seeds falls; the kernel's count is the hand count over
    the trace, and the old count (every touchdown from onset) is larger: it takes in the
    collapse's shuffle."""
    th = Thresholds()
    row, v = _walker(warm, ti_backend, seed, th)
    assert str(row.outcome).startswith("fell")
    steps, touchdowns = _by_hand(v, warm.step_s, th.break_tol)
    assert row.steps_to_fall == steps
    assert row.touchdowns_to_fall >= touchdowns > steps >= 1


def test_the_seed_2_walker_takes_two_steps_then_collapses(warm, ti_backend):
    """Read off its touchdowns (step 0.322 s): one level touchdown (ankle short of the
    ground's start), one on-rhythm step onto it (0.336 s), then touchdowns 0.21, 0.21,
    0.10, 0.17, 0.17 s apart: one stumble. Two steps; the old count says 7."""
    row, _ = _walker(warm, ti_backend, 2.0, Thresholds())
    assert (row.steps_to_fall, row.touchdowns_to_fall) == (2.0, 7.0)


def test_break_tol_is_the_rhythm_the_count_allows(warm, ti_backend):
    """A tolerance wide enough to take the shuffle's 0.65-step intervals as steps gives a
    larger count; the same walker, only [classify] break_tol differs."""
    a, _ = _walker(warm, ti_backend, 2.0, Thresholds())
    b, _ = _walker(warm, ti_backend, 2.0, Thresholds(break_tol=0.9))
    assert b.steps_to_fall > a.steps_to_fall
    assert b.touchdowns_to_fall == a.touchdowns_to_fall
