"""The run stage: per-walker kernel inputs from the axis table, one kernel call per chunk and
model reading, one dataset row per walker out (`pipeline.axes` declares both)."""

from __future__ import annotations

import ast
import hashlib
import json
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa

from kernels import params as kparams
from kernels.backend import Backend, BackendSpec
from kernels.layout import DiscView, S
from kernels.params import PI
from kernels.registry import make_backend
from pipeline import axes, scenario
from pipeline.stages import store
from pipeline.stages.classify import OUTCOMES, Thresholds, outcome, recovered, summarize
from pipeline.stages.conditions import walker_cycles
from pipeline.stages.config import SweepConfig
from pipeline.stages.warmup import Warmup, unperturbed_touchdowns


@dataclass(frozen=True)
class EarlyExit:
    """Retire a walker as walking once it is back on the limit cycle: `strides` consecutive
    leg A touchdowns, after the push and the phi_m window, within `eps` (scaled distance,
    `kernels.events.settle`) of the cycle's section state. eps = 0: off."""

    eps: float = 0.0
    strides: int = 0

    @classmethod
    def from_settings(cls, st) -> EarlyExit:
        """The early exit a config's `[settings]` ask for (off when early_exit = false)."""
        return cls(st.early_exit_eps, st.early_exit_strides) if st.early_exit else cls()


def run_chunk(
    warm: Warmup,
    walkers: dict[str, np.ndarray],
    ids: np.ndarray,
    horizon_s: float,
    thresholds: Thresholds,
    backend: Backend,
    walker_ids: np.ndarray | None = None,
    early_exit: EarlyExit = EarlyExit(),
    trace_every: int = 0,
    friction: bool = False,
) -> pd.DataFrame:
    """Simulate walkers `ids` (rows of the walker table `walkers`) from their warm-start
    snapshots; `walker_ids` (default `ids`) label the rows.

    The kernel inputs come from `pipeline.scenario` (the one translation of axis values),
    the dataset columns from the axis table (`pipeline.axes`). Returns one row per walker
    with the axes, the outcome and the metrics (SI units), in `axes.schema` order. With
    `trace_every` > 0 the first walker's trace (packed rows every that many steps, from its
    onset) is in ``df.attrs["trace"]``. `friction`: measure the peak friction ratio (else its
    column is NaN)."""
    r = warm.reading
    n = len(ids)
    cols = scenario.walker_columns({k: np.asarray(v)[ids] for k, v in walkers.items()}, n)
    table = axes.dataset_axes(list(cols))
    s, d, onset = scenario.start(warm, cols)
    # each walker's own limit cycle: its rhythm for the recovery test, and the early exit's
    cyc = walker_cycles(warm, cols, horizon_s, backend, thresholds.h_fall_m)
    fixed: dict = {
        "step_ref": cyc.step_s,
        "recover_tol": thresholds.recover_tol,
        "friction_check": float(friction),
    }
    if early_exit.eps > 0:
        fixed.update(
            scenario.early_exit_inputs(
                cols,
                onset,
                early_exit.eps,
                early_exit.strides,
                cyc.ref,
                cyc.inv,
                cyc.has_cycle,
            )
        )
    p, e = scenario.kernel_inputs(
        r,
        cols,
        onset,
        x_onset=s[:, S["x1"]],
        v_steady=warm.speed,
        cpg_target=warm.cpg_target(),
        **fixed,
    )
    n_steps = int(round(horizon_s / warm.dt))
    td0 = _touchdowns(d)
    s, d, tr = backend.simulate(
        r,
        s,
        p,
        e,
        d,
        n_steps,
        warm.dt,
        h_fall=thresholds.h_fall_m,
        trace_every=trace_every,
        n_trace=1 if trace_every else 0,
    )
    m = summarize(s, d, p)
    rec, t_rec = recovered(m, onset, cyc.step_s, thresholds)
    out = outcome(m, thresholds)
    ids_out = ids if walker_ids is None else np.asarray(walker_ids)
    data: dict[str, object] = {axes.WALKER_ID.name: ids_out.astype(np.int64)}
    for a in table:
        v = cols[a.name]
        data[a.column] = v.astype(object).astype(str) if a.is_text else v.astype(float)
        if a.over_pi_column:
            data[a.over_pi_column] = v.astype(float) / PI
    metrics = {
        "onset_s": onset,
        "outcome": pd.Categorical(out, categories=list(OUTCOMES)),
        "t_fall_s": m["t_fall_s"],
        "recovered": rec,
        "recovery_time_s": t_rec,
        "distance_m": m["distance_m"],
        "mean_speed_mps": m["mean_speed_mps"],
        "n_steps": m["n_steps"].astype(np.int64),
        "step_period_s": m["step_period_s"],
        "knee_at_bsp_mean_rad": m["knee_at_bsp_mean_rad"],
        "knee_at_bsp_last_rad": m["knee_at_bsp_last_rad"],
        "min_hip_height_m": m["min_hip_height_m"],
        "t_end_s": m["t_end_s"],
        "settled": m["settled"],
        "steps_to_fall": _touchdowns(d) - td0,
        "phase_shift": _phase_shifts(d, rec, warm, backend, onset, horizon_s, thresholds),
        "friction_ratio_peak": np.where(friction, m["friction_ratio_peak"], np.nan),
    }
    assert list(metrics) == [c.name for c in axes.OUTPUTS], "axes.OUTPUTS and run_chunk differ"
    data.update(metrics)
    df = pd.DataFrame(data)
    if trace_every:
        assert tr is not None, "a traced run returns its trace"
        df.attrs["trace"] = tr[0]
    return df


