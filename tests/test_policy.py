"""The speed policy: phi_c from the body speed at each BSP (the seed's proposed next step)."""

from __future__ import annotations

import numpy as np
import pytest

from kernels import batch
from kernels.layout import EXP, D
from kernels.params import PI, load_reading
from pipeline.stages.warmup import run_warmup

WALK = load_reading("walking")


@pytest.fixture(scope="module")
def warm(ti_backend):
    return run_warmup(WALK, ti_backend, 5e-4, 8.0, 0.5)


def _from(warm, backend, n_steps=4000, **exp):
    """One walker from phase 0 of the warm-up, `n_steps` steps with experiment inputs `exp`."""
    s, d, t0 = warm.snapshot(np.array([0.0]))
    e = batch.exp_rows(1, **{"onset": float(t0[0]), **exp})
    return backend.simulate(WALK, s, batch.param_rows(WALK, 1), e, d, n_steps, 5e-4)[:2]


def test_zero_gain_is_the_window_policy_at_phi_normal_bitwise(warm, ti_backend):
    pn = WALK.params.phi_normal
    a = _from(warm, ti_backend, force=60.0, duration=0.5, phi_m=pn, window=2.0)
    b = _from(
        warm,
        ti_backend,
        force=60.0,
        duration=0.5,
        phi_m=0.0,
        window=2.0,
        policy=1.0,
        speed_gain=0.0,
        v_ref=1.2,
        phi_c_min=-0.1 * PI,
        phi_c_max=0.085 * PI,
    )
    assert np.array_equal(a[0], b[0])


def test_a_faster_hip_gets_a_smaller_phi_c_within_the_clamp(warm, ti_backend):
    v = warm.speed
    lo, hi = 0.0, 0.08 * PI
    kw = dict(policy=1.0, speed_gain=0.5, speed_gain_slow=0.5, phi_c_min=lo, phi_c_max=hi)
    slow = _from(warm, ti_backend, v_ref=v + 0.1, **kw)[1][0]  # the body slower than v_ref
    fast = _from(warm, ti_backend, v_ref=v - 0.1, **kw)[1][0]  # faster
    assert slow[D["cmd_set"]] == 1.0 and fast[D["cmd_set"]] == 1.0
    assert fast[D["phi_cmd"]] < WALK.params.phi_normal < slow[D["phi_cmd"]]
    want = WALK.params.phi_normal - 0.5 * (fast[D["v_step"]] - (v - 0.1))
    assert fast[D["phi_cmd"]] == pytest.approx(want, abs=1e-12)
    big = _from(warm, ti_backend, v_ref=v - 2.0, **kw)[1][0]  # far faster: clamped at lo
    assert big[D["phi_cmd"]] == lo
    small = _from(warm, ti_backend, v_ref=v + 2.0, **kw)[1][0]
    assert small[D["phi_cmd"]] == hi
    assert abs(fast[D["v_step"]] - v) < 0.1  # the last step's hip speed


def test_an_asymmetric_gain_acts_on_its_own_side_of_v_ref(warm, ti_backend):
    v = warm.speed
    kw = dict(policy=1.0, speed_gain=0.5, speed_gain_slow=1.0, phi_c_min=-PI, phi_c_max=PI)
    slow = _from(warm, ti_backend, 1500, v_ref=v + 0.1, **kw)[1][0]  # slower than v_ref: gain 1
    fast = _from(warm, ti_backend, 1500, v_ref=v - 0.1, **kw)[1][0]  # faster: gain 0.5
    assert slow[D["cmd_set"]] == 1.0 and slow[D["fallen"]] == 0.0 and fast[D["fallen"]] == 0.0
    pn = WALK.params.phi_normal
    assert slow[D["phi_cmd"]] == pytest.approx(pn - 1.0 * (slow[D["v_step"]] - v - 0.1), abs=1e-12)
    assert fast[D["phi_cmd"]] == pytest.approx(pn - 0.5 * (fast[D["v_step"]] - v + 0.1), abs=1e-12)
    # unnamed, the slow side's gain is the walker's own gain: one rule, in the scenario
    from pipeline.scenario import kernel_inputs, walker_columns

    cols = walker_columns(
        {"speed_gain": np.array([0.7, 0.7]), "speed_gain_slow": np.array([np.nan, 0.1])}, 2
    )
    assert cols["speed_gain_slow"].tolist() == [0.7, 0.1]
    e = kernel_inputs(WALK, cols, np.zeros(2))[1]
    assert e[:, EXP["speed_gain_slow"]].tolist() == [0.7, 0.1]
    assert e[:, EXP["speed_gain"]].tolist() == [0.7, 0.7]


