"""The `flexwalk` command line. Bad input exits with code 2 and a ``file: field: message``."""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace

import numpy as np

from kernels.backend import Backend
from kernels.params import DEFAULT_READING, load_reading
from kernels.registry import BACKENDS
from kernels.validate import InputError

EXIT_USAGE = 2


class UsageError(Exception):
    """Bad user input: printed as one line, exit code 2."""


def _angle(v: str) -> float:
    from .config import parse_angle

    try:
        return parse_angle(v)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _pos(v: str) -> float:
    x = float(v)
    if not (x > 0 and math.isfinite(x)):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {v}")
    return x


def _finite(v: str) -> float:
    x = float(v)
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"must be finite, got {v}")
    return x


def _phase(v: str) -> float:
    x = float(v)
    if not 0 <= x < 1:
        raise argparse.ArgumentTypeError(f"must be in [0, 1), got {v}")
    return x


def _backend(args) -> Backend:
    """The backend the arguments ask for (`kernels.backend`): Taichi on --arch, or NumPy."""
    from kernels import taichi_backend
    from kernels.backend import BackendSpec
    from kernels.registry import make_backend

    kind = getattr(args, "backend", "taichi")
    if kind == "numpy" and getattr(args, "arch", "cpu") != "cpu":
        raise UsageError("--arch: the numpy backend runs on the CPU only")
    spec = BackendSpec(kind, getattr(args, "arch", "cpu"), getattr(args, "threads", None))
    try:
        return make_backend(spec)
    except taichi_backend.BackendError as e:
        raise UsageError(str(e)) from None


def cmd_simulate(args) -> int:
    from .draw import plot_walker
    from .simulate import Push, simulate_one

    reading = load_reading(args.model)
    if args.onset is not None and args.onset_phase is not None:
        raise UsageError("--onset and --onset-phase: give one, not both")
    push = Push(
        force_N=args.force,
        onset_s=args.onset,
        onset_phase=args.onset_phase,
        duration_s=args.push_duration,
        phi_m_rad=reading.params.phi_normal if args.phi_m is None else args.phi_m,
        window_s=args.window,
    )
    if push.onset_s is None and push.onset_phase is None and (args.force or args.phi_m is not None):
        push = Push(**{**push.__dict__, "onset_phase": 0.0})
    backend = _backend(args)
    summary, trace = simulate_one(reading, backend, t_end=args.t_end, dt=args.dt, push=push)
    onset = summary["push"]["onset_s"]
    if onset is not None and onset >= args.t_end:
        raise UsageError(
            f"--t-end: the push begins at {onset:.3f} s (after the warm-up), after the end of "
            f"the run at {args.t_end} s; use a longer --t-end"
        )
    if args.trace:
        trace.to_parquet(args.trace, index=False)
    if args.plot:
        plot_walker(trace, summary, args.plot)
    if args.json:
        print(json.dumps(summary))
    else:
        s = summary
        print(
            f"{s['model']}: {s['outcome']} over {s['t_end_s']:.1f} s; speed "
            f"{_fmt(s['mean_speed_mps'])} m/s, step {_fmt(s['step_period_s'])} s, "
            f"stride {_fmt(s['stride_length_m'])} m, knee at BSP "
            f"{_fmt(s['knee_angle_at_bsp_over_pi'])}π rad, t_fall {_fmt(s['t_fall_s'])} s"
        )
    return 0


def _fmt(x) -> str:
    return "n/a" if x is None else f"{x:.3f}"


