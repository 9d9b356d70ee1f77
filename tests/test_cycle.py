"""The limit cycle and its Floquet multipliers (`pipeline.tools.cycle`, `pipeline.analysis.floquet`).

The estimator is checked on two systems with closed-form multipliers, then on the gait."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.linalg import expm

from kernels.layout import S
from kernels.params import load_reading
from pipeline.analysis.floquet import crossing, fit_multipliers, tangent_basis
from pipeline.tools.cycle import (
    BODY_COORDS,
    CYCLE_COORDS,
    POSTURE_COORDS,
    ReturnMap,
    inert_coordinates,
    limit_cycle,
    section_coords,
)

# --- a planar limit cycle: r' = a r (1 - r), theta' = w; on the section mu = exp(-a 2 pi / w)
A_RATE, OMEGA = 0.5, 2.0 * np.pi


def _planar_rhs(z: np.ndarray) -> np.ndarray:
    x, y = z[:, 0], z[:, 1]
    r = np.hypot(x, y)
    g = A_RATE * (1.0 - r)
    return np.stack([g * x - OMEGA * y, g * y + OMEGA * x], axis=1)


def _planar_return(z: np.ndarray, dt: float = 1e-3) -> np.ndarray:
    """Next downward crossing of y = 0 (at x < 0), after half a turn: RK4 samples and the
    same `crossing` interpolation the walker's section uses."""
    out = np.empty_like(z)
    n = int(1.6 / dt)
    traj = np.empty((n, len(z), 2))
    s = z.copy()
    for k in range(n):
        traj[k] = s
        k1 = _planar_rhs(s)
        k2 = _planar_rhs(s + 0.5 * dt * k1)
        k3 = _planar_rhs(s + 0.5 * dt * k2)
        k4 = _planar_rhs(s + dt * k3)
        s = s + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    for j in range(len(z)):
        i, a = crossing(traj[:, j, 1], int(0.5 / dt))
        out[j] = (1 - a) * traj[i, j] + a * traj[i + 1, j]
    return out


def test_planar_limit_cycle_multiplier():
    z0 = np.array([-1.0, 0.0])  # on the cycle and on the section
    m = fit_multipliers(
        _planar_return, z0, np.ones(2), grad=np.array([0.0, 1.0]), h=1e-3, n_pairs=8, n_boot=50
    )
    assert m.multipliers.shape == (1,)  # the flow direction is not a multiplier
    assert m.max_abs == pytest.approx(np.exp(-A_RATE * 2 * np.pi / OMEGA), rel=1e-4)


# --- a periodically forced linear damped oscillator: the stroboscopic map is affine, its
# multipliers exp(lambda T) a complex pair
ZETA, W0, W_FORCE = 0.1, 3.0, 2.0
T_FORCE = 2 * np.pi / W_FORCE
A_OSC = np.array([[0.0, 1.0], [-(W0**2), -2 * ZETA * W0]])


def _strobe(z: np.ndarray, jump: float = 0.0) -> np.ndarray:
    phi = expm(A_OSC * T_FORCE)
    out = z @ phi.T + np.array([0.3, -0.1])
    # jumps of +-jump/2 every 1e-3 (no mean slope), the way events on a fixed step grid
    # make a hybrid system's return map jump: the reason for random directions of moderate
    # length
    return out + jump * (np.floor(z / 1e-3) % 2 - 0.5)[:, ::-1]


def _exact_osc() -> np.ndarray:
    lam = -ZETA * W0 + 1j * W0 * np.sqrt(1 - ZETA**2)
    return np.exp(np.array([lam, np.conj(lam)]) * T_FORCE)


def test_forced_oscillator_complex_pair():
    m = fit_multipliers(_strobe, np.zeros(2), np.ones(2), grad=None, h=1e-2, n_boot=50)
    want = _exact_osc()
    got = m.multipliers
    assert sorted(got.imag) == pytest.approx(sorted(want.imag), abs=1e-9)
    assert got.real == pytest.approx(want.real, abs=1e-9)
    assert m.max_abs == pytest.approx(np.exp(-ZETA * W0 * T_FORCE), rel=1e-9)


