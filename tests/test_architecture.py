"""The seams: named layouts, the axis table, the backend contract, packaging, readings."""

import ast
import json
import math
import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from kernels import batch, layout, reference, taichi_backend
from kernels.backend import Backend, BackendSpec
from kernels.params import (
    MODEL_DIR,
    SEED_WEIGHTS,
    ReadingError,
    load_reading,
    reading_from_dict,
    reading_names,
)
from kernels.registry import make_backend
from pipeline import axes
from pipeline.cli import main
from pipeline.stages import store
from pipeline.stages.config import ConfigError, config_from_dict, load_config
from pipeline.stages.run import run_chunk
from pipeline.stages.sweep import run_sweep
from pipeline.stages.warmup import run_warmup
from pipeline.tools.calibration import load_calibration
from tests.digest import BASELINE_COLUMNS, rows_digest

ROOT = Path(__file__).resolve().parent.parent
DIGESTS = json.loads((ROOT / "tests" / "data" / "dataset_digests.json").read_text())


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def test_shipped_code_never_imports_tests():
    for f in [*ROOT.glob("kernels/**/*.py"), *ROOT.glob("pipeline/**/*.py")]:
        bad = {m for m in _imports(f) if m == "tests" or m.startswith("tests.")}
        assert not bad, f"{f.relative_to(ROOT)} imports {bad}"


def test_pipeline_reads_the_kernel_arrays_only_by_name():
    """No layout arithmetic (N_STATE + ..., eq.D[...]) and no `eq.` state constants in the
    pipeline: it goes through kernels.layout's views."""
    pat = re.compile(r"N_STATE\s*\+|eq\.D\[|eq\.EXP\b|\beq\.N_DISC")
    for f in ROOT.glob("pipeline/**/*.py"):
        hits = [n for n, line in enumerate(f.read_text().splitlines(), 1) if pat.search(line)]
        assert not hits, f"{f.relative_to(ROOT)}:{hits}"


def test_views_name_the_kernel_columns():
    r = load_reading("walking")
    s, d = batch.initial(r, 3)
    s[:, layout.S["x3"]] = [0.1, 0.2, 0.3]
    sv, dv = layout.StateView(s), layout.DiscView(d)
    assert np.array_equal(sv.x3, [0.1, 0.2, 0.3]) and np.array_equal(sv.knee_a, sv.x3 - sv.x4)
    assert (dv.t_td_a == -1e3).all() and dv["fallen"].shape == (3,)
    pv = layout.PackedView(layout.pack(s, d))
    assert np.array_equal(pv.state, s) and np.array_equal(pv.disc, d) and (pv.t == 0).all()
    with pytest.raises(AttributeError):
        _ = sv.x7
    with pytest.raises(ValueError):
        layout.StateView(d)


# -- model readings: package data, round trip, the whole network ---------------------------


@pytest.mark.parametrize("name", reading_names())
def test_reading_round_trips_through_to_dict(name):
    r = load_reading(name)
    assert reading_from_dict(r.to_dict()) == r
    assert reading_from_dict(json.loads(json.dumps(r.to_dict()))) == r  # as stored provenance


def test_weights_table_overrides_and_removes_connections():
    r = reading_from_dict({"weights": {"7->13": 0.0, "1->14": 0.5, "13->14": -2}})
    w = {(i, j): x for i, j, x in r.weights}
    assert (7, 13) not in w and w[1, 14] == 0.5 and w[13, 14] == -2.0
    assert len(r.weights) == len(SEED_WEIGHTS)  # one removed, one added
    for bad, msg in (({"7-13": 1.0}, "weights.7-13"), ({"1->17": 1.0}, "neuron numbers")):
        with pytest.raises(ReadingError, match=msg):
            reading_from_dict({"weights": bad}, "m.toml")


