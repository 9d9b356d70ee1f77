"""The command line: simulate's JSON, clear errors with exit code 2."""

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from pipeline.cli import main

ROOT = Path(__file__).resolve().parent.parent


def test_simulate_json_trace_and_plot(ti_backend, tmp_path, capsys):
    tr, png = tmp_path / "t.parquet", tmp_path / "f.png"
    argv = ["simulate", "--t-end", "12", "--json", "--trace", str(tr), "--plot", str(png)]
    assert main(argv) == 0
    s = json.loads(capsys.readouterr().out)
    for k in (
        "outcome",
        "t_fall_s",
        "mean_speed_mps",
        "step_period_s",
        "stride_length_m",
        "n_steps",
        "knee_angle_at_bsp_rad",
    ):
        assert k in s
    assert s["outcome"] == "walking" and s["t_fall_s"] is None
    df = pd.read_parquet(tr)
    assert {"t_s", "x1", "x2", "knee_a_rad"} <= set(df.columns) and len(df) > 1000
    assert png.stat().st_size > 10_000


def test_simulate_push_by_phase_and_pi_angle(ti_backend, capsys):
    argv = [
        "simulate",
        "--t-end",
        "18",
        "--force",
        "150",
        "--onset-phase",
        "0.25",
        "--phi-m",
        "0.05pi",
        "--json",
    ]
    assert main(argv) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["outcome"] == "fell_forward" and s["t_fall_s"] > s["push"]["onset_s"]


@pytest.mark.parametrize(
    "argv, msg",
    [
        (["simulate", "--model", "nope"], "model reading not found"),
        (["simulate", "--onset", "3", "--onset-phase", "0.2"], "give one, not both"),
        (["simulate", "--t-end", "5", "--force", "50", "--onset-phase", "0.5"], "after the end"),
    ],
)
def test_bad_input_exits_2_with_a_message(ti_backend, argv, msg, capsys):
    assert main(argv) == 2
    assert msg in capsys.readouterr().err


def test_argument_errors_exit_2():
    for argv in (
        ["simulate", "--dt", "-1"],
        ["simulate", "--onset-phase", "1.5"],
        ["simulate", "--phi-m", "fastpi"],
    ):
        p = subprocess.run(
            [sys.executable, "-m", "pipeline.cli", *argv], cwd=ROOT, capture_output=True, text=True
        )
        assert p.returncode == 2, p.stderr
        assert "error" in p.stderr


def test_unavailable_arch_is_a_clear_error():
    """An arch Taichi does not know is refused by argparse; CUDA, where the machine has no
    GPU, by the backend (either way exit 2 and one line; on a GPU machine it runs)."""
    code = "from pipeline.cli import main; import sys; sys.exit(main(['simulate', '--arch', 'cuda', '--t-end', '1']))"
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    if p.returncode != 0:
        assert p.returncode == 2 and "--arch cuda" in p.stderr
        assert "Traceback" not in p.stderr
    p = subprocess.run(
        [sys.executable, "-m", "pipeline.cli", "simulate", "--arch", "tpu"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2 and "invalid choice: 'tpu'" in p.stderr


@pytest.mark.parametrize("arch", ["cpu", "cuda", "vulkan", "metal"])
def test_kernel_compiles_or_the_arch_is_refused_cleanly(arch):
    """Where a backend is available the kernel compiles and runs; elsewhere a clear error.

    What it tests on a CPU-only machine (CI): the CPU kernel compiles and runs, and each GPU
    arch is refused with exit 2 and a one-line message. It cannot catch a GPU compile failure
    there; that needs a machine with the GPU (docs/PERFORMANCE.md)."""
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "pipeline.cli",
            "simulate",
            "--arch",
            arch,
            "--t-end",
            "0.5",
            "--json",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    if p.returncode == 0:
        assert json.loads(p.stdout.strip().splitlines()[-1])["t_end_s"] == pytest.approx(0.5)
    else:
        assert p.returncode == 2 and f"--arch {arch}: backend not available" in p.stderr
        assert arch != "cpu"