def test_random_directions_average_out_grid_jumps():
    """With jumps of 1e-4 at a 1e-3 grid, many random directions of length 3e-2 recover the
    multipliers to 1e-2; one difference per axis at a small step does not."""
    rough = lambda z: _strobe(z, jump=1e-4)  # noqa: E731
    z0 = np.full(2, 3.7e-4)
    m = fit_multipliers(rough, z0, np.ones(2), h=3e-2, n_pairs=200, n_boot=100)
    assert m.max_abs == pytest.approx(np.exp(-ZETA * W0 * T_FORCE), abs=1e-2)
    lo, hi = m.max_abs_ci
    assert lo <= m.max_abs <= hi
    near = np.full(2, 1e-3 - 2e-6)  # next to a jump, as some state always is
    small = fit_multipliers(rough, near, np.ones(2), h=1e-5, n_pairs=2, n_boot=0)
    assert abs(small.max_abs - np.exp(-ZETA * W0 * T_FORCE)) > 0.1


def test_tangent_basis_is_orthonormal_and_normal_to_the_gradient():
    g = np.array([0.0, 2.0, -1.0, 0.5])
    b = tangent_basis(g, 4)
    assert b.shape == (4, 3)
    assert np.abs(b.T @ b - np.eye(3)).max() < 1e-12
    assert np.abs(g @ b).max() < 1e-12


# --- the gait
@pytest.fixture(scope="module")
def walking_cycle(ti_backend):
    return limit_cycle(load_reading("walking"), ti_backend)


def test_walking_cycle_is_stable(walking_cycle):
    c = walking_cycle
    n = len(CYCLE_COORDS) - len(POSTURE_COORDS) - 1  # the section removes one dimension
    assert len(c["floquet_multipliers"]) == n
    mods = np.hypot(*np.array(c["floquet_multipliers"]).T)
    assert mods.max() == pytest.approx(c["max_abs_multiplier"])
    assert c["max_abs_multiplier_ci95"][1] < 1.0  # every multiplier inside the unit circle
    assert 0.6 < c["period_s"] < 0.7 and 0.7 < c["stride_length_m"] < 0.85
    assert max(c["shooting_residual"]) < 1e-2  # back on itself after each stride
    assert set(c["section_state"]) == set(CYCLE_COORDS)


def test_posture_neurons_of_walking_are_inert_bitwise(ti_backend, walking_cycle):
    """The claim behind `inert_coordinates`: in `walking` (kinematic latch) even large
    perturbations of neurons 13-16 leave the body's return bitwise unchanged."""
    r = load_reading("walking")
    assert inert_coordinates(r) == list(POSTURE_COORDS)
    assert inert_coordinates(load_reading("walking-neural")) == []
    c = walking_cycle
    z0 = np.array([c["section_state"][n] for n in CYCLE_COORDS])
    from pipeline.stages.warmup import run_warmup

    w = run_warmup(r, ti_backend, c["dt_s"], 10.0, 0.5)
    fmap = ReturnMap(r, ti_backend, c["dt_s"], c["period_s"], w.snapshots[0])
    tmpl = fmap.flow(w.snapshots[:1])[0]
    fmap = ReturnMap(r, ti_backend, c["dt_s"], c["period_s"], tmpl)
    z0 = section_coords(tmpl[None])[0]
    z = np.tile(z0, (3, 1))
    idx = [CYCLE_COORDS.index(n) for n in POSTURE_COORDS]
    z[1, idx] += 0.5
    z[2, idx] -= 0.8
    out = fmap(z)
    body = [CYCLE_COORDS.index(n) for n in BODY_COORDS]
    assert np.array_equal(out[1, body], out[0, body])
    assert np.array_equal(out[2, body], out[0, body])
    assert not np.array_equal(out[1, idx], out[0, idx])  # the block itself did move
    assert tmpl[S["x1"]] > 0


def test_cycle_cli_json(capsys):
    from pipeline.cli import main

    rc = main(["cycle", "--threads", "2", "--pairs", "60", "--json"])
    assert rc == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for key in (
        "period_s",
        "stride_length_m",
        "floquet_multipliers",
        "max_abs_multiplier",
        "section_state",
    ):
        assert key in res
    assert all(len(m) == 2 for m in res["floquet_multipliers"])
    assert res["max_abs_multiplier"] < 1.0


def test_cycle_cli_bad_input(capsys):
    from pipeline.cli import main

    assert main(["cycle", "--pairs", "0"]) == 2
    assert "--pairs" in capsys.readouterr().err


def test_cycle_cli_continue_from_needs_a_target(capsys):
    from pipeline.cli import main

    assert main(["cycle", "--continue-from", "0.08pi"]) == 2
    assert "--continue-from: needs --phi-c" in capsys.readouterr().err