@pytest.mark.parametrize(
    "params, field",
    [
        ({"m1": -48.0}, "params.m1: must be > 0"),
        ({"l2": 0.0}, "params.l2: must be > 0"),
        ({"tau": 0.0}, "params.tau: must be > 0"),
        ({"alpha_l": -1.0}, "params.alpha_l: must be >= 0"),
    ],
)
def test_impossible_physics_in_a_reading_names_file_and_field(params, field, tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("\n".join(["[params]", *(f"{k} = {v}" for k, v in params.items())]))
    with pytest.raises(ReadingError) as e:
        load_reading(f)
    assert str(e.value) == f"{f}: {field}, got {next(iter(params.values())):g}"


def test_readings_are_package_data_found_from_any_directory(tmp_path):
    assert MODEL_DIR.name == "models" and (MODEL_DIR / "walking.toml").is_file()
    code = "from kernels.params import load_reading as l, reading_names as n; print(n(), l('walking').name)"
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert p.returncode == 0 and "walking" in p.stdout, p.stderr


@pytest.mark.slow
def test_non_editable_install_works_from_any_directory(tmp_path):
    target = tmp_path / "site"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--target",
            str(target),
            str(ROOT),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    code = "import kernels.params as k; print(k.__file__); print(k.load_reading('walking').name)"
    p = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"},
    )
    assert p.returncode == 0, p.stderr
    assert str(target) in p.stdout and p.stdout.strip().endswith("walking")


# -- the backend contract --------------------------------------------------------------------


def test_both_backends_implement_the_contract(ti_backend):
    for be in (ti_backend, reference.ReferenceBackend()):
        assert isinstance(be, Backend)
        assert make_backend(be.spec).spec == be.spec
    assert ti_backend.spec == BackendSpec("taichi", "cpu", 2, taichi_backend.LANES)
    with pytest.raises(ValueError, match="backend: must be one of"):
        make_backend(BackendSpec("cobol"))


def test_reference_traces_like_the_kernel(ti_backend):
    """Same trace contract: shape, sampling, NaN after the first dead state, values within
    the solvers' rounding."""
    r = load_reading("walking")
    s, d = batch.initial(r, 3)
    e = batch.exp_rows(3, force=[0.0, 900.0, 0.0], onset=0.05, duration=0.5)
    p = batch.param_rows(r, 3)
    a = ti_backend.simulate(r, s, p, e, d, 1200, 5e-4, trace_every=50, n_trace=2)
    b = reference.ReferenceBackend().simulate(r, s, p, e, d, 1200, 5e-4, trace_every=50, n_trace=2)
    assert a[2].shape == b[2].shape == (2, 24, layout.NX)
    assert np.array_equal(np.isnan(a[2]), np.isnan(b[2]))
    assert np.isnan(a[2][1]).any() and not np.isnan(a[2][0]).any()  # walker 1 fell
    np.testing.assert_allclose(a[2][~np.isnan(a[2])], b[2][~np.isnan(b[2])], atol=1e-9)
    np.testing.assert_allclose(a[0], b[0], atol=1e-9)


def test_reference_backend_gives_the_kernel_outcomes(ti_backend):
    """A small sweep chunk on the NumPy oracle and on the Taichi kernel: same outcomes."""
    cfg = config_from_dict(
        {
            "axes": {
                "force_N": [-200.0, 0.0, 60.0, 200.0],
                "onset_phase": [0.0, 0.5],
                "phi_m_over_pi": [0.0, 0.05],
            }
        }
    )
    warm = run_warmup(load_reading("walking"), ti_backend, 5e-4, 4.0, 0.5)
    ids = np.arange(cfg.n_walkers)
    a = run_chunk(warm, cfg.walkers, ids, 1.2, cfg.thresholds, ti_backend)
    b = run_chunk(warm, cfg.walkers, ids, 1.2, cfg.thresholds, reference.ReferenceBackend())
    assert a.outcome.tolist() == b.outcome.tolist()
    assert a.outcome.nunique() >= 2  # both falls and walkers: the comparison has teeth
    np.testing.assert_allclose(a.distance_m, b.distance_m, atol=1e-8)