def cmd_sweep(args) -> int:
    from .config import load_config
    from .dask_exec import DaskUnavailable
    from .run import run_sweep
    from .store import StoreError
    from .warmup import WarmupError

    cfg = load_config(args.config)
    if args.scheduler and args.executor != "dask":
        raise UsageError("--scheduler: needs --executor dask")
    if args.workers < 1:
        raise UsageError(f"--workers: must be >= 1, got {args.workers}")
    if args.model:
        load_reading(args.model)
        n = cfg.n_walkers
        walkers = {**cfg.walkers, "model": np.array([args.model] * n, dtype=object)}
        # the override is part of the config text, so its hash and provenance record it
        cfg = replace(cfg, walkers=walkers, models=(args.model,),
                      text=cfg.text + f"\n# flexwalk sweep --model {args.model}\n")  # fmt: skip
    if args.no_early_exit and cfg.settings.early_exit:
        # part of the config text, so the hash and the provenance record it
        cfg = replace(cfg, settings=replace(cfg.settings, early_exit=False),
                      text=cfg.text + "\n# flexwalk sweep --no-early-exit\n")  # fmt: skip
    out = args.out or cfg.settings.output
    if not out:
        raise UsageError(f"{args.config}: settings.output: not set; pass --out")
    backend = _backend(args)
    if cfg.adaptive is not None:
        from .adaptive import run_adaptive

        if args.workers > 1 or args.executor != "local":
            raise UsageError(
                "sampling = 'adaptive' runs in this process: drop --workers/--executor"
            )
        try:
            stats = run_adaptive(cfg, out, backend, overwrite=args.overwrite, quiet=args.quiet)
        except (StoreError, WarmupError) as e:
            raise UsageError(str(e)) from None
    else:
        stats = None
    try:
        stats = stats or run_sweep(
            cfg, out, backend, workers=args.workers, threads=args.threads or 2,
            overwrite=args.overwrite, quiet=args.quiet, chunk_size=args.chunk_size,
            executor=args.executor, scheduler=args.scheduler,
        )  # fmt: skip
    except (StoreError, WarmupError, DaskUnavailable) as e:
        raise UsageError(str(e)) from None
    if not args.quiet:
        rate = stats["walkers_run"] / stats["wall_s"] if stats["wall_s"] else float("nan")
        print(
            f"{cfg.name}: {stats['walkers']} walkers in {stats['chunks']} chunks "
            f"({stats['chunks_skipped']} already done) -> {out}; "
            f"{stats['wall_s']:.1f} s wall, {rate:.0f} walkers/s"
        )
    if args.report:
        from .report import write_report

        write_report(out, args.report)
    return 0


def cmd_calibrate(args) -> int:
    from .calibrate import load_calibration, run_calibration

    cal = load_calibration(args.config)
    backend = _backend(args)
    res = run_calibration(
        cal, backend, out=args.out, quiet=args.quiet, generations=args.generations
    )
    print(json.dumps(res["best"], indent=1))
    return 0


def cmd_report(args) -> int:
    from .report import write_report

    path = write_report(args.results, args.out)
    print(f"report: {path}")
    return 0


def cmd_cycle(args) -> int:
    from .cycle import CycleError, limit_cycle
    from .warmup import WarmupError

    reading = load_reading(args.model)
    if args.pairs is not None and args.pairs < 1:
        raise UsageError(f"--pairs: must be >= 1, got {args.pairs}")
    backend = _backend(args)
    try:
        res = limit_cycle(reading, backend, dt=args.dt, phi_c=args.phi_c, h=args.fd_step,
                          n_pairs=args.pairs, seed=args.seed)  # fmt: skip
    except (CycleError, WarmupError) as e:
        raise UsageError(str(e)) from None
    if args.json:
        print(json.dumps(res))
    else:
        lo, hi = res["max_abs_multiplier_ci95"]
        print(
            f"{res['model']}: period {res['period_s']:.4f} s, stride {res['stride_length_m']:.4f} m, "
            f"{len(res['floquet_multipliers'])} multipliers, max |mu| "
            f"{res['max_abs_multiplier']:.3f} [{lo:.3f}, {hi:.3f}] "
            f"({'stable' if res['max_abs_multiplier'] < 1 else 'UNSTABLE'}); "
            f"inert: {', '.join(res['inert_coordinates']) or 'none'}"
        )
    return 0


def cmd_bench(args) -> int:
    from .bench import main as bench_main

    return bench_main(args)


