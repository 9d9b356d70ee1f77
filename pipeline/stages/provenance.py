"""What a dataset records about how it was made (the config, the readings, the backend, the
versions, the commit), and the resume key: the code whose changes change a dataset's rows."""

from __future__ import annotations

import ast
import datetime as dt
import hashlib
import json
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy
import pandas as pd
import pyarrow as pa

from kernels import params as kparams
from kernels.backend import BackendSpec
from pipeline import __version__
from pipeline.stages.config import SweepConfig
from pipeline.stages.warmup import Warmup

_RUN_STARTED = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())  # this process's start


def script_provenance() -> dict:
    """What a script's JSON output records of where it came from: the commit, the command
    line, the UTC date and flexwalk's version (`scripts/*.py` put it under "provenance")."""

    return {
        "git_commit": git_commit(),
        "command": shlex.join(["python", *sys.argv]),
        "date_utc": dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "flexwalk_version": __version__,
    }


def git_commit() -> str | None:
    """The checkout's commit (with "-dirty" for uncommitted changes), or None outside git."""

    root = Path(__file__).resolve().parents[2]
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return sha + ("-dirty" if dirty.strip() else "")


def sweep_provenance(cfg: SweepConfig, warm: dict[str, Warmup], spec: BackendSpec) -> dict:

    # deferred: loads taichi
    import taichi

    return {
        "flexwalk_version": __version__,
        "config_path": cfg.path,
        "config_text": cfg.text,
        "config_sha256": cfg.sha256,
        "sweep_name": cfg.name,
        "axes": list(cfg.axis_names),
        "models": {name: w.reading.to_dict() for name, w in warm.items()},
        "warmup": {
            name: {"t_touchdown_s": w.t_touchdown, "stride_s": w.stride_s, "step_s": w.step_s}
            for name, w in warm.items()
        },
        "dt_s": cfg.settings.dt_s,
        "warmup_s": cfg.settings.warmup_s,
        "horizon_s": cfg.settings.horizon_s,
        "thresholds": cfg.thresholds.__dict__,
        "friction_check": cfg.settings.friction_check,
        "early_exit": {
            "on": cfg.settings.early_exit,
            "eps": cfg.settings.early_exit_eps,
            "strides": cfg.settings.early_exit_strides,
        },
        "backend": {"kind": spec.kind, "arch": spec.arch},
        "taichi_version": ".".join(map(str, taichi.__version__)),
        "numpy_version": numpy.__version__,
        "pandas_version": pd.__version__,
        "pyarrow_version": pa.__version__,
        "git_commit": git_commit(),
        "run_started_utc": _RUN_STARTED,
        "python_version": platform.python_version(),
    }


# The code whose changes change a dataset's rows is every module of kernels/ and pipeline/
# (a new module counts without being listed) but these, which never shape a row: the tools
# beside the sweep, the estimators and the report over finished datasets, the CLI, the peers.
NOT_NUMERIC = (
    "kernels/peers/*.py",
    "kernels/derive.py",
    "pipeline/analysis/*.py",
    "pipeline/cli/*.py",
    "pipeline/stages/report/*.py",
    "pipeline/tools/*.py",
)


ROOT = Path(__file__).resolve().parents[2]


def numeric_files(root: Path = ROOT) -> list[Path]:
    """The modules `code_sha256` hashes: kernels/ and pipeline/ but `NOT_NUMERIC`."""
    skip = {f for pattern in NOT_NUMERIC for f in root.glob(pattern)}
    every = sorted(root.glob("kernels/**/*.py")) + sorted(root.glob("pipeline/**/*.py"))
    return [f for f in every if f not in skip]


def code_sha256(root: Path = ROOT) -> str:
    """sha256 of the numeric code's syntax trees without docstrings: a comment-only or
    docstring-only edit keeps a dataset resumable, any change to the code does not."""
    h = hashlib.sha256()
    for f in numeric_files(root):
        tree = ast.parse(f.read_text())
        for node in ast.walk(tree):
            if not isinstance(
                node, ast.Module | ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef
            ):
                continue  # only these hold docstrings
            body = node.body
            if (
                body
                and isinstance(body[0], ast.Expr)
                and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)
            ):
                node.body = body[1:] or [ast.Pass()]
        h.update(str(f.relative_to(root)).encode() + ast.dump(tree).encode())
    return h.hexdigest()


def resume_key(cfg: SweepConfig, chunk: int) -> dict:
    """What a resume must share with the run that wrote the dataset, part by part."""

    h = hashlib.sha256()
    for m in cfg.models:
        h.update(
            json.dumps(kparams.load_reading(m).to_dict(), sort_keys=True, default=str).encode()
        )
    meaning = cfg.meaning()
    return {
        "config_sha256": hashlib.sha256(json.dumps(meaning, sort_keys=True).encode()).hexdigest(),
        "config": meaning,  # kept in the manifest, to name what a refused resume changed
        "chunking": {"chunk_size": chunk},
        "models_sha256": h.hexdigest(),
        "code_sha256": code_sha256(),
    }
