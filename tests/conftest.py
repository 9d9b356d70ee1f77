"""Shared fixtures: Taichi starts once per test process, on 2 CPU threads."""

import importlib
import sys
from pathlib import Path

import numpy as np
import pytest

from kernels import taichi_backend


@pytest.fixture(scope="session")
def ti_backend():
    taichi_backend.init(arch="cpu", threads=2)
    return taichi_backend


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def bench_peer(name: str, needs: str):
    """The benchmark peer module tests/bench/<name>.py, or skip without its package."""
    pytest.importorskip(needs)
    root = str(Path(__file__).resolve().parent.parent)
    if root not in sys.path:
        sys.path.insert(0, root)
    return importlib.import_module(f"tests.bench.{name}")