def test_the_policy_axes_reach_the_kernel(ti_backend, tmp_path):
    import pandas as pd

    from pipeline.cli import main

    cfg = tmp_path / "p.toml"
    cfg.write_text(
        '[axes]\nphi_c_policy = ["window", "speed"]\nspeed_gain = [0.0, 0.3]\n'
        "force_N = [90.0]\n[settings]\nhorizon_s = 6.0\nwarmup_s = 6.0\n"
    )
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    df = pd.read_parquet(tmp_path / "o").sort_values("walker_id")
    assert df.phi_c_policy.tolist() == ["window", "window", "speed", "speed"]
    w = df[df.phi_c_policy == "window"]
    assert w.outcome.nunique() == 1 and w.t_fall_s.nunique() == 1  # the gain is unused there
    s = df[df.phi_c_policy == "speed"]
    assert not np.array_equal(s.distance_m.to_numpy(), w.distance_m.to_numpy())
    bad = tmp_path / "bad.toml"
    bad.write_text('[axes]\nphi_c_policy = "fast"\n')
    assert main(["sweep", str(bad), "--out", str(tmp_path / "b"), "--quiet"]) == 2


def test_simulate_with_the_speed_policy(ti_backend, tmp_path):
    from pipeline.stages.trace import simulate_one

    def run(**values):
        return simulate_one(
            WALK, ti_backend, t_end=14.0, onset_s=10.3, values={"force_N": 50.0, **values}
        )

    a = run()[0]
    b, tr = run(phi_c_policy="speed", speed_gain=0.0)
    assert a["distance_m"] == b["distance_m"] and a["outcome"] == b["outcome"]
    c, tr = run(phi_c_policy="speed", speed_gain=1.2)
    assert c["distance_m"] != a["distance_m"]
    after = tr[tr.t_s > 11.0].phi_cmd_rad
    assert after.min() < WALK.params.phi_normal  # pushed forward: a more extended knee
    from pipeline.cli import main

    png = tmp_path / "k.png"
    assert (
        main(
            [
                "simulate",
                "--t-end",
                "12",
                "--force",
                "50",
                "--onset",
                "10.3",
                "--phi-c-policy",
                "speed",
                "--speed-gain",
                "1.2",
                "--plot",
                str(png),
            ]
        )
        == 0
    )
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_a_filtered_speed_estimate_sets_phi_c_from_the_low_passed_hip_speed(warm, ti_backend):
    from kernels.layout import PackedView

    v, pn = warm.speed, WALK.params.phi_normal
    kw = dict(
        policy=1.0,
        speed_gain=0.8,
        speed_gain_slow=0.8,
        phi_c_min=-PI,
        phi_c_max=PI,
        v_ref=v,
        speed_tau=0.15,
    )
    s, d, t0 = warm.snapshot(np.array([0.0]))
    e = batch.exp_rows(1, onset=float(t0[0]), **kw)
    _, dd, tr = ti_backend.simulate(
        WALK, s, batch.param_rows(WALK, 1), e, d, 1600, 5e-4, trace_every=1, n_trace=1
    )
    pv = PackedView(tr[0])
    # the low-pass: tau dv/dt = vx - v, one implicit Euler step per RK4 step, from the hip
    # speed at the step's start
    k = 500
    a = 5e-4 / (0.15 + 5e-4)
    assert pv.v_filt[k] == pytest.approx(
        pv.v_filt[k - 1] + a * (pv.dx1[k - 1] - pv.v_filt[k - 1]), abs=1e-6
    )
    # each touchdown's phi_c comes from the estimate the step began with
    new = np.flatnonzero(np.diff(pv.phi_cmd) != 0) + 1
    assert len(new) >= 2
    for i in new:
        assert pv.phi_cmd[i] == pytest.approx(pn - 0.8 * (pv.v_filt[i - 1] - v), abs=1e-12)
    assert abs(pv.v_filt[-1] - v) < 0.15  # it tracks the gait's speed
