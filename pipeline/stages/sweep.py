"""A sweep: the warm-ups, then every chunk not yet done (in this process, in spawned worker
processes or on a Dask cluster), then the traced walkers; resumable, and Ctrl-C keeps what
finished."""

from __future__ import annotations

import multiprocessing as mp
import signal
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pyarrow as pa

from kernels import params as kparams
from kernels.backend import Backend, BackendSpec
from kernels.registry import make_backend
from pipeline import axes
from pipeline.stages import dask_exec, resume, store
from pipeline.stages.config import SweepConfig
from pipeline.stages.fig3 import record_boundary, record_fig3
from pipeline.stages.files import DirLock
from pipeline.stages.provenance import resume_key, sweep_provenance
from pipeline.stages.run import ChunkTask, EarlyExit, chunk_frame
from pipeline.stages.warmup import run_warmup

_WORKER: dict = {}


def _worker_backend(spec: BackendSpec) -> Backend:
    """The backend of this worker process, built once from `spec` (spawned, never forked)."""
    if _WORKER.get("spec") != spec:
        _WORKER["backend"] = make_backend(spec)
        _WORKER["spec"] = spec
    return _WORKER["backend"]


def _worker_chunk(task: ChunkTask) -> int:
    """Run one chunk in a worker process and write its part file atomically."""

    df = chunk_frame(task, _worker_backend(task.spec))
    store.write_part(Path(task.out), task.chunk, df, task.provenance, task.schema)
    return task.chunk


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

    out = Path(out)
    t0 = time.perf_counter()
    chunk = chunk_size or cfg.settings.chunk_size
    if chunk < 1:
        raise store.StoreError(f"chunk size: must be >= 1, got {chunk}")
    n = cfg.n_walkers
    n_chunks = -(-n // chunk)
    store.check_writable(out)
    key = resume_key(cfg, chunk)
    resume.refuse_another_sweep(out, key, n_chunks, overwrite)  # before the warm-ups
    st = cfg.settings
    warm = {}
    for m in cfg.models:  # before anything is written: a reading that does not walk leaves no trace
        if not quiet:
            print(f"{cfg.name}: warm-up of {m!r} ({st.warmup_s:g} s of gait)", file=sys.stderr)
        warm[m] = run_warmup(
            kparams.load_reading(m), backend, st.dt_s, st.warmup_s, cfg.thresholds.h_fall_m
        )
    with DirLock(out):
        # the key covers the chunking, the model readings and the code too, so a resume
        # never mixes chunkings, readings or code versions
        done = resume.prepare(out, key, n_chunks, overwrite, n)
        prov = sweep_provenance(cfg, warm, backend.spec)  # once: it runs git
        how = Execution(workers, threads, quiet, executor, scheduler, dask_worker_timeout_s)
        n_run, t_sweep = _run_chunks(cfg, out, backend, warm, prov, done, chunk, how)
        t_sweep -= t0
        if st.fig3_traces and not store.has_fig3(out):
            record_fig3(out, warm, backend, st.horizon_s, cfg.thresholds, prov)
        if st.fig3_traces and not store.has_boundary(out):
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


@dataclass(frozen=True)
class Execution:
    """How a sweep's chunks run: `workers` processes (1: this one) sharing `threads`, on
    `executor` "local" or "dask" (at `scheduler`, waiting at most `dask_worker_timeout_s`
    for a worker), with progress lines unless `quiet`."""

    workers: int = 1
    threads: int = 2
    quiet: bool = False
    executor: str = "local"
    scheduler: str | None = None
    dask_worker_timeout_s: float | None = None


def _run_chunks(
    cfg: SweepConfig,
    out: Path,
    backend: Backend,
    warm: dict,
    prov: dict,
    done: set[int],
    chunk: int,
    how: Execution,
) -> tuple[int, float]:
    """Run the chunks not `done`; returns (walkers run, perf_counter at the end). Ctrl-C
    stops every worker, keeps the chunks that finished, and re-raises KeyboardInterrupt
    with `store.Interrupted.last` set to a one-line account."""

    n = cfg.n_walkers
    n_chunks = -(-n // chunk)
    st = cfg.settings
    worker_spec = replace(backend.spec, threads=max(1, how.threads // max(1, how.workers)))
    early_exit = EarlyExit.from_settings(st)
    schema = axes.schema(cfg.axis_names)

    task = _TaskMaker(cfg, warm, str(out.resolve()), prov, schema, worker_spec, early_exit, chunk)
    todo = [c for c in range(n_chunks) if c not in done]
    size = {c: min((c + 1) * chunk, n) - c * chunk for c in range(n_chunks)}
    progress = _Progress(cfg.name, n, sum(size[c] for c in done), how.quiet)
    n_run = 0

    def finished(c: int) -> None:
        nonlocal n_run
        resume.mark_done(out, c)
        n_run += size[c]
        progress.update(size[c])

    try:
        if how.executor == "dask":
            dask_exec.run_tasks(
                {c: task(c) for c in todo},
                _worker_chunk,
                finished,
                scheduler=how.scheduler,
                workers=how.workers,
                no_worker_timeout_s=how.dask_worker_timeout_s or dask_exec.NO_WORKER_TIMEOUT_S,
            )
        elif how.workers <= 1:
            for c in todo:
                store.write_part(out, c, chunk_frame(task(c), backend), prov, schema)
                finished(c)
        else:
            _run_pool(todo, task, how.workers, finished)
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


@dataclass(frozen=True)
class _TaskMaker:
    """Chunk c's self-contained `ChunkTask`: its rows of the walker table, one part per
    model reading (one kernel call each), and everything a worker needs besides."""

    cfg: SweepConfig
    warm: dict
    out: str
    prov: dict
    schema: pa.Schema
    spec: BackendSpec
    early_exit: EarlyExit
    chunk: int

    def __call__(self, c: int) -> ChunkTask:
        ids = np.arange(c * self.chunk, min((c + 1) * self.chunk, self.cfg.n_walkers))
        table = self.cfg.walkers.take(ids)
        models = table["model"]
        parts = []
        for m in sorted(set(models)):
            sel = models == m
            parts.append((self.warm[m], {k: v[sel] for k, v in table.items()}, ids[sel]))
        st = self.cfg.settings
        return ChunkTask(
            c,
            parts,
            st.horizon_s,
            self.cfg.thresholds,
            self.out,
            self.prov,
            self.schema,
            self.spec,
            self.early_exit,
            st.friction_check,
        )


def _ignore_sigint() -> None:

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops the pool


def _run_pool(todo: list[int], task, workers: int, finished) -> None:
    """Spawned worker processes (never forked: Taichi). On Ctrl-C the parent terminates
    them at once; chunks already finished stay recorded."""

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

        self.name, self.total, self.done, self.quiet = name, total, initial, quiet
        self.bar = None
        self.next_pct = 10 * (100 * initial // max(1, total) // 10 + 1)
        if not quiet and sys.stderr.isatty():
            # deferred: loads tqdm
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="walker", desc=name, smoothing=0.1)

    def update(self, k: int) -> None:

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
