"""The batched Taichi kernel: a parallel loop over work items, each advancing its walkers
`LANES` at a time as SIMD lanes (RK4, events and fall check once per step).

The kernel traces the backend-neutral `equations` (the same code the NumPy reference runs)
into one compiled function per (variant, wiring, lanes). Arrays are passed as ndarrays, so
one compiled kernel serves every batch size. Precision is float64 with ``fast_math`` off;
the lanes do not change a bit of the results (docs/PERFORMANCE.md, "The SIMD kernel").

`init` is the only place ``ti.init`` is called; call it once per process. The architecture
and precision are per process (a Taichi limit); the lane count is an argument of every call,
and `TaichiBackend` carries it (the `kernels.backend.Backend` contract).
"""

import contextlib
import os
import sys
import warnings
from typing import Any, no_type_check

import numpy as np

from . import batch
from . import equations as eq
from .backend import BackendSpec
from .layout import EXP_NAMES, MAX_STEPS, N_DISC, N_EXP_WALKER, N_STATE, NX, D
from .params import PARAM_NAMES, Reading, Variant, weight_pattern, weight_vector

NP = len(PARAM_NAMES)
NE = len(EXP_NAMES)
NEW = N_EXP_WALKER  # experiment inputs per walker; the rest (the section) come from a table
NS = NE - NEW
_FALLEN = N_STATE + D["fallen"]
_DIVERGED = N_STATE + D["diverged"]
_SETTLED = N_STATE + D["settled"]

LANES = 4  # walkers per SIMD group: 4 f64 lanes = one 256-bit vector (docs/PERFORMANCE.md)

_state: dict[str, Any] = {"arch": None, "fp": "f64"}  # what ti.init fixed in this process
_kernels: dict[Any, Any] = {}

ARCHES = ("cpu", "cuda", "vulkan", "metal")


class BackendError(RuntimeError):
    """The requested Taichi backend cannot be used."""


def _usable_threads(threads: int | None) -> int | None:
    """The thread count to start Taichi with: more than the machine's cores is warned about
    and cut to them; the core count itself is Taichi's default (None), so that it shares the
    default's compiled kernels (the offline cache is keyed on the thread count: another
    count compiles every kernel again, about 28 s against 2.4 s)."""
    cores = os.cpu_count() or 1
    if threads is None:
        return None
    if int(threads) > cores:
        print(
            f"flexwalk: warning: --threads {threads}: this machine has {cores} cores; "
            f"using {cores}",
            file=sys.stderr,
        )
        return None
    return None if int(threads) == cores else int(threads)


