# make run   - create .venv, install mlflc, walk configs/varying_speed.yaml
# make test  - install mlflc with its test extras and run the test suite
# make test-fast - the unit tests alone (not marked end_to_end): no whole walk, no subprocess
# make lint  - ruff (lint and format check) and mypy
# make bench - kernel, start-up, memory, per-design cost and sweep throughput
# make reproduce - measure every claim of the paper; writes docs/reproduction.md and docs/reproduction/
# make stability - the gait stability of both paper designs (the guide's figures); writes docs/stability.md
# make docs  - the documentation site (guide, examples gallery, API reference) into docs/_build/html; warnings are errors
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin

.PHONY: run test test-fast lint bench reproduce stability docs install clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@ $(VENV)/.installed

$(VENV)/.installed-lint: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test,lint]'
	touch $@ $(VENV)/.installed $(VENV)/.installed-test

$(VENV)/.installed-docs: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[docs]'
	touch $@ $(VENV)/.installed

install: $(VENV)/.installed

run: $(VENV)/.installed
	$(BIN)/mlflc run configs/varying_speed.yaml

test: $(VENV)/.installed-test
	$(BIN)/python -m pytest

test-fast: $(VENV)/.installed-test
	$(BIN)/python -m pytest -m 'not end_to_end'

lint: $(VENV)/.installed-lint
	$(BIN)/ruff check src tests benchmarks examples docs/conf.py
	$(BIN)/ruff format --check src tests benchmarks examples docs/conf.py
	$(BIN)/mypy

bench: $(VENV)/.installed-test
	$(BIN)/python benchmarks/bench.py

reproduce: $(VENV)/.installed
	$(BIN)/mlflc reproduce configs/paper/claims.yaml --out docs/reproduction --markdown docs/reproduction.md --replace

stability: $(VENV)/.installed
	$(BIN)/python -m mlflc.stability.figures docs/stability.md

# sphinx-gallery runs every examples/plot_*.py at each build, so the figures are those of this tree.
docs: $(VENV)/.installed-docs
	$(BIN)/sphinx-build -W --keep-going -b html docs docs/_build/html

clean:
	rm -rf $(VENV) build src/*.egg-info src/mlflc/__pycache__/mlflc-* docs/_build docs/generated docs/auto_examples docs/sg_execution_times.rst
