"""The sweep: end to end, warm = cold start, invariance, resume after kill -9, the store."""

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from kernels import batch
from kernels import equations as eq
from kernels.params import N_STATE, load_reading
from pipeline.cli import main
from pipeline.stages import store
from pipeline.stages.config import load_config
from pipeline.stages.warmup import run_warmup

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ROOT / "configs" / "smoke.toml"
REQUIRED = [
    "walker_id",
    "force_N",
    "onset_phase",
    "push_duration_s",
    "phi_m_rad",
    "window_s",
    "outcome",
    "t_fall_s",
]


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory, ti_backend):
    out = tmp_path_factory.mktemp("smoke") / "res"
    assert main(["sweep", str(SMOKE), "--out", str(out), "--quiet"]) == 0
    return out


def test_smoke_sweep_end_to_end(smoke_run):
    df = store.read_dataset(smoke_run)
    assert len(df) == 12 and df.walker_id.tolist() == list(range(12))
    for c in REQUIRED + [
        "onset_s",
        "model",
        "phi_m_over_pi",
        "recovered",
        "distance_m",
        "mean_speed_mps",
        "n_steps",
        "knee_at_bsp_mean_rad",
        "knee_at_bsp_last_rad",
        "min_hip_height_m",
        "recovery_time_s",
    ]:
        assert c in df.columns, c
    assert set(df.outcome) <= {"walking", "fell_forward", "fell_backward", "stopped", "diverged"}
    # 0 N walks; unmodulated 150 N forward falls forward
    assert (df[df.force_N == 0].outcome == "walking").all()
    unmod = df[(df.force_N == 150) & np.isclose(df.phi_m_over_pi, 0.05)]
    assert (unmod.outcome == "fell_forward").all()
    assert df.t_fall_s.isna().eq(~df.outcome.str.startswith("fell")).all()


def test_schema_and_provenance_round_trip(smoke_run):
    parts = sorted(smoke_run.glob("part-*.parquet"))
    assert len(parts) == 3  # 12 walkers, chunks of 5
    schema = pq.read_schema(parts[0])
    assert str(schema.field("outcome").type).startswith("dictionary")
    assert isinstance(pd.read_parquet(smoke_run).outcome.dtype, pd.CategoricalDtype)
    prov = store.provenance(smoke_run)
    for k in (
        "flexwalk_version",
        "config_text",
        "config_sha256",
        "models",
        "dt_s",
        "taichi_version",
        "numpy_version",
    ):
        assert k in prov, k
    assert prov["config_text"] == SMOKE.read_text()
    assert list(prov["models"]) == ["walking-neural"]  # the neural default
    mine = prov["models"]["walking-neural"]
    assert mine["params"]["tau_p_14"] == load_reading("walking-neural").params.tau_p_14
    assert mine["variant"]["gate"] == "literal" != load_reading("walking").variant.gate
    man = json.loads((smoke_run / "_manifest.json").read_text())
    assert man["done"] == [0, 1, 2]


# the seed's contact rule is a switch no shipped reading uses: its own kernel, in test-slow
@pytest.mark.parametrize("contact_force", ["flag", pytest.param("seed", marks=pytest.mark.slow)])
def test_warm_start_equals_cold_start(ti_backend, contact_force):
    r = load_reading("walking")
    r = replace(r, variant=replace(r.variant, contact_force=contact_force))
    dt = 5e-4
    w = run_warmup(r, ti_backend, dt, 6.0, 0.5)
    phase = np.array([0.0, 0.37])
    s_w, d_w, onset = w.snapshot(phase)
    n = 2
    e = batch.exp_rows(n, force=120.0, onset=onset, duration=0.5, phi_m=0.0, window=2.0)
    p = batch.param_rows(r, n)
    k = 3000
    s1, d1, _ = ti_backend.simulate(r, s_w, p, e, d_w, k, dt)
    for i in range(n):
        steps_before = int(round(onset[i] / dt))
        s0, d0 = batch.initial(r, 1)
        s2, d2, _ = ti_backend.simulate(r, s0, p[:1], e[i : i + 1], d0, steps_before + k, dt)
        assert np.array_equal(s1[i], s2[0])
        for slot in ("contact_a", "ax_a", "t_td_a", "latch_b", "t_set_b", "fallen", "t"):
            assert d1[i, eq.D[slot]] == d2[0, eq.D[slot]], slot
    assert w.snapshots.shape[1] == N_STATE + eq.N_DISC
    assert 0.5 < w.stride_s < 0.8


