"""flexwalk's pipeline: config -> warmup -> run -> classify -> store -> report, CLI on top."""

__version__ = "0.2.0"
