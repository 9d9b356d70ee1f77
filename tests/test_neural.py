"""The neural posture gate of the default reading (`walking-neural`): neurons 13-16 time the
knee spring of Eq. 2, and cutting the CPG's projections to them breaks walking."""

from dataclasses import replace

import numpy as np
import pytest

from kernels.params import DEFAULT_READING, PI, load_reading, with_params
from pipeline.stages.report.draw import touchdowns
from pipeline.stages.trace import simulate_one


@pytest.fixture(scope="module")
def neural():
    return load_reading(DEFAULT_READING)  # the paper's model is the default


@pytest.fixture(scope="module")
def walk60(neural, ti_backend):
    return simulate_one(neural, ti_backend, t_end=60.0, trace_dt=5e-4)


@pytest.mark.parametrize(
    "u13, u14, u15, u16, open_a, open_b",
    [
        (0.2, -0.1, -0.2, 0.3, 1.0, 0.0),  # 13 on, 14 off: leg A's gate open
        (0.2, 0.3, 0.2, -0.1, 0.0, 1.0),  # 14 on too: closed; 15 on, 16 off: leg B's open
        (-0.2, -0.1, 0.2, 0.3, 0.0, 0.0),  # 13 off: closed whatever 14 does
        (0.0, -0.1, 1e-9, -0.1, 0.0, 1.0),  # g(z) = 1 only for z > 0
    ],
)
def test_the_gate_is_the_seeds_formula_on_neural_states(neural, u13, u14, u15, u16, open_a, open_b):
    """The default reading's gate is Eq. 2's g(g(u13) - g(u14)) (leg A; 15, 16 for leg B) on
    the posture neurons' states, evaluated by the kernel's own `posture_gates`."""
    from kernels.body import Kin
    from kernels.control import posture_gates
    from kernels.layout import initial_discrete
    from kernels.params import ParamView

    u = [0.0] * 16
    u[12], u[13], u[14], u[15] = u13, u14, u15, u16
    pv = ParamView(list(neural.params.vector()))
    k = Kin([0.0, 0.9, 0.0, 0.0, 0.0, 0.0], [0.0] * 6, pv)
    d = [float(x) for x in initial_discrete(0.0)]
    gates = posture_gates(u, k, 1.0, d, pv, neural.variant)
    assert (float(gates[0]), float(gates[1])) == (open_a, open_b)


def test_it_walks_60s_alternating_at_a_human_pace(walk60):
    s, _ = walk60
    assert s["outcome"] == "walking" and s["n_same_leg_steps"] == 0 and s["n_steps"] > 150
    assert 0.8 <= s["mean_speed_mps"] <= 1.6 and 0.3 <= s["step_period_s"] <= 0.6


def test_gate_opens_in_late_swing_for_a_fifth_of_the_stride(walk60):
    """Open at every touchdown, for at most 30 % of the stride (19 % measured), opening
    before touchdown and closing after it."""
    _, tr = walk60
    t = tr.t_s.to_numpy()
    gate = ((tr.u13 > 0) & ~(tr.u14 > 0)).to_numpy()
    tds = touchdowns(tr, "a")
    tds = tds[tds > 20]
    steady = t > 20
    assert 0.1 < gate[steady].mean() <= 0.30
    assert all(gate[np.searchsorted(t, x)] for x in tds)
    opens = t[1:][gate[1:] & ~gate[:-1]]
    lead = np.median([x - opens[opens < x].max() for x in tds])
    assert 0.02 < lead < 0.15  # s before touchdown: late swing


@pytest.mark.parametrize("phi_c_over_pi", [0.0, 0.02, 0.05])
def test_knee_at_bsp_follows_phi_c(neural, ti_backend, phi_c_over_pi):
    """phi_c switched after 5 s of walking: the knee at BSP equals it within 0.01 pi (within
    0.003 pi measured). At 0.08 pi it lands at 0.094 pi, 0.014 pi off (docs/findings/neural-gate.md)."""
    walker = {"push_duration_s": 0.5, "phi_m": phi_c_over_pi * PI, "window_s": 100.0}
    s, _ = simulate_one(neural, ti_backend, t_end=25.0, onset_s=5.0, values=walker)
    assert s["outcome"] == "walking"
    assert abs(s["knee_angle_at_bsp_over_pi"] - phi_c_over_pi) < 0.01


def test_cutting_the_cpg_to_posture_projections_breaks_walking(neural, ti_backend):
    cut = replace(neural, weights=tuple(w for w in neural.weights if not (w[0] <= 12 < w[1])))
    assert len(cut.weights) == len(neural.weights) - 4
    s, _ = simulate_one(cut, ti_backend, t_end=20.0)
    assert s["outcome"].startswith("fell")


