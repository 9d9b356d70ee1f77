"""Run walkers: per-walker inputs from the config, one kernel call per chunk, metrics out."""

from __future__ import annotations

import numpy as np
import pandas as pd

from kernels import batch
from kernels.params import PI

from .classify import OUTCOMES, Thresholds, outcome, recovered, summarize
from .warmup import Warmup


def run_chunk(
    warm: Warmup,
    walkers: dict[str, np.ndarray],
    ids: np.ndarray,
    horizon_s: float,
    thresholds: Thresholds,
    backend,
) -> pd.DataFrame:
    """Simulate walkers `ids` (indices into `walkers`) from their warm-start snapshots.

    Returns one row per walker with the inputs, the outcome and the metrics (SI units).
    """
    r = warm.reading
    n = len(ids)
    phase = walkers["onset_phase"][ids].astype(float)
    s, d, onset = warm.snapshot(phase)
    dur = walkers["push_duration_s"][ids].astype(float)
    e = batch.exp_rows(
        n,
        force=walkers["force_N"][ids].astype(float),
        onset=onset,
        duration=dur,
        phi_m=walkers["phi_m"][ids].astype(float),
        window=walkers["window_s"][ids].astype(float),
        t_stat=onset + dur,
        step_ref=warm.step_s,
        recover_tol=thresholds.recover_tol,
    )
    p = batch.param_rows(r, n)
    n_steps = int(round(horizon_s / warm.dt))
    s, d, _ = backend.simulate(r, s, p, e, d, n_steps, warm.dt, h_fall=thresholds.h_fall_m)
    m = summarize(s, d, r.params)
    rec, t_rec = recovered(m, onset, warm.step_s, thresholds)
    out = outcome(m, thresholds)
    phi_m = walkers["phi_m"][ids].astype(float)
    return pd.DataFrame(
        {
            "walker_id": ids.astype(np.int64),
            "force_N": walkers["force_N"][ids].astype(float),
            "onset_phase": phase,
            "push_duration_s": dur,
            "phi_m_rad": phi_m,
            "phi_m_over_pi": phi_m / PI,
            "window_s": walkers["window_s"][ids].astype(float),
            "model": np.asarray(walkers["model"][ids], dtype=object).astype(str),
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
        }
    )


# ---------------------------------------------------------------------------------------------
# Whole sweeps


def _provenance(cfg, warm: dict[str, Warmup], dt: float) -> dict:
    import platform

    import numpy
    import taichi

    from . import __version__

    return {
        "flexwalk_version": __version__,
        "config_path": cfg.path,
        "config_text": cfg.text,
        "config_sha256": cfg.sha256,
        "models": {name: w.reading.to_dict() for name, w in warm.items()},
        "warmup": {
            name: {"t_touchdown_s": w.t_touchdown, "stride_s": w.stride_s, "step_s": w.step_s}
            for name, w in warm.items()
        },
        "dt_s": dt,
        "horizon_s": cfg.settings.horizon_s,
        "thresholds": cfg.thresholds.__dict__,
        "taichi_version": ".".join(map(str, taichi.__version__)),
        "numpy_version": numpy.__version__,
        "python_version": platform.python_version(),
    }


_WORKER: dict = {}


def _worker_init(threads: int) -> None:
    """Start Taichi once in this worker process (spawned, never forked)."""
    if "backend" not in _WORKER:
        from kernels import taichi_backend

        taichi_backend.init("cpu", threads=threads)
        _WORKER["backend"] = taichi_backend


def _chunk_frame(parts, walkers, horizon, thresholds, backend) -> pd.DataFrame:
    """One chunk's rows: `parts` is a list of (warmup, walker ids), one per model reading."""
    dfs = [run_chunk(w, walkers, ids, horizon, thresholds, backend) for w, ids in parts]
    return pd.concat(dfs).sort_values("walker_id", kind="stable").reset_index(drop=True)


def _worker_chunk(args) -> int:
    """Run one chunk in a worker process and write its part file atomically."""
    from pathlib import Path

    from . import store

    chunk, parts, walkers, horizon, thresholds, out, prov, threads = args
    _worker_init(threads)
    df = _chunk_frame(parts, walkers, horizon, thresholds, _WORKER["backend"])
    store.write_part(Path(out), chunk, df, prov)
    return chunk


def _resume_key(cfg, chunk: int) -> str:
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
    cfg,
    out,
    backend,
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

    executor "local": in this process (`workers` = 1) or `workers` spawned processes;
    "dask": one task per chunk on a dask.distributed cluster (`scheduler` address, or a
    LocalCluster of `workers` processes). Every path writes the same part files."""
    import sys
    import time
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
    warm = {
        m: run_warmup(
            load_reading(m),
            backend,
            cfg.settings.dt_s,
            cfg.settings.warmup_s,
            cfg.thresholds.h_fall_m,
        )
        for m in cfg.models
    }
    prov = _provenance(cfg, warm, cfg.settings.dt_s)
    by_chunk: dict[int, list] = {}
    for c, ids in enumerate(chunks):
        if c not in done:
            models = cfg.walkers["model"][ids]
            # one kernel call per model reading in the chunk, joined before writing
            by_chunk[c] = [(m, ids[models == m]) for m in sorted(set(models))]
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
    tasks = {
        c: (c, [(warm[m], ids) for m, ids in parts], cfg.walkers, cfg.settings.horizon_s,
            cfg.thresholds, str(out), prov, max(1, threads // max(1, workers)))
        for c, parts in by_chunk.items()
    }  # fmt: skip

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
            df = _chunk_frame(t[1], cfg.walkers, cfg.settings.horizon_s, cfg.thresholds, backend)
            store.write_part(out, c, df, prov)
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
    wall = time.perf_counter() - t0
    return {
        "walkers": n,
        "walkers_run": n_run,
        "wall_s": wall,
        "chunks": len(chunks),
        "chunks_skipped": len(done),
    }
