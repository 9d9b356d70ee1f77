"""The one scenario (`pipeline.scenario`): every tool turns a walker's axis values into the
same kernel inputs, every walker of a dataset replays bit for bit, and the analysis pools
nothing the axis table does not say it may."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from kernels import batch
from kernels.blocks import policy
from kernels.body import centre_of_mass
from kernels.layout import EXP, EXP_DEFAULTS, FAR_M, S
from kernels.params import PARAM_INDEX, PI, ParamView, load_reading
from kernels.reference import simulate
from pipeline import axes, scenario
from pipeline.analysis.perturbations import KINDS, best_modulation, size_estimates
from pipeline.cli import build_parser, main
from pipeline.stages import store

ROOT = Path(__file__).resolve().parent.parent
WALK = load_reading("walking")


# -- the translation -------------------------------------------------------------------------


def test_every_axis_at_its_default_is_the_kernels_unperturbed_walker():
    """The defaults of the axis table feed the kernel's 'no perturbation' inputs: every
    per-walker input an axis feeds (`Axis.exp`, the list from `AXES`) is the kernel's
    default or does nothing at the default of the rest (a push's duration without a force,
    a window's φ_m at φ_normal, the speed policy's inputs under the window policy), so that
    the walker with every axis at its default runs, from an onset on, bit for bit as the
    kernel's own unperturbed walker."""
    cols = scenario.walker_columns({}, 3)
    p, e = scenario.kernel_inputs(WALK, cols, np.full(3, 10.0), x_onset=np.full(3, 2.0))
    fed = sorted({a.exp for a in axes.AXES if a.exp})
    inert = {"duration", "phi_m", "window", *(i.name for i in policy.SPEED.inputs)}
    for name in fed:
        if name not in inert:
            assert (e[:, EXP[name]] == EXP_DEFAULTS[name]).all(), name
    assert (e[:, EXP["slope_x"]] == FAR_M).all() and (e[:, EXP["step_x"]] == FAR_M).all()
    assert np.array_equal(p, batch.param_rows(WALK, 3))
    one = scenario.walker_columns({}, 1)
    _, e1 = scenario.kernel_inputs(WALK, one, np.full(1, 0.05), x_onset=np.zeros(1))
    # the kernel's own: nothing but an onset, and the same statistics window (after the push)
    own = batch.exp_rows(1, onset=0.05, t_stat=e1[0, EXP["t_stat"]])
    s0, d0 = batch.initial(WALK, 1)
    pr = batch.param_rows(WALK, 1)
    a = simulate(WALK, s0, pr, e1, d0, 800, 5e-4)
    b = simulate(WALK, s0, pr, own, d0, 800, 5e-4)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_each_axis_reaches_its_kernel_input():
    """Every `Axis.exp` gets the walker's value; params.* axes override their parameter."""
    n = 2
    values = {
        a.name: np.array([a.lo if np.isfinite(a.lo) else -0.3, 0.2])
        for a in axes.AXES
        if a.exp and a.kind != "model"
    }
    values["speed_gain_slow"] = np.array([0.4, 0.1])
    values["params.fb_gain"] = np.array([1.5, 2.0])
    cols = scenario.walker_columns(values, n)
    target = np.arange(24.0)  # the CPG reset's target (cpg_reset 0.2 needs one)
    with pytest.raises(ValueError, match="cpg_reset"):
        scenario.kernel_inputs(WALK, cols, np.zeros(n))
    p, e = scenario.kernel_inputs(WALK, cols, np.zeros(n), cpg_target=target)
    assert e[1, EXP["reset_v12"]] == 23.0
    for name, v in values.items():
        if name.startswith("params."):
            assert p[:, PARAM_INDEX["fb_gain"]].tolist() == v.tolist()
        else:
            assert e[:, EXP[axes.AXIS[name].exp]].tolist() == v.tolist(), name


def test_the_follow_rule_is_one_axis_field():
    assert [a.name for a in axes.AXES if a.follows] == ["speed_gain_slow"]
    cols = scenario.walker_columns({"speed_gain": [0.7, 0.7], "speed_gain_slow": [np.nan, 0.1]}, 2)
    assert cols["speed_gain_slow"].tolist() == [0.7, 0.1]


