"""`sampling = "adaptive"`: search each condition's survival boundary in rounds.

Every condition (a combination of the non-force axes) and push direction runs the search of
`pipeline.analysis.adaptive` on the real walkers: each round runs all conditions' new forces
at all their onset phases in one batch (one kernel call per model reading), and writes one
part file with the same rows and schema as a grid sweep, so the report reads it unchanged.
A round's forces depend only on earlier rounds' rows, so a resumed search replays the done
rounds from their part files and goes on where it stopped.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd

from kernels.backend import Backend
from kernels.params import load_reading
from pipeline import axes
from pipeline.analysis.adaptive import converged, initial_forces, next_forces
from pipeline.analysis.survival import DIRECTIONS, fit_survival
from pipeline.stages import resume, store
from pipeline.stages.config import SweepConfig
from pipeline.stages.fig3 import record_fig3
from pipeline.stages.files import DirLock
from pipeline.stages.provenance import resume_key, sweep_provenance
from pipeline.stages.run import ChunkTask, EarlyExit, chunk_frame
from pipeline.stages.warmup import run_warmup


def _conditions(cfg: SweepConfig) -> tuple[pd.DataFrame, list[str]]:
    """The walker table without its force (one row per condition and phase), and the
    condition's axis names (all but force and phase)."""
    t = pd.DataFrame(cfg.walkers.take(np.arange(cfg.n_walkers)))
    keys = [a for a in cfg.axis_names if a not in ("force_N", "onset_phase")]
    return t, keys


def run_adaptive(
    cfg: SweepConfig, out, backend: Backend, *, overwrite: bool = False, quiet: bool = False
) -> dict:
    """Run the adaptive search of `cfg` into `out` (under the directory's writer lock);
    returns timing and walker counts."""
    out = Path(out)
    store.check_writable(out)
    st = cfg.settings
    t0 = time.perf_counter()
    warm = {
        m: run_warmup(load_reading(m), backend, st.dt_s, st.warmup_s, cfg.thresholds.h_fall_m)
        for m in cfg.models
    }
    with DirLock(out):
        return _search(cfg, out, backend, warm, overwrite, quiet, t0)


def _run_round(cfg, out: Path, backend, warm, prov, schema, r: int, walkers, ids) -> pd.DataFrame:
    """Round `r`'s walkers, one kernel call per model reading, written as part `r`."""
    st = cfg.settings
    parts = []
    for m in sorted(walkers.model.unique()):
        sel = (walkers.model == m).to_numpy()
        tab = {k: walkers[k].to_numpy()[sel] for k in cfg.axis_names}
        parts.append((warm[m], tab, ids[sel]))
    ee = EarlyExit.from_settings(st)
    task = ChunkTask(
        r, parts, st.horizon_s, cfg.thresholds, str(out), prov, schema, backend.spec, ee
    )
    df = chunk_frame(task, backend)
    store.write_part(out, r, df, prov, schema)
    resume.mark_done(out, r)
    return df


def _next_round(allr: pd.DataFrame, todo: dict, groups, keys, f_max: dict, s, r: int) -> None:
    """Fit each search's survival curve on every round so far (phases as the sampling unit)
    and set its next forces in `todo`, or None once it has converged or the rounds end."""
    for (ci, d), forces in list(todo.items()):
        if forces is None:
            continue
        mine = allr
        for k, v in zip(keys, groups[ci][0], strict=True):
            mine = mine[mine[axes.get_axis(k).column] == v]
        sign = DIRECTIONS[d]
        mine = mine[(np.sign(mine.force_N) == sign) | (mine.force_N == 0)]
        fit = fit_survival(
            mine.force_N.abs().to_numpy(),
            (mine.outcome == "walking").to_numpy(),
            phases=mine.onset_phase.to_numpy(),
        )
        if converged(fit, s) or r == s.max_rounds - 1:
            todo[ci, d] = None
        else:
            nxt = next_forces(mine.force_N.abs().to_numpy(), fit, f_max[d], s)
            todo[ci, d] = nxt if len(nxt) else None


def _search(cfg, out: Path, backend, warm, overwrite: bool, quiet: bool, t0: float) -> dict:
    s = cfg.adaptive
    assert s is not None and cfg.force_range is not None
    st = cfg.settings
    key = {**resume_key(cfg, 0), "adaptive": True}
    done = resume.prepare(out, key, s.max_rounds, overwrite)
    prov = {**sweep_provenance(cfg, warm, backend.spec), "adaptive": s.__dict__}
    schema = axes.schema(cfg.axis_names)
    base, keys = _conditions(cfg)
    groups = [(k if isinstance(k, tuple) else (k,), g) for k, g in base.groupby(keys, sort=True)]
    f_max = {"forward": cfg.force_range[1], "backward": -cfg.force_range[0]}
    # per (condition, direction): the |F| to run next, or None once converged
    todo: dict[tuple[int, str], np.ndarray | None] = {
        (ci, d): initial_forces(f_max[d], s)
        for ci in range(len(groups))
        for d in DIRECTIONS
        if f_max[d] > 0
    }
    if f_max["forward"] > 0:  # 0 N is one push, run once (with the forward search)
        for (ci, d), f in todo.items():
            if d == "backward" and f is not None:
                todo[ci, d] = f[f > 0]
    rows: list[pd.DataFrame] = []
    next_id, n_run, rounds = 0, 0, 0
    for r in range(s.max_rounds):
        table = []
        for (ci, d), forces in todo.items():
            if forces is None or len(forces) == 0:
                continue
            g = groups[ci][1]
            for f in forces:
                table.append(g.assign(force_N=DIRECTIONS[d] * f if f else 0.0))
        if not table:
            break
        walkers = pd.concat(table, ignore_index=True)
        ids = np.arange(next_id, next_id + len(walkers))
        next_id += len(walkers)
        if r in done:
            df = pd.read_parquet(out / store.part_name(r))
        else:
            df = _run_round(cfg, out, backend, warm, prov, schema, r, walkers, ids)
            n_run += len(df)
        rows.append(df)
        rounds = r + 1
        _next_round(pd.concat(rows, ignore_index=True), todo, groups, keys, f_max, s, r)
        if not quiet:
            left = sum(v is not None for v in todo.values())
            print(f"{cfg.name}: round {r}: {len(df)} walkers; {left} of {len(todo)} searches go on")
    if st.fig3_traces and not store.has_fig3(out):
        record_fig3(out, warm, backend, st.horizon_s, cfg.thresholds, prov)
    return {
        "walkers": next_id,
        "walkers_run": n_run,
        "rounds": rounds,
        "wall_s": time.perf_counter() - t0,
        "chunks": rounds,
        "chunks_skipped": len(done),
    }
