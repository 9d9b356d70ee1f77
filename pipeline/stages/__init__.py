"""A sweep's stages, in the order they run: `config` -> `warmup` -> `run` (its chunks on
`dask_exec` or a process pool; `conditions` for early exit; `adaptive` for rounds of
forces; `trace` and `fig3` for the traced walkers) -> `classify` -> `store` -> `report/`."""
