"""The batched Taichi kernel: one parallel loop over walkers, each with its own RK4 loop.

The kernel traces the backend-neutral `equations` (the same code the NumPy reference runs)
into one compiled function per (variant, wiring). Arrays are passed as ndarrays, so one
compiled kernel serves every batch size. Precision is float64 with ``fast_math`` off.

`init` is the only place ``ti.init`` is called; call it once per process.
"""

import warnings
from typing import Any

import numpy as np

from . import equations as eq
from .params import N_STATE, PARAM_NAMES, Reading, Variant

NX = N_STATE + eq.N_DISC
NP = len(PARAM_NAMES)
NE = len(eq.EXP_NAMES)
_FALLEN = N_STATE + eq.D["fallen"]
_DIVERGED = N_STATE + eq.D["diverged"]

_state: dict[str, Any] = {"arch": None, "fp": "f64"}
_kernels: dict[Any, Any] = {}

ARCHES = ("cpu", "cuda", "vulkan", "metal")


class BackendError(RuntimeError):
    """The requested Taichi backend cannot be used."""


def init(
    arch: str = "cpu",
    threads: int | None = None,
    offline_cache: bool = True,
    precision: str = "f64",
) -> None:
    """Start Taichi once per process: float64, fast_math off, `threads` CPU threads.

    `precision="f32"` builds every kernel in float32 instead; it exists for the benchmark's
    float32 lever (it did not pay, see docs/PERFORMANCE.md) and is not offered by the CLI.
    """
    if _state["arch"] is not None:
        if (_state["arch"], _state["fp"]) != (arch, precision):
            raise BackendError(
                f"taichi already started on {_state['arch']}/{_state['fp']}, not {arch}/{precision}"
            )
        return
    if arch not in ARCHES:
        raise BackendError(f"--arch: must be one of {ARCHES}, got {arch!r}")
    if precision not in ("f64", "f32"):
        raise BackendError(f"precision: must be 'f64' or 'f32', got {precision!r}")
    import taichi as ti

    kw: dict[str, Any] = {
        "default_fp": getattr(ti, precision),
        "fast_math": False,
        "offline_cache": offline_cache,
        "log_level": ti.WARN,
        "unrolling_limit": 0,
    }
    if threads:
        kw["cpu_max_num_threads"] = int(threads)
    ti.init(arch=getattr(ti, arch), **kw)
    got = ti.lang.impl.current_cfg().arch
    if arch != "cpu" and got == ti.cpu:
        raise BackendError(f"--arch {arch}: backend not available on this machine")
    _state["arch"] = arch
    _state["fp"] = precision


def _step_fn(variant: Variant, weights):
    def fn(x: list, pv: list, ev: list, dt, h_fall) -> list:
        p = eq.ParamView(pv)
        s, d = eq.full_step(x[:N_STATE], x[N_STATE:], dt, p, ev, variant, weights, h_fall)
        return list(s) + list(d)

    return fn


