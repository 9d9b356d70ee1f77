"""The commands over datasets: `sweep`, `report`, `info`, `compare`, `models`."""

from __future__ import annotations

import json
import math
import os
import sys
from dataclasses import replace
from typing import Any

from kernels.params import DEFAULT_READING, is_calibrated, load_reading, reading_names
from kernels.registry import BACKENDS
from pipeline.cli.common import (
    EXIT_FAILURE,
    PLOT_FORMATS,
    UsageError,
    _backend,
    _estimate,
    _g,
    _out_dir,
    _out_file,
    _pos,
    _posint,
    add_execution,
)
from pipeline.stages.dask_exec import DaskNoWorkers, DaskUnavailable


def cmd_sweep(args) -> int:
    # deferred: loads pandas, pyarrow
    from pipeline.stages.config import load_config
    from pipeline.stages.store import StoreError
    from pipeline.stages.sweep import run_sweep
    from pipeline.stages.warmup import WarmupError

    cfg = _with_flags(load_config(args.config), args)
    out = args.out or cfg.settings.output
    if not out:
        raise UsageError(f"{args.config}: settings.output: not set; pass --out")
    _check_outputs(out, args.report)
    if not args.quiet:
        print(_estimate(cfg, args.threads or os.cpu_count() or 1), file=sys.stderr)
    backend = _backend(args)
    try:
        if cfg.adaptive is not None:
            stats = _run_adaptive(cfg, out, backend, args)
        else:
            stats = run_sweep(
                cfg,
                out,
                backend,
                workers=args.workers,
                threads=args.threads or 2,
                overwrite=args.overwrite,
                quiet=args.quiet,
                chunk_size=args.chunk_size,
                executor=args.executor,
                scheduler=args.scheduler,
                dask_worker_timeout_s=args.dask_worker_timeout,
            )
    except (StoreError, WarmupError, DaskUnavailable) as e:
        raise UsageError(str(e)) from None
    except DaskNoWorkers as e:
        print(f"flexwalk: error: {e}", file=sys.stderr)
        return EXIT_FAILURE
    report = None
    if args.report:
        # deferred: loads pandas, pyarrow
        from pipeline.stages.report import write_report

        report = write_report(out, args.report, quiet=args.quiet, overwrite=args.overwrite)
    if not args.quiet:
        _print_summary(cfg, stats, out, report)
    return 0


def _with_flags(cfg, args):
    """The config with the command line's overrides (--model, --no-early-exit,
    --friction-check), each appended to the config text so that its hash and the
    dataset's provenance record it; UsageError for flags that do not go together."""
    if args.scheduler and args.executor != "dask":
        raise UsageError("--scheduler: needs --executor dask")
    if args.dask_worker_timeout is not None and args.executor != "dask":
        raise UsageError("--dask-worker-timeout: needs --executor dask")
    if args.workers < 1:
        raise UsageError(f"--workers: must be >= 1, got {args.workers}")
    if args.model:
        load_reading(args.model)
        cfg = replace(
            cfg,
            walkers=cfg.walkers.with_constant("model", args.model),
            models=(args.model,),
            text=cfg.text + f"\n# flexwalk sweep --model {args.model}\n",
        )
    if args.no_early_exit and cfg.settings.early_exit:
        cfg = replace(
            cfg,
            settings=replace(cfg.settings, early_exit=False),
            text=cfg.text + "\n# flexwalk sweep --no-early-exit\n",
        )
    if args.friction_check and not cfg.settings.friction_check:
        cfg = replace(
            cfg,
            settings=replace(cfg.settings, friction_check=True),
            text=cfg.text + "\n# flexwalk sweep --friction-check\n",
        )
    return cfg


def _check_outputs(out: str, report: str | None) -> None:
    """Before Taichi starts: the dataset directory is writable (no live writer, no foreign
    files) and the report goes neither inside it nor inside another dataset."""
    # deferred: loads pandas, pyarrow
    from pipeline.stages.store import StoreError, check_writable, dataset_holding, is_inside

    _out_dir(out, "--out")
    if report:
        _out_dir(report, "--report")
        if is_inside(report, out):
            raise UsageError(
                f"--report {report}: inside the dataset {out}; a report "
                "there would break pd.read_parquet; write it elsewhere"
            )
        held = dataset_holding(report)
        if held is not None:
            raise UsageError(
                f"--report {report}: inside another flexwalk dataset ({held}); "
                "a report there would break that dataset's readers; write it elsewhere"
            )
    try:
        check_writable(out)
    except StoreError as e:
        raise UsageError(str(e)) from None


