"""Global sensitivity (`pipeline.analysis.sensitivity`, `flexwalk sensitivity`): the SALib
code path on functions with known indices, a factor that nothing reads, undefined points,
and the model through the CLI, resumed."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipeline.analysis.sensitivity import Design, indices, sample

PI = np.pi


def _run(d: Design, f) -> pd.DataFrame:
    x = sample(d)
    return indices(d, x, pd.DataFrame({"y": f(x)})).set_index("factor")


def test_ishigami_sobol_indices_are_the_known_ones():
    """Ishigami (a = 7, b = 0.1) on [-pi, pi]^3: S1 = 0.314, 0.442, 0; ST = 0.558, 0.442,
    0.244 (Homma & Saltelli 1996), each within its bootstrap interval (widened by 0.03 for
    the finite sample, N = 2048)."""
    from SALib.test_functions import Ishigami

    d = Design(("x1", "x2", "x3"), ((-PI, PI),) * 3, "sobol", 2048, seed=3)
    r = _run(d, Ishigami.evaluate)
    for name, s1, st in (("x1", 0.3139, 0.5576), ("x2", 0.4424, 0.4424), ("x3", 0.0, 0.2437)):
        row = r.loc[name]
        assert row.S1_ci_low - 0.03 <= s1 <= row.S1_ci_high + 0.03, (name, row.S1)
        assert row.ST_ci_low - 0.03 <= st <= row.ST_ci_high + 0.03, (name, row.ST)


def test_a_linear_function_has_its_coefficients_as_morris_mu_star_and_a_dummy_none():
    """y = 2 x1 - x2 (x3 read by nothing) on [0, 1]^3: every elementary effect is the
    coefficient, so mu* = 2, 1, 0 exactly, sigma = 0, and mu keeps the sign."""
    d = Design(("x1", "x2", "x3"), ((0.0, 1.0),) * 3, "morris", 20, levels=4, seed=5)
    r = _run(d, lambda x: 2 * x[:, 0] - x[:, 1])
    assert r.mu_star.tolist() == pytest.approx([2.0, 1.0, 0.0], abs=1e-12)
    assert r.mu.tolist() == pytest.approx([2.0, -1.0, 0.0], abs=1e-12)
    assert r.sigma.tolist() == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)
    s = _run(Design(d.names, d.bounds, "sobol", 1024, seed=5), lambda x: 2 * x[:, 0] - x[:, 1])
    assert s.S1.tolist() == pytest.approx([0.8, 0.2, 0.0], abs=0.05)  # a_i^2 / sum a^2


def test_the_effects_path_is_salibs_on_complete_data():
    """With every point defined SALib's analyze is used; the elementary-effects path the
    tool takes where points are missing gives the same mu, mu* and sigma on the same data
    (Ishigami, 30 trajectories)."""
    from SALib.test_functions import Ishigami

    from pipeline.analysis.sensitivity import _morris, _morris_pairs

    d = Design(("x1", "x2", "x3"), ((-PI, PI),) * 3, "morris", 30, seed=4)
    x = sample(d)
    y = Ishigami.evaluate(x)
    a, b = _morris(d, x, y), _morris_pairs(d, x, y)
    for n in d.names:
        for key in ("mu", "mu_star", "sigma"):
            assert b[n][key] == pytest.approx(a[n][key], rel=1e-9, abs=1e-12), (n, key)


def test_an_undefined_point_drops_its_effects_and_is_counted():
    """Morris: a NaN output (a point that does not walk) drops the two elementary effects it
    enters, and n_used says how many each factor kept; Sobol' gives no index rather than a
    wrong one."""
    d = Design(("x1", "x2"), ((0.0, 1.0),) * 2, "morris", 10, seed=2)
    x = sample(d)
    y = x[:, 0] * 3.0
    y[4] = np.nan  # in the second trajectory (3 points each)
    r = indices(d, x, pd.DataFrame({"y": y})).set_index("factor")
    assert (r.n_used == 9).all() and (r.n_of == 10).all()
    assert r.n_effects.tolist() == [9, 9]  # each factor lost the one effect the NaN entered
    assert r.loc["x1", "mu_star"] == pytest.approx(3.0)
    ds = Design(d.names, d.bounds, "sobol", 64, seed=2)
    xs = sample(ds)
    ys = xs[:, 0].copy()
    ys[0] = np.nan
    s = indices(ds, xs, pd.DataFrame({"y": ys}))
    # Saltelli's estimator needs every point: S1 from the defined ones (RBD-FAST), no ST
    s = s.set_index("factor")
    assert (s.estimator == "rbd-fast (defined points)").all() and s.ST.isna().all()
    assert (s.n_used == len(xs) - 1).all()
    assert s.loc["x1", "S1"] == pytest.approx(1.0, abs=0.1)  # y = x1: all its variance
    assert s.loc["x2", "S1"] == pytest.approx(0.0, abs=0.1)


SMALL = """
[sensitivity]
name = "small"
model = "walking-neural"
method = "morris"
samples = 2
phases = 2

