"""`flexwalk bench` / `make bench`: the kernel against its peers, on the same model and step.

Tools: flexwalk's Taichi kernel, the NumPy batched reference, and a numba prange port
(``kernels/peers/numba_port.py``: the same equations traced to straight-line code; needs the
``bench`` extra). Each peer is first checked against the NumPy reference (state within 1e-8
after 1 s of gait), then timed: walkers start from distinct states of the steady gait cycle,
RK4 at dt = 5e-4 s, 1 s simulated (NumPy: 0.1 s, it is slow), the median of `reps` runs.
Every (tool, threads) pair runs in its own spawned process, since Taichi's thread count is
fixed at ti.init. Writes bench.json, bench.md and bench.png.
"""

from __future__ import annotations

import functools
import json
import multiprocessing as mp
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from kernels import reference, taichi_backend
from kernels.codegen import trace_step
from kernels.layout import NEVER_S, DiscView, PackedView
from kernels.params import load_reading
from kernels.peers import jax_port, numba_port, scipy_port
from pipeline import scenario
from pipeline.tools.bench_report import PEAK_GFLOPS, SAME_STEP, TOL, _markdown, _plot

DT = 5e-4


def _inputs(n: int, snaps: np.ndarray):
    """`n` unperturbed `walking` walkers from the warm-up's snapshots (their axes at the
    defaults, through `pipeline.scenario` as every tool's), summaries from t = 0."""
    r = load_reading("walking")
    x = PackedView(snaps[np.arange(n) % len(snaps)])
    cols = scenario.walker_columns({}, n)
    p, e = scenario.kernel_inputs(r, cols, np.full(n, NEVER_S), t_stat=np.zeros(n))
    return r, x.state.copy(), p, e, x.disc.copy()


def _backend(tool: str, threads: int):

    if tool in ("taichi", "taichi-f32", "taichi-1lane"):
        precision = "f32" if tool == "taichi-f32" else "f64"
        # float32: 8 lanes fill the same 256-bit vectors as 4 float64 lanes
        lanes = {"taichi-1lane": 1, "taichi-f32": 8}.get(tool)
        taichi_backend.init("cpu", threads=threads, precision=precision)
        return functools.partial(taichi_backend.simulate, lanes=lanes)
    if tool in ("numba", "numba-poly"):
        # deferred: loads numba, scipy
        import numba

        numba.set_num_threads(threads)
        return functools.partial(numba_port.simulate, poly_trig=tool == "numba-poly")
    if tool == "jax":
        return jax_port.simulate
    if tool == "scipy":
        return scipy_port.simulate

    return reference.simulate


# tool -> (sizes, simulated seconds per timing, thread counts)
SIZES = [1, 64, 512, 2048, 8192]
PLAN = {
    "taichi": (SIZES, 1.0, (1, 2)),
    "numba": (SIZES, 1.0, (1, 2)),
    "numba-poly": ([2048, 8192], 1.0, (1, 2)),  # ablation: numba with the kernel's sin/cos
    "taichi-1lane": ([2048, 8192], 1.0, (1, 2)),  # ablation: one walker at a time, no SIMD
    "taichi-f32": ([2048, 8192], 1.0, (1, 2)),  # lever: float32
    "jax": ([64, 2048], 0.1, (1, 2)),  # optional peer (pip install jax); one compile per N
    "numpy": ([1, 64, 512, 2048], 0.1, (1,)),
    "scipy": ([1], 0.05, (1,)),
}


def _worker(
    tool: str,
    threads: int,
    sizes: list[int],
    secs: float,
    reps: int,
    snaps: np.ndarray,
    ref: tuple,
    q,
) -> None:
    try:
        if tool == "numpy":
            os.environ["OMP_NUM_THREADS"] = str(threads)
        if tool == "jax" and threads == 1:  # before jax is imported in this process
            os.environ["XLA_FLAGS"] = (
                "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
            )
        sim = _backend(tool, threads)
        r, s, p, e, d = _inputs(1, snaps)
        t0 = time.perf_counter()
        sim(r, s, p, e, d, 1, DT)
        compile_s = time.perf_counter() - t0
        n_chk = 1 if tool == "scipy" else len(ref[0])
        r, s, p, e, d = _inputs(n_chk, snaps)
        got, _, _ = sim(r, s, p, e, d, int(round(1.0 / DT)), DT)
        err = float(np.max(np.abs(got - ref[0][:n_chk])))
        if tool in SAME_STEP and not err < TOL:
            raise RuntimeError(f"state differs from the reference by {err:.2e} after 1 s")
        out = []
        for n in sizes:
            r, s, p, e, d = _inputs(n, snaps)
            steps = int(round(secs / DT))
            sim(r, s, p, e, d, 1, DT)  # untimed: JAX compiles once per batch size
            times = []
            for _ in range(reps):
                t0 = time.perf_counter()
                sim(r, s, p, e, d, steps, DT, h_fall=0.5)
                times.append(time.perf_counter() - t0)
            t = float(np.median(times))
            out.append(
                {
                    "tool": tool,
                    "N": n,
                    "threads": threads,
                    "steps": steps,
                    "walker_steps_per_s": n * steps / t,
                    "median_s": t,
                    "spread": (max(times) - min(times)) / t,
                    "compile_s": compile_s,
                }
            )
        extra = {}
        if tool == "taichi":
            extra = _scaling_checks(sim, snaps)
        q.put({"results": out, "extra": extra, "agreement": err})
    except Exception as exc:  # reported, not raised, so one peer cannot stop the others
        q.put({"error": f"{tool}/{threads}: {type(exc).__name__}: {exc}"})


