"""Shared fixtures: Taichi starts once per test process, on 2 CPU threads."""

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
