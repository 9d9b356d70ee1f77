"""Fault injection: the output directory, bad input, interrupts, and a new user's first hour
(../shared/findings/newcomer.md; issue "Hardening")."""

from __future__ import annotations

import itertools
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline.cli import main
from pipeline.stages import store
from pipeline.stages.config import config_from_dict

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ROOT / "configs" / "smoke.toml"


def _sweep(*args: str) -> int:
    return main(["sweep", str(SMOKE), "--quiet", "--threads", "2", *args])


@pytest.fixture(scope="module")
def done(tmp_path_factory, ti_backend):
    """A finished smoke dataset (12 walkers, 3 chunks), to copy and damage."""
    out = tmp_path_factory.mktemp("hard") / "res"
    assert _sweep("--out", str(out)) == 0
    return out


def _copy(done: Path, tmp_path: Path) -> Path:
    out = tmp_path / "res"
    shutil.copytree(done, out)
    return out


# --- data integrity -------------------------------------------------------------------------


def test_a_second_writer_is_refused_and_a_stale_lock_is_taken_over(done, tmp_path, capsys):
    out = _copy(done, tmp_path)
    lock = {"pid": os.getpid(), "host": os.uname().nodename, "since": "now"}
    (out / store.LOCK).write_text(json.dumps(lock))
    assert _sweep("--out", str(out), "--overwrite") == 2
    assert f"already being written by PID {os.getpid()}" in capsys.readouterr().err
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    (out / store.LOCK).write_text(json.dumps({**lock, "pid": gone.pid}))
    assert _sweep("--out", str(out)) == 0  # the writer is gone: reclaimed
    assert not (out / store.LOCK).exists()


