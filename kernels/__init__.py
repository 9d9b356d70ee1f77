"""flexwalk's model: parameters, backend-neutral equations, the Taichi kernel and its oracle."""

from .params import DEFAULT_READING, Params, Reading, Start, Variant, load_reading

__all__ = ["DEFAULT_READING", "Params", "Reading", "Start", "Variant", "load_reading"]
