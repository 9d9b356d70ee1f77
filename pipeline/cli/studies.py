"""The studies of the model: `calibrate`, `cycle`, `neutral`, `bench`."""

from __future__ import annotations

import json
import math

from kernels.params import load_reading
from pipeline.cli.common import (
    PLOT_FORMATS,
    UsageError,
    _angle,
    _backend,
    _dt,
    _nonneg_int,
    _out_dir,
    _out_file,
    _pos,
    _posint,
    add_execution,
)
from pipeline.tools.bench import main as bench_main


def cmd_calibrate(args) -> int:
    # deferred: loads pandas, pyarrow
    from pipeline.tools.calibrate import run_calibration
    from pipeline.tools.calibration import load_calibration

    cal = load_calibration(args.config)
    if args.out:
        _out_dir(args.out, "--out")
    backend = _backend(args)
    res = run_calibration(
        cal, backend, out=args.out, quiet=args.quiet, generations=args.generations
    )
    print(json.dumps(res["best"], indent=1))
    return 0


def cmd_cycle(args) -> int:
    # deferred: loads pyarrow
    from pipeline.stages.warmup import WarmupError
    from pipeline.tools.cycle import CycleError, limit_cycle

    reading = load_reading(args.model)
    if args.continue_from is not None and args.phi_c is None:
        raise UsageError("--continue-from: needs --phi-c, the φ_c to continue the orbit to")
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
            continue_from=args.continue_from,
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


def _edge(over_pi, open_: bool, side: str) -> str:
    """A walking band's edge in words: '0.061π', 'open (walks at every φ_c below the scan)',
    or 'none' (no walking φ_c found)."""
    if open_:
        return f"open (walks at every φ_c {side} the scan)"
    return "none (no walking φ_c)" if over_pi is None else f"{over_pi:.3f}π"


def cmd_neutral(args) -> int:
    # deferred: loads pyarrow
    from pipeline.tools.neutral import KINDS, NeutralSettings, neutral_band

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
    # deferred: loads pyarrow
    from pipeline.axes import AXIS

    for x in sizes:  # the kind's own axis bounds, as a sweep config checks them
        problem = AXIS[args.kind].check(x)
        if problem:
            raise UsageError(f"--sizes: {args.kind} {problem}")
    if args.figure:
        _out_file(args.figure, "--figure", PLOT_FORMATS)
    reading = load_reading(args.model)
    backend = _backend(args)
    st = NeutralSettings(dt=args.dt, sensitivity=not args.no_sensitivity)
    res = neutral_band(reading, backend, args.kind, sizes, st)
    if args.figure:
        # deferred: loads pyarrow
        from pipeline.tools.neutral import band_figure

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
        lo = _edge(r["phi_b_over_pi"], r["band_open_below"], "below")
        hi = _edge(r["phi_f_over_pi"], r["band_open_above"], "above")
        line = f"  {r['size']:>8g}: φ_b {lo}, φ_f {hi}, normal φ_c walks: {r['normal_walks']}"
        ws = r.get("walking_set_over_pi", [])
        if len(ws) > 1:  # islands beside the band: the set, not one interval
            line += "; walking set " + " ∪ ".join(f"[{a:.4f}, {b:.4f}]π" for a, b in ws)
            line += f" (islands to ±{res['scan_step_over_pi']:.3f}π)"
        for key in ("rescue_2s", "rescue_rest_of_run"):
            if key in r:
                line += f"; φ_m {r[key]['phi_m_over_pi']:.3f}π {key[7:]}: {r[key]['walks']}"
        print(line)
        for edge, sens in r.get("edge_sensitivity", {}).items():
            moved = ", ".join(
                f"{n}: " + ("beyond the scan step" if x is None else f"{x:+.1e}π")
                for n, x in sens["shift_over_pi"].items()
            )
            res_ = sens["supported_resolution_over_pi"]
            print(
                f"            {edge} moves ({moved}); supported resolution "
                + ("not bounded here" if res_ is None else f"±{res_:.1e}π")
            )
    return 0