def test_damaged_parts_are_reported_and_recomputed(done, tmp_path, capsys):
    out = _copy(done, tmp_path)
    want = store.read_dataset(done)
    p1, p2 = out / store.part_name(1), out / store.part_name(2)
    p1.write_bytes(p1.read_bytes()[:100])  # truncated
    raw = bytearray(p2.read_bytes())
    raw[len(raw) // 2] ^= 0xFF  # one flipped byte, same size
    p2.write_bytes(bytes(raw))
    assert _sweep("--out", str(out)) == 0
    err = capsys.readouterr().err
    assert "part-00001.parquet: truncated" in err and "part-00002.parquet: corrupt" in err
    pd.testing.assert_frame_equal(store.read_dataset(out), want, check_exact=True)


def test_overwrite_deletes_only_what_flexwalk_wrote(done, tmp_path, capsys):
    out = _copy(done, tmp_path)
    (out / "notes.txt").write_text("mine")
    assert _sweep("--out", str(out), "--overwrite") == 2
    assert "did not write (notes.txt)" in capsys.readouterr().err
    assert (out / "notes.txt").read_text() == "mine"
    assert len(list(out.glob("part-*.parquet"))) == 3
    (out / "notes.txt").unlink()
    other = tmp_path / "other.toml"
    other.write_text(SMOKE.read_text().replace("chunk_size = 5", "chunk_size = 12"))
    assert main(["sweep", str(other), "--out", str(out), "--quiet", "--overwrite"]) == 0
    assert sorted(p.name for p in out.glob("part-*")) == ["part-00000.parquet"]


def test_the_refusal_says_what_changed(done, tmp_path, capsys):
    out = _copy(done, tmp_path)
    assert _sweep("--out", str(out), "--chunk-size", "4") == 2
    err = capsys.readouterr().err
    assert "the chunking" in err and "config text" not in err and "--overwrite" in err
    other = tmp_path / "other.toml"
    other.write_text(SMOKE.read_text().replace("horizon_s = 3.0", "horizon_s = 2.5"))
    assert main(["sweep", str(other), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "the config's settings.horizon_s 3.0 -> 2.5 changed" in err and "make sweep" in err


def test_the_report_stays_out_of_the_dataset(done, tmp_path, capsys, monkeypatch):
    out = _copy(done, tmp_path)
    assert _sweep("--out", str(out), "--report", str(out / "rep")) == 2
    assert re.search(r"inside the (flexwalk )?dataset", capsys.readouterr().err)
    assert main(["report", str(out), "--out", str(out)]) == 2
    monkeypatch.chdir(out)  # `flexwalk report .` in the results directory
    assert main(["report", "."]) == 2
    assert re.search(r"inside the (flexwalk )?dataset", capsys.readouterr().err)
    assert not (out / "reports").exists() and not list(out.glob("*.html"))
    pd.read_parquet(out)  # still a readable dataset


def test_an_unfinished_dataset_is_refused_or_labelled_partial(done, tmp_path, capsys):
    out = _copy(done, tmp_path)
    man = store.read_manifest(out)
    man["done"] = [0, 1]
    man["parts"].pop("2")
    (out / store.part_name(2)).unlink()
    store.write_manifest(out, man)
    assert main(["report", str(out), "--out", str(tmp_path / "rep")]) == 2
    assert "incomplete: 2 of 3 chunks" in capsys.readouterr().err
    assert main(["report", str(out), "--out", str(tmp_path / "rep"), "--allow-partial"]) == 0
    assert "partial: 10 of 12 walkers" in (tmp_path / "rep" / "index.html").read_text()


def test_a_failed_warmup_leaves_no_directory(tmp_path, capsys):
    out = tmp_path / "never"
    assert _sweep("--out", str(out), "--model", "literal") == 2
    assert "does not walk steadily" in capsys.readouterr().err
    assert not out.exists()


def test_a_corrupt_manifest_is_a_clear_error(done, tmp_path, capsys):
    out = _copy(done, tmp_path)
    (out / store.MANIFEST).write_text("{not json")
    assert _sweep("--out", str(out)) == 2
    assert "corrupt manifest" in capsys.readouterr().err
    assert main(["report", str(out), "--out", str(tmp_path / "r")]) == 2


def test_ctrl_c_stops_the_workers_and_the_sweep_resumes(tmp_path):
    cfg = tmp_path / "slow.toml"
    text = SMOKE.read_text().replace("chunk_size = 5", "chunk_size = 1")
    cfg.write_text(text.replace("horizon_s = 3.0", "horizon_s = 6.0"))
    out = tmp_path / "int"
    cmd = [
        sys.executable,
        "-m",
        "pipeline.cli",
        "sweep",
        str(cfg),
        "--out",
        str(out),
        "--workers",
        "2",
        "--threads",
        "2",
        "--quiet",
    ]
    proc = subprocess.Popen(cmd, cwd=ROOT, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 180
    while time.time() < deadline:
        man = store.read_manifest(out) if (out / store.MANIFEST).exists() else None
        if man and len(man["done"]) >= 1:
            break
        time.sleep(0.01)
    t0 = time.time()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert time.time() - t0 < 10
    assert "interrupted:" in err and "/12 chunks done" in err and "Traceback" not in err
    k = len(store.read_manifest(out)["done"])
    assert 1 <= k < 12 and not (out / store.LOCK).exists()
    assert main(["sweep", str(cfg), "--out", str(out), "--quiet"]) == 0
    assert len(store.read_dataset(out)) == 12


# --- bad input: exit 2, a clear message, nothing written ------------------------------------


@pytest.mark.parametrize(
    "argv, msg",
    [
        (["simulate", "--phi-m", "nan"], "--phi-m: must be finite"),
        (["simulate", "--phi-m", "inf"], "--phi-m: must be finite"),
        (["simulate", "--phi-m", "1e300"], "--phi-m: must be within [-pi, pi]"),
        (["simulate", "--force", "abc"], "--force: must be a number, got 'abc'"),
        (["simulate", "--dt", "0.01"], "--dt: must be <= 0.002 s"),
        (["simulate", "--threads", "-1"], "--threads: must be >= 1"),
        (["simulate", "--threads", "0"], "--threads: must be >= 1"),
        (["simulate", "--onset-phase", "1"], "--onset-phase: must be in [0, 1)"),
        (["simulate", "--plot", "x.txt"], "--plot x.txt: must end in .png or .svg or .pdf"),
        (["simulate", "--trace", "/nonexistent/dir/t.parquet"], "does not exist"),
        (["simulate", "--animate", "x.mp4"], "--animate x.mp4: must end in .gif"),
        (["sweep", str(SMOKE), "--chunk-size", "0"], "--chunk-size: must be >= 1"),
        (["sweep", str(SMOKE), "--chunk-size", "-3"], "--chunk-size: must be >= 1"),
        (["sweep", str(SMOKE), "--workers", "0"], "--workers: must be >= 1"),
        (["sweep", str(SMOKE), "--out", "/etc/hostname/x"], "is under the file /etc/hostname"),
        (["cycle", "--seed", "-1"], "--seed: must be >= 0"),
        (["calibrate", "x.toml", "--generations", "0"], "--generations: must be >= 1"),
    ],
)
def test_bad_arguments_exit_2_before_any_work(argv, msg, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert msg in err, err
    assert "invalid _" not in err and "Traceback" not in err
    assert not list(tmp_path.iterdir())  # nothing written


def test_report_on_an_empty_or_foreign_directory(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["report", str(tmp_path / "empty")]) == 2
    assert "not a flexwalk dataset" in capsys.readouterr().err
    assert main(["report", str(tmp_path / "none")]) == 2
    assert "not a directory" in capsys.readouterr().err


def test_simulate_and_configs_share_the_axis_limits():
    """`window 0` and the phi_m bounds mean the same in both (one axis table)."""
    from pipeline.cli import build_parser

    a = build_parser().parse_args(["simulate", "--window", "0"])
    assert a.ax_window_s == 0.0
    assert config_from_dict({"axes": {"window_s": [0.0]}}).walkers["window_s"][0] == 0.0
    from kernels.validate import InputError

    with pytest.raises(InputError, match="axes.phi_m: must be"):
        config_from_dict({"axes": {"phi_m": [1e300]}})


# --- conventions ------------------------------------------------------------------------------


def test_version_and_usage(capsys):
    from pipeline import __version__

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"flexwalk {__version__}"
    assert main([]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: flexwalk") and "simulate" in err and "cycle" in err


def test_json_stdout_is_only_json_and_a_short_run_is_walking(tmp_path):
    gif = tmp_path / "w.gif"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "pipeline.cli",
            "simulate",
            "--t-end",
            "3",
            "--json",
            "--threads",
            "2",
            "--animate",
            str(gif),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)  # the Taichi banner went to stderr
    assert "[Taichi]" in p.stderr
    assert d["outcome"] == "walking" and "short run" in d["note"] and d["distance_m"] > 3
    assert gif.read_bytes()[:6] in (b"GIF87a", b"GIF89a")


def test_simulate_allocates_only_what_it_writes(ti_backend):
    from kernels.params import load_reading
    from pipeline.stages.trace import COARSE_SAMPLES, simulate_one

    _, tr = simulate_one(load_reading("walking"), ti_backend, t_end=120.0, full_trace=False)
    assert len(tr) <= COARSE_SAMPLES + 1
    with pytest.raises(ValueError, match="GiB"):
        simulate_one(load_reading("walking"), ti_backend, t_end=1e5)


def test_models_and_info(done, capsys):
    assert main(["models", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows["walking-neural"]["default"] and not rows["walking"]["default"]
    assert sum(r["default"] for r in rows.values()) == 1 and not rows["walking"]["calibrated"]
    assert rows["walking-paper"]["calibrated"] and not rows["walking-neural"]["calibrated"]
    assert main(["info", str(done), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["complete"] and info["walkers_done"] == 12 and info["n_walkers"] == 12
    assert sum(info["outcomes"].values()) == 12 and info["sweep_name"] == "smoke"
    assert main(["info", str(done)]) == 0
    assert "complete: True (3/3 chunks, 12/12 walkers)" in capsys.readouterr().out


def test_progress_lines_when_not_a_terminal(tmp_path):
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "pipeline.cli",
            "sweep",
            str(SMOKE),
            "--out",
            str(tmp_path / "o"),
            "--threads",
            "2",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert p.returncode == 0, p.stderr
    lines = [x for x in p.stderr.splitlines() if "walkers (" in x]
    assert lines and lines[-1].endswith("12/12 walkers (100%)")
    assert "outcomes:" in p.stderr and f"dataset: {tmp_path / 'o'}" in p.stderr


# --- resources ----------------------------------------------------------------------------------


def test_a_grid_is_expanded_only_for_the_rows_asked_for():
    small = config_from_dict(
        {"axes": {"force_N": [0.0, 10.0, 20.0], "onset_phase": [0.0, 0.5], "phi_m": [0.1, 0.2]}}
    )
    w = small.walkers
    combos = list(itertools.product([0.0, 10.0, 20.0], [0.0, 0.5]))
    assert w.n == 12
    got = list(zip(w["force_N"], w["onset_phase"], strict=True))[::2]
    assert got == combos
    ids = np.array([11, 3, 7])
    assert w.take(ids)["phi_m"].tolist() == [w["phi_m"][i] for i in ids]
    big = config_from_dict(
        {
            "axes": {
                "force_N": {"start": 0.0, "stop": 9999.0, "step": 1.0},
                "onset_phase": {"count": 1000},
            }
        }
    )
    assert big.n_walkers == 10**7
    assert big.walkers.take(np.array([10**7 - 1]))["force_N"].tolist() == [9999.0]
    # nothing was expanded: the table holds the axes' values only (was 2 GB as columns)
    held = sum(np.asarray(v).nbytes for v in big.walkers._grid.values())
    assert big.walkers._cols is None and held < 1_000_000


def test_compare_counts_flips_and_f50_changes(done, tmp_path, capsys):
    df = store.read_dataset(done)
    flipped = df.copy()
    i = int(np.flatnonzero(flipped.outcome.astype(str) == "walking")[0])
    flipped.loc[i, "outcome"] = "fell_forward"
    (tmp_path / "b").mkdir()
    store.write_part(tmp_path / "b", 0, flipped, store.provenance(done))
    fig = tmp_path / "cmp.png"
    assert main(["compare", str(done), str(tmp_path / "b"), "--json", "--figure", str(fig)]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["matched"] == 12 and r["outcome_flips"] == 1
    assert r["flips"] == {"walking -> fell_forward": 1}
    assert fig.read_bytes()[:4] == b"\x89PNG"
    assert main(["compare", str(done), str(tmp_path / "nothing")]) == 2