def _run_adaptive(cfg, out, backend, args) -> dict:
    """sampling = 'adaptive': rounds of forces per condition, in this process."""
    # deferred: loads pandas, pyarrow
    from pipeline.stages.adaptive import run_adaptive

    if args.workers > 1 or args.executor != "local":
        raise UsageError("sampling = 'adaptive' runs in this process: drop --workers/--executor")
    return run_adaptive(cfg, out, backend, overwrite=args.overwrite, quiet=args.quiet)


def _print_summary(cfg, stats: dict, out: str, report) -> None:
    """The sweep's one-paragraph account on stderr: walkers, chunks, wall time, rate,
    outcome counts, where the dataset and the report are."""
    # deferred: loads pandas, pyarrow
    from pipeline.stages.store import outcome_counts

    ran = stats["walkers_run"]
    rate = (
        f"{ran / stats['wall_s']:.0f} walkers/s"
        if ran and stats["wall_s"]
        else "nothing to run (every chunk was done)"
    )
    counts = ", ".join(f"{k} {v}" for k, v in outcome_counts(out).items())
    print(
        f"{cfg.name}: {stats['walkers']} walkers in {stats['chunks']} chunks "
        f"({stats['chunks_skipped']} already done), {stats['wall_s']:.1f} s wall, "
        f"{rate}\n  outcomes: {counts}\n  dataset: {out}"
        + (f"\n  report: {report}" if report else ""),
        file=sys.stderr,
    )


def cmd_report(args) -> int:
    # deferred: loads pandas, pyarrow
    from pipeline.stages.report import default_report_dir, write_report
    from pipeline.stages.report.style import set_style
    from pipeline.stages.store import StoreError

    out = args.out or default_report_dir(args.results)
    _out_dir(str(out), "--out")
    set_style(args.style)
    try:  # write_report refuses a non-dataset, an unfinished one, and --out inside it
        path = write_report(
            args.results,
            out,
            allow_partial=args.allow_partial,
            quiet=args.quiet,
            overwrite=args.overwrite,
        )
    except StoreError as e:
        raise UsageError(str(e)) from None
    print(f"report: {path}")
    return 0


def cmd_compare(args) -> int:
    # deferred: loads pandas, pyarrow
    from pipeline.axes import AXES
    from pipeline.stages.store import StoreError
    from pipeline.tools.compare import compare

    if args.figure:
        _out_file(args.figure, "--figure", PLOT_FORMATS)
    try:
        res = compare(args.a, args.b, args.figure)
    except StoreError as e:
        raise UsageError(str(e)) from None
    if args.json:
        print(json.dumps(res, default=str))
        return 0
    for w in res["warnings"]:
        print(f"warning: {w}", file=sys.stderr)
    print(
        f"{res['a']} vs {res['b']}: {res['matched']} walkers matched on "
        f"{', '.join(res['matched_on'])}; {res['outcome_flips']} outcome flips"
        + "".join(f"\n  {k}: {v}" for k, v in res["flips"].items())
    )
    phi_m = next(a.column for a in AXES if a.strategy == "knee" and a.kind == "angle")
    for r in res["thresholds"]:
        cond = ", ".join(
            f"φ_m {v / math.pi:.3g}π" if k == phi_m else f"{k} {_g(v)}"
            for k, v in r.items()
            if k not in ("direction",) and not k.startswith(("f50", "largest", "disjoint"))
        )
        print(
            f"  {r['direction']}, {cond}: f50 {_g(r['f50_N_a'])} -> {_g(r['f50_N_b'])} N"
            f"{' (intervals disjoint)' if r['disjoint_intervals'] else ''}"
        )
    return 0


def cmd_models(args) -> int:

    rows: list[dict[str, Any]] = []
    for name in reading_names():
        reading = load_reading(name)
        rows.append(
            {
                "name": name,
                "description": reading.description,
                "status": reading.status,
                "gate": reading.variant.gate,
                "calibrated": is_calibrated(name),
                "default": name == DEFAULT_READING,
            }
        )
    if args.json:
        print(json.dumps(rows))
        return 0
    w = max(len(r["name"]) for r in rows)
    for r in rows:
        mark = "*" if r["default"] else ("!" if r["calibrated"] else " ")
        print(f"{mark} {r['name']:<{w}}  {r['status']:<7}  {r['description']}")
    print(
        "\n* the default reading; ! calibrated to the paper's own push results by CMA-ES "
        "(its thresholds are fits, not evidence)\n"
        "live: used by today's configs and docs; history: kept so the docs' earlier results "
        "rerun, used by no shipped sweep"
    )
    return 0