def phase_shift(t_td: np.ndarray, ref: np.ndarray, period: float) -> np.ndarray:
    """The phase shift (cycles, in [-0.5, 0.5)) of leg A touchdowns at times `t_td` (s)
    against the unperturbed walker's touchdown times `ref` (s, sorted; stride `period` s):
    against the nearest reference touchdown, positive is a phase advance (the touchdown
    comes early). Meaningful for a walker back on the cycle."""
    t = np.asarray(t_td, dtype=float)
    k = np.clip(np.searchsorted(ref, t), 1, len(ref) - 1)
    near = np.where(np.abs(ref[k] - t) < np.abs(ref[k - 1] - t), ref[k], ref[k - 1])
    lag = (t - near) / period
    return np.floor(lag + 0.5) - lag


def _phase_shifts(d, rec, warm, backend, onset, horizon_s, thresholds) -> np.ndarray:
    """`phase_shift` of every recovered walker (NaN for the others)."""
    out = np.full(len(rec), np.nan)
    if np.any(rec):
        t_end = float(np.max(onset)) + horizon_s + warm.stride_s
        ref = unperturbed_touchdowns(warm, backend, t_end, thresholds.h_fall_m)
        t_td = DiscView(d).t_td_a
        out[rec] = phase_shift(t_td[rec], ref, warm.stride_s)
    return out


def _touchdowns(d: np.ndarray) -> np.ndarray:
    """Touchdowns of either leg so far (the kernel counts them in the discrete state)."""
    v = DiscView(d)
    return np.asarray(v.n_td_a + v.n_td_b, dtype=float)


# ---------------------------------------------------------------------------------------------
# Whole sweeps


_RUN_STARTED = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())  # this process's start


def script_provenance() -> dict:
    """What a script's JSON output records of where it came from: the commit, the command
    line, the UTC date and flexwalk's version (`scripts/*.py` put it under "provenance")."""
    import datetime as dt
    import shlex
    import sys

    from pipeline import __version__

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


def _provenance(cfg: SweepConfig, warm: dict[str, Warmup], spec: BackendSpec) -> dict:
    import platform

    import numpy
    import taichi

    from pipeline import __version__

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


@dataclass(frozen=True)
class ChunkTask:
    """One chunk's work, self-contained: its own rows of the walker table, never all of it."""

    chunk: int
    parts: list  # (Warmup, walker table slice, walker ids), one per model reading
    horizon_s: float
    thresholds: Thresholds
    out: str
    provenance: dict
    schema: pa.Schema
    spec: BackendSpec
    early_exit: EarlyExit = EarlyExit()
    friction: bool = False  # [settings] friction_check


_WORKER: dict = {}


def _worker_backend(spec: BackendSpec) -> Backend:
    """The backend of this worker process, built once from `spec` (spawned, never forked)."""
    if _WORKER.get("spec") != spec:
        _WORKER["backend"] = make_backend(spec)
        _WORKER["spec"] = spec
    return _WORKER["backend"]