def init(
    arch: str = "cpu",
    threads: int | None = None,
    offline_cache: bool = True,
    precision: str = "f64",
) -> None:
    """Start Taichi once per process: float64, fast_math off, `threads` CPU threads.

    A second call with the same arch and precision is a no-op; another arch or precision
    is an error (Taichi cannot restart in one process).
    `precision="f32"` builds every kernel in float32 instead; it exists for the benchmark's
    float32 lever (faster, but its outcomes miss the agreement bar, see docs/PERFORMANCE.md)
    and is not offered by the CLI.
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
    if threads is not None and int(threads) < 1:
        raise BackendError(f"--threads: must be >= 1, got {threads}")
    threads = _usable_threads(threads)

    quiet = "TI_LOG_LEVEL" not in os.environ
    if quiet:  # no info line about the redirected stdout while Taichi is imported
        os.environ["TI_LOG_LEVEL"] = "warn"
    with contextlib.redirect_stdout(sys.stderr):  # Taichi's banner: stdout stays for data
        # deferred: loads taichi
        import taichi as ti
    if quiet:
        del os.environ["TI_LOG_LEVEL"]
    kw: dict[str, Any] = {
        "default_fp": getattr(ti, precision),
        "fast_math": False,
        "offline_cache": offline_cache,
        "log_level": ti.WARN,
        "unrolling_limit": 0,
    }
    if threads:
        kw["cpu_max_num_threads"] = int(threads)
    with contextlib.redirect_stdout(sys.stderr):
        ti.init(arch=getattr(ti, arch), **kw)
    got = ti.lang.impl.current_cfg().arch
    if arch != "cpu" and got == ti.cpu:
        raise BackendError(f"--arch {arch}: backend not available on this machine")
    _state["arch"] = arch
    _state["fp"] = precision


def default_lanes(arch: str) -> int:
    """`LANES` on the CPU; 1 on a GPU, where every thread already is a lane."""
    return LANES if arch == "cpu" else 1


def _lanes(lanes: int | None) -> int:
    w = default_lanes(_state["arch"] or "cpu") if lanes is None else int(lanes)
    if w < 1:
        raise BackendError(f"lanes: must be >= 1, got {lanes!r}")
    return w


def _runtime_weights(wv: list, pattern) -> tuple:
    """(from, to, weight) over `pattern`, the weights `wv` a kernel input (one value per
    connection for the whole call, `weight_vector`), not compiled constants."""
    return tuple((i, j, wv[k]) for k, (i, j) in enumerate(pattern))


def _step_fn(variant: Variant, pattern):
    def fn(x: list, pv: list, ev: list, dt, h_fall, wv: list) -> list:
        p = eq.ParamView(pv)
        c = eq.Ctx(p, ev, variant, _runtime_weights(wv, pattern))
        s, d = eq.full_step(x[:N_STATE], x[N_STATE:], dt, c, h_fall)
        return list(s) + list(d)

    return fn


def _build(variant: Variant, pattern, lanes: int):
    # deferred: loads taichi
    import taichi as ti

    step = _step_fn(variant, pattern)
    NW = len(pattern)  # the weights over the pattern: one per call, uniform over walkers
    fp = getattr(ti, _state["fp"])
    nd1 = ti.types.ndarray(dtype=fp, ndim=1)
    nd2 = ti.types.ndarray(dtype=fp, ndim=2)
    nd3 = ti.types.ndarray(dtype=fp, ndim=3)
    ndi = ti.types.ndarray(dtype=ti.i32, ndim=1)
    W = lanes

    # Taichi DSL: its annotations are Taichi types, its body is not Python's semantics
    @ti.kernel
    @no_type_check
    def run(
        xs: nd2,
        ex: nd2,
        n_steps: ti.i32,
        dt: fp,
        h_fall: fp,
        tr: nd3,
        tr_every: ti.i32,
        per_item: ti.i32,
        stride: ti.i32,
        wts: nd1,
        ptab: nd2,
        pidx: ndi,
        stab: nd2,
        sidx: ndi,
    ):
        # One parallel item owns `per_item` consecutive walkers and advances W of them at a
        # time, as SIMD lanes: their states live in local arrays (index k * W + lane), and the
        # inner loop over lanes has no call and no branch, so LLVM's loop vectorizer turns it
        # into vector code. A lane whose walker has fallen or finished is refilled with the
        # item's next walker, so fallen walkers cost nothing. Lane arithmetic is IEEE-exact:
        # results equal one walker at a time, bit for bit.
        # Taichi's CPU backend runs a range-for of fewer than ~1024 items on one thread;
        # spreading the items over a longer range (every `stride`-th one) keeps them parallel.
        n = xs.shape[0]
        for j in range((n + per_item - 1) // per_item * stride):
            if j % stride == 0:
                first = j // stride * per_item
                end = ti.min(first + per_item, n)
                st = ti.Vector.zero(fp, NX * W)
                pa = ti.Vector.zero(fp, NP * W)
                ea = ti.Vector.zero(fp, NE * W)
                wv = [wts[k] for k in ti.static(range(NW))]  # uniform: loaded once per item
                walker = ti.Vector.zero(ti.i32, W)  # lane -> walker index, -1: idle
                count = ti.Vector.zero(ti.i32, W)  # steps taken by the lane's walker
                done = ti.Vector.zero(ti.i32, W)  # it was dead or finished at its last step
                nxt = first
                active = 0
                for w in range(W):
                    walker[w] = -1
                    done[w] = 1
                while True:
                    for w in range(W):  # retire finished walkers, (re)fill their lanes
                        if done[w] == 1:
                            if walker[w] >= 0:
                                for k in ti.static(range(NX)):
                                    xs[walker[w], k] = st[k * W + w]
                                walker[w] = -1
                                active -= 1
                            if nxt < end:
                                for k in ti.static(range(NX)):
                                    st[k * W + w] = xs[nxt, k]
                                pi, si = pidx[nxt], sidx[nxt]  # its rows of the tables
                                for k in ti.static(range(NP)):
                                    pa[k * W + w] = ptab[pi, k]
                                for k in ti.static(range(NEW)):
                                    ea[k * W + w] = ex[nxt, k]
                                for k in ti.static(range(NS)):
                                    ea[(NEW + k) * W + w] = stab[si, k]
                                walker[w] = nxt
                                count[w] = 0
                                done[w] = 0
                                nxt += 1
                                active += 1
                    if active == 0:
                        break
                    retired = 0
                    while retired == 0:  # no stores to pa/ea in here: LLVM hoists their use
                        if first < tr.shape[0]:  # a trace ends with the walker's first dead state
                            for w in range(W):
                                i, c = walker[w], count[w]
                                if 0 <= i < tr.shape[0] and c < n_steps and c % tr_every == 0:
                                    for k in ti.static(range(NX)):
                                        tr[i, c // tr_every, k] = st[k * W + w]
                        for w in range(W):  # the SIMD loop
                            x = [st[k * W + w] for k in ti.static(range(NX))]
                            dead = (x[_FALLEN] + x[_DIVERGED] + x[_SETTLED] > 0.5) | (walker[w] < 0)
                            dead = dead | (count[w] >= n_steps)
                            y = step(
                                x,
                                [pa[k * W + w] for k in ti.static(range(NP))],
                                [ea[k * W + w] for k in ti.static(range(NE))],
                                dt,
                                h_fall,
                                wv,
                            )
                            for k in ti.static(range(NX)):
                                st[k * W + w] = ti.select(dead, x[k], y[k])
                            count[w] += ti.select(dead, 0, 1)
                            fin = dead | (count[w] >= n_steps)
                            done[w] = ti.select(fin, 1, 0)
                            retired += ti.select(fin & (walker[w] >= 0), 1, 0)

    return run


def kernel(reading: Reading, lanes: int = LANES):
    """The compiled batch kernel for `reading`'s variant, its connection pattern (not the
    weights' values: those are inputs) and `lanes` (cached)."""
    if _state["arch"] is None:
        init()
    key = (reading.variant, weight_pattern(reading.weights), lanes)
    if key not in _kernels:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*non-taichi function.*")
            warnings.filterwarnings("ignore", message=".*are not suggested.*")
            _kernels[key] = _build(reading.variant, key[1], lanes)
    return _kernels[key]