@pytest.mark.slow
def test_numpy_backend_runs_a_sweep_from_the_cli(tmp_path):
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(
        "[axes]\nforce_N = [0.0, 200.0]\n[settings]\nhorizon_s = 0.3\nwarmup_s = 3.0\n"
        "fig3_traces = false\n"
    )
    out = tmp_path / "res"
    assert main(["sweep", str(cfg), "--out", str(out), "--quiet", "--backend", "numpy"]) == 0
    df = store.read_dataset(out)
    assert len(df) == 2 and store.provenance(out)["backend"]["kind"] == "numpy"


# -- the axis table --------------------------------------------------------------------------


def test_every_axis_is_declared_once_with_its_column_and_bounds():
    names = [a.name for a in axes.AXES]
    assert len(set(names)) == len(names)
    assert {a.exp for a in axes.AXES if a.exp} <= set(layout.EXP_NAMES)
    assert axes.get_axis("onset_phase").check(1.0) == "must be in [0, 1), got 1"
    assert axes.get_axis("params.m1").check(0.0) == "must be > 0, got 0"
    assert axes.get_axis("params.fb_gain").unit == "1"


def test_parts_carry_the_explicit_schema_with_units(tmp_path, ti_backend):
    cfg = config_from_dict(
        {
            "axes": {"force_N": [0.0, 50.0], "params": {"fb_gain": [2.0, 2.95]}},
            "settings": {"horizon_s": 1.0, "warmup_s": 4.0},
        }
    )
    run_sweep(cfg, tmp_path / "res", ti_backend, quiet=True)
    got = pq.read_schema(next((tmp_path / "res").glob("part-*.parquet")))
    want = axes.schema(cfg.axis_names)
    assert got.names == want.names
    assert [f.type for f in got] == [f.type for f in want]
    assert got.field("force_N").metadata[b"unit"] == b"N"
    assert got.field("params.fb_gain").metadata[b"unit"] == b"1"


def test_a_params_axis_reaches_the_kernel(tmp_path, ti_backend):
    """params.<name> overrides the walker's parameter: a weak ankle (alpha) walks slower,
    and no ankle torque at all stops the walker."""
    cfg = config_from_dict(
        {
            "axes": {"params.alpha_l": [0.0, 1.0], "params": {"alpha_r": [0.0, 1.0]}},
            "settings": {"horizon_s": 4.0, "warmup_s": 4.0},
        }
    )
    run_sweep(cfg, tmp_path / "res", ti_backend, quiet=True)
    df = store.read_dataset(tmp_path / "res")
    assert {"params.alpha_l", "params.alpha_r"} <= set(df.columns) and len(df) == 4
    both = df[(df["params.alpha_l"] == 1) & (df["params.alpha_r"] == 1)].iloc[0]
    none = df[(df["params.alpha_l"] == 0) & (df["params.alpha_r"] == 0)].iloc[0]
    assert both.outcome == "walking"
    assert none.outcome != "walking" or none.distance_m < 0.9 * both.distance_m


BAD_AXES = [
    ({"axes": {"params.nope": [1.0]}}, "axes.params.nope: unknown model parameter 'nope'"),
    ({"axes": {"params": {"m1": [0.0, 48.0]}}}, "axes.params.m1[0]: must be > 0, got 0"),
    ({"axes": {"params": {"alpha_l": [-0.5]}}}, "axes.params.alpha_l: must be >= 0, got -0.5"),
    ({"axes": {"params": 3}}, "axes.params: must be a table"),
]


@pytest.mark.parametrize("data, msg", BAD_AXES)
def test_bad_params_axes_name_the_field(data, msg):
    with pytest.raises(ConfigError, match=re.escape(f"x.toml: {msg}")):
        config_from_dict(data, "x.toml")


def test_list_sampling_takes_params_per_walker():
    cfg = config_from_dict(
        {
            "sweep": {"sampling": "list"},
            "walkers": [
                {"force_N": 10, "params": {"fb_gain": 2.0}},
                {"force_N": 20, "params.fb_gain": 3.0},
            ],
        }
    )
    assert cfg.walkers["params.fb_gain"].tolist() == [2.0, 3.0]
    with pytest.raises(ConfigError, match="walkers.params.fb_gain: give it on every walker"):
        config_from_dict(
            {
                "sweep": {"sampling": "list"},
                "walkers": [{"force_N": 10, "params": {"fb_gain": 2.0}}, {}],
            }
        )