def chunk_frame(task: ChunkTask, backend: Backend) -> pd.DataFrame:
    """One chunk's rows, sorted by walker id."""
    dfs = [
        run_chunk(
            w,
            table,
            np.arange(len(ids)),
            task.horizon_s,
            task.thresholds,
            backend,
            ids,
            task.early_exit,
            friction=task.friction,
        )
        for w, table, ids in task.parts
    ]
    return pd.concat(dfs).sort_values("walker_id", kind="stable").reset_index(drop=True)


def _worker_chunk(task: ChunkTask) -> int:
    """Run one chunk in a worker process and write its part file atomically."""

    df = chunk_frame(task, _worker_backend(task.spec))
    store.write_part(Path(task.out), task.chunk, df, task.provenance, task.schema)
    return task.chunk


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


def _resume_key(cfg: SweepConfig, chunk: int) -> dict:
    """What a resume must share with the run that wrote the dataset, part by part."""

    h = hashlib.sha256()
    for m in cfg.models:
        h.update(
            json.dumps(kparams.load_reading(m).to_dict(), sort_keys=True, default=str).encode()
        )
    return {
        "config_sha256": cfg.sha256,
        "chunking": {"chunk_size": chunk},
        "models_sha256": h.hexdigest(),
        "code_sha256": code_sha256(),
    }