def cmd_sensitivity(args) -> int:
    # deferred: loads pandas, pyarrow, SALib
    from pipeline.stages.dask_exec import DaskUnavailable
    from pipeline.stages.store import StoreError
    from pipeline.tools.sensitivity import load_sensitivity, run_sensitivity

    cfg = load_sensitivity(args.config)
    out = args.out or f"results/sensitivity/{cfg.name}"
    _out_dir(out, "--out")
    try:
        if args.scheduler and args.executor != "dask":
            raise UsageError("--scheduler: needs --executor dask")
        res = run_sensitivity(
            cfg,
            out,
            _backend(args),
            quiet=args.quiet,
            workers=args.workers,
            executor=args.executor,
            scheduler=args.scheduler,
            threads=args.threads or 2,
        )
    except (StoreError, DaskUnavailable) as e:
        raise UsageError(str(e)) from None
    for o, g in res.groupby("output", sort=False):
        # Morris: mu*; Sobol': ST, or S1 where only the walking points gave an index
        key = "mu_star" if cfg.design.method == "morris" else "ST" if g.ST.notna().any() else "S1"
        top = g.nlargest(3, key)
        items = ", ".join(f"{r.factor} {getattr(r, key):.3g}" for r in top.itertuples())
        print(f"{o} ({key.replace('_star', '*')}): {items}")
    print(f"sensitivity: {out}/sensitivity.csv")
    return 0


def cmd_bench(args) -> int:

    return bench_main(args)


def add_sensitivity(command, common, model_arg) -> None:
    """The `flexwalk sensitivity` command and its arguments."""
    p = command("sensitivity", "Morris or Sobol' sensitivity of the gait and P(walk) (SALib)")
    common(p)
    p.add_argument("config", help="a config with a [sensitivity] table, e.g. configs/sensitivity/")
    p.add_argument(
        "--out", default=None, help="output directory (default results/sensitivity/NAME)"
    )
    add_execution(p)
    p.set_defaults(func=cmd_sensitivity)


def add_calibrate(command, common, model_arg) -> None:
    """The `flexwalk calibrate` command and its arguments."""
    p = command("calibrate", "search model readings with CMA-ES on the batched kernel")
    common(p)
    p.add_argument("config", help="a calibration config (.toml), e.g. configs/calibrate/*.toml")
    p.add_argument("--out", default=None, help="output directory for candidates.parquet")
    p.add_argument("--generations", type=_posint, default=None, help="CMA-ES generations")
    p.set_defaults(func=cmd_calibrate)


def add_cycle(command, common, model_arg) -> None:
    """The `flexwalk cycle` command and its arguments."""
    # deferred: loads pyarrow
    from pipeline.tools.cycle import DT_CYCLE_S, FD_STEP

    p = command("cycle", "the gait's limit cycle and its Floquet multipliers")
    common(p)
    model_arg(p)
    p.add_argument(
        "--phi-c",
        type=_angle,
        default=None,
        help="hold phi_c at this angle from t = 0 (rad, or e.g. 0.06pi)",
    )
    p.add_argument(
        "--continue-from",
        type=_angle,
        default=None,
        help="reach --phi-c by continuation from the gait at this phi_c (steps of 0.0025pi, "
        "2 s each), following the orbit where a start from rest does not converge",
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


def add_neutral(command, common, model_arg) -> None:
    """The `flexwalk neutral` command and its arguments."""
    # deferred: loads pandas, pyarrow
    from pipeline.stages.config import Settings
    from pipeline.tools.neutral import KINDS as NEUTRAL_KINDS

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
    p.add_argument(
        "--no-sensitivity",
        action="store_true",
        help="skip measuring each edge again at dt/2 and a 1.5x longer run (about 2x faster)",
    )
    p.add_argument("--figure", default=None, help="also draw the band against the size")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_neutral)


def add_bench(command, common, model_arg) -> None:
    """The `flexwalk bench` command and its arguments."""
    p = command("bench", "benchmark the kernel against its peers")
    common(p)
    p.add_argument("--out", default="reports/bench", help="output directory")
    p.add_argument("--quick", action="store_true", help="small sizes only")
    p.add_argument(
        "--no-memory", action="store_true", help="skip the peak-memory sweeps (a few minutes)"
    )
    p.set_defaults(func=cmd_bench)
