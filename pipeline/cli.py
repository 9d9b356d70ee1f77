"""The `flexwalk` command line. Bad input exits with code 2 and a ``file: field: message``."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from dataclasses import replace
from typing import Any

from kernels.backend import Backend
from kernels.params import DEFAULT_READING, load_reading
from kernels.registry import BACKENDS
from kernels.validate import InputError

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as a shell reports it
EXIT_FAILURE = 1  # the inputs were right, but the machine could not do it (disk full)


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Defaults in the help, except where there is none or the help already says it."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if action.default is None or action.default is False or "default:" in text:
            return text
        return super()._get_help_string(action) or text


class UsageError(Exception):
    """Bad user input: printed as one line, exit code 2."""


def _number(v: str) -> float:
    try:
        x = float(v)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {v!r}") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"must be finite, got {v!r}")
    return x


def _angle(v: str) -> float:
    from .config import parse_angle

    try:
        x = parse_angle(v)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    if abs(x) > math.pi:
        raise argparse.ArgumentTypeError(f"must be within [-pi, pi] rad, got {v!r}")
    return x


def _nonneg(v: str) -> float:
    x = _number(v)
    if not x >= 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {v}")
    return x


def _pos(v: str) -> float:
    x = _number(v)
    if not x > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {v}")
    return x


def _int_at_least(lo: int):
    """An integer argument type with a floor."""

    def parse(v: str) -> int:
        try:
            x = int(v)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer, got {v!r}") from None
        if x < lo:
            raise argparse.ArgumentTypeError(f"must be >= {lo}, got {v}")
        return x

    return parse


_posint, _nonneg_int = _int_at_least(1), _int_at_least(0)


def _axis(name: str):
    """An argument type that applies the sweep axis's own bounds (`pipeline.axes`), so that
    `simulate` and configs accept the same values."""
    from .axes import AXIS

    ax = AXIS[name]

    def parse(v: str) -> float:
        x = _angle(v) if ax.kind == "angle" else _number(v)
        problem = ax.check(x)
        if problem:
            raise argparse.ArgumentTypeError(problem)
        return x

    parse.__name__ = name  # argparse names the type in its messages
    return parse


def _dt(v: str) -> float:
    from .config import DT_MAX_S

    x = _pos(v)
    if x > DT_MAX_S:
        raise argparse.ArgumentTypeError(f"must be <= {DT_MAX_S:g} s for a stable RK4, got {v}")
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


PLOT_FORMATS = (".png", ".svg", ".pdf")


def _out_file(path: str | None, flag: str, suffixes: tuple[str, ...]) -> None:
    """Refuse an output file before any work: wrong suffix, or no directory to write it in."""
    if path is None:
        return
    from pathlib import Path

    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise UsageError(f"{flag} {path}: must end in {' or '.join(suffixes)}")
    if p.is_dir():
        raise UsageError(f"{flag} {path}: is a directory")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{flag} {path}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise UsageError(f"{flag} {path}: directory {parent} is not writable")


def _out_dir(path: str, flag: str) -> None:
    """Refuse an output directory that cannot be one: a file, or under a file."""
    from pathlib import Path

    p = Path(path).absolute()
    for q in (p, *p.parents):
        if q.exists():
            if not q.is_dir():
                what = "is a file" if q == p else f"is under the file {q}"
                raise UsageError(f"{flag} {path}: {what}")
            if not os.access(q, os.W_OK):
                raise UsageError(f"{flag} {path}: {q} is not writable")
            return


# `simulate`'s axis flags: one per axis of the table, named after it; older short names stay
SIMULATE_ALIASES = {
    "force_N": "--force",
    "push_duration_s": "--push-duration",
    "window_s": "--window",
    "speed_tau_s": "--speed-tau",
    "v_ref_mps": "--v-ref",
}


def _axis_flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _param_value(v: str) -> tuple[str, float]:
    """``NAME=VALUE`` of `--param`, checked against the parameter's axis bounds."""
    from .axes import PARAM_PREFIX, get_axis

    name, eq, value = v.partition("=")
    if not eq:
        raise argparse.ArgumentTypeError(f"must be NAME=VALUE, got {v!r}")
    try:
        ax = get_axis(PARAM_PREFIX + name.strip())
    except KeyError:
        raise argparse.ArgumentTypeError(
            f"{name.strip()!r} is not a model parameter (see kernels/params.py)"
        ) from None
    x = _number(value)
    problem = ax.check(x)
    if problem:
        raise argparse.ArgumentTypeError(f"{name.strip()}: {problem}")
    return ax.name, x


