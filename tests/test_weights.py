"""The network's weights are kernel inputs: a new weight value compiles nothing, and
`weights."i->j"` is a per-walker sweep axis, bitwise equal to separate readings."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest

from kernels import taichi_backend as tb
from kernels.params import WEIGHT_PATTERN, load_reading, reading_names, weight_pattern
from pipeline.cli import main
from pipeline.stages import store

ROOT = __import__("pathlib").Path(__file__).resolve().parent.parent
NEURAL = (ROOT / "kernels" / "models" / "walking-neural.toml").read_text()
VALUES = (0.3, 0.5, 0.7)


def _reading_with(tmp_path, w: float):
    text = re.sub(r'^"1->14" = .*$', f'"1->14" = {w!r}', NEURAL, flags=re.M)
    text = text.replace('name = "walking-neural"', f'name = "wn-{w:g}"')
    p = tmp_path / f"wn-{w:g}.toml"
    p.write_text(text)
    return p


def test_every_shipped_connection_is_in_the_kernels_pattern():
    for n in reading_names():
        assert weight_pattern(load_reading(n).weights) == WEIGHT_PATTERN, n


def test_a_new_weight_value_reuses_the_compiled_kernel(tmp_path, ti_backend):
    base = load_reading("walking-neural")
    k0 = tb.kernel(base)
    before = len(tb._kernels)
    other = load_reading(_reading_with(tmp_path, 0.5013))
    assert other.weights != base.weights
    assert tb.kernel(other) is k0 and len(tb._kernels) == before


SWEEP = """
[sweep]
name = "w"
model = "{model}"
[axes]
force_N = [0.0, 60.0]
onset_phase = [0.0, 0.5]
{extra}
[settings]
horizon_s = 3.0
warmup_s = 6.0
chunk_size = 16
fig3_traces = false
"""


def test_per_walker_weights_equal_separate_readings_bit_for_bit(tmp_path, ti_backend):
    """One kernel call with three walkers' own weights (rows: parameters, then the weights
    over the pattern) gives bitwise the three separate readings' runs from the same start."""
    from kernels import batch
    from kernels.params import weight_vector

    base = load_reading("walking-neural")
    pattern = weight_pattern(base.weights)
    s, d = batch.initial(base, len(VALUES))
    e = batch.exp_rows(len(VALUES))
    rows = []
    for w in VALUES:
        r = load_reading(_reading_with(tmp_path, w))
        rows.append(np.r_[r.params.vector(), weight_vector(r.weights, pattern)])
    n = int(round(1.5 / 5e-4))
    s1, d1, _ = ti_backend.simulate(base, s, np.array(rows), e, d, n, 5e-4)
    for k, w in enumerate(VALUES):
        r = load_reading(_reading_with(tmp_path, w))
        s2, d2, _ = ti_backend.simulate(
            r, s[k : k + 1], batch.param_rows(r, 1), e[:1], d[:1], n, 5e-4
        )
        assert np.array_equal(s1[k], s2[0]) and np.array_equal(d1[k], d2[0], equal_nan=True), w
    assert not np.array_equal(s1[0], s1[2])  # the weight matters


def test_a_weight_axis_sweeps_from_the_onset_and_replays(tmp_path, ti_backend):
    """`weights."1->14"` over three values in one sweep: like a params.* axis it applies from
    each walker's onset (the warm-up is the reading's). At the reading's own value (0.5) the
    walkers are bitwise the sweep without the axis; the others differ; a walker replays."""
    cfg = tmp_path / "axis.toml"
    extra = 'weights."1->14" = [' + ", ".join(map(str, VALUES)) + "]"
    cfg.write_text(SWEEP.format(model="walking-neural", extra=extra))
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "axis"), "--quiet"]) == 0
    swept = store.read_dataset(tmp_path / "axis")
    assert sorted(swept["weights.1->14"].unique()) == list(VALUES)
    plain = tmp_path / "plain.toml"
    plain.write_text(SWEEP.format(model="walking-neural", extra=""))
    assert main(["sweep", str(plain), "--out", str(tmp_path / "plain"), "--quiet"]) == 0
    ref = store.read_dataset(tmp_path / "plain")
    col = [c for c in ref.columns if c != "walker_id"]
    mine = swept[swept["weights.1->14"] == 0.5].reset_index(drop=True)
    pd.testing.assert_frame_equal(mine[col], ref[col], check_exact=True)
    by_w = swept.groupby("weights.1->14").distance_m.apply(tuple)
    assert len(set(by_w)) == 3
    for wid in swept[swept["weights.1->14"] != 0.5].walker_id:
        assert main(["replay", str(tmp_path / "axis"), str(int(wid)), "--json"]) == 0


@pytest.mark.parametrize(
    "axes, msg",
    [
        ('weights."3->14" = [0.5]', r"axes\.weights\.3->14: 3->14: not a connection"),
        ('weights."1-14" = [0.5]', r'reads weights\."i->j"'),
    ],
)
def test_a_bad_weight_axis_names_the_field(tmp_path, capsys, axes, msg):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(f"[axes]\nforce_N = [0.0]\n{axes}\n")
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert re.search(msg, err) and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_simulate_takes_a_weight(capsys):
    run = ["simulate", "--model", "walking-neural", "--onset", "1", "--t-end", "3", "--json"]
    assert main([*run, "--weight", "1->14=0.7"]) == 0
    a = capsys.readouterr().out
    assert '"weights.1->14": 0.7' in a
    assert main(run) == 0
    assert a != capsys.readouterr().out
    assert main(["simulate", "--weight", "2->15=1"]) == 2
    assert "not a connection" in capsys.readouterr().err
    assert len(WEIGHT_PATTERN) == 30
