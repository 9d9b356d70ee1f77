"""`flexwalk bench` / `make bench`: the kernel against its peers, on the same model and step.

Tools: flexwalk's Taichi kernel, the NumPy batched reference, and a numba prange port
(``tests/bench/numba_port.py``: the same equations traced to straight-line code; needs the
``bench`` extra). Each peer is first checked against the NumPy reference (state within 1e-8
after 1 s of gait), then timed: walkers start from distinct states of the steady gait cycle,
RK4 at dt = 5e-4 s, 1 s simulated (NumPy: 0.1 s, it is slow), the median of `reps` runs.
Every (tool, threads) pair runs in its own spawned process, since Taichi's thread count is
fixed at ti.init. Writes bench.json, bench.md and bench.png.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import platform
import time
from pathlib import Path

import numpy as np

DT = 5e-4
PEAK_GFLOPS = 2 * 2.6 * 2 * 8 * 2  # 2 cores x 2.6 GHz x 2 FMA units x 8 f64 lanes x 2


def _inputs(n: int, snaps: np.ndarray):
    from kernels import batch
    from kernels.params import N_STATE, load_reading

    r = load_reading("walking")
    idx = np.arange(n) % len(snaps)
    x = snaps[idx]
    return (
        r,
        x[:, :N_STATE].copy(),
        batch.param_rows(r, n),
        batch.exp_rows(n),
        x[:, N_STATE:].copy(),
    )


def _backend(tool: str, threads: int):
    if tool == "taichi":
        from kernels import taichi_backend

        taichi_backend.init("cpu", threads=threads)
        return taichi_backend.simulate
    if tool == "numba":
        import sys

        import numba

        root = str(Path(__file__).resolve().parent.parent)
        if root not in sys.path:
            sys.path.insert(0, root)
        from tests.bench import numba_port

        numba.set_num_threads(threads)
        return numba_port.simulate
    from kernels import reference

    return reference.simulate


def _worker(tool: str, threads: int, sizes: list[int], reps: int, snaps: np.ndarray, q) -> None:
    try:
        if tool == "numpy":
            os.environ["OMP_NUM_THREADS"] = str(threads)
        sim = _backend(tool, threads)
        r, s, p, e, d = _inputs(1, snaps)
        t0 = time.perf_counter()
        sim(r, s, p, e, d, 1, DT)
        compile_s = time.perf_counter() - t0
        out = []
        for n in sizes:
            r, s, p, e, d = _inputs(n, snaps)
            steps = int(round((0.1 if tool == "numpy" else 1.0) / DT))
            times = []
            for _ in range(reps):
                t0 = time.perf_counter()
                sim(r, s, p, e, d, steps, DT, h_fall=0.5)
                times.append(time.perf_counter() - t0)
            t = float(np.median(times))
            out.append({"tool": tool, "N": n, "threads": threads, "steps": steps,
                        "walker_steps_per_s": n * steps / t, "median_s": t,
                        "compile_s": compile_s})  # fmt: skip
        extra = {}
        if tool == "taichi":
            extra = _scaling_checks(sim, snaps)
        q.put({"results": out, "extra": extra})
    except Exception as exc:  # reported, not raised, so one peer cannot stop the others
        q.put({"error": f"{tool}/{threads}: {type(exc).__name__}: {exc}"})


def _scaling_checks(sim, snaps) -> dict:
    """Cost against simulated time, and what early falls save (N = 2048)."""
    from kernels import batch
    from kernels import equations as eq

    n = 2048
    r, s, p, e, d = _inputs(n, snaps)
    res = {}
    for secs in (0.5, 1.0, 2.0):
        t0 = time.perf_counter()
        sim(r, s, p, e, d, int(secs / DT), DT)
        res[f"time_{secs:g}s_sim"] = time.perf_counter() - t0
    now = d[:, eq.D["t"]]  # the snapshots' own times: push at once
    force = np.where(np.arange(n) % 2 == 0, 600.0, 0.0)
    e2 = batch.exp_rows(n, force=force, onset=now, duration=0.5)
    t0 = time.perf_counter()
    _, d2, _ = sim(r, s, p, e2, d, int(2.0 / DT), DT)
    res["time_2s_half_fall_early"] = time.perf_counter() - t0
    res["half_fall_early_fallen"] = int(d2[:, eq.D["fallen"]].sum())
    res["half_fall_early_mean_t_fall_s"] = float(
        d2[d2[:, eq.D["fallen"]] > 0, eq.D["t_fall"]].mean()
    )
    return res


def _check(tools: list[str], snaps: np.ndarray) -> dict:
    """Max state difference to the NumPy reference after 1 s, per tool (4 walkers)."""
    from kernels import reference

    r, s, p, e, d = _inputs(4, snaps)
    ref, _, _ = reference.simulate(r, s, p, e, d, int(1.0 / DT), DT)
    out = {}
    for tool in tools:
        if tool == "numpy":
            continue
        sim = _backend(tool, 2)
        got, _, _ = sim(r, s, p, e, d, int(1.0 / DT), DT)
        out[tool] = float(np.max(np.abs(got - ref)))
    return out


def _machine() -> dict:
    info = {"python": platform.python_version(), "machine": platform.machine(),
            "cpus": os.cpu_count(), "peak_f64_gflops": PEAK_GFLOPS}  # fmt: skip
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                info["cpu"] = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return info


def run_bench(out: str | Path, quick: bool = False, reps: int = 3) -> dict:
    from kernels.codegen import trace_step
    from kernels.params import load_reading

    from .warmup import run_warmup

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tools = ["taichi", "numpy"]
    try:
        import numba  # noqa: F401

        tools.insert(1, "numba")
    except ImportError:
        print("bench: numba not installed (pip install -e '.[bench]'); skipping the numba peer")
    from kernels import taichi_backend

    taichi_backend.init("cpu", threads=2)
    warm = run_warmup(load_reading("walking"), taichi_backend, DT, 6.0, 0.5)
    snaps = warm.snapshots
    checks = _check(tools, snaps)
    sizes = [1, 64, 512] if quick else [1, 64, 512, 2048, 8192]
    results, extra, errors = [], {}, []
    ctx = mp.get_context("spawn")
    for tool in tools:
        for threads in (1, 2):
            if tool == "numpy" and threads == 2:
                continue
            sz = [n for n in sizes if n <= 2048] if tool == "numpy" else sizes
            q = ctx.Queue()
            proc = ctx.Process(
                target=_worker, args=(tool, threads, sz, 1 if quick else reps, snaps, q)
            )
            proc.start()
            msg = q.get()
            proc.join()
            if "error" in msg:
                errors.append(msg["error"])
                continue
            results += msg["results"]
            if msg["extra"]:
                extra[f"{tool}_{threads}threads"] = msg["extra"]
    tr = trace_step(load_reading("walking"))
    for row in results:
        row["gflops"] = row["walker_steps_per_s"] * tr.flops / 1e9
        row["peak_fraction"] = row["gflops"] / PEAK_GFLOPS
    doc = {
        "results": results,
        "machine": _machine(),
        "flops_per_walker_step": tr.flops,
        "sincos_per_walker_step": tr.ops.get("sin", 0) + tr.ops.get("cos", 0),
        "ops_per_walker_step": tr.ops,
        "agreement_with_numpy_after_1s": checks,
        "scaling": extra,
        "errors": errors,
        "dt_s": DT,
    }
    (out / "bench.json").write_text(json.dumps(doc, indent=1))
    (out / "bench.md").write_text(_markdown(doc))
    _plot(doc, out / "bench.png")
    print(_markdown(doc))
    return doc


def _rate(results, tool, n, threads):
    for r in results:
        if r["tool"] == tool and r["N"] == n and r["threads"] == threads:
            return r["walker_steps_per_s"]
    return None


def _markdown(doc: dict) -> str:
    res = doc["results"]
    lines = [
        "# flexwalk benchmark",
        "",
        f"Machine: {doc['machine'].get('cpu', '?')}, {doc['machine']['cpus']} CPUs; f64 peak "
        f"{PEAK_GFLOPS:.0f} GFLOP/s. One walker-step = {doc['flops_per_walker_step']} flops + "
        f"{doc['sincos_per_walker_step']} sin/cos (counted from the traced equations).",
        "",
        "| tool | threads | N | walker-steps/s | × NumPy | × numba | % of f64 peak | compile s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(res, key=lambda r: (r["tool"], r["threads"], r["N"])):
        base_np = _rate(res, "numpy", r["N"], 1)
        base_nb = _rate(res, "numba", r["N"], r["threads"])
        x_np = f"{r['walker_steps_per_s'] / base_np:.0f}" if base_np else "–"
        x_nb = f"{r['walker_steps_per_s'] / base_nb:.2f}" if base_nb else "–"
        lines.append(
            f"| {r['tool']} | {r['threads']} | {r['N']} | {r['walker_steps_per_s']:.3g} | {x_np} | "
            f"{x_nb} | {100 * r['peak_fraction']:.2f} | {r['compile_s']:.2f} |"
        )
    lines += ["", "Agreement with the NumPy reference after 1 s (max |Δstate|): "
              + ", ".join(f"{k} {v:.1e}" for k, v in doc["agreement_with_numpy_after_1s"].items())]  # fmt: skip
    for k, v in doc["scaling"].items():
        lines.append("")
        lines.append(f"Scaling ({k}, N = 2048): " + ", ".join(
            f"{a} {b:.3g}" for a, b in v.items()))  # fmt: skip
    for tool in ("taichi", "numba"):
        a, b = _rate(res, tool, 8192, 1), _rate(res, tool, 8192, 2)
        if a and b:
            lines.append(f"\n{tool}: 1 → 2 threads at N = 8192: {b / a:.2f}×")
    if doc["errors"]:
        lines += ["", "Errors: " + "; ".join(doc["errors"])]
    return "\n".join(lines) + "\n"


def _plot(doc: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for tool in sorted({r["tool"] for r in doc["results"]}):
        for threads, ls in ((1, "--"), (2, "-")):
            rows = sorted((r for r in doc["results"] if r["tool"] == tool and r["threads"] == threads),
                          key=lambda r: r["N"])  # fmt: skip
            if rows:
                ax.loglog([r["N"] for r in rows], [r["walker_steps_per_s"] for r in rows], ls,
                          marker="o", label=f"{tool}, {threads} thread(s)")  # fmt: skip
    ax.set_xlabel("walkers N")
    ax.set_ylabel("walker-steps per second")
    ax.set_title("Throughput (RK4, dt = 5e-4 s)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(args) -> int:
    run_bench(args.out, quick=args.quick)
    return 0
