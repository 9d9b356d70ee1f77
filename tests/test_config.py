"""Sweep config validation: good configs load, bad ones name the file and the field."""

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipeline.cli import main
from pipeline.stages.config import ConfigError, config_from_dict, load_config, parse_angle

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize(
    "name, n",
    [
        ("default", 41 * 16 * 3 * 11),
        ("paper", 41 * 4 * 3),
        ("smoke", 12),
        ("survival", 201 * 48 * 3),
    ],
)
def test_shipped_configs_load_with_their_grid_sizes(name, n):
    cfg = load_config(ROOT / "configs" / f"{name}.toml")
    assert cfg.n_walkers == n
    from pipeline.axes import AXES

    assert set(cfg.walkers) == {a.name for a in AXES}


def test_grid_is_the_full_product():
    cfg = config_from_dict(
        {
            "axes": {
                "force_N": {"start": 0, "stop": 20, "step": 10},
                "onset_phase": [0, 0.5],
                "phi_m_over_pi": [0, 0.05],
            }
        }
    )
    assert cfg.n_walkers == 3 * 2 * 2
    assert sorted(set(cfg.walkers["force_N"])) == [0.0, 10.0, 20.0]
    assert np.allclose(sorted(set(cfg.walkers["phi_m"])), [0, 0.05 * math.pi])


def test_random_and_list_sampling():
    cfg = config_from_dict(
        {
            "sweep": {"sampling": "random", "n": 50, "seed": 3},
            "axes": {"force_N": {"min": -100, "max": 100}, "onset_phase": [0.0, 0.5]},
        }
    )
    assert cfg.n_walkers == 50 and cfg.walkers["force_N"].min() >= -100
    again = config_from_dict(
        {
            "sweep": {"sampling": "random", "n": 50, "seed": 3},
            "axes": {"force_N": {"min": -100, "max": 100}, "onset_phase": [0.0, 0.5]},
        }
    )
    assert np.array_equal(cfg.walkers["force_N"], again.walkers["force_N"])
    cfg = config_from_dict(
        {
            "sweep": {"sampling": "list"},
            "walkers": [{"force_N": 150, "phi_m": "0pi"}, {"force_N": -150, "phi_m_over_pi": 0.08}],
        }
    )
    assert cfg.n_walkers == 2
    assert cfg.walkers["phi_m"][1] == pytest.approx(0.08 * math.pi)


def test_angles_parse_as_multiples_of_pi():
    assert parse_angle("0.05pi") == pytest.approx(0.05 * math.pi)
    assert parse_angle("0.05 * pi") == pytest.approx(0.05 * math.pi)
    assert parse_angle(0.1) == 0.1
    with pytest.raises(ValueError):
        parse_angle("fast")


BAD = [
    ({"axes": {"push_duration_s": [-0.5]}}, "axes.push_duration_s: must be > 0, got -0.5"),
    ({"axes": {"onset_phase": [1.0]}}, "axes.onset_phase: must be in [0, 1)"),
    ({"axes": {"force_N": []}}, "axes.force_N: must not be empty"),
    ({"axes": {"force_N": ["x"]}}, "axes.force_N[0]: must be a number"),
    ({"axes": {"force_N": [math.nan]}}, "axes.force_N[0]: must be finite"),
    ({"axes": {"force_N": [math.inf]}}, "axes.force_N[0]: must be finite"),
    ({"axes": {"forse_N": [1]}}, "axes.forse_N: unknown key"),
    ({"settings": {"dt_s": 0}}, "settings.dt_s: must be > 0"),
    ({"settings": {"dt_s": "fast"}}, "settings.dt_s: must be a number"),
    ({"settings": {"chunk_size": 1.5}}, "settings.chunk_size: must be an integer"),
    ({"sweep": {"sampling": "sobol"}}, "sweep.sampling: must be"),
    ({"sweep": {"model": "nope"}}, "axes.model[0]: no model reading 'nope'"),
    ({"axes": {"force_N": {"start": 0, "stop": 10, "step": 0}}}, "axes.force_N.step: must be > 0"),
    ({"classify": {"min_steps": -1}}, "classify.min_steps: must be >= 0"),
    ({"bogus": {}}, "bogus: unknown key"),
    (
        {"grids": [{"params": {"pb1": [600.0]}}, {"force_N": [10.0]}]},
        "grids[1]: every grid needs the same params.* axes: params.pb1",
    ),
]


@pytest.mark.parametrize("data, msg", BAD)
def test_bad_configs_name_file_and_field(data, msg):
    with pytest.raises(ConfigError) as e:
        config_from_dict(data, "configs/x.toml")
    assert str(e.value).startswith("configs/x.toml: ")
    assert msg in str(e.value)