def _weight_value(v: str) -> tuple[str, float]:
    """``I->J=VALUE`` of `--weight`: the connection must be in the kernel's pattern."""
    from .axes import weight_axis

    key, eq, value = v.rpartition("=")
    if not eq:
        raise argparse.ArgumentTypeError(f"must be I->J=VALUE, got {v!r}")
    try:
        ax = weight_axis(key)
    except KeyError as e:
        raise argparse.ArgumentTypeError(e.args[0]) from None
    return ax.name, _number(value)


def _simulate_values(args) -> dict:
    """The walker's axis values that `simulate`'s flags name (the others: their defaults)."""
    from .axes import AXES

    values = {a.name: getattr(args, f"ax_{a.name}") for a in AXES if hasattr(args, f"ax_{a.name}")}
    values.update(dict(args.param or []))
    values.update(dict(args.weight or []))
    return values


def cmd_simulate(args) -> int:
    from .draw import plot_walker
    from .simulate import simulate_one
    from .warmup import WarmupError

    _out_file(args.trace, "--trace", (".parquet",))
    _out_file(args.plot, "--plot", PLOT_FORMATS)
    _out_file(args.animate, "--animate", (".gif",))
    reading = load_reading(args.model)
    values = _simulate_values(args)
    if args.onset is not None and "onset_phase" in values:
        raise UsageError("--onset and --onset-phase: give one, not both")
    wants_onset = any(not k.startswith("params.") for k in values)
    if args.onset is None and "onset_phase" not in values and wants_onset:
        values["onset_phase"] = 0.0  # an experiment without an onset: at leg A's touchdown
    from kernels.layout import MAX_STEPS

    if round(args.t_end / args.dt) > MAX_STEPS:
        raise UsageError(
            f"--t-end: at most {MAX_STEPS * args.dt:.4g} s at --dt {args.dt:g} "
            f"({MAX_STEPS} RK4 steps), got {args.t_end:g}"
        )
    backend = _backend(args)
    want = bool(args.trace or args.plot or args.animate)
    try:
        summary, trace = simulate_one(
            reading,
            backend,
            t_end=args.t_end,
            dt=args.dt,
            values=values,
            onset_s=args.onset,
            full_trace=want,
        )
    except WarmupError as e:  # an onset phase needs a steady gait to take it from
        raise UsageError(
            f"--onset-phase: {e}; an onset phase needs a steady gait, so give an "
            "absolute --onset SECONDS instead"
        ) from None
    except ValueError as e:
        raise UsageError(f"--t-end: {e}") from None
    onset = summary["push"]["onset_s"]
    if onset is not None and onset >= args.t_end:
        raise UsageError(
            f"--t-end: the push begins at {onset:.3f} s (after the warm-up), after the end of "
            f"the run at {args.t_end} s; use a longer --t-end"
        )
    if args.trace:
        from .simulate import write_trace

        write_trace(trace, summary, args.trace)
    if args.plot:
        plot_walker(trace, summary, args.plot)
    if args.animate:
        from .draw import animate_walker

        animate_walker(trace, summary, args.animate, reading)
    if args.json:
        print(json.dumps(summary))
    else:
        s = summary
        fall = "" if s["t_fall_s"] is None else f"; fell at {s['t_fall_s']:.3f} s"
        print(
            f"model {s['model']}: {s['outcome']} over {s['t_end_s']:.1f} s{fall}; speed "
            f"{_fmt(s['mean_speed_mps'])} m/s, step {_fmt(s['step_period_s'])} s, "
            f"stride {_fmt(s['stride_length_m'])} m, knee at BSP "
            f"{_fmt(s['knee_angle_at_bsp_over_pi'])}π rad"
        )
        if s.get("note"):
            print(f"note: {s['note']}")
    return 0


