"""The backend contract: what the pipeline may ask of an integrator of the model.

Two backends implement it: `kernels.taichi_backend.TaichiBackend` (the compiled, SIMD,
parallel kernel) and `kernels.reference.ReferenceBackend` (NumPy float64, the oracle). The
pipeline only ever talks to a `Backend`; `kernels.registry.make_backend` rebuilds one from its
`BackendSpec` in a worker process, so the architecture and lane count travel with the work.

Shapes (N walkers): states (N, `layout.N_STATE`), discrete states (N, `layout.N_DISC`),
parameters (N, len(`params.PARAM_NAMES`)) or one row broadcast, experiment inputs
(N, len(`layout.EXP_NAMES`)) or one row. Units: SI (s, m, rad, N), as in `layout`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .params import Reading


@dataclass(frozen=True)
class BackendSpec:
    """Everything needed to rebuild a backend in another process."""

    kind: str = "taichi"  # "taichi" | "numpy"
    arch: str = "cpu"  # taichi: cpu | cuda | vulkan | metal
    threads: int | None = None  # CPU threads (taichi), None: all
    lanes: int | None = None  # taichi: walkers per SIMD group, None: the arch's default
    precision: str = "f64"  # taichi: "f64" (always, but for the benchmark's float32 lever)


@runtime_checkable
class Backend(Protocol):
    """An integrator of the model: RK4 at a fixed step, events once per step."""

    spec: BackendSpec

    def simulate(
        self,
        reading: Reading,
        states: np.ndarray,
        params: np.ndarray,
        exp: np.ndarray,
        disc: np.ndarray,
        n_steps: int,
        dt: float,
        *,
        h_fall: float = 0.5,
        trace_every: int = 0,
        n_trace: int = 0,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Advance every walker `n_steps` steps of `dt` (s); fallen or diverged walkers freeze.

        `h_fall` (m): a hip below it is a fall, checked every step in the kernel so that a
        fallen walker stops costing time. Returns (states, discrete states, trace); the trace
        has shape (min(N, n_trace), ceil(n_steps / trace_every), `layout.NX`) packed rows,
        sampled before every `trace_every`-th step, NaN after the walker's first dead state,
        and is None unless both `trace_every` and `n_trace` are > 0.
        """
        ...

    def derivative(
        self,
        reading: Reading,
        states: np.ndarray,
        t: float,
        params: np.ndarray,
        exp: np.ndarray,
        disc: np.ndarray,
    ) -> np.ndarray:
        """ds/dt (N, N_STATE) at time `t` (s), discrete state held fixed."""
        ...