def build_parser() -> argparse.ArgumentParser:
    from .axes import DEFAULTS
    from .config import Settings

    ap = argparse.ArgumentParser(prog="flexwalk", description=__doc__)
    sub = ap.add_subparsers(dest="cmd", required=True)

    def common(p):
        p.add_argument("--arch", default="cpu", help="taichi backend: cpu|cuda|vulkan|metal")
        p.add_argument("--threads", type=int, default=None, help="CPU threads (default: all)")
        p.add_argument("--quiet", action="store_true", help="no progress output")

    p = sub.add_parser("simulate", help="run one walker and summarize its gait")
    common(p)
    p.add_argument("--model", default=DEFAULT_READING, help="kernels/models/NAME.toml or a path")
    p.add_argument("--t-end", type=_pos, default=30.0, help="simulated time (s)")
    p.add_argument("--force", type=_finite, default=0.0, help="push force (N), forward positive")
    p.add_argument("--onset", type=_pos, default=None, help="push onset time (s)")
    p.add_argument("--onset-phase", type=_phase, default=None, help="push onset phase in [0, 1)")
    p.add_argument("--push-duration", type=_pos, default=DEFAULTS["push_duration_s"],
                   help="push duration (s)")  # fmt: skip
    p.add_argument("--phi-m", type=_angle, default=None, help="phi_m (rad, or e.g. 0.05pi)")
    p.add_argument("--window", type=_pos, default=DEFAULTS["window_s"],
                   help="phi_m window after onset (s)")  # fmt: skip
    p.add_argument("--dt", type=_pos, default=Settings().dt_s, help="RK4 step (s)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--trace", default=None, help="write the down-sampled trace (Parquet)")
    p.add_argument("--plot", default=None, help="write a stick figure and knee plot (PNG)")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("sweep", help="run a sweep config into a Parquet dataset")
    common(p)
    p.add_argument("config")
    p.add_argument("--out", default=None, help="output directory")
    p.add_argument("--workers", type=int, default=1, help="worker processes (spawned)")
    p.add_argument(
        "--executor",
        choices=("local", "dask"),
        default="local",
        help="local processes, or dask.distributed tasks (pip install 'flexwalk[dask]')",
    )
    p.add_argument("--scheduler", default=None, help="dask scheduler address, e.g. tcp://HOST:8786")
    p.add_argument("--chunk-size", type=int, default=None, help="walkers per kernel call")
    p.add_argument("--overwrite", action="store_true", help="replace another config's results")
    p.add_argument("--report", default=None, help="also write the HTML report here")
    p.add_argument("--model", default=None, help="run every walker on this model reading")
    p.add_argument(
        "--no-early-exit",
        action="store_true",
        help="integrate every walker to the horizon (the reference for early exit)",
    )
    p.add_argument("--backend", choices=BACKENDS, default="taichi",
                   help="taichi kernel, or the NumPy reference (slow; for checking)")  # fmt: skip
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("calibrate", help="search model readings with CMA-ES on the batched kernel")
    common(p)
    p.add_argument("config")
    p.add_argument("--out", default=None, help="output directory for candidates.parquet")
    p.add_argument("--generations", type=int, default=None)
    p.set_defaults(func=cmd_calibrate)

    p = sub.add_parser("report", help="draw the HTML report of a results directory (only reads)")
    p.add_argument("results", help="a dataset directory written by `flexwalk sweep`")
    p.add_argument("--out", default=None, help="report directory (default reports/NAME)")
    p.set_defaults(func=cmd_report)

    from .cycle import DT_CYCLE_S, FD_STEP

    p = sub.add_parser("cycle", help="the gait's limit cycle and its Floquet multipliers")
    common(p)
    p.add_argument("--model", default=DEFAULT_READING, help="kernels/models/NAME.toml or a path")
    p.add_argument("--phi-c", type=_angle, default=None,
                   help="hold phi_c at this angle from t = 0 (rad, or e.g. 0.06pi)")  # fmt: skip
    p.add_argument("--dt", type=_pos, default=DT_CYCLE_S, help="RK4 step (s)")
    p.add_argument("--fd-step", type=_pos, default=FD_STEP,
                   help="finite-difference step, in units of each coordinate's range")  # fmt: skip
    p.add_argument("--pairs", type=int, default=None,
                   help="random +/- direction pairs (default 10 per dimension)")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="seed of the random directions")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_cycle)

    p = sub.add_parser("bench", help="benchmark the kernel against its peers")
    common(p)
    p.add_argument("--out", default="reports/bench")
    p.add_argument("--quick", action="store_true", help="small sizes only")
    p.add_argument("--no-memory", action="store_true",
                   help="skip the 1e5-walker peak-memory sweep (about a minute)")  # fmt: skip
    p.set_defaults(func=cmd_bench)
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (UsageError, InputError) as e:
        print(f"flexwalk: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except FileNotFoundError as e:
        print(f"flexwalk: error: {e}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
