"""Benchmark peers: the same equations compiled by other tools (numba, JAX, scipy).

Each needs the ``bench`` extra; `pipeline.tools.bench` times them against the Taichi kernel.
"""
