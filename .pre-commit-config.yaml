# pre-commit (https://pre-commit.com): `pre-commit install` once; then every commit runs
# ruff as `make lint` does, from the project's own .venv (no download).
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: .venv/bin/ruff format --check --force-exclude
        language: system
        types: [python]
