"""The φ_c policies are blocks (`kernels.blocks.policy`): a new one is one `Policy` in one
module, its kernel code its index among the axis's choices, and no policy's name is written
outside its block. A toy third policy (the window's φ_c plus a constant offset) runs in the
NumPy reference kernel without any other file changed."""

from __future__ import annotations

import ast
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from kernels import batch, control, layout
from kernels.blocks import Block, policy
from kernels.params import load_reading
from kernels.reference import simulate

ROOT = Path(__file__).resolve().parents[1]
OFFSET = 0.05  # rad, the toy policy's offset on the window policy's φ_c


def _toy_phi_c(t, e, p, d, ex, dx):
    return policy.window_phi_c(t, e, p, d, ex, dx) + OFFSET


TOY = policy.Policy(
    "offset", "the window's phi_c + 0.05 rad", Block("policy: offset", "a toy"), _toy_phi_c
)


def _run(reading, n_steps: int, **exp) -> tuple[np.ndarray, np.ndarray]:
    s, d = batch.initial(reading, 1)
    e = batch.exp_rows(1, **exp)
    p = batch.param_rows(reading, 1)
    s1, d1, _ = simulate(reading, s, p, e, d, n_steps, 5e-4)
    return s1, d1


def test_a_toy_third_policy_runs_as_its_block_says(monkeypatch):
    """With the toy registered as the third policy (code 2), a walker that runs it from t = 0
    is bit for bit the window-policy walker whose φ_normal and φ_m are both 0.05 rad
    higher, and differs from the plain window walker: `control.phi_c` dispatches on the
    code, and nothing else needed to know."""
    monkeypatch.setattr(policy, "POLICIES", (*policy.POLICIES, TOY))
    r = load_reading("walking-neural")
    pm, n = 0.03 * np.pi, 400  # 0.2 s from the start at touchdown, the gate open
    toy = _run(r, n, policy=2.0, onset=0.0, phi_m=pm, window=0.3)
    shifted = replace(r, params=replace(r.params, phi_normal=r.params.phi_normal + OFFSET))
    twin = _run(shifted, n, policy=0.0, onset=0.0, phi_m=pm + OFFSET, window=0.3)
    plain = _run(r, n, policy=0.0, onset=0.0, phi_m=pm, window=0.3)
    # the speed block's command slot is the only row that reads phi_normal itself
    same = [k for n, k in layout.D.items() if n not in {m for m, _ in policy.SPEED.slots}]
    assert np.array_equal(toy[0], twin[0]) and np.array_equal(toy[1][:, same], twin[1][:, same])
    assert not np.array_equal(toy[0], plain[0])
    # the dispatch: each code gets its own policy's φ_c from onset on, the window's before
    e = list(batch.exp_rows(1, policy=2.0, onset=1.0, phi_m=pm, window=0.3)[0])
    pv = r.params
    d = list(layout.initial_discrete(0.0))
    assert control.phi_c(1.1, e, pv, d) == pytest.approx(pm + OFFSET)
    assert control.phi_c(0.5, e, pv, d) == pytest.approx(pv.phi_normal)


def _string_constants(path: Path) -> list[str]:
    tree = ast.parse(path.read_text())
    return [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and n.value == "speed"]


def test_no_policy_name_is_written_outside_its_block():
    """The speed policy's name is a string in its block alone: the axis's choices, the
    kernel's code and every tool's test of a policy come from the block."""
    owners = {ROOT / "kernels" / "blocks" / "policy.py"}
    found = [
        str(f.relative_to(ROOT))
        for d in ("kernels", "pipeline")
        for f in sorted((ROOT / d).rglob("*.py"))
        if f not in owners and _string_constants(f)
    ]
    assert found == []


def test_the_axis_choices_are_the_policies_and_their_codes_their_indices():
    from pipeline import scenario
    from pipeline.axes import POLICY

    assert POLICY.choices == policy.names() and POLICY.default == policy.POLICIES[0].name
    cols = scenario.walker_columns({POLICY.name: list(policy.names())}, len(policy.names()))
    got = scenario.derived_inputs(cols, np.zeros(len(policy.names())))["policy"]
    assert got.tolist() == list(range(len(policy.names())))


def test_the_layout_is_the_blocks_concatenated():
    """Every experiment input and discrete slot is declared by exactly one block, and the
    rows hold nothing a block does not declare."""
    inputs = [i.name for b in layout.BLOCKS for i in b.inputs]
    assert tuple(inputs) == layout.EXP_NAMES[: layout.N_EXP_WALKER]
    slots = [n for b in layout.BLOCKS for n, _ in b.slots]
    assert tuple(slots) == layout.GLOBAL_SLOTS
    assert set(layout.SETTLE_DISC) == {n for b in layout.BLOCKS for n in b.settle}
    assert [b.name for b in layout.BLOCKS].count("policy: speed") == 1
    with pytest.raises(AssertionError, match="declared by two blocks"):
        from kernels.blocks import concat

        concat((policy.SPEED, policy.SPEED), "inputs")


def test_the_described_body_names_the_rows_views():
    """The state row is the body's coordinates (then their rates and the neurons), and the
    semantic views read the columns the description names: the hip, each leg's thigh,
    shank and knee, and the posture neurons gating each knee (Eq. 2's 13, 14 and 15, 16)."""
    from kernels.blocks.biped import BIPED

    rows = np.random.default_rng(0).normal(size=(3, layout.NX))
    v = layout.PackedView(rows)
    assert layout.Q_NAMES == BIPED.q_names and layout.N_BODY == 6
    assert np.array_equal(v.hip_x, rows[:, 0]) and np.array_equal(v.hip_height, rows[:, 1])
    assert np.array_equal(v.hip_vx, rows[:, layout.N_BODY])
    assert np.array_equal(v.knee("a"), rows[:, 2] - rows[:, 3]) and np.array_equal(
        v.knee_b, v.knee("b")
    )
    assert np.array_equal(v.knee("b"), rows[:, 4] - rows[:, 5])
    u13, u14 = v.posture("a")
    assert np.array_equal(u13, rows[:, layout.U0 + 12]) and np.array_equal(u14, v.u14)
    assert BIPED.joint_coords == ("x3", "x4", "x5", "x6")
    with pytest.raises(KeyError, match="no leg 'c'"):
        v.knee("c")