def _fmt(x) -> str:
    return "n/a" if x is None else f"{x:.3f}"


def cmd_sweep(args) -> int:
    from .config import load_config
    from .dask_exec import DaskNoWorkers, DaskUnavailable
    from .run import run_sweep
    from .store import StoreError
    from .warmup import WarmupError

    cfg = load_config(args.config)
    if args.scheduler and args.executor != "dask":
        raise UsageError("--scheduler: needs --executor dask")
    if args.dask_worker_timeout is not None and args.executor != "dask":
        raise UsageError("--dask-worker-timeout: needs --executor dask")
    if args.workers < 1:
        raise UsageError(f"--workers: must be >= 1, got {args.workers}")
    if args.model:
        load_reading(args.model)
        walkers = cfg.walkers.with_constant("model", args.model)
        # the override is part of the config text, so its hash and provenance record it
        cfg = replace(
            cfg,
            walkers=walkers,
            models=(args.model,),
            text=cfg.text + f"\n# flexwalk sweep --model {args.model}\n",
        )
    if args.no_early_exit and cfg.settings.early_exit:
        # part of the config text, so the hash and the provenance record it
        cfg = replace(
            cfg,
            settings=replace(cfg.settings, early_exit=False),
            text=cfg.text + "\n# flexwalk sweep --no-early-exit\n",
        )
    out = args.out or cfg.settings.output
    if not out:
        raise UsageError(f"{args.config}: settings.output: not set; pass --out")
    _out_dir(out, "--out")
    if args.report:
        _out_dir(args.report, "--report")
        from .store import dataset_holding, is_inside

        if is_inside(args.report, out):
            raise UsageError(
                f"--report {args.report}: inside the dataset {out}; a report "
                "there would break pd.read_parquet; write it elsewhere"
            )
        held = dataset_holding(args.report)
        if held is not None:
            raise UsageError(
                f"--report {args.report}: inside another flexwalk dataset ({held}); "
                "a report there would break that dataset's readers; write it elsewhere"
            )
    from .store import check_writable

    try:
        check_writable(out)  # the lock and a foreign directory, before Taichi starts
    except StoreError as e:
        raise UsageError(str(e)) from None
    if not args.quiet:
        print(_estimate(cfg, args.threads or os.cpu_count() or 1), file=sys.stderr)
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
        from .report import write_report

        report = write_report(out, args.report, quiet=args.quiet)
    if not args.quiet:
        from .store import outcome_counts

        rate = stats["walkers_run"] / stats["wall_s"] if stats["wall_s"] else float("nan")
        counts = ", ".join(f"{k} {v}" for k, v in outcome_counts(out).items())
        print(
            f"{cfg.name}: {stats['walkers']} walkers in {stats['chunks']} chunks "
            f"({stats['chunks_skipped']} already done), {stats['wall_s']:.1f} s wall, "
            f"{rate:.0f} walkers/s\n  outcomes: {counts}\n  dataset: {out}"
            + (f"\n  report: {report}" if report else ""),
            file=sys.stderr,
        )
    return 0


STEPS_PER_S_PER_THREAD = 5.0e6  # walker-steps/s, this kernel on one 2.6 GHz core (make bench)


