"""Perturbation kinds beside the push (sustained force, ankle impairment) and the neutral
band under them (`flexwalk neutral`). The neutral values' known answers (the centre of mass in
the air, level ground from other inputs) are in test_scenario.py."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from kernels import batch
from kernels.params import PARAM_INDEX, PI, load_reading
from kernels.validate import InputError
from pipeline.cli import main
from pipeline.stages.config import config_from_dict
from pipeline.tools.neutral import NeutralSettings, neutral_band

WALK = load_reading("walking")
N_STEPS = 3000  # 1.5 s at 5e-4 s


def _run(backend, exp: dict, params: dict | None = None, n: int = 1):
    s, d = batch.initial(WALK, n)
    p = batch.param_rows(WALK, n)
    for k, v in (params or {}).items():
        p[:, PARAM_INDEX[k]] = v
    e = batch.exp_rows(n, **exp)
    return backend.simulate(WALK, s, p, e, d, N_STEPS, 5e-4)[:2]


def test_a_sustained_force_is_a_push_that_never_ends(ti_backend):
    a = _run(ti_backend, {"sustained": 30.0, "onset": 0.4})
    b = _run(ti_backend, {"force": 30.0, "onset": 0.4, "duration": 1e9})
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    c = _run(ti_backend, {"onset": 0.4})
    assert not np.array_equal(a[0], c[0])


def test_gusts_longer_than_the_run_are_a_sustained_force_and_shorter_ones_are_not(ti_backend):
    """The gust kind (three code files: its axis rows, its experiment inputs, its term in
    `control.push_force`): a period longer than twice the run blows for all of it."""
    a = _run(ti_backend, {"gust": 30.0, "gust_period": 1e6, "onset": 0.4})
    b = _run(ti_backend, {"sustained": 30.0, "onset": 0.4})
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    c = _run(ti_backend, {"gust": 30.0, "gust_period": 0.3, "onset": 0.4})
    assert not np.array_equal(a[0], c[0])
    # half of each period on: the hip moves between the unpushed walker's and the sustained
    x0 = _run(ti_backend, {"onset": 0.4})[0][0, 0]
    assert x0 < c[0][0, 0] < a[0][0, 0]


def test_an_ankle_scale_from_t0_is_the_ankle_parameter(ti_backend):
    a = _run(ti_backend, {"ankle_a": 0.5, "ankle_b": 0.25, "onset": 0.0})
    b = _run(ti_backend, {}, {"alpha_l": 0.5, "alpha_r": 0.25})
    assert np.array_equal(a[0], b[0])
    # ended after ankle_duration: the same as the unperturbed walker before onset
    c = _run(ti_backend, {"ankle_a": 0.0, "onset": 0.5, "ankle_duration": 1e-9})
    assert np.array_equal(c[0], _run(ti_backend, {})[0])


@pytest.mark.parametrize(
    "axes, msg",
    [
        ({"ankle_side": "C"}, "axes.ankle_side: must be one of ['A', 'B', 'both'], got 'C'"),
        ({"ankle_scale": [-0.5]}, "axes.ankle_scale: must be >= 0"),
        ({"ankle_duration_s": [0.0]}, "axes.ankle_duration_s: must be > 0"),
        ({"sustained_force_N": ["nan"]}, "axes.sustained_force_N[0]: must be"),
    ],
)
def test_bad_perturbation_axes_name_the_field(axes, msg):
    with pytest.raises(InputError, match=msg.replace("[", r"\[").replace("]", r"\]")):
        config_from_dict({"axes": axes})


def test_perturbation_axes_reach_the_dataset(ti_backend, tmp_path):
    cfg = tmp_path / "p.toml"
    cfg.write_text(
        '[axes]\nsustained_force_N = [0.0, 60.0]\nankle_side = ["A", "both"]\n'
        "[settings]\nhorizon_s = 3.0\nwarmup_s = 6.0\n"
    )
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    import pandas as pd

    df = pd.read_parquet(tmp_path / "o").sort_values("walker_id")
    assert df.sustained_force_N.tolist() == [0.0, 0.0, 60.0, 60.0]
    assert df.ankle_side.tolist() == ["A", "both", "A", "both"]
    assert (df[df.sustained_force_N == 0].outcome == "walking").all()
    assert (df[df.sustained_force_N == 60].outcome == "fell_forward").all()
    assert not df[df.sustained_force_N == 60].settled.any()  # never retired early


def test_neutral_band_shifts_with_a_sustained_force(ti_backend):
    """The seed's 'surfacing of the neutral state': a tailwind lowers phi_f below the normal
    phi_c, and a phi_m inside the shifted band, held, rescues."""
    st = NeutralSettings(steady_s=10.0, n_scan=16, n_bisect=3)
    r = neutral_band(WALK, ti_backend, "sustained_force_N", [0.0, 20.0], st)
    still, wind = r["bands"]
    assert still["normal_walks"] and still["band_open_below"]
    assert wind["phi_f_over_pi"] < still["phi_f_over_pi"]
    assert not wind["normal_walks"]
    assert wind["rescue_rest_of_run"]["walks"]
    assert wind["rescue_rest_of_run"]["phi_m_over_pi"] < 0.05  # a more extended knee
    assert r["resolution_over_pi"] == pytest.approx(0.3 / 15 / 8)


def test_neutral_cli(capsys):
    assert main(["neutral", "--kind", "wind"]) == 2
    assert "--kind: must be one of" in capsys.readouterr().err
    assert main(["neutral", "--kind", "ankle_scale", "--sizes", "-1"]) == 2
    assert main(["neutral", "--sizes", "a,b"]) == 2
    assert main(["neutral", "--kind", "slope_rad", "--sizes", "0.5"]) == 2
    assert main(["neutral", "--sizes", "0", "--json", "--threads", "2"]) == 0
    r = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert r["kind"] == "sustained_force_N" and r["bands"][0]["normal_walks"]
    assert r["phi_normal_over_pi"] == pytest.approx(WALK.params.phi_normal / PI)


# --- a union of grids, and survival against each kind --------------------------------------


def test_a_union_of_grids_is_each_grid_in_turn():
    cfg = config_from_dict(
        {
            "axes": {"onset_phase": [0.0, 0.5], "phi_m_over_pi": [0.0, 0.05]},
            "grids": [{"sustained_force_N": [10.0, 20.0]}, {"ankle_scale": [0.5], "phi_m": [0.1]}],
        }
    )
    w = cfg.walkers
    assert w.n == 2 * 2 * 2 + 1 * 2 * 1
    assert w["sustained_force_N"].tolist() == [10.0, 20.0] * 4 + [0.0] * 2  # last axis fastest
    assert w["ankle_scale"].tolist() == [1.0] * 8 + [0.5] * 2
    assert w["phi_m"][-1] == 0.1  # the grid's own phi_m replaced [axes]'s phi_m_over_pi
    assert w.take(np.array([9, 0]))["onset_phase"].tolist() == [0.5, 0.0]
    with pytest.raises(InputError, match=r"grids\[1\]\.ankle_side: must be one of"):
        config_from_dict({"grids": [{}, {"ankle_side": "left"}]})


def _synthetic_kinds():
    """Walkers that survive a sustained force below a limit that grows as phi_m moves the
    right way (forward: smaller phi_m), and an ankle impairment below 0.5 + phi_m/pi."""
    import pandas as pd

    rows = []
    for pm in (0.0, 0.05, 0.08):
        for ph in np.linspace(0, 1, 8, endpoint=False):
            for f in (-40, -30, -20, -10, 0, 10, 20, 30, 40):
                lim = 20 + (200 * (0.05 - pm) if f > 0 else 200 * (pm - 0.05)) + 5 * ph
                rows.append(
                    {
                        "force_N": 0.0,
                        "sustained_force_N": float(f),
                        "ankle_scale": 1.0,
                        "phi_m_rad": pm * PI,
                        "window_s": 1e9,
                        "onset_phase": ph,
                        "outcome": "walking" if abs(f) < lim else "fell_forward",
                    }
                )
            for a in (1.0, 0.8, 0.6, 0.4, 0.2):
                rows.append(
                    {
                        "force_N": 0.0,
                        "sustained_force_N": 0.0,
                        "ankle_scale": a,
                        "phi_m_rad": pm * PI,
                        "window_s": 1e9,
                        "onset_phase": ph,
                        "outcome": "walking"
                        if 1 - a < 0.3 + 2 * pm + 0.05 * ph
                        else "fell_backward",
                    }
                )
    return pd.DataFrame(rows)


def test_best_modulation_finds_the_sign_of_the_strategy():
    from pipeline.analysis.perturbations import best_modulation, kind_of, size_estimates

    df = _synthetic_kinds()
    assert set(kind_of(df)) == {"sustained_force", "ankle_impairment", "none"}
    est = size_estimates(df)
    assert set(est.perturbation) == {"sustained_force", "ankle_impairment"}
    best = best_modulation(est, 0.05 * PI).set_index(["perturbation", "direction"])
    fwd, bwd = best.loc[("sustained_force", "forward")], best.loc[("sustained_force", "backward")]
    assert fwd.modulation_sign == -1 and fwd.best_phi_m_rad == 0.0 and fwd.gain > 5
    assert bwd.modulation_sign == 1 and bwd.best_phi_m_rad == pytest.approx(0.08 * PI)
    ank = best.loc[("ankle_impairment", "-")]
    assert ank.modulation_sign == 1 and ank.gain > 0


def test_a_curve_that_is_not_monotone_is_ranked_by_its_first_crossing():
    """A phi_m whose walkers mostly fall unperturbed and walk in a band of sizes (crossings
    at 0.5 and 79 N) has an extrapolated s50 of 212 N: it must not win as a 'gain'."""
    import pandas as pd

    from pipeline.analysis.perturbations import best_modulation, tolerated

    row = dict(perturbation="gust", size_unit="N", direction="backward", window_s=1e9)
    est = pd.DataFrame(
        [
            {
                **row,
                "phi_m_rad": 0.05 * PI,
                "s50": 53.75,
                "s50_ci_low": 52.5,
                "s50_ci_high": 55.0,
                "fit": "separated",
                "n_crossings": 1,
                "crossings": "53.75",
            },
            {
                **row,
                "phi_m_rad": 0.08 * PI,
                "s50": 211.7,
                "s50_ci_low": -np.inf,
                "s50_ci_high": 80.0,
                "fit": "logit",
                "n_crossings": 2,
                "crossings": "0.5;78.75",
            },
            {
                **row,
                "phi_m_rad": 0.0,
                "s50": np.nan,
                "s50_ci_low": 40.0,
                "s50_ci_high": np.inf,
                "fit": "all_walk",
                "n_crossings": 0,
                "crossings": "",
            },
        ]
    )
    assert tolerated(est).tolist() == [53.75, 0.5, 40.0]
    best = best_modulation(est, 0.05 * PI).iloc[0]
    assert best.best_phi_m_rad == 0.05 * PI and best.gain == 0.0 and not best.disjoint


def test_report_has_a_section_per_kind(tmp_path):
    from pipeline.stages.report import write_report

    df = _synthetic_kinds().assign(
        push_duration_s=0.5,
        model="walking",
        ankle_side="both",
        ankle_duration_s=1e9,
        walker_id=lambda d: range(len(d)),
    )
    df["t_fall_s"] = np.where(df.outcome == "walking", np.nan, 12.0)
    df["onset_s"] = 10.0
    res = tmp_path / "res"
    res.mkdir()
    from pipeline.stages import store

    store.write_part(res, 0, df, {"config_text": "# synthetic", "dt_s": 5e-4})
    from pipeline.stages.report.style import FONT_SIZES, MIN_FONT_PT, TEXT_OVERLAPS

    TEXT_OVERLAPS.clear()
    FONT_SIZES.clear()
    page = write_report(res, tmp_path / "rep").read_text()
    assert "One strategy against several perturbations" in page
    # the kinds' figures read at 10 pt, with no text on another or cut by the edge
    assert FONT_SIZES and {k: v for k, v in FONT_SIZES.items() if v < MIN_FONT_PT} == {}
    assert {k: v for k, v in TEXT_OVERLAPS.items() if v} == {}
    assert (tmp_path / "rep" / "kind_sustained_force.png").is_file()
    import pandas as pd

    th = pd.read_csv(tmp_path / "rep" / "thresholds.csv")
    assert {"perturbation", "size_unit", "size_50"} <= set(th.columns)
    assert set(th.perturbation) >= {"sustained_force", "ankle_impairment"}


# --- terrain ----------------------------------------------------------------------------------


def _foot_on_ramp(theta: float, along: float, into: float):
    """Kin and discrete state of a walker whose ankle A touched down on a ramp of angle
    `theta` at x = 2 m, then moved `along` the surface and `into` it (m), at rest."""
    from kernels import equations as eq
    from kernels.body import Kin, terrain
    from kernels.layout import EXP, D, initial_discrete

    e = list(batch.exp_rows(1, slope_x=1.0, slope_sin=np.sin(theta), slope_cos=np.cos(theta))[0])
    p = eq.ParamView(list(WALK.params.vector()))
    ax = 2.0
    ay = terrain(ax, e)
    t, n = np.array([np.cos(theta), np.sin(theta)]), np.array([-np.sin(theta), np.cos(theta)])
    foot = np.array([ax, ay]) + along * t - into * n
    # legs straight down to the foot: thigh and shank at the same angle
    x3 = 0.1
    q = [
        foot[0] - (p.l1 + p.l2) * np.sin(x3),
        foot[1] + (p.l1 + p.l2) * np.cos(x3),
        x3,
        x3,
        -0.2,
        -0.2,
    ]
    d = list(initial_discrete(q[0]))
    d[D["contact_a"]], d[D["ax_a"]], d[D["ay_a"]] = 1.0, ax, ay
    k = Kin(q, [0.0] * 6, p)
    return k, d, p, e, t, n, EXP


@pytest.mark.parametrize("theta", [0.0, 0.2, -0.25])
def test_contact_on_a_ramp_is_normal_and_tangential_to_it(theta):
    from kernels.body import ground_reaction

    k, d, p, e, t, n, _ = _foot_on_ramp(theta, along=0.0, into=0.004)
    f = np.array(ground_reaction(k, d, p, e)[:2])
    assert abs(f @ t) < 1e-9 * p.kg  # pressed into the surface: a normal force only
    assert f @ n == pytest.approx(p.kg * 0.004, rel=1e-9)
    k, d, p, e, t, n, _ = _foot_on_ramp(theta, along=0.003, into=0.004)
    f = np.array(ground_reaction(k, d, p, e)[:2])
    assert f @ t == pytest.approx(-p.kg * 0.003, rel=1e-9)  # friction along the surface
    k, d, p, e, t, n, _ = _foot_on_ramp(theta, along=0.0, into=-0.002)  # above the surface
    assert np.array(ground_reaction(k, d, p, e)).tolist() == [0.0, 0.0, 0.0, 0.0]


def test_seed_contact_rule_pushes_as_soon_as_the_ankle_is_below_the_ground():
    # R12's two rules: an ankle below the ground whose contact flag is not yet set (it went
    # below within the step) gets no force under "flag", and the normal force of its depth
    # under "seed", anchored where it is (so no friction yet); once flagged both agree
    from dataclasses import replace

    from kernels.body import ground_reaction
    from kernels.layout import D

    k, d, p, e, *_ = _foot_on_ramp(0.0, along=0.003, into=0.004)
    flagged = np.array(ground_reaction(k, d, p, e))
    seed_v = replace(WALK.variant, contact_force="seed")
    assert np.array_equal(np.array(ground_reaction(k, d, p, e, seed_v)), flagged)
    d[D["contact_a"]] = 0.0  # not flagged yet
    assert np.array(ground_reaction(k, d, p, e, WALK.variant)).tolist() == [0.0] * 4
    f = np.array(ground_reaction(k, d, p, e, seed_v))
    assert f[0] == 0.0 and f[1] == pytest.approx(p.kg * 0.004, rel=1e-9)
    k_up, d_up, *_ = _foot_on_ramp(0.0, along=0.0, into=-0.002)  # above: nothing either way
    d_up[D["contact_a"]] = 0.0
    assert np.array(ground_reaction(k_up, d_up, p, e, seed_v)).tolist() == [0.0] * 4


def test_slopes_and_steps_reach_the_dataset_and_the_walker(ti_backend, tmp_path):
    cfg = tmp_path / "t.toml"
    cfg.write_text(
        '[sweep]\nmodel = "walking"\n'
        "[axes]\nslope_rad = [-0.1, 0.0, 0.05]\n[settings]\nhorizon_s = 8.0\nwarmup_s = 6.0\n"
    )
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    import pandas as pd

    df = pd.read_parquet(tmp_path / "o").sort_values("slope_rad")
    assert df.outcome.tolist()[1:] == ["walking", "walking"]
    v = df.mean_speed_mps.tolist()
    assert v[2] < v[1]  # uphill is slower
    assert df.outcome.iloc[0] == "fell_forward"  # -0.1 rad downhill runs away
    bad = tmp_path / "bad.toml"
    bad.write_text("[axes]\nslope_rad = [0.5]\n")
    assert main(["sweep", str(bad), "--out", str(tmp_path / "b"), "--quiet"]) == 2


def test_edge_sensitivity_finds_an_edge_that_moves_with_dt_and_horizon(monkeypatch):
    """A synthetic walking rule whose edge sits at 0.06π, 0.001π higher at dt / 2 and
    0.002π lower over a 1.5x longer run: the sensitivity reports those shifts, and the
    supported resolution is the larger of them."""
    from pipeline.tools import neutral

    def edge(st):
        return (0.06 + (0.001 if st.dt < 5e-4 else 0) - (0.002 if st.steady_s > 20 else 0)) * PI

    def walks(reading, backend, kind, sizes, phis, st, phi_m=None, window=None):
        return np.asarray(phis) < edge(st)

    monkeypatch.setattr(neutral, "_walks", walks)
    st = neutral.NeutralSettings(sensitivity=True)
    r = neutral.neutral_band(WALK, None, "sustained_force_N", [0.0], st)
    b = r["bands"][0]
    assert b["phi_f_over_pi"] == pytest.approx(0.06, abs=2e-4)
    sens = b["edge_sensitivity"]["phi_f"]
    assert sens["shift_over_pi"]["dt_half"] == pytest.approx(0.001, abs=3e-4)
    assert sens["shift_over_pi"]["steady_x1.5"] == pytest.approx(-0.002, abs=3e-4)
    assert sens["supported_resolution_over_pi"] == pytest.approx(0.002, abs=3e-4)
    assert "phi_b" not in b["edge_sensitivity"]  # open below: no edge to measure


def test_continuation_follows_the_gait_past_where_a_start_from_rest_converges(ti_backend):
    from pipeline.stages.warmup import WarmupError, continued_warmup, run_warmup

    at = replace(WALK, params=replace(WALK.params, phi_normal=0.09 * PI))
    with pytest.raises(WarmupError, match="not necessarily the end"):
        run_warmup(at, ti_backend, 1e-4, 10.0, 0.5)
    w = continued_warmup(WALK, ti_backend, 1e-4, 0.09 * PI, 0.08 * PI, 10.0, 0.5)
    assert w.reading.params.phi_normal == 0.09 * PI
    assert 0.3 < w.step_s < 0.4 and w.speed > 0.8  # a steady gait at 0.09π
