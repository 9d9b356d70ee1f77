"""Early exit: a walker back on the limit cycle is retired as walking, and the outcomes equal
the full-horizon ones."""

from dataclasses import replace

import numpy as np

from kernels import batch
from kernels.layout import SETTLE_COORDS, DiscView
from kernels.params import load_reading
from pipeline.stages import store
from pipeline.stages.config import config_from_dict
from pipeline.stages.sweep import run_sweep
from pipeline.stages.warmup import run_warmup

SMALL = {
    "axes": {
        "force_N": [-150.0, -60.0, 0.0, 30.0, 45.0, 90.0],
        "onset_phase": {"count": 4},
        "phi_m_over_pi": [0.0, 0.05, 0.08],
    },
    "settings": {"horizon_s": 8.0, "warmup_s": 6.0, "fig3_traces": False},
}


def test_early_exit_agrees_with_the_full_horizon(tmp_path, ti_backend):
    cfg = config_from_dict(SMALL)
    assert cfg.settings.early_exit  # on by default
    full = replace(cfg, settings=replace(cfg.settings, early_exit=False), text="full")
    a = run_sweep(cfg, tmp_path / "ee", ti_backend, quiet=True)
    b = run_sweep(full, tmp_path / "full", ti_backend, quiet=True)
    ee, ref = store.read_dataset(tmp_path / "ee"), store.read_dataset(tmp_path / "full")
    assert (ee.outcome.astype(str) == ref.outcome.astype(str)).all()
    assert (ee.recovered == ref.recovered).all()
    walking = ref.outcome == "walking"
    assert walking.any() and (~walking).any()  # both kinds: the comparison has teeth
    assert ee.settled[walking].mean() > 0.9 and not ee.settled[~walking].any()
    assert (ee.t_end_s[ee.settled] < ref.t_end_s[ee.settled] - 1.0).all()  # retired early
    assert not ref.settled.any()
    assert a["walkers"] == b["walkers"]


def test_settling_needs_the_cycle_and_k_close_strides(ti_backend):
    """An unpushed walker settles at its k-th leg A touchdown after settle_from; the same
    walker compared with a wrong section state never does."""
    r = load_reading("walking")
    w = run_warmup(r, ti_backend, 5e-4, 6.0, 0.5)
    ref, inv = w.section()
    s, d, onset = w.snapshot(np.zeros(2))
    good = {f"ref_{n}": ref[k] for k, n in enumerate(SETTLE_COORDS)}
    bad = {**good, "ref_x2": ref[0] + 0.05}  # 5 cm off in hip height: far in scaled units
    e = batch.exp_rows(
        2,
        onset=onset,
        settle_from=onset[0] + 0.1,
        settle_eps=0.05,
        settle_k=3.0,
        **{f"inv_{n}": inv[k] for k, n in enumerate(SETTLE_COORDS)},
    )
    for n in SETTLE_COORDS:
        e[0, batch.layout.EXP[f"ref_{n}"]] = good[f"ref_{n}"]
        e[1, batch.layout.EXP[f"ref_{n}"]] = bad[f"ref_{n}"]
    _, d1, _ = ti_backend.simulate(r, s, batch.param_rows(r, 2), e, d, 8000, 5e-4)
    dv = DiscView(d1)
    assert dv.settled[0] == 1 and dv.settled[1] == 0
    assert dv.t[0] < onset[0] + 0.1 + 3 * w.stride_s + 0.05  # at the third touchdown
    assert dv.last_dist[0] < 0.05 < dv.last_dist[1]


MIXED = {
    "sweep": {"model": "walking-neural"},
    "axes": {"onset_phase": {"count": 2}},
    "grids": [
        {"force_N": [60.0], "phi_m_over_pi": [0.0]},
        {"sustained_force_N": [-20.0, 10.0]},
        {"ankle_scale": [0.6], "ankle_side": "both", "ankle_duration_s": [1e9]},
        {"slope_rad": [0.04]},
        {"phi_c_policy": "speed", "speed_gain": [1.23], "force_N": [0.0, 60.0]},
        {"terrain_sigma_m": [0.004]},
    ],
    "settings": {"horizon_s": 12.0, "warmup_s": 6.0, "fig3_traces": False, "chunk_size": 7},
}


def test_every_kind_settles_on_its_own_cycle_and_agrees_with_the_full_horizon(tmp_path, ti_backend):
    """Walkers of lasting kinds (a sustained force, an ankle changed for good, a ramp, the
    speed policy) are retired on their condition's own limit cycle; rough ground never is;
    outcomes and `recovered` equal the full run's, chunk by chunk."""
    from pipeline.analysis.perturbations import kind_of

    cfg = config_from_dict(MIXED)
    full = replace(cfg, settings=replace(cfg.settings, early_exit=False), text="full")
    run_sweep(cfg, tmp_path / "ee", ti_backend, quiet=True)
    run_sweep(full, tmp_path / "full", ti_backend, quiet=True)
    ee, ref = store.read_dataset(tmp_path / "ee"), store.read_dataset(tmp_path / "full")
    assert (ee.outcome.astype(str) == ref.outcome.astype(str)).all()
    assert (ee.recovered == ref.recovered).all()
    kind = kind_of(ee).astype(str)
    lasting = kind.isin(["sustained_force", "ankle_impairment", "slope"]) | (
        ee.phi_c_policy == "speed"
    )
    assert ee.settled[lasting].sum() >= 4  # compared with the reading's cycle, none did
    assert not ee.settled[kind == "rough_terrain"].any()
    saved = (ref.t_end_s - ee.t_end_s)[ee.settled]
    assert (saved > 1.0).all()


def test_a_lasting_condition_has_its_own_cycle_and_the_unperturbed_the_warmups(ti_backend):
    from pipeline import scenario
    from pipeline.stages import conditions

    w = run_warmup(load_reading("walking-neural"), ti_backend, 5e-4, 6.0, 0.5)
    cols = scenario.walker_columns(
        {
            "force_N": [80.0, 0.0, 0.0, 0.0],
            "sustained_force_N": [0.0, -20.0, -20.0, 0.0],
            "onset_phase": [0.3, 0.0, 0.5, 0.0],
            "terrain_sigma_m": [0.0, 0.0, 0.0, 0.004],
        },
        4,
    )
    c = conditions.walker_cycles(w, cols, 5.0, ti_backend, 0.5, settle_s=15.0)
    ref, inv = conditions.base_scales(w, False)
    assert np.array_equal(c.ref[0], ref) and np.array_equal(c.inv[0], inv)  # a push ends
    assert c.step_s[0] == w.step_s and c.condition[0] == 0
    # one condition for both phases of the sustained force, away from the reading's cycle
    assert c.condition[1] == c.condition[2] != 0 and c.has_cycle[1]
    assert np.max(np.abs(c.ref[1] - ref) * inv) > 0.05
    assert abs(c.step_s[1] - w.step_s) > 1e-4
    assert not c.has_cycle[3]  # rough ground has none