def _estimate(cfg, threads: int) -> str:
    """One line before a sweep: its size and an upper bound on its time (every walker to
    the horizon at the benchmarked step rate; early exit and falls make it shorter)."""
    st = cfg.settings
    steps = cfg.n_walkers * st.horizon_s / st.dt_s
    t = steps / (STEPS_PER_S_PER_THREAD * threads)
    text = f"{t:.0f} s" if t < 120 else f"{t / 60:.0f} min" if t < 7200 else f"{t / 3600:.1f} h"
    return (
        f"{cfg.name}: {cfg.n_walkers:,} walkers, {st.horizon_s:g} s each after onset; at "
        f"most about {text} on {threads} thread(s) (early exit shortens it)"
    )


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
    from .report import default_report_dir, write_report
    from .store import StoreError

    out = args.out or default_report_dir(args.results)
    _out_dir(str(out), "--out")
    try:  # write_report refuses a non-dataset, an unfinished one, and --out inside it
        path = write_report(args.results, out, allow_partial=args.allow_partial, quiet=args.quiet)
    except StoreError as e:
        raise UsageError(str(e)) from None
    print(f"report: {path}")
    return 0


def cmd_cycle(args) -> int:
    from .cycle import CycleError, limit_cycle
    from .warmup import WarmupError

    reading = load_reading(args.model)
    backend = _backend(args)
    try:
        res = limit_cycle(
            reading,
            backend,
            dt=args.dt,
            phi_c=args.phi_c,
            h=args.fd_step,
            n_pairs=args.pairs,
            seed=args.seed,
        )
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


def cmd_compare(args) -> int:
    from .compare import compare
    from .store import StoreError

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
    for r in res["thresholds"]:
        cond = ", ".join(
            f"{k} {_g(v)}"
            for k, v in r.items()
            if k not in ("direction",) and not k.startswith(("f50", "largest", "disjoint"))
        )
        print(
            f"  {r['direction']}, {cond}: f50 {_g(r['f50_N_a'])} -> {_g(r['f50_N_b'])} N"
            f"{' (intervals disjoint)' if r['disjoint_intervals'] else ''}"
        )
    return 0


def _g(v) -> str:
    return "n/a" if v is None else f"{v:.4g}" if isinstance(v, float) else str(v)


def cmd_models(args) -> int:
    from kernels.params import is_calibrated, reading_names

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
    from .store import StoreError, dataset_info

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


def cmd_neutral(args) -> int:
    from .neutral import KINDS, NeutralSettings, neutral_band

    if args.kind not in KINDS:
        raise UsageError(f"--kind: must be one of {sorted(KINDS)}, got {args.kind!r}")
    try:
        sizes = [float(x) for x in args.sizes.split(",")]
    except ValueError:
        raise UsageError(
            f"--sizes: a comma-separated list of numbers, got {args.sizes!r}"
        ) from None
    if not all(math.isfinite(x) for x in sizes):
        raise UsageError("--sizes: must be finite")
    from .axes import AXIS

    for x in sizes:  # the kind's own axis bounds, as a sweep config checks them
        problem = AXIS[args.kind].check(x)
        if problem:
            raise UsageError(f"--sizes: {args.kind} {problem}")
    if args.figure:
        _out_file(args.figure, "--figure", PLOT_FORMATS)
    reading = load_reading(args.model)
    backend = _backend(args)
    res = neutral_band(reading, backend, args.kind, sizes, NeutralSettings(dt=args.dt))
    if args.figure:
        from .neutral import band_figure

        band_figure([res], args.figure)
    if args.json:
        print(json.dumps(res))
        return 0
    print(
        f"{res['model']}: walking band of constant φ_c under {args.kind} ({res['unit']}); "
        f"normal φ_c {res['phi_normal_over_pi']:.3f}π; resolution "
        f"{res['resolution_over_pi']:.1e}π"
    )
    for r in res["bands"]:
        lo = "open" if r["band_open_below"] else _fmt(r["phi_b_over_pi"])
        hi = "open" if r["band_open_above"] else _fmt(r["phi_f_over_pi"])
        line = f"  {r['size']:>8g}: φ_b {lo}π, φ_f {hi}π, normal φ_c walks: {r['normal_walks']}"
        ws = r.get("walking_set_over_pi", [])
        if len(ws) > 1:  # islands beside the band: the set, not one interval
            line += "; walking set " + " ∪ ".join(f"[{a:.4f}, {b:.4f}]π" for a, b in ws)
            line += f" (islands to ±{res['scan_step_over_pi']:.3f}π)"
        for key in ("rescue_2s", "rescue_rest_of_run"):
            if key in r:
                line += f"; φ_m {r[key]['phi_m_over_pi']:.3f}π {key[7:]}: {r[key]['walks']}"
        print(line)
    return 0