def run_sweep(
    cfg: SweepConfig,
    out,
    backend: Backend,
    *,
    workers: int = 1,
    threads: int = 2,
    overwrite: bool = False,
    quiet: bool = False,
    chunk_size: int | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    dask_worker_timeout_s: float | None = None,
) -> dict:
    """Run every missing chunk of `cfg` into directory `out`. Returns timing figures.

    One pass down: warm-ups, then self-contained `ChunkTask`s (each with its slice of the
    walker table, the dataset schema and the backend's spec), then the Fig. 3 traces.
    executor "local": in this process (`workers` = 1) or `workers` spawned processes;
    "dask": one task per chunk on a dask.distributed cluster (`scheduler` address, or a
    LocalCluster of `workers` processes; `dask_worker_timeout_s` bounds a wait on a cluster
    with no worker). Every path writes the same part files, and every worker rebuilds the
    same backend (arch and lanes included) from its spec. `out` is resolved here, so that a
    worker in another directory writes to the same place."""

    from pipeline.stages.warmup import run_warmup

    out = Path(out)
    t0 = time.perf_counter()
    chunk = chunk_size or cfg.settings.chunk_size
    if chunk < 1:
        raise store.StoreError(f"chunk size: must be >= 1, got {chunk}")
    n = cfg.n_walkers
    n_chunks = -(-n // chunk)
    store.check_writable(out)
    st = cfg.settings
    warm = {}
    for m in cfg.models:  # before anything is written: a reading that does not walk leaves no trace
        if not quiet:
            print(f"{cfg.name}: warm-up of {m!r} ({st.warmup_s:g} s of gait)", file=sys.stderr)
        warm[m] = run_warmup(
            kparams.load_reading(m), backend, st.dt_s, st.warmup_s, cfg.thresholds.h_fall_m
        )
    with store.DirLock(out):
        # the key covers the chunking, the model readings and the code too, so a resume
        # never mixes chunkings, readings or code versions
        done = store.prepare(out, _resume_key(cfg, chunk), n_chunks, overwrite, n)
        prov = _provenance(cfg, warm, backend.spec)  # once: it runs git
        n_run, t_sweep = _run_chunks(
            cfg,
            out,
            backend,
            warm,
            prov,
            done,
            chunk,
            workers,
            threads,
            quiet,
            executor,
            scheduler,
            dask_worker_timeout_s=dask_worker_timeout_s,
        )
        t_sweep -= t0
        if st.fig3_traces and not store.has_fig3(out):
            from pipeline.stages.fig3 import record_fig3

            record_fig3(out, warm, backend, st.horizon_s, cfg.thresholds, prov)
        if st.fig3_traces and not store.has_boundary(out):
            from pipeline.stages.fig3 import record_boundary

            record_boundary(out, warm, backend, st.horizon_s, cfg.thresholds, prov, st.warmup_s)
    wall = time.perf_counter() - t0
    return {
        "walkers": n,
        "walkers_run": n_run,
        "wall_s": wall,
        "sweep_s": t_sweep,
        "chunks": n_chunks,
        "chunks_skipped": len(done),
    }


def _run_chunks(
    cfg,
    out,
    backend,
    warm,
    prov,
    done,
    chunk,
    workers,
    threads,
    quiet,
    executor,
    scheduler,
    *,
    dask_worker_timeout_s: float | None = None,
) -> tuple[int, float]:
    """Run the chunks not `done`; returns (walkers run, perf_counter at the end). Ctrl-C
    stops every worker, keeps the chunks that finished, and re-raises KeyboardInterrupt
    with `store.Interrupted.last` set to a one-line account."""
    import sys
    from dataclasses import replace

    n = cfg.n_walkers
    n_chunks = -(-n // chunk)
    st = cfg.settings
    worker_spec = replace(backend.spec, threads=max(1, threads // max(1, workers)))
    early_exit = EarlyExit.from_settings(st)
    schema = axes.schema(cfg.axis_names)

    def task(c: int) -> ChunkTask:
        ids = np.arange(c * chunk, min((c + 1) * chunk, n))
        table = cfg.walkers.take(ids)
        models = table["model"]
        parts = []
        for m in sorted(set(models)):  # one kernel call per model reading in the chunk
            sel = models == m
            parts.append((warm[m], {k: v[sel] for k, v in table.items()}, ids[sel]))
        return ChunkTask(
            c,
            parts,
            st.horizon_s,
            cfg.thresholds,
            str(out.resolve()),
            prov,
            schema,
            worker_spec,
            early_exit,
            st.friction_check,
        )

    todo = [c for c in range(n_chunks) if c not in done]
    size = {c: min((c + 1) * chunk, n) - c * chunk for c in range(n_chunks)}
    progress = _Progress(cfg.name, n, sum(size[c] for c in done), quiet)
    n_run = 0

    def finished(c: int) -> None:
        nonlocal n_run
        store.mark_done(out, c)
        n_run += size[c]
        progress.update(size[c])

    try:
        if executor == "dask":
            from pipeline.stages.dask_exec import NO_WORKER_TIMEOUT_S, run_tasks

            run_tasks(
                {c: task(c) for c in todo},
                _worker_chunk,
                finished,
                scheduler=scheduler,
                workers=workers,
                no_worker_timeout_s=dask_worker_timeout_s or NO_WORKER_TIMEOUT_S,
            )
        elif workers <= 1:
            for c in todo:
                store.write_part(out, c, chunk_frame(task(c), backend), prov, schema)
                finished(c)
        else:
            _run_pool(todo, task, workers, finished)
    except KeyboardInterrupt:
        k = len((store.read_manifest(out) or {}).get("done", []))
        store.Interrupted.last = (
            f"interrupted: {k}/{n_chunks} chunks done; run the same command again to resume"
        )
        progress.close()
        if progress.bar:
            print("", file=sys.stderr)
        raise
    progress.close()
    return n_run, time.perf_counter()


def _ignore_sigint() -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops the pool


def _run_pool(todo: list[int], task, workers: int, finished) -> None:
    """Spawned worker processes (never forked: Taichi). On Ctrl-C the parent terminates
    them at once; chunks already finished stay recorded."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = mp.get_context("spawn")
    ex = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_ignore_sigint)
    try:
        futs = [ex.submit(_worker_chunk, task(c)) for c in todo]
        for f in as_completed(futs):
            finished(f.result())
    except KeyboardInterrupt:
        for p in list(getattr(ex, "_processes", {}).values()):
            p.terminate()
        ex.shutdown(wait=False, cancel_futures=True)
        raise
    ex.shutdown(wait=True)


class _Progress:
    """tqdm on a terminal; in a log (not a terminal), a line about every 10 %."""

    def __init__(self, name: str, total: int, initial: int, quiet: bool):
        import sys

        self.name, self.total, self.done, self.quiet = name, total, initial, quiet
        self.bar = None
        self.next_pct = 10 * (100 * initial // max(1, total) // 10 + 1)
        if not quiet and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="walker", desc=name, smoothing=0.1)

    def update(self, k: int) -> None:
        import sys
        import time

        self.done += k
        if self.bar:
            self.bar.update(k)
        elif not self.quiet:
            pct = 100 * self.done // max(1, self.total)
            if pct >= self.next_pct or self.done == self.total:
                stamp = time.strftime("%H:%M:%S")
                print(
                    f"{stamp} {self.name}: {self.done}/{self.total} walkers ({pct}%)",
                    file=sys.stderr,
                    flush=True,
                )
                self.next_pct = 10 * (pct // 10 + 1)

    def close(self) -> None:
        if self.bar:
            self.bar.close()
