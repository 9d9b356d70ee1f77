"""The run stage: per-walker kernel inputs from the axis table, one kernel call per chunk and
model reading, one dataset row per walker out (`pipeline.axes` declares both)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import pyarrow as pa

from kernels import batch
from kernels.backend import Backend, BackendSpec
from kernels.layout import SETTLE_COORDS
from kernels.params import PARAM_INDEX, PI
from kernels.registry import make_backend

from . import axes
from .classify import OUTCOMES, Thresholds, outcome, recovered, summarize
from .config import SweepConfig
from .warmup import Warmup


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
) -> pd.DataFrame:
    """Simulate walkers `ids` (rows of the walker table `walkers`) from their warm-start
    snapshots; `walker_ids` (default `ids`) label the rows.

    The kernel inputs and the dataset columns come from the axis table (`pipeline.axes`):
    an axis feeds its experiment input or overrides its model parameter. Returns one row per
    walker with the axes, the outcome and the metrics (SI units), in `axes.schema` order.
    """
    r = warm.reading
    n = len(ids)
    cols = {name: np.asarray(v)[ids] for name, v in walkers.items()}
    table = axes.dataset_axes(list(cols))
    phase = cols["onset_phase"].astype(float)
    s, d, onset = warm.snapshot(phase)
    exp = {a.exp: cols[a.name].astype(float) for a in table if a.exp}
    exp.update(onset=onset, t_stat=onset + exp["duration"], step_ref=warm.step_s,
               recover_tol=thresholds.recover_tol)  # fmt: skip
    if early_exit.eps > 0:
        ref, inv = warm.section()
        exp.update(settle_from=onset + np.maximum(exp["duration"], exp["window"]),
                   settle_eps=early_exit.eps, settle_k=float(early_exit.strides),
                   **{f"ref_{n}": ref[k] for k, n in enumerate(SETTLE_COORDS)},
                   **{f"inv_{n}": inv[k] for k, n in enumerate(SETTLE_COORDS)})  # fmt: skip
    e = batch.exp_rows(n, **exp)
    p = batch.param_rows(r, n)
    for a in table:
        if a.param:
            p[:, PARAM_INDEX[a.param]] = cols[a.name].astype(float)
    n_steps = int(round(horizon_s / warm.dt))
    s, d, _ = backend.simulate(r, s, p, e, d, n_steps, warm.dt, h_fall=thresholds.h_fall_m)
    m = summarize(s, d, r.params)
    rec, t_rec = recovered(m, onset, warm.step_s, thresholds)
    out = outcome(m, thresholds)
    ids_out = ids if walker_ids is None else np.asarray(walker_ids)
    data: dict[str, object] = {axes.WALKER_ID.name: ids_out.astype(np.int64)}
    for a in table:
        v = cols[a.name]
        data[a.column] = v.astype(object).astype(str) if a.kind == "model" else v.astype(float)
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
    }
    assert list(metrics) == [c.name for c in axes.OUTPUTS], "axes.OUTPUTS and run_chunk differ"
    data.update(metrics)
    return pd.DataFrame(data)


# ---------------------------------------------------------------------------------------------
# Whole sweeps


def _provenance(cfg: SweepConfig, warm: dict[str, Warmup], spec: BackendSpec) -> dict:
    import platform

    import numpy
    import taichi

    from . import __version__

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
        "early_exit": {
            "on": cfg.settings.early_exit,
            "eps": cfg.settings.early_exit_eps,
            "strides": cfg.settings.early_exit_strides,
        },  # fmt: skip
        "backend": {"kind": spec.kind, "arch": spec.arch},
        "taichi_version": ".".join(map(str, taichi.__version__)),
        "numpy_version": numpy.__version__,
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
        )  # fmt: skip
        for w, table, ids in task.parts
    ]
    return pd.concat(dfs).sort_values("walker_id", kind="stable").reset_index(drop=True)


def _worker_chunk(task: ChunkTask) -> int:
    """Run one chunk in a worker process and write its part file atomically."""
    from pathlib import Path

    from . import store

    df = chunk_frame(task, _worker_backend(task.spec))
    store.write_part(Path(task.out), task.chunk, df, task.provenance, task.schema)
    return task.chunk


def _resume_key(cfg: SweepConfig, chunk: int) -> str:
    import hashlib
    import json
    from pathlib import Path

    from kernels.params import load_reading

    h = hashlib.sha256(f"{cfg.sha256}:{chunk}".encode())
    for m in cfg.models:
        h.update(json.dumps(load_reading(m).to_dict(), sort_keys=True, default=str).encode())
    for f in sorted((Path(__file__).resolve().parent.parent / "kernels").glob("*.py")):
        h.update(f.read_bytes())
    return h.hexdigest()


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
) -> dict:
    """Run every missing chunk of `cfg` into directory `out`. Returns timing figures.

    One pass down: warm-ups, then self-contained `ChunkTask`s (each with its slice of the
    walker table, the dataset schema and the backend's spec), then the Fig. 3 traces.
    executor "local": in this process (`workers` = 1) or `workers` spawned processes;
    "dask": one task per chunk on a dask.distributed cluster (`scheduler` address, or a
    LocalCluster of `workers` processes). Every path writes the same part files, and every
    worker rebuilds the same backend (arch and lanes included) from its spec."""
    import sys
    import time
    from dataclasses import replace
    from pathlib import Path

    from kernels.params import load_reading

    from . import store
    from .warmup import run_warmup

    out = Path(out)
    t0 = time.perf_counter()
    chunk = chunk_size or cfg.settings.chunk_size
    n = cfg.n_walkers
    chunks = [np.arange(a, min(a + chunk, n)) for a in range(0, n, chunk)]
    # the hash covers the chunking, the model readings and the kernel code too, so a resume
    # never mixes chunkings, readings or code versions
    done = store.prepare(out, _resume_key(cfg, chunk), len(chunks), overwrite)
    st = cfg.settings
    warm = {
        m: run_warmup(load_reading(m), backend, st.dt_s, st.warmup_s, cfg.thresholds.h_fall_m)
        for m in cfg.models
    }
    worker_spec = replace(backend.spec, threads=max(1, threads // max(1, workers)))
    early_exit = EarlyExit.from_settings(st)
    prov = _provenance(cfg, warm, backend.spec)
    schema = axes.schema(cfg.axis_names)
    tasks: dict[int, ChunkTask] = {}
    for c, ids in enumerate(chunks):
        if c in done:
            continue
        models = cfg.walkers["model"][ids]
        parts = []
        for m in sorted(set(models)):  # one kernel call per model reading in the chunk
            sel = ids[models == m]
            parts.append((warm[m], {k: v[sel] for k, v in cfg.walkers.items()}, sel))
        tasks[c] = ChunkTask(c, parts, st.horizon_s, cfg.thresholds, str(out), prov, schema,
                             worker_spec, early_exit)  # fmt: skip
    show = not quiet and sys.stderr.isatty()
    bar = None
    if show:
        from tqdm import tqdm

        bar = tqdm(
            total=n,
            initial=sum(len(chunks[c]) for c in done),
            unit="walker",
            desc=cfg.name,
            smoothing=0.1,
        )
    n_run = 0

    def finished(c: int) -> None:
        nonlocal n_run
        store.mark_done(out, c)
        n_run += len(chunks[c])
        if bar:
            bar.update(len(chunks[c]))

    if executor == "dask":
        from .dask_exec import run_tasks

        run_tasks(tasks, _worker_chunk, finished, scheduler=scheduler, workers=workers)
    elif workers <= 1:
        for c, t in tasks.items():
            store.write_part(out, c, chunk_frame(t, backend), prov, schema)
            finished(c)
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        ctx = mp.get_context("spawn")
        with ProcessPoolExecutor(workers, mp_context=ctx) as ex:
            futs = [ex.submit(_worker_chunk, t) for t in tasks.values()]
            for f in as_completed(futs):
                finished(f.result())
    if bar:
        bar.close()
    t_sweep = time.perf_counter() - t0
    if st.fig3_traces and not store.has_fig3(out):
        from .fig3 import record_fig3

        record_fig3(out, warm, backend, st.horizon_s, cfg.thresholds, prov)
    wall = time.perf_counter() - t0
    return {
        "walkers": n,
        "walkers_run": n_run,
        "wall_s": wall,
        "sweep_s": t_sweep,
        "chunks": len(chunks),
        "chunks_skipped": len(done),
    }
