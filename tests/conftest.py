"""Shared fixtures: Taichi starts once per test process, on 2 CPU threads."""

import importlib

import numpy as np
import pytest

from kernels import taichi_backend


@pytest.fixture(scope="session")
def ti_backend():
    """The Taichi kernel as a `kernels.backend.Backend`, on 2 CPU threads."""
    return taichi_backend.TaichiBackend(arch="cpu", threads=2)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def bench_peer(name: str, needs: str):
    """The benchmark peer module kernels/peers/<name>.py, or skip without its package."""
    pytest.importorskip(needs)
    return importlib.import_module(f"kernels.peers.{name}")
