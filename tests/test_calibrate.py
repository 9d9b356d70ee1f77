"""The calibration tool improves its fitness on a tiny problem."""

import re
from pathlib import Path

import numpy as np

from kernels.params import MODEL_DIR, load_reading
from pipeline.calibrate import Calibration, evaluate, run_calibration


def test_calibration_improves_on_a_detuned_reading(ti_backend, tmp_path: Path):
    # the walking reading with its hip gain detuned to 25 (it falls); search p1 and p2
    text = (MODEL_DIR / "walking.toml").read_text()
    model = tmp_path / "detuned.toml"
    model.write_text(re.sub(r"^p1 = .*$", "p1 = 25.0", text, flags=re.M))
    cal = Calibration(
        path="<test>", model=str(model), names=("p1", "p2"), lower=np.array([10.0, 10.0]),
        upper=np.array([100.0, 80.0]), population=8, generations=4, seed=2, sigma0=0.5,
        t_end_s=4.0, t_stat_s=2.0, closeness_weight=0.0,
    )  # fmt: skip
    base = load_reading(model)
    bad = evaluate(cal, base, np.array([[25.0, 27.0]]), ti_backend).fitness.iloc[0]
    good = evaluate(cal, base, np.array([[45.0, 27.0]]), ti_backend).fitness.iloc[0]
    assert good < bad  # the fitness prefers the walking gain
    res = run_calibration(cal, ti_backend, out=str(tmp_path), quiet=True)
    assert res["base_fitness"] == bad
    assert res["best"]["fitness"] < bad - 1.0
    assert (tmp_path / "candidates.parquet").is_file() and (tmp_path / "best.toml").is_file()