def _scaling_checks(sim, snaps) -> dict:
    """Cost against simulated time, and what early falls save (N = 2048)."""

    n = 2048
    r, s, p, e, d = _inputs(n, snaps)
    res = {}
    for secs in (0.5, 1.0, 2.0):
        t0 = time.perf_counter()
        sim(r, s, p, e, d, int(secs / DT), DT)
        res[f"time_{secs:g}s_sim"] = time.perf_counter() - t0
    now = DiscView(d).t  # the snapshots' own times: push at once
    force = np.where(np.arange(n) % 2 == 0, 600.0, 0.0)
    pushed = scenario.walker_columns(dict(force_N=force), n)  # 0.5 s pushes, the default
    _, e2 = scenario.kernel_inputs(r, pushed, now)
    t0 = time.perf_counter()
    _, d2, _ = sim(r, s, p, e2, d, int(2.0 / DT), DT)
    res["time_2s_half_fall_early"] = time.perf_counter() - t0
    d2 = DiscView(d2)
    res["half_fall_early_fallen"] = int(d2.fallen.sum())
    fell = d2.fallen > 0
    res["half_fall_early_mean_fall_after_push_s"] = float((d2.t_fall[fell] - now[fell]).mean())
    return res


def _machine() -> dict:
    info = {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "peak_f64_gflops": PEAK_GFLOPS,
    }
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                info["cpu"] = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return info


_MEMORY_TOML = """# written by flexwalk bench: {n} random walkers, {horizon} s after each onset
[sweep]
name = "bench-memory"
model = "walking"
sampling = "random"
n = {n}
seed = 7

[axes]
force_N = {{ min = -200.0, max = 200.0 }}
onset_phase = {{ min = 0.0, max = 0.999 }}
push_duration_s = {{ min = 0.3, max = 0.6 }}
phi_m_over_pi = {{ min = 0.0, max = 0.1 }}

[settings]
horizon_s = {horizon}
warmup_s = 6.0
chunk_size = 4096
output = "{out}"
"""


_GRID_TOML = """# written by flexwalk bench: a grid of {n} walkers, {horizon} s after each onset
[sweep]
name = "bench-memory-grid"
model = "walking"

[axes]
force_N = {{ start = -200.0, stop = 199.6, step = {step} }}
onset_phase = {{ count = 1000 }}

[settings]
horizon_s = {horizon}
warmup_s = 6.0
chunk_size = 4096
fig3_traces = false
output = "{out}"
"""


def child_peak(cmd: list[str]) -> tuple[float, float]:
    """Run `cmd` as the only child of a fresh parent; returns (wall s, the child's peak
    resident memory in MiB: `ru_maxrss` of RUSAGE_CHILDREN, which the parent's own memory
    does not enter). RuntimeError with the child's last stderr line if it fails."""
    probe = (
        "import resource, subprocess, sys, time; t = time.perf_counter(); "
        "subprocess.run(sys.argv[1:], check=True); "
        "print(time.perf_counter() - t, "
        "resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)"
    )
    got = subprocess.run(
        [sys.executable, "-c", probe, *cmd],
        check=False,
        capture_output=True,
        text=True,
        cwd=Path(__file__).resolve().parents[2],
    )
    if got.returncode:
        raise RuntimeError(got.stderr.strip().splitlines()[-1] if got.stderr else "failed")
    wall, peak_kib = (float(v) for v in got.stdout.split()[-2:])
    return wall, peak_kib / 1024


