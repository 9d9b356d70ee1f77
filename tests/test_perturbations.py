"""Perturbation kinds beside the push (sustained force, ankle impairment) and the neutral
band under them (`flexwalk neutral`)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kernels import batch
from kernels.params import PARAM_INDEX, PI, load_reading
from kernels.validate import InputError
from pipeline.axes import derived_inputs
from pipeline.cli import main
from pipeline.config import config_from_dict
from pipeline.neutral import NeutralSettings, neutral_band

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


def test_an_ankle_scale_from_t0_is_the_ankle_parameter(ti_backend):
    a = _run(ti_backend, {"ankle_a": 0.5, "ankle_b": 0.25, "onset": 0.0})
    b = _run(ti_backend, {}, {"alpha_l": 0.5, "alpha_r": 0.25})
    assert np.array_equal(a[0], b[0])
    # ended after ankle_duration: the same as the unperturbed walker before onset
    c = _run(ti_backend, {"ankle_a": 0.0, "onset": 0.5, "ankle_duration": 1e-9})
    assert np.array_equal(c[0], _run(ti_backend, {})[0])


def test_neutral_values_leave_the_kernel_bitwise_unchanged(ti_backend):
    a = _run(ti_backend, {"force": 40.0, "onset": 0.3, "duration": 0.5})
    b = _run(ti_backend, {"force": 40.0, "onset": 0.3, "duration": 0.5, "sustained": 0.0,
                          "ankle_a": 1.0, "ankle_b": 1.0})  # fmt: skip
    assert np.array_equal(a[0], b[0])


def test_ankle_side_picks_the_legs():
    got = derived_inputs({"ankle_scale": np.array([0.5, 0.5, 0.5]),
                          "ankle_side": np.array(["A", "B", "both"], dtype=object)})  # fmt: skip
    assert got["ankle_a"].tolist() == [0.5, 1.0, 0.5]
    assert got["ankle_b"].tolist() == [1.0, 0.5, 0.5]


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
    cfg.write_text('[axes]\nsustained_force_N = [0.0, 60.0]\nankle_side = ["A", "both"]\n'
                   "[settings]\nhorizon_s = 3.0\nwarmup_s = 6.0\n")  # fmt: skip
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
    assert main(["neutral", "--sizes", "0", "--json", "--threads", "2"]) == 0
    r = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert r["kind"] == "sustained_force_N" and r["bands"][0]["normal_walks"]
    assert r["phi_normal_over_pi"] == pytest.approx(WALK.params.phi_normal / PI)