def cmd_replay(args) -> int:
    from .replay import ReplayError, differences, replay, walker_row
    from .scenario import push_summary
    from .simulate import write_trace
    from .store import StoreError, require_dataset

    _out_file(args.trace, "--trace", (".parquet",))
    _out_file(args.plot, "--plot", PLOT_FORMATS)
    _out_file(args.animate, "--animate", (".gif",))
    try:
        require_dataset(args.results, allow_partial=True)
        row = walker_row(args.results, args.walker_id)
        want = bool(args.trace or args.plot or args.animate)
        df, warm = replay(
            args.results, args.walker_id, _backend(args), trace_dt=0.005 if want else None
        )
    except (ReplayError, StoreError) as e:
        raise UsageError(str(e)) from None
    diff = differences(df, row)
    out = {c: _plain(df[c].iloc[0]) for c in df.columns}
    if want:
        cols = {a.name: df[a.column].to_numpy() for a in _axes_of(df)}
        summary = {
            "model": str(out["model"]),
            "outcome": str(out["outcome"]),
            "push": push_summary(cols, float(out["onset_s"])),
            "phi_normal_rad": warm.reading.params.phi_normal,
        }
        trace = df.attrs["trace"]
        if args.trace:
            write_trace(trace, {**summary, "walker_id": args.walker_id}, args.trace)
        if args.plot:
            from .draw import plot_walker

            plot_walker(trace, summary, args.plot, f"walker {args.walker_id}: {out['outcome']}")
        if args.animate:
            from .draw import animate_walker

            animate_walker(trace, summary, args.animate, warm.reading)
    if args.json:
        print(json.dumps({**out, "matches_dataset": not diff, "differences": diff}))
    else:
        print(
            f"walker {args.walker_id} (model {out['model']}): {out['outcome']}, t_end "
            f"{out['t_end_s']:.3f} s, distance {out['distance_m']:.3f} m; "
            + (
                "the dataset's row, bit for bit"
                if not diff
                else "DIFFERS from the dataset: " + "; ".join(diff)
            )
        )
    return 0 if not diff else 1


def _axes_of(df):
    from .axes import PARAM_PREFIX, WEIGHT_PREFIX, dataset_axes

    return dataset_axes([c for c in df.columns if c.startswith((PARAM_PREFIX, WEIGHT_PREFIX))])


def _plain(v):
    """A dataset value as JSON: floats keep every bit (repr), NaN as null."""
    import numpy as np

    if isinstance(v, bool | np.bool_):
        return bool(v)
    if isinstance(v, int | np.integer):
        return int(v)
    if isinstance(v, float | np.floating):
        return None if np.isnan(v) else float(v)
    return str(v)


def cmd_bench(args) -> int:
    from .bench import main as bench_main

    return bench_main(args)


