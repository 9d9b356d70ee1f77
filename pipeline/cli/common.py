"""What every `flexwalk` command shares: exit codes, argument types, the backend, output
paths, number formatting and the one-line OS error."""

from __future__ import annotations

import argparse
import errno
import math
import os
from pathlib import Path

import numpy as np

from kernels import taichi_backend
from kernels.backend import Backend, BackendSpec
from kernels.registry import make_backend

EXIT_USAGE = 2


EXIT_INTERRUPTED = 130  # 128 + SIGINT, as a shell reports it


EXIT_FAILURE = 1  # the inputs were right, but the machine could not do it (disk full)


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Defaults in the help, except where there is none or the help already says it."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if action.default is None or action.default is False or "default:" in text:
            return text
        return super()._get_help_string(action) or text


class UsageError(Exception):
    """Bad user input: printed as one line, exit code 2."""


def _number(v: str) -> float:
    try:
        x = float(v)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {v!r}") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"must be finite, got {v!r}")
    return x


def _angle(v: str) -> float:
    # deferred: loads pandas, pyarrow
    from pipeline.stages.config import parse_angle

    try:
        x = parse_angle(v)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    if abs(x) > math.pi:
        raise argparse.ArgumentTypeError(f"must be within [-pi, pi] rad, got {v!r}")
    return x


def _nonneg(v: str) -> float:
    x = _number(v)
    if not x >= 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {v}")
    return x


def _pos(v: str) -> float:
    x = _number(v)
    if not x > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {v}")
    return x


def _int_at_least(lo: int):
    """An integer argument type with a floor."""

    def parse(v: str) -> int:
        try:
            x = int(v)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer, got {v!r}") from None
        if x < lo:
            raise argparse.ArgumentTypeError(f"must be >= {lo}, got {v}")
        return x

    return parse


_posint, _nonneg_int = _int_at_least(1), _int_at_least(0)


def _axis(name: str):
    """An argument type that applies the sweep axis's own bounds (`pipeline.axes`), so that
    `simulate` and configs accept the same values."""
    # deferred: loads pyarrow
    from pipeline.axes import AXIS

    ax = AXIS[name]

    def parse(v: str) -> float:
        x = _angle(v) if ax.kind == "angle" else _number(v)
        problem = ax.check(x)
        if problem:
            raise argparse.ArgumentTypeError(problem)
        return x

    parse.__name__ = name  # argparse names the type in its messages
    return parse


def _dt(v: str) -> float:
    # deferred: loads pandas, pyarrow
    from pipeline.stages.config import DT_MAX_S

    x = _pos(v)
    if x > DT_MAX_S:
        raise argparse.ArgumentTypeError(f"must be <= {DT_MAX_S:g} s for a stable RK4, got {v}")
    return x


def _backend(args) -> Backend:
    """The backend the arguments ask for (`kernels.backend`): Taichi on --arch, or NumPy."""

    kind = getattr(args, "backend", "taichi")
    if kind == "numpy" and getattr(args, "arch", "cpu") != "cpu":
        raise UsageError("--arch: the numpy backend runs on the CPU only")
    spec = BackendSpec(kind, getattr(args, "arch", "cpu"), getattr(args, "threads", None))
    try:
        return make_backend(spec)
    except taichi_backend.BackendError as e:
        raise UsageError(str(e)) from None


PLOT_FORMATS = (".png", ".svg", ".pdf")


def _out_file(path: str | None, flag: str, suffixes: tuple[str, ...]) -> None:
    """Refuse an output file before any work: wrong suffix, or no directory to write it in."""
    if path is None:
        return

    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise UsageError(f"{flag} {path}: must end in {' or '.join(suffixes)}")
    if p.is_dir():
        raise UsageError(f"{flag} {path}: is a directory")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{flag} {path}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise UsageError(f"{flag} {path}: directory {parent} is not writable")
    refuse_inside_dataset(parent, f"{flag} {path}")


def refuse_inside_dataset(d: str | Path, what: str) -> None:
    """Refuse an output into, or under, a flexwalk dataset: every reader of the dataset
    (pd.read_parquet on its folder, pyarrow) takes every file in it as part of it. Only the
    sweep that owns a dataset writes there."""
    # deferred: loads pyarrow, pandas
    from pipeline.stages.store import dataset_holding

    held = dataset_holding(d)
    if held is not None:
        raise UsageError(
            f"{what}: inside the flexwalk dataset {held}, which would then read it as part of "
            "its data; write it outside the dataset"
        )


def _out_dir(path: str, flag: str) -> None:
    """Refuse an output directory that cannot be one: a file, under a file, or under a
    flexwalk dataset (the directory itself may be one: a sweep's own --out)."""

    p = Path(path).absolute()
    refuse_inside_dataset(p.parent, f"{flag} {path}")
    for q in (p, *p.parents):
        if q.exists():
            if not q.is_dir():
                what = "is a file" if q == p else f"is under the file {q}"
                raise UsageError(f"{flag} {path}: {what}")
            if not os.access(q, os.W_OK):
                raise UsageError(f"{flag} {path}: {q} is not writable")
            return


def _fmt(x) -> str:
    return "n/a" if x is None else f"{x:.3f}"


def _g(v) -> str:
    return "n/a" if v is None else f"{v:.4g}" if isinstance(v, float) else str(v)


def _plain(v):
    """A dataset value as JSON: floats keep every bit (repr), NaN as null."""

    if isinstance(v, bool | np.bool_):
        return bool(v)
    if isinstance(v, int | np.integer):
        return int(v)
    if isinstance(v, float | np.floating):
        return None if np.isnan(v) else float(v)
    return str(v)


def _os_error(e: OSError) -> str:
    """One line for an OS error, with what is safe to do next."""

    where = f"writing {e.filename}" if e.filename else "input/output"
    why = e.strerror or str(e)
    if e.errno in (errno.ENOSPC, errno.EFBIG, errno.EDQUOT):
        return (
            f"{where}: {why}; the chunks already written are kept (the manifest lists them): "
            "free space or raise the limit, then run the same command again to resume"
        )
    return f"{where}: {why}"


STEPS_PER_S_PER_THREAD = 5.0e6  # walker-steps/s, this kernel on one 2.6 GHz core (make bench)


def _estimate(cfg, threads: int) -> str:
    """One line before a sweep: its size and an upper bound on its time (every walker to
    the horizon at the benchmarked step rate; early exit and falls make it shorter)."""
    st = cfg.settings
    steps = cfg.n_walkers * st.horizon_s / st.dt_s
    t = steps / (STEPS_PER_S_PER_THREAD * threads)
    text = (
        "a second"
        if t < 1.5
        else f"{t:.0f} s"
        if t < 120
        else f"{t / 60:.0f} min"
        if t < 7200
        else f"{t / 3600:.1f} h"
    )
    return (
        f"{cfg.name}: {cfg.n_walkers:,} walkers, {st.horizon_s:g} s each after onset; at "
        f"most about {text} on {threads} thread(s) (early exit shortens it)"
    )


def add_execution(p) -> None:
    """--workers, --executor and --scheduler: how a sweep's chunks run (`flexwalk sweep`, and
    the sweep `flexwalk sensitivity` runs)."""
    p.add_argument("--workers", type=_posint, default=1, help="worker processes (spawned)")
    p.add_argument(
        "--executor",
        choices=("local", "dask"),
        default="local",
        help="local processes, or dask.distributed tasks (pip install 'flexwalk[dask]')",
    )
    p.add_argument("--scheduler", default=None, help="dask scheduler address, e.g. tcp://HOST:8786")