[sensitivity.factors]
"params.tau_p" = "±10 %"
"params.gate_off_delay" = "±50 %"

[settings]
horizon_s = 3.0
warmup_s = 6.0
"""


def test_the_model_through_the_cli_resumed_and_a_factor_it_never_reads(tmp_path, ti_backend):
    """Two factors, 2 Morris trajectories (6 points, each warmed up on its own constants):
    gate_off_delay, which the neural gate of walking-neural never reads (it times the
    kinematic latches), has mu* = 0 on every output; tau_p (the CPG's adaptation time)
    moves the gait. A half-finished analysis (a part of its sweep lost) resumed gives the
    same indices, bit for bit."""
    from pipeline.cli import main

    cfg = tmp_path / "s.toml"
    cfg.write_text(SMALL)
    out = tmp_path / "out"
    assert main(["sensitivity", str(cfg), "--out", str(out), "--quiet"]) == 0
    res = pd.read_csv(out / "sensitivity.csv")
    assert set(res.output) >= {"walks", "speed_mps", "p_walk: forward, unmodulated"}
    unread = res[res.factor == "params.gate_off_delay"]
    assert unread.mu_star.notna().all() and (unread.mu_star == 0).all()
    read = res[(res.factor == "params.tau_p") & (res.output == "speed_mps")]
    assert float(read.mu_star.iloc[0]) > 0
    assert len(pd.read_csv(out / "points.csv")) == 6 and (out / "sensitivity.png").is_file()
    page = (out / "index.html").read_text()  # the study's page: what the result depends on
    assert "What the result depends on" in page and "params.tau_p" in page
    first = (out / "sensitivity.csv").read_bytes()
    part = sorted((out / "dataset").glob("part-*.parquet"))[-1]
    part.unlink()  # half finished: the resume recomputes the lost part
    assert main(["sensitivity", str(cfg), "--out", str(out), "--quiet"]) == 0
    assert (out / "sensitivity.csv").read_bytes() == first


def _refused(tmp_path, capsys, text: str, msg: str) -> None:
    """The config `text` exits 2 naming its file and `msg`, no traceback, nothing written."""
    from pipeline.cli import main

    cfg = tmp_path / "s.toml"
    cfg.write_text(text)
    assert main(["sensitivity", str(cfg), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert msg in err and "Traceback" not in err and str(cfg) in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("factors", "msg"),
    [
        ('"params.tau_p" = "10 %"', 'a range is "±r %" or [low, high]'),
        ('"params.nonesuch" = "±10 %"', "factors.params.nonesuch"),
        ('"force_N" = "±10 %"', "a factor is a params.* or weights.* name"),
        ('"params.tau_p" = [0.3, 0.2]', "needs low < high"),
    ],
)
def test_a_bad_factor_names_its_field(tmp_path, capsys, factors, msg):
    head = SMALL.split("[sensitivity.factors]")[0]
    _refused(tmp_path, capsys, head + "[sensitivity.factors]\n" + factors, msg)


def _search_rows(model: str, f0: dict[tuple[int, float], float], phases: int = 4) -> pd.DataFrame:
    """An adaptive search's rows for one point: at each (direction sign, phi_m / pi) the
    walker walks where |F| is below f0 at every phase (a sharp boundary)."""
    rows = []
    for (sign, pm), edge in f0.items():
        for f in np.linspace(0.0, 200.0, 21):
            for ph in np.arange(phases) / phases:
                walks = f < edge
                rows.append((model, sign * f, pm * PI, ph, "walking" if walks else "fell"))
    cols = ["model", "force_N", "phi_m_rad", "onset_phase", "outcome"]
    return pd.DataFrame(rows, columns=cols)


def test_f50_and_the_rescue_factor_come_from_each_points_search():
    """Each point's f50 per condition is its own survival boundary (here sharp, between two
    tested forces 10 N apart: the midpoint), the rescue factor the ratio of the modulated to
    the unmodulated f50; a condition that topples the unpushed walker has f50 0 (no push
    survived), and a rescue over an f50 of 0 is undefined (NaN), not infinite."""
    from pipeline.tools.sensitivity_outputs import F50, f50_and_rescue

    a = {(1, 0.05): 25.0, (1, 0.0): 105.0, (-1, 0.05): 115.0, (-1, 0.08): 135.0}
    b = {(1, 0.05): 5.0, (1, 0.0): 55.0, (-1, 0.05): 95.0, (-1, 0.08): -1.0}
    c = {(1, 0.05): -1.0, (1, 0.0): 55.0, (-1, 0.05): -1.0, (-1, 0.08): 135.0}
    pts = {"a.toml": a, "b.toml": b, "c.toml": c}
    df = pd.concat([_search_rows(m, f0) for m, f0 in pts.items()], ignore_index=True)
    out = pd.DataFrame(index=range(3), columns=list(F50), dtype=float)
    f50_and_rescue(out, df, list(pts))
    assert out.loc[0, list(F50)].tolist() == pytest.approx([25.0, 105.0, 115.0, 135.0])
    assert out.loc[0, "rescue: forward"] == pytest.approx(105.0 / 25.0)
    assert out.loc[0, "rescue: backward"] == pytest.approx(135.0 / 115.0)
    assert out.loc[1, list(F50)].tolist() == pytest.approx([5.0, 55.0, 95.0, 0.0])
    assert out.loc[1, "rescue: forward"] == pytest.approx(11.0)
    assert out.loc[1, "rescue: backward"] == 0.0  # the modulation alone topples it
    assert out.loc[2, list(F50)].tolist() == pytest.approx([0.0, 55.0, 0.0, 135.0])
    assert out.loc[2, ["rescue: forward", "rescue: backward"]].isna().all()


@pytest.mark.parametrize(
    ("search", "msg"),
    [
        ("nonesuch = 1", "search.nonesuch: unknown key"),
        ("max_N = -5", "search.max_N: must be a positive number"),
        ("max_rounds = 2.5", "search.max_rounds: must be a whole number"),
    ],
)
def test_a_bad_search_setting_names_its_field(tmp_path, capsys, search, msg):
    text = SMALL.replace("[settings]", f"[sensitivity.search]\n{search}\n\n[settings]")
    _refused(tmp_path, capsys, text, msg)


@pytest.mark.slow
def test_the_searched_outputs_through_the_cli(tmp_path, ti_backend):
    """f50, the rescue factor and the Floquet multiplier through the CLI on the model: the
    unread factor gets no index on any of them. A search cut short (its last round's part
    lost) resumes to the same indices, bit for bit."""
    from pipeline.cli import main

    outs = '"walks", "f50: forward, unmodulated", "f50: forward, φ_m = 0", "rescue: forward", '
    outs += '"floquet_max"'
    text = SMALL.replace("phases = 2", f"phases = 2\noutputs = [{outs}]")
    text = text.replace("[settings]", "[sensitivity.search]\ntarget_halfwidth_N = 8\n\n[settings]")
    cfg = tmp_path / "s.toml"
    cfg.write_text(text)
    out = tmp_path / "out"
    assert main(["sensitivity", str(cfg), "--out", str(out), "--quiet"]) == 0
    res = pd.read_csv(out / "sensitivity.csv")
    assert set(res.output) == {
        "walks",
        "f50: forward, unmodulated",
        "f50: forward, φ_m = 0",
        "rescue: forward",
        "floquet_max",
    }
    unread = res[res.factor == "params.gate_off_delay"]
    assert (unread.mu_star == 0).all()
    y = pd.read_csv(out / "outputs.csv")
    assert (y["f50: forward, unmodulated"] > 0).all() and (y.floquet_max < 1).all()
    first = (out / "sensitivity.csv").read_bytes()
    sorted((out / "search").glob("part-*.parquet"))[-1].unlink()  # a search cut short
    assert main(["sensitivity", str(cfg), "--out", str(out), "--quiet"]) == 0
    assert (out / "sensitivity.csv").read_bytes() == first


@pytest.mark.slow
def test_a_dask_cluster_gives_the_same_indices(tmp_path, ti_backend):
    """The points' sweep runs on Dask as any sweep does (a LocalCluster of 2 workers here),
    and the indices are the local run's, byte for byte."""
    pytest.importorskip("distributed")
    from pipeline.cli import main

    cfg = tmp_path / "s.toml"
    cfg.write_text(SMALL)
    a, b = tmp_path / "local", tmp_path / "dask"
    assert main(["sensitivity", str(cfg), "--out", str(a), "--quiet"]) == 0
    argv = ["sensitivity", str(cfg), "--out", str(b), "--quiet", "--executor", "dask"]
    assert main([*argv, "--workers", "2"]) == 0
    assert (a / "sensitivity.csv").read_bytes() == (b / "sensitivity.csv").read_bytes()