def sweep_memory(n: int = 100_000, horizon: float = 1.0, grid: bool = False) -> dict:
    """Peak resident memory (MiB) and wall time (s) of a `flexwalk sweep` of `n` walkers
    (random, or a grid of n / 1000 forces x 1000 onset phases), run as a child process:
    the walker table is expanded chunk by chunk and results stream to Parquet."""

    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "memory.toml"
        res = Path(tmp) / "results"
        if grid:
            step = 400.0 / (n // 1000)
            cfg.write_text(_GRID_TOML.format(n=n, horizon=horizon, step=step, out=res.as_posix()))
        else:
            cfg.write_text(_MEMORY_TOML.format(n=n, horizon=horizon, out=res.as_posix()))
        sweep = [sys.executable, "-m", "pipeline.cli", "sweep", str(cfg), "--quiet"]
        wall, peak_mib = child_peak(sweep)
        # deferred: loads pandas, pyarrow
        import pyarrow.dataset as ds

        rows = ds.dataset(res, format="parquet").count_rows()
    return {
        "walkers": n,
        "rows": rows,
        "horizon_s": horizon,
        "wall_s": wall,
        "peak_rss_mib": peak_mib,
        "sampling": "grid" if grid else "random",
    }


def sweep_rates(config: str = "configs/default.toml") -> dict:
    """Sweep-level throughput: the default sweep's sweep phase (no Fig. 3 walkers), walkers
    per second with early exit and with the full horizon, in one child process on 2
    threads (`scripts/early_exit_agreement.py`), with the outcomes' agreement."""

    root = Path(__file__).resolve().parents[2]
    name = Path(config).stem
    got = subprocess.run(
        [sys.executable, str(root / "scripts" / "early_exit_agreement.py"), name],
        check=False,
        capture_output=True,
        text=True,
        cwd=root,
    )
    if got.returncode:
        raise RuntimeError(got.stderr.strip().splitlines()[-1] if got.stderr else "failed")
    return json.loads(got.stdout[got.stdout.index("{") :])[name]


def _run_tools(tools: list[str], quick: bool, reps: int, snaps, ref):
    """Each tool at its sizes and thread counts, in a spawned process of its own; returns
    (rate rows, scaling extras, errors, agreement with the NumPy reference per tool)."""
    results, extra, errors, agree = [], {}, [], {}
    ctx = mp.get_context("spawn")
    for tool in tools:
        sizes, secs, thread_counts = PLAN[tool]
        if quick:
            sizes = [n for n in sizes if n <= 512] or sizes[:1]
        for threads in thread_counts:
            q = ctx.Queue()
            proc = ctx.Process(
                target=_worker,
                args=(tool, threads, sizes, secs, 1 if quick else reps, snaps, ref, q),
            )
            proc.start()
            msg = q.get()
            proc.join()
            if "error" in msg:
                errors.append(msg["error"])
                continue
            results += msg["results"]
            agree[tool] = msg["agreement"]
            if msg["extra"]:
                extra[f"{tool}_{threads}threads"] = msg["extra"]
    return results, extra, errors, agree


def _sweeps(doc: dict, errors: list[str]) -> None:
    """The whole-sweep numbers into `doc`: peak memory at 1e5 random and 1e6 grid walkers,
    and the default config's rates; a failure is recorded in `errors`, not raised."""
    for key, what, run in (
        ("memory", "memory sweep", sweep_memory),
        ("memory_1e6", "1e6 memory sweep", lambda: sweep_memory(1_000_000, 0.2, grid=True)),
        ("sweep", "sweep rates", sweep_rates),
    ):
        try:
            doc[key] = run()
        except Exception as exc:  # reported with the timings, not raised
            errors.append(f"{what}: {type(exc).__name__}: {exc}")


def run_bench(out: str | Path, quick: bool = False, reps: int = 3, memory: bool = True) -> dict:
    # deferred: loads pyarrow
    from pipeline.stages.warmup import run_warmup

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tools = list(PLAN)
    for mod, needs in (
        ("numba", ("numba", "numba-poly")),
        ("scipy", ("scipy",)),
        ("jax", ("jax",)),
    ):
        try:
            __import__(mod)
        except ImportError:
            print(f"bench: {mod} not installed (pip install -e '.[bench]'); skipping {needs}")
            tools = [t for t in tools if t not in needs]

    warm = run_warmup(
        load_reading("walking"), taichi_backend.TaichiBackend("cpu", threads=2), DT, 6.0, 0.5
    )
    snaps = warm.snapshots
    r4, s4, p4, e4, d4 = _inputs(4, snaps)
    ref = reference.simulate(r4, s4, p4, e4, d4, int(round(1.0 / DT)), DT)
    results, extra, errors, agree = _run_tools(tools, quick, reps, snaps, ref)
    tr = trace_step(load_reading("walking"))
    trp = trace_step(load_reading("walking"), poly_trig=True)
    for row in results:
        row["gflops"] = row["walker_steps_per_s"] * tr.flops / 1e9
        row["peak_fraction"] = row["gflops"] / PEAK_GFLOPS
    doc = {
        "results": results,
        "machine": _machine(),
        "flops_per_walker_step": tr.flops,
        "sincos_per_walker_step": tr.ops.get("sin", 0) + tr.ops.get("cos", 0),
        "ops_per_walker_step": tr.ops,
        "flops_per_walker_step_poly_trig": trp.flops,
        "agreement_with_numpy_after_1s": agree,
        "scaling": extra,
        "memory": None,
        "memory_1e6": None,
        "sweep": None,
        "errors": errors,
        "dt_s": DT,
    }
    if memory and not quick:
        _sweeps(doc, errors)
    (out / "bench.json").write_text(json.dumps(doc, indent=1))
    (out / "bench.md").write_text(_markdown(doc))
    _plot(doc, out / "bench.png")
    print(_markdown(doc))
    return doc


def main(args) -> int:
    run_bench(args.out, quick=args.quick, memory=not getattr(args, "no_memory", False))
    return 0