def test_derived_inputs_place_the_ankles_and_the_terrain():
    cols = scenario.walker_columns(
        {
            "ankle_scale": [0.5, 0.5, 0.5],
            "ankle_side": np.array(["A", "B", "both"], dtype=object),
            "slope_rad": [0.0, 0.1, 0.0],
            "step_height_m": [0.0, 0.0, 0.02],
        },
        3,
    )
    got = scenario.derived_inputs(cols, np.array([3.0, 4.0, 5.0]))
    assert got["ankle_a"].tolist() == [0.5, 1.0, 0.5]
    assert got["ankle_b"].tolist() == [1.0, 0.5, 0.5]
    assert got["slope_x"].tolist() == [FAR_M, 4.0, FAR_M]  # the ramp starts under the hip
    assert got["step_x"].tolist() == [FAR_M, FAR_M, 5.5] and got["step_h"].tolist()[2] == 0.02
    unknown = scenario.derived_inputs(cols, None)  # before onset: no terrain yet
    assert (unknown["slope_x"] == FAR_M).all() and (unknown["step_x"] >= FAR_M).all()


def _transients_and_lasting_kinds():
    return scenario.walker_columns(
        {
            "force_N": [40.0, 0.0, 0.0, 0.0, 0.0, 40.0],
            "window_s": [2.0, 2.0, 0.5, 0.5, 0.5, 0.5],
            "ankle_scale": [1.0, 0.5, 0.5, 1.0, 1.0, 1.0],
            "ankle_duration_s": [9.0, 3.0, 50.0, 9.0, 9.0, 9.0],
            "sustained_force_N": [0.0, 0.0, 0.0, 10.0, 0.0, 0.0],
            "push_duration_s": [0.5, 0.5, 0.5, 0.5, 0.5, 30.0],
            "terrain_sigma_m": [0.0, 0.0, 0.0, 0.0, 0.01, 0.0],
        },
        6,
    )


def test_early_exit_waits_for_every_window_that_ends_and_needs_a_cycle():
    cols = _transients_and_lasting_kinds()
    n = len(scenario.SETTLE_COORDS) + len(scenario.SETTLE_DISC)
    ref, inv = np.zeros((6, n)), np.ones((6, n))
    has = np.array([True, True, True, True, False, True])
    x = scenario.early_exit_inputs(cols, np.full(6, 1.0), 0.05, 3, ref, inv, has)
    # the window, the ankle changes (even one that ends after the horizon, 50 s), the 30 s
    # push: the walkers settle on their condition's own cycle once every transient is over
    assert x["settle_from"].tolist() == [3.0, 4.0, 51.0, 1.5, 1.5, 31.0]
    assert x["settle_eps"].tolist() == [0.05, 0.05, 0.05, 0.05, 0.0, 0.05]


def test_a_walkers_condition_is_what_outlasts_the_horizon():
    cols = _transients_and_lasting_kinds()
    cols["ankle_duration_s"][2] = 1e9  # the rest of the run
    c = scenario.persistent(cols)
    # the pushes of 0.5 s and 30 s, the 2 s window and the 3 s ankle change end
    assert c["force_N"].tolist() == [0.0] * 6
    assert c["push_duration_s"].tolist() == [0.5] * 6
    assert c["ankle_scale"].tolist() == [1.0, 1.0, 0.5, 1.0, 1.0, 1.0]
    assert c["ankle_duration_s"][2] == 1e9
    assert (c["window_s"] == 2.0).all() and (c["phi_m"] == cols["phi_m"][0]).all()
    assert c["sustained_force_N"].tolist() == [0.0, 0.0, 0.0, 10.0, 0.0, 0.0]
    assert (c["onset_phase"] == 0.0).all()
    held = scenario.walker_columns({"phi_m": [0.0, 0.0], "window_s": [2.0, 1e9]}, 2)
    h = scenario.persistent(held)  # phi_m held for the run is the walker's condition
    assert h["phi_m"].tolist() == [scenario.AXIS["phi_m"].default, 0.0]
    assert h["window_s"].tolist() == [2.0, 1e9]
    assert scenario.aperiodic(cols).tolist() == [False] * 4 + [True, False]
    slope = scenario.walker_columns({"slope_rad": [0.0, 0.04]}, 2)
    assert scenario.drifting(slope)["x2"].tolist() == [False, True]


# -- the physics the neutral values must leave alone (known answers, not self-comparisons) --


def _in_the_air(b, exp: dict, n_steps: int = 600, dt: float = 5e-4):
    """A walker lifted 3 m (no ground contact) from the reading's start: (the centre of
    mass's x displacement beyond its start velocity's, in m; the time simulated, s)."""
    s, d = batch.initial(WALK, 1)
    s[:, S["x2"]] = 3.0
    p, e = batch.param_rows(WALK, 1), batch.exp_rows(1, **exp)

    def com(state):
        q = [state[:, S[f"x{i}"]] for i in range(1, 7)]
        qd = [state[:, S[f"dx{i}"]] for i in range(1, 7)]
        x, _, vx, _ = centre_of_mass(q, ParamView(p.T), qd)
        return float(x[0]), float(vx[0])

    (x0, v0), t = com(s), n_steps * dt
    s1, _, _ = b.simulate(WALK, s, p, e, d, n_steps, dt, h_fall=0.0)
    return com(s1)[0] - x0 - v0 * t, t