def _with_weights(reading: Reading, params: np.ndarray, n: int) -> np.ndarray:
    """Each walker's row: its parameters, then its weights over the reading's pattern (the
    reading's own, unless `params` already holds them after the parameters)."""
    pattern = weight_pattern(reading.weights)
    params = np.asarray(params, dtype=float)
    if params.shape[-1] == NP + len(pattern):
        return np.broadcast_to(params, (n, NP + len(pattern)))
    p = np.broadcast_to(params, (n, NP))
    w = np.broadcast_to(weight_vector(reading.weights, pattern), (n, len(pattern)))
    return np.concatenate([p, w], axis=1)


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
    per_item: int | None = None,
    lanes: int | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Integrate a batch in Taichi; the `kernels.backend.Backend.simulate` contract.

    The trace (first `n_trace` walkers, every `trace_every` steps) holds NaN after a fall.
    `per_item` (walkers per parallel work item) and `lanes` (walkers per SIMD group, default
    `default_lanes`) only schedule the work; the results do not depend on them, bit for bit.
    """
    if not 0 <= n_steps <= MAX_STEPS:  # the kernel counts steps in int32
        raise ValueError(f"n_steps: must be in [0, {MAX_STEPS}], got {n_steps}")
    if _state["arch"] is None:
        init()
    n = states.shape[0]
    reading = batch.for_batch(reading, exp, params)  # optional terms compiled in only where used
    exp_b = np.broadcast_to(exp, (n, NE))
    pattern = weight_pattern(reading.weights)
    if np.shape(params)[-1] != NP + len(pattern):  # the reading's weights: one call, no copies
        wvec = weight_vector(reading.weights, pattern)
        pv = np.broadcast_to(params, (n, NP))
        args = (exp_b, disc, n_steps, dt, h_fall, trace_every, n_trace, per_item, lanes)
        return _simulate_one_wiring(reading, states, pv, wvec, *args)
    rows = _with_weights(reading, params, n)
    groups, which = np.unique(rows[:, NP:], axis=0, return_inverse=True)
    which = which.reshape(-1)
    # one call per distinct wiring (one, unless walkers carry their own weights), in place
    s_out, d_out = np.empty_like(states, dtype=float), np.empty_like(disc, dtype=float)
    n_tr = min(n, int(n_trace)) if trace_every else 0
    tr_out = None
    for g in range(len(groups)):
        idx = np.flatnonzero(which == g)
        k_tr = int((idx < n_tr).sum())
        s1, d1, t1 = _simulate_one_wiring(
            reading,
            states[idx],
            rows[idx, :NP],
            groups[g],
            exp_b[idx],
            disc[idx],
            n_steps,
            dt,
            h_fall,
            trace_every,
            k_tr,
            per_item,
            lanes,
        )
        s_out[idx], d_out[idx] = s1, d1
        if t1 is not None:
            if tr_out is None:
                tr_out = np.full((n_tr, *t1.shape[1:]), np.nan)
            tr_out[idx[:k_tr]] = t1
    return s_out, d_out, tr_out


def _table(rows: np.ndarray, fp) -> tuple[np.ndarray, np.ndarray]:
    """(the distinct rows of `rows`, each row's index among them): inputs that most walkers
    share (a reading's parameters, a limit cycle's section) go to the kernel once per call,
    not once per walker. Rows are told apart by their bits."""
    rows = np.asarray(rows, dtype=np.float64)
    if rows.shape[1] == 0 or rows.shape[0] == 0:
        return np.zeros((1, max(1, rows.shape[1])), dtype=fp), np.zeros(len(rows), dtype=np.int32)
    bits = rows.view(np.uint64)
    same = np.ones(len(rows), dtype=bool)
    for k in range(rows.shape[1]):  # the common case, one row for all: no sort, no copy
        same &= bits[:, k] == bits[0, k]
    if same.all():
        return np.ascontiguousarray(rows[:1], dtype=fp), np.zeros(len(rows), dtype=np.int32)
    _, first, which = np.unique(batch.row_keys(rows), return_index=True, return_inverse=True)
    table = np.ascontiguousarray(rows[first], dtype=fp)
    return table, np.ascontiguousarray(which.reshape(-1), dtype=np.int32)


def _simulate_one_wiring(
    reading,
    states,
    params,
    wvec,
    exp,
    disc,
    n_steps,
    dt,
    h_fall,
    trace_every,
    n_trace,
    per_item,
    lanes,
):
    """`simulate` for walkers that share one weight vector `wvec` (over the pattern)."""
    lanes = _lanes(lanes)
    n = states.shape[0]
    fp = np.float32 if _state["fp"] == "f32" else np.float64
    xs = np.ascontiguousarray(np.concatenate([states, disc], axis=1), dtype=fp)
    wts = np.ascontiguousarray(wvec, dtype=fp)
    exp = np.broadcast_to(exp, (n, NE))
    ex = np.ascontiguousarray(exp[:, :NEW], dtype=fp)
    ptab, pidx = _table(np.broadcast_to(params, (n, NP)), fp)
    stab, sidx = _table(exp[:, NEW:], fp)
    every = max(1, int(trace_every))
    n_tr = min(n, int(n_trace)) if trace_every else 0
    n_samp = (n_steps + every - 1) // every if n_tr else 1
    tr = np.full((n_tr, n_samp, NX), np.nan, dtype=fp)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*non-taichi function.*")
        if per_item is None:  # CPU: up to 8 walkers per lane and item, >= 64 items
            per_item = (
                lanes * min(8, max(1, n // (64 * lanes))) if _state["arch"] == "cpu" else lanes
            )
        items = max(1, -(-n // per_item))
        stride = max(1, -(-1024 // items)) if _state["arch"] == "cpu" else 1
        kernel(reading, lanes)(
            xs,
            ex,
            int(n_steps),
            float(dt),
            float(h_fall),
            tr,
            every,
            per_item,
            stride,
            wts,
            ptab,
            pidx,
            stab,
            sidx,
        )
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
    # deferred: loads taichi
    import taichi as ti

    pattern = weight_pattern(reading.weights)
    key = ("rhs", reading.variant, pattern)
    NPW = NP + len(pattern)  # this test kernel reads each walker's weights from its row
    if key not in _kernels:
        if _state["arch"] is None:
            init()
        variant = reading.variant
        nd2 = ti.types.ndarray(dtype=ti.f64, ndim=2)

        def f(s, pv, ev, dv, t):
            c = eq.Ctx(eq.ParamView(pv), ev, variant, _runtime_weights(pv[NP:], pattern))
            return eq.rhs(s, t, dv, c)

        @ti.kernel
        @no_type_check
        def rhs_k(xs: nd2, prm: nd2, ex: nd2, dd: nd2, out: nd2, t: ti.f64):
            for i in range(xs.shape[0]):
                r = ti.Vector(
                    f(
                        [xs[i, k] for k in ti.static(range(N_STATE))],
                        [prm[i, k] for k in ti.static(range(NPW))],
                        [ex[i, k] for k in ti.static(range(NE))],
                        [dd[i, k] for k in ti.static(range(N_DISC))],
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
            np.ascontiguousarray(_with_weights(reading, params, n), dtype=np.float64),
            np.ascontiguousarray(np.broadcast_to(exp, (n, NE)), dtype=np.float64),
            np.ascontiguousarray(disc, dtype=np.float64),
            out,
            float(t),
        )
    return out


class TaichiBackend:
    """The Taichi kernel as a `kernels.backend.Backend`: arch, threads and lanes explicit.

    Constructing one starts Taichi in this process (once; see `init`)."""

    def __init__(
        self,
        arch: str = "cpu",
        threads: int | None = None,
        lanes: int | None = None,
        precision: str = "f64",
    ):
        init(arch, threads=threads, precision=precision)
        self.spec = BackendSpec("taichi", arch, threads, _lanes(lanes), precision)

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
        per_item: int | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        return simulate(
            reading,
            states,
            params,
            exp,
            disc,
            n_steps,
            dt,
            h_fall=h_fall,
            trace_every=trace_every,
            n_trace=n_trace,
            per_item=per_item,
            lanes=self.spec.lanes,
        )

    def derivative(
        self,
        reading: Reading,
        states: np.ndarray,
        t: float,
        params: np.ndarray,
        exp: np.ndarray,
        disc: np.ndarray,
    ) -> np.ndarray:
        return derivative(reading, states, t, params, exp, disc)

    def __repr__(self) -> str:
        return f"TaichiBackend({self.spec})"
