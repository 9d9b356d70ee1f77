"""Analysis of finished datasets: estimators that read rows and return tables.

The stage modules (config, warmup, run, classify, store, report) keep the data flow; what
the data *means* -- thresholds today; survival curves, the limit cycle and neutral bands
next -- lives here, so every estimator can be tested on synthetic rows.
"""