M = sum(getattr(WALK.params, f"m{i}") for i in range(1, 6))  # kg


def test_in_the_air_only_the_external_forces_move_the_centre_of_mass(ti_backend):
    """Newton: M X'' = F. With no ground contact the neurons' and joints' torques are
    internal, so the whole-body centre of mass moves only by the push and the sustained
    force (and not at all at their neutral values: a phantom force fails this)."""
    dx, t = _in_the_air(ti_backend, {})
    assert abs(dx) < 2e-6  # RK4's error at dt 5e-4 (3e-7 m; 5e-9 m at 2.5e-4); 1 N: 6e-4 m
    dx, t = _in_the_air(ti_backend, {"sustained": 30.0, "onset": 0.0})
    assert dx == pytest.approx(30.0 * t**2 / (2 * M), abs=2e-6)
    dx, t = _in_the_air(ti_backend, {"force": -40.0, "onset": 0.0, "duration": 0.1})
    assert dx == pytest.approx(-40.0 / (2 * M) * (0.1**2 + 2 * 0.1 * (t - 0.1)), abs=2e-6)


def _run(backend, exp: dict, n_steps: int = 3000):
    s, d = batch.initial(WALK, 1)
    e = batch.exp_rows(1, **exp)
    return backend.simulate(WALK, s, batch.param_rows(WALK, 1), e, d, n_steps, 5e-4)[:2]


def test_a_flat_ramp_and_a_zero_step_are_level_ground(ti_backend):
    """Other inputs, the same ground: a ramp of slope 0 from 0.5 m and a step of 0 m at
    0.3 m leave every walker bitwise where level ground does; a real ramp does not."""
    push = {"force": 40.0, "onset": 0.3, "duration": 0.5}
    flat = {
        **push,
        "slope_x": 0.5,
        "slope_sin": 0.0,
        "slope_cos": 1.0,
        "step_x": 0.3,
        "step_h": 0.0,
    }
    assert not np.array_equal(batch.exp_rows(1, **push), batch.exp_rows(1, **flat))
    a, b = _run(ti_backend, push), _run(ti_backend, flat)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    c = _run(
        ti_backend, {**push, "slope_x": 0.5, "slope_sin": np.sin(0.05), "slope_cos": np.cos(0.05)}
    )
    assert not np.array_equal(a[0], c[0])


# -- the analysis pools nothing ------------------------------------------------------------


def test_kinds_and_neutral_kinds_come_from_the_axis_table():
    from pipeline.tools.neutral import KINDS as NEUTRAL

    assert [k.column for k in KINDS] == [a.column for a in axes.AXES if a.perturbation]
    assert set(NEUTRAL) == {
        "sustained_force_N",
        "gust_force_N",
        "ankle_scale",
        "slope_rad",
        "step_height_m",
        "terrain_sigma_m",
        "patch_length_m",
    }


def test_a_params_axis_and_a_time_constant_are_conditions_not_pooled():
    """2 gains x 2 time constants x sustained forces x 4 phases: four s50 rows a side."""
    rows = []
    for gain in (1.0, 2.0):
        for tau in (0.0, 0.5):
            for f in (0.0, 10.0, 20.0, 40.0, -10.0, -20.0, -40.0):
                for ph in (0.0, 0.25, 0.5, 0.75):
                    walks = abs(f) < 15 * gain + 10 * tau + 5 * ph
                    rows.append(
                        {
                            "force_N": 0.0,
                            "onset_phase": ph,
                            "push_duration_s": 0.5,
                            "phi_m_rad": 0.05 * PI,
                            "window_s": 2.0,
                            "model": "walking",
                            "sustained_force_N": f,
                            "ankle_scale": 1.0,
                            "ankle_side": "both",
                            "ankle_duration_s": 1e9,
                            "slope_rad": 0.0,
                            "step_height_m": 0.0,
                            "step_distance_m": 0.5,
                            "phi_c_policy": "window",
                            "speed_gain": 0.0,
                            "speed_gain_slow": 0.0,
                            "speed_tau_s": tau,
                            "v_ref_mps": 0.0,
                            "phi_c_min_rad": -0.1 * PI,
                            "phi_c_max_rad": 0.085 * PI,
                            "params.fb_gain": gain,
                            "outcome": "walking" if walks else "fell_forward",
                        }
                    )
    est = size_estimates(pd.DataFrame(rows))
    est = est[est.perturbation == "sustained_force"]
    assert len(est) == 8  # 2 gains x 2 taus x 2 directions
    assert set(est["params.fb_gain"]) == {1.0, 2.0} and set(est.speed_tau_s) == {0.0, 0.5}
    assert (est.groupby(["params.fb_gain", "speed_tau_s"]).size() == 2).all()
    # the best-phi_m table keeps them apart too (it pooled everything but the window, the
    # model and the ankle side before: one row a side here, two gust periods alike)
    modulated = est.assign(phi_m_rad=0.08 * PI, s50=est.s50 + 1.0)
    best = best_modulation(pd.concat([est, modulated], ignore_index=True), 0.05 * PI)
    assert len(best) == 8 and set(best["params.fb_gain"]) == {1.0, 2.0}
    assert (best.gain == 1.0).all() and (best.modulation_sign == 1).all()


