"""The benchmark's plumbing (not its timings): output schema, ratios, memory probe."""

import json

import numpy as np
import pytest

from kernels import batch, reference
from kernels import equations as eq
from kernels.params import load_reading
from pipeline.tools import bench, bench_report
from tests.conftest import bench_peer


def _row(tool, n, threads, rate):
    return {
        "tool": tool,
        "N": n,
        "threads": threads,
        "walker_steps_per_s": rate,
        "compile_s": 0.1,
        "peak_fraction": rate * 4000 / 166e9,
    }


def test_markdown_reports_the_target_ratios():
    doc = {
        "results": [
            {**_row("taichi", 2048, 2, 4.0e6), "spread": 0.25},
            _row("numba", 2048, 2, 2.0e6),
            _row("numpy", 2048, 1, 4.0e4),
            _row("taichi", 2048, 1, 2.0e6),
            _row("taichi-f32", 2048, 1, 1.0e6),
            _row("taichi", 8192, 1, 6.0e6),
            _row("taichi-1lane", 8192, 1, 2.0e6),
        ],
        "machine": {"cpu": "test", "cpus": 2},
        "flops_per_walker_step": 4000,
        "sincos_per_walker_step": 40,
        "agreement_with_numpy_after_1s": {"taichi": 1e-13},
        "scaling": {},
        "memory": {
            "walkers": 100000,
            "rows": 100000,
            "horizon_s": 1.0,
            "wall_s": 60.0,
            "peak_rss_mib": 500.0,
        },
        "sweep": {
            "walkers": 21648,
            "speedup": 2.5,
            "outcome_agreement": 1.0,
            "early_exit": {"walkers_per_s": 1500.0},
            "full": {"walkers_per_s": 600.0},
        },
        "errors": [],
    }
    md = bench_report._markdown(doc)
    assert "1500 walkers/s with early exit, 600 without (2.50x; 100.0 % same outcomes)" in md
    assert "taichi / numba = 2.00" in md
    assert "| 2048 | 4e+06 | 25 |" in md and "| 2048 | 2e+06 | – |" in md  # spread %
    assert "NumPy batched = 100×" in md
    assert "f32 / f64 = 0.50" in md
    assert "taichi / taichi-1lane = 3.00" in md
    assert "peak RSS 500 MiB" in md


def test_the_memory_probe_measures_the_child_not_its_parent():
    """`child_peak` reports the child's own peak: 400 MiB touched in the child show, and a
    bare interpreter stays far below (the probing parent holds neither)."""
    import sys

    touch = "b = bytearray(400 * 2**20); b[::4096] = b'x' * len(b[::4096])"
    _, big = bench.child_peak([sys.executable, "-c", touch])
    _, bare = bench.child_peak([sys.executable, "-c", "pass"])
    assert big > 400 and bare < 100 < big - bare


def test_memory_probe_runs_a_real_sweep():
    m = bench.sweep_memory(n=300, horizon=0.2)
    assert m["rows"] == 300  # every walker of the probed sweep reached the dataset
    assert m["peak_rss_mib"] > 100  # a sweep holds Taichi, pandas and pyarrow at least


def test_scipy_peer_runs_the_same_model():
    scipy_port = bench_peer("scipy_port", "scipy")

    r = load_reading("walking")
    s, d = batch.initial(r, 1)
    p, e = batch.param_rows(r, 1), batch.exp_rows(1)
    a, da, _ = scipy_port.simulate(r, s, p, e, d, 40, 5e-4)
    b, db, _ = reference.simulate(r, s, p, e, d, 40, 5e-4)
    c, _, _ = reference.simulate(r, s, p, e, d, 80, 2.5e-4)
    # another Runge-Kutta scheme: not equal, but within the truncation error of RK4 itself
    # (the reference against itself at dt / 2; the first touchdown's impact is stiff)
    assert 0 < np.max(np.abs(a - b)) < 5 * np.max(np.abs(c - b))
    contact = [eq.D["contact_a"], eq.D["contact_b"]]
    assert np.array_equal(da[:, contact], db[:, contact])  # the same contact events


@pytest.mark.slow
def test_quick_bench_writes_its_outputs(tmp_path):
    doc = bench.run_bench(tmp_path, quick=True, memory=False)
    assert not doc["errors"], doc["errors"]
    for f in ("bench.json", "bench.md", "bench.png"):
        assert (tmp_path / f).stat().st_size > 0
    rows = json.loads((tmp_path / "bench.json").read_text())["results"]
    keys = {"tool", "N", "threads", "walker_steps_per_s", "compile_s"}
    assert rows and all(keys <= set(r) for r in rows)
    assert {"taichi", "numpy"} <= {r["tool"] for r in rows}
    assert all(r["walker_steps_per_s"] > 0 for r in rows)
