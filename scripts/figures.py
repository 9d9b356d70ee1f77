"""`make figures`: the reference figures that README.md and docs/ show, regenerated into
docs/figures/ from a clean commit, with docs/figures/figures.json (the commit, the command
that made each figure, the date).

    .venv/bin/python scripts/figures.py [--allow-dirty] [--only NAME ...]

Generated reports (reports/*/index.html and their PNG/SVG) are not tracked in git: a sweep
writes them anew. The few figures the docs show are tracked here instead, each made by the
command recorded beside it, so a reader can rerun it. A dirty tree is refused: the recorded
commit must be the code that drew them. About ten minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # run as a script from any directory
OUT = ROOT / "docs" / "figures"
FW = [sys.executable, "-m", "pipeline.cli"]
# the sweeps behind the figures write here, never into the user's results/ or reports/
BUILD = "build/figures"


def _sweep(config: str, name: str, *extra: str) -> list[str]:
    return [
        *FW,
        "sweep",
        config,
        "--out",
        f"{BUILD}/results/{name}",
        "--report",
        f"{BUILD}/reports/{name}",
        "--quiet",
        "--overwrite",
        *extra,
    ]


# name in docs/figures -> (the command, the file it writes, relative to the repository)
FIGURES: dict[str, tuple[list[str], str]] = {
    "default_f50.png": (
        _sweep("configs/default.toml", "default"),
        f"{BUILD}/reports/default/f50.png",
    ),
    "default_gate.png": ([], f"{BUILD}/reports/default/gate.png"),  # the same run: the neural gate
    # the same run: the robustness maps, README's first figure
    "default_maps.png": ([], f"{BUILD}/reports/default/robustness_maps.png"),
    "friction_f50.png": (
        _sweep("configs/friction.toml", "friction"),
        f"{BUILD}/reports/friction/friction_f50.png",
    ),
    "friction_spike.png": (
        [sys.executable, "scripts/friction_spike.py", "--plot", f"{BUILD}/friction_spike.png"],
        f"{BUILD}/friction_spike.png",
    ),
    "paper_fig3a_b.png": (
        _sweep("configs/paper.toml", "paper-walking", "--model", "walking"),
        f"{BUILD}/reports/paper-walking/fig3a_b.png",
    ),
    "paper_fig3c_d.png": ([], f"{BUILD}/reports/paper-walking/fig3c_d.png"),  # the same run
    "paper-walking-paper_fig3a_b.png": (
        _sweep("configs/paper.toml", "paper-walking-paper", "--model", "walking-paper"),
        f"{BUILD}/reports/paper-walking-paper/fig3a_b.png",
    ),
    "survival.png": (
        _sweep("configs/survival.toml", "survival"),
        f"{BUILD}/reports/survival/survival.png",
    ),
    "rough_mfpt.png": (
        _sweep("configs/rough.toml", "rough"),
        f"{BUILD}/reports/rough/mfpt_survival.png",
    ),
    "prc.png": (_sweep("configs/prc.toml", "prc"), f"{BUILD}/reports/prc/prc.png"),
    "strategies.png": (
        _sweep("configs/strategies.toml", "strategies"),
        f"{BUILD}/reports/strategies/strategies.png",
    ),
    "autonomous_policy_push.png": (
        _sweep("configs/autonomous.toml", "autonomous"),
        f"{BUILD}/reports/autonomous/policy_push.png",
    ),
    "knee_speed_policy.png": (
        [
            *FW,
            "simulate",
            "--model",
            "walking",
            "--t-end",
            "22",
            "--force",
            "50",
            "--onset",
            "10.3",
            "--phi-c-policy",
            "speed",
            "--speed-gain",
            "1.2",
            "--plot",
            "docs/figures/knee_speed_policy.png",
        ],
        "docs/figures/knee_speed_policy.png",
    ),
    "knee_neural_speed.png": (
        [
            *FW,
            "simulate",
            "--model",
            "walking-neural-speed",
            "--t-end",
            "16",
            "--force",
            "80",
            "--onset",
            "10.3",
            "--plot",
            "docs/figures/knee_neural_speed.png",
        ],
        "docs/figures/knee_neural_speed.png",
    ),
    "neutral_bands.png": (
        [sys.executable, "scripts/neutral_bands.py"],
        "reports/neutral/bands.png",
    ),
    "cycle_band.png": ([sys.executable, "scripts/cycle_band.py"], "reports/cycle/band.png"),
    # the default report as a reader sees it (after default_f50.png's sweep): its top, and
    # the survival panels
    "report_default_top.png": (
        [
            sys.executable,
            "scripts/report_screenshot.py",
            f"{BUILD}/reports/default",
            "docs/figures/report_default_top.png",
        ],
        "docs/figures/report_default_top.png",
    ),
    "report_default_survival.png": (
        [
            sys.executable,
            "scripts/report_screenshot.py",
            f"{BUILD}/reports/default",
            "docs/figures/report_default_survival.png",
            "--section",
            "fig-survival",
            "--height",
            "1000",
        ],
        "docs/figures/report_default_survival.png",
    ),
}


def checked_commit(allow_dirty: bool) -> str:
    """The checkout's commit (`pipeline.stages.provenance.git_commit`, as every dataset records it); a tree
    with uncommitted changes is refused (exit 1) unless `allow_dirty`."""
    from pipeline.stages.provenance import git_commit

    commit = git_commit()
    if commit is None:
        sys.exit("figures: not a git checkout; the figures record the commit that drew them")
    if commit.endswith("-dirty") and not allow_dirty:
        sys.exit(
            "figures: the tree has uncommitted changes; commit them first (the figures "
            "record the commit that drew them), or pass --allow-dirty"
        )
    return commit


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--allow-dirty", action="store_true", help="record a -dirty commit")
    ap.add_argument("--only", nargs="*", default=None, help="these figures only")
    args = ap.parse_args(argv)
    commit = checked_commit(args.allow_dirty)
    OUT.mkdir(parents=True, exist_ok=True)
    index = OUT / "figures.json"
    meta = json.loads(index.read_text()) if index.is_file() else {}
    done: set[tuple[str, ...]] = set()
    for name, (cmd, made) in FIGURES.items():
        if args.only is not None and name not in args.only:
            continue
        if cmd and tuple(cmd) not in done:
            print("figures:", " ".join(cmd[1:] if cmd[0] == sys.executable else cmd), flush=True)
            subprocess.run(cmd, cwd=ROOT, check=True)
            done.add(tuple(cmd))
        src = ROOT / made
        if src != OUT / name:
            shutil.copyfile(src, OUT / name)
        run = cmd or next(
            c for c, m in FIGURES.values() if c and Path(m).parent == Path(made).parent
        )
        shown = [
            "flexwalk" if a == "pipeline.cli" else "python" if a == sys.executable else a
            for a in run
            if a != "-m"
        ]
        shown = shown[1:] if shown[:2] == ["python", "flexwalk"] else shown
        meta[name] = {
            "commit": commit,
            "command": " ".join(shown),
            "written": made,
            "date": dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        }
    index.write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
