"""The benchmark's report: its Markdown table (rates, spreads and the target ratios) and its
figure, from the JSON document `bench.run_bench` writes."""

from __future__ import annotations

from pathlib import Path

PEAK_GFLOPS = 2 * 2.6 * 2 * 8 * 2  # 2 cores x 2.6 GHz x 2 FMA units x 8 f64 lanes x 2
# these must equal the NumPy reference to TOL after 1 s of gait
SAME_STEP = ("taichi", "taichi-1lane", "numba", "numba-poly", "jax")
TOL = 1e-8


def _rate(results, tool, n, threads):
    for r in results:
        if r["tool"] == tool and r["N"] == n and r["threads"] == threads:
            return r["walker_steps_per_s"]
    return None


def _spread(row: dict) -> str:
    """(slowest - fastest) / median of the repetitions, in %; '–' where not recorded."""
    return f"{100 * row['spread']:.0f}" if "spread" in row else "–"


def _targets(doc: dict) -> list[str]:
    """The target ratios of the same run (taichi against numba, NumPy, one lane, f32), the
    peak memory of the large sweeps and the default sweep's rates, one line each."""
    res = doc["results"]
    lines: list[str] = []
    for thr in (1, 2):
        for n in (2048, 8192):
            a, b = _rate(res, "taichi", n, thr), _rate(res, "numba", n, thr)
            c = _rate(res, "numba-poly", n, thr)
            if a and b:
                lines.append(
                    f"- N = {n}, {thr} thread(s): taichi / numba = {a / b:.2f}"
                    + (f", taichi / numba-poly = {a / c:.2f}" if c else "")
                )
    a, b = _rate(res, "taichi", 2048, 2), _rate(res, "numpy", 2048, 1)
    if a and b:
        lines.append(f"- N = 2048: taichi (2 threads) / NumPy batched = {a / b:.0f}×")
    for thr in (1, 2):
        a, b = _rate(res, "taichi", 8192, thr), _rate(res, "taichi-1lane", 8192, thr)
        if a and b:
            lines.append(
                f"- SIMD lanes, N = 8192, {thr} thread(s): taichi / taichi-1lane = {a / b:.2f}"
            )
    a, b = _rate(res, "taichi", 2048, 1), _rate(res, "taichi-f32", 2048, 1)
    if a and b:
        lines.append(f"- float32 lever, N = 2048, 1 thread: f32 / f64 = {b / a:.2f}")
    for key in ("memory", "memory_1e6"):
        mem = doc.get(key)
        if mem:
            lines.append(
                f"- {mem['walkers']:,} walkers ({mem.get('sampling', 'random')}, "
                f"{mem['horizon_s']:g} s after onset): peak RSS "
                f"{mem['peak_rss_mib']:.0f} MiB, {mem['rows']:,} rows, "
                f"{mem['wall_s']:.0f} s wall"
            )
    sw = doc.get("sweep")
    if sw:
        ee, full = sw["early_exit"], sw["full"]
        lines.append(
            f"- default sweep, {sw['walkers']:,} walkers, 2 threads: "
            f"{ee['walkers_per_s']:.0f} walkers/s with early exit, "
            f"{full['walkers_per_s']:.0f} without ({sw['speedup']:.2f}x; "
            f"{100 * sw['outcome_agreement']:.1f} % same outcomes)"
        )
    return lines


def _markdown(doc: dict) -> str:
    res = doc["results"]
    lines = [
        "# flexwalk benchmark",
        "",
        f"Machine: {doc['machine'].get('cpu', '?')}, {doc['machine']['cpus']} CPUs; f64 peak "
        f"{PEAK_GFLOPS:.0f} GFLOP/s. One walker-step = {doc['flops_per_walker_step']} flops + "
        f"{doc['sincos_per_walker_step']} sin/cos (counted from the traced equations).",
        "",
        "| tool | threads | N | walker-steps/s | spread % | × NumPy | × numba | % of f64 peak "
        "| compile s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(res, key=lambda r: (r["tool"], r["threads"], r["N"])):
        base_np = _rate(res, "numpy", r["N"], 1)
        base_nb = _rate(res, "numba", r["N"], r["threads"])
        x_np = f"{r['walker_steps_per_s'] / base_np:.0f}" if base_np else "–"
        x_nb = f"{r['walker_steps_per_s'] / base_nb:.2f}" if base_nb else "–"
        lines.append(
            f"| {r['tool']} | {r['threads']} | {r['N']} | {r['walker_steps_per_s']:.3g} | "
            f"{_spread(r)} | {x_np} | "
            f"{x_nb} | {100 * r['peak_fraction']:.2f} | {r['compile_s']:.2f} |"
        )
    lines += [
        "",
        "spread: (slowest − fastest) / median of the repetitions; a large spread means the "
        "machine was busy while that row was timed: rerun it before reading a ratio from it.",
    ]
    lines += [
        "",
        "Agreement with the NumPy reference after 1 s of gait (max |Δstate|; "
        f"{', '.join(SAME_STEP)} must be < {TOL:g}; scipy integrates with another "
        "Runge-Kutta scheme, taichi-f32 in float32): "
        + ", ".join(f"{k} {v:.1e}" for k, v in doc["agreement_with_numpy_after_1s"].items()),
    ]
    lines += ["", "Targets (same run):"] + _targets(doc)
    for k, v in doc["scaling"].items():
        lines.append("")
        lines.append(f"Scaling ({k}, N = 2048): " + ", ".join(f"{a} {b:.3g}" for a, b in v.items()))
    for tool in ("taichi", "numba"):
        a, b = _rate(res, tool, 8192, 1), _rate(res, tool, 8192, 2)
        if a and b:
            lines.append(f"\n{tool}: 1 → 2 threads at N = 8192: {b / a:.2f}×")
    if doc["errors"]:
        lines += ["", "Errors: " + "; ".join(doc["errors"])]
    return "\n".join(lines) + "\n"


def _plot(doc: dict, path: Path) -> None:
    # deferred: loads PIL, matplotlib
    import matplotlib

    matplotlib.use("Agg")
    # deferred: loads PIL, matplotlib
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.5, 4.8))
    for c, tool in enumerate(sorted({r["tool"] for r in doc["results"]})):
        for threads, ls in ((1, "--"), (2, "-")):
            rows = sorted(
                (r for r in doc["results"] if r["tool"] == tool and r["threads"] == threads),
                key=lambda r: r["N"],
            )
            if rows:
                ax.loglog(
                    [r["N"] for r in rows],
                    [r["walker_steps_per_s"] for r in rows],
                    ls,
                    color=f"C{c}",
                    marker="o" if threads == 2 else "s",
                    label=f"{tool}, {threads} thread(s)",
                )
    ax.set_xlabel("walkers N")
    ax.set_ylabel("walker-steps per second")
    ax.set_title("Throughput (RK4, dt = 5e-4 s)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