def cmd_info(args) -> int:
    # deferred: loads pandas, pyarrow
    from pipeline.stages.store import StoreError, dataset_info

    try:
        info = dataset_info(args.results)
    except StoreError as e:
        raise UsageError(str(e)) from None
    if args.json:
        print(json.dumps(info, default=str))
        return 0
    print(f"{info['path']}: sweep {info['sweep_name']!r} ({info['config_path']})")
    print(
        f"  complete: {info['complete']} ({info['chunks_done']}/{info['n_chunks']} chunks, "
        f"{info['walkers_done']}/{info['n_walkers']} walkers)"
    )
    print(f"  models: {', '.join(info['models'])}; axes: {', '.join(info['axes'])}")
    print("  outcomes: " + ", ".join(f"{k} {v}" for k, v in info["outcomes"].items()))
    print(
        f"  written by flexwalk {info['flexwalk_version']} (dt {info['dt_s']} s, horizon "
        f"{info['horizon_s']} s, early exit {info['early_exit']}, backend {info['backend']})"
    )
    return 0


def add_sweep(command, common, model_arg) -> None:
    """The `flexwalk sweep` command and its arguments."""
    p = command("sweep", "run a sweep config into a Parquet dataset")
    common(p)
    p.add_argument("config", help="a sweep config (.toml), e.g. configs/default.toml")
    p.add_argument("--out", default=None, help="output directory (default: settings.output)")
    add_execution(p)
    p.add_argument(
        "--dask-worker-timeout",
        type=_pos,
        default=None,
        metavar="SECONDS",
        help="give up (exit 1, finished chunks kept) after this long with no Dask worker "
        "(default: 300)",
    )
    p.add_argument(
        "--chunk-size",
        type=_posint,
        default=None,
        help="walkers per kernel call (default: settings.chunk_size)",
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the results flexwalk wrote there for another config",
    )
    p.add_argument("--report", default=None, help="also write the HTML report here")
    p.add_argument("--model", default=None, help="run every walker on this model reading")
    p.add_argument(
        "--no-early-exit",
        action="store_true",
        help="integrate every walker to the horizon (the reference for early exit)",
    )
    p.add_argument(
        "--friction-check",
        action="store_true",
        help="measure each walker's peak friction ratio |F_t|/F_n (column friction_ratio_peak)",
    )
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default="taichi",
        help="taichi kernel, or the NumPy reference (slow; for checking)",
    )
    p.set_defaults(func=cmd_sweep)


def add_report(command, common, model_arg) -> None:
    """The `flexwalk report` command and its arguments."""
    p = command("report", "draw the HTML report of a results directory (only reads)")
    p.add_argument("results", help="a dataset directory written by `flexwalk sweep`")
    p.add_argument("--out", default=None, help="report directory (default reports/NAME)")
    p.add_argument(
        "--allow-partial",
        action="store_true",
        help="report an unfinished sweep, every page labelled partial",
    )
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a report of another dataset in --out (this dataset's is always replaced)",
    )
    p.add_argument(
        "--style",
        choices=("report", "talk"),
        default="report",
        help="figures for the page, or for slides (text 1.4x, lines 1.6x, no collisions)",
    )
    p.set_defaults(func=cmd_report)


def add_info(command, common, model_arg) -> None:
    """The `flexwalk info` command and its arguments."""
    p = command("info", "what a results directory holds: config, models, completeness, counts")
    p.add_argument("results", help="a dataset directory written by `flexwalk sweep`")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_info)


def add_compare(command, common, model_arg) -> None:
    """The `flexwalk compare` command and its arguments."""
    p = command("compare", "two results directories side by side: outcome flips, f50 changes")
    p.add_argument("a", help="a dataset directory")
    p.add_argument("b", help="another dataset directory")
    p.add_argument("--figure", default=None, help="also draw f50 against phi_m for both")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_compare)


def add_models(command, common, model_arg) -> None:
    """The `flexwalk models` command and its arguments."""
    p = command("models", "the shipped model readings")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_models)
