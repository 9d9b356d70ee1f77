PY := .venv/bin/python
STAMP := .venv/.installed

.PHONY: setup test test-slow lint format sweep report bench clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv .venv
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,dask,bench]'
	touch $(STAMP)

test: setup
	$(PY) -m pytest -q

test-slow: setup
	$(PY) -m pytest -q -m slow

lint: setup
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .

format: setup
	$(PY) -m ruff format .
	$(PY) -m ruff check --fix .

sweep: setup
	.venv/bin/flexwalk sweep configs/default.toml --out results/default --report reports/default

report: setup
	.venv/bin/flexwalk report results/default --out reports/default

bench: setup
	$(PY) -c "import numba, scipy, jax" 2>/dev/null || $(PY) -m pip install --quiet -e '.[dev,dask,bench]'
	.venv/bin/flexwalk bench --out reports/bench

clean:
	rm -rf .venv results .pytest_cache