def test_the_posture_neurons_are_live(neural, ti_backend):
    """Unlike the kinematic latch of `walking`, the posture neurons' time scale changes the
    gait: a 5x slower posture controller falls."""
    s, _ = simulate_one(with_params(neural, posture_time_scale=6.6), ti_backend, t_end=20.0)
    assert s["outcome"] != "walking"


def test_the_posture_speed_sense_feeds_neurons_13_to_16_only_when_set():
    from kernels.neural import sensory_feedback
    from kernels.params import ParamView

    q, qd = [0.0, 0.9, 0.1, 0.0, -0.2, -0.3], [1.5, 0.0, 0.0, 0.0, 0.0, 0.0]
    off = sensory_feedback(q, ParamView(load_reading("walking-neural").params.vector()), qd)
    assert off[12:16] == [0.0] * 4  # 0 by default: walking-neural is unchanged
    p = load_reading("walking-neural-speed").params
    on = sensory_feedback(q, ParamView(p.vector()), qd)
    assert on[13] == on[15] == pytest.approx(p.fb_speed_14 * (1.5 - p.v_post))
    assert on[12] == on[14] == pytest.approx(p.fb_speed_13 * (1.5 - p.v_post))
    assert p.fb_speed_14 < 0  # a fast body inhibits the timers
    assert on[:12] == off[:12]  # the thigh feedback of (A1) is untouched


def test_the_speed_sense_alone_rescues_a_forward_push_with_phi_c_constant(ti_backend):
    # +80 N topples walking-neural at every phase; with its timers sensing the hip speed
    # (walking-neural-speed) the knee lands extended and it walks on, phi_c = phi_normal
    from kernels import batch
    from pipeline.stages.classify import summarize
    from pipeline.stages.warmup import run_warmup

    out = {}
    for name in ("walking-neural", "walking-neural-speed"):
        r = load_reading(name)
        w = run_warmup(r, ti_backend, 5e-4, 10.0, 0.5)
        s, d, t0 = w.snapshot(np.arange(4) / 4)
        e = batch.exp_rows(
            4,
            force=80.0,
            onset=t0,
            duration=0.5,
            phi_m=r.params.phi_normal,
            window=2.0,
            t_stat=t0 + 0.5,
        )
        s, d, _ = ti_backend.simulate(r, s, batch.param_rows(r, 4), e, d, 12000, 5e-4)
        out[name] = int((~summarize(s, d, r.params)["fallen"]).sum())
    assert out["walking-neural"] == 0 and out["walking-neural-speed"] >= 3


def test_each_shipped_description_is_its_own():
    """A derived reading names its parent; it does not carry the parent's description."""
    from kernels.params import reading_names

    desc = {n: load_reading(n).description for n in reading_names()}
    for n, d in desc.items():
        assert d, n
        for m, e in desc.items():
            assert m == n or e not in d, (n, m)


def test_every_shipped_reading_is_marked_live_or_history(tmp_path):
    """Each shipped TOML says its status; every reading a shipped sweep config runs is live,
    and `flexwalk models --json` carries the mark. A bad mark names the file and field."""
    import glob
    import json
    import subprocess
    import sys
    import tomllib

    from kernels.params import MODEL_DIR, READING_STATUS, ReadingError, reading_names
    from pipeline.stages.config import load_config

    for n in reading_names():
        data = tomllib.loads((MODEL_DIR / f"{n}.toml").read_text())
        assert data.get("status") in READING_STATUS, n
    used = set()
    for path in glob.glob("configs/*.toml") + glob.glob("configs/search/*.toml"):
        used |= set(load_config(path).walkers.unique("model"))
    assert {"walking", "walking-neural", "walking-neural-speed"} <= used
    status = {n: load_reading(n).status for n in reading_names()}
    # a config may run a reading by path (configs/friction/*.toml): its own status counts
    assert {n for n in used if load_reading(n).status != "live"} == set()
    assert sorted(n for n, s in status.items() if s == "history") == [
        "walking-contrast",
        "walking-near-seed",
        "walking-paper",
        "walking-robust",
    ]
    out = subprocess.run(
        [sys.executable, "-m", "pipeline.cli", "models", "--json"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert {r["name"]: r["status"] for r in json.loads(out.stdout)} == status
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\nstatus = "retired"\n')
    with pytest.raises(ReadingError, match=r"bad.toml: status: must be one of"):
        load_reading(bad)