def test_schema_doc_lists_every_column():
    doc = (ROOT / "docs" / "SCHEMA.md").read_text()
    for name in axes.schema([]).names:
        assert f"| {name} |" in doc, name
    assert "params.<name>" in doc


# -- one validation layer ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "body, msg",
    [
        ('[[param]]\nname = "pb1"\nmin = "low"\nmax = 2.0', "param[0].min: must be a number"),
        (
            '[[param]]\nname = "pb1"\nmin = 1.0\nmax = 2.0\n[calibrate]\npopulation = "many"',
            "calibrate.population: must be a number",
        ),
        (
            '[[param]]\nname = "m1"\nmin = 1.0\nmax = 2.0\n[[push]]\nforce_N = "x"',
            "push[0].force_N: must be a number",
        ),
        ('[[param]]\nname = "pb1"\nmin = 1.0\nmax = 2.0\n[junk]', "junk: unknown key"),
    ],
)
def test_bad_calibration_files_name_the_field(tmp_path, body, msg):
    f = tmp_path / "cal.toml"
    f.write_text(body)
    with pytest.raises(ConfigError, match=re.escape(f"{f}: {msg}")):
        load_calibration(f)
    assert main(["calibrate", str(f), "--generations", "0"]) == 2


# -- numbers stay put --------------------------------------------------------------------------


def _full_horizon(cfg):
    """The config with early exit off: the datasets of d1a7bec ran every walker to the end."""
    return replace(cfg, settings=replace(cfg.settings, early_exit=False))


# the columns that the 0.2.0 step-sum fix changes (CHANGELOG.md); all others are d1a7bec's
STEP_SUMS = (
    "n_steps",
    "step_period_s",
    "knee_at_bsp_mean_rad",
    "knee_at_bsp_last_rad",
    "mean_speed_mps",
)
UNTOUCHED = [c for c in BASELINE_COLUMNS if c not in STEP_SUMS]


# The kinematic-latch reading `walking` was the default until the neural default; its
# datasets keep their recorded digests (tests/data/*-walking.toml, default-d1a7bec.toml).
WALKING = {
    "smoke": ROOT / "tests" / "data" / "smoke-walking.toml",
    "default": ROOT / "tests" / "data" / "default-d1a7bec.toml",
    "paper": ROOT / "tests" / "data" / "paper-walking.toml",
}


def _digests(path: Path, tmp_path, backend, full_horizon: bool) -> tuple[str, str]:
    cfg = load_config(path)
    run_sweep(_full_horizon(cfg) if full_horizon else cfg, tmp_path / "res", backend, quiet=True)
    got = store.read_dataset(tmp_path / "res")
    assert (got.model == cfg.models[0]).all()
    return rows_digest(got, BASELINE_COLUMNS), rows_digest(got, UNTOUCHED)


def test_smoke_dataset_is_bitwise_the_recorded_one(tmp_path, ti_backend):
    """The shipped smoke config (the neural default, as `make sweep` runs it: early exit on)."""
    got, _ = _digests(ROOT / "configs" / "smoke.toml", tmp_path, ti_backend, False)
    assert got == DIGESTS["neural"]["smoke"]


def test_walking_smoke_dataset_is_bitwise_the_recorded_one(tmp_path, ti_backend):
    got, untouched = _digests(WALKING["smoke"], tmp_path, ti_backend, True)
    assert got == DIGESTS["smoke"] and untouched == DIGESTS["untouched_columns"]["smoke"]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["default", "paper"])
def test_shipped_datasets_are_bitwise_the_recorded_ones(tmp_path, ti_backend, name):
    got, _ = _digests(ROOT / "configs" / f"{name}.toml", tmp_path, ti_backend, False)
    assert got == DIGESTS["neural"][name]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["default", "paper"])