# -- the command line ------------------------------------------------------------------------


def _simulate_flags() -> set[str]:
    ap = build_parser()
    sub = next(a for a in ap._actions if a.dest == "cmd")
    return {o for act in sub.choices["simulate"]._actions for o in act.option_strings}


def test_every_axis_is_a_simulate_flag_named_after_it():
    flags = _simulate_flags()
    for a in axes.AXES:
        if a.name != "model":
            assert "--" + a.name.replace("_", "-") in flags, a.name
    assert {"--param", "--force", "--window", "--onset"} <= flags  # and the short aliases


@pytest.mark.parametrize(
    "argv, msg",
    [
        (["--param", "nope=1"], "'nope' is not a model parameter"),
        (["--param", "fb_gain"], "must be NAME=VALUE"),
        (["--slope-rad", "0.5"], "--slope-rad: must be in [-0.3, 0.3]"),
        (["--ankle-side", "C"], "invalid choice"),
    ],
)
def test_bad_simulate_values_name_the_flag(argv, msg, capsys):
    assert main(["simulate", *argv]) == 2
    assert msg in capsys.readouterr().err


# -- simulate = sweep = replay, bit for bit --------------------------------------------------

KINDS_TOML = """
[sweep]
name = "kinds"
model = "walking"
[axes]
"params.m1" = [48.0]
[[grids]]
force_N = [-60.0, 40.0]
onset_phase = [0.37]
phi_m = ["0pi"]
[[grids]]
slope_rad = [0.05]
onset_phase = [0.2]
[[grids]]
step_height_m = [-0.03]
onset_phase = [0.6]
[[grids]]
ankle_scale = [0.5]
ankle_side = ["A"]
ankle_duration_s = [1.0]
onset_phase = [0.1]
[[grids]]
sustained_force_N = [15.0]
phi_c_policy = "speed"
speed_gain = [1.2]
speed_tau_s = [0.2]
onset_phase = [0.3]
[[grids]]
"params.m1" = [52.0]
force_N = [30.0]
onset_phase = [0.5]
[[grids]]
terrain_sigma_m = [0.01]
terrain_seed = [3.0]
onset_phase = [0.45]
[[grids]]
gust_force_N = [-40.0]
gust_period_s = [0.5]
onset_phase = [0.7]
[settings]
horizon_s = 4.0
warmup_s = 6.0
chunk_size = 4
fig3_traces = false
"""


@pytest.fixture(scope="module")
def kinds_dataset(tmp_path_factory):
    d = tmp_path_factory.mktemp("kinds")
    (d / "kinds.toml").write_text(KINDS_TOML)
    assert (
        main(["sweep", str(d / "kinds.toml"), "--out", str(d / "o"), "--quiet", "--threads", "2"])
        == 0
    )
    return d / "o"


def test_every_walker_of_every_kind_replays_bit_for_bit(kinds_dataset, ti_backend):
    from pipeline.tools.replay import differences, replay, walker_row

    df = pd.read_parquet(kinds_dataset)
    assert len(df) == 9 and df.outcome.nunique() > 1
    assert (df.gust_force_N != 0).sum() == 1  # the gusts replay too
    assert (df.terrain_sigma_m > 0).sum() == 1  # rough ground shares a chunk with a level walker
    for wid in df.walker_id:
        got, _ = replay(kinds_dataset, int(wid), ti_backend)
        assert differences(got, walker_row(kinds_dataset, int(wid))) == [], wid
        other = got.copy()
        other.loc[0, "distance_m"] = np.nextafter(other.distance_m.iloc[0], np.inf)
        assert differences(other, walker_row(kinds_dataset, int(wid)))  # one ulp shows