def _toml(d: dict) -> str:
    def val(v):
        if isinstance(v, str):
            return '"' + v + '"'
        if isinstance(v, bool):
            return str(v).lower()
        if isinstance(v, float) and math.isnan(v):
            return "nan"
        if isinstance(v, float) and math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{k} = {val(x)}" for k, x in v.items()) + "}"
        return repr(v)

    out = []
    for table, body in d.items():
        out.append(f"[{table}]")
        out += [f"{k} = {val(v)}" for k, v in body.items()]
    return "\n".join(out) + "\n"


def test_cli_rejects_bad_config_with_exit_2_and_no_output(tmp_path, capsys):
    cfg = tmp_path / "x.toml"
    cfg.write_text(_toml({"axes": {"push_duration_s": [-0.5]}}))
    out = tmp_path / "out"
    assert main(["sweep", str(cfg), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"{cfg}: axes.push_duration_s: must be > 0, got -0.5" in err
    assert not out.exists()
    cfg.write_text("[axes\nforce_N = 1")
    assert main(["sweep", str(cfg), "--out", str(out)]) == 2
    assert "invalid TOML" in capsys.readouterr().err
    assert not out.exists()


scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-10, 10),
    st.text(max_size=6),
    st.booleans(),
)
values = st.one_of(
    scalars,
    st.lists(scalars, max_size=4),
    st.dictionaries(
        st.sampled_from(["start", "stop", "step", "min", "max", "x"]), scalars, max_size=3
    ),
)
tables = st.dictionaries(
    st.sampled_from(["sweep", "axes", "settings", "classify", "junk"]),
    st.dictionaries(
        st.sampled_from(
            [
                "force_N",
                "onset_phase",
                "push_duration_s",
                "phi_m",
                "window_s",
                "phi_m_over_pi",
                "dt_s",
                "horizon_s",
                "chunk_size",
                "sampling",
                "n",
                "seed",
                "model",
                "h_fall_m",
                "min_steps",
                "bogus",
            ]
        ),
        values,
        max_size=4,
    ),
    max_size=4,
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tables)
def test_fuzzed_configs_never_raise_anything_but_config_error(data):
    try:
        text = _toml(data)
        tomllib.loads(text)
    except (tomllib.TOMLDecodeError, ValueError):
        return
    try:
        cfg = config_from_dict(tomllib.loads(text), "fuzz.toml", text)
    except ConfigError as e:
        assert str(e).startswith("fuzz.toml: ")
        return
    assert cfg.n_walkers >= 1
    for k in ("force_N", "onset_phase", "push_duration_s", "phi_m", "window_s"):
        assert np.isfinite(cfg.walkers[k].astype(float)).all()


def test_every_shipped_sweep_config_loads():
    """configs/*.toml and configs/search/*.toml (calibration configs aside) all validate."""
    names = sorted(ROOT.glob("configs/*.toml")) + sorted(ROOT.glob("configs/search/*.toml"))
    assert len(names) >= 8
    for f in names:
        cfg = load_config(f)
        assert cfg.n_walkers > 0, f


def test_a_grids_params_add_to_the_axes_params_axis_by_axis():
    cfg = config_from_dict(
        {
            "axes": {"params": {"v_post": [1.3]}},
            "grids": [
                {"params": {"fb_speed_14": [-1.0]}},
                {"params": {"fb_speed_14": [0.0], "v_post": [1.2]}},
            ],
        }
    )
    t = cfg.walkers.take(np.arange(cfg.n_walkers))
    assert t["params.v_post"].tolist() == [1.3, 1.2]
    assert t["params.fb_speed_14"].tolist() == [-1.0, 0.0]


def test_an_unset_slow_gain_follows_each_walkers_gain_in_grids_and_unions():
    cfg = config_from_dict({"axes": {"phi_c_policy": "speed", "speed_gain": [0.1, 1.2]}})
    t = cfg.walkers.take(np.arange(cfg.n_walkers))
    assert t["speed_gain_slow"].tolist() == t["speed_gain"].tolist()
    assert (
        cfg.walkers.take(np.arange(cfg.n_walkers), ("speed_gain_slow",))["speed_gain_slow"].tolist()
        == t["speed_gain"].tolist()
    )
    both = config_from_dict(
        {
            "axes": {"phi_c_policy": "speed"},
            "grids": [{"speed_gain": [0.5]}, {"speed_gain": [2.0], "speed_gain_slow": [4.0]}],
        }
    )
    u = both.walkers.take(np.arange(both.n_walkers))
    pairs = zip(u["speed_gain"], u["speed_gain_slow"], strict=True)
    assert sorted(pairs) == [(0.5, 0.5), (2.0, 4.0)]