def test_walking_datasets_are_bitwise_the_recorded_ones(tmp_path, ti_backend, name):
    got, untouched = _digests(WALKING[name], tmp_path, ti_backend, True)
    assert got == DIGESTS[name] and untouched == DIGESTS["untouched_columns"][name]


def test_digest_sees_a_last_bit_change():
    import pandas as pd

    df = pd.DataFrame({"walker_id": [0, 1], "x": [1.0, 2.0], "model": ["a", "b"]})
    df2 = df.assign(x=[1.0, math.nextafter(2.0, 3.0)])
    assert rows_digest(df) != rows_digest(df2) and rows_digest(df) == rows_digest(df.copy())


# -- the house's own rules (scripts/house_counts.py measures them) ---------------------------


def _house():
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "house_counts", ROOT / "scripts" / "house_counts.py"
    )
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_no_import_circle_no_long_module_no_long_function_and_every_deferred_import_says_so():
    c = _house().counts(ROOT)
    assert c["import_circles"] == []
    assert c["pipeline_modules_over_400_lines"] == []
    long = [f for f, _ in c["functions_over_80_lines"] if f.startswith("pipeline/")]
    assert long == [], long
    # a function-local import defers a heavy package, and its comment says which
    assert c["function_local_imports"] == c["of_them_marked_deferred"]
    # ... and the package it names is not loaded already when the module is imported
    assert c["false_deferrals"] == []
    # pipeline/ reads the body through the described body's views, not its raw coordinates
    # (style.py's four are matplotlib's Bbox.x1, a word too)
    assert set(c["raw_coordinate_names_in_pipeline"]) <= {"pipeline/stages/report/style.py"}
    assert c["fmt_skip_markers"] < 20


def test_the_house_counts_see_a_circle_a_long_function_and_an_unmarked_import(tmp_path):
    """The rules above can fail: a copy with a circle, an 81-line function and a bare
    function-local import is caught on each count."""
    import shutil

    for d in ("kernels", "pipeline"):
        shutil.copytree(ROOT / d, tmp_path / d, ignore=shutil.ignore_patterns("__pycache__"))
    (tmp_path / "pipeline" / "tools" / "loop_a.py").write_text(
        "from pipeline.tools import loop_b\n"
    )
    body = "\n".join(f"    x{i} = {i}" for i in range(80))
    (tmp_path / "pipeline" / "tools" / "loop_b.py").write_text(
        f"from pipeline.tools import loop_a\n\n\ndef f():\n    import json\n{body}\n"
    )
    (tmp_path / "pipeline" / "tools" / "eager.py").write_text(
        "from pipeline.tools import sensitivity\n\n\ndef g():\n"
        "    # deferred: loads pandas\n    import pandas\n"
    )  # sensitivity imports pandas at load: the comment is false
    c = _house().counts(tmp_path)
    assert c["import_circles"] == [["pipeline.tools.loop_a", "pipeline.tools.loop_b"]]
    assert ("pipeline/tools/loop_b.py:f", 82) in c["functions_over_80_lines"]
    assert c["function_local_imports"] == c["of_them_marked_deferred"] + 1
    assert c["false_deferrals"] == [("pipeline/tools/eager.py:5", "pandas")]


def test_the_wheel_holds_every_module_and_reading_of_the_source_tree(tmp_path):
    """`pip install .`, a Dask worker and `pip install git+...` get the wheel: every module
    under kernels/ and pipeline/ must be in it (a package left out of pyproject.toml's list
    once made `flexwalk` fail on its first import), and the readings as package data."""
    import zipfile

    p = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(tmp_path),
         str(ROOT)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr[-2000:]
    (wheel,) = tmp_path.glob("flexwalk-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    src = {
        str(f.relative_to(ROOT))
        for top in ("kernels", "pipeline")
        for f in (ROOT / top).rglob("*")
        if f.suffix in (".py", ".toml") and "__pycache__" not in f.parts
    }
    assert src <= names, sorted(src - names)
    assert not {n for n in names if n.startswith(("tests/", "scripts/", "configs/"))}
