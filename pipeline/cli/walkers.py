"""`flexwalk simulate` and `flexwalk replay`: one walker, from its axis values or from its dataset row."""

from __future__ import annotations

import argparse
import json
import math

from kernels.layout import MAX_STEPS
from kernels.params import load_reading
from pipeline.cli.common import (
    PLOT_FORMATS,
    UsageError,
    _axis,
    _backend,
    _dt,
    _fmt,
    _nonneg,
    _nonneg_int,
    _number,
    _out_file,
    _plain,
    _pos,
)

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


def _friction_mu(v: str) -> float:
    """``--friction-mu``: a coefficient > 0, or inf (the unlimited ground)."""
    x = float("inf") if v.strip().lower() in ("inf", "infinity") else _number(v)
    if not x > 0:
        raise argparse.ArgumentTypeError(f"must be > 0 (or inf), got {v!r}")
    return x


def _param_value(v: str) -> tuple[str, float]:
    """``NAME=VALUE`` of `--param`, checked against the parameter's axis bounds."""
    # deferred: loads pyarrow
    from pipeline.axes import PARAM_PREFIX, get_axis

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
    # deferred: loads pyarrow
    from pipeline.axes import weight_axis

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
    # deferred: loads pyarrow
    from pipeline.axes import AXES

    values = {a.name: getattr(args, f"ax_{a.name}") for a in AXES if hasattr(args, f"ax_{a.name}")}
    values.update(dict(args.param or []))
    values.update(dict(args.weight or []))
    return values


def cmd_simulate(args) -> int:
    # deferred: loads pandas, pyarrow
    from pipeline.stages.report.draw import plot_walker
    from pipeline.stages.trace import simulate_one
    from pipeline.stages.warmup import WarmupError

    _out_file(args.trace, "--trace", (".parquet",))
    _out_file(args.plot, "--plot", PLOT_FORMATS)
    _out_file(args.animate, "--animate", (".gif",))
    reading = load_reading(args.model)
    values = _simulate_values(args)
    if args.friction_mu is not None:
        values["params.mu_g"] = args.friction_mu
    if args.onset is not None and "onset_phase" in values:
        raise UsageError("--onset and --onset-phase: give one, not both")
    wants_onset = any(not k.startswith("params.") for k in values)
    if args.onset is None and "onset_phase" not in values and wants_onset:
        values["onset_phase"] = 0.0  # an experiment without an onset: at leg A's touchdown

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
        # deferred: loads pandas, pyarrow
        from pipeline.tools.simulate import write_trace

        write_trace(trace, summary, args.trace)
    if args.plot:
        plot_walker(trace, summary, args.plot)
    if args.animate:
        # deferred: loads pandas, pyarrow
        from pipeline.stages.report.draw import animate_walker

        animate_walker(trace, summary, args.animate, reading)
    mu = float(values.get("params.mu_g", reading.params.mu_g))
    summary["friction_mu"] = mu if math.isfinite(mu) else None  # None: the unlimited ground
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
        if mu < math.inf:
            print(f"ground mu = {mu:g}: slipped {_fmt(1e3 * s['slip_per_step_m'])} mm a step, "
                  f"rcof_peak {_fmt(s['rcof_peak'])}")  # fmt: skip
        if s.get("note"):
            print(f"note: {s['note']}")
    return 0


def cmd_replay(args) -> int:
    # deferred: loads pyarrow, pandas
    from pipeline.scenario import push_summary
    from pipeline.stages.store import StoreError, require_dataset
    from pipeline.tools.replay import ReplayError, differences, replay, walker_row
    from pipeline.tools.simulate import write_trace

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
            # deferred: loads pandas, pyarrow
            from pipeline.stages.report.draw import plot_walker

            plot_walker(trace, summary, args.plot, f"walker {args.walker_id}: {out['outcome']}")
        if args.animate:
            # deferred: loads pandas, pyarrow
            from pipeline.stages.report.draw import animate_walker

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
    # deferred: loads pyarrow
    from pipeline.axes import dataset_axes, is_dynamic

    return dataset_axes([c for c in df.columns if is_dynamic(c)])


def add_simulate(command, common, model_arg) -> None:
    """The `flexwalk simulate` command and its arguments."""
    # deferred: loads pyarrow, pandas
    from pipeline.axes import AXES
    from pipeline.stages.config import Settings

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
        "--friction-mu",
        type=_friction_mu,
        metavar="MU",
        help="the ground's friction coefficient, the whole walk (params.mu_g; the friction "
        "cone of docs/MODEL.md D7) [1; default: the reading's, inf: no limit]",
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


def add_replay(command, common, model_arg) -> None:
    """The `flexwalk replay` command and its arguments."""
    p = command("replay", "re-run one walker of a dataset (bit for bit) with its trace")
    common(p)
    p.add_argument("results", help="a dataset directory written by `flexwalk sweep`")
    p.add_argument("walker_id", type=_nonneg_int, help="the walker's walker_id")
    p.add_argument("--json", action="store_true", help="print the replayed row as JSON")
    p.add_argument("--trace", default=None, help="write the walker's trace (.parquet)")
    p.add_argument("--plot", default=None, help="write a stick figure and knee plot")
    p.add_argument("--animate", default=None, help="write a stick-figure animation (.gif)")
    p.set_defaults(func=cmd_replay)
