"""The backends by name: build the `kernels.backend.Backend` a `BackendSpec` describes."""

from __future__ import annotations

from .backend import Backend, BackendSpec
from .reference import ReferenceBackend
from .taichi_backend import TaichiBackend  # Taichi itself starts in TaichiBackend()

BACKENDS = ("taichi", "numpy")


def make_backend(spec: BackendSpec) -> Backend:
    """The backend `spec` describes (starts Taichi in this process if needed)."""
    if spec.kind == "numpy":
        return ReferenceBackend()
    if spec.kind == "taichi":
        return TaichiBackend(spec.arch, spec.threads, spec.lanes, spec.precision)
    raise ValueError(f"backend: must be one of {BACKENDS}, got {spec.kind!r}")
