"""End to end: an adaptive sweep and its resume, and the Fig. 3 walkers reaching the report."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from pipeline.cli import main
from pipeline.stages import store
from tests.digest import rows_digest

ROOT = Path(__file__).resolve().parent.parent

ADAPTIVE = """
[sweep]
name = "adaptive-tiny"
model = "walking"
sampling = "adaptive"
[axes]
force_N = { min = -160.0, max = 160.0 }
onset_phase = { count = 2 }
phi_m = ["0.05pi", "0pi"]
[adaptive]
target_halfwidth_N = 2.0
initial_forces = 3
forces_per_round = 2
max_rounds = 3
[settings]
horizon_s = 3.0
warmup_s = 6.0
fig3_traces = false
"""


def test_an_adaptive_sweep_runs_rounds_and_resumes_bit_for_bit(tmp_path, capsys):
    cfg = tmp_path / "a.toml"
    cfg.write_text(ADAPTIVE)
    out = tmp_path / "out"
    assert main(["sweep", str(cfg), "--out", str(out), "--threads", "2"]) == 0
    full = store.read_dataset(out)
    man = json.loads((out / "_manifest.json").read_text())
    rounds = sorted(man["done"])
    assert len(rounds) >= 2  # round 0 and at least one refinement
    # later rounds put their forces between earlier ones: not a grid of round 0
    r0 = set(pd.read_parquet(out / store.part_name(0)).force_N.abs())
    later = set(full.force_N.abs()) - r0
    assert later and all(0 < f < 160 for f in later)
    assert full.walker_id.is_unique and full.walker_id.tolist() == list(range(len(full)))
    # kill the last round: the resume replays the done rounds from their parts, reruns it
    last = rounds[-1]
    kept = {r: (out / store.part_name(r)).read_bytes() for r in rounds[:-1]}
    (out / store.part_name(last)).unlink()
    man["done"] = rounds[:-1]
    man.get("parts", {}).pop(str(last), None)
    (out / "_manifest.json").write_text(json.dumps(man))
    capsys.readouterr()
    assert main(["sweep", str(cfg), "--out", str(out), "--threads", "2"]) == 0
    assert f"round {last}" in capsys.readouterr().out
    again = store.read_dataset(out)
    assert rows_digest(again) == rows_digest(full)
    for r, data in kept.items():  # replayed from their parts, not run (nor written) again
        assert (out / store.part_name(r)).read_bytes() == data
    assert (out / store.part_name(last)).is_file()


def test_the_fig3_walkers_reach_the_report(tmp_path):
    out, rep = tmp_path / "o", tmp_path / "r"
    assert (
        main(
            [
                "sweep",
                str(ROOT / "configs" / "smoke.toml"),
                "--out",
                str(out),
                "--quiet",
                "--threads",
                "2",
                "--report",
                str(rep),
            ]
        )
        == 0
    )
    tr = store.read_fig3(out)
    assert tr is not None
    walkers = tr.groupby(["panel", "modulated"]).size()
    assert len(walkers) == 4  # forward and backward, each unmodulated and modulated
    assert set(tr.panel) == {"a_b", "c_d"}
    fw = tr[tr.panel == "a_b"]
    assert (fw.force_N > 0).all() and (tr[tr.panel == "c_d"].force_N < 0).all()
    assert set(fw[fw.modulated].phi_m_rad.round(12)) == {0.0}
    page = (rep / "index.html").read_text()
    for fig in ("fig3a_b", "fig3c_d"):
        name = next(p.name for p in rep.glob(f"{fig}*.png"))
        assert f"src='{name}'" in page and (rep / name).stat().st_size > 5000
    # the boundary walkers: traced by the sweep from their own rows, drawn by the report
    strips = store.read_boundary(out)
    assert strips is not None and strips.walker_id.nunique() >= 2
    rows = store.read_dataset(out).set_index("walker_id")
    for wid, g in strips.groupby("walker_id"):
        r = rows.loc[wid]
        assert str(r.outcome) == g.outcome.iloc[0] and float(r.force_N) == g.force_N.iloc[0]
        assert g.t_s.min() == pytest.approx(float(r.onset_s) - 0.5, abs=0.01)  # from 0.5 s before
    assert set(strips.outcome) >= {"walking"} and len(set(strips.outcome)) >= 2
    assert "src='boundary_strips.png'" in page and "id='boundary'" in page
    # the posture gate at work: drawn from the unmodulated Fig. 3 walker
    assert "src='gate.png'" in page and "The posture gate at work, walking-neural" in page
    # the default is the paper's model, and the page says which controller it shows
    assert "model walking-neural. walking-neural: the posture gate is neural" in page
    assert "the neural gate is the one this reading uses" in page