def build_parser() -> argparse.ArgumentParser:
    from kernels.taichi_backend import ARCHES

    from . import __version__
    from .axes import AXES
    from .config import Settings
    from .cycle import DT_CYCLE_S, FD_STEP
    from .neutral import KINDS as NEUTRAL_KINDS

    fmt = _HelpFormatter
    ap = argparse.ArgumentParser(prog="flexwalk", description=__doc__, formatter_class=fmt)
    ap.add_argument("--version", action="version", version=f"flexwalk {__version__}")
    sub = ap.add_subparsers(dest="cmd", metavar="COMMAND")

    def command(name: str, help_: str):
        return sub.add_parser(name, help=help_, description=help_, formatter_class=fmt)

    def common(p):
        p.add_argument("--arch", default="cpu", choices=ARCHES, help="taichi backend")
        p.add_argument("--threads", type=_posint, default=None, help="CPU threads (default: all)")
        p.add_argument("--quiet", action="store_true", help="no progress output")

    def model_arg(p):
        p.add_argument(
            "--model",
            default=DEFAULT_READING,
            help="a reading (see `flexwalk models`) or a path to its .toml",
        )

    p = command("simulate", "run one walker and summarize its gait")
    common(p)
    model_arg(p)
    p.add_argument("--t-end", type=_pos, default=30.0, help="simulated time (s)")
    p.add_argument("--onset", type=_nonneg, default=None, help="push onset time (s), >= 0")
    for a in AXES:  # every axis of the table is a flag named after it
        if a.name == "model":
            continue
        names = [_axis_flag(a.name)] + (
            [SIMULATE_ALIASES[a.name]] if a.name in SIMULATE_ALIASES else []
        )
        default = (
            "the reading's phi_c"
            if a.name == "phi_m"
            else "at leg A's touchdown when an experiment is set"
            if a.name == "onset_phase"
            else a.default
        )
        kw = {"choices": a.choices} if a.kind == "choice" else {"type": _axis(a.name)}
        p.add_argument(
            *names,
            dest=f"ax_{a.name}",
            default=argparse.SUPPRESS,
            metavar=a.unit or "VALUE",
            help=f"{a.doc} [{a.unit or a.kind}; default: {default}]",
            **kw,
        )
    p.add_argument(
        "--param",
        type=_param_value,
        action="append",
        metavar="NAME=VALUE",
        help="set any model parameter (kernels/params.py), from the onset on as a "
        "sweep's params.NAME axis (from t = 0 without one); repeatable",
    )
    p.add_argument(
        "--weight",
        type=_weight_value,
        action="append",
        metavar="I->J=VALUE",
        help="set the weight of the connection from neuron I to J, as a sweep's "
        'weights."I->J" axis (a kernel input: no compile); repeatable',
    )
    p.add_argument("--dt", type=_dt, default=Settings().dt_s, help="RK4 step (s)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--trace", default=None, help="write the down-sampled trace (.parquet)")
    p.add_argument(
        "--plot", default=None, help="write a stick figure and knee plot (.png/.svg/.pdf)"
    )
    p.add_argument("--animate", default=None, help="write a stick-figure animation (.gif)")
    p.set_defaults(func=cmd_simulate)

    p = command("sweep", "run a sweep config into a Parquet dataset")
    common(p)
    p.add_argument("config", help="a sweep config (.toml), e.g. configs/default.toml")
    p.add_argument("--out", default=None, help="output directory (default: settings.output)")
    p.add_argument("--workers", type=_posint, default=1, help="worker processes (spawned)")
    p.add_argument(
        "--executor",
        choices=("local", "dask"),
        default="local",
        help="local processes, or dask.distributed tasks (pip install 'flexwalk[dask]')",
    )
    p.add_argument("--scheduler", default=None, help="dask scheduler address, e.g. tcp://HOST:8786")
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
        "--backend",
        choices=BACKENDS,
        default="taichi",
        help="taichi kernel, or the NumPy reference (slow; for checking)",
    )
    p.set_defaults(func=cmd_sweep)

    p = command("calibrate", "search model readings with CMA-ES on the batched kernel")
    common(p)
    p.add_argument("config", help="a calibration config (.toml), e.g. configs/calibrate/*.toml")
    p.add_argument("--out", default=None, help="output directory for candidates.parquet")
    p.add_argument("--generations", type=_posint, default=None, help="CMA-ES generations")
    p.set_defaults(func=cmd_calibrate)

    p = command("report", "draw the HTML report of a results directory (only reads)")
    p.add_argument("results", help="a dataset directory written by `flexwalk sweep`")
    p.add_argument("--out", default=None, help="report directory (default reports/NAME)")
    p.add_argument(
        "--allow-partial",
        action="store_true",
        help="report an unfinished sweep, every page labelled partial",
    )
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=cmd_report)

    p = command("info", "what a results directory holds: config, models, completeness, counts")
    p.add_argument("results", help="a dataset directory written by `flexwalk sweep`")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_info)

    p = command("compare", "two results directories side by side: outcome flips, f50 changes")
    p.add_argument("a", help="a dataset directory")
    p.add_argument("b", help="another dataset directory")
    p.add_argument("--figure", default=None, help="also draw f50 against phi_m for both")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_compare)

    p = command("models", "the shipped model readings")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_models)

    p = command("cycle", "the gait's limit cycle and its Floquet multipliers")
    common(p)
    model_arg(p)
    p.add_argument(
        "--phi-c",
        type=_angle,
        default=None,
        help="hold phi_c at this angle from t = 0 (rad, or e.g. 0.06pi)",
    )
    p.add_argument("--dt", type=_dt, default=DT_CYCLE_S, help="RK4 step (s)")
    p.add_argument(
        "--fd-step",
        type=_pos,
        default=FD_STEP,
        help="finite-difference step, in units of each coordinate's range",
    )
    p.add_argument(
        "--pairs",
        type=_posint,
        default=None,
        help="random +/- direction pairs (default: 10 per dimension)",
    )
    p.add_argument("--seed", type=_nonneg_int, default=0, help="seed of the random directions")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_cycle)

    p = command(
        "neutral",
        "the walking band [phi_b, phi_f] of constant phi_c under a sustained perturbation",
    )
    common(p)
    model_arg(p)
    p.add_argument(
        "--kind",
        default="sustained_force_N",
        help=", ".join(f"{k} ({u})" for k, (u, _) in NEUTRAL_KINDS.items()),
    )
    p.add_argument(
        "--sizes",
        default="-40,-20,0,20,40",
        help="comma-separated sizes of the perturbation, in its unit",
    )
    p.add_argument("--dt", type=_dt, default=Settings().dt_s, help="RK4 step (s)")
    p.add_argument("--figure", default=None, help="also draw the band against the size")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_neutral)

    p = command("replay", "re-run one walker of a dataset (bit for bit) with its trace")
    common(p)
    p.add_argument("results", help="a dataset directory written by `flexwalk sweep`")
    p.add_argument("walker_id", type=_nonneg_int, help="the walker's walker_id")
    p.add_argument("--json", action="store_true", help="print the replayed row as JSON")
    p.add_argument("--trace", default=None, help="write the walker's trace (.parquet)")
    p.add_argument("--plot", default=None, help="write a stick figure and knee plot")
    p.add_argument("--animate", default=None, help="write a stick-figure animation (.gif)")
    p.set_defaults(func=cmd_replay)

    p = command("bench", "benchmark the kernel against its peers")
    common(p)
    p.add_argument("--out", default="reports/bench", help="output directory")
    p.add_argument("--quick", action="store_true", help="small sizes only")
    p.add_argument(
        "--no-memory", action="store_true", help="skip the peak-memory sweeps (a few minutes)"
    )
    p.set_defaults(func=cmd_bench)
    return ap


def _os_error(e: OSError) -> str:
    """One line for an OS error, with what is safe to do next."""
    import errno

    where = f"writing {e.filename}" if e.filename else "input/output"
    why = e.strerror or str(e)
    if e.errno in (errno.ENOSPC, errno.EFBIG, errno.EDQUOT):
        return (
            f"{where}: {why}; the chunks already written are kept (the manifest lists them): "
            "free space or raise the limit, then run the same command again to resume"
        )
    return f"{where}: {why}"


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    try:
        args = ap.parse_args(argv)
    except SystemExit as e:  # argparse: a usage error (2), --help or --version (0)
        return int(e.code or 0)
    if args.cmd is None:  # no command: the usage and the commands, as a usage error
        ap.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return int(args.func(args) or 0)
    except (UsageError, InputError) as e:
        print(f"flexwalk: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except FileNotFoundError as e:
        print(f"flexwalk: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as e:  # a full disk, a file-size limit, a read-only or lost filesystem
        print(f"flexwalk: error: {_os_error(e)}", file=sys.stderr)
        return EXIT_FAILURE
    except KeyboardInterrupt:
        from .store import Interrupted

        msg = Interrupted.last or "interrupted"
        print(f"flexwalk: {msg}", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