def _build(variant: Variant, weights):
    import taichi as ti

    step = _step_fn(variant, weights)
    fp = getattr(ti, _state["fp"])
    nd2 = ti.types.ndarray(dtype=fp, ndim=2)
    nd3 = ti.types.ndarray(dtype=fp, ndim=3)

    @ti.kernel
    def run(
        xs: nd2,
        prm: nd2,
        ex: nd2,
        n_steps: ti.i32,
        dt: fp,
        h_fall: fp,
        tr: nd3,
        tr_every: ti.i32,
        stride: ti.i32,
    ):
        # Taichi's CPU backend runs a range-for of fewer than ~1024 items on one thread;
        # spreading the walkers over a longer range (every `stride`-th item) keeps small
        # batches parallel.
        for j in range(xs.shape[0] * stride):
            if j % stride == 0:
                i = j // stride
                x = ti.Vector([xs[i, k] for k in ti.static(range(NX))])
                pv = ti.Vector([prm[i, k] for k in ti.static(range(NP))])
                ev = ti.Vector([ex[i, k] for k in ti.static(range(NE))])
                for it in range(n_steps):
                    if i < tr.shape[0] and it % tr_every == 0:
                        for k in ti.static(range(NX)):
                            tr[i, it // tr_every, k] = x[k]
                    if x[_FALLEN] + x[_DIVERGED] > 0.5:
                        break
                    x = ti.Vector(
                        step(
                            [x[k] for k in ti.static(range(NX))],
                            [pv[k] for k in ti.static(range(NP))],
                            [ev[k] for k in ti.static(range(NE))],
                            dt,
                            h_fall,
                        )
                    )
                for k in ti.static(range(NX)):
                    xs[i, k] = x[k]

    return run


def kernel(reading: Reading):
    """The compiled batch kernel for `reading`'s variant and wiring (cached)."""
    key = (reading.variant, reading.weights)
    if key not in _kernels:
        if _state["arch"] is None:
            init()
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*non-taichi function.*")
            warnings.filterwarnings("ignore", message=".*are not suggested.*")
            _kernels[key] = _build(reading.variant, reading.weights)
    return _kernels[key]


def simulate(
    reading: Reading,
    states: np.ndarray,
    params: np.ndarray,
    exp: np.ndarray,
    disc: np.ndarray,
    n_steps: int,
    dt: float,
    h_fall: float = 0.5,
    trace_every: int = 0,
    n_trace: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Integrate a batch in Taichi; same contract as `reference.simulate`.

    The trace (first `n_trace` walkers, every `trace_every` steps) holds NaN after a fall.
    """
    n = states.shape[0]
    fp = np.float32 if _state["fp"] == "f32" else np.float64
    xs = np.ascontiguousarray(np.concatenate([states, disc], axis=1), dtype=fp)
    prm = np.ascontiguousarray(np.broadcast_to(params, (n, NP)), dtype=fp)
    ex = np.ascontiguousarray(np.broadcast_to(exp, (n, NE)), dtype=fp)
    every = max(1, int(trace_every))
    n_tr = min(n, int(n_trace)) if trace_every else 0
    n_samp = (n_steps + every - 1) // every if n_tr else 1
    tr = np.full((n_tr, n_samp, NX), np.nan, dtype=fp)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*non-taichi function.*")
        stride = max(1, -(-1024 // max(n, 1))) if _state["arch"] == "cpu" else 1
        kernel(reading)(xs, prm, ex, int(n_steps), float(dt), float(h_fall), tr, every, stride)
    xs = xs.astype(np.float64, copy=False)
    tr = tr.astype(np.float64, copy=False)
    return xs[:, :N_STATE].copy(), xs[:, N_STATE:].copy(), (tr if n_tr else None)


def derivative(
    reading: Reading,
    states: np.ndarray,
    t: float,
    params: np.ndarray,
    exp: np.ndarray,
    disc: np.ndarray,
) -> np.ndarray:
    """ds/dt evaluated by a Taichi kernel (block solve), for comparison with the reference."""
    import taichi as ti

    key = ("rhs", reading.variant, reading.weights)
    if key not in _kernels:
        if _state["arch"] is None:
            init()
        variant, weights = reading.variant, reading.weights
        nd2 = ti.types.ndarray(dtype=ti.f64, ndim=2)

        def f(s, pv, ev, dv, t):
            return eq.rhs(s, t, eq.ParamView(pv), ev, dv, variant, weights)

        @ti.kernel
        def rhs_k(xs: nd2, prm: nd2, ex: nd2, dd: nd2, out: nd2, t: ti.f64):
            for i in range(xs.shape[0]):
                r = ti.Vector(
                    f(
                        [xs[i, k] for k in ti.static(range(N_STATE))],
                        [prm[i, k] for k in ti.static(range(NP))],
                        [ex[i, k] for k in ti.static(range(NE))],
                        [dd[i, k] for k in ti.static(range(eq.N_DISC))],
                        t,
                    )
                )
                for k in ti.static(range(N_STATE)):
                    out[i, k] = r[k]

        _kernels[key] = rhs_k
    n = states.shape[0]
    out = np.zeros((n, N_STATE))
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*non-taichi function.*")
        warnings.filterwarnings("ignore", message=".*are not suggested.*")
        _kernels[key](
            np.ascontiguousarray(states, dtype=np.float64),
            np.ascontiguousarray(np.broadcast_to(params, (n, NP)), dtype=np.float64),
            np.ascontiguousarray(np.broadcast_to(exp, (n, NE)), dtype=np.float64),
            np.ascontiguousarray(disc, dtype=np.float64),
            out,
            float(t),
        )
    return out
