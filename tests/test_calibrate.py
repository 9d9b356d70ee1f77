"""The calibration tool improves its fitness on a tiny problem."""

import re
from pathlib import Path

import numpy as np
import pytest

from kernels.params import MODEL_DIR, PI, load_reading
from pipeline.tools.calibrate import evaluate, run_calibration
from pipeline.tools.calibration import Calibration


def test_calibration_improves_on_a_detuned_reading(ti_backend, tmp_path: Path):
    # the walking reading with its hip gain detuned to 25 (it falls); search p1 and p2
    text = (MODEL_DIR / "walking.toml").read_text()
    model = tmp_path / "detuned.toml"
    model.write_text(re.sub(r"^p1 = .*$", "p1 = 25.0", text, flags=re.M))
    cal = Calibration(
        path="<test>",
        model=str(model),
        names=("p1", "p2"),
        lower=np.array([10.0, 10.0]),
        upper=np.array([100.0, 80.0]),
        population=8,
        generations=4,
        seed=2,
        sigma0=0.5,
        t_end_s=4.0,
        t_stat_s=2.0,
        closeness_weight=0.0,
    )
    base = load_reading(model)
    bad = evaluate(cal, base, np.array([[25.0, 27.0]]), ti_backend).fitness.iloc[0]
    good = evaluate(cal, base, np.array([[45.0, 27.0]]), ti_backend).fitness.iloc[0]
    assert good < bad  # the fitness prefers the walking gain
    res = run_calibration(cal, ti_backend, out=str(tmp_path), quiet=True)
    assert res["base_fitness"] == bad
    assert res["best"]["fitness"] < bad - 1.0
    assert (tmp_path / "candidates.parquet").is_file() and (tmp_path / "best.toml").is_file()


def test_linear_parameters_search_signed_values_and_knee_cases_score_the_knee(ti_backend, tmp_path):
    from pipeline.stages.config import ConfigError
    from pipeline.tools.calibrate import _coordinates
    from pipeline.tools.calibration import PushCase, load_calibration

    cal = Calibration(
        path="<test>",
        model="walking-neural",
        names=("u0_14", "pb1"),
        lower=np.array([-2.0, 300.0]),
        upper=np.array([-0.6, 1500.0]),
        scales=("linear", "log"),
    )
    base = np.array([-1.16, 619.0])
    to_x, to_value = _coordinates(cal, base)
    assert np.allclose(to_x(base), 0.0)
    v = np.array([-0.9, 800.0])
    assert np.allclose(to_value(to_x(v)), v)
    assert to_x(np.array([-2.0, 619.0]))[0] == (-2.0 + 1.16) / 1.4  # linear in the range
    f = tmp_path / "c.toml"
    f.write_text(
        '[calibrate]\nmodel = "walking-neural"\n'
        '[[param]]\nname = "u0_14"\nmin = -2.0\nmax = -0.6\nscale = "cubic"\n'
    )
    with pytest.raises(ConfigError, match=r"param\[0\]\.scale"):
        load_calibration(f)
    # a knee case: phi_c switched to 0.08 pi and held, scored by the knee's distance to it
    r = load_reading("walking")
    k = Calibration(
        path="<test>",
        model="walking",
        names=("pb1",),
        lower=np.array([100.0]),
        upper=np.array([2000.0]),
        t_end_s=10.0,
        t_stat_s=3.0,
        push_onset_s=4.0,
        closeness_weight=0.0,
        pushes=(PushCase(0.0, 0.08 * PI, expect="knee"),),
    )
    df = evaluate(k, r, np.array([[619.0], [50.0 + 100.0]]), ti_backend)
    assert df.push_score.iloc[0] < df.push_score.iloc[1]  # a weak spring misses phi_c
    assert df.push_score.iloc[0] < 1.0  # walking's knee reaches 0.09 pi: within 0.01 pi


def test_calibration_can_search_the_speed_policys_inputs(ti_backend, tmp_path):
    from pipeline.stages.config import ConfigError
    from pipeline.tools.calibration import PushCase, load_calibration

    f = tmp_path / "c.toml"
    f.write_text(
        '[calibrate]\nphi_c_policy = "speed"\n'
        '[[param]]\nname = "speed_gain"\nmin = 0.0\nmax = 5.0\nscale = "linear"\n'
    )
    with pytest.raises(ConfigError, match=r"param\[0\]\.start"):  # an input has no reading value
        load_calibration(f)
    f.write_text(f.read_text() + "start = 9.0\n")
    with pytest.raises(ConfigError, match=r"param\[0\]\.start: must lie within"):
        load_calibration(f)
    # a +50 N push topples the unmodulated walker (f50 38 N); the speed policy's gain 1.2
    # (its f50 63 N) carries it, and gain 0 is the unmodulated walker
    cal = Calibration(
        path="<test>",
        model="walking",
        names=("speed_gain",),
        lower=np.array([0.0]),
        upper=np.array([5.0]),
        scales=("linear",),
        starts=(0.0,),
        phi_c_policy="speed",
        t_end_s=9.0,
        t_stat_s=3.0,
        push_onsets_s=(5.0, 5.16, 5.32),
        closeness_weight=0.0,
        pushes=(PushCase(50.0, 0.05 * PI),),
    )
    df = evaluate(cal, load_reading("walking"), np.array([[0.0], [1.2]]), ti_backend, 1.186)
    assert df.push_score.iloc[1] < df.push_score.iloc[0]
    assert (df.closeness == 0).all()  # a controller input is not part of the model


def test_calibration_takes_a_connection_weight_as_a_freedom(ti_backend, tmp_path):
    """`weights."1->14"` is a freedom like a parameter: its base value is the reading's, the
    candidates' weights reach the kernel (they score differently), and best.toml writes it
    as a [weights] override; a connection outside the kernel's pattern is refused."""
    from pipeline.stages.config import ConfigError
    from pipeline.tools.calibrate import _base_value, run_calibration
    from pipeline.tools.calibration import load_calibration

    base = load_reading("walking-neural")
    assert _base_value(base, "weights.1->14") == 0.5
    cal = Calibration(
        path="<test>",
        model="walking-neural",
        names=("weights.1->14",),
        lower=np.array([0.1]),
        upper=np.array([1.0]),
        scales=("linear",),
        t_end_s=4.0,
        t_stat_s=2.0,
        closeness_weight=0.0,
    )
    df = evaluate(cal, base, np.array([[0.5], [0.5], [0.15]]), ti_backend)
    assert df.fitness.iloc[0] == df.fitness.iloc[1] != df.fitness.iloc[2]
    f = tmp_path / "w.toml"
    f.write_text(
        '[calibrate]\nmodel = "walking-neural"\npopulation = 4\ngenerations = 1\n'
        "t_end_s = 4.0\nt_stat_s = 2.0\n"
        '[[param]]\nname = "weights.1->14"\nmin = 0.2\nmax = 0.8\nscale = "linear"\n'
    )
    res = run_calibration(load_calibration(f), ti_backend, out=tmp_path / "out", quiet=True)
    best = (tmp_path / "out" / "best.toml").read_text()
    assert "[weights]" in best and f'"1->14" = {res["best"]["weights.1->14"]!r}' in best
    f.write_text(
        '[calibrate]\nmodel = "walking-neural"\n'
        '[[param]]\nname = "weights.3->14"\nmin = 0.2\nmax = 0.8\n'
    )
    with pytest.raises(ConfigError, match=r"param\[0\]\.name: 3->14: not a connection"):
        load_calibration(f)