def test_replay_json_and_trace(kinds_dataset, tmp_path, capsys):
    assert (
        main(["replay", str(kinds_dataset), "5", "--json", "--trace", str(tmp_path / "t.parquet")])
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    row = pd.read_parquet(kinds_dataset).set_index("walker_id").loc[5]
    assert out["matches_dataset"] and out["distance_m"] == row.distance_m
    assert out["outcome"] == row.outcome and out["sustained_force_N"] == 15.0
    tr = pd.read_parquet(tmp_path / "t.parquet")
    assert tr.t_s.iloc[0] >= row.onset_s and tr.v_filt_mps.notna().all()
    assert main(["replay", str(kinds_dataset), "99"]) == 2


def _same(a, b) -> bool:
    """Equal bit for bit, a None (JSON's NaN) equal to NaN."""
    return (a is None and np.isnan(b)) or a == b


def test_simulate_from_t0_is_the_sweeps_walker(kinds_dataset, ti_backend):
    """Cold from t = 0 with the walker's axis values and onset phase, `simulate` reaches the
    dataset's outcome, end time and distance bit for bit, for every kind, the speed policy
    and a params.* axis (which, as in the sweep, takes effect at the onset)."""
    from pipeline.stages.trace import simulate_one
    from pipeline.tools.replay import walker_values

    df = pd.read_parquet(kinds_dataset)
    prov = store.provenance(kinds_dataset)
    for _, row in df.iterrows():
        if row.settled:  # retired early by the sweep; simulate runs to the end
            continue
        values = {k: v[0] for k, v in walker_values(row).items() if k != "model"}
        s, _ = simulate_one(
            WALK,
            ti_backend,
            t_end=row.onset_s + prov["horizon_s"],
            values=values,
            transient_s=0.0,
            warmup_s=prov["warmup_s"],
            full_trace=False,
        )
        assert s["outcome"] == row.outcome and s["t_end_s"] == row.t_end_s, row.walker_id
        assert s["distance_m"] == row.distance_m, row.walker_id
        # the step sums are the walker's own after its push, in both (not the warm-up's)
        assert s["n_steps"] == row.n_steps and _same(s["step_period_s"], row.step_period_s)
        assert _same(s["knee_angle_at_bsp_rad"], row.knee_at_bsp_mean_rad)
        assert _same(s["mean_speed_mps"], row.mean_speed_mps), row.walker_id


# -- one owner -------------------------------------------------------------------------------

# modules allowed to name axes in code: the table, the translation, and the config reader
OWNERS = ("axes/", "scenario.py", "stages/config.py", "stages/axis_values.py")
# axis-name literals elsewhere in pipeline/ at this commit: they may only go down
LITERAL_BUDGET = json.loads((ROOT / "tests" / "data" / "axis_literals.json").read_text())


USES = ("literal", "attribute", "keyword")  # "force_N", df.force_N, f(force_N=...)


def axis_uses() -> dict[str, dict[str, int]]:
    """Per pipeline/ module outside the owners: how often it names an axis, as a string
    constant, an attribute (a column read as ``df.force_N``) or a keyword argument."""
    names = ({a.name for a in axes.AXES} | {a.column for a in axes.AXES}) - {"model"}  # a word too
    out = {}
    for f in sorted((ROOT / "pipeline").rglob("*.py")):
        rel = str(f.relative_to(ROOT / "pipeline"))
        if rel.startswith(OWNERS):
            continue
        n = dict.fromkeys(USES, 0)
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Constant) and node.value in names:
                n["literal"] += 1
            elif isinstance(node, ast.Attribute) and node.attr in names:
                n["attribute"] += 1
            elif isinstance(node, ast.keyword) and node.arg in names:
                n["keyword"] += 1
        if any(n.values()):
            out[rel] = {k: v for k, v in n.items() if v}
    return out


def test_axis_names_are_written_only_in_their_owners():
    """Literals, attributes and keywords: none may grow past this commit's count."""
    got = axis_uses()
    grown = {
        (k, use): (v, LITERAL_BUDGET.get(k, {}).get(use, 0))
        for k, n in got.items()
        for use, v in n.items()
        if v > LITERAL_BUDGET.get(k, {}).get(use, 0)
    }
    assert not grown, f"axis names outside the owners grew ((file, use): now, budget): {grown}"
    for owner in ("stages/run.py", "tools/replay.py"):  # the sweep and replay: none left
        assert owner not in got, owner
