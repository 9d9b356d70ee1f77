PY := .venv/bin/python
STAMP := .venv/.installed
CORE := .venv/.installed-core
OUT ?= results/default
REPORT ?= reports/default

.PHONY: setup setup-core test test-slow mutation lint format sweep smoke report figures bench clean python-version

# flexwalk needs Python 3.11 or newer (tested on 3.11.7); say so before anything is installed
python-version:
	@python3 -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "flexwalk needs Python >= 3.11 (tested: 3.11.7); python3 is " + sys.version.split()[0])'

setup: $(STAMP)

# what a sweep and a report need (taichi, numpy, pandas, pyarrow, matplotlib, scipy,
# statsmodels, SALib, tqdm); tests and benchmarks add pytest, ruff, numba, jax, sympy and dask
setup-core: $(CORE)

$(CORE): pyproject.toml | python-version
	test -x $(PY) || python3 -m venv .venv
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e .
	touch $(CORE)

$(STAMP): pyproject.toml | python-version
	test -x $(PY) || python3 -m venv .venv
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,dask,bench]'
	touch $(STAMP) $(CORE)

test: setup
	$(PY) -m pytest -q

test-slow: setup mutation
	$(PY) -m pytest -q -m slow

# mutants of pipeline/stages/classify.py, kernels/control.py and kernels/events.py
# ([tool.mutmut] in pyproject.toml), a few minutes;
# fails below a 90 % score for any of them (scripts/mutation_score.py lists the survivors)
mutation: setup
	rm -rf mutants
	$(PY) -m mutmut run --max-children 2 > /dev/null
	$(PY) scripts/mutation_score.py 0.90

lint: setup
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(PY) -m mypy

format: setup
	$(PY) -m ruff format .
	$(PY) -m ruff check --fix .

sweep: setup-core
	.venv/bin/flexwalk sweep configs/default.toml --out $(OUT) --report $(REPORT)

# a first look in seconds: configs/smoke.toml (12 walkers) -> results/smoke, reports/smoke
smoke: setup-core
	.venv/bin/flexwalk sweep configs/smoke.toml --out results/smoke --report reports/smoke

report: setup-core
	.venv/bin/flexwalk report $(OUT) --out $(REPORT)

# the figures README.md and docs/ show, from a clean commit, into docs/figures/ (~10 minutes);
# their sweeps write under build/figures/, never into results/ or reports/
figures: setup-core
	$(PY) scripts/figures.py

bench: setup
	$(PY) -c "import numba, scipy, jax" 2>/dev/null || $(PY) -m pip install --quiet -e '.[dev,dask,bench]'
	.venv/bin/flexwalk bench --out reports/bench

# keeps results/ (datasets can take hours) and reports/
clean:
	rm -rf .venv .pytest_cache mutants build
