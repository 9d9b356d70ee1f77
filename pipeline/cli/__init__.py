"""The `flexwalk` command line. Bad input exits with code 2 and a ``file: field: message``.

Modules: `common` (exit codes, argument types, shared helpers), `walkers` (simulate,
replay), `datasets` (sweep, report, info, compare, models), `studies` (calibrate, cycle,
neutral, bench); this module builds the parser and runs a command."""

from __future__ import annotations

import argparse
import re
import sys

from kernels.params import DEFAULT_READING
from kernels.taichi_backend import ARCHES
from kernels.validate import InputError
from pipeline import __version__
from pipeline.cli import datasets, studies, walkers
from pipeline.cli.common import (
    EXIT_FAILURE,
    EXIT_INTERRUPTED,
    EXIT_USAGE,
    UsageError,
    _HelpFormatter,
    _os_error,
    _posint,
)

__all__ = ["EXIT_FAILURE", "EXIT_INTERRUPTED", "EXIT_USAGE", "UsageError", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:

    fmt = _HelpFormatter
    ap = argparse.ArgumentParser(
        prog="flexwalk", description=(__doc__ or "").split("\n\n")[0], formatter_class=fmt
    )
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

    walkers.add_simulate(command, common, model_arg)
    datasets.add_sweep(command, common, model_arg)
    studies.add_calibrate(command, common, model_arg)
    datasets.add_report(command, common, model_arg)
    datasets.add_info(command, common, model_arg)
    datasets.add_compare(command, common, model_arg)
    datasets.add_models(command, common, model_arg)
    studies.add_cycle(command, common, model_arg)
    studies.add_neutral(command, common, model_arg)
    walkers.add_replay(command, common, model_arg)
    studies.add_bench(command, common, model_arg)
    studies.add_sensitivity(command, common, model_arg)
    return ap


_NEGATIVE = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")  # -1e-4, -.5, -3


def _glue_negatives(argv: list[str]) -> list[str]:
    """`--dt -1e-4` as `--dt=-1e-4`: argparse takes a negative number in scientific notation
    for an option, and would say 'expected one argument' instead of refusing the value."""
    out: list[str] = []
    for a in argv:
        prev = out[-1] if out else ""
        if _NEGATIVE.match(a) and prev.startswith("--") and "=" not in prev:
            out[-1] = f"{prev}={a}"
        else:
            out.append(a)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    try:
        args = ap.parse_args(_glue_negatives(sys.argv[1:] if argv is None else list(argv)))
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
        # deferred: loads pandas, pyarrow
        from pipeline.stages.store import Interrupted

        msg = Interrupted.last or "interrupted"
        print(f"flexwalk: {msg}", file=sys.stderr)
        return EXIT_INTERRUPTED
