"""The phase response curve: `run.phase_shift` on an oscillator with a known PRC, and the
sweep's `phase_shift` column (0 for the unperturbed walker, signed by the push)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipeline.cli import main
from pipeline.stages.run import phase_shift


def _oscillator(theta_p: float, delta: float, period: float = 0.8, n: int = 12):
    """Event times (phase 0) of a phase oscillator kicked at phase `theta_p` of cycle 3 by a
    phase jump `delta` (cycles, + advance), and the unkicked oscillator's."""
    ref = 0.13 + period * np.arange(n)
    t_kick = ref[3] + theta_p * period
    kicked = np.where(ref > t_kick, ref - delta * period, ref)
    return kicked, ref


def test_phase_shift_recovers_a_known_prc():
    """Z(theta) = 0.12 sin(2 pi theta) + 0.05: every event after the kick gives it back,
    to rounding; events before the kick give 0; jumps past half a cycle wrap."""
    period = 0.8
    for theta in np.linspace(0, 1, 17, endpoint=False):
        z = 0.12 * np.sin(2 * np.pi * theta) + 0.05
        kicked, ref = _oscillator(theta, z, period)
        got = phase_shift(kicked, ref, period)
        after = ref > ref[3] + theta * period
        np.testing.assert_allclose(got[after], z, atol=1e-12)
        assert np.all(got[~after] == 0.0)
    kicked, ref = _oscillator(0.2, 0.55, period)
    assert abs(phase_shift(kicked[-1:], ref, period)[0] + 0.45) < 1e-12


def test_the_sweep_writes_a_signed_phase_shift(tmp_path):
    """Unperturbed walkers: exactly 0 (their reference is their own trajectory). Short
    weak pushes read at the early exit (within the transient, a few seconds after the
    push): forward advances the gait, backward delays it (mean over 8 phases)."""
    cfg = tmp_path / "p.toml"
    cfg.write_text(
        "[axes]\nforce_N = [-30.0, 0.0, 30.0]\npush_duration_s = [0.1]\n"
        "onset_phase = { count = 8 }\n[settings]\nhorizon_s = 6.0\nfig3_traces = false\n"
    )
    out = tmp_path / "o"
    assert main(["sweep", str(cfg), "--out", str(out), "--quiet"]) == 0
    df = pd.read_parquet(out)
    assert df.recovered.all()
    by = df.groupby("force_N").phase_shift
    assert (df[df.force_N == 0].phase_shift == 0.0).all()
    assert by.mean()[30.0] > 0.002 and by.mean()[-30.0] < -0.002
    assert df.phase_shift.abs().max() < 0.5


def test_a_held_phi_m_walker_is_compared_with_its_own_condition(tmp_path):
    """Issue 35, item 3: under phi_m = 0.04 pi held for the rest of the run (a condition with
    a cycle, and a stride, of its own) an unpushed walker's shift is exactly 0: its reference
    is its twin, the same condition without a push. Against the reading's unperturbed walker,
    as before, its lag drifted by the stride difference over the horizon. A pushed walker of
    that condition is read against the same twin."""
    cfg = tmp_path / "p.toml"
    cfg.write_text(
        "[axes]\nforce_N = [0.0, 30.0]\npush_duration_s = [0.1]\nphi_m_over_pi = [0.04]\n"
        "window_s = [1e9]\nonset_phase = [0.0, 0.5]\n"
        "[settings]\nhorizon_s = 8.0\nfig3_traces = false\n"
    )
    out = tmp_path / "o"
    assert main(["sweep", str(cfg), "--out", str(out), "--quiet"]) == 0
    df = pd.read_parquet(out)
    assert df.recovered.all()
    still = df[df.force_N == 0]
    assert (still.phase_shift == 0.0).all()
    pushed = df[df.force_N == 30].phase_shift
    assert pushed.notna().all() and (pushed != 0).all() and pushed.abs().max() < 0.5


def test_the_prc_floor_is_the_control_pushes_rms():
    """The resolution the report draws: the rms shift of recovered walkers pushed by at most
    FLOOR_N (not the unpushed, whose shift is 0 by construction, nor the real stimuli)."""
    from pipeline.stages.report.prc import floor

    df = pd.DataFrame(
        {
            "force_N": [0.0, 0.01, -0.01, 0.01, 30.0],
            "phase_shift": [0.0, 0.003, -0.004, 0.5, 0.2],
            "recovered": [True, True, True, False, True],
        }
    )
    assert floor(df) == pytest.approx((0.5 * (0.003**2 + 0.004**2)) ** 0.5)
    assert np.isnan(floor(df[df.force_N.abs() != 0.01]))