def _run(cfg, out, *extra):
    assert main(["sweep", str(cfg), "--out", str(out), "--quiet", *extra]) == 0
    return store.read_dataset(out)


def test_results_identical_across_chunk_sizes_and_workers(smoke_run, tmp_path):
    ref = store.read_dataset(smoke_run)
    again = _run(SMOKE, tmp_path / "again")
    pd.testing.assert_frame_equal(ref, again, check_exact=True)
    c3 = _run(SMOKE, tmp_path / "c3", "--chunk-size", "3")
    assert len(list((tmp_path / "c3").glob("part-*.parquet"))) == 4
    pd.testing.assert_frame_equal(ref, c3, check_exact=True)
    w2 = _run(SMOKE, tmp_path / "w2", "--workers", "2", "--threads", "2")
    pd.testing.assert_frame_equal(ref, w2, check_exact=True)


def test_other_config_into_same_directory_is_refused(smoke_run, tmp_path, capsys):
    other = tmp_path / "other.toml"
    other.write_text(SMOKE.read_text().replace("horizon_s = 3.0", "horizon_s = 2.0"))
    before = sorted(p.name for p in smoke_run.iterdir())
    assert main(["sweep", str(other), "--out", str(smoke_run), "--quiet"]) == 2
    assert "the config's settings.horizon_s 3.0 -> 2.0 changed" in capsys.readouterr().err
    assert sorted(p.name for p in smoke_run.iterdir()) == before


def test_rerun_skips_done_chunks(smoke_run, ti_backend):
    from pipeline.stages.sweep import run_sweep

    stats = run_sweep(load_config(SMOKE), smoke_run, ti_backend, quiet=True)
    assert stats["walkers_run"] == 0 and stats["chunks_skipped"] == 3


def test_resume_after_kill_equals_uninterrupted(tmp_path, ti_backend):
    cfg = tmp_path / "resume.toml"
    # 12 one-walker chunks of 8 s each: slow enough to be killed mid-sweep
    text = SMOKE.read_text().replace("chunk_size = 5", "chunk_size = 1")
    cfg.write_text(text.replace("horizon_s = 3.0", "horizon_s = 8.0"))
    out = tmp_path / "killed"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    cmd = [
        sys.executable,
        "-m",
        "pipeline.cli",
        "sweep",
        str(cfg),
        "--out",
        str(out),
        "--quiet",
        "--threads",
        "1",
    ]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env)
    deadline = time.time() + 240
    while time.time() < deadline:
        man = store.read_manifest(out) if out.exists() else None
        if man and len(man["done"]) >= 3:
            break
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    man = store.read_manifest(out)
    assert man is not None and 3 <= len(man["done"]) < 12, "kill did not land mid-sweep"
    assert main(["sweep", str(cfg), "--out", str(out), "--quiet"]) == 0
    resumed = store.read_dataset(out)
    full = _run(cfg, tmp_path / "full")
    pd.testing.assert_frame_equal(resumed, full, check_exact=True)
    assert resumed.walker_id.is_unique and not list(out.glob(".*tmp*"))


def test_dataset_reads_with_pyarrow_dataset_polars_and_duckdb(smoke_run):
    """The dataset is plain Parquet: three other readers (the dev extra installs polars and
    duckdb) see the same walkers, forces and outcomes as pandas."""
    import duckdb
    import polars as pl
    import pyarrow.dataset as ds

    want = store.read_dataset(smoke_run).sort_values("walker_id")
    cols = ["walker_id", "force_N", "outcome", "t_end_s"]
    got_ds = ds.dataset(smoke_run, format="parquet").to_table(columns=cols).to_pandas()
    got_pl = pl.read_parquet(str(smoke_run / "part-*.parquet"), columns=cols).to_pandas()
    got_db = duckdb.sql(
        f"select {', '.join(cols)} from read_parquet('{smoke_run}/part-*.parquet')"
    ).df()
    want = want[cols].reset_index(drop=True).astype({"outcome": str})
    for got in (got_ds, got_pl, got_db):
        got = got.sort_values("walker_id").reset_index(drop=True).astype({"outcome": str})
        assert len(got) == 12
        pd.testing.assert_frame_equal(got, want, check_dtype=False, check_exact=True)


def test_model_axis_mixes_readings_in_one_chunk(ti_backend, tmp_path):
    cfg = tmp_path / "models.toml"
    cfg.write_text(
        '[axes]\nforce_N = [0.0, 150.0]\nmodel = ["walking", "walking-near-seed"]\n'
        "[settings]\nhorizon_s = 4.0\nwarmup_s = 6.0\nchunk_size = 8\n"
    )
    df = _run(cfg, tmp_path / "out")
    assert len(df) == 4 and sorted(set(df.model)) == ["walking", "walking-near-seed"]
    assert (df[df.force_N == 0].outcome == "walking").all()
    assert (df[df.force_N == 150].outcome == "fell_forward").all()
    prov = store.provenance(tmp_path / "out")
    assert set(prov["models"]) == {"walking", "walking-near-seed"}


def test_resume_key_covers_model_readings_and_kernel_code(monkeypatch):
    # an edited kernels/models/*.toml or kernels/*.py must not resume into old results
    import kernels.params as kp
    from pipeline.stages.provenance import resume_key

    cfg = load_config(SMOKE)
    key = resume_key(cfg, 5)
    assert key == resume_key(cfg, 5) and key != resume_key(cfg, 4)
    orig = kp.load_reading
    monkeypatch.setattr(kp, "load_reading", lambda m: kp.with_params(orig(m), tau=0.5))
    assert resume_key(cfg, 5) != key
    monkeypatch.setattr(kp, "load_reading", orig)
    real = Path.read_text

    def edited(extra):
        return lambda p, *a, **k: real(p, *a, **k) + (extra if p.name == "equations.py" else "")

    # a comment or a docstring does not change the numbers: the dataset stays resumable
    monkeypatch.setattr(Path, "read_text", edited("\n# a comment\n"))
    assert resume_key(cfg, 5) == key

    def redoc(p, *a, **k):  # the module's docstring reworded, nothing else
        text = real(p, *a, **k)
        return text.replace('"""', '"""Reworded. ', 1) if p.name == "equations.py" else text

    monkeypatch.setattr(Path, "read_text", redoc)
    assert real(ROOT / "kernels" / "equations.py") != redoc(ROOT / "kernels" / "equations.py")
    assert resume_key(cfg, 5)["code_sha256"] == key["code_sha256"]
    monkeypatch.setattr(Path, "read_text", edited("\nTINY = 2e-300\n"))  # code: not resumable
    changed = resume_key(cfg, 5)
    assert changed != key and changed["code_sha256"] != key["code_sha256"]
    assert {k for k in key if key[k] != changed[k]} == {"code_sha256"}


def test_a_new_numeric_module_changes_the_resume_key(tmp_path):
    """The hashed code is derived (kernels/ and pipeline/ but the listed non-numeric
    modules): a new module counts without being listed; a new estimator does not."""
    import shutil

    from pipeline.stages.provenance import ROOT, code_sha256, numeric_files

    for d in ("kernels", "pipeline"):
        shutil.copytree(ROOT / d, tmp_path / d, ignore=shutil.ignore_patterns("__pycache__"))
    key = code_sha256(tmp_path)
    assert key == code_sha256(ROOT)
    assert tmp_path / "pipeline" / "scenario.py" in numeric_files(tmp_path)
    assert tmp_path / "pipeline" / "stages" / "run.py" in numeric_files(tmp_path)
    (tmp_path / "pipeline" / "analysis" / "new_estimator.py").write_text("X = 1\n")
    (tmp_path / "pipeline" / "tools" / "new_tool.py").write_text("X = 1\n")
    assert code_sha256(tmp_path) == key
    (tmp_path / "pipeline" / "stages" / "new_stage.py").write_text("X = 1\n")
    assert code_sha256(tmp_path) != key
